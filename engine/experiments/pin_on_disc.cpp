// Experiment `pin_on_disc`: the virtual twin of the lab tribometer (seed 3.1.4-3.1.6, 4.4.3).
//
// Geometry (x = sliding direction, z up, docs/pin_on_disc.md has a sketch):
//  - the disc is a plane at z = 0 whose surface slides at (v, 0, 0); the geometry does not move;
//  - the pin is a slice of the 8 x 8 mm PTFE pin: a load-controlled mesh (worn bottom face over
//    [0, L] x [0, W], leading face at x = 0) pressed down with p L W through a linear dashpot
//    (seed 4.4.3: 100 N s/m) and free only in z;
//  - frictionless planes at y = 0 and y = W close the slice (as the seed did), a frictionless plane
//    at x = -L_feed closes the feed zone upstream of the pin;
//  - the simulant lies on the disc under and ahead of the pin. The disc drags it under the pin
//    (Couette flow in the gap), it leaves at the trailing edge and is fed back upstream (dropped
//    onto the feed bed), so the supply never runs out and the count stays fixed. A closed box
//    would force a counter-flow along the pin (mass conservation), which reverses the friction on
//    it; periodic boundaries would need ghost contacts in System (the seed also found them unstable).
// Stages: settle (gravity + pin load, disc at rest) until the pin and the particles are at rest;
// slide (disc moving) for a sliding distance, wear applied every N steps, series sampled per
// sample interval. Wear is accelerated by A (k_run = A k, seed 4.4.3 "accelerated wear"); the
// physical mass change is extrapolated from the steady Archard-work rate with the physical k.
#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>

#include "engine/experiments/experiment.hpp"
#include "engine/experiments/pin_on_disc_mesh.hpp"
#include "engine/experiments/stage_runner.hpp"
#include "engine/io/mesh_vtk.hpp"
#include "engine/io/particle_output.hpp"
#include "engine/io/svg_plot.hpp"
#include "engine/particles/insertion.hpp"
#include "engine/system/simulation_setup.hpp"
#include "engine/wear/wear_map_svg.hpp"

