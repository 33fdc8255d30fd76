// sin and cos of one angle together, branch-free and inlinable: the right-hand side evaluates
// two of them per call, and libm's sincos was a third of a control tick's cost.
#pragma once

#include <cmath>
#include <cstdint>

namespace wheelgait {

/// sin x and cos x to within about 1 ulp of the correctly rounded values, for |x| < 2^20.
/// Cody-Waite reduction by π/2 (a three-part π/2, the parts of fdlibm), then fdlibm's minimax
/// polynomials on |r| ≤ π/4 (degree 13 for sin, 14 for cos; error below 2^-58 there). Outside
/// |x| < 2^20 (never an angle of this model) it falls back to std::sin and std::cos.
[[gnu::always_inline]] inline void sin_cos(double x, double* s, double* c) {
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
  // fdlibm's minimax kernels on |r| <= pi/4 (__kernel_sin, __kernel_cos with no tail; musl's
  // Estrin split of their polynomials): both within an ulp, and half the dependent operations of
  // the Taylor series they replaced (the right-hand side's latency is these chains).
  const double z = r * r, w = z * z;
  const double ps = (8.33333333332248946124e-03 +
                     z * (-1.98412698298579493134e-04 + z * 2.75573137070700676789e-06)) +
                    z * w * (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10);
  const double sin_r = r + z * r * (-1.66666666666666324348e-01 + z * ps);
  const double pc = z * (4.16666666666666019037e-02 +
                         z * (-1.38888888888741095749e-03 + z * 2.48015872894767294178e-05)) +
                    w * w *
                        (-2.75573143513906633035e-07 +
                         z * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11));
  const double hz = 0.5 * z, one_hz = 1.0 - hz;
  const double cos_r = one_hz + (((1.0 - one_hz) - hz) + z * pc);
  const int quadrant = static_cast<int>(static_cast<std::int64_t>(k) & 3);
  const double sv = (quadrant & 1) ? cos_r : sin_r;
  const double cv = (quadrant & 1) ? sin_r : cos_r;
  *s = (quadrant & 2) ? -sv : sv;
  *c = ((quadrant + 1) & 2) ? -cv : cv;
}

}  // namespace wheelgait
