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

/// `value` in the closed range [low, high] (NaN fails).
void require_in(const char* name, double value, double low, double high, const char* rule) {
  require(value >= low && value <= high, name, value, rule);
}

}  // namespace

double Parameters::y_set() const { return gait == Gait::kWheel ? alpha - 2 * kPi : alpha; }

void Parameters::validate() const {
  // Ranges a real compass-like biped can have (see parameters.h): they also bound the stiffness
  // of Eqs. (1)-(17), hence the integration work of a stride.
  require_in("m_H", m_H, kMassRange[0], kMassRange[1], "must be in [0.01, 100] kg");
  require_in("m_L", m_L, kMassRange[0], kMassRange[1], "must be in [0.01, 100] kg");
  require_in("a", a, kLengthRange[0], kLengthRange[1], "must be in [0.01, 10] m");
  require_in("b", b, kLengthRange[0], kLengthRange[1], "must be in [0.01, 10] m");
  require_in("g", g, kGravityRange[0], kGravityRange[1], "must be in [1, 30] m/s^2");
  require(m_H / m_L >= 1 / kMaxRatio && m_H / m_L <= kMaxRatio, "m_H / m_L", m_H / m_L,
          "must be in [0.01, 100]");
  require(a / b >= 1 / kMaxRatio && a / b <= kMaxRatio, "a / b", a / b, "must be in [0.01, 100]");
  require(k_p > 0 && k_p <= kMaxKp, "k_p", k_p, "must be in (0, 1e5] 1/s^2");
  require(k_d > 0 && k_d <= kMaxKd, "k_d", k_d, "must be in (0, 1e3] 1/s");
  require(T_set > 0 && T_set <= kMaxTset, "T_set", T_set, "must be in (0, 100] s");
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
