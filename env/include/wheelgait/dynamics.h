// Constrained stance dynamics: acceleration (Eq. 5) and ground reaction (Eq. 4).
#pragma once

#include "wheelgait/model.h"
#include "wheelgait/trig.h"

namespace wheelgait {

/// The blocks of Eq. (1) at one stance state, split as q = [x, z | θ1, θ2]. With the tip pinned
/// (Eq. 3) the θ rows are M_θθ θ̈ + h_θ = S_θ u and the (x, z) rows give λ = M_xθ θ̈ + h_x.
struct StanceTerms {
  Mat2 M_tt;  ///< rows/cols θ of M
  Mat2 M_xt;  ///< rows (x, z), cols θ of M
  Vec2 h_t;   ///< θ rows of h
  Vec2 h_x;   ///< (x, z) rows of h
};

/// Evaluates the blocks of M and h at a stance state with the tip pinned (q̇ = [0, 0, θ̇]).
/// Inline: the right-hand side calls it at every stage.
[[gnu::always_inline]] inline StanceTerms stance_terms(const Model& model, const State& s) {
  const Model::Constants& k = model.constants();
  const double theta1 = s[0], theta2 = s[1], dtheta1 = s[2], dtheta2 = s[3];
  const double m2 = model.m2();
  double s1, c1, s2, c2;
  sin_cos(theta1, &s1, &c1);
  sin_cos(theta2, &s2, &c2);
  const double sp = model.sin_phi(), cp = model.cos_phi();
  const double c12 = c1 * c2 + s1 * s2;  // cos(θ1 - θ2)
  const double s12 = s1 * c2 - c1 * s2;  // sin(θ1 - θ2)
  const double w1 = dtheta1 * dtheta1, w2 = dtheta2 * dtheta2;
  StanceTerms t;
  // Appendix A, the blocks of M and h (entry by entry: cheaper than comma initializers here).
  const double M34 = -k.mL_r_b * c12;
  t.M_tt(0, 0) = k.M33;
  t.M_tt(0, 1) = M34;
  t.M_tt(1, 0) = M34;
  t.M_tt(1, 1) = k.M44;
  t.M_xt(0, 0) = m2 * c1;       // M13
  t.M_xt(0, 1) = -k.mL_b * c2;  // M14
  t.M_xt(1, 0) = -m2 * s1;      // M23
  t.M_xt(1, 1) = k.mL_b * s2;   // M24
  t.h_x[0] = -k.m_g_sin_phi - m2 * w1 * s1 + k.mL_b * w2 * s2;
  t.h_x[1] = k.m_g_cos_phi - m2 * w1 * c1 + k.mL_b * w2 * c2;
  t.h_t[0] = -k.m2_g * (s1 * cp + c1 * sp) - k.mL_r_b * w2 * s12;   // sin(θ1 + φ)
  t.h_t[1] = k.mL_b_g * (s2 * cp + c2 * sp) + k.mL_r_b * w1 * s12;  // sin(θ2 + φ)
  return t;
}

/// Stance acceleration θ̈ and ground reaction λ = [Fx, Fz] under hip torque u.
struct StanceAcceleration {
  Vec2 ddtheta;  ///< [θ̈1, θ̈2] [rad/s²]
  Vec2 lambda;   ///< [Fx, Fz] [N]
};

/// Eqs. (4)-(5) solved on the θ block (the pinned tip makes ẍ = z̈ = 0); same result as
/// `constrained_acceleration_full`, at a fraction of the cost.
StanceAcceleration constrained_acceleration(const StanceTerms& t, double u);

/// Eqs. (4)-(5) literally, on the full 4-DOF M, h, S and J_c: returns q̈ (4) and λ (2).
void constrained_acceleration_full(const Model& model, const Vec4& q, const Vec4& dq, double u,
                                   Vec4* ddq, Vec2* lambda);

}  // namespace wheelgait
