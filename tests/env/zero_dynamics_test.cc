// Tests of the hybrid zero dynamics (zero_dynamics.cc): on the manifold y = y_d(t) they give
// the closed loop's θ̈, u and λ (Eqs. 4, 5, 14 with e = ė = 0), and the θ rows of Eq. (1) hold;
// their Taylor series (zero_dynamics_series) starts on the rate, sums to the solution, and stops
// where TaylorTruncation says.
#include "wheelgait/zero_dynamics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "wheelgait/impact.h"

namespace wheelgait {
namespace {

TEST(ZeroDynamics, AgreesWithTheClosedLoopOnTheManifold) {
  const Model model{Parameters{}};
  const Parameters& p = model.parameters();
  std::mt19937_64 gen(7);
  std::uniform_real_distribution<double> angle(-0.4, 0.4), rate(-2.0, 2.0), time(0.0, 1.3);
  for (int i = 0; i < 200; ++i) {
    const State post(angle(gen), -angle(gen), rate(gen), rate(gen));
    const DesiredTrajectory traj =
        DesiredTrajectory::plan(output(post), output_rate(post), p.y_set(), p.T_set);
    const double t = time(gen);
    const DesiredTrajectory::Point d = traj(t);
    const double theta1 = angle(gen), dtheta1 = rate(gen);
    const State s = zero_dynamics_state(d, theta1, dtheta1);
    EXPECT_NEAR(output(s), d.y, 1e-15);  // y = θ1 - θ2 = y_d (Eq. 12)
    EXPECT_NEAR(output_rate(s), d.dy, 1e-15);
    const ClosedLoopEval z = zero_dynamics_evaluate(model, d, theta1, dtheta1);
    const ClosedLoopEval f = ClosedLoop(model, traj, 0.0).evaluate(t, s);
    const double scale = 1 + f.ds.cwiseAbs().maxCoeff();
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(z.ds[k], f.ds[k], 1e-12 * scale) << i << " " << k;
    EXPECT_NEAR(z.u, f.u, 1e-12 * (1 + std::abs(f.u))) << i;
    EXPECT_NEAR(z.lambda[0], f.lambda[0], 1e-11 * (1 + f.lambda.norm())) << i;
    EXPECT_NEAR(z.lambda[1], f.lambda[1], 1e-11 * (1 + f.lambda.norm())) << i;
    EXPECT_NEAR(z.ds[2] - z.ds[3], d.ddy, 1e-12 * scale);  // ÿ = ÿ_d
    // The θ rows of Eq. (1): M_θθ θ̈ + h_θ = S_θ u, S_θ = [1, -1].
    const StanceTerms terms = stance_terms(model, s);
    const Vec2 lhs = terms.M_tt * z.ds.tail<2>() + terms.h_t;
    EXPECT_NEAR(lhs[0], z.u, 1e-11 * scale);
    EXPECT_NEAR(lhs[1], -z.u, 1e-11 * scale);
  }
}

TEST(ZeroDynamics, TheLeanRateIsTheEvaluationsBitForBit) {
  // The integrator's stages take zero_dynamics_rate: the same θ̈1 and u, without λ.
  const Model model{Parameters{}};
  const Parameters& p = model.parameters();
  std::mt19937_64 gen(11);
  std::uniform_real_distribution<double> angle(-0.4, 0.4), rate(-2.0, 2.0), time(0.0, 1.3);
  for (int i = 0; i < 200; ++i) {
    const DesiredTrajectory traj =
        DesiredTrajectory::plan(-2 * angle(gen), rate(gen), p.y_set(), p.T_set);
    const DesiredTrajectory::Point d = traj(time(gen));
    const double theta1 = angle(gen), dtheta1 = rate(gen);
    const ClosedLoopEval z = zero_dynamics_evaluate(model, d, theta1, dtheta1);
    const ZeroDynamicsRate r = zero_dynamics_rate(model, d, theta1, dtheta1);
    EXPECT_EQ(r.ddtheta1, z.ds[2]) << i;
    EXPECT_EQ(r.u, z.u) << i;
  }
}

TEST(ZeroDynamics, AfterTSetTheHipIsLocked) {
  const Model model{Parameters{}};
  const Parameters& p = model.parameters();
  const DesiredTrajectory traj = DesiredTrajectory::plan(-0.5, 0.6, p.y_set(), p.T_set);
  const DesiredTrajectory::Point d = traj(p.T_set + 0.05);
  const ClosedLoopEval z = zero_dynamics_evaluate(model, d, 0.2, 0.9);
  EXPECT_EQ(d.dy, 0);
  EXPECT_EQ(z.ds[0], z.ds[1]);  // θ̇1 = θ̇2
  EXPECT_NEAR(z.ds[2], z.ds[3], 1e-15);
}

// The series' setting: Table II at the fixed point's T_set, y_d planned from the Eq. (20) start's
// post-impact state (the wheel gait: y_d runs from y⁺ = -0.5 to y_set = α - 2π = -5.78).
struct SeriesCase {
  Parameters p = [] {
    Parameters q;
    q.T_set = 1.1284205476;
    return q;
  }();
  Model model{p};
  State post = apply_impact(model, paper_initial_state(p, 1.5)).post;
  DesiredTrajectory traj =
      DesiredTrajectory::plan(output(post), output_rate(post), p.y_set(), p.T_set);
};

// The stepper's truncation for rtol = atol = tol at (θ1, θ̇1).
TaylorTruncation<2> truncation(double h, double tol, double theta1, double dtheta1, int min_order,
                               int max_order) {
  return {h,
          {1 / (tol + tol * std::abs(theta1)), 1 / (tol + tol * std::abs(dtheta1))},
          min_order,
          max_order};
}

// Σ c[i][k] τ^k, k ≤ order.
Vec2 sum_series(const double (*c)[kMaxTaylorOrder + 1], int order, double tau) {
  Vec2 y;
  for (int i = 0; i < 2; ++i) {
    double v = c[i][order];
    for (int k = order - 1; k >= 0; --k) v = v * tau + c[i][k];
    y[i] = v;
  }
  return y;
}

// Classical RK4 on the zero dynamics in n steps from (t0, y) to t0 + tau.
Vec2 rk4(const Model& model, const DesiredTrajectory& traj, double t0, Vec2 y, double tau, int n) {
  auto f = [&](double t, const Vec2& x) {
    return Vec2(x[1], zero_dynamics_rate(model, traj(t), x[0], x[1]).ddtheta1);
  };
  const double h = tau / n;
  for (int i = 0; i < n; ++i) {
    const double t = t0 + i * h;
    const Vec2 k1 = f(t, y), k2 = f(t + h / 2, y + h / 2 * k1), k3 = f(t + h / 2, y + h / 2 * k2),
               k4 = f(t + h, y + h * k3);
    y += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  }
  return y;
}

TEST(ZeroDynamicsSeries, StartsOnTheStateAndTheRate) {
  // c[0] = (θ1, θ̇1) and c[0][1] = θ̇1 exactly, c[1][1] = θ̈1 of zero_dynamics_evaluate to round-off,
  // and c[0][k + 1] = c[1][k] / (k + 1) (θ1' = θ̇1, the series' reciprocal) exactly. The
  // round-off is relative to the terms of θ̈1's sum, of the size of 1 + |θ̈1| + |ÿ_d| (ÿ_d is up
  // to 26 rad/s² on this wheel gait): measured 1.9e-15 of that at worst over 400 points in
  // [0, 1.5] s (before and after T_set), up to 2.9e-14 absolute, 2.4e-14 of |θ̈1| at θ̈1 = -1.1
  // (and more where θ̈1 crosses 0).
  const SeriesCase sc;
  std::mt19937_64 gen(5);
  std::uniform_real_distribution<double> angle(-0.4, 0.4), rate(-2.0, 2.0), time(0.0, 1.5);
  double worst = 0;
  for (int i = 0; i < 400; ++i) {
    const double t0 = time(gen), theta1 = angle(gen), dtheta1 = rate(gen);
    double c[2][kMaxTaylorOrder + 1];
    const int order = zero_dynamics_series(sc.model, sc.traj, t0, theta1, dtheta1,
                                           truncation(0.05, 1e-10, theta1, dtheta1, 6, 16), c);
    ASSERT_GE(order, 6);
    const ClosedLoopEval z = zero_dynamics_evaluate(sc.model, sc.traj(t0), theta1, dtheta1);
    EXPECT_EQ(c[0][0], theta1);
    EXPECT_EQ(c[1][0], dtheta1);
    EXPECT_EQ(c[0][1], dtheta1);
    EXPECT_EQ(c[0][1], z.ds[0]);
    const double scale = 1 + std::abs(z.ds[2]) + std::abs(sc.traj(t0).ddy);
    const double rel = std::abs(c[1][1] - z.ds[2]) / scale;
    worst = std::max(worst, rel);
    for (int k = 1; k < order; ++k)
      EXPECT_EQ(c[0][k + 1], c[1][k] * (1.0 / (k + 1))) << i << " " << k;
  }
  EXPECT_LT(worst, 1e-13);
}

TEST(ZeroDynamicsSeries, SumsToTheSolution) {
  // The series at t0 summed at τ = 0.005 ... 0.04 s against classical RK4 in 1600 steps over τ
  // (it differs from RK4 in 800 steps by 6.2e-15 at most: its own error is below 1e-15), from
  // the post-impact state at 0 and from seeded states at t0 up to 1.08 s (a series never spans
  // T_set), at T_set and after it (y_d = y_set). Measured: at order 24 (min and max) 5.3e-15 at
  // worst; with the stepper's truncation at rtol = atol = 1e-14 (orders 6 ... 23) the same 5.3e-15,
  // at orders up to 19; the series cut at order 8 errs by up to 3.6e-8 (order 12: 1.7e-11), so
  // the comparison sees the high orders.
  const SeriesCase sc;
  const double T_set = sc.p.T_set;
  std::mt19937_64 gen(9);
  std::uniform_real_distribution<double> angle(-0.4, 0.4), rate(-2.0, 2.0);
  double worst24 = 0, worst_tr = 0, worst_ref = 0, worst8 = 0;
  int max_tr_order = 0;
  for (double t0 : {0.0, 0.3, 0.6, 0.9, 1.08, T_set, T_set + 0.2}) {
    for (int j = 0; j < 4; ++j) {
      const Vec2 y0 =
          t0 == 0 && j == 0 ? Vec2(sc.post[0], sc.post[2]) : Vec2(angle(gen), rate(gen));
      double c24[2][kMaxTaylorOrder + 1], ctr[2][kMaxTaylorOrder + 1];
      EXPECT_EQ(zero_dynamics_series(sc.model, sc.traj, t0, y0[0], y0[1],
                                     truncation(0.04, 1e-14, y0[0], y0[1], 24, 24), c24),
                24);
      const int tr_order = zero_dynamics_series(
          sc.model, sc.traj, t0, y0[0], y0[1],
          truncation(0.04, 1e-14, y0[0], y0[1], 6, TaylorStepper<2>::order_for(1e-14)), ctr);
      max_tr_order = std::max(max_tr_order, tr_order);
      for (double tau : {0.005, 0.01, 0.02, 0.04}) {
        const Vec2 ref = rk4(sc.model, sc.traj, t0, y0, tau, 1600);
        const Vec2 ref2 = rk4(sc.model, sc.traj, t0, y0, tau, 800);
        worst_ref = std::max(worst_ref, (ref - ref2).cwiseAbs().maxCoeff());
        const double e24 = (sum_series(c24, 24, tau) - ref).cwiseAbs().maxCoeff();
        const double etr = (sum_series(ctr, tr_order, tau) - ref).cwiseAbs().maxCoeff();
        worst24 = std::max(worst24, e24);
        worst8 = std::max(worst8, (sum_series(c24, 8, tau) - ref).cwiseAbs().maxCoeff());
        worst_tr = std::max(worst_tr, etr);
        EXPECT_LT(e24, 1e-13) << "t0 " << t0 << " tau " << tau;
        EXPECT_LT(etr, 1e-13) << "t0 " << t0 << " tau " << tau;
      }
    }
  }
  EXPECT_LT(worst_ref, 5e-14);  // the reference itself
  EXPECT_GT(worst8, 1e-9);      // the orders above 8 matter at 0.04 s
  EXPECT_LE(max_tr_order, 23);
  EXPECT_GE(max_tr_order, 12);
}

TEST(ZeroDynamicsSeries, StopsWhereTheTruncationSays) {
  // The returned order n is in [min_order, max_order]; the coefficients to it are those of the
  // whole series bit for bit; n is the first order from min_order whose terms n - 1 and n,
  // |c_i[k]| w_i (h / 0.9)^k, are at most 1, else max_order. A tiny h stops at min_order, a huge
  // one at max_order.
  const SeriesCase sc;
  std::mt19937_64 gen(13);
  std::uniform_real_distribution<double> angle(-0.4, 0.4), rate(-2.0, 2.0), time(0.0, 1.5);
  int stops_inside = 0;
  for (int i = 0; i < 50; ++i) {
    const double t0 = time(gen), theta1 = angle(gen), dtheta1 = rate(gen);
    double full[2][kMaxTaylorOrder + 1];
    ASSERT_EQ(zero_dynamics_series(sc.model, sc.traj, t0, theta1, dtheta1,
                                   truncation(1.0, 1e-10, theta1, dtheta1, 24, 24), full),
              24);
    for (double tol : {1e-6, 1e-10, 1e-14}) {
      for (double h : {1e-18, 1e-9, 1e-3, 0.01, 0.03, 0.1, 0.3, 100.0}) {
        for (int min_order : {2, 6}) {
          for (int max_order : {10, 24}) {
            const TaylorTruncation<2> tr =
                truncation(h, tol, theta1, dtheta1, min_order, max_order);
            double c[2][kMaxTaylorOrder + 1];
            const int n = zero_dynamics_series(sc.model, sc.traj, t0, theta1, dtheta1, tr, c);
            ASSERT_GE(n, min_order);
            ASSERT_LE(n, max_order);
            for (int k = 0; k <= n; ++k) {
              EXPECT_EQ(c[0][k], full[0][k]) << k;
              EXPECT_EQ(c[1][k], full[1][k]) << k;
            }
            auto within = [&](int k) {
              const double hk = std::pow(h / 0.9, k);
              return std::abs(full[0][k]) * tr.w[0] * hk <= 1 &&
                     std::abs(full[1][k]) * tr.w[1] * hk <= 1;
            };
            int expected = max_order;
            for (int m = min_order; m < max_order; ++m)
              if (within(m - 1) && within(m)) {
                expected = m;
                break;
              }
            EXPECT_EQ(n, expected) << "h " << h << " tol " << tol << " min " << min_order;
            if (h == 1e-18) {
              EXPECT_EQ(n, min_order);
            }
            if (h == 100.0) {
              EXPECT_EQ(n, max_order);
            }
            if (n > min_order && n < max_order) ++stops_inside;
          }
        }
      }
    }
  }
  EXPECT_GT(stops_inside, 500);  // the rule between the bounds is exercised
}

}  // namespace
}  // namespace wheelgait
