#pragma once
// The unit box of every search: a bounded parameter is mapped onto [0, 1], linearly or in
// log(value). Shared by the calibration's job parameters (calibration.hpp: to_unit / from_unit of
// a ParameterSpec) and the diagnosis's effect parameters (effects.hpp: effect_to_unit / _from_unit).
namespace regocal {

// How a logarithmic interval is evaluated. The two forms are the same map in exact arithmetic and
// differ in the last bits. Job parameters use the difference of logs, effect parameters the power
// of the ratio, as they always have: a diagnosis sends effect values into DEM configs (the cohesion
// effect's surface energy), so its run-cache keys and every recorded diagnosis depend on those
// bits, and unifying the forms would re-run them.
enum class LogForm { difference_of_logs, power_of_ratio };

struct UnitInterval {
  double lower = 0.0, upper = 1.0;
  bool log_scale = false;  // uniform in log(value); needs lower > 0
  LogForm log_form = LogForm::difference_of_logs;
};

double to_unit(const UnitInterval& interval, double value);
double from_unit(const UnitInterval& interval, double u);
// d(value)/du of the map at u.
double unit_derivative(const UnitInterval& interval, double u);

}  // namespace regocal
