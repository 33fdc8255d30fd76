// How the library words a bad value from outside (internal header).
#pragma once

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

}  // namespace wheelgait::detail
