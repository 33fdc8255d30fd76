// A Taylor-series stepper (Jorba & Zou, "A software package for the numerical integration of
// ODEs by means of high-order Taylor methods", Experimental Mathematics 14, 2005): each step
// expands the solution at its start to order p by the recurrences of automatic differentiation
// (the right-hand side's `series`), picks the step from the last two coefficients, and sums the
// series at its end. The series is the step's dense output, of the step's own order, for nothing
// more. For the zero dynamics (zero_dynamics.h), whose steps DOP853 took 2-3x shorter at equal
// error, for 12 evaluations each.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

#include "wheelgait/integrator.h"

namespace wheelgait {

/// The highest order a TaylorStepper takes.
constexpr int kMaxTaylorOrder = 24;

/// Where a right-hand side's series may stop: at the first order n ≥ min_order whose last two
/// terms, |c_i[k]| w_i (h / 0.9)^k for k = n - 1 and n, are at most 1 (w_i = 1 / (atol + rtol
/// |y_i|): the step h is then within the tolerance), else at max_order (orders below 2 are
/// raised to 2). A series starting before a point where the equations stop being analytic (the
/// zero dynamics' T_set) is valid only up to it: the caller stops its steps there.
template <int N>
struct TaylorTruncation {
  double h;
  double w[N];
  int min_order, max_order;
};

/// One step's series: y(t0 + τ) = Σ_k c[k] τ^k, k ≤ order, τ in [0, h].
template <int N>
struct TaylorSegment {
  using Vector = Eigen::Matrix<double, N, 1>;
  double t0 = 0, h = 0;
  long order = 0;  // long: no padding bytes in a copy
  double c[N][kMaxTaylorOrder + 1] = {};
  double f0[N] = {};  // f(t0) as the stepper had it (at_end's; c[i][1] up to round-off)

  double t1() const { return t0 + h; }
  Vector operator()(double t) const {
    static_assert(sizeof(long) == sizeof(double));
    const double tau = t - t0;
    Vector y;
    for (int i = 0; i < N; ++i) {
      double v = c[i][order];
      for (long k = order - 1; k >= 0; --k) v = v * tau + c[i][k];
      y[i] = v;
    }
    return y;
  }
};

/// Adaptive, variable-order Taylor stepper on an N-state ODE, with the interface of Dop853 (the
/// walker's steppers are interchangeable): reset, step to at most t_end, the dense output of the
/// last two steps, undo_last. `rhs` has `int series(double t, const Vector& y, const
/// TaylorTruncation<N>&, double c[N][kMaxTaylorOrder + 1])`, the Taylor coefficients of the
/// solution through (t, y) (c[i][0] = y[i]) to the order it returns, and `Vector at_end(double t,
/// const Vector& y)`, f there, which the stepper calls at each step's end and at a (re)start, the
/// points its caller may ask f about (a right-hand side keeps what it evaluated).
///
/// The largest order follows the tolerance: p = 0.7 ln(1/ε) (clamped to [8, kMaxTaylorOrder]),
/// ε = min(rtol, atol), near the order that costs least a unit of time (the work of a step grows
/// as p², its length as ε^(1/p)). A step first asks the series for the longest step it may take
/// (h_max, or to t_end): the series stops at the lowest order (at least 6) whose last two terms
/// are within the tolerance there (a step capped short, by h_max or an event, costs fewer
/// orders). Else, at order p, the step is h = 0.9 min_k (1 / ‖c_k‖)^(1/k) over k = p - 1 and p,
/// with ‖c_k‖ the largest |c_k[i]| / (atol + rtol |y[i]|): the last terms of the series are then
/// about the tolerance, and the terms left out fall off geometrically (Jorba and Zou's rule).
/// Steps are never rejected; a non-finite end shrinks the step tenfold. Plain data (a copy of its
/// bytes restores it).
template <int N>
class TaylorStepper {
  // Plain doubles and longs without padding: a copy of the bytes (a state blob) is deterministic.
  static_assert(sizeof(TaylorSegment<N>) == sizeof(double) * (3 + N * (kMaxTaylorOrder + 2)),
                "TaylorSegment has padding");

 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  using Segment = TaylorSegment<N>;

