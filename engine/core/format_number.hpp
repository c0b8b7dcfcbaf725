#pragma once
// A number as error messages print it: 6 significant digits, shortest form ("0.25", "1e-09").
// One place, so that every "value X is out of range" in the engine reads the same.
#include <sstream>
#include <string>

namespace regocal {

inline std::string format_number(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

}  // namespace regocal
