#include "wheelgait/zero_dynamics.h"

#include <algorithm>

#include "series_lanes.h"

namespace wheelgait {

ClosedLoopEval zero_dynamics_evaluate(const Model& model, const DesiredTrajectory::Point& d,
                                      double theta1, double dtheta1) {
  return zero_dynamics_evaluate(model, d, theta1, dtheta1,
                                zero_detail::rows(model, d, theta1, dtheta1));
}

ClosedLoopEval zero_dynamics_evaluate(const Model& model, const DesiredTrajectory::Point& d,
                                      double /*theta1*/, double dtheta1,
                                      const zero_detail::Rows& r) {
  const Model::Constants& k = model.constants();
  const double m2 = model.m2(), dtheta2 = dtheta1 - d.dy;
  const double w1 = dtheta1 * dtheta1, w2 = dtheta2 * dtheta2;
  // λ = M_xθ θ̈ + h_x, the (x, z) rows of Eq. (1) with the tip pinned (Eq. 4; stance_terms).
  const double Fx = m2 * r.c1 * r.ddtheta1 - k.mL_b * r.c2 * r.ddtheta2 +
                    (-k.m_g_sin_phi - m2 * w1 * r.s1 + k.mL_b * w2 * r.s2);
  const double Fz = -m2 * r.s1 * r.ddtheta1 + k.mL_b * r.s2 * r.ddtheta2 +
                    (k.m_g_cos_phi - m2 * w1 * r.c1 + k.mL_b * w2 * r.c2);
  return {Vec4(dtheta1, dtheta2, r.ddtheta1, r.ddtheta2), r.u, Vec2(Fx, Fz)};
}

}  // namespace wheelgait

