// Dormand-Prince 8(5,3) with its 7th-order continuous extension (Hairer, Nørsett & Wanner,
// "Solving Ordinary Differential Equations I", Sec. II.5 and II.10; the DOP853 code), on a
// fixed-size state. Header only: the right-hand side inlines. The coefficients are the method's
// (as printed in DOP853 and SciPy's dop853_coefficients).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <type_traits>
#include <utility>

#include "wheelgait/integrator.h"

namespace wheelgait {

/// The 7th-order dense output of one DOP853 step on [t0, t0 + h]: y(t0 + s h), s in [0, 1].
template <int N>
struct Dense8Segment {
  using Vector = Eigen::Matrix<double, N, 1>;
  double t0 = 0, h = 0;
  Vector y0 = Vector::Zero();
  std::array<Vector, 7> F{Vector::Zero(), Vector::Zero(), Vector::Zero(), Vector::Zero(),
                          Vector::Zero(), Vector::Zero(), Vector::Zero()};

  double t1() const { return t0 + h; }
  Vector operator()(double t) const {
    const double s = (t - t0) / h, s1 = 1 - s;
    return y0 + s * (F[0] +
                     s1 * (F[1] + s * (F[2] + s1 * (F[3] + s * (F[4] + s1 * (F[5] + s * F[6]))))));
  }
};

namespace dop853 {
// Nodes c_i, stages 2..12 (c_12 = 1 is the last stage) and the three extra stages 14..16 of the
// dense output.
constexpr double c2 = 0.05260015195876773, c3 = 0.0789002279381516, c4 = 0.1183503419072274,
                 c5 = 0.2816496580927726, c6 = 0.3333333333333333, c7 = 0.25,
                 c8 = 0.3076923076923077, c9 = 0.6512820512820513, c10 = 0.6,
                 c11 = 0.8571428571428571, c14 = 0.1, c15 = 0.2, c16 = 0.7777777777777778;
constexpr double a21 = 0.05260015195876773;
constexpr double a31 = 0.0197250569845379, a32 = 0.0591751709536137;
constexpr double a41 = 0.02958758547680685, a43 = 0.08876275643042054;
constexpr double a51 = 0.2413651341592667, a53 = -0.8845494793282861, a54 = 0.924834003261792;
constexpr double a61 = 0.037037037037037035, a64 = 0.17082860872947386, a65 = 0.12546768756682242;
constexpr double a71 = 0.037109375, a74 = 0.17025221101954405, a75 = 0.06021653898045596,
                 a76 = -0.017578125;
constexpr double a81 = 0.03709200011850479, a84 = 0.17038392571223998, a85 = 0.10726203044637328,
                 a86 = -0.015319437748624402, a87 = 0.008273789163814023;
constexpr double a91 = 0.6241109587160757, a94 = -3.3608926294469414, a95 = -0.868219346841726,
                 a96 = 27.59209969944671, a97 = 20.154067550477894, a98 = -43.48988418106996;
constexpr double a101 = 0.47766253643826434, a104 = -2.4881146199716677, a105 = -0.590290826836843,
                 a106 = 21.230051448181193, a107 = 15.279233632882423, a108 = -33.28821096898486,
                 a109 = -0.020331201708508627;
constexpr double a111 = -0.9371424300859873, a114 = 5.186372428844064, a115 = 1.0914373489967295,
                 a116 = -8.149787010746927, a117 = -18.52006565999696, a118 = 22.739487099350505,
                 a119 = 2.4936055526796523, a1110 = -3.0467644718982196;
constexpr double a121 = 2.273310147516538, a124 = -10.53449546673725, a125 = -2.0008720582248625,
                 a126 = -17.9589318631188, a127 = 27.94888452941996, a128 = -2.8589982771350235,
                 a129 = -8.87285693353063, a1210 = 12.360567175794303, a1211 = 0.6433927460157636;
// 8th-order weights.
constexpr double b1 = 0.054293734116568765, b6 = 4.450312892752409, b7 = 1.8915178993145003,
                 b8 = -5.801203960010585, b9 = 0.3111643669578199, b10 = -0.1521609496625161,
                 b11 = 0.20136540080403034, b12 = 0.04471061572777259;
// Error estimators: the 5th-order one (er) and the 3rd-order one (bhh), Hairer's err and err2.
constexpr double er1 = 0.01312004499419488, er6 = -1.2251564463762044, er7 = -0.4957589496572502,
                 er8 = 1.6643771824549864, er9 = -0.35032884874997366, er10 = 0.3341791187130175,
                 er11 = 0.08192320648511571, er12 = -0.022355307863886294;
constexpr double bhh1 = 0.244094488188976377952755905512, bhh2 = 0.733846688281611857341361741547,
                 bhh3 = 0.0220588235294117647058823529412;
// The extra stages of the dense output (k14..k16; k13 = f(t + h, y_new)).
constexpr double a141 = 0.056167502283047954, a147 = 0.25350021021662483,
                 a148 = -0.2462390374708025, a149 = -0.12419142326381637,
                 a1410 = 0.15329179827876568, a1411 = 0.00820105229563469,
                 a1412 = 0.007567897660545699, a1413 = -0.008298;
constexpr double a151 = 0.03183464816350214, a156 = 0.028300909672366776,
                 a157 = 0.053541988307438566, a158 = -0.05492374857139099,
                 a1511 = -0.00010834732869724932, a1512 = 0.0003825710908356584,
                 a1513 = -0.00034046500868740456, a1514 = 0.1413124436746325;
constexpr double a161 = -0.42889630158379194, a166 = -4.697621415361164, a167 = 7.683421196062599,
                 a168 = 4.06898981839711, a169 = 0.3567271874552811, a1613 = -0.0013990241651590145,
                 a1614 = 2.9475147891527724, a1615 = -9.15095847217987;
// Dense output: F[3 + r] = h Σ_i d[r][i] k_i over the stages 1, 6..16.
constexpr double d[4][12] = {
    {-8.428938276109013, 0.5667149535193777, -3.0689499459498917, 2.38466765651207,
     2.117034582445028, -0.871391583777973, 2.2404374302607883, 0.6315787787694688,
     -0.08899033645133331, 18.148505520854727, -9.194632392478356, -4.436036387594894},
    {10.427508642579134, 242.28349177525817, 165.20045171727028, -374.5467547226902,
     -22.113666853125306, 7.733432668472264, -30.674084731089398, -9.332130526430229,
     15.697238121770845, -31.139403219565178, -9.35292435884448, 35.81684148639408},
    {19.985053242002433, -387.0373087493518, -189.17813819516758, 527.8081592054236,
     -11.57390253995963, 6.8812326946963, -1.0006050966910838, 0.7777137798053443,
     -2.778205752353508, -60.19669523126412, 84.32040550667716, 11.99229113618279},
    {-25.69393346270375, -154.18974869023643, -231.5293791760455, 357.6391179106141,
     93.40532418362432, -37.45832313645163, 104.0996495089623, 29.8402934266605, -43.53345659001114,
     96.32455395918828, -39.17726167561544, -149.72683625798564}};
}  // namespace dop853

namespace dop853 {
// Whether a right-hand side has `at_end(t, y)`: f at a point its caller may ask about again.
template <class Rhs, class Vector, class = void>
struct HasAtEnd : std::false_type {};
template <class Rhs, class Vector>
struct HasAtEnd<
    Rhs, Vector,
    std::void_t<decltype(std::declval<Rhs&>().at_end(0.0, std::declval<const Vector&>()))>>
    : std::true_type {};
}  // namespace dop853

/// Adaptive DOP853 stepper: 12 evaluations a step (first same as last), Hairer's error
/// estimate (the 5th-order estimate corrected by the 3rd-order one) and step-size control: with
/// `beta` = 0 (the default) DOP853's, h_new = h / clamp(err^(1/8) / 0.9, 1/6, 3); with beta > 0
/// the PI control of Hairer's codes (Gustafsson), h_new = h / clamp(err^(1/8 - 0.75 beta) /
/// err_old^beta / 0.9, 1/6, 3), err_old the last accepted step's error (at least 1e-4).
/// The dense output costs 3 more evaluations and is formed only on request (`dense`), for the
/// last accepted step or the one before it (`dense_prev`): the stages of both are kept in two
/// buffers that the steps alternate between, so accepting a step copies no stages.
/// Plain data (doubles, fixed-size Eigen vectors of doubles, ints and a long: a copy of its bytes
/// restores it bit for bit). `rhs` is callable as `Vector rhs(double t, const Vector& y)`; if
/// it has `Vector at_end(double t, const Vector& y)` too (the same numbers), the stepper calls
/// that at the points its caller may ask about again: a trial step's end f(t + h, y1) and a
/// (re)start f(t, y). A right-hand side may keep what it evaluated there, and its stages keep
/// nothing. (step_from_last's re-step evaluates no f at its end.)
template <int N>
class Dop853 {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;
  using Segment = Dense8Segment<N>;