namespace regocal {

namespace {

const char* const kRunLabels[4] = {"R2", "R6", "R15", "R30"};

struct PinOnDiscConfig {
  SimulationSetup setup;
  // pin
  int pin_material = 0;
  double pressure_Pa = 0, length_m = 0, full_width_m = 0, height_m = 0;
  double slice_width_diameters = 0, front_height_diameters = 0, triangle_size_diameters = 0, lead_angle_deg = 90;
  double dashpot_N_s_m = 0, mass_kg = 0;  // mass 0 = slice mass
  // disc and cell
  int disc_material = 0, side_wall_material = 0;
  double sliding_speed_m_s = 0, layer_thickness_diameters = 0, feed_length_diameters = 0, packing_fraction = 0;
  // wear
  WearModel wear_physical;
  double acceleration = 1;
  long apply_every_steps = 100;
  // false: wear volume and depth are booked per triangle but the vertices stay put, so the run's
  // trajectory does not depend on k (the mass change is then exactly linear in k, eq. 2.41).
  bool deform_mesh = true;
  // stages
  double settle_min_s = 0, settle_max_s = 0, settle_pin_speed_m_s = 0, settle_ke_J = 0;
  double slide_distance_m = 0, sample_interval_m = 0, steady_from_fraction = 0.5;
  double max_cof_drift = 0.1, max_depth_over_radius = 0.05;
  long recirculate_every_steps = 50;
  // lab data (Tables 4.1 / 4.5) for the side-by-side comparison
  std::string simulant, lab_source;
  std::vector<double> run_distances_m;
  double measured_g[4] = {0, 0, 0, 0};
};

PinOnDiscConfig read(const json& config, json* resolved) {
  FieldReader root(config, "", resolved);
  root.text("experiment");
  PinOnDiscConfig c;
  // particles.count is derived from the layer (cell.*), so a given count would be ignored: refuse it.
  if (config.contains("particles") && config["particles"].is_object() && config["particles"].contains("count"))
    throw ConfigError("particles.count", "is derived from cell.layer_thickness_diameters for pin_on_disc; remove it");
  c.setup = read_simulation_setup(root, 1);
  if (resolved && resolved->contains("particles")) (*resolved)["particles"].erase("count");
  const MaterialTable& mt = c.setup.materials;

  FieldReader pin = root.object("pin");
  c.pin_material = mt.index(pin.text("material"), pin.path_of("material"));
  // Lab: 0.2 MPa (Table 3.5). Below 1 kPa gravity dominates the layer, above 10 MPa PTFE yields.
  c.pressure_Pa = pin.number("pressure_Pa", closed(1e3, 1e7), 2e5);
  c.length_m = pin.number("length_m", closed(1e-3, 0.05), 0.008);
  c.full_width_m = pin.number("full_width_m", closed(1e-3, 0.05), 0.008);
  c.height_m = pin.number("height_m", closed(1e-3, 0.05), 0.008);
  c.slice_width_diameters = pin.number("slice_width_diameters", closed(2.0, 200.0), 4.0);
  c.front_height_diameters = pin.number("front_height_diameters", closed(2.0, 200.0), 10.0);
  c.triangle_size_diameters = pin.number("triangle_size_diameters", closed(0.2, 5.0), 1.0);
  // Angle of the leading face to the disc: 90 = square edge (the lab pin); a chamfer is meant to
  // drag simulant into a converging gap (docs/pin_on_disc.md: not yet stable, a particle got
  // through the chamfer edge in the one run tried).
  c.lead_angle_deg = pin.number("leading_face_angle_deg", closed(15.0, 90.0), 90.0);
  c.dashpot_N_s_m = pin.number("dashpot_N_s_m", closed(0.0, 1e6), 100.0);
  c.mass_kg = pin.number("mass_kg", closed(0.0, 100.0), 0.0);
  pin.finish();

  FieldReader disc = root.object("disc");
  c.disc_material = mt.index(disc.text("material"), disc.path_of("material"));
  c.sliding_speed_m_s = disc.number("sliding_speed_m_s", positive(10.0), 0.1);
  disc.finish();

  FieldReader cell = root.object("cell");
  c.side_wall_material = mt.index(cell.text("side_wall_material"), cell.path_of("side_wall_material"));
  c.layer_thickness_diameters = cell.number("layer_thickness_diameters", closed(1.0, 50.0), 4.0);
  c.feed_length_diameters = cell.number("feed_length_diameters", closed(2.0, 200.0), 8.0);
  c.packing_fraction = cell.number("packing_fraction", closed(0.3, 0.74), 0.6);
  cell.finish();

  FieldReader wear = root.object("wear");
  c.wear_physical = read_wear_model(wear);
  c.acceleration = wear.number("acceleration_factor", closed(1.0, 1e9), 1.0);
  c.apply_every_steps = wear.integer("apply_every_steps", 1, 10000000, 100);
  c.deform_mesh = wear.boolean("deform_mesh", true);
  wear.finish();

  FieldReader settle = root.object_or_empty("settle");
  c.settle_min_s = settle.number("min_time_s", closed(0.0, 10.0), 0.01);
  c.settle_max_s = settle.number("max_time_s", positive(10.0), 0.2);
  c.settle_pin_speed_m_s = settle.number("pin_speed_m_s", positive(1.0), 2e-3);
  c.settle_ke_J = settle.number("kinetic_energy_per_particle_J", positive(1.0), 1e-11);
  settle.finish();

  FieldReader slide = root.object_or_empty("slide");
  c.slide_distance_m = slide.number("distance_m", positive(10.0), 0.01);
  c.sample_interval_m = slide.number("sample_interval_m", positive(c.slide_distance_m), c.slide_distance_m / 40);
  c.steady_from_fraction = slide.number("steady_from_fraction", closed(0.0, 0.9), 0.5);
  c.max_cof_drift = slide.number("max_cof_drift", positive(10.0), 0.1);
  c.max_depth_over_radius = slide.number("max_depth_over_radius", positive(1.0), 0.05);
  c.recirculate_every_steps = slide.integer("recirculate_every_steps", 1, 1000000, 50);
  // The steady-state read-outs need >= 4 samples beyond steady_from_fraction: refuse such a config
  // before simulating, not after (the run checks the exact count again at the end).
  const double steady_samples = (1.0 - c.steady_from_fraction) * c.slide_distance_m / c.sample_interval_m;
  if (steady_samples < 4.0)
    slide.fail("sample_interval_m", "gives " + std::to_string(steady_samples) +
                                        " samples in the steady part (need >= 4): use at most (1 - steady_from_fraction) "
                                        "x distance_m / 4 = " +
                                        std::to_string((1.0 - c.steady_from_fraction) * c.slide_distance_m / 4.0) + " m");
  slide.finish();

  FieldReader lab = root.object("lab");
  c.simulant = lab.text("simulant");
  c.lab_source = lab.text("source");
  c.run_distances_m = lab.numbers("run_distances_m", positive(1e6), 4, 4);
  FieldReader measured = lab.object("measured_mass_change_g");
  for (int k = 0; k < 4; ++k) c.measured_g[k] = measured.number(kRunLabels[k], closed(-100.0, 100.0));
  measured.finish();
  lab.finish();
  root.finish();
  return c;
}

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

struct Series {
  std::vector<double> distance_m, cof, displacement_m, shear_work_J, archard_work_J, wear_volume_m3, depth_m,
      contacts, fx_sum_N, fz_sum_N, steps;
};

json run(const json& resolved, const RunContext& ctx) {
  PinOnDiscConfig c = read(resolved, nullptr);
  SystemSettings settings = c.setup.settings;
  settings.threads = ctx.threads;
  System sys(c.setup.materials, settings);
  const SizeDistribution& sizes = c.setup.particles.sizes;
  const double r_ref = std::cbrt(sizes.mean_cubed_radius_m3());
  const double d_ref = 2 * r_ref, r_max = sizes.max_radius_m(), r_min = sizes.min_radius_m();
  const double L = c.length_m, W = c.slice_width_diameters * d_ref;
  const double feed = c.feed_length_diameters * d_ref, h_layer = c.layer_thickness_diameters * d_ref;
  const double face_area = L * W, full_area = L * c.full_width_m;
  if (W > c.full_width_m) throw ConfigError("pin.slice_width_diameters", "the slice is wider than pin.full_width_m");
  if (W < 2.5 * r_max) throw ConfigError("pin.slice_width_diameters", "the slice must be wider than 1.25 of the largest particle diameter");

  // Particles: enough for the target layer thickness over pin + feed zone at the packing fraction.
  // Random insertion jams near 0.3, so they go into a region 2.2x the layer thickness and settle.
  const double v_mean = 4.0 / 3.0 * M_PI * sizes.mean_cubed_radius_m3();
  const long count = std::max<long>(1, std::lround(c.packing_fraction * h_layer * (L + feed) * W / v_mean));
  const double fill_top = 2.2 * h_layer + 2 * r_max;
  insert_particles(sys.particles(), InsertionRegion::box({-feed, 0, 0}, {L, W, fill_top}), count, sizes,
                   c.setup.particles.material, c.setup.particles.density_kg_m3, c.setup.seed, "cell.layer_thickness_diameters");

  // Walls. Plane 0 is the disc.
  auto plane = [&](const char* name, int material, Vec3 point, Vec3 normal, bool measure) {
    PlaneWall w;
    w.name = name;
    w.material = material;
    w.point_m = point;
    w.normal = normal;
    w.measure_force = measure;
    return sys.add_plane(w);
  };
  const int disc = plane("disc", c.disc_material, {0, 0, 0}, {0, 0, 1}, true);
  plane("side_y_min", c.side_wall_material, {0, 0, 0}, {0, 1, 0}, false);
  plane("side_y_max", c.side_wall_material, {0, W, 0}, {0, -1, 0}, false);
  plane("feed_end", c.side_wall_material, {-feed, 0, 0}, {1, 0, 0}, false);
  // While the layer settles under the load nothing feeds it, so a weak layer would be squeezed out
  // at the open trailing end: a frictionless wall holds it there and is moved away when the disc starts.
  const int trailing = plane("settle_trailing_end", c.side_wall_material, {L, 0, 0}, {-1, 0, 0}, false);

  const double tri = c.triangle_size_diameters * d_ref;
  const int nx = std::max(1, static_cast<int>(std::lround(L / tri)));
  const int ny = std::max(1, static_cast<int>(std::lround(W / tri)));
  const double front_h = std::min(c.height_m, c.front_height_diameters * d_ref);
  const int nz = std::max(1, static_cast<int>(std::lround(front_h / tri)));
  const double pin_z0 = fill_top + 0.1 * d_ref;
  MeshWall pin;
  const double lead_run = front_h / std::tan(c.lead_angle_deg * M_PI / 180.0);
  if (lead_run > 0.9 * feed) throw ConfigError("cell.feed_length_diameters", "the feed zone must be longer than the pin's chamfer (pin.front_height_diameters / tan(pin.leading_face_angle_deg))");
  pin.mesh = make_pin_mesh(L, W, front_h, c.lead_angle_deg >= 90.0 ? 0.0 : lead_run, pin_z0, nx, ny, nz, "pin");
  pin.mesh.material = c.setup.materials.material(c.pin_material).name;
  pin.material = c.pin_material;
  pin.one_sided = true;
  pin.load_controlled = true;
  pin.applied_force_z_N = -c.pressure_Pa * face_area;
  pin.dashpot_N_s_m = c.dashpot_N_s_m;
  const double slice_mass = c.setup.materials.material(c.pin_material).density_kg_m3 * L * W * c.height_m;
  pin.mass_kg = c.mass_kg > 0 ? c.mass_kg : slice_mass;
  pin.gravity_on_mesh = false;  // the lab load is the dead weight + lever: all of it is in p A
  const int pin_index = sys.add_mesh(std::move(pin));
  sys.validate_pairs();
  // The pin must never touch the disc (checked below); the pair is still required so a config
  // states what would meet if the layer were squeezed out.
  sys.materials().require_pair(c.pin_material, c.disc_material);

  MeshWall& mw = sys.mesh(pin_index);
  const double dt = settings.time_step_s;
  auto pin_bottom_z = [&] { return pin_z0 + mw.mesh.offset_m.z; };
  auto check_geometry = [&] {
    if (pin_bottom_z() < 0.5 * r_min)
      throw SimulationError("step " + std::to_string(sys.step_count()) +
                            ": the pin reached the disc (the layer was squeezed out; PTFE-steel contact is not modelled): "
                            "raise cell.layer_thickness_diameters or lower pin.pressure_Pa");
  };

  // ---- fill: the loose insertion falls onto the disc under gravity, the pin held above it ----
  mw.load_controlled = false;
  StageSpec fill;
  fill.name = "fill";
  fill.min_time_s = c.settle_min_s;
  fill.max_time_s = c.settle_max_s;
  fill.threshold = c.settle_ke_J;
  fill.value = [&] { return kinetic_energy_per_particle_J(sys); };
  fill.progress_begin = 0.0;
  fill.progress_end = 0.1;
  StageReport fill_report = run_stage(sys, fill, ctx, c.setup.output.interval_s);
  // Lower the pin onto the highest particle under it (a rigid translation), then load it.
  double top = 0;
  for (std::size_t i = 0; i < sys.particles().size(); ++i) {
    const Vec3& x = sys.particles().position_m[i];
    if (x.x > -sys.particles().radius_m[i] && x.x < L + sys.particles().radius_m[i])
      top = std::max(top, x.z + sys.particles().radius_m[i]);
  }
  mw.mesh.translate({0, 0, top + 0.02 * d_ref - pin_bottom_z()});
  mw.load_controlled = true;

  // ---- settle under the load ----
  StageSpec settle;
  settle.name = "settle";
  settle.min_time_s = c.settle_min_s;
  settle.max_time_s = c.settle_max_s;
  settle.threshold = c.settle_pin_speed_m_s;
  settle.value = [&] { return std::abs(mw.mesh.velocity_m_s.z); };
  settle.done = [&] { return kinetic_energy_per_particle_J(sys) < c.settle_ke_J; };
  settle.every_step = check_geometry;
  settle.progress_begin = 0.1;
  settle.progress_end = 0.25;
  StageReport settle_report = run_stage(sys, settle, ctx, c.setup.output.interval_s);
  const double settled_gap_m = pin_bottom_z();

  // ---- slide ----
  mw.wear_model = c.wear_physical;
  mw.wear_model.volume_per_shear_work_m3_J *= c.acceleration;
  mw.wear_model.archard_k *= c.acceleration;
  mw.wear = WearState(mw.mesh);
  mw.wear_enabled = true;
  sys.plane(disc).surface_velocity_m_s = {c.sliding_speed_m_s, 0, 0};
  sys.plane(trailing).point_m = {L + 1.0, 0, 0};  // out of reach: the trailing end is open while sliding
  const double disp0 = mw.displacement_z_m, t0 = sys.time_s();
  const bool shear_law = c.wear_physical.law == WearLaw::ShearWork;
  const double k_physical = shear_law ? c.wear_physical.volume_per_shear_work_m3_J
                                      : c.wear_physical.archard_k / c.wear_physical.hardness_Pa;

  std::mt19937_64 rng(c.setup.seed * 0x9E3779B97F4A7C15ULL + 17);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  long recirculated = 0, thrown_over = 0;
  // Particles past the trailing edge are dropped back onto the feed bed near its upstream end,
  // above every particle they could touch (no overlap by construction), moving with the disc.
  auto recirculate = [&] {
    Particles& p = sys.particles();
    const double x_out = L + 2 * d_ref;
    const double z_over = pin_bottom_z() + 0.5 * front_h;
    for (std::size_t i = 0; i < p.size(); ++i) {
      // Past the trailing edge, or thrown over the chamfer onto the pin (its top is not modelled).
      const bool over = p.position_m[i].x > 0 && p.position_m[i].z > z_over;
      if (p.position_m[i].x < x_out && !over) continue;
      if (over) ++thrown_over;
      const double r = p.radius_m[i];
      const double x = -feed + r + 0.5 * d_ref * unit(rng);
      const double y = r + (W - 2 * r) * unit(rng);
      double z = r;
      for (std::size_t j = 0; j < p.size(); ++j) {
        if (j == i) continue;
        const double dx = p.position_m[j].x - x, dy = p.position_m[j].y - y, reach = r + p.radius_m[j];
        if (dx * dx + dy * dy < reach * reach) z = std::max(z, p.position_m[j].z + reach);
      }
      p.position_m[i] = {x, y, z + 0.01 * r};
      p.velocity_m_s[i] = {c.sliding_speed_m_s, 0, 0};
      p.angular_velocity_rad_s[i] = {};
      ++recirculated;
    }
  };
  auto check_inside_pin = [&] {
    const Particles& p = sys.particles();
    const double zb = pin_bottom_z();
    for (std::size_t i = 0; i < p.size(); ++i) {
      const Vec3& x = p.position_m[i];
      if (x.x > 0 && x.x < L && x.z > zb + 0.5 * p.radius_m[i] && x.z < zb + 0.5 * front_h)
        throw BlowUpError("step " + std::to_string(sys.step_count()) + ": particle id " + std::to_string(p.id[i]) +
                              " at (" + std::to_string(x.x) + ", " + std::to_string(x.y) + ", " + std::to_string(x.z) + ") m, pin bottom at " + std::to_string(zb) + " m, got through the pin's face (too fast for the time step or too large an overlap)");
    }
  };
  auto total = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s;
  };
  auto face_volume = [&] {
    double s = 0;
    for (int t = 0; t < mw.mesh.triangle_count(); ++t)
      if (is_pin_face_triangle(t, nx, ny)) s += mw.wear.wear_volume_m3[t];
    return s;
  };
  auto wear_now = [&] {
    try {
      apply_wear(mw.mesh, mw.wear, mw.wear_model, c.deform_mesh);
    } catch (const std::runtime_error& e) {
      throw SimulationError(std::string(e.what()) + " (wear.acceleration_factor = " + std::to_string(c.acceleration) +
                            ", wear.apply_every_steps = " + std::to_string(c.apply_every_steps) + ")");
    }
  };

