#pragma once
// The first field of an options struct that is out of its range, in the style of Ceres'
// Solver::Options::IsValid(std::string* error): the options say what is wrong instead of being
// clamped silently. The error names the field, its allowed range and the value given.
#include <sstream>
#include <string>

namespace regocal {

class OptionCheck {
 public:
  // Records `field` as the first failure unless `ok`; `rule` is the allowed range in words.
  template <typename Number>
  void require(bool ok, const std::string& field, const std::string& rule, Number value) {
    if (ok) return;
    std::ostringstream s;
    s << field << " must be " << rule << ", got " << value;
    fail(field, s.str());
  }
  // Records a failure found elsewhere (a nested options struct) unless one is recorded already.
  void fail(const std::string& field, const std::string& error) {
    if (!field_.empty()) return;
    field_ = field;
    error_ = error;
  }
  // True when nothing failed; otherwise fills *error and *field (each when given).
  bool passed(std::string* error, std::string* field) const {
    if (field_.empty()) return true;
    if (error) *error = error_;
    if (field) *field = field_;
    return false;
  }

 private:
  std::string field_, error_;
};

}  // namespace regocal
