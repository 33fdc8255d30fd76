// How the library words a bad value from outside (internal header).
#pragma once

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string_view>

namespace wheelgait::detail {

/// std::invalid_argument("invalid NAME = VALUE: RULE"), the value printed to 17 digits.
template <class T>
std::invalid_argument invalid_value(std::string_view name, const T& value, std::string_view rule) {
  std::ostringstream msg;
  msg.precision(17);
  msg << "invalid " << name << " = " << value << ": " << rule;
  return std::invalid_argument(msg.str());
}

/// Throws invalid_value(name, value, rule) unless `ok`.
template <class T>
void require(bool ok, std::string_view name, const T& value, std::string_view rule) {
  if (!ok) throw invalid_value(name, value, rule);
}

/// Checks shared by the analysis files: a settling time and an orbit period.
inline void check_T_set(double T_set) {
  require(std::isfinite(T_set) && T_set > 0, "T_set", T_set, "must be finite and > 0");
}
inline void check_period(int n) { require(n >= 1, "period", n, "must be >= 1"); }

}  // namespace wheelgait::detail