  Series s;
  double fx_acc = 0, fz_acc = 0, steps_acc = 0;
  long slide_steps = 0;
  const long sample_steps = std::max<long>(1, std::lround(c.sample_interval_m / (c.sliding_speed_m_s * dt)));
  auto sample = [&] {
    s.distance_m.push_back(c.sliding_speed_m_s * (sys.time_s() - t0));
    s.cof.push_back(fz_acc > 0 ? std::abs(fx_acc) / fz_acc : 0.0);
    s.displacement_m.push_back(mw.displacement_z_m - disp0);
    s.shear_work_J.push_back(total(mw.wear.shear_work_J));
    s.archard_work_J.push_back(shear_law ? s.shear_work_J.back() : total(mw.wear.force_sliding_J));
    s.wear_volume_m3.push_back(total(mw.wear.wear_volume_m3));
    s.depth_m.push_back(face_volume() / face_area);
    s.contacts.push_back(mw.contact_count);
    s.fx_sum_N.push_back(fx_acc);
    s.fz_sum_N.push_back(fz_acc);
    s.steps.push_back(steps_acc);
    fx_acc = fz_acc = steps_acc = 0;
  };
  sample();  // s = 0

  StageSpec slide;
  slide.name = "slide";
  slide.max_time_s = c.slide_distance_m / c.sliding_speed_m_s;
  slide.every_step = [&] {
    ++slide_steps;
    fx_acc += mw.contact_force_N.x;
    fz_acc += mw.contact_force_N.z;
    steps_acc += 1;
    check_geometry();
    if (slide_steps % c.apply_every_steps == 0) wear_now();
    if (slide_steps % c.recirculate_every_steps == 0) {
      recirculate();
      check_inside_pin();
    }
    if (slide_steps % sample_steps == 0) {
      wear_now();  // all work up to the sample becomes volume, so the series is exact at the samples
      sample();
    }
  };
  slide.progress_begin = 0.25;
  slide.progress_end = 1.0;
  StageReport slide_report = run_stage(sys, slide, ctx, c.setup.output.interval_s);
  wear_now();
  if (steps_acc > 0) sample();
  const std::size_t ns = s.distance_m.size();
  const double distance = s.distance_m.back();

