// sin and cos of one angle together (and of two, in SSE2's lanes), inlinable: the right-hand
// sides evaluate two angles' a call, and libm's sincos was a third of a control tick's cost.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace wheelgait {

namespace trig_detail {

// 1.5 · 2^52: adding and subtracting it rounds to an integer. The tabled path's Taylor
// coefficients of sin δ / δ - 1 and cos δ - 1 in z = δ².
constexpr double kRound = 6755399441055744.0;
constexpr double kS1 = -1.66666666666666666667e-01, kS2 = 8.33333333333333333333e-03,
                 kS3 = -1.98412698412698412698e-04;
constexpr double kC1 = -0.5, kC2 = 4.16666666666666666667e-02, kC3 = -1.38888888888888888889e-03,
                 kC4 = 2.48015873015873015873e-05;

/// sin x and cos x to within about 1 ulp of the correctly rounded values, for |x| < 2^20.
/// Cody-Waite reduction by π/2 (a three-part π/2, the parts of fdlibm), then fdlibm's minimax
/// polynomials on |r| ≤ π/4 (degree 13 for sin, 14 for cos; error below 2^-58 there). Outside
/// |x| < 2^20 (never an angle of this model) it falls back to std::sin and std::cos.
[[gnu::always_inline]] inline void sin_cos_reduced(double x, double* s, double* c) {
  constexpr double kTwoOverPi = 0.6366197723675814;
  constexpr double kPiO2a = 1.5707963267341256;      // first 33 bits of π/2
  constexpr double kPiO2b = 6.077100506303966e-11;   // next 33 bits
  constexpr double kPiO2c = 2.0222662487959506e-21;  // the rest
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
  using namespace trig_detail;
  if (!(std::abs(x) < 8.0)) {
    sin_cos_reduced(x, s, c);
    return;
  }
  const double k = (x * 16.0 + kRound) - kRound;  // k/16 nearest x; x·16 is exact
  const double d = x - k * 0.0625;                // exact (Sterbenz)
  const Entry& e = kTable[static_cast<int>(k) + 128];
  const double z = d * d;
  const double sd = d + d * z * (kS1 + z * (kS2 + z * kS3));
  const double cm1 = z * (kC1 + z * (kC2 + z * (kC3 + z * kC4)));
  *s = e.s + (e.s * cm1 + e.c * sd);
  *c = e.c + (e.c * cm1 - e.s * sd);
}

/// sin_cos of two angles at once, bit for bit sin_cos(x0) and sin_cos(x1): the same operations in
/// the two lanes of SSE2 where both are tabled (IEEE arithmetic rounds each lane as a scalar),
/// half the instructions. The right-hand sides need two angles' a call.
[[gnu::always_inline]] inline void sin_cos2(double x0, double x1, double* s0, double* c0,
                                            double* s1, double* c1) {
#if defined(__SSE2__)
  using namespace trig_detail;
  if (std::abs(x0) < 8.0 && std::abs(x1) < 8.0) {
    // Both lanes' constants in memory, one aligned load each (_mm_set1_pd built each from a
    // scalar load and a shuffle).
    alignas(16) static constexpr double kv[10][2] = {
        {16.0, 16.0}, {kRound, kRound}, {0.0625, 0.0625}, {kS1, kS1}, {kS2, kS2},
        {kS3, kS3},   {kC1, kC1},       {kC2, kC2},       {kC3, kC3}, {kC4, kC4}};
    auto v = [](int i) { return _mm_load_pd(kv[i]); };
    const __m128d x = _mm_set_pd(x1, x0), round = v(1);
    const __m128d k = _mm_sub_pd(_mm_add_pd(_mm_mul_pd(x, v(0)), round), round);
    const __m128d d = _mm_sub_pd(x, _mm_mul_pd(k, v(2)));
    const __m128i ki = _mm_cvttpd_epi32(k);
    const int i0 = _mm_cvtsi128_si32(ki) + 128;
    const int i1 = _mm_cvtsi128_si32(_mm_shuffle_epi32(ki, 1)) + 128;
    const __m128d e0 = _mm_loadu_pd(&kTable[i0].s), e1 = _mm_loadu_pd(&kTable[i1].s);
    const __m128d es = _mm_unpacklo_pd(e0, e1), ec = _mm_unpackhi_pd(e0, e1);
    const __m128d z = _mm_mul_pd(d, d);
    auto madd = [](__m128d a, __m128d b, __m128d c) {  // c + a · b
      return _mm_add_pd(c, _mm_mul_pd(a, b));
    };
    const __m128d ps = madd(z, madd(z, v(5), v(4)), v(3));
    const __m128d sd = _mm_add_pd(d, _mm_mul_pd(_mm_mul_pd(d, z), ps));
    const __m128d pc = madd(z, madd(z, madd(z, v(9), v(8)), v(7)), v(6));
    const __m128d cm1 = _mm_mul_pd(z, pc);
    const __m128d s = _mm_add_pd(es, _mm_add_pd(_mm_mul_pd(es, cm1), _mm_mul_pd(ec, sd)));
    const __m128d c = _mm_add_pd(ec, _mm_sub_pd(_mm_mul_pd(ec, cm1), _mm_mul_pd(es, sd)));
    *s0 = _mm_cvtsd_f64(s);
    *s1 = _mm_cvtsd_f64(_mm_unpackhi_pd(s, s));
    *c0 = _mm_cvtsd_f64(c);
    *c1 = _mm_cvtsd_f64(_mm_unpackhi_pd(c, c));
    return;
  }
#endif
  sin_cos(x0, s0, c0);
  sin_cos(x1, s1, c1);
}

}  // namespace wheelgait
