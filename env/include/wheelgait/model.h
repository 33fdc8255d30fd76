// The compass-like biped of Fig. 1: inertia matrix, nonlinear forces, driving vector and
// constraint Jacobians (Eqs. 1-3, 8 and Appendix A), kinematics and energy.
#pragma once

#include <Eigen/Core>

#include "wheelgait/parameters.h"

namespace wheelgait {

using Vec2 = Eigen::Vector2d;
using Vec4 = Eigen::Matrix<double, 4, 1>;
using Mat2 = Eigen::Matrix2d;
using Mat4 = Eigen::Matrix<double, 4, 4>;
using Mat24 = Eigen::Matrix<double, 2, 4>;

/// Stance state [θ1, θ2, θ̇1, θ̇2]: angles from the slope normal [rad] and their rates [rad/s].
/// In stance the tip (x, z) is pinned, so this is the whole continuous state.
using State = Vec4;

/// Generalized coordinates q = [x, z, θ1, θ2] from a stance state with the tip at (x, z).
inline Vec4 coordinates(const State& s, double x = 0, double z = 0) {
  return Vec4(x, z, s[0], s[1]);
}
/// Generalized velocities q̇ = [ẋ, ż, θ̇1, θ̇2] with the stance tip at rest.
inline Vec4 velocities(const State& s) { return Vec4(0, 0, s[2], s[3]); }

/// Constant model: validated parameters and the constants derived from them. Thread-safe.
class Model {
 public:
  /// Validates `p` (throws std::invalid_argument naming the offending value).
  explicit Model(const Parameters& p);

  const Parameters& parameters() const { return p_; }
  double r() const { return r_; }
  /// m = m_H + 2 m_L, m1 = m_H + m_L, m2 = m1 r + m_L a (Appendix A).
  double m() const { return m_; }
  double m1() const { return m1_; }
  double m2() const { return m2_; }
  double sin_phi() const { return sin_phi_; }
  double cos_phi() const { return cos_phi_; }

  /// Products of parameters that the stance right-hand side needs at every evaluation.
  struct Constants {
    double M33;          ///< m1 r² + m_L a² (Appendix A)
    double M44;          ///< m_L b²
    double mL_b;         ///< m_L b
    double mL_r_b;       ///< m_L r b
    double m2_g;         ///< m2 g
    double mL_b_g;       ///< m_L b g
    double m_g_sin_phi;  ///< m g sin φ
    double m_g_cos_phi;  ///< m g cos φ
  };
  const Constants& constants() const { return k_; }

  /// Inertia matrix M(q) of Appendix A [kg, kg·m, kg·m²].
  Mat4 M(const Vec4& q) const;
  /// Nonlinear force vector h(q, q̇) of Appendix A (Coriolis, centrifugal, gravity), with the
  /// typo fixed: the squared terms are θ̇1², θ̇2².
  Vec4 h(const Vec4& q, const Vec4& dq) const;
  /// Driving vector S of Eq. (2).
  static Vec4 S() { return Vec4(0, 0, 1, -1); }
  /// Stance constraint Jacobian J_c of Eq. (3).
  static Mat24 J_c();
  /// Swing-tip Jacobian J_I(q) of Eq. (8).
  Mat24 J_I(const Vec4& q) const;

  /// Positions in the slope frame (X downhill, Z up) [m].
  Vec2 hip(const Vec4& q) const;
  Vec2 stance_mass(const Vec4& q) const;
  Vec2 swing_mass(const Vec4& q) const;
  Vec2 swing_tip(const Vec4& q) const;

  double kinetic_energy(const Vec4& q, const Vec4& dq) const;  ///< ½ q̇ᵀ M q̇ [J]
  double potential_energy(const Vec4& q) const;                ///< gravity g(sin φ, -cos φ) [J]
  /// The energy of a stance state with the tip pinned [J]: kinetic_energy + potential_energy of
  /// coordinates(s) and velocities(s) but for a constant, from the θ rows of Appendix A alone,
  ///   E = ½ (M33 θ̇1² + 2 M34 θ̇1 θ̇2 + M44 θ̇2²) + m2 g cos(θ1 + φ) - m_L b g cos(θ2 + φ).
  /// Along the stance phase dE/dt = q̇ᵀ S u = u ẏ (Eq. 1: J_c q̇ = 0, so λ does no work): the hip
  /// work since the stride's start is E - E(start), whatever the torque (Walker's W).
  double stance_energy(const State& s) const;

 private:
  Parameters p_;
  double r_, m_, m1_, m2_, sin_phi_, cos_phi_;
  Constants k_;
};

}  // namespace wheelgait
