// Dormand-Prince 5(4) with its continuous extension (Hairer, Nørsett & Wanner, DOPRI5), on a
// fixed-size state, for the hybrid stance integration. Header only: the right-hand side inlines.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace wheelgait {

/// Dense output of one accepted step on [t0, t0 + h]: y(t0 + s h), s in [0, 1].
template <int N>
struct DenseSegment {
  using Vector = Eigen::Matrix<double, N, 1>;
  double t0 = 0, h = 0;
  std::array<Vector, 5> rcont{Vector::Zero(), Vector::Zero(), Vector::Zero(), Vector::Zero(),
                              Vector::Zero()};

  double t1() const { return t0 + h; }
  Vector operator()(double t) const {
    const double s = (t - t0) / h, s1 = 1 - s;
    return rcont[0] + s * (rcont[1] + s1 * (rcont[2] + s * (rcont[3] + s1 * rcont[4])));
  }
};

namespace integrator_detail {
/// rough_pow's polynomial on x = m 2^k, m in [0.5, 1): 2^(p (k + log2 m)) = e_f 2^n, e_f in
/// [1, 2), n = floor(p (k + log2 m)) (`floor` given: libm's, or a truncation where it is exact).
template <class Floor>
inline void rough_pow_parts(double m, int k, double p, const Floor& floor, double* e_f, double* n) {
  // log2 m on [0.5, 1) through t = (m - 1/√2) / (m + 1/√2): log2 m = -1/2 + 2/ln2 atanh t.
  const double t = (m - 0.70710678118654752) / (m + 0.70710678118654752), t2 = t * t;
  const double log2_m = -0.5 + 2.8853900817779268 * t * (1 + t2 * (1.0 / 3 + t2 * (0.2 + t2 / 7)));
  const double y = p * (k + log2_m);
  *n = floor(y);
  const double f = (y - *n) * 0.69314718055994531;  // 2^y = 2^n e^f
  *e_f = 1 + f * (1 + f * (0.5 + f * (1.0 / 6 + f * (1.0 / 24 + f * (1.0 / 120)))));
}
/// rough_pow through libm's frexp, floor and ldexp: any x > 0 (subnormal, infinite).
inline double rough_pow_libm(double x, double p) {
  int k;
  const double m = std::frexp(x, &k);  // x = m 2^k, m in [0.5, 1)
  double e_f, n;
  rough_pow_parts(
      m, k, p, [](double y) { return std::floor(y); }, &e_f, &n);
  return std::ldexp(e_f, static_cast<int>(n));
}
}  // namespace integrator_detail

/// x^p for x > 0 to about 1e-4 relative, at a fraction of std::pow's cost: the step-size
/// controller's factors need no more (x ≤ 0 gives 0). For a normal x and |p log2 x| < 1000 it
/// splits and scales by the bits (frexp, floor and ldexp were calls into libm: 30 ns a call,
/// with the PI controller's two a step), bit for bit integrator_detail::rough_pow_libm.
inline double rough_pow(double x, double p) {
  if (!(x > 0)) return 0;
  std::uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  const int biased = static_cast<int>((b >> 52) & 0x7ff);
  if (biased == 0 || biased == 0x7ff || !(std::abs(p) <= 0.5))
    return integrator_detail::rough_pow_libm(x, p);
  // x = m 2^k, m in [0.5, 1) (frexp's): m has the biased exponent 1022. |p (k + log2 m)| < 1000.
  const std::uint64_t mb = (b & 0x800fffffffffffffULL) | (std::uint64_t{1022} << 52);
  double m;
  std::memcpy(&m, &mb, sizeof m);
  double e_f, n;
  integrator_detail::rough_pow_parts(
      m, biased - 1022, p,
      [](double y) {  // floor for |y| < 2^31: the truncation, moved down for a negative y
        const double t = static_cast<double>(static_cast<int>(y));
        return t > y ? t - 1 : t;
      },
      &e_f, &n);
  // e_f 2^n with 2^n from its bits (|n| < 1000: normal, and so is e_f 2^n: ldexp's, exactly).
  const std::uint64_t pb = static_cast<std::uint64_t>(static_cast<int>(n) + 1023) << 52;
  double two_n;
  std::memcpy(&two_n, &pb, sizeof two_n);
  return e_f * two_n;
}

/// Adaptive DOPRI5 stepper with first-same-as-last reuse and PI step-size control.
/// Plain data (doubles, fixed-size Eigen vectors of doubles and a counter, so a copy of its bytes
/// restores it bit for bit); every call that evaluates takes the right-hand side `rhs`, callable
/// as `Vector rhs(double t, const Vector& y)`.
template <int N>
class DormandPrince5 {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;

  DormandPrince5() = default;
  DormandPrince5(double rtol, double atol, double h_max)
      : rtol_(rtol), atol_(atol), h_max_(h_max) {}