  Dop853() = default;
  Dop853(double rtol, double atol, double h_max, double beta = 0)
      : rtol_(rtol), atol_(atol), h_max_(h_max), beta_(beta), facold_pow_(fresh_facold(beta)) {}

  /// Starts (or restarts) at (t, y): evaluates f there and, if `h_guess` ≤ 0, picks the first
  /// step with Hairer's initial-step heuristic. The last accepted step stays available as the
  /// previous one (its dense output needs the right-hand side it was taken with).
  template <class Rhs>
  void reset(Rhs& rhs, double t, const Vector& y, double h_guess = 0) {
    t_ = t;
    y_ = y;
    f_ = eval_end(rhs, t, y);
    h_ = h_guess > 0 ? std::min(h_guess, h_max_) : initial_step(rhs);
    facold_pow_ = fresh_facold(beta_);  // PI control starts afresh
  }

  /// Takes one accepted step that does not pass `t_end`. A trial whose result y1 or f(t + h, y1)
  /// is non-finite is rejected like one with a non-finite error (h shrinks tenfold). Returns
  /// false if the step size underflows (the stepper is then left at its last good point: t, y
  /// and f as before the call, finite); after true, y() and f() are finite. The trials overwrite
  /// the buffer of the step before the last one: once one is made, that step is gone (has_prev()
  /// turns false) whether or not the step succeeds; the last accepted step stays intact, and
  /// becomes the previous one when a step is accepted.
  ///
  /// `stretch` ≥ 1 lets a step reach t_end from further away: a proposal that falls short of
  /// t_end by less than a factor `stretch` is stretched to end there, and the trial is accepted
  /// up to an error of stretch⁸ times the tolerance (what an 8th-order step's error grows by when
  /// stretched so), instead of a step of the proposal and a short one to t_end. The proposal kept
  /// for the next step stays in the units of the stepper's own tolerance (the controller below
  /// is unchanged). For a t_end whose state a caller needs only to a looser tolerance.
  template <class Rhs>
  bool step(Rhs& rhs, double t_end, double stretch = 1) {
    Buffer& b = buf_[1 - last_];
    const double s2 = stretch * stretch, s8 = s2 * s2 * (s2 * s2);
    const double reach = t_end - 1e-14 * std::max(1.0, std::abs(t_end));
    for (;;) {
      double h = std::min(h_, h_max_);
      bool last = false;
      double err_max = 1;
      if (t_ + h >= reach) {
        h = t_end - t_;
        last = true;
      } else if (stretch > 1 && t_ + std::min(h_ * stretch, h_max_) >= reach) {
        h = t_end - t_;
        last = true;
        err_max = s8;
      }
      if (!(h > 1e-14 * std::max(1.0, std::abs(t_)))) return false;
      have_prev_ = 0;  // `b` is about to hold a trial, not that step
      b.valid = 0;
      b.dense = 0;
      const double e = attempt(rhs, t_, y_, f_, h, &b);
      // A bad trial step: try smaller. A finite error does not make a finite result: a stage
      // sum that overflows gives y1 = inf with the error 0 (the 3rd-order term inf/inf = NaN
      // turns Hairer's denominator into 1), and f(t + h, y1) enters no error term.
      if (!std::isfinite(e) || !b.y1.allFinite() || !b.k[12].allFinite()) {
        h_ = 0.1 * h;
        continue;
      }
      // Hairer's controller: h_new = h / clamp(err^(1/8 - 0.75 β) / err_old^β / 0.9, 1/6, 3).
      const double fac11 = rough_pow(e, 0.125 - 0.75 * beta_);
      if (e <= err_max) {
        const double fac = std::clamp(fac11 / facold_pow_ / 0.9, 1.0 / 6, 3.0);
        if (beta_ > 0) facold_pow_ = rough_pow(std::max(e, 1e-4), beta_);
        b.t0 = t_;
        b.h = h;
        b.valid = 1;
        b.dense = 0;
        have_prev_ = have_last_;
        have_last_ = 1;
        last_ = 1 - last_;
        t_ = last ? t_end : t_ + h;
        y_ = b.y1;
        f_ = b.k[12];
        const double h_new = h / fac;
        if (!last || h_new < h_) h_ = h_new;  // a clamped last step keeps the proposal
        return true;
      }
      h_ = h / std::min(fac11 / 0.9, 3.0);
    }
  }

