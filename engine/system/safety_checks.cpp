// The safety checks of a step (docs/engine.md, "Safety"): a state that is not finite, a particle
// faster than max_speed_m_s, an overlap deeper than max_overlap_fraction. Each stops the run with a
// BlowUpError naming the step and, where there is one, the particle (EngineEvaluator retries it
// with a smaller time step).
#include <algorithm>
#include <cmath>
#include <sstream>

#include "engine/core/errors.hpp"
#include "engine/system/system.hpp"

namespace regocal {

// Called with the step's deepest overlap ratio (pairs and walls); names the pair when a pair is
// too deep, else reports the wall overlap.
void System::check_overlaps(double max_overlap_ratio) const {
  if (!(max_overlap_ratio > settings_.max_overlap_fraction)) return;
  const Particles& p = particles_;
  const std::size_t n = p.size();
  const PairList& pl = neighbors_.pairs();
  // Find the particle with the largest overlap to name it.
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t k = pl.row_start[i]; k < pl.row_start[i + 1]; ++k) {
      const std::uint32_t j = pl.partner[k];
      const double ov = p.radius_m[i] + p.radius_m[j] - norm(p.position_m[i] - p.position_m[j]);
      if (ov / std::min(p.radius_m[i], p.radius_m[j]) > settings_.max_overlap_fraction) {
        std::ostringstream s;
        s << "overlap with particle id " << p.id[j] << " is " << ov / std::min(p.radius_m[i], p.radius_m[j])
          << " of the smaller radius (limit max_overlap_fraction = " << settings_.max_overlap_fraction
          << "): the time step is too large or the particles too soft for the impact speed";
        blow_up(i, s.str());
      }
    }
  std::ostringstream s;
  s << "a wall overlap reached " << max_overlap_ratio << " of the particle radius (limit max_overlap_fraction = "
    << settings_.max_overlap_fraction << ")";
  throw BlowUpError("step " + std::to_string(steps_) + ": " + s.str());
}

void System::blow_up(std::size_t i, const std::string& what) const {
  const Vec3& x = particles_.position_m[i];
  const Vec3& v = particles_.velocity_m_s[i];
  std::ostringstream s;
  s << "step " << steps_ << " (t = " << time_s_ << " s): particle id " << particles_.id[i] << " at (" << x.x << ", " << x.y
    << ", " << x.z << ") m with velocity (" << v.x << ", " << v.y << ", " << v.z << ") m/s: " << what;
  throw BlowUpError(s.str());
}

void System::check_state() const {
  // Called when the fused screen in step() found a bad particle: name the first one.
  const Particles& p = particles_;
  const double vmax2 = settings_.max_speed_m_s * settings_.max_speed_m_s;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!is_finite(p.position_m[i]) || !is_finite(p.velocity_m_s[i]) || !is_finite(p.angular_velocity_rad_s[i]))
      blow_up(i, "state is not finite (NaN or inf): numerical blow-up");
    if (!(norm2(p.velocity_m_s[i]) <= vmax2)) {
      std::ostringstream s;
      s << "speed " << norm(p.velocity_m_s[i]) << " m/s exceeds max_speed_m_s = " << settings_.max_speed_m_s
        << " (a particle escaping at huge speed: the time step is too large or a wall moves too fast)";
      blow_up(i, s.str());
    }
  }
}

}  // namespace regocal