  /// Starts (or restarts) at (t, y): evaluates f there and, if `h_guess` ≤ 0, picks the first
  /// step with Hairer's initial-step heuristic.
  template <class Rhs>
  void reset(Rhs& rhs, double t, const Vector& y, double h_guess = 0) {
    t_ = t;
    y_ = y;
    k1_ = eval(rhs, t, y);
    if (h_guess > 0) {
      h_ = std::min(h_guess, h_max_);  // a continuation: keep the controller's memory
    } else {
      h_ = initial_step(rhs);
      facold_pow_ = kFacoldPow;
    }
  }

  /// Takes one accepted step that does not pass `t_end`. A trial whose result is non-finite is
  /// rejected like one with a non-finite error (h shrinks tenfold). Returns false if the step
  /// size underflows (the stepper is then left at its last good point: t, y, f and the two
  /// segments as before the call); after true, y() and f() are finite.
  template <class Rhs>
  bool step(Rhs& rhs, double t_end) {
    for (;;) {
      double h = std::min(h_, h_max_);
      bool last = false;
      if (t_ + h >= t_end - 1e-14 * std::max(1.0, std::abs(t_end))) {
        h = t_end - t_;
        last = true;
      }
      if (!(h > 1e-14 * std::max(1.0, std::abs(t_)))) return false;
      Vector y_new, err;
      std::array<Vector, 7> k;
      attempt(rhs, h, &y_new, &k, &err);
      double e = 0;
      for (int i = 0; i < N; ++i) {
        const double sk = atol_ + rtol_ * std::max(std::abs(y_[i]), std::abs(y_new[i]));
        e += (err[i] / sk) * (err[i] / sk);
      }
      e = std::sqrt(e / N);
      // A bad trial step: try smaller. A finite error does not make a finite result: y_new = inf
      // over the scale inf gives the error 0 (f(t + h, y_new) = k[6] enters the error, e7 ≠ 0).
      if (!std::isfinite(e) || !y_new.allFinite()) {
        h_ = 0.1 * h;
        continue;
      }
      // PI control (beta = 0.04) as in DOPRI5.
      const double fac11 = rough_pow(e, 0.17);
      double fac = fac11 / facold_pow_;
      fac = std::clamp(fac / 0.9, 0.1, 5.0);
      if (e <= 1.0) {
        facold_pow_ = rough_pow(std::max(e, 1e-4), 0.04);
        cur_ = 1 - cur_;
        have_prev_ = have_last_;
        have_last_ = 1;
        seg_[cur_].t0 = t_;
        seg_[cur_].h = h;
        dense(h, y_new, k);
        t_ = last ? t_end : t_ + h;
        y_ = y_new;
        k1_ = k[6];
        const double h_new = h / fac;
        if (!last || h_new < h_) h_ = h_new;  // a clamped last step keeps the proposal
        return true;
      }
      h_ = h / std::min(fac11 / 0.9, 5.0);
    }
  }

  /// One step of exactly size h from (t0, y0) with f0 = f(t0, y0), no error control: the
  /// 5th-order solution at t0 + h, more accurate than the dense output at a located event.
  template <class Rhs>
  Vector step_from(Rhs& rhs, const Vector& y0, const Vector& f0, double t0, double h) {
    Vector y_new, err;
    std::array<Vector, 7> k;
    const double t_save = t_;
    const Vector y_save = y_, k1_save = k1_;
    t_ = t0;
    y_ = y0;
    k1_ = f0;
    attempt(rhs, h, &y_new, &k, &err);
    t_ = t_save;
    y_ = y_save;
    k1_ = k1_save;
    return y_new;
  }

  /// Moves the current time to `t` without stepping: for a boundary within round-off of the
  /// current time (a sum of control ticks that falls 1e-16 short of T_set).
  void snap_time(double t) { t_ = t; }

  double rtol() const { return rtol_; }
  double atol() const { return atol_; }
  double h_max() const { return h_max_; }
  static constexpr double beta() { return 0.04; }  ///< its PI controller's β (fixed)
  double t() const { return t_; }
  const Vector& y() const { return y_; }
  const Vector& f() const { return k1_; }  ///< f(t, y) at the current point
  double h_next() const { return h_; }
  const DenseSegment<N>& segment() const { return seg_[cur_]; }  ///< of the last step
  long evaluations() const { return evaluations_; }
  /// The interface shared with Dop853: the dense output of the last accepted step and of the
  /// one before it (formed as each step is taken; `rhs` is unused).
  template <class Rhs>
  const DenseSegment<N>& dense(Rhs&) const {
    return seg_[cur_];
  }
  template <class Rhs>
  const DenseSegment<N>& dense_prev(Rhs&) const {
    return seg_[1 - cur_];
  }
  const Vector& last_y0() const { return seg_[cur_].rcont[0]; }  ///< state at last_t0()
  bool has_last() const { return have_last_ != 0; }
  bool has_prev() const { return have_prev_ != 0; }
  double last_t0() const { return seg_[cur_].t0; }
  double last_t1() const { return seg_[cur_].t1(); }
  double prev_t0() const { return seg_[1 - cur_].t0; }
  /// The bookkeeping a restored copy must satisfy (indices and flags in range).
  bool consistent() const {
    return (cur_ == 0 || cur_ == 1) && (have_last_ == 0 || have_last_ == 1) &&
           (have_prev_ == 0 || have_prev_ == 1) && evaluations_ >= 0;
  }