  /// The dense output of the last accepted step, formed on the first call (3 evaluations with
  /// `rhs`, which must be the right-hand side that step was taken with).
  template <class Rhs>
  const Segment& dense(Rhs& rhs) {
    return form(rhs, &buf_[last_]);
  }
  /// The dense output of the step before the last one (requires has_prev()).
  template <class Rhs>
  const Segment& dense_prev(Rhs& rhs) {
    return form(rhs, &buf_[1 - last_]);
  }
  /// One step of exactly size h from the start of the last accepted step, no error control:
  /// the 8th-order solution at last_t0() + h, more accurate than the dense output at a located
  /// event (12 evaluations with `rhs`, the right-hand side of that step).
  template <class Rhs>
  Vector step_from_last(Rhs& rhs, double h) {
    const Buffer& b = buf_[last_];
    Buffer scratch;
    attempt(rhs, b.t0, b.y0, b.k[0], h, &scratch, false);
    return scratch.y1;
  }
  /// Takes back the last accepted step (requires has_last()): the stepper is at that step's start
  /// again, with its size as the next proposal; the step before it becomes the last one, and
  /// the one before that is gone (has_prev() false). For a step that went past where it may.
  void undo_last() {
    const Buffer& b = buf_[last_];
    t_ = b.t0;
    y_ = b.y0;
    f_ = b.k[0];
    h_ = b.h;
    last_ = 1 - last_;
    have_last_ = have_prev_;
    have_prev_ = 0;
  }
  /// The dense output of the last accepted step, once formed by dense() (else nullptr).
  const Segment* formed_dense() const { return buf_[last_].dense ? &buf_[last_].seg : nullptr; }
  const Vector& last_y0() const { return buf_[last_].y0; }  ///< state at last_t0()
  bool has_last() const { return have_last_ != 0; }
  bool has_prev() const { return have_prev_ != 0; }
  double last_t0() const { return buf_[last_].t0; }  ///< start of the last accepted step
  double last_t1() const { return buf_[last_].t0 + buf_[last_].h; }
  double prev_t0() const { return buf_[1 - last_].t0; }  ///< start of the step before it

