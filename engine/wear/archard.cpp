#include "engine/wear/archard.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "engine/core/format_number.hpp"

namespace regocal {

WearModel read_wear_model(const FieldReader& r) {
  WearModel m;
  const std::string law = r.text("law", {"shear_work", "force_velocity"}, "shear_work");
  if (law == "shear_work") {
    m.law = WearLaw::ShearWork;
    m.volume_per_shear_work_m3_J = r.number("volume_per_shear_work_m3_J", at_least(0.0));
    m.count_rolling_work = r.boolean("count_rolling_work", true);
  } else {
    m.law = WearLaw::ForceVelocity;
    m.archard_k = r.number("archard_k", at_least(0.0));
    m.hardness_Pa = r.number("hardness_Pa", positive());
  }
  m.max_step_fraction_of_edge = r.number("max_step_fraction_of_edge", positive(0.5), 0.2);
  return m;
}

void validate(const WearModel& m) {
  auto check = [](const char* field, double v, const Range& range) {
    if (!range.contains(v)) {
      throw ConfigError(field, "must be in " + range.describe() + ", got " + format_number(v));
    }
  };
  if (m.law == WearLaw::ShearWork) {
    check("volume_per_shear_work_m3_J", m.volume_per_shear_work_m3_J, at_least(0.0));
  } else {
    check("archard_k", m.archard_k, at_least(0.0));
    check("hardness_Pa", m.hardness_Pa, positive());
  }
  check("max_step_fraction_of_edge", m.max_step_fraction_of_edge, positive(0.5));
}

WearState::WearState(const TriangleMesh& mesh) {
  const size_t nt = mesh.triangles.size();
  shear_work_J.assign(nt, 0.0);
  normal_impulse_N_s.assign(nt, 0.0);
  force_sliding_J.assign(nt, 0.0);
  rolling_work_J.assign(nt, 0.0);
  wear_volume_m3.assign(nt, 0.0);
  applied_rolling_work_J.assign(nt, 0.0);
  applied_shear_work_J.assign(nt, 0.0);
  applied_force_sliding_J.assign(nt, 0.0);
  vertex_depth_m.assign(mesh.vertices.size(), 0.0);
}

void WearState::accumulate(int triangle, double shear_work, double normal_impulse,
                           double force_sliding, double rolling_work) {
  if (triangle < 0 || triangle >= static_cast<int>(shear_work_J.size())) {
    throw std::out_of_range("WearState::accumulate: triangle " + std::to_string(triangle) +
                            " outside [0, " + std::to_string(shear_work_J.size()) + ")");
  }
  // Archard work is dissipated friction work: never negative.
  if (!(shear_work >= 0) || !(normal_impulse >= 0) || !(force_sliding >= 0) || !(rolling_work >= 0) ||
      !std::isfinite(shear_work + normal_impulse + force_sliding + rolling_work)) {
    throw std::invalid_argument("WearState::accumulate: triangle " + std::to_string(triangle) +
                                ": shear_work_J, normal_impulse_N_s, force_sliding_J and rolling_work_J must be "
                                "finite and >= 0, got " + format_number(shear_work) + ", " +
                                format_number(normal_impulse) + ", " + format_number(force_sliding) + ", " + format_number(rolling_work));
  }
  shear_work_J[triangle] += shear_work;
  normal_impulse_N_s[triangle] += normal_impulse;
  force_sliding_J[triangle] += force_sliding;
  rolling_work_J[triangle] += rolling_work;
}

double apply_wear(TriangleMesh& mesh, WearState& state, const WearModel& model, bool move_vertices) {
  validate(model);
  const int nt = mesh.triangle_count(), nv = mesh.vertex_count();
  if (static_cast<int>(state.shear_work_J.size()) != nt ||
      static_cast<int>(state.vertex_depth_m.size()) != nv) {
    throw std::invalid_argument("apply_wear: wear state was built for another mesh than '" +
                                mesh.name + "'");
  }
  // 1. New volume per triangle since the last application.
  std::vector<double> dv(nt, 0.0);
  double total = 0;
  for (int t = 0; t < nt; ++t) {
    if (model.law == WearLaw::ShearWork) {
      const double rolling = model.count_rolling_work ? state.rolling_work_J[t] - state.applied_rolling_work_J[t] : 0.0;
      dv[t] = model.volume_per_shear_work_m3_J * (state.shear_work_J[t] - state.applied_shear_work_J[t] + rolling);
    } else {
      dv[t] = model.archard_k * (state.force_sliding_J[t] - state.applied_force_sliding_J[t]) /
              model.hardness_Pa;
    }
    total += dv[t];
  }
  if (total == 0) return 0;

  // 2. One third to each vertex; depth = volume / (area share = incident area / 3).
  std::vector<double> vvol(nv, 0.0);
  for (int t = 0; t < nt; ++t) {
    if (dv[t] == 0) continue;
    for (int k = 0; k < 3; ++k) vvol[mesh.triangles[t][k]] += dv[t] / 3.0;
  }
  std::vector<double> depth(nv, 0.0);
  for (int v = 0; v < nv; ++v) {
    if (vvol[v] == 0) continue;
    // Area share = |sum A_t n_t| / 3: the first-order volume swept when the vertex moves by d
    // along its (area-weighted) vertex normal is d |sum A_t n_t| / 3, so this share removes
    // exactly the Archard volume. On a flat region it is the plain sum A_t / 3.
    Vec3 weighted;
    int worst = -1;
    for (int t : mesh.triangles_of_vertex(v)) {
      weighted += mesh.areas_m2[t] * mesh.normals[t];
      if (worst < 0 || dv[t] > dv[worst]) worst = t;
    }
    const double share = norm(weighted) / 3.0;
    depth[v] = share > 0 ? vvol[v] / share : INFINITY;
    double shortest = INFINITY;
    for (int e : mesh.edges_of_vertex(v)) {
      shortest = std::min(shortest, norm(mesh.vertices[mesh.edges[e][1]] - mesh.vertices[mesh.edges[e][0]]));
    }
    if (depth[v] > model.max_step_fraction_of_edge * shortest) {
      throw std::runtime_error(
          "apply_wear: mesh '" + mesh.name + "' triangle " + std::to_string(worst) + " (vertex " +
          std::to_string(v) + "): wear step " + format_number(depth[v]) + " m exceeds " +
          format_number(model.max_step_fraction_of_edge) + " of the shortest edge " + format_number(shortest) +
          " m; wear too fast: lower the wear coefficient or apply wear more often");
    }
  }

  // 3. Trial positions; refuse any triangle that would invert against its reference normal.
  std::vector<Vec3> moved = mesh.vertices;
  for (int v = 0; v < nv; ++v) {
    if (depth[v] != 0) moved[v] -= depth[v] * mesh.vertex_normals[v];
  }
  for (int t = 0; t < nt; ++t) {
    const auto& tri = mesh.triangles[t];
    if (depth[tri[0]] == 0 && depth[tri[1]] == 0 && depth[tri[2]] == 0) continue;
    Vec3 c = cross(moved[tri[1]] - moved[tri[0]], moved[tri[2]] - moved[tri[0]]);
    const Vec3& ref = t < static_cast<int>(mesh.reference_normals.size()) ? mesh.reference_normals[t]
                                                                           : mesh.normals[t];
    if (!(dot(c, ref) > 0)) {
      throw std::runtime_error("apply_wear: mesh '" + mesh.name + "' triangle " + std::to_string(t) +
                               " would invert (normal flips); wear too fast: lower the wear "
                               "coefficient or apply wear more often");
    }
  }

  // 4. Commit.
  if (move_vertices) {
    mesh.vertices = std::move(moved);
    mesh.update_geometry();
  }
  for (int t = 0; t < nt; ++t) {
    state.wear_volume_m3[t] += dv[t];
    state.applied_shear_work_J[t] = state.shear_work_J[t];
    state.applied_force_sliding_J[t] = state.force_sliding_J[t];
    state.applied_rolling_work_J[t] = state.rolling_work_J[t];
  }
  for (int v = 0; v < nv; ++v) state.vertex_depth_m[v] += depth[v];
  ++state.applications;
  return total;
}

WearSummary summarize_wear(const TriangleMesh& mesh, const WearState& state, double nominal_area_m2) {
  WearSummary s;
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    s.total_volume_m3 += state.wear_volume_m3[t];
    s.total_shear_work_J += state.shear_work_J[t];
    s.total_rolling_work_J += state.rolling_work_J[t];
    if (state.wear_volume_m3[t] > 0) s.worn_area_m2 += mesh.areas_m2[t];
  }
  const double nominal = nominal_area_m2 > 0 ? nominal_area_m2 : mesh.total_area_m2();
  s.mean_depth_worn_m = s.worn_area_m2 > 0 ? s.total_volume_m3 / s.worn_area_m2 : 0.0;
  s.mean_depth_nominal_m = nominal > 0 ? s.total_volume_m3 / nominal : 0.0;
  for (double d : state.vertex_depth_m) s.max_vertex_depth_m = std::max(s.max_vertex_depth_m, d);
  return s;
}

std::vector<double> triangle_wear_depth_m(const TriangleMesh& mesh, const WearState& state) {
  std::vector<double> d(mesh.triangle_count(), 0.0);
  for (int t = 0; t < mesh.triangle_count(); ++t) {
    const auto& tri = mesh.triangles[t];
    d[t] = (state.vertex_depth_m[tri[0]] + state.vertex_depth_m[tri[1]] + state.vertex_depth_m[tri[2]]) / 3.0;
  }
  return d;
}

}  // namespace regocal
