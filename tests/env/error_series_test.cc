// Tests of the full model's Taylor series in output-error coordinates (error_series.cc) on a
// Table II stride: its first two coefficients are the rate form's f (stride.cc's ErrorRhs, re-made
// here from ClosedLoop::rate) and f's derivative along the flow, with and without a residual
// torque; it sums to a tight DOP853 solution over a step, and re-expands along itself (its high
// orders); on the zero dynamics (e = ė = 0, no residual) it is zero_dynamics_series; it stops
// where TaylorTruncation says, at orders that fall with the step and the tolerance; and a
// TaylorStepper on it, in ticks of a new residual torque, follows the tolerance.
#include "wheelgait/error_series.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "wheelgait/dop853.h"
#include "wheelgait/impact.h"
#include "wheelgait/zero_dynamics.h"

namespace wheelgait {
namespace {

using Coeffs = double[4][kMaxTaylorOrder + 1];

// Table II at the fixed point's T_set, y_d planned from the Eq. (20) start's post-impact state
// (the wheel gait: y_d runs from y⁺ = -0.5 to y_set = α - 2π in T_set).
struct StrideCase {
  Parameters p = [] {
    Parameters q;
    q.T_set = 1.1284205476;
    return q;
  }();
  Model model{p};
  State post = apply_impact(model, paper_initial_state(p, 1.5)).post;
  DesiredTrajectory traj =
      DesiredTrajectory::plan(output(post), output_rate(post), p.y_set(), p.T_set);
  // The post-impact state in output-error coordinates [θ1, e, θ̇1, ė] (e = ė = 0: Eq. 17).
  Vec4 x0() const {
    const DesiredTrajectory::Point d = traj(0);
    return Vec4(post[0], output(post) - d.y, post[2], output_rate(post) - d.dy);
  }
};

// The rate form on [θ1, e, θ̇1, ė], as stride.cc's ErrorRhs::rate and SeriesRhs::at_end: the
// stance state s from x and y_d(t), ClosedLoop's rate there, and ë = ÿ - ÿ_d.
struct ErrorRate {
  const Model* model;
  const DesiredTrajectory* traj;
  double u_residual;
  Vec4 operator()(double t, const Vec4& x) const {
    const DesiredTrajectory::Point d = (*traj)(t);
    const State s(x[0], x[0] - d.y - x[1], x[2], x[2] - d.dy - x[3]);
    const ClosedLoopRate r = ClosedLoop(*model, *traj, u_residual).rate(d, s);
    return Vec4(x[2], x[3], r.ds[2], (r.ds[2] - r.ds[3]) - d.ddy);
  }
};

// The flow backwards from t0: z(σ) = x(t0 - σ), z' = -f(t0 - σ, z).
struct Reversed {
  ErrorRate f;
  double t0;
  Vec4 operator()(double sigma, const Vec4& z) const { return -f(t0 - sigma, z); }
};

// The right-hand side of the Taylor stepper: the series at a step's start, f at its end.
struct SeriesRhs {
  ErrorRate f;
  int series(double t, const Vec4& x, const TaylorTruncation<4>& tr,
             double (*c)[kMaxTaylorOrder + 1]) const {
    return error_series(*f.model, *f.traj, f.u_residual, t, x, tr, c);
  }
  Vec4 at_end(double t, const Vec4& x) const { return f(t, x); }
};

// DOP853 at rtol = atol = tol from (t0, x0) to t1 (NaN if a step fails).
template <class Rhs>
Vec4 integrate(Rhs rhs, double t0, const Vec4& x0, double t1, double tol = 1e-14) {
  Dop853<4> s(tol, tol, 1.0);
  s.reset(rhs, t0, x0);
  while (s.t() < t1)
    if (!s.step(rhs, t1)) return Vec4::Constant(std::nan(""));
  return s.y();
}

// The stepper's truncation for rtol = atol = tol at x.
TaylorTruncation<4> truncation(double h, double tol, const Vec4& x, int min_order, int max_order) {
  TaylorTruncation<4> tr{h, {}, min_order, max_order};
  for (int i = 0; i < 4; ++i) tr.w[i] = 1 / (tol + tol * std::abs(x[i]));
  return tr;
}

// Σ c[i][k] τ^k, k ≤ order.
Vec4 sum_series(const double (*c)[kMaxTaylorOrder + 1], int order, double tau) {
  Vec4 y;
  for (int i = 0; i < 4; ++i) {
    double v = c[i][order];
    for (int k = order - 1; k >= 0; --k) v = v * tau + c[i][k];
    y[i] = v;
  }
  return y;
}

// θ1, θ̇1 of the stride (no residual: on the zero dynamics) at t0, with the output error (e, ė)
// put in by hand.
Vec4 mid_stride(const StrideCase& sc, double t0, double e, double de) {
  const Vec4 x = integrate(ErrorRate{&sc.model, &sc.traj, 0.0}, 0.0, sc.x0(), t0);
  return Vec4(x[0], e, x[2], de);
}

TEST(ErrorSeries, TheFirstTwoCoefficientsAreTheRateAndItsDerivativeAlongTheFlow) {
  // At t0 = 0.05, 0.5, 0.9 s of the stride with e = 1e-3, ė = -0.02 (so the output error's terms
  // are exercised), u_residual = 0 and 0.3. c[i][1] is f_i of the rate form: θ̇1 and ė exactly;
  // θ̈1 to 2.5e-15 and ë to 1.8e-14 of the size of the rate form's terms, 1 + |θ̈1| + |θ̈2| +
  // |ÿ_d| (15-53 here; bound 1e-13): ë = ÿ - ÿ_d there cancels (measured 8.9e-13 absolute at
  // ë = -0.5, 1.8e-12 of |ë|), while the series has ë = -k_d ė - k_p e + g u directly (with no
  // residual exactly -k_d ė - k_p e). 2 c[i][2] is d f_i / dt along the flow, by the 5-point
  // central difference of f on DOP853 at 1e-14 (backwards in time on the reversed flow) at
  // δ = 2e-4 and 1e-4, Richardson-extrapolated (error O(δ⁶)): measured 4.6e-11 relative at worst,
  // the differences' round-off (the un-extrapolated difference at 1e-4 errs by up to 2.9e-10;
  // at 4e-4 by 6.9e-8); bound 2e-10. The residual moves 2 c[3][2] from 100 to -270 at 0.5 s.
  const StrideCase sc;
  const Parameters& p = sc.p;
  double worst_rate = 0, worst_derivative = 0, residual_shift = 0;
  for (double t0 : {0.05, 0.5, 0.9}) {
    const Vec4 x = mid_stride(sc, t0, 1e-3, -0.02);
    ASSERT_TRUE(x.allFinite());
    double c3_2_without = 0;
    for (double u : {0.0, 0.3}) {
      const ErrorRate f{&sc.model, &sc.traj, u};
      Coeffs c;
      const int n = error_series(sc.model, sc.traj, u, t0, x, truncation(0.05, 1e-10, x, 6, 24), c);
      ASSERT_GE(n, 6);
      for (int i = 0; i < 4; ++i) EXPECT_EQ(c[i][0], x[i]);
      const Vec4 f0 = f(t0, x);
      EXPECT_EQ(c[0][1], f0[0]);
      EXPECT_EQ(c[1][1], f0[1]);
      if (u == 0) {
        EXPECT_EQ(c[3][1], -p.k_d * x[3] - p.k_p * x[1]);
      }
      const DesiredTrajectory::Point d = sc.traj(t0);
      const State s(x[0], x[0] - d.y - x[1], x[2], x[2] - d.dy - x[3]);
      const ClosedLoopRate r = ClosedLoop(sc.model, sc.traj, u).rate(d, s);
      const double scale = 1 + std::abs(r.ds[2]) + std::abs(r.ds[3]) + std::abs(d.ddy);
      for (int i = 2; i < 4; ++i) {
        const double rel = std::abs(c[i][1] - f0[i]) / scale;
        worst_rate = std::max(worst_rate, rel);
        EXPECT_LT(rel, 1e-13) << "t0 " << t0 << " u " << u << " i " << i;
      }
      // f along the flow at t0 + σ.
      auto f_at = [&](double sigma) {
        const Vec4 xs = sigma > 0 ? integrate(f, t0, x, t0 + sigma)
                                  : integrate(Reversed{f, t0}, 0.0, x, -sigma);
        return Vec4(f(t0 + sigma, xs));
      };
      auto central = [&](double del) {
        return Vec4((f_at(-2 * del) - 8 * f_at(-del) + 8 * f_at(del) - f_at(2 * del)) / (12 * del));
      };
      const Vec4 df = (16 * central(1e-4) - central(2e-4)) / 15;
      ASSERT_TRUE(df.allFinite());
      for (int i = 0; i < 4; ++i) {
        const double rel = std::abs(2 * c[i][2] - df[i]) / std::abs(df[i]);
        worst_derivative = std::max(worst_derivative, rel);
        EXPECT_LT(rel, 2e-10) << "t0 " << t0 << " u " << u << " i " << i;
      }
      if (u == 0) {
        c3_2_without = c[3][2];
      } else {
        residual_shift = std::max(residual_shift, std::abs(c[3][2] - c3_2_without));
      }
    }
  }
  EXPECT_GT(worst_rate, 0);       // the two forms differ: the comparison is not of one computation
  EXPECT_GT(residual_shift, 10);  // the residual's terms enter c[3][2] (measured 185 at 0.5 s)
}

TEST(ErrorSeries, SumsToTheSolutionOverAStep) {
  // From t0 = 0.05, 0.5, 0.9 s (e = 1e-3, ė = -0.02), u_residual 0, 0.2, -0.2, the series at
  // τ = h against DOP853 at rtol = atol = 1e-14 over [t0, t0 + h] (which differs from DOP853 at
  // 1e-13 by 6e-14 at most; bound 2e-13), the series truncated for a tolerance of 1e-15 (orders
  // 6 ... 24). Measured: h = 0.01 at orders 15-17, 2.8e-14 at worst (bound 1e-13); h = 0.02 at
  // orders 19-22, 1.3e-14 (bound 1e-13); h = 0.05 at the largest order, 24, which the tolerance
  // does not reach there: 1e-9 at worst, 3e-13 at best (bound 3e-9), 0.04-0.23x the series' last
  // two terms, max |c_i[k]| h^k over k = 23, 24 (bound 1x: the error is the truncation's), and
  // the series cut at order 8 errs by 3.3e-4 ... 5.6e-3 there (the comparison sees the high
  // orders). The output error's fast modes (e^(-50 m τ) from its m-th powers in y's sines and
  // cosines, k_p = 2500, k_d = 100) keep the high-order terms large: on the zero dynamics
  // (e = ė = 0, no residual) the same h = 0.05 stops at orders 20-22 within 1.1e-14 (bound
  // 1e-13).
  const StrideCase sc;
  double worst01 = 0, worst02 = 0, worst05 = 0, worst_ref = 0, worst_tail = 0, best8 = 1;
  for (double t0 : {0.05, 0.5, 0.9}) {
    for (double u : {0.0, 0.2, -0.2}) {
      const Vec4 x = mid_stride(sc, t0, 1e-3, -0.02);
      const ErrorRate f{&sc.model, &sc.traj, u};
      for (double h : {0.01, 0.02, 0.05}) {
        Coeffs c;
        const int n = error_series(sc.model, sc.traj, u, t0, x,
                                   truncation(h, 1e-15, x, 6, kMaxTaylorOrder), c);
        const Vec4 ref = integrate(f, t0, x, t0 + h);
        ASSERT_TRUE(ref.allFinite());
        worst_ref =
            std::max(worst_ref, (integrate(f, t0, x, t0 + h, 1e-13) - ref).cwiseAbs().maxCoeff());
        const double err = (sum_series(c, n, h) - ref).cwiseAbs().maxCoeff();
        if (h == 0.01) {
          worst01 = std::max(worst01, err);
          EXPECT_LT(n, kMaxTaylorOrder) << "t0 " << t0 << " u " << u;
          EXPECT_LT(err, 1e-13) << "t0 " << t0 << " u " << u;
        } else if (h == 0.02) {
          worst02 = std::max(worst02, err);
          EXPECT_LT(n, kMaxTaylorOrder) << "t0 " << t0 << " u " << u;
          EXPECT_GE(n, 16) << "t0 " << t0 << " u " << u;
          EXPECT_LT(err, 1e-13) << "t0 " << t0 << " u " << u;
        } else {
          worst05 = std::max(worst05, err);
          EXPECT_EQ(n, kMaxTaylorOrder) << "t0 " << t0 << " u " << u;
          EXPECT_LT(err, 3e-9) << "t0 " << t0 << " u " << u;
          double tail = 0;
          for (int k = n - 1; k <= n; ++k)
            for (int i = 0; i < 4; ++i) tail = std::max(tail, std::abs(c[i][k]) * std::pow(h, k));
          worst_tail = std::max(worst_tail, err / tail);
          EXPECT_LT(err, tail) << "t0 " << t0 << " u " << u;
          best8 = std::min(best8, (sum_series(c, 8, h) - ref).cwiseAbs().maxCoeff());
        }
      }
    }
    // On the zero dynamics the step of 0.05 s converges.
    const Vec4 z = mid_stride(sc, t0, 0, 0);
    Coeffs c;
    const int n = error_series(sc.model, sc.traj, 0.0, t0, z,
                               truncation(0.05, 1e-15, z, 6, kMaxTaylorOrder), c);
    EXPECT_LT(n, kMaxTaylorOrder) << "t0 " << t0;
    const Vec4 ref = integrate(ErrorRate{&sc.model, &sc.traj, 0.0}, t0, z, t0 + 0.05);
    EXPECT_LT((sum_series(c, n, 0.05) - ref).cwiseAbs().maxCoeff(), 1e-13) << "t0 " << t0;
  }
  EXPECT_LT(worst_ref, 2e-13);  // the reference itself
  EXPECT_GT(best8, 1e-4);       // the orders above 8 matter at 0.05 s
  EXPECT_GT(worst05, 1e-11);    // and 24 is not enough there (the bound above is not slack)
}

TEST(ErrorSeries, TheSeriesAtALaterPointIsItsOwnReExpansion) {
  // The high orders with the output error and a residual, which a sum over a step checks only
  // to about 1e-4 of their contribution: the series at t0 + s through the series' own state there
  // is the series at t0 re-expanded, c'_j = Σ_{k ≥ j} C(k, j) c_k s^(k-j), which no truncated or
  // wrong recurrence satisfies. At t0 = 0.05, 0.5, 0.9 s (e = 1e-3, ė = -0.02), u_residual 0,
  // 0.3, -0.2, both at order 24, s = 0.002: orders 0 ... 13 agree within 4.3e-15 of the sum of
  // the re-expansion's |terms| (bound 3e-14); from order 14 the terms past 24 that the
  // re-expansion leaves out show (1.2e-14 ... 6.9e-14 at 14, 1e-4 at 20).
  const StrideCase sc;
  const double s = 0.002;
  double worst = 0;
  for (double t0 : {0.05, 0.5, 0.9}) {
    const Vec4 x = mid_stride(sc, t0, 1e-3, -0.02);
    for (double u : {0.0, 0.3, -0.2}) {
      Coeffs c, later;
      ASSERT_EQ(error_series(sc.model, sc.traj, u, t0, x, truncation(0.05, 1e-15, x, 24, 24), c),
                24);
      const Vec4 x1 = sum_series(c, 24, s);
      ASSERT_EQ(error_series(sc.model, sc.traj, u, t0 + s, x1, truncation(0.05, 1e-15, x1, 24, 24),
                             later),
                24);
      for (int j = 0; j <= 13; ++j) {
        for (int i = 0; i < 4; ++i) {
          double r = 0, size = 0;
          for (int k = 24; k >= j; --k) {
            double binom = 1;  // C(k, j), exact in doubles here
            for (int m = 1; m <= j; ++m) binom = binom * (k - j + m) / m;
            const double term = binom * c[i][k] * std::pow(s, k - j);
            r += term;
            size += std::abs(term);
          }
          const double rel = std::abs(r - later[i][j]) / size;
          worst = std::max(worst, rel);
          EXPECT_LT(rel, 3e-14) << "t0 " << t0 << " u " << u << " j " << j << " i " << i;
        }
      }
    }
  }
  EXPECT_LT(worst, 3e-14);
}

TEST(ErrorSeries, OnTheZeroDynamicsItIsTheZeroDynamicsSeries) {
  // With e = ė = 0 and no residual, y = y_d and the equations are the zero dynamics': at the
  // post-impact state and on the stride at 0.3 ... 1.1 s, at T_set and after it (y_d = y_set),
  // both at order 24, θ1's and θ̇1's coefficients are zero_dynamics_series' within 8.3e-14
  // relative per coefficient (at order 19 at 0.3 s, |c| = 3.6e5; elsewhere 1.2e-14 at most, and
  // bit for bit at 0 and from T_set on); bound 1e-12. e's and ė's are exactly 0 (ë = -k_d 0 -
  // k_p 0 at every order).
  const StrideCase sc;
  double worst = 0;
  for (double t0 : {0.0, 0.3, 0.5, 0.9, 1.1, sc.p.T_set, sc.p.T_set + 0.1}) {
    const Vec4 x = t0 == 0 ? sc.x0() : mid_stride(sc, t0, 0, 0);
    ASSERT_EQ(x[1], 0);
    ASSERT_EQ(x[3], 0);
    Coeffs c;
    double z[2][kMaxTaylorOrder + 1];
    ASSERT_EQ(error_series(sc.model, sc.traj, 0.0, t0, x, truncation(0.05, 1e-10, x, 24, 24), c),
              24);
    const TaylorTruncation<2> tr2{0.05, {1e10, 1e10}, 24, 24};
    ASSERT_EQ(zero_dynamics_series(sc.model, sc.traj, t0, x[0], x[2], tr2, z), 24);
    for (int k = 0; k <= 24; ++k) {
      for (int i = 0; i < 2; ++i) {
        const double a = c[2 * i][k], b = z[i][k];
        const double rel = b == 0 ? std::abs(a) : std::abs(a - b) / std::abs(b);
        worst = std::max(worst, rel);
        EXPECT_LT(rel, 1e-12) << "t0 " << t0 << " k " << k << " i " << i;
      }
      EXPECT_EQ(c[1][k], 0) << "t0 " << t0 << " k " << k;
      EXPECT_EQ(c[3][k], 0) << "t0 " << t0 << " k " << k;
    }
  }
  EXPECT_LT(worst, 1e-12);
}

TEST(ErrorSeries, StopsWhereTheTruncationSays) {
  // At t0 = 0.05, 0.5, 0.9 s (e = 1e-3, ė = -0.02), u_residual 0, 0.3, -0.2: the returned order
  // n is in [min_order, max_order] (min_order below 2 raised to 2, max_order above 24 lowered to
  // 24); the coefficients to n are those of the whole series (order 24) bit for bit; n is the
  // first order from min_order whose terms n - 1 and n, |c_i[k]| w_i (h / 0.9)^k, are at most 1,
  // else max_order. A tiny h stops at min_order, a huge one at max_order.
  const StrideCase sc;
  int stops_inside = 0;
  for (double t0 : {0.05, 0.5, 0.9}) {
    const Vec4 x = mid_stride(sc, t0, 1e-3, -0.02);
    for (double u : {0.0, 0.3, -0.2}) {
      Coeffs full;
      ASSERT_EQ(error_series(sc.model, sc.traj, u, t0, x, truncation(1.0, 1e-10, x, 24, 24), full),
                24);
      for (double tol : {1e-6, 1e-10, 1e-14}) {
        for (double h : {1e-18, 1e-3, 0.01, 0.03, 0.1, 100.0}) {
          for (int min_order : {0, 2, 6}) {
            for (int max_order : {10, 24, 30}) {
              const TaylorTruncation<4> tr = truncation(h, tol, x, min_order, max_order);
              Coeffs c;
              const int n = error_series(sc.model, sc.traj, u, t0, x, tr, c);
              const int lo = std::max(min_order, 2), hi = std::min(max_order, kMaxTaylorOrder);
              ASSERT_GE(n, lo);
              ASSERT_LE(n, hi);
              for (int k = 0; k <= n; ++k)
                for (int i = 0; i < 4; ++i) EXPECT_EQ(c[i][k], full[i][k]) << k << " " << i;
              auto within = [&](int k) {
                const double hk = std::pow(h / 0.9, k);
                for (int i = 0; i < 4; ++i)
                  if (!(std::abs(full[i][k]) * tr.w[i] * hk <= 1)) return false;
                return true;
              };
              int expected = hi;
              for (int m = lo; m < hi; ++m)
                if (within(m - 1) && within(m)) {
                  expected = m;
                  break;
                }
              EXPECT_EQ(n, expected) << "t0 " << t0 << " u " << u << " h " << h << " tol " << tol
                                     << " min " << min_order << " max " << max_order;
              if (h == 1e-18) {
                EXPECT_EQ(n, lo);
              }
              if (h == 100.0) {
                EXPECT_EQ(n, hi);
              }
              if (n > lo && n < hi) ++stops_inside;
            }
          }
        }
      }
    }
  }
  EXPECT_GT(stops_inside, 300);  // the rule between the bounds is exercised
}

TEST(ErrorSeries, TheOrderFallsWithTheStepAndTheTolerance) {
  // At 0.5 s (e = 1e-3, ė = -0.02), min_order 6, max_order 24. Measured at 1e-10, h = 0.1, 0.05,
  // 0.02, 0.01, 0.001: orders 24, 24, 15, 12, 7 without a residual and 24, 24, 16, 12, 7 with
  // 0.3 (h = 0.05 vs 0.01: 24, the largest, vs 12); at h = 0.01 and tolerances 1e-14, 1e-10,
  // 1e-8, 1e-6: 15, 12, 10, 8 with either. The order never rises as h shrinks or the tolerance
  // loosens, and falls strictly over the steps and tolerances below where it stops inside.
  const StrideCase sc;
  const Vec4 x = mid_stride(sc, 0.5, 1e-3, -0.02);
  auto order = [&](double u, double h, double tol) {
    Coeffs c;
    return error_series(sc.model, sc.traj, u, 0.5, x, truncation(h, tol, x, 6, 24), c);
  };
  for (double u : {0.0, 0.3}) {
    int last = kMaxTaylorOrder;
    for (double h : {0.1, 0.05, 0.02, 0.01, 0.001}) {
      const int n = order(u, h, 1e-10);
      EXPECT_LE(n, last) << "u " << u << " h " << h;
      if (h < 0.05) {
        EXPECT_LT(n, last) << "u " << u << " h " << h;
      }
      last = n;
    }
    EXPECT_EQ(order(u, 0.05, 1e-10), kMaxTaylorOrder) << "u " << u;
    EXPECT_LE(order(u, 0.01, 1e-10), 14) << "u " << u;
    EXPECT_GE(order(u, 0.01, 1e-10), 10) << "u " << u;
    EXPECT_LE(order(u, 0.001, 1e-10), 8) << "u " << u;
    last = kMaxTaylorOrder + 1;
    for (double tol : {1e-14, 1e-10, 1e-8, 1e-6}) {
      const int n = order(u, 0.01, tol);
      EXPECT_LT(n, last) << "u " << u << " tol " << tol;
      last = n;
    }
    EXPECT_LT(order(u, 0.01, 1e-14), kMaxTaylorOrder) << "u " << u;
    EXPECT_GT(order(u, 0.01, 1e-6), 6) << "u " << u;  // above min_order: the rule, not the floor
  }
}

TEST(ErrorSeries, TheTaylorStepperInTicksFollowsTheTolerance) {
  // The Table II stride's first 1.0 s (before T_set) in ticks of 0.01 s, a seeded new residual in
  // ±0.2 each tick (the stepper restarted at each, as the walker's), the stepper at rtol = atol =
  // tol against DOP853 at 1e-14 on the same ticks (which differs from DOP853 at 1e-13 by 4e-14;
  // bound 2e-13). Measured at the end, tol 1e-6, 1e-8, 1e-10: the max abs error 8.7e-9, 1.8e-10,
  // 1.1e-12, 0.0087, 0.018, 0.011 of tol (bound 0.1, within the 10x tol asked of a stepper; 1e-3
  // below: the order is not wasted), falling 49x and 167x a step of two decades (bound 10x); one
  // step a tick (100), at a mean order of 8.0, 9.9, 11.7.
  const StrideCase sc;
  std::mt19937_64 gen(2024);
  std::uniform_real_distribution<double> residual(-0.2, 0.2);
  std::vector<double> u(100);
  for (double& v : u) v = residual(gen);
  Vec4 ref = sc.x0(), ref13 = sc.x0();
  for (int k = 0; k < 100; ++k) {
    const ErrorRate f{&sc.model, &sc.traj, u[k]};
    ref = integrate(f, k * 0.01, ref, (k + 1) * 0.01);
    ref13 = integrate(f, k * 0.01, ref13, (k + 1) * 0.01, 1e-13);
  }
  ASSERT_TRUE(ref.allFinite());
  EXPECT_LT((ref - ref13).cwiseAbs().maxCoeff(), 2e-13);
  EXPECT_GT(std::abs(ref[1]), 1e-5);  // the residuals keep the output error off 0 (1.9e-4)
  double last_err = 1;
  for (double tol : {1e-6, 1e-8, 1e-10}) {
    TaylorStepper<4> s(tol, tol, 0.1);
    Vec4 y = sc.x0();
    long steps = 0;
    for (int k = 0; k < 100; ++k) {
      SeriesRhs rhs{{&sc.model, &sc.traj, u[k]}};
      s.reset(rhs, k * 0.01, y);
      const double t1 = (k + 1) * 0.01;
      while (s.t() < t1) {
        ASSERT_TRUE(s.step(rhs, t1)) << "tol " << tol << " tick " << k;
        ++steps;
      }
      ASSERT_EQ(s.t(), t1);
      y = s.y();
    }
    const double err = (y - ref).cwiseAbs().maxCoeff();
    EXPECT_LT(err / tol, 0.1) << "tol " << tol;
    EXPECT_GT(err / tol, 1e-3) << "tol " << tol;
    EXPECT_LT(err, last_err / 10) << "tol " << tol;
    EXPECT_EQ(steps, 100) << "tol " << tol;
    EXPECT_TRUE(s.consistent());
    last_err = err;
  }
}

}  // namespace
}  // namespace wheelgait