  /// Moves the current time to `t` without stepping: for a boundary within round-off of the
  /// current time (a sum of control ticks that falls 1e-16 short of T_set).
  void snap_time(double t) { t_ = t; }

  double rtol() const { return rtol_; }
  double atol() const { return atol_; }
  double h_max() const { return h_max_; }
  double beta() const { return beta_; }  ///< the PI controller's β (0: DOP853's own control)
  double t() const { return t_; }
  const Vector& y() const { return y_; }
  const Vector& f() const { return f_; }  ///< f(t, y) at the current point
  double h_next() const { return h_; }
  long evaluations() const { return evaluations_; }
  /// The bookkeeping a restored copy must satisfy (indices and flags in range).
  bool consistent() const {
    return (last_ == 0 || last_ == 1) && (have_last_ == 0 || have_last_ == 1) &&
           (have_prev_ == 0 || have_prev_ == 1) && buf_[0].dense >= 0 && buf_[0].dense <= 1 &&
           buf_[1].dense >= 0 && buf_[1].dense <= 1 && evaluations_ >= 0 &&
           std::isfinite(facold_pow_) && facold_pow_ > 0;
  }

 private:
  // err_old^β before any accepted step: Hairer's err_old = 1e-4 (1 without PI control).
  static double fresh_facold(double beta) { return beta > 0 ? rough_pow(1e-4, beta) : 1.0; }

