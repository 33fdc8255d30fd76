// sin and cos of one angle together, branch-free and inlinable: the right-hand side evaluates
// two of them per call, and libm's sincos was a third of a control tick's cost.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

namespace wheelgait {

namespace trig_detail {

/// sin x and cos x to within about 1 ulp of the correctly rounded values, for |x| < 2^20.
/// Cody-Waite reduction by π/2 (a three-part π/2, the parts of fdlibm), then fdlibm's minimax
/// polynomials on |r| ≤ π/4 (degree 13 for sin, 14 for cos; error below 2^-58 there). Outside
/// |x| < 2^20 (never an angle of this model) it falls back to std::sin and std::cos.
[[gnu::always_inline]] inline void sin_cos_reduced(double x, double* s, double* c) {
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

struct Entry {
  double s, c;
};
/// sin and cos of k/16 for k in [-128, 128], made at compile time in long double (64-bit
/// significand) and rounded once to double: within half an ulp and 2^-11 of one.
constexpr Entry table_entry(int k) {
  constexpr long double kPiO2 = 1.57079632679489661923132169163975144L;
  const long double x = k / 16.0L, q = x / kPiO2;
  const int n = static_cast<int>(q >= 0 ? q + 0.5L : q - 0.5L);
  const long double r = x - n * kPiO2, r2 = r * r;  // |r| <= π/4: the Taylor series converge fast
  long double s = 0, c = 0, ts = r, tc = 1;
  for (int i = 1; i < 40; i += 2) {
    s += ts;
    ts *= -r2 / ((i + 1) * (i + 2));
    c += tc;
    tc *= -r2 / (i * (i + 1));
  }
  const int m = ((n % 4) + 4) % 4;
  const long double sv = m == 0 ? s : m == 1 ? c : m == 2 ? -s : -c;
  const long double cv = m == 0 ? c : m == 1 ? -s : m == 2 ? -c : s;
  return {static_cast<double>(sv), static_cast<double>(cv)};
}
constexpr std::array<Entry, 257> make_table() {
  std::array<Entry, 257> t{};
  for (int k = -128; k <= 128; ++k) t[k + 128] = table_entry(k);
  return t;
}
inline constexpr std::array<Entry, 257> kTable = make_table();

}  // namespace trig_detail

/// sin x and cos x, within about 1.1e-16 of the exact values (absolute; the sine within 2 ulps
/// near 0). For |x| < 8 (every angle of a stride): x = k/16 + δ with |δ| ≤ 1/32 (δ exact), the
/// tabled sin and cos of k/16 rotated by δ, whose sine and cosine - 1 are Taylor polynomials of
/// degree 7 and 8 (truncation below 3e-18 and 3e-20): half the operations of the reduction by π/2
/// and no quadrant selects on the right-hand side's chain. Elsewhere trig_detail::sin_cos_reduced.
[[gnu::always_inline]] inline void sin_cos(double x, double* s, double* c) {
  constexpr double kRound = 6755399441055744.0;  // 1.5 · 2^52: rounds to an integer
  if (!(std::abs(x) < 8.0)) {
    trig_detail::sin_cos_reduced(x, s, c);
    return;
  }
  const double k = (x * 16.0 + kRound) - kRound;  // k/16 nearest x; x·16 is exact
  const double d = x - k * 0.0625;                // exact (Sterbenz)
  const trig_detail::Entry& e = trig_detail::kTable[static_cast<int>(k) + 128];
  const double z = d * d;
  const double sd = d + d * z * (-1.66666666666666666667e-01 +
                                 z * (8.33333333333333333333e-03 + z * -1.98412698412698412698e-04));
  const double cm1 = z * (-0.5 + z * (4.16666666666666666667e-02 +
                                      z * (-1.38888888888888888889e-03 + z * 2.48015873015873015873e-05)));
  *s = e.s + (e.s * cm1 + e.c * sd);
  *c = e.c + (e.c * cm1 - e.s * sd);
}

}  // namespace wheelgait
