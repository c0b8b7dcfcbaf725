// The stages of experiment `pin_on_disc`: fill (the loose insertion falls onto the disc, the pin
// held above), the pin lowered onto the layer and loaded, settle (disc at rest) and slide (disc
// moving, wear on, simulant recirculated, the series sampled). docs/pin_on_disc.md, "Stages".
#include <algorithm>
#include <cmath>
#include <random>

#include "engine/experiments/pin_on_disc_parts.hpp"

namespace regocal::pin_on_disc {

namespace {

// The pin is lowered to this gap (in reference diameters) above the highest grain under it.
constexpr double kLoweringGapDiameters = 0.02;
// A grain this far (in reference diameters) beyond the trailing edge has left the pin.
constexpr double kExitDistanceDiameters = 2.0;
// A recirculated grain is dropped this far (in its radius) above the grain it would touch.
constexpr double kDropClearanceRadii = 0.01;

void check_geometry(const System& sys, const PinCell& cell) {
  if (cell.pin_bottom_z(sys) < 0.5 * cell.r_min_m)
    throw SimulationError("step " + std::to_string(sys.step_count()) +
                          ": the pin reached the disc (the layer was squeezed out; PTFE-steel contact is not modelled): "
                          "raise cell.layer_thickness_diameters or lower pin.pressure_Pa");
}

double total(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s;
}

// The slide stage's per-step work: force sums, wear applications, recirculation, samples.
class SlideLoop {
 public:
  SlideLoop(System& sys, const PinCell& cell, const PinOnDiscConfig& c, StagesOutcome& out)
      : sys_(sys), cell_(cell), c_(c), out_(out), mw_(sys.mesh(cell.pin_mesh)),
        rng_(c.setup.seed * 0x9E3779B97F4A7C15ULL + 17),
        shear_law_(c.wear_physical.law == WearLaw::ShearWork),
        sample_steps_(std::max<long>(1, std::lround(c.sample_interval_m / (c.sliding_speed_m_s * sys.settings().time_step_s)))) {
    disp0_ = mw_.displacement_z_m;
    t0_ = sys.time_s();
  }

  void every_step() {
    ++slide_steps_;
    fx_acc_ += mw_.contact_force_N.x;
    fz_acc_ += mw_.contact_force_N.z;
    steps_acc_ += 1;
    check_geometry(sys_, cell_);
    if (slide_steps_ % c_.apply_every_steps == 0) wear_now();
    if (slide_steps_ % c_.recirculate_every_steps == 0) {
      recirculate();
      check_inside_pin();
    }
    if (slide_steps_ % sample_steps_ == 0) {
      wear_now();  // all work up to the sample becomes volume, so the series is exact at the samples
      sample();
    }
  }

  void sample() {
    Series& s = out_.series;
    s.distance_m.push_back(c_.sliding_speed_m_s * (sys_.time_s() - t0_));
    s.cof.push_back(fz_acc_ > 0 ? std::abs(fx_acc_) / fz_acc_ : 0.0);
    s.displacement_m.push_back(mw_.displacement_z_m - disp0_);
    s.shear_work_J.push_back(total(mw_.wear.shear_work_J));
    s.rolling_work_J.push_back(total(mw_.wear.rolling_work_J));
    const double rolling = c_.wear_physical.count_rolling_work ? s.rolling_work_J.back() : 0.0;
    s.archard_work_J.push_back(shear_law_ ? s.shear_work_J.back() + rolling : total(mw_.wear.force_sliding_J));
    s.wear_volume_m3.push_back(total(mw_.wear.wear_volume_m3));
    s.depth_m.push_back(face_volume_m3(mw_, cell_) / cell_.face_area_m2);
    s.contacts.push_back(mw_.contact_count);
    s.fx_sum_N.push_back(fx_acc_);
    s.fz_sum_N.push_back(fz_acc_);
    s.steps.push_back(steps_acc_);
    fx_acc_ = fz_acc_ = steps_acc_ = 0;
  }

  // The end of the stage: the remaining work becomes volume, a partial sample closes the series.
  void finish() {
    wear_now();
    if (steps_acc_ > 0) sample();
  }

  void wear_now() {
    try {
      apply_wear(mw_.mesh, mw_.wear, mw_.wear_model, c_.deform_mesh);
    } catch (const std::runtime_error& e) {
      throw SimulationError(std::string(e.what()) + " (wear.acceleration_factor = " + std::to_string(c_.acceleration) +
                            ", wear.apply_every_steps = " + std::to_string(c_.apply_every_steps) + ")");
    }
  }

 private:
  // Particles past the trailing edge are dropped back onto the feed bed near its upstream end,
  // above every particle they could touch (no overlap by construction), moving with the disc.
  void recirculate() {
    Particles& p = sys_.particles();
    const double d_ref = cell_.d_ref_m, W = cell_.slice_width_m, feed = cell_.feed_length_m;
    const double x_out = c_.length_m + kExitDistanceDiameters * d_ref;
    const double z_over = cell_.pin_bottom_z(sys_) + 0.5 * cell_.front_height_m;
    for (std::size_t i = 0; i < p.size(); ++i) {
      // Past the trailing edge, or thrown over the chamfer onto the pin (its top is not modelled).
      const bool over = p.position_m[i].x > 0 && p.position_m[i].z > z_over;
      if (p.position_m[i].x < x_out && !over) continue;
      if (over) ++out_.thrown_over;
      const double r = p.radius_m[i];
      const double x = -feed + r + 0.5 * d_ref * unit_(rng_);
      const double y = r + (W - 2 * r) * unit_(rng_);
      double z = r;
      for (std::size_t j = 0; j < p.size(); ++j) {
        if (j == i) continue;
        const double dx = p.position_m[j].x - x, dy = p.position_m[j].y - y, reach = r + p.radius_m[j];
        if (dx * dx + dy * dy < reach * reach) z = std::max(z, p.position_m[j].z + reach);
      }
      p.position_m[i] = {x, y, z + kDropClearanceRadii * r};
      p.velocity_m_s[i] = {c_.sliding_speed_m_s, 0, 0};
      p.angular_velocity_rad_s[i] = {};
      ++out_.recirculated;
    }
  }

