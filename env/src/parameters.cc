#include "wheelgait/parameters.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "invalid_value.h"

namespace wheelgait {
namespace {

using detail::invalid_value;
using detail::require;

constexpr double kPi = 3.14159265358979323846;

void require_positive(const char* name, double value) {
  require(std::isfinite(value) && value > 0, name, value, "must be finite and > 0");
}

}  // namespace

double Parameters::y_set() const { return gait == Gait::kWheel ? alpha - 2 * kPi : alpha; }

void Parameters::validate() const {
  require_positive("m_H", m_H);
  require_positive("m_L", m_L);
  require_positive("a", a);
  require_positive("b", b);
  require_positive("g", g);
  require_positive("k_p", k_p);
  require_positive("k_d", k_d);
  require_positive("T_set", T_set);
  require(std::isfinite(phi) && std::abs(phi) < kPi / 2, "phi", phi, "must be in (-pi/2, pi/2)");
  require(std::isfinite(alpha) && alpha > 0 && alpha < kPi, "alpha", alpha, "must be in (0, pi)");
}

std::string_view to_string(Gait gait) { return gait == Gait::kWheel ? "wheel" : "normal"; }

std::string_view to_string(ControllerKind controller) {
  return controller == ControllerKind::kBaseline ? "baseline" : "none";
}

Gait parse_gait(std::string_view name) {
  if (name == "wheel") return Gait::kWheel;
  if (name == "normal") return Gait::kNormal;
  throw std::invalid_argument("unknown gait '" + std::string(name) + "' (expected wheel|normal)");
}

ControllerKind parse_controller(std::string_view name) {
  if (name == "baseline") return ControllerKind::kBaseline;
  if (name == "none") return ControllerKind::kNone;
  throw std::invalid_argument("unknown controller '" + std::string(name) +
                              "' (expected baseline|none)");
}

}  // namespace wheelgait