  TaylorStepper() = default;
  TaylorStepper(double rtol, double atol, double h_max)
      : rtol_(rtol), atol_(atol), h_max_(h_max), order_(order_for(std::min(rtol, atol))) {}

  /// The order for a tolerance ε (see the class comment).
  static int order_for(double eps) {
    const double p = std::round(0.7 * std::log(1.0 / eps));
    return static_cast<int>(std::clamp(p, 8.0, static_cast<double>(kMaxTaylorOrder)));
  }

  /// Starts (or restarts) at (t, y): f there by at_end. `h_guess` is unused (the steps come from
  /// the series); the last accepted step stays available as the previous one.
  template <class Rhs>
  void reset(Rhs& rhs, double t, const Vector& y, double /*h_guess*/ = 0) {
    t_ = t;
    y_ = y;
    f_ = eval_end(rhs, t, y);
  }

  /// Takes one step that does not pass `t_end` (`stretch` is unused: the walker stretches only
  /// the full model's steps). Returns false if the series is not finite or the step underflows
  /// (the stepper is then at its last good point); after true, y() and f() are finite. As
  /// Dop853::step, the step overwrites the buffer of the step before the last one.
  template <class Rhs>
  bool step(Rhs& rhs, double t_end, double /*stretch*/ = 1) {
    const double reach = t_end - 1e-14 * std::max(1.0, std::abs(t_end));
    TaylorTruncation<N> trunc{
        t_ + h_max_ >= reach ? t_end - t_ : h_max_, {}, kMinOrder, static_cast<int>(order_)};
    const double h_min = 1e-14 * std::max(1.0, std::abs(t_));
    if (!(trunc.h > h_min)) return false;  // as Dop853: the steps before are kept
    for (int i = 0; i < N; ++i) trunc.w[i] = 1.0 / (atol_ + rtol_ * std::abs(y_[i]));
    Segment& s = buf_[1 - last_];
    have_prev_ = 0;  // `s` is about to hold this step, not that one
    s.t0 = t_;
    for (int i = 0; i < N; ++i) s.f0[i] = f_[i];
    s.order = rhs.series(t_, y_, trunc, s.c);
    evaluations_ += s.order;  // an order of the series costs about an evaluation of f
    // The series stops at the lowest order that reaches trunc.h; Jorba and Zou's step from its
    // last terms (through rough_pow, 1e-4 relative) is then at least trunc.h but for round-off,
    // so the step is trunc.h without it (its last two terms were finite and within the
    // tolerance there). A series that ran to its largest order takes Jorba and Zou's step.
    double h = trunc.h;
    if (s.order >= trunc.max_order) {
      const double h_series = step_size(s, trunc.w);
      if (!(h_series > 0)) return false;  // a non-finite series
      if (h_series < 0.999 * trunc.h) h = h_series;
    }
    for (;;) {
      bool last = false;
      if (t_ + h >= reach) {
        h = t_end - t_;
        last = true;
      }
      if (!(h > h_min)) return false;
      s.h = h;
      const double t1 = last ? t_end : t_ + h;
      const Vector y1 = s(t1);
      if (!y1.allFinite()) {
        h *= 0.1;
        continue;
      }
      const Vector f1 = eval_end(rhs, t1, y1);
      if (!f1.allFinite()) {
        h *= 0.1;
        continue;
      }
      have_prev_ = have_last_;
      have_last_ = 1;
      last_ = 1 - last_;
      t_ = t1;
      y_ = y1;
      f_ = f1;
      h_ = h;
      return true;
    }
  }