  void check_inside_pin() const {
    const Particles& p = sys_.particles();
    const double zb = cell_.pin_bottom_z(sys_), L = c_.length_m;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const Vec3& x = p.position_m[i];
      if (x.x > 0 && x.x < L && x.z > zb + 0.5 * p.radius_m[i] && x.z < zb + 0.5 * cell_.front_height_m)
        throw BlowUpError("step " + std::to_string(sys_.step_count()) + ": particle id " + std::to_string(p.id[i]) +
                          " at (" + std::to_string(x.x) + ", " + std::to_string(x.y) + ", " + std::to_string(x.z) +
                          ") m, pin bottom at " + std::to_string(zb) +
                          " m, got through the pin's face (too fast for the time step or too large an overlap)");
    }
  }

  System& sys_;
  const PinCell& cell_;
  const PinOnDiscConfig& c_;
  StagesOutcome& out_;
  MeshWall& mw_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> unit_{0.0, 1.0};
  const bool shear_law_;
  const long sample_steps_;
  double disp0_ = 0, t0_ = 0;
  double fx_acc_ = 0, fz_acc_ = 0, steps_acc_ = 0;
  long slide_steps_ = 0;
};

// Lower the pin onto the highest particle under it (a rigid translation), then load it.
void lower_pin(System& sys, const PinCell& cell, const PinOnDiscConfig& c) {
  MeshWall& mw = sys.mesh(cell.pin_mesh);
  double top = 0;
  for (std::size_t i = 0; i < sys.particles().size(); ++i) {
    const Vec3& x = sys.particles().position_m[i];
    if (x.x > -sys.particles().radius_m[i] && x.x < c.length_m + sys.particles().radius_m[i])
      top = std::max(top, x.z + sys.particles().radius_m[i]);
  }
  mw.mesh.translate({0, 0, top + kLoweringGapDiameters * cell.d_ref_m - cell.pin_bottom_z(sys)});
  mw.load_controlled = true;
}

// Wear on (accelerated by A: k_run = A k), the disc moving, the trailing end open.
void start_sliding(System& sys, const PinCell& cell, const PinOnDiscConfig& c) {
  MeshWall& mw = sys.mesh(cell.pin_mesh);
  mw.wear_model = c.wear_physical;
  mw.wear_model.volume_per_shear_work_m3_J *= c.acceleration;
  mw.wear_model.archard_k *= c.acceleration;
  mw.wear = WearState(mw.mesh);
  mw.wear_enabled = true;
  sys.plane(cell.disc_plane).surface_velocity_m_s = {c.sliding_speed_m_s, 0, 0};
  sys.plane(cell.trailing_plane).point_m = {c.length_m + 1.0, 0, 0};  // out of reach while sliding
}

}  // namespace

StagesOutcome run_stages(System& sys, const PinCell& cell, const PinOnDiscConfig& c, const RunContext& ctx) {
  StagesOutcome out;
  MeshWall& mw = sys.mesh(cell.pin_mesh);
  const double interval_s = c.setup.output.interval_s;

  mw.load_controlled = false;
  const StageSpec fill = settling_stage("fill", c.settle_min_s, c.settle_max_s, c.settle_ke_J,
                                        [&] { return kinetic_energy_per_particle_J(sys); }, 0.0, 0.1);
  out.fill = run_stage(sys, fill, ctx, interval_s);
  lower_pin(sys, cell, c);

  // Settled: the pin at rest (|v_z| below the threshold) and the grains too (kinetic energy).
  StageSpec settle = settling_stage("settle", c.settle_min_s, c.settle_max_s, c.settle_pin_speed_m_s,
                                    [&] { return std::abs(mw.mesh.velocity_m_s.z); }, 0.1, 0.25);
  settle.done = [&] { return kinetic_energy_per_particle_J(sys) < c.settle_ke_J; };
  settle.every_step = [&] { check_geometry(sys, cell); };
  out.settle = run_stage(sys, settle, ctx, interval_s);
  out.settled_gap_m = cell.pin_bottom_z(sys);

  start_sliding(sys, cell, c);
  SlideLoop loop(sys, cell, c, out);
  loop.sample();  // s = 0
  StageSpec slide;
  slide.name = "slide";
  slide.max_time_s = c.slide_distance_m / c.sliding_speed_m_s;
  slide.every_step = [&] { loop.every_step(); };
  slide.progress_begin = 0.25;
  slide.progress_end = 1.0;
  out.slide = run_stage(sys, slide, ctx, interval_s);
  loop.finish();
  return out;
}

}  // namespace regocal::pin_on_disc