namespace wheelgait {
using series_detail::kInv;
using series_detail::kInvPair;
using series_detail::Lanes;

int zero_dynamics_series(const Model& model, const DesiredTrajectory& trajectory, double t0,
                         double theta1, double dtheta1, const TaylorTruncation<2>& truncation,
                         double (*c)[kMaxTaylorOrder + 1]) {
  constexpr int M = kMaxTaylorOrder + 1;
  const Model::Constants& k = model.constants();
  // At least order 2: the truncation tests two terms, of orders 1 and up.
  const int p_max = std::clamp(truncation.max_order, 2, kMaxTaylorOrder);
  const int p_min = std::clamp(truncation.min_order, 2, p_max);
  // y_d(t0 + τ) (Eq. 16): the quintic's coefficients shifted to t0 (repeated synthetic
  // division), or y_set from T_set on.
  double Y[6] = {trajectory.y_set(), 0, 0, 0, 0, 0};
  if (t0 < trajectory.T_set()) {
    const auto& a = trajectory.coefficients();
    for (int i = 0; i < 6; ++i) Y[i] = a[i];
    for (int i = 0; i < 5; ++i)
      for (int j = 4; j >= i; --j) Y[j] += t0 * Y[j + 1];
  }
  // Of y_d's polynomials (degree ≤ 5): j Y_j broadcast (the recurrences of its sine and cosine)
  // and the (ÿ_d, ẏ_d) coefficient pairs.
  Lanes JY[5], YY[5];
  for (int j = 0; j < 5; ++j) {
    const double jy = (j + 1) * Y[j + 1];
    JY[j] = Lanes{jy, jy};
    YY[j] = Lanes{j < 4 ? (j + 1) * (j + 2) * Y[j + 2] : 0.0, (j + 1) * Y[j + 1]};
  }
  // The series, order by order, as lanes. Of t alone: (cos, sin) of y_d, after 5 zeros (the sums
  // over y_d's coefficients run over 5 terms always), and (G, cos y_d) with G = sin(y_d) ẏ_d. Of
  // the state: (cos, sin) of θ1 + φ and of θ2 + φ, n θ1_n and n θ2_n broadcast, and (X2, F) =
  // (2 θ̇1 - ẏ_d, θ̈1). θ̈1 = T2 / D by the division's recurrence, D_0 F_n = T2_n - Σ_{j≥1} D_j
  // F_{n-j} with D_j = -2 m_L r b cos(y_d)_j.
  Lanes SCYp[M + 5], GC[M], SC1[M], SC2[M], JT1[M], JT2[M], XF[M];
  for (int i = 0; i < 5; ++i) SCYp[i] = Lanes{0, 0};
  Lanes* SCY = SCYp + 5;
  double* Th = c[0];
  double* Om = c[1];
  Th[0] = theta1;
  Om[0] = dtheta1;
  const double two_mLrb = 2 * k.mL_r_b;
  const double phi = model.parameters().phi;
  double sy, cy, s1, c1, s2, c2;
  sin_cos(Y[0], &sy, &cy);
  sin_cos2(theta1 + phi, (theta1 - Y[0]) + phi, &s1, &c1, &s2, &c2);
  SCY[0] = Lanes{cy, sy};
  SC1[0] = Lanes{c1, s1};
  SC2[0] = Lanes{c2, s2};
  const double inv_D0 = 1.0 / (k.M33 + k.M44 - two_mLrb * cy);
  const double hs = truncation.h / 0.9;  // the stepper's safety factor (taylor.h)
  double pw = 1, last_norm = 0;
  for (int n = 0;; ++n) {
    // t alone at order n.
    if (n > 0) {
      Lanes accy = JY[0] * SCY[n - 1];
      for (int j = 2; j <= 5; ++j) accy += JY[j - 1] * SCY[n - j];
      SCY[n] = Lanes{accy[1], accy[0]} * kInvPair.v[n];
    }
    Lanes accag = YY[0] * SCY[n];
    for (int j = 1; j < 5; ++j) accag += YY[j] * SCY[n - j];
    GC[n] = Lanes{accag[1], SCY[n][0]};
    const double A = (n < 4 ? k.M44 * YY[n][0] : 0) - k.mL_r_b * accag[0];
    // The state at order n.
    Lanes acc1 = {0, 0}, acc2 = {0, 0}, acc3 = {0, 0};
    if (n > 0) {
      const double th = n * Th[n], th2 = n * (Th[n] - (n < 6 ? Y[n] : 0));
      JT1[n] = Lanes{th, th};
      JT2[n] = Lanes{th2, th2};
      for (int j = 1; j <= n; ++j) {
        acc1 += JT1[j] * SC1[n - j];
        acc2 += JT2[j] * SC2[n - j];
        acc3 += GC[j] * XF[n - j];
      }
      SC1[n] = Lanes{acc1[1], acc1[0]} * kInvPair.v[n];
      SC2[n] = Lanes{acc2[1], acc2[0]} * kInvPair.v[n];
    }
    const double X2 = 2 * Om[n] - (n < 5 ? YY[n][1] : 0);
    const double P = GC[0][0] * X2 + acc3[0];  // sin(y_d) ẏ_d (2 θ̇1 - ẏ_d)
    const double T2 = A + k.m2_g * SC1[n][1] - k.mL_b_g * SC2[n][1] - k.mL_r_b * P;
    const double F = (T2 + two_mLrb * acc3[1]) * inv_D0;
    XF[n] = Lanes{X2, F};
    Th[n + 1] = Om[n] * kInv.v[n + 1];
    Om[n + 1] = F * kInv.v[n + 1];
    // Truncation: the last two terms at the step h within the tolerance (taylor.h).
    pw *= hs;
    const double norm =
        std::max(std::abs(Th[n + 1]) * truncation.w[0], std::abs(Om[n + 1]) * truncation.w[1]) * pw;
    if (n + 1 >= p_max || (n + 1 >= p_min && norm <= 1 && last_norm <= 1)) return n + 1;
    last_norm = norm;
  }
}

}  // namespace wheelgait
