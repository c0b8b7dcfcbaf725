#pragma once
// Archard wear of a mesh wall. The contact loop accumulates, per triangle, the shear (friction)
// work and the normal impulse of the particle contacts on it; apply_wear() periodically turns the
// work done since the last application into a volume loss and recedes the surface:
//   shear-work law (seed eq. 2.41, incremental Archard):  dV = C dW_t,       C = k/H in m^3/J
//   force-velocity law (seed eq. 3.16):                    dV = k F v_R dt / H, k dimensionless
// Rolling work (shear-work law): with count_rolling_work the Archard work also counts the energy
// the contacts on the triangle dissipate in rolling resistance: the limit torque times the rolling
// rotation beyond the elastic spring, plus the rolling dashpot (engine/contact/rolling_epsd.hpp;
// the spring's elastic energy is given back, so it is not counted). Spheres stand in for angular grains, and their rolling
// resistance stands in for the grain shape (docs/pin_on_disc.md): an angular grain dragged across
// the pin face spends that energy sliding and ploughing on it, which is what wears the pin. Without
// it the spheres roll under the pin and the sliding shear work is 0.6 % of the pin's friction work
// (issue #13), so the fitted k would be a number of the sphere model, not of the material.
// The triangle's volume goes 1/3 to each of its vertices; a vertex recedes by
//   depth = (its volume) / (its area share = |sum of incident A_t n_t| / 3)
// along minus its vertex normal (into the wall material, see TriangleMesh's orientation note).
// On a flat region the share is the plain incident area / 3; at a sharp edge or corner the
// projected share keeps the geometric volume removed equal to the Archard volume.
#include <string>
#include <vector>

#include "engine/config/config_reader.hpp"
#include "engine/walls/triangle_mesh.hpp"

namespace regocal {

enum class WearLaw { ShearWork, ForceVelocity };

struct WearModel {
  WearLaw law = WearLaw::ShearWork;
  double volume_per_shear_work_m3_J = 0;  // C of eq. 2.41 (ShearWork)
  double archard_k = 0;                   // dimensionless k of eq. 3.16 (ForceVelocity)
  double hardness_Pa = 0;                 // H of eq. 3.16 (ForceVelocity)
  // ShearWork: dV = C (dW_t + dW_roll) when true, C dW_t when false (see the header comment).
  bool count_rolling_work = true;
  // A vertex may recede at most this fraction of its shortest incident edge per application;
  // beyond that the mesh would fold, so apply_wear() throws instead.
  double max_step_fraction_of_edge = 0.2;
};

// Reads {"law": "shear_work"|"force_velocity", "volume_per_shear_work_m3_J", "archard_k",
// "hardness_Pa", "count_rolling_work" (shear_work only, default true), "max_step_fraction_of_edge"};
// only the fields of the chosen law are required.
WearModel read_wear_model(const FieldReader& reader);
// Throws ConfigError naming the field when a coefficient is negative/non-finite or missing for the law.
void validate(const WearModel& model);

struct WearState {
  WearState() = default;
  explicit WearState(const TriangleMesh& mesh);

  // Per triangle, cumulative since construction.
  std::vector<double> shear_work_J;        // sum of |F_t . ds| of contacts on the triangle
  std::vector<double> rolling_work_J;      // rolling-resistance energy dissipated by contacts on the triangle
  std::vector<double> normal_impulse_N_s;  // sum of F_n dt
  std::vector<double> force_sliding_J;     // sum of F v_R dt (eq. 3.16 numerator without k/H)
  std::vector<double> wear_volume_m3;      // removed volume attributed to the triangle
  // Per vertex, cumulative recession along minus the vertex normal.
  std::vector<double> vertex_depth_m;
  int applications = 0;

  // Plain accumulation (no locking): call from a serial, deterministic reduction. Throws
  // std::out_of_range for a bad triangle and std::invalid_argument for negative/non-finite input.
  void accumulate(int triangle, double shear_work_J, double normal_impulse_N_s,
                  double force_sliding_J = 0.0, double rolling_work_J = 0.0);

  // Work already converted into volume by previous apply_wear() calls.
  std::vector<double> applied_shear_work_J, applied_force_sliding_J, applied_rolling_work_J;
};

// Converts the work accumulated since the last call into volume, moves the vertices and calls
// mesh.update_geometry(). Strong guarantee: on a throw (std::runtime_error naming the triangle,
// when a vertex step exceeds max_step_fraction_of_edge of its shortest edge or a triangle would
// invert against its reference normal) neither mesh nor state is changed.
// move_vertices = false books the same volume and vertex depths (and runs the same checks) but
// leaves the geometry as it is, so the contacts never see the wear (pin_on_disc wear.deform_mesh).
// Returns the volume removed by this call (m^3).
double apply_wear(TriangleMesh& mesh, WearState& state, const WearModel& model, bool move_vertices = true);

struct WearSummary {
  double total_volume_m3 = 0;
  double total_shear_work_J = 0;
  double total_rolling_work_J = 0;
  double worn_area_m2 = 0;           // area of triangles with wear_volume_m3 > 0
  double mean_depth_worn_m = 0;      // total volume / worn area
  double mean_depth_nominal_m = 0;   // total volume / nominal area
  double max_vertex_depth_m = 0;
};
// nominal_area_m2 <= 0 uses the whole mesh area.
WearSummary summarize_wear(const TriangleMesh& mesh, const WearState& state,
                           double nominal_area_m2 = 0);

// Per-triangle surface recession: mean of the triangle's three vertex depths (m).
std::vector<double> triangle_wear_depth_m(const TriangleMesh& mesh, const WearState& state);

}  // namespace regocal
