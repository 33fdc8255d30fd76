// The hybrid zero dynamics of the baseline controller (Westervelt, Grizzle et al.): with no
// residual torque the output error of Eqs. (12)-(15) obeys ë + k_d ė + k_p e = 0 from
// e(0) = ė(0) = 0 (Eq. 17 plans y_d from the actual y⁺, ẏ⁺), so y ≡ y_d(t) over the whole stride
// and the stance phase is a 2-state ODE in θ1.
#pragma once

#include "wheelgait/controller.h"
#include "wheelgait/taylor.h"
#include "wheelgait/trig.h"

namespace wheelgait {

/// The stance state on the zero dynamics: y = θ1 - θ2 = y_d(t) (Eq. 12), so θ2 = θ1 - y_d and
/// θ̇2 = θ̇1 - ẏ_d.
inline State zero_dynamics_state(const DesiredTrajectory::Point& d, double theta1, double dtheta1) {
  return State(theta1, theta1 - d.y, dtheta1, dtheta1 - d.dy);
}

/// One evaluation of the zero dynamics at phase time t, on θ1, θ̇1 (and the desired output d =
/// y_d(t) and its derivatives). The θ rows of Eq. (1) with the tip pinned are
///   M33 θ̈1 + M34 θ̈2 + h3 =  u,
///   M34 θ̈1 + M44 θ̈2 + h4 = -u   (S_θ = [1, -1], Eq. 2);
/// their sum has no u: (M33 + M34) θ̈1 + (M34 + M44) θ̈2 + h3 + h4 = 0, and θ̈2 = θ̈1 - ÿ_d gives
///   θ̈1 = ((M34 + M44) ÿ_d - h3 - h4) / (M33 + 2 M34 + M44).
/// The first row gives u (the baseline torque of Eq. 14 with v = ÿ_d), and λ = [Fx, Fz] follows
/// from the (x, z) rows as in Eq. (4). Returns ds = [θ̇1, θ̇2, θ̈1, θ̈2], u and λ, the same
/// quantities ClosedLoop::evaluate gives at zero_dynamics_state(d, θ1, θ̇1).
ClosedLoopEval zero_dynamics_evaluate(const Model& model, const DesiredTrajectory::Point& d,
                                      double theta1, double dtheta1);

/// θ̈1 and u of zero_dynamics_evaluate, bit for bit, without λ: the integrator's stages need no
/// more (the θ rows only: M33, M34, M44, h3, h4 of Appendix A).
struct ZeroDynamicsRate {
  double ddtheta1;  ///< [rad/s²]
  double u;         ///< [N·m]
};

namespace zero_detail {
/// The θ rows of Eq. (1) on the zero dynamics, shared by the rate and the whole evaluation. On
/// them θ1 - θ2 = y_d(t), so cos(θ1 - θ2), sin(θ1 - θ2), M34 and M33 + 2 M34 + M44 depend on t
/// alone, and θ2's sine and cosine follow from θ1's and y_d's: one sin_cos2 (θ1 and y_d) per
/// evaluation, and the division is off the state's dependency chain (the stages' latency).
struct Rows {
  double s1, c1, s2, c2;  ///< sin and cos of θ1, θ2
  double ddtheta1, ddtheta2, u;
};
[[gnu::always_inline]] inline Rows rows(const Model& model, const DesiredTrajectory::Point& d,
                                        double theta1, double dtheta1) {
  const Model::Constants& k = model.constants();
  const double dtheta2 = dtheta1 - d.dy;
  double sy, cy, s1, c1;
  sin_cos2(d.y, theta1, &sy, &cy, &s1, &c1);  // y = θ1 - θ2: c12 = cos y, s12 = sin y
  const double M33 = k.M33, M34 = -k.mL_r_b * cy, M44 = k.M44;
  const double inv_den = 1.0 / (M33 + 2 * M34 + M44);
  const double sp = model.sin_phi(), cp = model.cos_phi();
  Rows r;
  r.s1 = s1;
  r.c1 = c1;
  r.s2 = s1 * cy - c1 * sy;  // sin(θ1 - y)
  r.c2 = c1 * cy + s1 * sy;  // cos(θ1 - y)
  const double w1 = dtheta1 * dtheta1, w2 = dtheta2 * dtheta2;
  const double h3 = -k.m2_g * (s1 * cp + c1 * sp) - k.mL_r_b * w2 * sy;
  const double h4 = k.mL_b_g * (r.s2 * cp + r.c2 * sp) + k.mL_r_b * w1 * sy;
  r.ddtheta1 = ((M34 + M44) * d.ddy - h3 - h4) * inv_den;
  r.ddtheta2 = r.ddtheta1 - d.ddy;
  r.u = M33 * r.ddtheta1 + M34 * r.ddtheta2 + h3;  // first θ row of Eq. (1)
  return r;
}
}  // namespace zero_detail

/// zero_dynamics_evaluate from the rows already evaluated there (`r` = zero_detail::rows(model,
/// d, θ1, θ̇1)): bit for bit the same.
ClosedLoopEval zero_dynamics_evaluate(const Model& model, const DesiredTrajectory::Point& d,
                                      double theta1, double dtheta1, const zero_detail::Rows& r);

/// Inline: the integrator's stages call it.
[[gnu::always_inline]] inline ZeroDynamicsRate zero_dynamics_rate(const Model& model,
                                                                  const DesiredTrajectory::Point& d,
                                                                  double theta1, double dtheta1) {
  const zero_detail::Rows r = zero_detail::rows(model, d, theta1, dtheta1);
  return {r.ddtheta1, r.u};
}

/// The Taylor coefficients at t0 of the zero dynamics' solution through (θ1, θ̇1): θ1(t0 + τ) =
/// Σ c[0][k] τ^k, θ̇1(t0 + τ) = Σ c[1][k] τ^k, to the order `truncation` stops at (returned). The
/// recurrences of automatic differentiation on zero_dynamics_evaluate's θ̈1, the sum of the θ rows:
///   θ̈1 D = A + m2 g sin(θ1 + φ) - m_L b g sin(θ2 + φ) - m_L r b sin(y_d) ẏ_d (2 θ̇1 - ẏ_d),
/// θ2 = θ1 - y_d, with t alone in D = M33 + M44 - 2 m_L r b cos y_d and A = (M44 - m_L r b cos
/// y_d) ÿ_d (h3 + h4 of Appendix A, with θ̇1² - θ̇2² = ẏ_d (2 θ̇1 - ẏ_d)). y_d is Eq. (16)'s
/// quintic shifted to t0 (its constant y_set from T_set on: a series never spans T_set). The
/// coefficient of order n costs about 3n products of two lanes (the sines and cosines of θ1 + φ
/// and θ2 + φ, the products with 1/D and with sin(y_d) ẏ_d) and n of one (1/D itself).
int zero_dynamics_series(const Model& model, const DesiredTrajectory& trajectory, double t0,
                         double theta1, double dtheta1, const TaylorTruncation<2>& truncation,
                         double (*c)[kMaxTaylorOrder + 1]);

}  // namespace wheelgait
