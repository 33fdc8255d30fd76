// Tests of the DOP853 stepper (dop853.h): the order at a fixed step and the error's
// proportionality to the tolerance against exact solutions, the 7th-order dense output formed on
// demand for the last two steps, stopping exactly at a given time, failure on a non-finite
// right-hand side (leaving no stale previous step), and bit-for-bit copies.
#include "wheelgait/dop853.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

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

// A nonlinear problem with a closed-form solution: y1' = 1 + y1², y2' = y1, y(0) = 0, so
// y = (tan t, -ln cos t), integrated to t = 1.4 (tan 1.4 = 5.8: the solution steepens).
V2 riccati(double, const V2& y) { return V2(1 + y[0] * y[0], y[0]); }
V2 riccati_exact(double t) { return V2(std::tan(t), -std::log(std::cos(t))); }
constexpr double kRiccatiEnd = 1.4;

TEST(Dop853, FixedStepErrorFallsAsTheEighthPowerOfTheStep) {
  // With the error control switched off (tolerances of 1e6 accept every trial) and h_max = h,
  // the stepper takes n steps of exactly h: the global error at the end is C h^8, and the dense
  // output (7th order: a local error O(h^8)) follows within a step. The measured order
  // log2(e(h) / e(h/2)) from 48 to 96 steps is 7.94 at the end and 7.40 for the dense output
  // (approaching 8 from below as h falls; 7.77 and 6.88 from 24 to 48).
  struct Errors {
    double end, dense;
  };
  auto run = [](int n) {
    const double h = kRiccatiEnd / n;
    Dop853<2> s(1e6, 1e6, h);
    auto rhs = [](double t, const V2& y) { return riccati(t, y); };
    s.reset(rhs, 0.0, riccati_exact(0), h);
    Errors e{0, 0};
    int steps = 0;
    while (s.t() < kRiccatiEnd) {
      EXPECT_TRUE(s.step(rhs, kRiccatiEnd));
      ++steps;
      EXPECT_NEAR(s.last_t1() - s.last_t0(), h, 1e-14);
      const Dense8Segment<2>& seg = s.dense(rhs);
      for (double q : {0.25, 0.5, 0.75}) {
        const double t = seg.t0 + q * seg.h;
        e.dense = std::max(e.dense, (seg(t) - riccati_exact(t)).norm());
      }
    }
    EXPECT_EQ(steps, n);
    e.end = (s.y() - riccati_exact(kRiccatiEnd)).norm();
    return e;
  };
  const Errors coarse = run(48), fine = run(96);
  EXPECT_GT(fine.end, 1e-13);  // well above round-off (5.8e-16 at |y| = 5.8)
  const double order = std::log2(coarse.end / fine.end);
  const double dense_order = std::log2(coarse.dense / fine.dense);
  EXPECT_GE(order, 7.5);
  EXPECT_LE(order, 8.5);
  EXPECT_GE(dense_order, 7.0);
  EXPECT_LE(dense_order, 8.5);
}

TEST(Dop853, PIControlKeepsTheErrorProportionalToTheTolerance) {
  // beta = 0.04 (the zero dynamics' stepper): the global error on the Riccati problem still scales
  // as tol^1 over 1e-5 ... 1e-11: error / tol in [1, 9] and within a factor 3 of itself
  // (measured 2.6-4.5; DOP853's own control gives 0.18-0.89 here, with more steps: the scale of
  // the error at a tolerance is the controller's, which is why the zero dynamics' factor was
  // measured with it). The default beta = 0 is DOP853's own control: the same steps, bit for
  // bit, as a stepper built without the argument.
  auto rhs = [](double t, const V2& y) { return riccati(t, y); };
  std::vector<double> ratios;
  for (double tol : {1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11}) {
    Dop853<2> pi(tol, tol, 10.0, 0.04), plain(tol, tol, 10.0), zero_beta(tol, tol, 10.0, 0.0);
    pi.reset(rhs, 0.0, riccati_exact(0));
    plain.reset(rhs, 0.0, riccati_exact(0));
    zero_beta.reset(rhs, 0.0, riccati_exact(0));
    while (pi.t() < kRiccatiEnd) ASSERT_TRUE(pi.step(rhs, kRiccatiEnd));
    while (plain.t() < kRiccatiEnd) {
      ASSERT_TRUE(plain.step(rhs, kRiccatiEnd));
      ASSERT_TRUE(zero_beta.step(rhs, kRiccatiEnd));
      ASSERT_EQ(plain.t(), zero_beta.t());
      ASSERT_EQ(plain.y(), zero_beta.y());
    }
    const double err = (pi.y() - riccati_exact(kRiccatiEnd)).norm();
    ratios.push_back(err / tol);
    EXPECT_GT(err / tol, 1.0) << "tol " << tol;
    EXPECT_LT(err / tol, 9.0) << "tol " << tol;
    EXPECT_EQ(pi.beta(), 0.04);
    EXPECT_EQ(plain.beta(), 0.0);
  }
  EXPECT_LT(*std::max_element(ratios.begin(), ratios.end()) /
                *std::min_element(ratios.begin(), ratios.end()),
            3.0);
}