 private:
  template <class Rhs>
  Vector eval(Rhs& rhs, double t, const Vector& y) {
    ++evaluations_;
    return rhs(t, y);
  }

  template <class Rhs>
  void attempt(Rhs& rhs, double h, Vector* y_new, std::array<Vector, 7>* k_out, Vector* err) {
    constexpr double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
    constexpr double a21 = 1.0 / 5;
    constexpr double a31 = 3.0 / 40, a32 = 9.0 / 40;
    constexpr double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
    constexpr double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561,
                     a54 = -212.0 / 729;
    constexpr double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
                     a65 = -5103.0 / 18656;
    constexpr double a71 = 35.0 / 384, a73 = 500.0 / 1113, a74 = 125.0 / 192, a75 = -2187.0 / 6784,
                     a76 = 11.0 / 84;
    constexpr double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920,
                     e5 = -17253.0 / 339200, e6 = 22.0 / 525, e7 = -1.0 / 40;
    auto& k = *k_out;
    k[0] = k1_;
    k[1] = eval(rhs, t_ + c2 * h, y_ + h * a21 * k[0]);
    k[2] = eval(rhs, t_ + c3 * h, y_ + h * (a31 * k[0] + a32 * k[1]));
    k[3] = eval(rhs, t_ + c4 * h, y_ + h * (a41 * k[0] + a42 * k[1] + a43 * k[2]));
    k[4] = eval(rhs, t_ + c5 * h, y_ + h * (a51 * k[0] + a52 * k[1] + a53 * k[2] + a54 * k[3]));
    k[5] = eval(rhs, t_ + h,
                y_ + h * (a61 * k[0] + a62 * k[1] + a63 * k[2] + a64 * k[3] + a65 * k[4]));
    *y_new = y_ + h * (a71 * k[0] + a73 * k[2] + a74 * k[3] + a75 * k[4] + a76 * k[5]);
    k[6] = eval(rhs, t_ + h, *y_new);
    *err = h * (e1 * k[0] + e3 * k[2] + e4 * k[3] + e5 * k[4] + e6 * k[5] + e7 * k[6]);
  }

  void dense(double h, const Vector& y_new, const std::array<Vector, 7>& k) {
    constexpr double d1 = -12715105075.0 / 11282082432, d3 = 87487479700.0 / 32700410799,
                     d4 = -10690763975.0 / 1880347072, d5 = 701980252875.0 / 199316789632,
                     d6 = -1453857185.0 / 822651844, d7 = 69997945.0 / 29380423;
    auto& rc = seg_[cur_].rcont;
    const Vector ydiff = y_new - y_;
    const Vector bspl = h * k[0] - ydiff;
    rc[0] = y_;
    rc[1] = ydiff;
    rc[2] = bspl;
    rc[3] = ydiff - h * k[6] - bspl;
    rc[4] = h * (d1 * k[0] + d3 * k[2] + d4 * k[3] + d5 * k[4] + d6 * k[5] + d7 * k[6]);
  }

  template <class Rhs>
  double initial_step(Rhs& rhs) {
    auto norm = [this](const Vector& v) {
      double s = 0;
      for (int i = 0; i < N; ++i) {
        const double sk = atol_ + rtol_ * std::abs(y_[i]);
        s += (v[i] / sk) * (v[i] / sk);
      }
      return std::sqrt(s / N);
    };
    const double d0 = norm(y_), d1 = norm(k1_);
    double h0 = (d0 < 1e-10 || d1 < 1e-10) ? 1e-6 : 0.01 * d0 / d1;
    h0 = std::min(h0, h_max_);
    const Vector f1 = eval(rhs, t_ + h0, y_ + h0 * k1_);
    const double d2 = norm(f1 - k1_) / h0;
    const double dm = std::max(d1, d2);
    const double h1 = dm <= 1e-15 ? std::max(1e-6, h0 * 1e-3) : std::pow(0.01 / dm, 0.2);
    return std::min({100 * h0, h1, h_max_});
  }

  double rtol_ = 1e-10, atol_ = 1e-10, h_max_ = 0.1;
  static constexpr double kFacoldPow = 0.69183097091893631;  // (1e-4)^0.04
  double t_ = 0, h_ = 0, facold_pow_ = kFacoldPow;
  Vector y_ = Vector::Zero(), k1_ = Vector::Zero();
  DenseSegment<N> seg_[2];  // the last step's and the one before (alternating)
  long cur_ = 0, have_last_ = 0, have_prev_ = 0;
  long evaluations_ = 0;
};

}  // namespace wheelgait
