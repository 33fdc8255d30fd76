// Tests of the DOP853 stepper (dop853.h): order and accuracy against exact solutions, the
// 7th-order dense output formed on demand for the last two steps, stopping exactly at a given
// time, failure on a non-finite right-hand side (leaving no stale previous step), and bit-for-bit
// copies.
#include "wheelgait/dop853.h"

#include <gtest/gtest.h>

#include <cmath>

namespace wheelgait {
namespace {

using V2 = Eigen::Vector2d;

TEST(Dop853, HarmonicOscillatorToTolerance) {
  auto rhs = [](double, const V2& y) { return V2(y[1], -4.0 * y[0]); };  // ω = 2
  Dop853<2> stepper(1e-12, 1e-12, 1.0);
  stepper.reset(rhs, 0.0, V2(1, 0));
  double worst_dense = 0, worst_prev = 0;
  int steps = 0;
  while (stepper.t() < 5.0) {
    ASSERT_TRUE(stepper.step(rhs, 5.0));
    ++steps;
    const long before = stepper.evaluations();
    const Dense8Segment<2>& seg = stepper.dense(rhs);
    EXPECT_EQ(stepper.evaluations() - before, 3);  // the three extra stages
    stepper.dense(rhs);
    EXPECT_EQ(stepper.evaluations() - before, 3);  // formed once
    for (double s : {0.1, 0.25, 0.5, 0.75, 0.9}) {
      const double t = seg.t0 + s * seg.h;
      worst_dense = std::max(worst_dense, std::abs(seg(t)[0] - std::cos(2 * t)));
    }
    EXPECT_NEAR(seg(seg.t1())[0], stepper.y()[0], 1e-15);  // continuous at the step end
    EXPECT_NEAR(seg(seg.t0)[0], std::cos(2 * seg.t0), 1e-10);
    if (stepper.has_prev()) {
      const Dense8Segment<2>& prev = stepper.dense_prev(rhs);
      EXPECT_NEAR(prev.t1(), seg.t0, 1e-15);
      const double t = prev.t0 + 0.5 * prev.h;
      worst_prev = std::max(worst_prev, std::abs(prev(t)[0] - std::cos(2 * t)));
    }
  }
  EXPECT_EQ(stepper.t(), 5.0);  // lands exactly on the end
  EXPECT_NEAR(stepper.y()[0], std::cos(10.0), 1e-10);
  EXPECT_NEAR(stepper.y()[1], -2 * std::sin(10.0), 2e-10);
  EXPECT_LT(worst_dense, 1e-10);
  EXPECT_LT(worst_prev, 1e-10);
  EXPECT_GT(steps, 10);
  EXPECT_LT(steps, 200);
}

TEST(Dop853, ErrorFallsAsTheEighthPowerOfTheTolerance) {
  // Global error against tolerance over a decade: for an 8th-order method with an error per
  // unit step control, the error scales about linearly with the tolerance, with far fewer
  // steps than DOPRI5 needs at the same error.
  auto rhs = [](double t, const V2& y) { return V2(y[1], -std::sin(y[0]) + 0.1 * std::cos(t)); };
  auto solve = [&](double tol, int* steps) {
    Dop853<2> s(tol, tol, 1.0);
    s.reset(rhs, 0.0, V2(1.0, 0.0));
    *steps = 0;
    while (s.t() < 10.0) {
      EXPECT_TRUE(s.step(rhs, 10.0));
      ++*steps;
    }
    return s.y();
  };
  int n_ref, n6, n9;
  const V2 ref = solve(1e-14, &n_ref);
  const double e6 = (solve(1e-6, &n6) - ref).norm(), e9 = (solve(1e-9, &n9) - ref).norm();
  EXPECT_LT(e6, 1e-4);
  EXPECT_LT(e9, 1e-7);
  EXPECT_GT(e6 / e9, 30);  // three decades of tolerance give well over one of error
  // Steps grow as tol^(-1/8): three decades, about 2.4x.
  EXPECT_LT(static_cast<double>(n9) / n6, 4.0);
  DormandPrince5<2> d(1e-9, 1e-9, 1.0);
  d.reset(rhs, 0.0, V2(1.0, 0.0));
  int n_dopri = 0;
  while (d.t() < 10.0) {
    ASSERT_TRUE(d.step(rhs, 10.0));
    ++n_dopri;
  }
  EXPECT_GT(n_dopri, 2 * n9);
}

TEST(Dop853, NonFiniteRightHandSideFails) {
  auto rhs = [](double t, const V2& y) { return t > 0.5 ? V2(std::nan(""), 0) : V2(y[1], -y[0]); };
  Dop853<2> stepper(1e-8, 1e-8, 0.1);
  stepper.reset(rhs, 0.0, V2(1, 0));
  bool ok = true;
  for (int i = 0; i < 1000 && ok; ++i) ok = stepper.step(rhs, 2.0);
  EXPECT_FALSE(ok);
  EXPECT_LE(stepper.t(), 0.5 + 1e-12);
  EXPECT_TRUE(stepper.y().allFinite());  // left at its last good point
}

TEST(Dop853, AFailedStepLeavesNoStalePreviousStep) {
  // A failed step's trials are written into the buffer of the step before the last one: after
  // it, has_prev() must be false (its dense output would be formed from the aborted trial's
  // stages over the old step's interval), while the last accepted step stays intact.
  const double t_bad = 0.5;
  auto good = [](double, const V2& y) { return V2(y[1], -y[0]); };  // y = (cos t, -sin t)
  auto rhs = [&](double t, const V2& y) { return t > t_bad ? V2(std::nan(""), 0) : good(t, y); };
  Dop853<2> stepper(1e-10, 1e-10, 0.1);
  stepper.reset(rhs, 0.0, V2(1, 0));
  int accepted = 0;
  while (stepper.step(rhs, 2.0)) ++accepted;
  ASSERT_GE(accepted, 3);
  ASSERT_TRUE(stepper.has_last());
  EXPECT_TRUE(stepper.consistent());
  // Whatever the stepper still offers must be the solution.
  auto worst = [](const Dense8Segment<2>& seg) {
    double w = 0;
    for (double s : {0.0, 0.25, 0.5, 0.75, 1.0}) {
      const double t = seg.t0 + s * seg.h;
      const double e = std::abs(seg(t)[0] - std::cos(t));
      w = std::isnan(w) || std::isnan(e) ? e + w : std::max(w, e);  // NaN stays NaN
    }
    return w;
  };
  EXPECT_EQ(stepper.last_t1(), stepper.t());
  EXPECT_LT(worst(stepper.dense(good)), 1e-9);
  EXPECT_FALSE(stepper.has_prev());
  if (stepper.has_prev()) {
    EXPECT_LE(stepper.prev_t0(), stepper.last_t0());
    EXPECT_LT(worst(stepper.dense_prev(good)), 1e-9);  // NaN from the aborted trial before
  }
  // Restarted with a good right-hand side, the last accepted step becomes the previous one.
  const double last_t0 = stepper.last_t0();
  stepper.reset(good, stepper.t(), stepper.y());  // h_next() shrank to nothing in the failure
  ASSERT_TRUE(stepper.step(good, 2.0));
  ASSERT_TRUE(stepper.has_prev());
  EXPECT_EQ(stepper.prev_t0(), last_t0);
  EXPECT_LT(worst(stepper.dense_prev(good)), 1e-9);
  EXPECT_LT(worst(stepper.dense(good)), 1e-9);
}

TEST(Dop853, AStepTooShortToTryKeepsThePreviousStep) {
  // step() to an end within round-off of the current time fails before any trial: both kept
  // steps stay valid.
  auto rhs = [](double, const V2& y) { return V2(y[1], -y[0]); };
  Dop853<2> stepper(1e-10, 1e-10, 0.1);
  stepper.reset(rhs, 0.0, V2(1, 0));
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(stepper.step(rhs, 2.0));
  const double prev_t0 = stepper.prev_t0();
  EXPECT_FALSE(stepper.step(rhs, stepper.t()));
  ASSERT_TRUE(stepper.has_prev());
  EXPECT_EQ(stepper.prev_t0(), prev_t0);
  const Dense8Segment<2>& prev = stepper.dense_prev(rhs);
  const double t = prev.t0 + 0.5 * prev.h;
  EXPECT_NEAR(prev(t)[0], std::cos(t), 1e-9);
}

TEST(Dop853, CopiesContinueBitForBit) {
  auto rhs = [](double, const V2& y) { return V2(y[1], -std::sin(y[0])); };
  Dop853<2> a(1e-9, 1e-9, 0.2);
  a.reset(rhs, 0.0, V2(2.0, 0.0));
  for (int i = 0; i < 7; ++i) a.step(rhs, 10.0);
  a.dense(rhs);
  Dop853<2> b = a;
  EXPECT_TRUE(b.consistent());
  for (int i = 0; i < 20; ++i) {
    a.step(rhs, 10.0);
    b.step(rhs, 10.0);
  }
  EXPECT_EQ(a.t(), b.t());
  EXPECT_EQ(a.y(), b.y());
  EXPECT_EQ(a.dense(rhs)(a.t() - 0.01), b.dense(rhs)(b.t() - 0.01));
}

}  // namespace
}  // namespace wheelgait