TEST(Dop853, GlobalErrorIsProportionalToTheTolerance) {
  // Error per step control with an 8th-order solution: the global error scales as tol^1 and the
  // steps as tol^(-1/8). Over tol = 1e-5 ... 1e-11 (rtol = atol) the least-squares slope of
  // log(error) against log(tol) is 1.065 and error / tol stays in [0.18, 0.89].
  auto rhs = [](double t, const V2& y) { return riccati(t, y); };
  auto slope = [](const std::vector<double>& x, const std::vector<double>& y) {
    double mx = 0, my = 0;
    for (std::size_t i = 0; i < x.size(); ++i) mx += x[i] / x.size(), my += y[i] / x.size();
    double sxy = 0, sxx = 0;
    for (std::size_t i = 0; i < x.size(); ++i)
      sxy += (x[i] - mx) * (y[i] - my), sxx += (x[i] - mx) * (x[i] - mx);
    return sxy / sxx;
  };
  std::vector<double> log_tol, log_err;
  for (double tol : {1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11}) {
    Dop853<2> s(tol, tol, 10.0);
    s.reset(rhs, 0.0, riccati_exact(0));
    while (s.t() < kRiccatiEnd) ASSERT_TRUE(s.step(rhs, kRiccatiEnd));
    const double err = (s.y() - riccati_exact(kRiccatiEnd)).norm();
    EXPECT_GT(err / tol, 0.1) << "tol " << tol;
    EXPECT_LT(err / tol, 1.5) << "tol " << tol;
    log_tol.push_back(std::log10(tol));
    log_err.push_back(std::log10(err));
  }
  const double err_slope = slope(log_tol, log_err);
  EXPECT_GE(err_slope, 0.85);
  EXPECT_LE(err_slope, 1.15);

  // Steps, on a longer problem (x' = x c, c' = -sin t: x = exp(sin t), c = cos t, to t = 30)
  // where the first step's heuristic does not dominate: the slope of log(steps) is -0.117. DOPRI5
  // takes 349 steps at 1e-9 to DOP853's 79 (its slope is -0.19, about -1/5).
  auto periodic = [](double t, const V2& y) { return V2(y[0] * y[1], -std::sin(t)); };
  const V2 y0(1, 1);
  std::vector<double> log_steps;
  int n9 = 0;
  for (double tol : {1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11}) {
    Dop853<2> s(tol, tol, 10.0);
    s.reset(periodic, 0.0, y0);
    int steps = 0;
    while (s.t() < 30.0) {
      ASSERT_TRUE(s.step(periodic, 30.0));
      ++steps;
    }
    if (tol == 1e-9) n9 = steps;
    log_steps.push_back(std::log10(steps));
  }
  const double step_slope = slope(log_tol, log_steps);
  EXPECT_GE(step_slope, -0.15);
  EXPECT_LE(step_slope, -0.10);
  DormandPrince5<2> d(1e-9, 1e-9, 10.0);
  d.reset(periodic, 0.0, y0);
  int n_dopri = 0;
  while (d.t() < 30.0) {
    ASSERT_TRUE(d.step(periodic, 30.0));
    ++n_dopri;
  }
  EXPECT_GT(n_dopri, 3 * n9);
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

TEST(Dop853, AStepWhoseResultOverflowsIsRejected) {
  // After t = 1 the rate becomes 3e307: the 8th-order weights' partial sum b1 + b6 + b7 = 6.40
  // takes Σ b_i k_i past the largest double (1.8e308), so every trial's result is +inf while
  // its error estimate is finite (0: the 5th-order term over the infinite scale, the 3rd-order
  // one inf/inf = NaN, Hairer's denominator then 1). The step must fail and leave the stepper
  // at its last good point, not take the infinite state.
  auto good = [](double, const V2& y) { return V2(y[1], -y[0]); };  // y = (cos t, -sin t)
  auto fast = [](double, const V2&) { return V2(3e307, 0); };
  Dop853<2> stepper(1e-10, 1e-10, 0.1);
  stepper.reset(good, 0.0, V2(1, 0));
  while (stepper.t() < 1.0) ASSERT_TRUE(stepper.step(good, 1.0));
  const V2 y1 = stepper.y();
  const double last_t0 = stepper.last_t0();
  ASSERT_EQ(stepper.t(), 1.0);
  stepper.reset(fast, 1.0, y1, 0.1);  // the right-hand side changed: restart there
  EXPECT_FALSE(stepper.step(fast, 2.0));
  EXPECT_EQ(stepper.t(), 1.0);
  EXPECT_EQ(stepper.y(), y1);  // bit for bit
  EXPECT_TRUE(stepper.f().allFinite());
  EXPECT_TRUE(stepper.consistent());
  // The last accepted step (of `good`) is intact; the one before it was overwritten by trials.
  ASSERT_TRUE(stepper.has_last());
  EXPECT_EQ(stepper.last_t0(), last_t0);
  EXPECT_EQ(stepper.last_t1(), 1.0);
  EXPECT_FALSE(stepper.has_prev());
  const Dense8Segment<2>& seg = stepper.dense(good);
  for (double s : {0.0, 0.5, 1.0}) {
    const double t = seg.t0 + s * seg.h;
    EXPECT_NEAR(seg(t)[0], std::cos(t), 1e-9) << t;
  }
}

TEST(Dop853, ATrialWithANonFiniteRateAtItsEndIsRejected) {
  // f(t + h, y1), the trial's 12th evaluation, enters no error term: a right-hand side that is
  // NaN just there (once: its 13th call, after the one in reset) gave an accepted step with
  // f() = NaN and true. The trial must be rejected and the step retried at h / 10.
  int calls = 0;
  auto rhs = [&](double, const V2& y) {
    return ++calls == 13 ? V2(std::nan(""), std::nan("")) : V2(y[1], -y[0]);
  };
  Dop853<2> stepper(1e-10, 1e-10, 0.1);
  stepper.reset(rhs, 0.0, V2(1, 0), 0.1);
  ASSERT_TRUE(stepper.step(rhs, 2.0));
  EXPECT_EQ(calls, 1 + 12 + 12);  // the bad trial, then the retry
  EXPECT_DOUBLE_EQ(stepper.t(), 0.01);
  EXPECT_TRUE(stepper.f().allFinite());
  EXPECT_NEAR(stepper.y()[0], std::cos(0.01), 1e-12);
  EXPECT_NEAR(stepper.f()[0], -std::sin(0.01), 1e-12);
  EXPECT_FALSE(stepper.has_prev());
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

TEST(Dop853, AStretchedStepReachesItsEndAtTheLooserTolerance) {
  // A proposal that falls short of t_end by less than the stretch factor (1.4 < 1.5) is
  // stretched to end there in one step, accepted up to 1.5⁸ = 25.6 times the tolerance, where the
  // plain stepper takes a step of its proposal first; beyond the factor (1.6) nothing changes,
  // bit for bit; the proposal after a stretched step stays that of the stepper's tolerance.
  auto rhs = [](double, const V2& y) { return V2(y[1], -4.0 * y[0]); };  // ω = 2
  Dop853<2> a(1e-10, 1e-10, 1.0);
  a.reset(rhs, 0.0, V2(1, 0));
  ASSERT_TRUE(a.step(rhs, 5.0));
  const double h = a.h_next(), t_end = a.t() + 1.4 * h;
  Dop853<2> plain = a, stretched = a, beyond = a;
  ASSERT_TRUE(plain.step(rhs, t_end));
  EXPECT_LT(plain.t(), t_end - 0.3 * h);
  ASSERT_TRUE(stretched.step(rhs, t_end, 1.5));
  EXPECT_EQ(stretched.t(), t_end);
  EXPECT_EQ(stretched.evaluations() - a.evaluations(), 12);  // one trial, accepted
  const V2 exact(std::cos(2 * t_end), -2 * std::sin(2 * t_end));
  const double err = (stretched.y() - exact).cwiseAbs().maxCoeff();
  EXPECT_LT(err, 25.6 * 1e-10 * 3);
  EXPECT_GT(err, (plain.y() - V2(std::cos(2 * plain.t()), -2 * std::sin(2 * plain.t())))
                     .cwiseAbs()
                     .maxCoeff());  // looser than the plain step
  EXPECT_GT(stretched.h_next(), 0.7 * h);
  EXPECT_LT(stretched.h_next(), 1.4 * h);
  ASSERT_TRUE(beyond.step(rhs, a.t() + 1.6 * h, 1.5));
  EXPECT_EQ(beyond.t(), plain.t());
  EXPECT_EQ(beyond.y(), plain.y());
  EXPECT_EQ(beyond.h_next(), plain.h_next());
}

// A right-hand side with at_end is called there for each (re)start and each trial's end point,
// and only there: after every accepted step its last at_end is at the step's end, also after
// the dense output's stages, and step_from_last's re-step calls it nowhere. The solution is bit
// for bit that of the same rate without at_end.
struct KeepsItsEnd {
  double t_end = -1;
  V2 y_end = V2::Zero();
  int at_ends = 0, calls = 0;
  V2 operator()(double, const V2& y) {
    ++calls;
    return V2(y[1], -4.0 * y[0] - 0.3 * y[1] * std::abs(y[1]));
  }
  V2 at_end(double t, const V2& y) {
    ++at_ends;
    t_end = t;
    y_end = y;
    return (*this)(t, y);
  }
};
TEST(Dop853, AtEndIsCalledAtStartsAndStepEndsOnly) {
  KeepsItsEnd keeps;
  auto plain = [](double, const V2& y) {
    return V2(y[1], -4.0 * y[0] - 0.3 * y[1] * std::abs(y[1]));
  };
  Dop853<2> a(1e-10, 1e-10, 1.0), b(1e-10, 1e-10, 1.0);
  a.reset(keeps, 0.0, V2(1, 0));
  b.reset(plain, 0.0, V2(1, 0));
  EXPECT_EQ(keeps.at_ends, 1);
  EXPECT_EQ(keeps.t_end, 0.0);
  int trials = 0, steps = 0;
  while (a.t() < 3.0) {
    const long before = a.evaluations();
    ASSERT_TRUE(a.step(keeps, 3.0));
    ASSERT_TRUE(b.step(plain, 3.0));
    trials += static_cast<int>((a.evaluations() - before) / 12);
    EXPECT_EQ((a.evaluations() - before) % 12, 0);  // whole trials, 12 evaluations each
    a.dense(keeps);
    EXPECT_EQ(keeps.t_end, a.last_t1());  // the dense output's stages are not step ends
    EXPECT_EQ(keeps.y_end, a.y());
    EXPECT_EQ(a.y(), b.y());
    ++steps;
  }
  EXPECT_EQ(keeps.at_ends, 1 + trials);
  EXPECT_EQ(keeps.calls, a.evaluations());
  EXPECT_EQ(a.evaluations(), b.evaluations() + 3 * steps);  // a's dense outputs
  EXPECT_GT(trials, steps);  // the controller rejected some (else this tests less)
  const long before = a.evaluations();
  const V2 mid = a.step_from_last(keeps, 0.5 * (a.last_t1() - a.last_t0()));
  EXPECT_EQ(a.evaluations() - before, 11);  // the stages, not f at the end
  EXPECT_EQ(keeps.at_ends, 1 + trials);
  EXPECT_TRUE(mid.allFinite());
}

}  // namespace
}  // namespace wheelgait