  struct Buffer {
    Buffer() { k.fill(Vector::Zero()); }
    double t0 = 0, h = 0;
    Vector y0 = Vector::Zero(), y1 = Vector::Zero();
    std::array<Vector, 13> k;  ///< k[0] = f(t0, y0), ..., k[12] = f(t0 + h, y1)
    Segment seg;
    long valid = 0, dense = 0;  // long: no padding bytes in a copy
  };

  template <class Rhs>
  Vector eval(Rhs& rhs, double t, const Vector& y) {
    ++evaluations_;
    return rhs(t, y);
  }
  template <class Rhs>
  Vector eval_end(Rhs& rhs, double t, const Vector& y) {
    ++evaluations_;
    if constexpr (dop853::HasAtEnd<Rhs, Vector>::value) {
      return rhs.at_end(t, y);
    } else {
      return rhs(t, y);
    }
  }

  // One trial step of size h from (t, y), f = f(t, y), into `b`; returns the scaled error norm.
  // With `at_end` false, only y1: no f(t + h, y1) and no error (returns 0).
  template <class Rhs>
  double attempt(Rhs& rhs, double t, const Vector& y, const Vector& f, double h, Buffer* bp,
                 bool at_end = true) {
    using namespace dop853;
    Buffer& b = *bp;
    auto& k = b.k;
    b.y0 = y;
    k[0] = f;
    k[1] = eval(rhs, t + c2 * h, y + h * a21 * k[0]);
    k[2] = eval(rhs, t + c3 * h, y + h * (a31 * k[0] + a32 * k[1]));
    k[3] = eval(rhs, t + c4 * h, y + h * (a41 * k[0] + a43 * k[2]));
    k[4] = eval(rhs, t + c5 * h, y + h * (a51 * k[0] + a53 * k[2] + a54 * k[3]));
    k[5] = eval(rhs, t + c6 * h, y + h * (a61 * k[0] + a64 * k[3] + a65 * k[4]));
    k[6] = eval(rhs, t + c7 * h, y + h * (a71 * k[0] + a74 * k[3] + a75 * k[4] + a76 * k[5]));
    k[7] = eval(rhs, t + c8 * h,
                y + h * (a81 * k[0] + a84 * k[3] + a85 * k[4] + a86 * k[5] + a87 * k[6]));
    k[8] =
        eval(rhs, t + c9 * h,
             y + h * (a91 * k[0] + a94 * k[3] + a95 * k[4] + a96 * k[5] + a97 * k[6] + a98 * k[7]));
    k[9] = eval(rhs, t + c10 * h,
                y + h * (a101 * k[0] + a104 * k[3] + a105 * k[4] + a106 * k[5] + a107 * k[6] +
                         a108 * k[7] + a109 * k[8]));
    k[10] = eval(rhs, t + c11 * h,
                 y + h * (a111 * k[0] + a114 * k[3] + a115 * k[4] + a116 * k[5] + a117 * k[6] +
                          a118 * k[7] + a119 * k[8] + a1110 * k[9]));
    k[11] = eval(rhs, t + h,
                 y + h * (a121 * k[0] + a124 * k[3] + a125 * k[4] + a126 * k[5] + a127 * k[6] +
                          a128 * k[7] + a129 * k[8] + a1210 * k[9] + a1211 * k[10]));
    const Vector dy = b1 * k[0] + b6 * k[5] + b7 * k[6] + b8 * k[7] + b9 * k[8] + b10 * k[9] +
                      b11 * k[10] + b12 * k[11];
    b.y1 = y + h * dy;
    if (!at_end) return 0;
    k[12] = eval_end(rhs, t + h, b.y1);
    // Hairer's error estimate: the 5th-order difference, damped where the 3rd-order one is
    // small relative to it.
    const Vector e5 = er1 * k[0] + er6 * k[5] + er7 * k[6] + er8 * k[7] + er9 * k[8] + er10 * k[9] +
                      er11 * k[10] + er12 * k[11];
    const Vector e3 = dy - bhh1 * k[0] - bhh2 * k[8] - bhh3 * k[11];
    double err = 0, err2 = 0;
    for (int i = 0; i < N; ++i) {
      const double sk = atol_ + rtol_ * std::max(std::abs(y[i]), std::abs(b.y1[i]));
      const double q5 = e5[i] / sk, q3 = e3[i] / sk;
      err += q5 * q5;
      err2 += q3 * q3;
    }
    double deno = err + 0.01 * err2;
    if (!(deno > 0)) deno = 1;
    return std::abs(h) * err * std::sqrt(1.0 / (N * deno));
  }

