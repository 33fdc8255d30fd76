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

/// sin and cos of θ1 and θ2 at a stance state: what the blocks of M and h need of the angles.
struct StanceAngles {
  double s1, c1, s2, c2;
};
[[gnu::always_inline]] inline StanceAngles stance_angles(const State& s) {
  StanceAngles a;
  sin_cos2(s[0], s[1], &a.s1, &a.c1, &a.s2, &a.c2);
  return a;
}

/// The θ rows of the blocks (M_θθ, h_θ; Appendix A) at a stance state whose angles' sines and
/// cosines are `a`: all that θ̈ and u need (the right-hand side's stages).
[[gnu::always_inline]] inline void stance_theta_rows(const Model& model, const StanceAngles& a,
                                                     const State& s, Mat2* M_tt, Vec2* h_t) {
  const Model::Constants& k = model.constants();
  const double dtheta1 = s[2], dtheta2 = s[3];
  const double sp = model.sin_phi(), cp = model.cos_phi();
  const double c12 = a.c1 * a.c2 + a.s1 * a.s2;  // cos(θ1 - θ2)
  const double s12 = a.s1 * a.c2 - a.c1 * a.s2;  // sin(θ1 - θ2)
  const double w1 = dtheta1 * dtheta1, w2 = dtheta2 * dtheta2;
  // Appendix A, entry by entry (cheaper than comma initializers here).
  const double M34 = -k.mL_r_b * c12;
  (*M_tt)(0, 0) = k.M33;
  (*M_tt)(0, 1) = M34;
  (*M_tt)(1, 0) = M34;
  (*M_tt)(1, 1) = k.M44;
  (*h_t)[0] = -k.m2_g * (a.s1 * cp + a.c1 * sp) - k.mL_r_b * w2 * s12;   // sin(θ1 + φ)
  (*h_t)[1] = k.mL_b_g * (a.s2 * cp + a.c2 * sp) + k.mL_r_b * w1 * s12;  // sin(θ2 + φ)
}

/// The (x, z) rows of the blocks (M_xθ, h_x; Appendix A): with θ̈, the ground reaction (Eq. 4).
[[gnu::always_inline]] inline void stance_x_rows(const Model& model, const StanceAngles& a,
                                                 const State& s, Mat2* M_xt, Vec2* h_x) {
  const Model::Constants& k = model.constants();
  const double dtheta1 = s[2], dtheta2 = s[3];
  const double m2 = model.m2();
  const double w1 = dtheta1 * dtheta1, w2 = dtheta2 * dtheta2;
  (*M_xt)(0, 0) = m2 * a.c1;       // M13
  (*M_xt)(0, 1) = -k.mL_b * a.c2;  // M14
  (*M_xt)(1, 0) = -m2 * a.s1;      // M23
  (*M_xt)(1, 1) = k.mL_b * a.s2;   // M24
  (*h_x)[0] = -k.m_g_sin_phi - m2 * w1 * a.s1 + k.mL_b * w2 * a.s2;
  (*h_x)[1] = k.m_g_cos_phi - m2 * w1 * a.c1 + k.mL_b * w2 * a.c2;
}

/// Evaluates the blocks of M and h at a stance state with the tip pinned (q̇ = [0, 0, θ̇]).
/// Inline: the right-hand side calls it at every stage.
[[gnu::always_inline]] inline StanceTerms stance_terms(const Model& model, const State& s) {
  const StanceAngles a = stance_angles(s);
  StanceTerms t;
  stance_theta_rows(model, a, s, &t.M_tt, &t.h_t);
  stance_x_rows(model, a, s, &t.M_xt, &t.h_x);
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
