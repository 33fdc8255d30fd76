// Parameters of the compass-like biped and its baseline controller (Table I, Table II).
#pragma once

#include <string>
#include <string_view>

namespace wheelgait {

/// Which way the swing leg travels. `kWheel` is the paper's gait: the swing leg goes over the top
/// and the impact map subtracts 2π (Eq. 10); `kNormal` is the classic compass gait: the swing leg
/// swings forward under the hip and there is no 2π reset.
enum class Gait { kWheel, kNormal };

/// The hip controller: `kBaseline` is the output tracking control of Eqs. (12)-(17); `kNone` is
/// passive (u = 0 apart from any residual torque).
enum class ControllerKind { kBaseline, kNone };

/// Physical and control parameters. Defaults are Table I with Table II's φ, α and T_set.
/// Units: kg, m, m/s², rad, s.
struct Parameters {
  double m_H = 1.0;        ///< hip mass [kg]
  double m_L = 0.5;        ///< leg mass [kg]
  double a = 0.5;          ///< leg tip to leg mass [m]
  double b = 0.5;          ///< leg mass to hip [m]
  double g = 9.81;         ///< gravity [m/s²]
  double phi = 0.05;       ///< slope angle [rad], positive downhill along +X
  double k_p = 2500;       ///< proportional gain [1/s²], Eq. (15)
  double k_d = 100;        ///< derivative gain [1/s], Eq. (15)
  double alpha = 0.5;      ///< relative hip angle at impact [rad], in (0, π)
  double T_set = 1.12842;  ///< settling time of the desired trajectory [s], Eq. (16)
  Gait gait = Gait::kWheel;
  ControllerKind controller = ControllerKind::kBaseline;

  /// Leg length r = a + b [m].
  double r() const { return a + b; }
  /// Terminal value of the output: α - 2π for the wheel gait (Sec. III-B), α for the normal gait.
  double y_set() const;

  /// Throws std::invalid_argument naming the first offending value: non-finite values,
  /// non-positive masses, lengths, g or gains, α outside (0, π), T_set ≤ 0, |φ| ≥ π/2.
  void validate() const;
};

std::string_view to_string(Gait gait);
std::string_view to_string(ControllerKind controller);
/// Parse "wheel" / "normal"; throws std::invalid_argument otherwise.
Gait parse_gait(std::string_view name);
/// Parse "baseline" / "none"; throws std::invalid_argument otherwise.
ControllerKind parse_controller(std::string_view name);

}  // namespace wheelgait
