#pragma once
// Triangle-mesh walls: the mesh itself (plain data + topology), the sphere-mesh contact query with
// de-duplication over shared edges and vertices, and a uniform search grid over the triangles.
// Pure geometry: no particles, no forces. The DEM contact loop asks for the contacts of one sphere
// and turns each MeshContact into a force with its own contact law.
#include <array>
#include <span>
#include <string>
#include <vector>

#include "engine/core/vec3.hpp"

namespace regocal {

struct Aabb {
  Vec3 min, max;
};

// Orientation convention: a triangle's vertices run counter-clockwise seen from the side its unit
// normal points to, and the normal points OUT of the wall material, towards the particles. Wear
// moves vertices along minus the vertex normal, i.e. into the material.
struct TriangleMesh {
  std::string name;
  std::string material;
  Vec3 velocity_m_s;  // rigid translation velocity of the wall (for the relative contact velocity)

  std::vector<Vec3> vertices;                 // m
  std::vector<std::array<int, 3>> triangles;  // vertex indices, counter-clockwise about the normal

  // ---- topology, filled by build_topology() ----
  std::vector<std::array<int, 2>> edges;           // vertex pair, first < second
  std::vector<std::array<int, 3>> triangle_edges;  // local edge k joins local vertices k and (k+1)%3
  std::vector<std::array<int, 2>> edge_triangles;  // second == -1 for a boundary edge
  std::vector<int> vertex_triangle_start, vertex_triangle_list;  // CSR: triangles around a vertex
  std::vector<int> vertex_edge_start, vertex_edge_list;          // CSR: edges around a vertex

  // ---- geometry, filled by update_geometry() (build_topology() calls it) ----
  std::vector<Vec3> normals;         // unit, per triangle
  std::vector<double> areas_m2;      // per triangle
  std::vector<Vec3> vertex_normals;  // unit, area-weighted mean of the incident triangle normals
  std::vector<Vec3> reference_normals;  // triangle normals when build_topology() ran (inversion check)
  Vec3 offset_m;          // sum of all translate() calls: lets a search grid follow a rigid motion
  long shape_version = 0;  // bumped by update_geometry(): a search grid built earlier is stale

  // Builds edges/adjacency once. Throws std::runtime_error (naming the mesh) for an index out of
  // range, a triangle with a repeated or collinear vertex, or an edge shared by more than 2 triangles.
  void build_topology();
  // Recomputes normals, areas and vertex normals after vertices moved (not needed after translate()).
  void update_geometry();
  void translate(const Vec3& displacement_m);
  Aabb bounding_box() const;

  int triangle_count() const { return static_cast<int>(triangles.size()); }
  int edge_count() const { return static_cast<int>(edges.size()); }
  int vertex_count() const { return static_cast<int>(vertices.size()); }
  // One id space for all features: faces 0..T-1, edges T..T+E-1, vertices T+E..T+E+V-1.
  int face_feature(int t) const { return t; }
  int edge_feature(int e) const { return triangle_count() + e; }
  int vertex_feature(int v) const { return triangle_count() + edge_count() + v; }
  int feature_count() const { return triangle_count() + edge_count() + vertex_count(); }

  std::span<const int> triangles_of_vertex(int v) const;
  std::span<const int> edges_of_vertex(int v) const;
  double total_area_m2() const;
  // Signed volume by the divergence theorem; the enclosed volume for a closed outward-oriented mesh.
  double enclosed_volume_m3() const;
};

// Every edge has exactly two triangles that traverse it in opposite directions, and no triangle's
// normal points against its reference normal. `why` (optional) receives the first failure found.
bool mesh_is_closed_and_consistent(const TriangleMesh& mesh, std::string* why = nullptr);

// ---------------------------------------------------------------------------------------------
// Closest point and contacts
enum class MeshFeature { Face, Edge, Vertex };

struct TrianglePoint {
  Vec3 point;
  MeshFeature kind = MeshFeature::Face;
  int local = 0;                      // edge k = (vertex k, vertex (k+1)%3), or vertex k; 0 for Face
  std::array<double, 3> barycentric{};  // weights of a, b, c
};

// Ericson, Real-Time Collision Detection (2005) sec. 5.1.5: the Voronoi region of p decides
// whether the closest point is a vertex, an edge or the interior of triangle abc.
TrianglePoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

struct MeshContact {
  int feature_id = -1;  // in the mesh's feature id space
  int triangle = -1;    // triangle that produced the contact (for wear bookkeeping)
  MeshFeature kind = MeshFeature::Face;
  Vec3 point;           // closest wall point, m
  Vec3 normal;          // unit, from the wall point towards the sphere centre
  double distance_m = 0;  // |centre - point|; overlap = radius - distance_m
};

// Appends to `out` (cleared first) the contacts of a sphere with the candidate triangles whose
// distance is below radius + extra_range_m. De-duplication, so that a sphere meets each piece of a
// smooth surface once:
//  - a point whose barycentric coordinate is below 1e-9 is classified as lying on that edge/vertex
//    (a sphere exactly above a shared edge is then one edge contact, not two face contacts);
//  - a face contact is always kept;
//  - an edge contact is kept once per edge, only if neither triangle of the edge has a face contact
//    and only if it is a local distance minimum (the direction to the centre does not point into
//    either adjacent triangle: otherwise a closer point of that triangle exists, which happens for
//    large spheres over fans of small coplanar triangles);
//  - a vertex contact is kept once per vertex, only if no incident triangle has a face contact, no
//    incident edge has a kept edge contact, and no incident edge leads closer to the centre.
// one_sided: a triangle whose plane has the centre behind it (opposite its normal) is ignored. Use it
// for closed meshes and thick walls so a sphere near a thin part never feels the far side; it
// requires that a sphere centre never crosses a face within one step (overlap < radius).
// Thread-safe: reads the mesh only.
void sphere_mesh_contacts(const TriangleMesh& mesh, std::span<const int> candidate_triangles,
                          const Vec3& center, double radius_m, double extra_range_m,
                          std::vector<MeshContact>& out, bool one_sided = false);

// All triangles whose bounding box comes within `reach_m` of `center` (sorted ascending).
void brute_force_candidates(const TriangleMesh& mesh, const Vec3& center, double reach_m,
                            std::vector<int>& out);

// Uniform grid over triangle bounding boxes so a query costs O(triangles nearby), not O(all).
// Built in the mesh's frame at one offset; a pure translate() of the mesh needs no rebuild (queries
// are shifted by the offset change), but vertex motion (wear, update_geometry) does: call sync().
class MeshSearchGrid {
 public:
  MeshSearchGrid() = default;
  // cell_size_m <= 0 picks about 1.5 mean triangle extents.
  explicit MeshSearchGrid(const TriangleMesh& mesh, double cell_size_m = 0);
  void build(const TriangleMesh& mesh, double cell_size_m = 0);
  // Rebuilds if the mesh shape changed since build. Call serially before parallel queries.
  void sync(const TriangleMesh& mesh);
  bool is_current(const TriangleMesh& mesh) const;
  // Same set as brute_force_candidates (sorted ascending). Throws std::logic_error if stale.
  void candidates(const TriangleMesh& mesh, const Vec3& center, double reach_m,
                  std::vector<int>& out) const;
  double cell_size_m() const { return cell_; }

 private:
  Vec3 origin_, built_offset_;
  double cell_ = 0;
  std::array<int, 3> dims_{0, 0, 0};
  long built_version_ = -1;
  int triangle_count_ = 0;
  std::vector<int> cell_start_, cell_items_;
  std::vector<Aabb> boxes_;  // triangle boxes at build time
};

}  // namespace regocal
