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

  /// Throws std::invalid_argument naming the first offending value. The ranges are those a real
  /// robot of this kind can have, and they bound the stiffness (so the work) of a stride:
  /// masses in [0.01, 100] kg, lengths in [0.01, 10] m, m_H / m_L and a / b in [0.01, 100],
  /// g in [1, 30] m/s² (the Moon to Jupiter), k_p in (0, 1e5] 1/s², k_d in (0, 1e3] 1/s,
  /// T_set in (0, 100] s, α in (0, π), |φ| < π/2; NaN and infinities fail every range.
  void validate() const;

  static constexpr double kMassRange[2] = {0.01, 100};   ///< m_H, m_L [kg]
  static constexpr double kLengthRange[2] = {0.01, 10};  ///< a, b [m]
  static constexpr double kGravityRange[2] = {1, 30};    ///< g [m/s²]
  static constexpr double kMaxRatio = 100;               ///< of m_H / m_L and a / b
  static constexpr double kMaxKp = 1e5;                  ///< [1/s²]
  static constexpr double kMaxKd = 1e3;                  ///< [1/s]
  static constexpr double kMaxTset = 100;                ///< [s]
};

std::string_view to_string(Gait gait);
std::string_view to_string(ControllerKind controller);
/// Parse "wheel" / "normal"; throws std::invalid_argument otherwise.
Gait parse_gait(std::string_view name);
/// Parse "baseline" / "none"; throws std::invalid_argument otherwise.
ControllerKind parse_controller(std::string_view name);

}  // namespace wheelgait