  // ---- steady part: samples at or beyond steady_from_fraction of the distance ----
  std::size_t first = 0;
  while (first < ns && s.distance_m[first] < c.steady_from_fraction * distance) ++first;
  if (ns - first < 4)
    throw ConfigError("slide.sample_interval_m", "gives fewer than 4 samples in the steady part; lower it or raise slide.distance_m");
  double fx_steady = 0, fz_steady = 0, n_steady = 0;
  for (std::size_t i = first + 1; i < ns; ++i) fx_steady += s.fx_sum_N[i], fz_steady += s.fz_sum_N[i], n_steady += s.steps[i];
  // cof_steady: |sum F_x| / sum F_z of the particles on the pin over every step of the steady part.
  const double cof_steady = fz_steady > 0 ? std::abs(fx_steady) / fz_steady : 0.0;
  const double mean_stress = n_steady > 0 ? fz_steady / n_steady / face_area : 0.0;
  std::vector<double> xs(s.distance_m.begin() + first, s.distance_m.end());
  std::vector<double> ws(s.shear_work_J.begin() + first, s.shear_work_J.end());
  std::vector<double> as(s.archard_work_J.begin() + first, s.archard_work_J.end());
  const Fit shear_fit = linear_fit(xs, ws), archard_fit = linear_fit(xs, as);
  const double scale_full = full_area / face_area;
  const double shear_rate_full = shear_fit.slope * scale_full;
  // Physical volume per sliding metre of the full pin: eq. 2.41 (or 3.16) with the physical k.
  const double volume_rate_full_m3_m = k_physical * archard_fit.slope * scale_full;
  const double rho_pin = c.setup.materials.material(c.pin_material).density_kg_m3;
  // cof drift: third vs fourth quarter of the run (both inside the steady half by default).
  std::size_t q3 = 0, q4 = 0;
  while (q3 < ns && s.distance_m[q3] < 0.5 * distance) ++q3;
  while (q4 < ns && s.distance_m[q4] < 0.75 * distance) ++q4;
  auto window_cof = [&](std::size_t a, std::size_t b) {
    double fx = 0, fz = 0;
    for (std::size_t i = std::max<std::size_t>(a, 1); i < b; ++i) fx += s.fx_sum_N[i], fz += s.fz_sum_N[i];
    return fz > 0 ? std::abs(fx) / fz : 0.0;
  };
  const double cof_q3 = window_cof(q3 + 1, q4 + 1), cof_q4 = window_cof(q4 + 1, ns);
  const double drift = cof_steady > 0 ? std::abs(cof_q4 - cof_q3) / cof_steady : INFINITY;
  const WearSummary summary = summarize_wear(mw.mesh, mw.wear, face_area);
  const double depth_ratio = summary.max_vertex_depth_m / r_min;
  double min_alignment = 1;
  for (int t = 0; t < mw.mesh.triangle_count(); ++t)
    min_alignment = std::min(min_alignment, dot(mw.mesh.normals[t], mw.mesh.reference_normals[t]));

