// Tests of the Taylor stepper (taylor.h) on the harmonic oscillator x'' = -ω² x, whose series
// are known exactly: the global error against the exact solution follows the tolerance, the order
// follows the tolerance and falls for a step capped short, the series is the dense output of the
// step, steps land exactly on their end, undo_last and the bookkeeping of the last two steps (as
// Dop853's), failure on a non-finite series leaving the stepper at its last good point, and
// bit-for-bit copies of the stepper's bytes.
#include "wheelgait/taylor.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

namespace wheelgait {
namespace {

using V2 = Eigen::Vector2d;
constexpr double kOmega = 2;

V2 exact(double t) { return V2(std::cos(kOmega * t), -kOmega * std::sin(kOmega * t)); }
V2 exact_rate(double t) {
  return V2(-kOmega * std::sin(kOmega * t), -kOmega * kOmega * std::cos(kOmega * t));
}

// y = [x, v], x' = v, v' = -ω² x: the Taylor coefficients c0[k + 1] = c1[k] / (k + 1),
// c1[k + 1] = -ω² c0[k] / (k + 1), truncated as TaylorTruncation documents (the first order
// n ≥ min_order whose terms k = n - 1, n are within the tolerance at h / 0.9, the term of order 0
// included, else max_order). From t_bad on the series is NaN; the `nan_at_end`-th call of at_end
// (counting from 1) gives NaN.
struct Oscillator {
  double t_bad = std::numeric_limits<double>::infinity();
  int nan_at_end = 0;
  int series_calls = 0, at_ends = 0;
  double last_at_end_t = -1;
  V2 last_at_end_y = V2::Zero();

