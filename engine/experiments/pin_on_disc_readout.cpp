// The read-out of experiment `pin_on_disc`: steady-state statistics of the sampled series (cof,
// normal stress, shear-work rate and its linearity, cof drift), the physical extrapolation to the
// lab's run lengths, every result field (docs/pin_on_disc.md, "Result fields") and the files.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "engine/experiments/pin_on_disc_parts.hpp"
#include "engine/io/mesh_vtk.hpp"
#include "engine/io/particle_output.hpp"
#include "engine/io/svg_plot.hpp"
#include "engine/wear/wear_map_svg.hpp"

namespace regocal::pin_on_disc {

namespace {

// Steady state means the accumulated shear work grows linearly with the distance: R^2 of the
// straight line through W(s) over the steady samples at least this (a run still in its start-up
// transient bends the line; extrapolating it to 180 m would carry the transient along).
constexpr double kSteadyWorkFitMinR2 = 0.99;

struct Fit {
  double slope = 0, intercept = 0, r2 = 0;
};
// Least squares y = a + b x (needs >= 2 distinct x).
Fit linear_fit(const std::vector<double>& x, const std::vector<double>& y) {
  Fit f;
  const std::size_t n = x.size();
  if (n < 2) return f;
  double mx = 0, my = 0;
  for (std::size_t i = 0; i < n; ++i) mx += x[i], my += y[i];
  mx /= n, my /= n;
  double sxx = 0, sxy = 0, syy = 0;
  for (std::size_t i = 0; i < n; ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
    syy += (y[i] - my) * (y[i] - my);
  }
  if (sxx <= 0) return f;
  f.slope = sxy / sxx;
  f.intercept = my - f.slope * mx;
  f.r2 = syy > 0 ? sxy * sxy / (sxx * syy) : 1.0;
  return f;
}

double mean_of(const std::vector<double>& v, std::size_t from, std::size_t to) {
  double s = 0;
  for (std::size_t i = from; i < to; ++i) s += v[i];
  return to > from ? s / static_cast<double>(to - from) : 0.0;
}

// The steady part: the samples at or beyond steady_from_fraction of the distance.
struct Steady {
  std::size_t first = 0;
  double cof = 0, mean_stress_Pa = 0;
  Fit shear_fit, rolling_fit, archard_fit;
  double fx_mean_N = 0;  // mean |F_x| on the slice over the steady steps: cof x F_n
  double cof_q3 = 0, cof_q4 = 0, drift = 0;
};

Steady steady_part(const Series& s, const PinOnDiscConfig& c, const PinCell& cell) {
  const std::size_t ns = s.distance_m.size();
  const double distance = s.distance_m.back();
  Steady st;
  while (st.first < ns && s.distance_m[st.first] < c.steady_from_fraction * distance) ++st.first;
  if (ns - st.first < 4)
    throw ConfigError("slide.sample_interval_m", "gives fewer than 4 samples in the steady part; lower it or raise slide.distance_m");
  double fx_steady = 0, fz_steady = 0, n_steady = 0;
  for (std::size_t i = st.first + 1; i < ns; ++i) fx_steady += s.fx_sum_N[i], fz_steady += s.fz_sum_N[i], n_steady += s.steps[i];
  // cof_steady: |sum F_x| / sum F_z of the particles on the pin over every step of the steady part.
  st.cof = fz_steady > 0 ? std::abs(fx_steady) / fz_steady : 0.0;
  st.mean_stress_Pa = n_steady > 0 ? fz_steady / n_steady / cell.face_area_m2 : 0.0;
  st.fx_mean_N = n_steady > 0 ? std::abs(fx_steady) / n_steady : 0.0;
  std::vector<double> xs(s.distance_m.begin() + st.first, s.distance_m.end());
  std::vector<double> ws(s.shear_work_J.begin() + st.first, s.shear_work_J.end());
  std::vector<double> as(s.archard_work_J.begin() + st.first, s.archard_work_J.end());
  std::vector<double> rs(s.rolling_work_J.begin() + st.first, s.rolling_work_J.end());
  st.shear_fit = linear_fit(xs, ws);
  st.rolling_fit = linear_fit(xs, rs);
  st.archard_fit = linear_fit(xs, as);
  // cof drift: third vs fourth quarter of the run (both inside the steady half by default).
  std::size_t q3 = 0, q4 = 0;
  while (q3 < ns && s.distance_m[q3] < 0.5 * distance) ++q3;
  while (q4 < ns && s.distance_m[q4] < 0.75 * distance) ++q4;
  auto window_cof = [&](std::size_t a, std::size_t b) {
    double fx = 0, fz = 0;
    for (std::size_t i = std::max<std::size_t>(a, 1); i < b; ++i) fx += s.fx_sum_N[i], fz += s.fz_sum_N[i];
    return fz > 0 ? std::abs(fx) / fz : 0.0;
  };
  st.cof_q3 = window_cof(q3 + 1, q4 + 1);
  st.cof_q4 = window_cof(q4 + 1, ns);
  st.drift = st.cof > 0 ? std::abs(st.cof_q4 - st.cof_q3) / st.cof : INFINITY;
  return st;
}

void add_run_fields(json& result, System& sys, const PinCell& cell, const StagesOutcome& o) {
  const MeshWall& mw = sys.mesh(cell.pin_mesh);
  result["particles"] = sys.particles().size();
  result["steps"] = sys.step_count();
  result["simulated_s"] = sys.time_s();
  result["time_step_s"] = sys.settings().time_step_s;
  result["stages"] = json::array({o.fill.to_json(), o.settle.to_json(), o.slide.to_json()});
  result["particle_reference_diameter_m"] = cell.d_ref_m;
  result["slice_width_m"] = cell.slice_width_m;
  result["slice_face_area_m2"] = cell.face_area_m2;
  result["full_face_area_m2"] = cell.full_area_m2;
  result["pin_mass_kg"] = mw.mass_kg;
  result["pin_triangles"] = mw.mesh.triangle_count();
  result["settled_gap_m"] = o.settled_gap_m;
  result["final_gap_m"] = cell.pin_bottom_z(sys);
  result["recirculated_particles"] = o.recirculated;
  result["particles_thrown_over_pin"] = o.thrown_over;
}

// Where the wear work goes: each steady work rate on the slice (J per metre of sliding) over the
// friction work rate cof x F_n = mean |F_x| (J/m). The friction work is dissipated in the whole gap
// (grain-grain, grain-disc and grain-pin contacts); what reaches the pin's contacts is what the
// wear law can count, so the fractions lie in [0, 1] up to sampling noise.
json work_fractions(const Steady& st) {
  auto frac = [&](double rate_J_m) { return st.fx_mean_N > 0 ? rate_J_m / st.fx_mean_N : 0.0; };
  return {{"friction_work_rate_J_per_m", st.fx_mean_N},
          {"sliding", frac(st.shear_fit.slope)},
          {"rolling", frac(st.rolling_fit.slope)},
          {"wear_work", frac(st.archard_fit.slope)}};
}

// The run-in peak of the cof series (per sample window, first window excluded: it holds the
// start-up impulse of the layer) and where it occurs. The lab's run-in peak (0.35 LHS-1 / 0.4 LMS-1
// over the first 8-10 m, Table 4.9) is clean PTFE on steel before the simulant enters the contact;
// the slice starts with simulant in the gap, so its peak is the layer's start-up, reported beside
// the lab's value for the diagnosis, not as the same phenomenon.
json cof_peak(const Series& s) {
  double peak = 0, at = 0;
  for (std::size_t i = 2; i < s.cof.size(); ++i)
    if (s.cof[i] > peak) peak = s.cof[i], at = s.distance_m[i];
  return {{"value", peak}, {"sliding_distance_m", at}};
}

// Mass change between consecutive lab runs (R2 -> R6, R6 -> R15, R15 -> R30): each lab run is a
// fresh pin, so these differences take the early embedded-regolith gain out where it has saturated.
json between_runs(const json& by_run) {
  json out;
  for (int k = 1; k < 4; ++k)
    out[std::string(kRunLabels[k - 1]) + "_" + kRunLabels[k]] =
        by_run[kRunLabels[k]].is_null() || by_run[kRunLabels[k - 1]].is_null()
            ? json()  // a run not measured
            : json(by_run[kRunLabels[k]].get<double>() - by_run[kRunLabels[k - 1]].get<double>());
  return out;
}

void write_files(const std::string& dir, System& sys, const PinCell& cell, const PinOnDiscConfig& c, const Series& s) {
  MeshWall& mw = sys.mesh(cell.pin_mesh);
  const std::size_t ns = s.distance_m.size();
  std::ostringstream csv;
  csv.precision(10);
  csv << "sliding_distance_m,cof,pin_displacement_m,shear_work_J,wear_volume_m3,wear_depth_mean_m,particles_in_contact\n";
  for (std::size_t i = 0; i < ns; ++i)
    csv << s.distance_m[i] << ',' << s.cof[i] << ',' << s.displacement_m[i] << ',' << s.shear_work_J[i] << ','
        << s.wear_volume_m3[i] << ',' << s.depth_m[i] << ',' << s.contacts[i] << '\n';
  write_text_file(dir + "/time_series.csv", csv.str());
  auto plot = [&](const std::string& file, const std::string& title, const std::string& ylabel, const std::vector<double>& y,
                  std::size_t from) {
    Plot p;
    p.title = title;
    p.x_label = "sliding distance [m]";
    p.y_label = ylabel;
    PlotSeries ser;
    ser.label = title;
    ser.x.assign(s.distance_m.begin() + from, s.distance_m.end());
    ser.y.assign(y.begin() + from, y.end());
    p.series.push_back(ser);
    write_svg(p, dir + "/" + file);
  };
  plot("cof.svg", "friction coefficient on the pin", "|F_x| / F_z", s.cof, 1);
  plot("pin_displacement.svg", "pin vertical displacement", "displacement [m]", s.displacement_m, 0);
  plot("shear_work.svg", "accumulated shear work on the pin", "shear work [J]", s.shear_work_J, 0);
  plot("wear_volume.svg", "wear volume (accelerated)", "volume [m^3]", s.wear_volume_m3, 0);
  plot("wear_depth.svg", "mean wear depth of the face (accelerated)", "depth [m]", s.depth_m, 0);
  plot("particles_in_contact.svg", "particles in contact with the pin", "particles", s.contacts, 0);
  write_mesh_vtk(dir + "/pin_wear.vtk", mw.mesh, &mw.wear);
  WearMapOptions opt;
  opt.view_axis = {0, 0, -1};  // look up at the worn face
  opt.title = "pin face wear depth (acceleration factor " + std::to_string(static_cast<long>(c.acceleration)) + ")";
  write_wear_map_svg(dir + "/pin_wear_map.svg", mw.mesh, mw.wear, opt);
  if (c.setup.output.vtk) {
    write_particles_vtk(dir + "/particles.vtk", sys.particles());
    write_walls_vtk(dir + "/walls.vtk", sys.planes(), sys.cylinders(), c.length_m + cell.feed_length_m);
  }
  if (c.setup.output.csv) write_particles_csv(dir + "/particles.csv", sys.particles());
}

}  // namespace

json read_out(System& sys, const PinCell& cell, const PinOnDiscConfig& c, const StagesOutcome& o, const RunContext& ctx) {
  const Series& s = o.series;
  const MeshWall& mw = sys.mesh(cell.pin_mesh);
  const std::size_t ns = s.distance_m.size();
  const double distance = s.distance_m.back();
  const Steady st = steady_part(s, c, cell);
  const bool shear_law = c.wear_physical.law == WearLaw::ShearWork;
  const double k_physical = shear_law ? c.wear_physical.volume_per_shear_work_m3_J
                                      : c.wear_physical.archard_k / c.wear_physical.hardness_Pa;
  const double scale_full = cell.full_area_m2 / cell.face_area_m2;
  const double shear_rate_full = st.shear_fit.slope * scale_full;
  // Physical volume per sliding metre of the full pin: eq. 2.41 (or 3.16) with the physical k.
  const double volume_rate_full_m3_m = k_physical * st.archard_fit.slope * scale_full;
  const double rho_pin = c.setup.materials.material(c.pin_material).density_kg_m3;
  const WearSummary summary = summarize_wear(mw.mesh, mw.wear, cell.face_area_m2);
  const double depth_ratio = summary.max_vertex_depth_m / cell.r_min_m;
  double min_alignment = 1;
  for (int t = 0; t < mw.mesh.triangle_count(); ++t)
    min_alignment = std::min(min_alignment, dot(mw.mesh.normals[t], mw.mesh.reference_normals[t]));

  json result;
  add_run_fields(result, sys, cell, o);
  result["rayleigh_time_step_s"] = c.setup.rayleigh_step_s;
  result["sliding_distance_m"] = distance;
  result["cof_steady"] = st.cof;
  result["shear_work_J"] = s.shear_work_J.back();
  result["shear_work_rate_J_per_m"] = {{"slice", st.shear_fit.slope}, {"full_pin", shear_rate_full}, {"fit_r2", st.shear_fit.r2}};
  result["wear_volume_m3"] = s.wear_volume_m3.back();
  result["wear_volume_face_m3"] = face_volume_m3(mw, cell);
  result["wear_depth_mean_m"] = s.depth_m.back();
  result["wear_depth_max_m"] = summary.max_vertex_depth_m;
  result["pin_displacement_m"] = s.displacement_m.back();
  result["mean_normal_stress_Pa"] = st.mean_stress_Pa;
  result["applied_pressure_Pa"] = c.pressure_Pa;
  result["normal_stress_ratio"] = st.mean_stress_Pa / c.pressure_Pa;
  result["particles_in_contact"] = mean_of(s.contacts, st.first, ns);
  result["wear_coefficient_m3_J"] = shear_law ? mw.wear_model.volume_per_shear_work_m3_J
                                              : mw.wear_model.archard_k / mw.wear_model.hardness_Pa;
  result["physical_wear_coefficient_m3_J"] = k_physical;
  result["acceleration_factor"] = c.acceleration;
  result["wear_applications"] = mw.wear.applications;
  result["wear_deforms_mesh"] = c.deform_mesh;
  result["pin_min_normal_alignment"] = min_alignment;  // min over triangles of n . n_reference (1 = unworn)
  result["pin_mesh_non_inverted"] = min_alignment > 0;
  json predicted, measured, distances;
  for (int k = 0; k < 4; ++k) {
    // Negative = mass loss. Physical k, steady rate: no run-in, no embedded regolith (lab gains mass early).
    predicted[kRunLabels[k]] = -1000.0 * rho_pin * volume_rate_full_m3_m * c.run_distances_m[k];
    measured[kRunLabels[k]] = std::isnan(c.measured_g[k]) ? json() : json(c.measured_g[k]);  // null: not measured
    distances[kRunLabels[k]] = c.run_distances_m[k];
  }
  result["predicted_mass_change_g"] = predicted;
  result["measured_mass_change_g"] = measured;
  result["predicted_mass_change_between_runs_g"] = between_runs(predicted);
  result["measured_mass_change_between_runs_g"] = between_runs(measured);
  json wear_displacement;
  for (int k = 0; k < 4; ++k)  // physical wear depth of the full pin; positive = towards the disc (the lab's wear reading)
    wear_displacement[kRunLabels[k]] = volume_rate_full_m3_m / cell.full_area_m2 * c.run_distances_m[k];
  result["predicted_wear_displacement_m"] = wear_displacement;
  result["rolling_work_J"] = s.rolling_work_J.back();
  result["rolling_work_rate_J_per_m"] = {{"slice", st.rolling_fit.slope}, {"full_pin", st.rolling_fit.slope * scale_full}};
  result["wear_work_rate_J_per_m"] = {{"slice", st.archard_fit.slope}, {"full_pin", st.archard_fit.slope * scale_full}};
  result["wear_counts_rolling_work"] = shear_law && c.wear_physical.count_rolling_work;
  result["work_fractions"] = work_fractions(st);
  result["friction_work_fraction"] = result["work_fractions"]["wear_work"];
  result["cof_peak"] = cof_peak(s);
  result["measured_simulant"] = c.simulant;
  result["measured_source"] = c.lab_source;
  result["run_distances_m"] = distances;
  const bool steady = st.drift <= c.max_cof_drift && st.shear_fit.r2 >= kSteadyWorkFitMinR2;
  const bool small = depth_ratio <= c.max_depth_over_radius;
  result["extrapolation_validity"] = {
      {"steady_state_reached", steady},
      {"cof_third_quarter", st.cof_q3},
      {"cof_fourth_quarter", st.cof_q4},
      {"cof_relative_drift", st.drift},
      {"max_cof_drift", c.max_cof_drift},
      {"shear_work_linear_fit_r2", st.shear_fit.r2},
      {"geometry_change_small", small},
      {"max_depth_over_min_radius", depth_ratio},
      {"max_depth_over_radius_allowed", c.max_depth_over_radius},
      {"extrapolation_factor_to_longest_run", c.run_distances_m[3] / std::max(distance, 1e-12)},
      {"holds", steady && small}};
  result["time_series"] = {{"sliding_distance_m", s.distance_m},   {"cof", s.cof},
                           {"pin_displacement_m", s.displacement_m}, {"shear_work_J", s.shear_work_J},
                           {"rolling_work_J", s.rolling_work_J},
                           {"wear_volume_m3", s.wear_volume_m3},     {"wear_depth_mean_m", s.depth_m},
                           {"particles_in_contact", s.contacts}};
  if (!ctx.output_dir.empty()) write_files(ctx.output_dir, sys, cell, c, s);
  return result;
}

}  // namespace regocal::pin_on_disc
