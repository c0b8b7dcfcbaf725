#include "optimizer/unit_box.hpp"

#include <cmath>

namespace regocal {

double to_unit(const UnitInterval& r, double v) {
  if (r.log_scale) {
    if (r.log_form == LogForm::power_of_ratio) return std::log(v / r.lower) / std::log(r.upper / r.lower);
    return (std::log(v) - std::log(r.lower)) / (std::log(r.upper) - std::log(r.lower));
  }
  return (v - r.lower) / (r.upper - r.lower);
}

double from_unit(const UnitInterval& r, double u) {
  if (r.log_scale) {
    if (r.log_form == LogForm::power_of_ratio) return r.lower * std::pow(r.upper / r.lower, u);
    return std::exp(std::log(r.lower) + u * (std::log(r.upper) - std::log(r.lower)));
  }
  return r.lower + u * (r.upper - r.lower);
}

double unit_derivative(const UnitInterval& r, double u) {
  if (r.log_scale) return from_unit(r, u) * (std::log(r.upper) - std::log(r.lower));
  return r.upper - r.lower;
}

}  // namespace regocal