  /// The series of the last accepted step (its dense output; `rhs` is not needed).
  template <class Rhs>
  const Segment& dense(Rhs&) const {
    return buf_[last_];
  }
  /// The series of the step before it (requires has_prev()).
  template <class Rhs>
  const Segment& dense_prev(Rhs&) const {
    return buf_[1 - last_];
  }
  /// The state at last_t0() + h on the last step's series (Dop853's re-step; the series is
  /// already of the step's order).
  template <class Rhs>
  Vector step_from_last(Rhs&, double h) const {
    const Segment& s = buf_[last_];
    return s(s.t0 + h);
  }
  /// Takes back the last accepted step (requires has_last()), as Dop853::undo_last.
  void undo_last() {
    const Segment& s = buf_[last_];
    t_ = s.t0;
    for (int i = 0; i < N; ++i) y_[i] = s.c[i][0];
    for (int i = 0; i < N; ++i) f_[i] = s.f0[i];
    last_ = 1 - last_;
    have_last_ = have_prev_;
    have_prev_ = 0;
  }
  /// The series of the last accepted step (always formed).
  const Segment* formed_dense() const { return have_last_ ? &buf_[last_] : nullptr; }
  Vector last_y0() const {
    Vector y;
    for (int i = 0; i < N; ++i) y[i] = buf_[last_].c[i][0];
    return y;
  }
  bool has_last() const { return have_last_ != 0; }
  bool has_prev() const { return have_prev_ != 0; }
  double last_t0() const { return buf_[last_].t0; }
  double last_t1() const { return buf_[last_].t0 + buf_[last_].h; }
  double prev_t0() const { return buf_[1 - last_].t0; }
  void snap_time(double t) { t_ = t; }

  double rtol() const { return rtol_; }
  double atol() const { return atol_; }
  double h_max() const { return h_max_; }
  double beta() const { return 0; }
  int order() const { return static_cast<int>(order_); }
  double t() const { return t_; }
  const Vector& y() const { return y_; }
  const Vector& f() const { return f_; }  ///< f(t, y) at the current point
  double h_next() const { return h_; }
  /// Evaluations of f at step ends and restarts, and the series' orders (an order of the series
  /// costs about an evaluation).
  long evaluations() const { return evaluations_; }
  bool consistent() const {
    return (last_ == 0 || last_ == 1) && (have_last_ == 0 || have_last_ == 1) &&
           (have_prev_ == 0 || have_prev_ == 1) && evaluations_ >= 0 &&
           order_ == order_for(std::min(rtol_, atol_)) && buf_[0].order >= 0 &&
           buf_[0].order <= kMaxTaylorOrder && buf_[1].order >= 0 &&
           buf_[1].order <= kMaxTaylorOrder;
  }

 private:
  template <class Rhs>
  Vector eval_end(Rhs& rhs, double t, const Vector& y) {
    ++evaluations_;
    return rhs.at_end(t, y);
  }
  static constexpr int kMinOrder = 6;
  // 0.9 min over k = p - 1, p of (1 / ‖c_k‖)^(1/k), the norm scaled by w = 1 / (atol + rtol |y|);
  // 0 when the series is not finite; +∞ when both terms vanish.
  static double step_size(const Segment& s, const double* w) {
    double h = std::numeric_limits<double>::infinity();
    for (long k = s.order - 1; k <= s.order; ++k) {
      double norm = 0;
      for (int i = 0; i < N; ++i) norm = std::max(norm, std::abs(s.c[i][k]) * w[i]);
      if (!std::isfinite(norm)) return 0;
      if (norm > 0) h = std::min(h, rough_pow(norm, -1.0 / static_cast<double>(k)));
    }
    return 0.9 * h;
  }

  double rtol_ = 1e-10, atol_ = 1e-10, h_max_ = 0.1;
  long order_ = 16;
  double t_ = 0, h_ = 0;
  Vector y_ = Vector::Zero(), f_ = Vector::Zero();
  Segment buf_[2];
  long last_ = 0, have_last_ = 0, have_prev_ = 0;  // long: no padding bytes in a copy
  long evaluations_ = 0;
};

}  // namespace wheelgait