  json result;
  result["particles"] = sys.particles().size();
  result["steps"] = sys.step_count();
  result["simulated_s"] = sys.time_s();
  result["time_step_s"] = dt;
  result["rayleigh_time_step_s"] = c.setup.rayleigh_step_s;
  result["stages"] = json::array({fill_report.to_json(), settle_report.to_json(), slide_report.to_json()});
  result["particle_reference_diameter_m"] = d_ref;
  result["slice_width_m"] = W;
  result["slice_face_area_m2"] = face_area;
  result["full_face_area_m2"] = full_area;
  result["pin_mass_kg"] = mw.mass_kg;
  result["pin_triangles"] = mw.mesh.triangle_count();
  result["settled_gap_m"] = settled_gap_m;
  result["final_gap_m"] = pin_bottom_z();
  result["recirculated_particles"] = recirculated;
  result["particles_thrown_over_pin"] = thrown_over;
  result["sliding_distance_m"] = distance;
  result["cof_steady"] = cof_steady;
  result["shear_work_J"] = s.shear_work_J.back();
  result["shear_work_rate_J_per_m"] = {{"slice", shear_fit.slope}, {"full_pin", shear_rate_full}, {"fit_r2", shear_fit.r2}};
  result["wear_volume_m3"] = s.wear_volume_m3.back();
  result["wear_volume_face_m3"] = face_volume();
  result["wear_depth_mean_m"] = s.depth_m.back();
  result["wear_depth_max_m"] = summary.max_vertex_depth_m;
  result["pin_displacement_m"] = s.displacement_m.back();
  result["mean_normal_stress_Pa"] = mean_stress;
  result["applied_pressure_Pa"] = c.pressure_Pa;
  result["normal_stress_ratio"] = mean_stress / c.pressure_Pa;
  result["particles_in_contact"] = mean_of(s.contacts, first, ns);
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
    measured[kRunLabels[k]] = c.measured_g[k];
    distances[kRunLabels[k]] = c.run_distances_m[k];
  }
  result["predicted_mass_change_g"] = predicted;
  result["measured_mass_change_g"] = measured;
  result["measured_simulant"] = c.simulant;
  result["measured_source"] = c.lab_source;
  result["run_distances_m"] = distances;
  const bool steady = drift <= c.max_cof_drift && shear_fit.r2 >= 0.99;
  const bool small = depth_ratio <= c.max_depth_over_radius;
  result["extrapolation_validity"] = {
      {"steady_state_reached", steady},
      {"cof_third_quarter", cof_q3},
      {"cof_fourth_quarter", cof_q4},
      {"cof_relative_drift", drift},
      {"max_cof_drift", c.max_cof_drift},
      {"shear_work_linear_fit_r2", shear_fit.r2},
      {"geometry_change_small", small},
      {"max_depth_over_min_radius", depth_ratio},
      {"max_depth_over_radius_allowed", c.max_depth_over_radius},
      {"extrapolation_factor_to_longest_run", c.run_distances_m[3] / std::max(distance, 1e-12)},
      {"holds", steady && small}};
  result["time_series"] = {{"sliding_distance_m", s.distance_m},   {"cof", s.cof},
                           {"pin_displacement_m", s.displacement_m}, {"shear_work_J", s.shear_work_J},
                           {"wear_volume_m3", s.wear_volume_m3},     {"wear_depth_mean_m", s.depth_m},
                           {"particles_in_contact", s.contacts}};

