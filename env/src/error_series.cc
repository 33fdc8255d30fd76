#include "wheelgait/error_series.h"

#include <algorithm>
#include <cmath>

#include "series_lanes.h"
#include "wheelgait/trig.h"

namespace wheelgait {

using series_detail::kInv;
using series_detail::kInvPair;
using series_detail::Lanes;

namespace {

// error_series with and without a residual torque (kResidual: u_residual != 0), each compiled
// without the other's branches.
template <bool kResidual>
int series(const Model& model, const DesiredTrajectory& trajectory, double u_residual, double t0,
           const Vec4& x, const TaylorTruncation<4>& truncation, double (*c)[kMaxTaylorOrder + 1]) {
  constexpr int M = kMaxTaylorOrder + 1;
  const Model::Constants& k = model.constants();
  const Parameters& p = model.parameters();
  const int p_max = std::clamp(truncation.max_order, 2, kMaxTaylorOrder);
  const int p_min = std::clamp(truncation.min_order, 2, p_max);
  // y_d(t0 + τ) (Eq. 16) shifted to t0 (repeated synthetic division), or y_set from T_set on.
  double Y[M + 2] = {trajectory.y_set()};
  if (t0 < trajectory.T_set()) {
    const auto& a = trajectory.coefficients();
    for (int i = 0; i < 6; ++i) Y[i] = a[i];
    for (int i = 0; i < 5; ++i)
      for (int j = 4; j >= i; --j) Y[j] += t0 * Y[j + 1];
  }
  // (ÿ_d, ẏ_d) at orders 0 ... 4 (0 past them).
  Lanes YD[5];
  for (int j = 0; j < 5; ++j) YD[j] = Lanes{(j + 1) * (j + 2) * Y[j + 2], (j + 1) * Y[j + 1]};
  // The series, order by order. Of the state: θ1 (Th), e (E), θ̇1 (Om), ė (dE): c's rows. Lanes:
  // (cos, sin) of θ1 + φ, θ2 + φ and y; n θ1_n, n θ2_n, n y_n broadcast; (ÿ, ẏ); (G, cos y) with
  // G = sin(y) ẏ; (X2, F) = (2 θ̇1 - ẏ, θ̈1). θ̈1 = T2 / D by the division's recurrence, D_0 F_n =
  // T2_n - Σ_{j≥1} D_j F_{n-j} with D_j = -2 m_L r b cos(y)_j. With a residual, g = D / det by
  // det_0 g_n = D_n - Σ_{j≥1} det_j g_{n-j}, det_n = M33 M44 δ_n0 - (m_L r b)² (cos² y)_n: the
  // lanes (cos y, det) and (cos y, g). The sums over j run in two fused loops: the sines and
  // cosines first (order n of cos y feeds ÿ_n through g), then the products, their j = 0 and
  // j = n terms outside.
  Lanes SC1[M], SC2[M], SCY[M], JT1[M], JT2[M], JY[M], DD[M], GC[M], XF[M], CD[M], CG[M];
  double* Th = c[0];
  double* E = c[1];
  double* Om = c[2];
  double* dE = c[3];
  Th[0] = x[0];
  E[0] = x[1];
  Om[0] = x[2];
  dE[0] = x[3];
  const double mLrb = k.mL_r_b, two_mLrb = 2 * mLrb, mLrb2 = mLrb * mLrb;
  const double phi = p.phi, kp = p.k_p, kd = p.k_d;
  {
    const double y0 = Y[0] + E[0];
    double sy, cy, s1, c1, s2, c2;
    sin_cos(y0, &sy, &cy);
    sin_cos2(Th[0] + phi, (Th[0] - y0) + phi, &s1, &c1, &s2, &c2);
    SCY[0] = Lanes{cy, sy};
    SC1[0] = Lanes{c1, s1};
    SC2[0] = Lanes{c2, s2};
  }
  const double cy0 = SCY[0][0];
  const double D0 = k.M33 + k.M44 - two_mLrb * cy0, inv_D0 = 1.0 / D0;
  const double det0 = k.M33 * k.M44 - mLrb2 * (cy0 * cy0), inv_det0 = 1.0 / det0;
  const double hs = truncation.h / 0.9;  // the stepper's safety factor (taylor.h)
  double pw = 1, last_norm = 0;
  for (int n = 0;; ++n) {
    // y = y_d + e and θ2 = θ1 - y at order n, and the sines and cosines.
    if (n > 0) {
      const double yn = Y[n] + E[n], t1 = n * Th[n], t2 = n * (Th[n] - yn), ty = n * yn;
      JT1[n] = Lanes{t1, t1};
      JT2[n] = Lanes{t2, t2};
      JY[n] = Lanes{ty, ty};
      Lanes a1 = {0, 0}, a2 = {0, 0}, ay = {0, 0};
      for (int j = 1; j <= n; ++j) {
        a1 += JT1[j] * SC1[n - j];
        a2 += JT2[j] * SC2[n - j];
        ay += JY[j] * SCY[n - j];
      }
      SC1[n] = Lanes{a1[1], a1[0]} * kInvPair.v[n];
      SC2[n] = Lanes{a2[1], a2[0]} * kInvPair.v[n];
      SCY[n] = Lanes{ay[1], ay[0]} * kInvPair.v[n];
    }
    const double cyn = SCY[n][0];
    // The products' terms 0 < j < n: (cos(y)_j ÿ_{n-j}, sin(y)_j ẏ_{n-j}), (G_j X2_{n-j},
    // cos(y)_j F_{n-j}), (cos(y)_j cos(y)_{n-j}, det_j g_{n-j}).
    Lanes accag = {0, 0}, acc3 = {0, 0}, accg = {0, 0};
    if constexpr (kResidual) {
      for (int j = 1; j < n; ++j) {
        accag += SCY[j] * DD[n - j];
        acc3 += GC[j] * XF[n - j];
        accg += CD[j] * CG[n - j];
      }
    } else {
      for (int j = 1; j < n; ++j) {
        accag += SCY[j] * DD[n - j];
        acc3 += GC[j] * XF[n - j];
      }
    }
    // ë = -k_d ė - k_p e + g u_residual (Eqs. 14-15), and ÿ = ÿ_d + ë, ẏ = ẏ_d + ė.
    double ddE = -kd * dE[n] - kp * E[n];
    if constexpr (kResidual) {
      double g;
      if (n == 0) {
        CD[0] = Lanes{cy0, det0};
        g = D0 * inv_det0;
      } else {
        const double det = -mLrb2 * (accg[0] + 2 * (cyn * cy0));
        CD[n] = Lanes{cyn, det};
        g = (-two_mLrb * cyn - accg[1] - det * CG[0][1]) * inv_det0;
      }
      CG[n] = Lanes{cyn, g};
      ddE += u_residual * g;
    }
    DD[n] = Lanes{ddE, dE[n]};
    if (n < 5) DD[n] += YD[n];
    const double ddy = DD[n][0], dy = DD[n][1];
    if (n > 0) accag += SCY[n] * DD[0];
    accag += SCY[0] * DD[n];  // (cos(y) ÿ, sin(y) ẏ) at order n
    GC[n] = Lanes{accag[1], cyn};
    if (n > 0) acc3 += GC[n] * XF[0];
    const double A = k.M44 * ddy - mLrb * accag[0];
    const double X2 = 2 * Om[n] - dy;
    const double P = GC[0][0] * X2 + acc3[0];  // sin(y) ẏ (2 θ̇1 - ẏ)
    const double T2 = A + k.m2_g * SC1[n][1] - k.mL_b_g * SC2[n][1] - mLrb * P;
    const double F = (T2 + two_mLrb * acc3[1]) * inv_D0;
    XF[n] = Lanes{X2, F};
    Th[n + 1] = Om[n] * kInv.v[n + 1];
    Om[n + 1] = F * kInv.v[n + 1];
    E[n + 1] = dE[n] * kInv.v[n + 1];
    dE[n + 1] = ddE * kInv.v[n + 1];
    // Truncation: the last two terms at the step h within the tolerance (taylor.h), from the
    // order before the lowest it may stop at.
    pw *= hs;
    if (n + 2 < p_min) continue;
    const double norm = std::max(std::max(std::abs(Th[n + 1]) * truncation.w[0],
                                          std::abs(E[n + 1]) * truncation.w[1]),
                                 std::max(std::abs(Om[n + 1]) * truncation.w[2],
                                          std::abs(dE[n + 1]) * truncation.w[3])) *
                        pw;
    if (n + 1 >= p_max || (n + 1 >= p_min && norm <= 1 && last_norm <= 1)) return n + 1;
    last_norm = norm;
  }
}

}  // namespace

int error_series(const Model& model, const DesiredTrajectory& trajectory, double u_residual,
                 double t0, const Vec4& x, const TaylorTruncation<4>& truncation,
                 double (*c)[kMaxTaylorOrder + 1]) {
  if (u_residual != 0) return series<true>(model, trajectory, u_residual, t0, x, truncation, c);
  return series<false>(model, trajectory, u_residual, t0, x, truncation, c);
}

}  // namespace wheelgait