  template <class Rhs>
  const Segment& form(Rhs& rhs, Buffer* bp) {
    using namespace dop853;
    Buffer& b = *bp;
    if (b.dense) return b.seg;
    const auto& k = b.k;
    const double h = b.h, t = b.t0;
    const Vector& y = b.y0;
    const Vector k14 = eval(rhs, t + c14 * h,
                            y + h * (a141 * k[0] + a147 * k[6] + a148 * k[7] + a149 * k[8] +
                                     a1410 * k[9] + a1411 * k[10] + a1412 * k[11] + a1413 * k[12]));
    const Vector k15 = eval(rhs, t + c15 * h,
                            y + h * (a151 * k[0] + a156 * k[5] + a157 * k[6] + a158 * k[7] +
                                     a1511 * k[10] + a1512 * k[11] + a1513 * k[12] + a1514 * k14));
    const Vector k16 = eval(rhs, t + c16 * h,
                            y + h * (a161 * k[0] + a166 * k[5] + a167 * k[6] + a168 * k[7] +
                                     a169 * k[8] + a1613 * k[12] + a1614 * k14 + a1615 * k15));
    Segment& s = b.seg;
    s.t0 = t;
    s.h = h;
    s.y0 = y;
    const Vector dy = b.y1 - y;
    s.F[0] = dy;
    s.F[1] = h * k[0] - dy;
    s.F[2] = 2 * dy - h * (k[12] + k[0]);
    for (int r = 0; r < 4; ++r) {
      const double* dr = dop853::d[r];
      s.F[3 + r] = h * (dr[0] * k[0] + dr[1] * k[5] + dr[2] * k[6] + dr[3] * k[7] + dr[4] * k[8] +
                        dr[5] * k[9] + dr[6] * k[10] + dr[7] * k[11] + dr[8] * k[12] + dr[9] * k14 +
                        dr[10] * k15 + dr[11] * k16);
    }
    b.dense = 1;
    return s;
  }

  // Hairer's initial step (HINIT) for an 8th-order method.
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
    const double d0 = norm(y_), d1 = norm(f_);
    double h0 = (d0 < 1e-10 || d1 < 1e-10) ? 1e-6 : 0.01 * d0 / d1;
    h0 = std::min(h0, h_max_);
    const Vector f1 = eval(rhs, t_ + h0, y_ + h0 * f_);
    const double d2 = norm(f1 - f_) / h0;
    const double dm = std::max(d1, d2);
    const double h1 = dm <= 1e-15 ? std::max(1e-6, h0 * 1e-3) : std::pow(0.01 / dm, 1.0 / 8);
    return std::min({100 * h0, h1, h_max_});
  }

  double rtol_ = 1e-10, atol_ = 1e-10, h_max_ = 0.1;
  double beta_ = 0, facold_pow_ = 1;  // PI control: β, and err_old^β
  double t_ = 0, h_ = 0;
  Vector y_ = Vector::Zero(), f_ = Vector::Zero();
  Buffer buf_[2];
  long last_ = 0, have_last_ = 0, have_prev_ = 0;  // long: no padding bytes in a copy
  long evaluations_ = 0;
};

}  // namespace wheelgait