  if (!ctx.output_dir.empty()) {
    const std::string& dir = ctx.output_dir;
    std::ostringstream csv;
    csv.precision(10);
    csv << "sliding_distance_m,cof,pin_displacement_m,shear_work_J,wear_volume_m3,wear_depth_mean_m,particles_in_contact\n";
    for (std::size_t i = 0; i < ns; ++i)
      csv << s.distance_m[i] << ',' << s.cof[i] << ',' << s.displacement_m[i] << ',' << s.shear_work_J[i] << ','
          << s.wear_volume_m3[i] << ',' << s.depth_m[i] << ',' << s.contacts[i] << '\n';
    write_text_file(dir + "/time_series.csv", csv.str());
    auto plot = [&](const std::string& file, const std::string& title, const std::string& ylabel,
                    const std::vector<double>& y, std::size_t from) {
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
      write_walls_vtk(dir + "/walls.vtk", sys.planes(), sys.cylinders(), L + feed);
    }
    if (c.setup.output.csv) write_particles_csv(dir + "/particles.csv", sys.particles());
  }
  return result;
}

}  // namespace

const Experiment& pin_on_disc_experiment() {
  static const Experiment e{"pin_on_disc", "a load-controlled PTFE pin slice worn by simulant dragged under it by a sliding disc",
                            resolve_by_reading<read>, run};
  return e;
}

}  // namespace regocal

