// Tests of sin_cos (trig.h) against libm.
#include "wheelgait/trig.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

namespace wheelgait {
namespace {

TEST(Trig, AgreesWithLibmToAnUlpOrTwo) {
  std::mt19937_64 rng(3);
  for (double range : {1.0, 10.0, 100.0, 1e5}) {
    std::uniform_real_distribution<double> angle(-range, range);
    double worst_s = 0, worst_c = 0;
    for (int i = 0; i < 200000; ++i) {
      const double x = angle(rng);
      double s, c;
      sin_cos(x, &s, &c);
      worst_s = std::max(worst_s, std::abs(s - std::sin(x)));
      worst_c = std::max(worst_c, std::abs(c - std::cos(x)));
    }
    EXPECT_LT(worst_s, 3.5e-16) << range;
    EXPECT_LT(worst_c, 3.5e-16) << range;
  }
}

TEST(Trig, QuadrantsAndSpecialValues) {
  for (int k = -8; k <= 8; ++k) {
    const double x = k * M_PI / 4;
    double s, c;
    sin_cos(x, &s, &c);
    EXPECT_NEAR(s, std::sin(x), 4e-16) << k;
    EXPECT_NEAR(c, std::cos(x), 4e-16) << k;
  }
  double s, c;
  sin_cos(0.0, &s, &c);
  EXPECT_EQ(s, 0.0);
  EXPECT_EQ(c, 1.0);
  sin_cos(1e-300, &s, &c);
  EXPECT_EQ(s, 1e-300);  // relative accuracy near zero
  sin_cos(1e7, &s, &c);  // the libm fallback
  EXPECT_EQ(s, std::sin(1e7));
  sin_cos(NAN, &s, &c);
  EXPECT_TRUE(std::isnan(s) && std::isnan(c));
}

// The tabled path (|x| < 8) against long double libm: absolute error within 1.2e-16 (about an ulp
// of 1) over the range, at the table's midpoints (|δ| = 1/32, where the polynomials are at their
// worst) and next to the switch to the reduction at |x| = 8.
TEST(Trig, TheTabledRangeIsWithinAnUlpOfOneOfLongDouble) {
  auto worst = [](double x, double* ws, double* wc) {
    double s, c;
    sin_cos(x, &s, &c);
    const long double xl = x;
    *ws = std::max(*ws, static_cast<double>(std::abs(s - std::sin(xl))));
    *wc = std::max(*wc, static_cast<double>(std::abs(c - std::cos(xl))));
  };
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> angle(-8.0, 8.0);
  double ws = 0, wc = 0;
  for (int i = 0; i < 400000; ++i) worst(angle(rng), &ws, &wc);
  for (int k = -256; k < 256; ++k) {
    const double mid = (k + 0.5) / 16;
    for (double x : {mid, std::nextafter(mid, -9.0), std::nextafter(mid, 9.0)}) worst(x, &ws, &wc);
  }
  for (double x : {8.0, -8.0, std::nextafter(8.0, 0.0), std::nextafter(-8.0, 0.0)})
    worst(x, &ws, &wc);
  EXPECT_LT(ws, 1.2e-16);
  EXPECT_LT(wc, 1.2e-16);
}

// The table itself: each entry within 0.51 ulp of the long double value.
TEST(Trig, TableEntriesAreRoundedFromLongDouble) {
  for (int k = -128; k <= 128; ++k) {
    const trig_detail::Entry& e = trig_detail::kTable[k + 128];
    const long double x = k / 16.0L;
    const long double s = std::sin(x), c = std::cos(x);
    auto ulp = [](long double v) {
      const double d = static_cast<double>(std::abs(v));
      return static_cast<long double>(std::nextafter(d, 2.0) - d);
    };
    EXPECT_LE(std::abs(e.s - s), 0.51L * ulp(s)) << k;
    EXPECT_LE(std::abs(e.c - c), 0.51L * ulp(c)) << k;
  }
}

// Angles below 1/32 keep the sine's relative accuracy (the tabled k = 0 is the polynomial alone;
// beyond it the error is absolute, a few ulps of the sine where it is as small as 1/32).
TEST(Trig, SmallAnglesKeepTheSinesRelativeAccuracy) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> e(-12.0, -1.51);  // 10^-1.51 < 1/32
  double worst = 0;
  for (int i = 0; i < 100000; ++i) {
    const double x = std::pow(10.0, e(rng)) * (i % 2 ? 1 : -1);
    double s, c;
    sin_cos(x, &s, &c);
    const long double sl = std::sin(static_cast<long double>(x));
    worst = std::max(worst, static_cast<double>(std::abs((s - sl) / sl)));
  }
  EXPECT_LT(worst, 2.5e-16);
}

// sin_cos2 is sin_cos of each angle, bit for bit: both tabled (the SSE2 lanes), one or both
// beyond |x| = 8 (the scalar path), and NaN.
TEST(Trig, SinCos2IsSinCosOfEachAngleBitForBit) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> near(-8.5, 8.5), far(-100.0, 100.0);
  auto same = [](double x0, double x1) {
    double s0, c0, s1, c1, r0, q0, r1, q1;
    sin_cos2(x0, x1, &s0, &c0, &s1, &c1);
    sin_cos(x0, &r0, &q0);
    sin_cos(x1, &r1, &q1);
    auto bits_equal = [](double a, double b) {
      return std::memcmp(&a, &b, sizeof a) == 0 || (std::isnan(a) && std::isnan(b));
    };
    return bits_equal(s0, r0) && bits_equal(c0, q0) && bits_equal(s1, r1) && bits_equal(c1, q1);
  };
  int differ = 0;
  for (int i = 0; i < 200000; ++i) {
    const double x0 = near(rng), x1 = i % 4 == 0 ? far(rng) : near(rng);
    differ += !same(x0, x1) + !same(x1, x0);
  }
  for (int k = -129; k <= 129; ++k) differ += !same((k + 0.5) / 16, -(k + 0.5) / 16);
  differ += !same(NAN, 1.0) + !same(0.0, -0.0) + !same(8.0, std::nextafter(8.0, 0.0));
  EXPECT_EQ(differ, 0);
}

}  // namespace
}  // namespace wheelgait
