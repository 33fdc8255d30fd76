// Tests of the DOPRI5 stepper (integrator.h): accuracy against exact solutions, dense output,
// stopping exactly at a given time, and failure on a non-finite right-hand side or result; and
// the controllers' rough_pow.
#include "wheelgait/integrator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>

namespace wheelgait {
namespace {

using V2 = Eigen::Vector2d;

TEST(Integrator, RoughPowIsLibmsSplitBitForBitAndNearPow) {
  // The step-size controllers' x^p: the split by bits is the frexp/floor/ldexp one bit for bit
  // for every normal x and |p| <= 1/2 (the controllers' exponents), within 1e-4 of std::pow, and
  // the libm path takes the rest (subnormal and infinite x, larger |p|).
  std::mt19937_64 gen(5);
  std::uniform_real_distribution<double> log10x(-307, 307), exponent(-0.5, 0.5);
  auto bits = [](double v) {
    std::uint64_t b;
    std::memcpy(&b, &v, sizeof b);
    return b;
  };
  const double fixed[] = {0.04, 0.095, 0.125, 0.17, 0.5, -0.5, 0};
  for (int i = 0; i < 20000; ++i) {
    const double x = std::pow(10.0, log10x(gen)) * (i % 7 == 0 ? 1 : 1 + 1e-3 * exponent(gen));
    const double p = i % 3 == 0 ? fixed[i % 7] : exponent(gen);
    const double fast = rough_pow(x, p), libm = integrator_detail::rough_pow_libm(x, p);
    ASSERT_EQ(bits(fast), bits(libm)) << x << " " << p;
    ASSERT_NEAR(fast / std::pow(x, p), 1.0, 1e-4) << x << " " << p;
  }
  for (double x : {1.0, 0.5, 2.0, 1e-4, 0.999999, 1.000001})
    for (double p : fixed)
      EXPECT_EQ(bits(rough_pow(x, p)), bits(integrator_detail::rough_pow_libm(x, p)));
  EXPECT_EQ(rough_pow(0.0, 0.125), 0.0);
  EXPECT_EQ(rough_pow(-1.0, 0.125), 0.0);
  EXPECT_EQ(rough_pow(std::nan(""), 0.125), 0.0);
  const double sub = 1e-310;  // subnormal: the libm path
  EXPECT_NEAR(rough_pow(sub, 0.125) / std::pow(sub, 0.125), 1.0, 1e-4);
  EXPECT_NEAR(rough_pow(1e10, 2.0) / 1e20, 1.0, 1e-4);  // |p| > 1/2: libm's path
}

TEST(Integrator, HarmonicOscillatorToTolerance) {
  auto rhs = [](double, const V2& y) { return V2(y[1], -4.0 * y[0]); };  // ω = 2
  DormandPrince5<2> stepper(1e-10, 1e-10, 1.0);
  stepper.reset(rhs, 0.0, V2(1, 0));
  double worst_dense = 0;
  int steps = 0;
  while (stepper.t() < 5.0) {
    ASSERT_TRUE(stepper.step(rhs, 5.0));
    ++steps;
    const DenseSegment<2>& seg = stepper.segment();
    for (double s : {0.25, 0.5, 0.75}) {
      const double t = seg.t0 + s * seg.h;
      worst_dense = std::max(worst_dense, std::abs(seg(t)[0] - std::cos(2 * t)));
    }
    EXPECT_NEAR(seg(seg.t1())[0], stepper.y()[0], 1e-15);  // continuous at the step end
  }
  EXPECT_EQ(stepper.t(), 5.0);  // lands exactly on the end
  EXPECT_NEAR(stepper.y()[0], std::cos(10.0), 1e-8);
  EXPECT_NEAR(stepper.y()[1], -2 * std::sin(10.0), 2e-8);
  EXPECT_LT(worst_dense, 1e-8);
  EXPECT_GT(steps, 20);
  EXPECT_LT(steps, 400);
  EXPECT_GE(stepper.evaluations(), 6 * steps);
}

TEST(Integrator, StepFromGivesTheFifthOrderSolution) {
  auto rhs = [](double, const V2& y) { return V2(-y[0], -2 * y[1]); };
  DormandPrince5<2> stepper(1e-12, 1e-12, 1.0);
  const V2 y0(1, 1);
  const V2 y = stepper.step_from(rhs, y0, rhs(0.0, y0), 0.0, 0.01);
  EXPECT_NEAR(y[0], std::exp(-0.01), 1e-14);
  EXPECT_NEAR(y[1], std::exp(-0.02), 1e-13);
}

TEST(Integrator, NonFiniteRightHandSideFails) {
  auto rhs = [](double t, const V2& y) { return t > 0.5 ? V2(std::nan(""), 0) : V2(y[1], -y[0]); };
  DormandPrince5<2> stepper(1e-8, 1e-8, 0.1);
  stepper.reset(rhs, 0.0, V2(1, 0));
  bool ok = true;
  for (int i = 0; i < 1000 && ok; ++i) ok = stepper.step(rhs, 2.0);
  EXPECT_FALSE(ok);
  EXPECT_LE(stepper.t(), 0.5 + 1e-12);
  EXPECT_TRUE(stepper.y().allFinite());  // left at its last good point
}

TEST(Integrator, AStepWhoseResultOverflowsIsRejected) {
  // After t = 1 the rate becomes 3e307: y0 = cos 1 + 3e307 (t - 1) passes the largest double
  // (1.8e308) at t = 1 + 5.99. A trial that overflows has y_new = inf and the error 0 (the error
  // over the infinite scale); it must be rejected, so the stepper fails at its last good point
  // instead of taking the infinite state.
  auto good = [](double, const V2& y) { return V2(y[1], -y[0]); };
  auto fast = [](double, const V2&) { return V2(3e307, 0); };
  DormandPrince5<2> stepper(1e-8, 1e-8, 0.5);
  stepper.reset(good, 0.0, V2(1, 0));
  while (stepper.t() < 1.0) ASSERT_TRUE(stepper.step(good, 1.0));
  stepper.reset(fast, 1.0, stepper.y(), 0.1);
  bool ok = true;
  int steps = 0;
  V2 y_before = stepper.y();
  double t_before = stepper.t();
  DenseSegment<2> last_before = stepper.segment();
  for (; steps < 1000 && ok; ++steps) {
    y_before = stepper.y();
    t_before = stepper.t();
    last_before = stepper.segment();
    ok = stepper.step(fast, 100.0);
  }
  EXPECT_FALSE(ok);
  EXPECT_GT(steps, 2);
  EXPECT_EQ(stepper.t(), t_before);
  EXPECT_EQ(stepper.y(), y_before);  // bit for bit
  EXPECT_TRUE(stepper.y().allFinite());
  EXPECT_GT(stepper.y()[0], 1e308);  // it got close to the limit
  EXPECT_LT(stepper.t(), 1 + std::numeric_limits<double>::max() / 3e307);
  EXPECT_TRUE(stepper.consistent());
  ASSERT_TRUE(stepper.has_last());
  ASSERT_TRUE(stepper.has_prev());
  EXPECT_EQ(stepper.last_t1(), stepper.t());
  EXPECT_EQ(stepper.segment().t0, last_before.t0);
  EXPECT_NEAR(stepper.segment()(stepper.t())[0] / stepper.y()[0], 1, 1e-15);  // ends at the state
  EXPECT_TRUE(stepper.dense_prev(fast)(stepper.prev_t0()).allFinite());
}

TEST(Integrator, CopiesContinueBitForBit) {
  auto rhs = [](double, const V2& y) { return V2(y[1], -std::sin(y[0])); };
  DormandPrince5<2> a(1e-9, 1e-9, 0.2);
  a.reset(rhs, 0.0, V2(2.0, 0.0));
  for (int i = 0; i < 7; ++i) a.step(rhs, 10.0);
  DormandPrince5<2> b = a;
  for (int i = 0; i < 20; ++i) {
    a.step(rhs, 10.0);
    b.step(rhs, 10.0);
  }
  EXPECT_EQ(a.t(), b.t());
  EXPECT_EQ(a.y(), b.y());
}

}  // namespace
}  // namespace wheelgait
