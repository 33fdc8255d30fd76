// sin and cos of one angle together, branch-free and inlinable: the right-hand side evaluates
// two of them per call, and libm's sincos was a third of a control tick's cost.
#pragma once

#include <cmath>
#include <cstdint>

namespace wheelgait {

/// sin x and cos x to within about 1 ulp of the correctly rounded values, for |x| < 2^20.
/// Cody-Waite reduction by π/2 (a three-part π/2, the parts of fdlibm), then the Taylor series
/// on |r| ≤ π/4, whose truncation error there (|r|^19/19!, |r|^20/20!) is below 1e-19. Outside
/// |x| < 2^20 (never an angle of this model) it falls back to std::sin and std::cos.
inline void sin_cos(double x, double* s, double* c) {
  constexpr double kTwoOverPi = 0.6366197723675814;
  constexpr double kPiO2a = 1.5707963267341256;      // first 33 bits of π/2
  constexpr double kPiO2b = 6.077100506303966e-11;   // next 33 bits
  constexpr double kPiO2c = 2.0222662487959506e-21;  // the rest
  constexpr double kRound = 6755399441055744.0;      // 1.5 · 2^52: rounds to an integer
  if (!(std::abs(x) < 1048576.0)) {
    *s = std::sin(x);
    *c = std::cos(x);
    return;
  }
  const double k = (x * kTwoOverPi + kRound) - kRound;
  const double r = ((x - k * kPiO2a) - k * kPiO2b) - k * kPiO2c;
  const double z = r * r;
  // sin r = r (1 - z/3! + z²/5! - ...), cos r = 1 - z/2! + z²/4! - ..., Horner in z.
  const double sin_r =
      r + r * z *
              (-1.6666666666666666e-01 +
               z * (8.333333333333333e-03 +
                    z * (-1.984126984126984e-04 +
                         z * (2.7557319223985893e-06 +
                              z * (-2.505210838544172e-08 +
                                   z * (1.6059043836821613e-10 +
                                        z * (-7.647163731819816e-13 +
                                             z * (2.8114572543455206e-15 +
                                                  z * -8.22063524662433e-18))))))));
  const double cos_r =
      1.0 + z * (-0.5 + z * (4.1666666666666664e-02 +
                             z * (-1.388888888888889e-03 +
                                  z * (2.48015873015873e-05 +
                                       z * (-2.755731922398589e-07 +
                                            z * (2.08767569878681e-09 +
                                                 z * (-1.1470745597729725e-11 +
                                                      z * (4.779477332387385e-14 +
                                                           z * -1.5619206968586225e-16))))))));
  const int quadrant = static_cast<int>(static_cast<std::int64_t>(k) & 3);
  const double sv = (quadrant & 1) ? cos_r : sin_r;
  const double cv = (quadrant & 1) ? sin_r : cos_r;
  *s = (quadrant & 2) ? -sv : sv;
  *c = ((quadrant + 1) & 2) ? -cv : cv;
}

}  // namespace wheelgait