  int series(double t, const V2& y, const TaylorTruncation<2>& tr,
             double (*c)[kMaxTaylorOrder + 1]) {
    ++series_calls;
    c[0][0] = y[0];
    c[1][0] = y[1];
    const double hs = tr.h / 0.9;
    double pw = 1;
    double prev = std::max(std::abs(c[0][0]) * tr.w[0], std::abs(c[1][0]) * tr.w[1]);
    for (int n = 1;; ++n) {
      c[0][n] = c[1][n - 1] / n;
      c[1][n] = -kOmega * kOmega * c[0][n - 1] / n;
      if (t >= t_bad) c[0][n] = c[1][n] = std::nan("");
      pw *= hs;
      const double norm = std::max(std::abs(c[0][n]) * tr.w[0], std::abs(c[1][n]) * tr.w[1]) * pw;
      if (n >= tr.max_order || (n >= tr.min_order && norm <= 1 && prev <= 1)) return n;
      prev = norm;
    }
  }
  V2 at_end(double t, const V2& y) {
    ++at_ends;
    last_at_end_t = t;
    last_at_end_y = y;
    if (at_ends == nan_at_end) return V2(std::nan(""), std::nan(""));
    return V2(y[1], -kOmega * kOmega * y[0]);
  }
};

double worst_on(const TaylorSegment<2>& seg) {
  double w = 0;
  for (double s : {0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0}) {
    const double t = seg.t0 + s * seg.h;
    const double e = (seg(t) - exact(t)).cwiseAbs().maxCoeff();
    w = std::isnan(w) || std::isnan(e) ? e + w : std::max(w, e);  // NaN stays NaN
  }
  return w;
}

TEST(Taylor, OrderFollowsTheTolerance) {
  // p = round(0.7 ln(1/ε)), clamped to [8, 24].
  EXPECT_EQ(TaylorStepper<2>::order_for(0.5), 8);
  EXPECT_EQ(TaylorStepper<2>::order_for(1e-3), 8);                 // 4.8
  EXPECT_EQ(TaylorStepper<2>::order_for(1e-6), 10);                // 9.67
  EXPECT_EQ(TaylorStepper<2>::order_for(1e-8), 13);                // 12.89
  EXPECT_EQ(TaylorStepper<2>::order_for(1e-10), 16);               // 16.12
  EXPECT_EQ(TaylorStepper<2>::order_for(1e-12), 19);               // 19.34
  EXPECT_EQ(TaylorStepper<2>::order_for(1e-14), 23);               // 22.57
  EXPECT_EQ(TaylorStepper<2>::order_for(1e-16), kMaxTaylorOrder);  // 25.79
  EXPECT_EQ(TaylorStepper<2>::order_for(1e-300), kMaxTaylorOrder);
  // The smaller of the two tolerances.
  EXPECT_EQ(TaylorStepper<2>(1e-6, 1e-12, 1.0).order(), 19);
  EXPECT_EQ(TaylorStepper<2>(1e-12, 1e-6, 1.0).order(), 19);
  EXPECT_EQ(TaylorStepper<2>(1e-8, 1e-8, 1.0).order(), 13);
}

TEST(Taylor, GlobalErrorFollowsTheTolerance) {
  // 20 s of the oscillator (6.4 periods) at rtol = atol = 1e-6 ... 1e-12, h_max not capping.
  // Measured, 1e-6 ... 1e-12: the worst error over the step ends / tol 0.28, 0.32, 0.23, 0.16,
  // 0.089, 0.057, 0.077 (the dense output between the step ends the same but 0.075 at 1e-11),
  // falling 7.4-18x a decade of the tolerance; 49, 47, 38, 32, 32, 28, 27 steps (the order,
  // 10 ... 19, rises faster than the steps shorten: 0.37-0.43 s at 1e-6, 0.75-0.76 s at 1e-12),
  // 504-563 evaluations (orders and step ends) at every tolerance.
  double last_worst = 1;
  int last_steps = 1000;
  for (double tol : {1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12}) {
    Oscillator rhs;
    TaylorStepper<2> s(tol, tol, 10.0);
    s.reset(rhs, 0.0, exact(0));
    double worst = 0, worst_dense = 0;
    int steps = 0;
    while (s.t() < 20.0) {
      ASSERT_TRUE(s.step(rhs, 20.0));
      ++steps;
      worst = std::max(worst, (s.y() - exact(s.t())).cwiseAbs().maxCoeff());
      worst_dense = std::max(worst_dense, worst_on(s.dense(rhs)));
    }
    EXPECT_EQ(s.t(), 20.0);
    EXPECT_GT(worst / tol, 0.02) << "tol " << tol;
    EXPECT_LT(worst / tol, 1.0) << "tol " << tol;
    EXPECT_LT(worst_dense / tol, 1.0) << "tol " << tol;
    EXPECT_LT(worst, last_worst / 3) << "tol " << tol;
    EXPECT_LE(steps, last_steps) << "tol " << tol;
    EXPECT_GT(steps, 20) << "tol " << tol;
    EXPECT_GT(s.evaluations(), 450) << "tol " << tol;
    EXPECT_LT(s.evaluations(), 650) << "tol " << tol;
    EXPECT_TRUE(s.consistent());
    last_worst = worst;
    last_steps = steps;
  }
}

TEST(Taylor, AStepCappedShortStopsAtALowerOrder) {
  // At 1e-10 (order 16) the first uncapped step of the ω = 2 oscillator from (1, 0) is 0.5946 s
  // long; capped at h_max = 0.01 the series' terms are within the tolerance from the lowest
  // order the stepper takes, 6 (measured), and the step is h_max.
  Oscillator rhs;
  TaylorStepper<2> uncapped(1e-10, 1e-10, 1.0), capped(1e-10, 1e-10, 0.01);
  uncapped.reset(rhs, 0.0, exact(0));
  capped.reset(rhs, 0.0, exact(0));
  EXPECT_EQ(uncapped.formed_dense(), nullptr);
  ASSERT_TRUE(uncapped.step(rhs, 10.0));
  ASSERT_TRUE(capped.step(rhs, 10.0));
  ASSERT_NE(uncapped.formed_dense(), nullptr);
  EXPECT_EQ(uncapped.formed_dense(), &uncapped.dense(rhs));
  EXPECT_EQ(uncapped.dense(rhs).order, 16);
  EXPECT_GT(uncapped.t(), 0.5);
  EXPECT_LT(uncapped.t(), 0.7);
  const long capped_order = capped.dense(rhs).order;
  EXPECT_EQ(capped_order, 6);  // kMinOrder
  EXPECT_EQ(capped.t(), 0.01);
  EXPECT_LT((capped.y() - exact(capped.t())).cwiseAbs().maxCoeff(), 1e-11);
  // The evaluations: an order of the series each, and f at the start and at the step's end.
  EXPECT_EQ(uncapped.evaluations(), 1 + 16 + 1);
  EXPECT_EQ(capped.evaluations(), 1 + capped_order + 1);
  // A step to a t_end within h_max is capped there too (the series asked for the distance).
  TaylorStepper<2> to_end(1e-10, 1e-10, 1.0);
  to_end.reset(rhs, 0.0, exact(0));
  ASSERT_TRUE(to_end.step(rhs, 0.01));
  EXPECT_EQ(to_end.t(), 0.01);
  EXPECT_EQ(to_end.dense(rhs).order, capped_order);
}

TEST(Taylor, TheSeriesIsTheDenseOutput) {
  // At 1e-12 over 5 s (7 steps): the series between the step ends is the solution within the
  // tolerance (measured: 1.8e-14 at worst); it ends exactly on the step's end state, starts on its
  // start, and the previous step's series ends where the last one starts. step_from_last is the
  // series.
  Oscillator rhs;
  TaylorStepper<2> s(1e-12, 1e-12, 1.0);
  s.reset(rhs, 0.0, exact(0));
  double worst = 0, worst_prev = 0;
  int steps = 0;
  while (s.t() < 5.0) {
    const double t0 = s.t();
    const V2 y0 = s.y();
    ASSERT_TRUE(s.step(rhs, 5.0));
    ++steps;
    const TaylorSegment<2>& seg = s.dense(rhs);
    EXPECT_EQ(seg.t0, t0);
    EXPECT_EQ(s.last_t0(), t0);
    EXPECT_EQ(s.last_t1(), s.t());
    EXPECT_EQ(seg(seg.t0), y0);  // c[i][0] = y[i]
    EXPECT_EQ(s.last_y0(), y0);
    EXPECT_EQ(seg(s.t()), s.y());  // the step's end is the series summed there
    EXPECT_EQ(s.step_from_last(rhs, seg.h), seg(seg.t0 + seg.h));
    const double mid = 0.37 * seg.h;
    EXPECT_EQ(s.step_from_last(rhs, mid), seg(seg.t0 + mid));
    EXPECT_LT((s.step_from_last(rhs, mid) - exact(t0 + mid)).cwiseAbs().maxCoeff(), 1e-11);
    worst = std::max(worst, worst_on(seg));
    EXPECT_EQ(s.has_prev(), steps > 1);
    if (s.has_prev()) {
      const TaylorSegment<2>& prev = s.dense_prev(rhs);
      EXPECT_EQ(prev.t1(), seg.t0);
      EXPECT_EQ(s.prev_t0(), prev.t0);
      EXPECT_EQ(prev(prev.t1()), y0);
      worst_prev = std::max(worst_prev, worst_on(prev));
    }
  }
  EXPECT_LT(worst, 2e-13);
  EXPECT_LT(worst_prev, 2e-13);
  EXPECT_GE(steps, 6);
}

TEST(Taylor, StepsLandExactlyOnTheirEnd) {
  // Ticks of 0.013 s and of 1.5 s (longer than a step: 0.59-0.64 s at 1e-10): no step passes its
  // t_end and the last one to each lands on it bit for bit; a step to a t_end within 1e-14 of t()
  // is refused.
  for (double tick : {0.013, 1.5}) {
    Oscillator rhs;
    TaylorStepper<2> s(1e-10, 1e-10, 1.0);
    s.reset(rhs, 0.0, exact(0));
    int multi = 0;
    for (int k = 1; k <= 30; ++k) {
      const double t_end = k * tick;
      int steps = 0;
      while (s.t() < t_end) {
        ASSERT_TRUE(s.step(rhs, t_end));
        ++steps;
        EXPECT_LE(s.t(), t_end);
        EXPECT_EQ(s.last_t1(), s.t());
      }
      EXPECT_EQ(s.t(), t_end) << tick << " " << k;
      if (steps > 1) ++multi;
    }
    EXPECT_LT((s.y() - exact(s.t())).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_EQ(multi, tick < 1 ? 0 : 30);  // one step a tick of 0.013 s, several of 1.5 s
    const double t = s.t();
    const V2 y = s.y();
    EXPECT_FALSE(s.step(rhs, t * (1 + 5e-15)));
    EXPECT_EQ(s.t(), t);
    EXPECT_EQ(s.y(), y);
  }
  // An end beyond h_max by round-off (3e-15 relative) is reached in the one step h_max allows,
  // leaving no sliver (which step() would refuse).
  Oscillator rhs;
  TaylorStepper<2> s(1e-10, 1e-10, 0.01);
  s.reset(rhs, 0.0, exact(0));
  const double t_end = 0.01 * (1 + 3e-15);
  ASSERT_GT(t_end, 0.01);
  ASSERT_TRUE(s.step(rhs, t_end));
  EXPECT_EQ(s.t(), t_end);
}

TEST(Taylor, UndoLastRestoresTheStepsStart) {
  // As Dop853::undo_last: the stepper is at the last step's start (t, y and f there: f from the
  // series, c[i][1], which is y' there), the step before becomes the last one, has_prev() false.
  Oscillator rhs;
  TaylorStepper<2> s(1e-10, 1e-10, 1.0);
  s.reset(rhs, 0.0, exact(0));
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(s.step(rhs, 10.0));
  const double t0 = s.t(), prev_start = s.last_t0();
  const V2 y0 = s.y(), f0 = s.f();
  EXPECT_LT((s.f() - exact_rate(t0)).cwiseAbs().maxCoeff(), 1e-9);
  ASSERT_TRUE(s.step(rhs, 10.0));
  const double t1 = s.t();
  const V2 y1 = s.y();
  ASSERT_TRUE(s.has_prev());
  s.undo_last();
  EXPECT_EQ(s.t(), t0);
  EXPECT_EQ(s.y(), y0);
  EXPECT_EQ(s.f(), f0);  // the step keeps at_end's f at its start, bit for bit
  EXPECT_LT((s.f() - exact_rate(t0)).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_TRUE(s.has_last());
  EXPECT_FALSE(s.has_prev());
  EXPECT_EQ(s.last_t0(), prev_start);  // the step before is the last one
  EXPECT_EQ(s.last_t1(), t0);
  EXPECT_LT(worst_on(s.dense(rhs)), 1e-9);
  EXPECT_TRUE(s.consistent());
  // The step again: the same step bit for bit, and the undone one's predecessor is the previous.
  ASSERT_TRUE(s.step(rhs, 10.0));
  EXPECT_EQ(s.t(), t1);
  EXPECT_EQ(s.y(), y1);
  ASSERT_TRUE(s.has_prev());
  EXPECT_EQ(s.prev_t0(), prev_start);
  // Twice back: to the start of the step before; then nothing is left.
  s.undo_last();
  s.undo_last();
  EXPECT_EQ(s.t(), prev_start);
  EXPECT_LT((s.y() - exact(prev_start)).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((s.f() - exact_rate(prev_start)).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_FALSE(s.has_last());
  EXPECT_FALSE(s.has_prev());
  EXPECT_EQ(s.formed_dense(), nullptr);
  EXPECT_TRUE(s.consistent());
}

TEST(Taylor, NonFiniteSeriesFailsAtTheLastGoodPoint) {
  // From t = 0.5 the series is NaN: the step fails before it moves, leaving t, y and f, and the
  // last accepted step intact; its predecessor's buffer took the NaN series (has_prev() false,
  // as Dop853's AFailedStepLeavesNoStalePreviousStep).
  Oscillator rhs;
  rhs.t_bad = 0.5;
  TaylorStepper<2> s(1e-10, 1e-10, 0.1);
  s.reset(rhs, 0.0, exact(0));
  int accepted = 0;
  while (s.step(rhs, 2.0)) ++accepted;
  ASSERT_GE(accepted, 5);
  EXPECT_GE(s.t(), 0.5);
  EXPECT_LT(s.t(), 0.5 + 0.1 + 1e-12);
  EXPECT_TRUE(s.y().allFinite());
  EXPECT_LT((s.y() - exact(s.t())).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((s.f() - exact_rate(s.t())).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_TRUE(s.consistent());
  ASSERT_TRUE(s.has_last());
  EXPECT_EQ(s.last_t1(), s.t());
  EXPECT_LT(worst_on(s.dense(rhs)), 1e-9);
  EXPECT_FALSE(s.has_prev());
  const double t = s.t();
  const V2 y = s.y(), f = s.f();
  const int at_ends = rhs.at_ends;
  EXPECT_FALSE(s.step(rhs, 2.0));  // again: nothing changes
  EXPECT_EQ(s.t(), t);
  EXPECT_EQ(s.y(), y);
  EXPECT_EQ(s.f(), f);
  EXPECT_EQ(rhs.at_ends, at_ends);  // no end was tried
  // Restarted on a good right-hand side, the last accepted step becomes the previous one.
  const double last_t0 = s.last_t0();
  Oscillator good;
  s.reset(good, s.t(), s.y());
  ASSERT_TRUE(s.step(good, 2.0));
  ASSERT_TRUE(s.has_prev());
  EXPECT_EQ(s.prev_t0(), last_t0);
  EXPECT_LT(worst_on(s.dense_prev(good)), 1e-9);
  EXPECT_LT(worst_on(s.dense(good)), 1e-9);
}

TEST(Taylor, AStepToWithinRoundOffOfNowFailsAndKeepsThePreviousStep) {
  // As Dop853 (AStepTooShortToTryKeepsThePreviousStep): a step to within round-off of now is
  // refused before its series is made, so both steps before it stay intact.
  Oscillator rhs;
  TaylorStepper<2> s(1e-10, 1e-10, 0.1);
  s.reset(rhs, 0.0, exact(0));
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(s.step(rhs, 2.0));
  const double t = s.t(), last_t0 = s.last_t0(), prev_t0 = s.prev_t0();
  const int series_calls = rhs.series_calls;
  EXPECT_FALSE(s.step(rhs, s.t()));
  EXPECT_EQ(rhs.series_calls, series_calls);
  EXPECT_EQ(s.t(), t);
  ASSERT_TRUE(s.has_prev());
  EXPECT_EQ(s.prev_t0(), prev_t0);
  ASSERT_TRUE(s.has_last());
  EXPECT_EQ(s.last_t0(), last_t0);
  EXPECT_LT(worst_on(s.dense(rhs)), 1e-9);
}

TEST(Taylor, ANonFiniteEndShrinksTheStepTenfold) {
  // The at_end of the first step's end gives NaN (its 2nd call, after reset's): the step is taken
  // again at a tenth of its length on the same series, and accepted with a finite f.
  Oscillator bad, good;
  bad.nan_at_end = 2;
  TaylorStepper<2> a(1e-10, 1e-10, 1.0), b(1e-10, 1e-10, 1.0);
  a.reset(bad, 0.0, exact(0));
  b.reset(good, 0.0, exact(0));
  ASSERT_TRUE(a.step(bad, 10.0));
  ASSERT_TRUE(b.step(good, 10.0));
  EXPECT_EQ(bad.series_calls, 1);
  EXPECT_EQ(bad.at_ends, 3);
  EXPECT_NEAR(a.t(), 0.1 * b.t(), 1e-15);
  EXPECT_TRUE(a.f().allFinite());
  EXPECT_LT((a.y() - exact(a.t())).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((a.f() - exact_rate(a.t())).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(a.dense(bad).order, b.dense(good).order);
  EXPECT_EQ(a.evaluations(), b.evaluations() + 1);  // the rejected end
  EXPECT_FALSE(a.has_prev());
}

// y = [x, 0], x' = v: the series is y + v τ, its last terms 0 (no step size from them).
struct Drift {
  double v;
  int series(double, const V2& y, const TaylorTruncation<2>& tr, double (*c)[kMaxTaylorOrder + 1]) {
    for (int k = 0; k <= tr.min_order; ++k) c[0][k] = c[1][k] = 0;
    c[0][0] = y[0];
    c[1][0] = y[1];
    c[0][1] = v;
    return tr.min_order;
  }
  V2 at_end(double, const V2&) { return V2(v, 0); }
};

TEST(Taylor, AStepWhoseSumOverflowsShrinksTenfold) {
  // A rate of 3e307 (as Dop853's AStepWhoseResultOverflowsIsRejected): the series' last terms
  // vanish, so the step is h_max = 10, whose sum 3e308 is +inf; the step is taken again at 1 s,
  // where the sum (3e307) is finite, and accepted.
  Drift rhs{3e307};
  TaylorStepper<2> s(1e-10, 1e-10, 10.0);
  s.reset(rhs, 0.0, V2(0, 0));
  ASSERT_TRUE(s.step(rhs, 100.0));
  EXPECT_EQ(s.t(), 1.0);
  EXPECT_EQ(s.y(), V2(3e307, 0));
  EXPECT_TRUE(s.f().allFinite());
  EXPECT_EQ(s.dense(rhs).h, 1.0);
}

TEST(Taylor, AtEndIsCalledAtStartsAndStepEndsOnly) {
  // reset and each step call at_end once, at the point the stepper is then at; the evaluations
  // count those and the orders of the series.
  Oscillator rhs;
  TaylorStepper<2> s(1e-9, 1e-9, 0.2);
  s.reset(rhs, 0.0, exact(0));
  EXPECT_EQ(rhs.at_ends, 1);
  EXPECT_EQ(rhs.last_at_end_t, 0.0);
  EXPECT_EQ(s.evaluations(), 1);
  long orders = 0;
  int steps = 0;
  while (s.t() < 3.0) {
    ASSERT_TRUE(s.step(rhs, 3.0));
    ++steps;
    orders += s.dense(rhs).order;
    EXPECT_EQ(rhs.last_at_end_t, s.t());
    EXPECT_EQ(rhs.last_at_end_y, s.y());
    s.step_from_last(rhs, 0.5 * (s.last_t1() - s.last_t0()));  // calls nothing
  }
  EXPECT_EQ(rhs.at_ends, 1 + steps);
  EXPECT_EQ(rhs.series_calls, steps);
  EXPECT_EQ(s.evaluations(), 1 + steps + orders);
}

TEST(Taylor, CopiesOfTheBytesContinueBitForBit) {
  // A copy of the stepper's bytes (memcpy, as a state blob) continues as the original, and the
  // two stay byte for byte equal (no padding bytes, every member initialized).
  Oscillator rhs;
  TaylorStepper<2> a(1e-9, 1e-9, 0.2);
  a.reset(rhs, 0.0, V2(2.0, 0.0));
  for (int i = 0; i < 7; ++i) ASSERT_TRUE(a.step(rhs, 10.0));
  TaylorStepper<2> b;
  std::memcpy(static_cast<void*>(&b), &a, sizeof a);
  EXPECT_TRUE(b.consistent());
  EXPECT_EQ(std::memcmp(static_cast<const void*>(&a), static_cast<const void*>(&b), sizeof a), 0);
  for (int i = 0; i < 20; ++i) {
    ASSERT_TRUE(a.step(rhs, 10.0));
    ASSERT_TRUE(b.step(rhs, 10.0));
  }
  EXPECT_EQ(a.t(), b.t());
  EXPECT_EQ(a.y(), b.y());
  EXPECT_EQ(a.f(), b.f());
  EXPECT_EQ(a.dense(rhs)(a.t() - 0.01), b.dense(rhs)(b.t() - 0.01));
  EXPECT_EQ(std::memcmp(static_cast<const void*>(&a), static_cast<const void*>(&b), sizeof a), 0);
  // A default-constructed stepper and one made from the same tolerances are equal byte for byte.
  TaylorStepper<2> c, d;
  EXPECT_EQ(std::memcmp(static_cast<const void*>(&c), static_cast<const void*>(&d), sizeof c), 0);
  EXPECT_TRUE(c.consistent());
}

}  // namespace
}  // namespace wheelgait
