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
// The steps live in pin_on_disc_config / _setup / _stages / _readout.cpp (pin_on_disc_parts.hpp).
#include "engine/experiments/experiment.hpp"
#include "engine/experiments/pin_on_disc_parts.hpp"

namespace regocal {

namespace {

json run(const json& resolved, const RunContext& ctx) {
  const pin_on_disc::PinOnDiscConfig c = pin_on_disc::read(resolved, nullptr);
  SystemSettings settings = c.setup.settings;
  settings.threads = ctx.threads;
  System sys(c.setup.materials, settings);
  const pin_on_disc::PinCell cell = pin_on_disc::build_cell(sys, c);
  const pin_on_disc::StagesOutcome outcome = pin_on_disc::run_stages(sys, cell, c, ctx);
  return pin_on_disc::read_out(sys, cell, c, outcome, ctx);
}

// The layer's count from the cell geometry (what build_cell inserts) over fill, settle (both capped
// at settle.max_time_s) and slide at their caps.
RunCost cost(const json& resolved) {
  const pin_on_disc::PinOnDiscConfig c = pin_on_disc::read(resolved, nullptr);
  const double slide_s = c.slide_distance_m / c.sliding_speed_m_s;
  return {pin_on_disc::layer_particle_count(c), "cell.layer_thickness_diameters", c.setup.settings.time_step_s,
          2 * c.settle_max_s + slide_s, slide_s >= 2 * c.settle_max_s ? "slide.distance_m" : "settle.max_time_s"};
}

}  // namespace

const Experiment& pin_on_disc_experiment() {
  static const Experiment e{"pin_on_disc", "a load-controlled PTFE pin slice worn by simulant dragged under it by a sliding disc",
                            resolve_by_reading<pin_on_disc::read>, run, cost};
  return e;
}

}  // namespace regocal
