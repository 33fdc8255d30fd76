// Tests of sin_cos (trig.h) against libm.
#include "wheelgait/trig.h"

#include <gtest/gtest.h>

#include <cmath>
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

}  // namespace
}  // namespace wheelgait
