// One stride: the stance integration on the full model (DOP853 or DOPRI5) or on the hybrid zero
// dynamics, the switch between them, and the state at a located event. The guards and the
// diagnostics are in stride_events.cc.
#include "wheelgait/stride.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "invalid_value.h"
#include "stride_events.h"
#include "wheelgait/error_series.h"
#include "wheelgait/zero_dynamics.h"

namespace wheelgait {
namespace {

using detail::invalid_value;
using detail::require;
using stride_detail::Geometry;
using stride_detail::geometry;
using stride_detail::kPi;
using Vec5 = Walker::Vec5;

// The longest Newton correction at a located event [s] that finish() takes by Taylor's first
// terms (stride_detail::taylor_step) instead of a re-step: the terms left out are below
// dt² |θ⃛| / 2 ≈ 5e-17 there (|θ⃛| up to about 100 rad/s³). The corrections measured are at
// most 3e-10 s (the dense output's 7th-order location); longer ones are re-stepped.
constexpr double kNewtonTaylorStep = 1e-9;

// What the full model's right-hand sides share: their stages take the lean rate (no λ), and
// `last` holds one (FullRhs: its last call's; ErrorRhs: its last at_end's, a step's end or a
// restart); last_eval() completes it with λ.
struct LeanRhs {
  const Model* model;
  const DesiredTrajectory* trajectory;
  double u_residual;
  ClosedLoopRate last{};

  ClosedLoopEval last_eval() const {
    return ClosedLoop(*model, *trajectory, u_residual).complete(last);
  }
};

// The full stance right-hand side on [θ1, θ2, θ̇1, θ̇2, W], W = ∫ u ẏ dt.
struct FullRhs : LeanRhs {
  Vec5 operator()(double t, const Vec5& x) {
    const State s = x.head<4>();
    const ClosedLoop loop(*model, *trajectory, u_residual);
    last = loop.rate((*trajectory)(t), s);
    Vec5 dx;
    dx << last.ds, last.u * (s[2] - s[3]);
    return dx;
  }
};
struct FullLift {
  Vec5 operator()(double, const Vec5& x) const { return x; }
  State state(double, const Vec5& x) const { return x.head<4>(); }
};

// The output reference of the error coordinates: y_d(t) under the baseline controller, else 0.
inline DesiredTrajectory::Point output_reference(const Model& model, const DesiredTrajectory& d,
                                                 double t) {
  if (model.parameters().controller != ControllerKind::kBaseline) return {0, 0, 0};
  return d(t);
}

// The full model on DOP853, in output-error coordinates [θ1, e, θ̇1, ė, W] with e = y - y_d(t)
// = θ1 - θ2 - y_d(t) (Eq. 12). The same equations as FullRhs; but under the baseline controller
// e obeys ë + k_d ė + k_p e = (w0 - w1) u_residual (Eqs. 14-15), so it stays small and smooth,
// and the steps resolve the slow motion of θ1 instead of the swing leg's whole turn (y_d falls
// by 2π - α), which cost four times the steps at equal error. Without the baseline controller
// the reference is 0 (e = y). y_d is evaluated once a stage. The stages keep nothing; a step's
// end and a restart (Dop853 calls at_end there) keep their rate in `last`.
struct ErrorRhs : LeanRhs {
  Vec5 operator()(double t, const Vec5& x) const {
    ClosedLoopRate r;
    return rate(t, x, &r);
  }
  Vec5 at_end(double t, const Vec5& x) { return rate(t, x, &last); }
  [[gnu::always_inline]] Vec5 rate(double t, const Vec5& x, ClosedLoopRate* r) const {
    const DesiredTrajectory::Point d = output_reference(*model, *trajectory, t);
    const State s(x[0], x[0] - d.y - x[1], x[2], x[2] - d.dy - x[3]);
    // ClosedLoop reads d only under the baseline controller, where it is y_d(t).
    *r = ClosedLoop(*model, *trajectory, u_residual).rate(d, s);
    Vec5 dx;
    dx << x[2], x[3], r->ds[2], (r->ds[2] - r->ds[3]) - d.ddy, r->u * (s[2] - s[3]);
    return dx;
  }
};
// f at a step's end with u and λ: the step's end (at_end) kept its rate.
inline ClosedLoopEval end_eval_of(ErrorRhs& rhs, double, const Vec5&) { return rhs.last_eval(); }
// f with u and λ at a (re)start (t, x) just made by the stepper's reset: ErrorRhs kept it
// (Dop853 calls at_end there); FullRhs keeps its last call's, which DOPRI5's initial-step
// heuristic (a reset without a step size) makes a trial point's, so it is evaluated afresh.
inline ClosedLoopEval restart_eval(ErrorRhs& rhs, double, const Vec5&) { return rhs.last_eval(); }
inline ClosedLoopEval restart_eval(FullRhs& rhs, double t, const Vec5& x) {
  return ClosedLoop(*rhs.model, *rhs.trajectory, rhs.u_residual).evaluate(t, x.head<4>());
}
constexpr int restart_evaluations(const ErrorRhs&) { return 0; }
constexpr int restart_evaluations(const FullRhs&) { return 1; }
// [θ1, e, θ̇1, ė, W] -> [θ1, θ2, θ̇1, θ̇2, W], and back (`drop`).
struct ErrorLift {
  const Model* model;
  const DesiredTrajectory* trajectory;
  Vec5 operator()(double t, const Vec5& x) const {
    Vec5 out;
    into(t, x, &out);
    return out;
  }
  // Element by element (a comma initializer compiled to a generic copy loop), into `out`:
  // current() lifts every tick.
  [[gnu::always_inline]] void into(double t, const Vec5& x, Vec5* out) const {
    const State s = state(t, x);
    Vec5& o = *out;
    o[0] = s[0];
    o[1] = s[1];
    o[2] = s[2];
    o[3] = s[3];
    o[4] = x[4];
  }
  [[gnu::always_inline]] State state(double t, const Vec5& x) const {
    const DesiredTrajectory::Point d = output_reference(*model, *trajectory, t);
    return State(x[0], x[0] - d.y - x[1], x[2], x[2] - d.dy - x[3]);
  }
  Vec5 drop(double t, const Vec5& x) const {
    const DesiredTrajectory::Point d = output_reference(*model, *trajectory, t);
    Vec5 out;
    out << x[0], (x[0] - x[1]) - d.y, x[2], (x[2] - x[3]) - d.dy, x[4];
    return out;
  }
};

// The full model under the baseline controller on [θ1, e, θ̇1, ė] (error_series.h), for the
// Taylor stepper: the series at a step's start, f at its end and at a restart (at_end, which
// keeps its rate in `last`, as ErrorRhs's). W is the energy balance (SeriesLift).
struct SeriesRhs : LeanRhs {
  int series(double t, const Vec4& x, const TaylorTruncation<4>& truncation,
             double (*c)[kMaxTaylorOrder + 1]) const {
    return error_series(*model, *trajectory, u_residual, t, x, truncation, c);
  }
  Vec4 at_end(double t, const Vec4& x) {
    const DesiredTrajectory::Point d = (*trajectory)(t);
    const State s(x[0], x[0] - d.y - x[1], x[2], x[2] - d.dy - x[3]);
    last = ClosedLoop(*model, *trajectory, u_residual).rate(d, s);
    return Vec4(x[2], x[3], last.ds[2], (last.ds[2] - last.ds[3]) - d.ddy);
  }
};
inline ClosedLoopEval end_eval_of(SeriesRhs& rhs, double, const Vec4&) { return rhs.last_eval(); }
inline ClosedLoopEval restart_eval(SeriesRhs& rhs, double, const Vec4&) { return rhs.last_eval(); }
constexpr int restart_evaluations(const SeriesRhs&) { return 0; }
// The stance state s with W = E(s) - e0, the energy balance (Walker::Vec5): what the Taylor
// steppers' lifts give.
[[gnu::always_inline]] inline void with_energy(const Model& model, double e0, const State& s,
                                               Vec5* out) {
  Vec5& o = *out;
  o[0] = s[0];
  o[1] = s[1];
  o[2] = s[2];
  o[3] = s[3];
  o[4] = model.stance_energy(s) - e0;
}
// [θ1, e, θ̇1, ė] -> [θ1, θ2, θ̇1, θ̇2, W] with W by the energy balance, and back (`drop`).
struct SeriesLift {
  const Model* model;
  const DesiredTrajectory* trajectory;
  double e0;  // Walker::Core::e0
  Vec5 operator()(double t, const Vec4& x) const {
    Vec5 out;
    into(t, x, &out);
    return out;
  }
  [[gnu::always_inline]] void into(double t, const Vec4& x, Vec5* out) const {
    with_energy(*model, e0, state(t, x), out);
  }
  [[gnu::always_inline]] State state(double t, const Vec4& x) const {
    const DesiredTrajectory::Point d = (*trajectory)(t);
    return State(x[0], x[0] - d.y - x[1], x[2], x[2] - d.dy - x[3]);
  }
  Vec4 drop(double t, const State& s) const {
    const DesiredTrajectory::Point d = (*trajectory)(t);
    return Vec4(s[0], (s[0] - s[1]) - d.y, s[2], (s[2] - s[3]) - d.dy);
  }
};

// The zero dynamics on [θ1, θ̇1] (zero_dynamics.h), for the Taylor stepper: the series at a
// step's start, f at its end (at_end), whose rows end_eval completes with u and λ.
struct ZeroRhs {
  const Model* model;
  const DesiredTrajectory* trajectory;
  // The point and rows of the last at_end (the stepper calls it at a step's end and at a
  // start), whose λ end_eval needs.
  double t_last = std::numeric_limits<double>::quiet_NaN();
  Vec2 z_last = Vec2::Zero();
  DesiredTrajectory::Point d_last{};
  zero_detail::Rows rows_last{};
  bool end_evaluated = false;  // end_eval had to evaluate (not the last at_end's point)

  int series(double t, const Vec2& z, const TaylorTruncation<2>& truncation,
             double (*c)[kMaxTaylorOrder + 1]) const {
    return zero_dynamics_series(*model, *trajectory, t, z[0], z[1], truncation, c);
  }
  Vec2 at_end(double t, const Vec2& z) {
    const DesiredTrajectory::Point d = (*trajectory)(t);
    rows_last = zero_detail::rows(*model, d, z[0], z[1]);
    t_last = t;
    z_last = z;
    d_last = d;
    return Vec2(z[1], rows_last.ddtheta1);
  }
  // Never read: a new torque leaves the zero dynamics (the full model's restarts read theirs).
  ClosedLoopEval last_eval() const { return end_eval_at(t_last, z_last); }
  ClosedLoopEval end_eval_at(double t, const Vec2& z) const {
    return zero_dynamics_evaluate(*model, (*trajectory)(t), z[0], z[1]);
  }
  ClosedLoopEval end_eval(double t, const Vec2& z) {
    end_evaluated = !(t == t_last && z == z_last);
    if (!end_evaluated) return zero_dynamics_evaluate(*model, d_last, z[0], z[1], rows_last);
    return zero_dynamics_evaluate(*model, (*trajectory)(t), z[0], z[1]);
  }
};
// f at a step's end with u and λ: the full model's last stage has it, the zero dynamics evaluate.
inline ClosedLoopEval end_eval_of(FullRhs& rhs, double, const Vec5&) { return rhs.last_eval(); }
inline ClosedLoopEval end_eval_of(ZeroRhs& rhs, double t, const Vec2& z) {
  return rhs.end_eval(t, z);
}
// Never called: a torque that changes leaves the zero dynamics first (Walker::advance).
inline ClosedLoopEval restart_eval(ZeroRhs& rhs, double t, const Vec2& z) {
  return rhs.end_eval(t, z);
}
constexpr int restart_evaluations(const ZeroRhs&) { return 0; }
// [θ1, θ̇1] -> zero_dynamics_state, and W by the energy balance (Walker::Vec5).
struct ZeroLift {
  const Model* model;
  const DesiredTrajectory* trajectory;
  double e0;  // Walker::Core::e0
  Vec5 operator()(double t, const Vec2& z) const {
    Vec5 x;
    into(t, z, &x);
    return x;
  }
  [[gnu::always_inline]] void into(double t, const Vec2& z, Vec5* out) const {
    with_energy(*model, e0, state(t, z), out);
  }
  [[gnu::always_inline]] State state(double t, const Vec2& z) const {
    return zero_dynamics_state((*trajectory)(t), z[0], z[1]);
  }
};

// A stepper's state y at t lifted: with W (Vec5) or the stance state alone.
template <class Lift, class Vector>
void lift_to(const Lift& lift, double t, const Vector& y, Vec5* out) {
  *out = lift(t, y);
}
template <class Lift, class Vector>
void lift_to(const Lift& lift, double t, const Vector& y, State* out) {
  *out = lift.state(t, y);
}

// The dense output of a stepper's last two steps at t, if they cover it. A step retaken to a tick
// end that snap_time moved by round-off starts up to 1e-16 s after the step before ended: a time
// in that gap is read on the step after it (a sample at the earlier step's end).
template <class Stepper, class MakeRhs, class Lift, class Out>
bool dense_at(Stepper& st, const MakeRhs& make_rhs, double last_residual, double prev_residual,
              const Lift& lift, double t, Out* out) {
  const double gap = 1e-13 * std::max(1.0, std::abs(t));
  if (st.has_last() && t >= st.last_t0()) {
    auto rhs = make_rhs(last_residual);
    lift_to(lift, t, st.dense(rhs)(t), out);
    return true;
  }
  if (st.has_prev() && t >= st.prev_t0() - gap) {
    auto rhs = make_rhs(prev_residual);
    lift_to(lift, t, st.dense_prev(rhs)(t), out);
    return true;
  }
  return false;
}

}  // namespace

// The steppers' own tolerances: SimulationOptions' rtol and atol times the path's factor (see
// stepper_tolerance_factor in stride.h), no tighter than 1e-14.
Walker::Steppers Walker::fresh_steppers(const SimulationOptions& o) {
  auto scaled = [](double tol, double factor) { return std::max(1e-14, tol * factor); };
  const double kz = stepper_tolerance_factor(IntegrationPath::kZeroDynamics, StepperKind::kDop853);
  const IntegrationPath full = o.path == IntegrationPath::kAuto ? o.path : IntegrationPath::kFull;
  const double k8 = stepper_tolerance_factor(full, StepperKind::kDop853);
  const double k5 = stepper_tolerance_factor(full, StepperKind::kDopri5);
  const double kt = stepper_tolerance_factor(full, StepperKind::kTaylor);
  Walker::Steppers st;
  st.full = Dop853<5>(scaled(o.rtol, k8), scaled(o.atol, k8), o.h_max);
  st.dopri5 = DormandPrince5<5>(scaled(o.rtol, k5), scaled(o.atol, k5), o.h_max);
  st.zero = TaylorStepper<2>(scaled(o.rtol, kz), scaled(o.atol, kz), o.h_max);
  st.series = TaylorStepper<4>(scaled(o.rtol, kt), scaled(o.atol, kt), o.h_max);
  return st;
}

double stepper_tolerance_factor(IntegrationPath path, StepperKind stepper) {
  // Measured by work_precision_bench over 1e-4 ... 1e-11 (stride_test's ErrorFollowsTheTolerance
  // holds it). A Fig. 7 stride-20 error is 100-1100x the DOP853 stepper's tolerance, erratically
  // (a stride's error, 0.02-0.2x, amplified x5000), in output-error coordinates (ErrorRhs) on the
  // full model: 1/300 keeps it within 4x the tolerance. The zero dynamics' Taylor stepper at 1/300
  // keeps it within 3.3x from 1e-4 to 1e-10, and at the floor below (8.8e-11 at 1e-11; at 1/150
  // 11x at 1e-5, at 1/30 114x).
  if (path == IntegrationPath::kZeroDynamics) return 1.0 / 300;
  if (stepper == StepperKind::kDopri5) return 1.0 / 100;
  // The full model's series is the zero dynamics' but for the output error (error_series.h):
  // 1/300 as theirs on the full path.
  if (stepper == StepperKind::kTaylor || stepper == StepperKind::kAuto)
    return path == IntegrationPath::kAuto ? 1.0 / 3 : 1.0 / 300;
  // Under kAuto the full model runs only under a residual torque, in ticks (stride.h; stride_test,
  // TicksUnderAResidualFollowTheTolerance holds it): a 20-stride amplification like
  // Fig. 7's has no residual torque. So the Taylor stepper (above) takes 1/3 there: a stride's
  // error in ticks of 0.01 s within 0.06x the tolerance on TicksUnderAResidualFollowTheTolerance's
  // schedules (1/10: 0.0092x; 1: 0.09x) and 0.17x over held torques up to 5 N·m (DOP853 0.16x),
  // 1.5 orders a tick fewer than at 1/300.
  return path == IntegrationPath::kAuto ? 1.0 / 40 : 1.0 / 300;
}

EarlyContactPolicy parse_early_contact_policy(std::string_view name) {
  if (name == "impact") return EarlyContactPolicy::kImpact;
  if (name == "fail") return EarlyContactPolicy::kFail;
  throw std::invalid_argument("unknown early-contact policy '" + std::string(name) +
                              "' (expected impact|fail)");
}

LiftOffPolicy parse_lift_off_policy(std::string_view name) {
  if (name == "fail") return LiftOffPolicy::kFail;
  if (name == "ignore") return LiftOffPolicy::kIgnore;
  throw std::invalid_argument("unknown lift-off policy '" + std::string(name) +
                              "' (expected fail|ignore)");
}

IntegrationPath parse_integration_path(std::string_view name) {
  if (name == "auto") return IntegrationPath::kAuto;
  if (name == "full") return IntegrationPath::kFull;
  if (name == "zero_dynamics") return IntegrationPath::kZeroDynamics;
  throw std::invalid_argument("unknown integration path '" + std::string(name) +
                              "' (expected auto|full|zero_dynamics)");
}

StepperKind parse_stepper(std::string_view name) {
  if (name == "dop853") return StepperKind::kDop853;
  if (name == "dopri5") return StepperKind::kDopri5;
  if (name == "taylor") return StepperKind::kTaylor;
  if (name == "auto") return StepperKind::kAuto;
  throw std::invalid_argument("unknown stepper '" + std::string(name) +
                              "' (expected dop853|dopri5|taylor|auto)");
}

StepperKind resolve_stepper(StepperKind kind, ControllerKind controller) {
  if (kind != StepperKind::kAuto) return kind;
  return controller == ControllerKind::kBaseline ? StepperKind::kTaylor : StepperKind::kDop853;
}

std::string_view to_string(IntegrationPath path) {
  switch (path) {
    case IntegrationPath::kAuto:
      return "auto";
    case IntegrationPath::kFull:
      return "full";
    case IntegrationPath::kZeroDynamics:
      return "zero_dynamics";
  }
  return "unknown";
}

std::string_view to_string(StepperKind stepper) {
  switch (stepper) {
    case StepperKind::kDop853:
      return "dop853";
    case StepperKind::kDopri5:
      return "dopri5";
    case StepperKind::kTaylor:
      return "taylor";
    case StepperKind::kAuto:
      return "auto";
  }
  return "unknown";
}

void SimulationOptions::validate() const {
  // The bounds also cap the work one stride can take (a server runs strides for remote users).
  require(rtol >= 1e-14 && rtol < 1, "rtol", rtol, "must be in [1e-14, 1)");
  require(atol >= 1e-14 && atol <= 1, "atol", atol, "must be in [1e-14, 1]");
  require(h_max >= 1e-6 && h_max <= 1, "h_max", h_max, "must be in [1e-6, 1] s");
  require(t_max > 0 && t_max <= 1000, "t_max", t_max, "must be in (0, 1000] s");
  if (!(std::isfinite(mu) && mu >= 0)) throw invalid_value("mu", mu, "must be finite and >= 0");
  if (!(std::isfinite(record_interval) && record_interval >= 0))
    throw invalid_value("record_interval", record_interval, "must be finite and >= 0");
  require(max_steps >= 1 && max_steps <= 100000000, "max_steps", max_steps, "must be in [1, 1e8]");
  const int path_value = static_cast<int>(path), stepper_value = static_cast<int>(stepper);
  require(path_value >= 0 && path_value <= 2, "path", path_value,
          "must be auto, full or zero_dynamics");
  require(stepper_value >= 0 && stepper_value <= 3, "stepper", stepper_value,
          "must be dop853, dopri5, taylor or auto");
}

Walker::Walker(const Model& model, const SimulationOptions& options)
    : model_(model), options_(options) {
  options_.validate();
  if (options_.path == IntegrationPath::kZeroDynamics &&
      model_.parameters().controller != ControllerKind::kBaseline)
    throw std::invalid_argument(
        "invalid path 'zero_dynamics': the zero dynamics need the baseline controller");
  full_ = resolve_stepper(options_.stepper, model_.parameters().controller);
  if (full_ == StepperKind::kTaylor && model_.parameters().controller != ControllerKind::kBaseline)
    throw std::invalid_argument(
        "invalid stepper 'taylor': the full model's series needs the baseline controller");
  d_.steppers = fresh_steppers(options_);
  // Under kAuto the full model's DOP853 runs at 1/40 of the tolerance so that tick ends read from
  // a held torque's dense output stay within it of stepping to them (stepper_tolerance_factor).
  // A torque new at this advance ends its steps at the advance's end (a tick, where the torque
  // may change again), and no tick end is read from their dense output: the last step, to the
  // advance's end, needs only the tolerance itself. So a proposal within (tol / stepper tol)^(1/8)
  // of that end (1.59) is stretched to it and accepted at the tolerance (Dop853::step): one step
  // a tick of 0.01 s at 1e-8, where the stepper's proposal, 0.008-0.009 s, took two. The stride
  // error stays within 0.02x the tolerance from 1e-4 to 1e-12 (stride_test,
  // TicksUnderAResidualFollowTheTolerance).
  if (options_.path == IntegrationPath::kAuto && full_ == StepperKind::kDop853) {
    const Dop853<5>& full = d_.steppers.full;
    const double ratio = std::min(options_.rtol / full.rtol(), options_.atol / full.atol());
    new_torque_stretch_ = std::max(1.0, std::pow(ratio, 0.125));
  }
}

void Walker::begin_stride(const State& post, double stance_x) {
  begin_stride(post, model_.parameters().T_set, model_.parameters().alpha, stance_x);
}

void Walker::begin_stride(const State& post_in, double T_set, double alpha, double stance_x) {
  // A copy: `post_in` may be this walker's own result().post, which d_ = Data{} clears below.
  const State post = post_in;
  if (!post.allFinite()) {
    std::ostringstream msg;
    msg << "invalid post-impact state [" << post.transpose() << "]: must be finite";
    throw std::invalid_argument(msg.str());
  }
  if (!(std::isfinite(T_set) && T_set > 0))
    throw invalid_value("T_set", T_set, "must be finite and > 0");
  if (!(std::isfinite(alpha) && alpha > 0 && alpha < kPi))
    throw invalid_value("alpha", alpha, "must be in (0, pi)");
  if (!std::isfinite(stance_x)) throw invalid_value("stance_x", stance_x, "must be finite");
  Parameters p = model_.parameters();
  p.alpha = alpha;
  d_ = Data{};
  current_point_.valid = false;
  end_eval_.valid = false;
  Steppers& st = d_.steppers;
  st = fresh_steppers(options_);
  d_.trajectory = DesiredTrajectory::plan(output(post), output_rate(post), p.y_set(), T_set);
  d_.stance_x = stance_x;
  d_.finished = false;
  d_.result.end = post;
  // y(0) = y_d(0) and ẏ(0) = ẏ_d(0) by Eq. (17): the stride starts on the zero dynamics.
  const bool zero =
      options_.path != IntegrationPath::kFull && p.controller == ControllerKind::kBaseline;
  st.on_zero = zero ? 1 : 0;
  if (zero) {
    ZeroRhs rhs{&model_, &d_.trajectory};
    st.zero.reset(rhs, 0.0, Vec2(post[0], post[2]));
    // W = 0 at the start: the energy of the state the lift reads there.
    d_.e0 = model_.stance_energy(ZeroLift{&model_, &d_.trajectory, 0}.state(0.0, st.zero.y()));
  } else if (full_ == StepperKind::kTaylor) {
    SeriesRhs rhs{{&model_, &d_.trajectory, 0.0}};
    const SeriesLift lift{&model_, &d_.trajectory, 0};
    st.series.reset(rhs, 0.0, lift.drop(0.0, post));
    d_.e0 = model_.stance_energy(lift.state(0.0, st.series.y()));
  } else {
    Vec5 x;
    x << post, 0.0;
    if (full_ == StepperKind::kDop853) {
      ErrorRhs rhs{{&model_, &d_.trajectory, 0.0}};
      st.full.reset(rhs, 0.0, ErrorLift{&model_, &d_.trajectory}.drop(0.0, x));
    } else {
      FullRhs rhs{{&model_, &d_.trajectory, 0.0}};
      st.dopri5.reset(rhs, 0.0, x);
    }
  }
  trace_.clear();
}

void Walker::set_data(const Data& d) {
  const Steppers& st = d.steppers;
  auto fail = [](const char* what) {
    throw std::invalid_argument(std::string("invalid walker state: ") + what);
  };
  const Steppers fresh = fresh_steppers(options_);
  auto check = [&](const auto& s, const auto& f) {
    if (s.rtol() != f.rtol() || s.atol() != f.atol() || s.h_max() != f.h_max() ||
        s.beta() != f.beta())
      fail("integrator tolerances differ from this walker's options");
    if (!s.consistent()) fail("inconsistent integrator bookkeeping");
    if (!(std::isfinite(s.t()) && s.t() >= 0 && s.y().allFinite() && s.f().allFinite() &&
          std::isfinite(s.h_next()) && s.h_next() >= 0))
      fail("non-finite or negative integrator state");
    if (s.has_prev() && !(s.has_last() && s.prev_t0() <= s.last_t0()))
      fail("inconsistent previous step");
  };
  check(st.full, fresh.full);
  check(st.dopri5, fresh.dopri5);
  check(st.zero, fresh.zero);
  check(st.series, fresh.series);
  if (st.on_zero != 0 && st.on_zero != 1) fail("bad path flag");
  if (st.on_zero && (options_.path == IntegrationPath::kFull ||
                     model_.parameters().controller != ControllerKind::kBaseline))
    fail("on the zero dynamics where this walker's options forbid them");
  const DesiredTrajectory& tr = d.trajectory;
  for (double c : tr.coefficients())
    if (!std::isfinite(c)) fail("non-finite trajectory coefficient");
  if (!(std::isfinite(tr.T_set()) && tr.T_set() > 0 && std::isfinite(tr.y_set())))
    fail("bad trajectory T_set or y_set");
  for (const Extremum* x : {&d.fz, &d.u, &d.ratio})
    if (x->n < 0 || x->n > 2) fail("bad extremum tracker");
  if (!(std::isfinite(d.stance_x) && std::isfinite(d.e0) && std::isfinite(d.residual) &&
        std::isfinite(d.prev_residual) && std::isfinite(d.last_residual) &&
        std::isfinite(d.next_record) && d.next_record >= 0))
    fail("non-finite walker fields");
  if (st.on_zero && (d.residual != 0 || d.last_residual != 0 || d.prev_residual != 0))
    fail("a residual torque on the zero dynamics");
  constexpr double kNoEvent = std::numeric_limits<double>::infinity();
  if (st.ahead == 0 && st.t_event != kNoEvent) fail("an impact pending without a step ahead");
  const Extremum& w = st.ahead_fz;
  if (w.n < 0 || w.n > 2 || (st.ahead == 0 && w.n != 0)) fail("bad step-ahead Fz window");
  for (int i = 0; i < 2; ++i)
    if (!(std::isfinite(w.t[i]) && std::isfinite(w.f[i]))) fail("non-finite step-ahead Fz window");
  if (st.ahead != 0) {
    // A step taken ahead: on a DOP853 stepper, with its dense output, past the walker's time.
    if (st.ahead != 1 || d.finished) fail("bad step-ahead flag");
    if (!st.on_zero && full_ == StepperKind::kDopri5) fail("a DOPRI5 step ahead");
    const bool series = full_ == StepperKind::kTaylor;
    const bool formed = st.on_zero ? st.zero.has_last() && st.zero.formed_dense() != nullptr
                        : series   ? st.series.has_last() && st.series.formed_dense() != nullptr
                                   : st.full.has_last() && st.full.formed_dense() != nullptr;
    const double t0 = st.on_zero ? st.zero.last_t0()
                      : series   ? st.series.last_t0()
                                 : st.full.last_t0();
    const double t1 = st.on_zero ? st.zero.t() : series ? st.series.t() : st.full.t();
    if (!formed || !(st.t_ahead >= t0 && st.t_ahead < t1)) fail("inconsistent step ahead");
    if (!(st.t_event > st.t_ahead && (st.t_event <= t1 || st.t_event == kNoEvent)))
      fail("inconsistent impact in the step ahead");
    for (double v : st.end)
      if (!std::isfinite(v)) fail("non-finite step-ahead end");
  }
  d_ = d;
  current_point_.valid = false;
  end_eval_.valid = false;
}

double Walker::phase_time() const {
  const Steppers& st = d_.steppers;
  if (st.ahead) return st.t_ahead;
  if (st.on_zero) return st.zero.t();
  if (full_ == StepperKind::kTaylor) return st.series.t();
  return full_ == StepperKind::kDop853 ? st.full.t() : st.dopri5.t();
}

Walker::Vec5 Walker::current() const {
  const Steppers& st = d_.steppers;
  if (!st.on_zero && full_ == StepperKind::kDopri5) return st.dopri5.y();
  const bool series = !st.on_zero && full_ == StepperKind::kTaylor;
  // On the dense output inside a step taken ahead (formed when the step was taken), else at the
  // stepper's point; both lifted to [θ1, θ2, θ̇1, θ̇2, W]. Remembered, keyed by the active
  // stepper's evaluation count, which every step, restart and formed dense output moves on, and
  // the time (begin_stride and set_data clear it): a tick reads the state, the hip work and u
  // several times.
  const long evals = st.on_zero ? st.zero.evaluations()
                     : series   ? st.series.evaluations()
                                : st.full.evaluations();
  const double t = st.ahead ? st.t_ahead : phase_time();
  auto& c = current_point_;
  if (c.valid && c.on_zero == st.on_zero && c.ahead == st.ahead && c.evals == evals && c.t == t)
    return c.x;
  if (st.on_zero) {
    const ZeroLift lift{&model_, &d_.trajectory, d_.e0};
    if (st.ahead)
      lift.into(t, (*st.zero.formed_dense())(t), &c.x);
    else
      lift.into(t, st.zero.y(), &c.x);
  } else if (series) {
    const SeriesLift lift{&model_, &d_.trajectory, d_.e0};
    if (st.ahead)
      lift.into(t, (*st.series.formed_dense())(t), &c.x);
    else
      lift.into(t, st.series.y(), &c.x);
  } else {
    const ErrorLift lift{&model_, &d_.trajectory};
    if (st.ahead)
      lift.into(t, (*st.full.formed_dense())(t), &c.x);
    else
      lift.into(t, st.full.y(), &c.x);
  }
  c.valid = true;
  c.on_zero = st.on_zero;
  c.ahead = st.ahead;
  c.evals = evals;
  c.t = t;
  return c.x;
}

Walker::Geometry Walker::geometry_at(const State& s) const {
  auto& c = geometry_cache_;
  for (int i = 0; i < 2; ++i)
    if (c.s[i] == s) return c.g[i];
  const int i = c.next;
  c.s[i] = s;
  c.g[i] = geometry(model_.r(), s);
  c.next = 1 - i;
  return c.g[i];
}

double Walker::last_step_t0() const {
  const Steppers& st = d_.steppers;
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  if (st.on_zero) return st.zero.has_prev() ? st.zero.last_t0() : kNone;
  if (full_ == StepperKind::kTaylor) return st.series.has_prev() ? st.series.last_t0() : kNone;
  if (full_ == StepperKind::kDop853) return st.full.has_prev() ? st.full.last_t0() : kNone;
  return st.dopri5.has_prev() ? st.dopri5.last_t0() : kNone;
}

Walker::Event Walker::restart_trackers(double t, const ClosedLoopEval& e) {
  if (!d_.sampled_start) return Event{};  // the start's sample (integrate) checks the point
  // u, Fx and Fz jump with the residual: extremes are located only within smooth stretches, so
  // the trackers start again from the value just after the jump.
  d_.fz = d_.u = d_.ratio = Extremum{};
  Event unused;
  sample(t, e, &unused);
  return point_event(t, e);
}

Walker::Event Walker::point_event(double t, const ClosedLoopEval& e) const {
  Event event;
  const double Fx = e.lambda[0], Fz = e.lambda[1];
  if (options_.lift_off == LiftOffPolicy::kFail && Fz <= 0) event.offer(Event::kLiftOff, t, false);
  if (options_.mu > 0 && options_.mu * Fz - std::abs(Fx) < 0) event.offer(Event::kSlip, t, false);
  return event;
}

template <class F>
decltype(auto) Walker::on_full_model(double u_residual, F&& f) {
  Steppers& st = d_.steppers;
  if (full_ == StepperKind::kTaylor) {
    SeriesRhs rhs{{&model_, &d_.trajectory, u_residual}};
    return f(st.series, rhs, SeriesLift{&model_, &d_.trajectory, d_.e0});
  }
  if (full_ == StepperKind::kDop853) {
    ErrorRhs rhs{{&model_, &d_.trajectory, u_residual}};
    return f(st.full, rhs, ErrorLift{&model_, &d_.trajectory});
  }
  FullRhs rhs{{&model_, &d_.trajectory, u_residual}};
  return f(st.dopri5, rhs, FullLift{});
}

Walker::Vec5 Walker::state_at(double t) { return dense_state_at<Vec5>(t); }
State Walker::stance_at(double t) { return dense_state_at<State>(t); }

// On the dense output: the lifted state (Out = Vec5, with W, whose energy costs a sin_cos2) or the
// stance state alone (State).
template <class Out>
Out Walker::dense_state_at(double t) {
  Steppers& st = d_.steppers;
  Out x;
  auto full_rhs = [this](double u) { return FullRhs{{&model_, &d_.trajectory, u}}; };
  auto error_rhs = [this](double u) { return ErrorRhs{{&model_, &d_.trajectory, u}}; };
  auto series_rhs = [this](double u) { return SeriesRhs{{&model_, &d_.trajectory, u}}; };
  if (!st.on_zero) {
    bool found;
    if (full_ == StepperKind::kTaylor)
      found = dense_at(st.series, series_rhs, d_.last_residual, d_.prev_residual,
                       SeriesLift{&model_, &d_.trajectory, d_.e0}, t, &x);
    else if (full_ == StepperKind::kDop853)
      found = dense_at(st.full, error_rhs, d_.last_residual, d_.prev_residual,
                       ErrorLift{&model_, &d_.trajectory}, t, &x);
    else
      found = dense_at(st.dopri5, full_rhs, d_.last_residual, d_.prev_residual, FullLift{}, t, &x);
    if (found) return x;
  }
  // On the zero dynamics, or before the first step after the switch to the full model.
  auto zero_rhs = [this](double) { return ZeroRhs{&model_, &d_.trajectory}; };
  const ZeroLift lift{&model_, &d_.trajectory, d_.e0};
  if (dense_at(st.zero, zero_rhs, 0.0, 0.0, lift, t, &x)) return x;
  // t at the start of the stride, before any step.
  if constexpr (std::is_same_v<Out, State>) {
    return current().head<4>();
  } else {
    return current();
  }
}

ClosedLoopEval Walker::evaluate(double u_residual) const {
  const double t = phase_time();
  if (d_.steppers.on_zero && u_residual == 0) {  // the same quantities, at half the cost
    const Vec5 x = current();
    return zero_dynamics_evaluate(model_, d_.trajectory(t), x[0], x[2]);
  }
  const State s = state();
  const auto& c = end_eval_;
  if (c.valid && c.t == t && c.u == u_residual && c.s == s) return c.e;  // the same numbers
  return ClosedLoop(model_, d_.trajectory, u_residual).evaluate(t, s);
}

bool Walker::advance(double duration, double u_residual, bool exact) {
  if (d_.finished) throw std::logic_error("Walker::advance: the stride has ended; begin a new one");
  if (!std::isfinite(u_residual)) throw invalid_value("u_residual", u_residual, "must be finite");
  if (!(duration >= 0)) throw invalid_value("duration", duration, "must be >= 0");
  Steppers& st = d_.steppers;
  bool new_torque = false;
  if (st.on_zero && u_residual != 0) {
    if (options_.path == IntegrationPath::kZeroDynamics)
      throw std::invalid_argument("invalid u_residual " + std::to_string(u_residual) +
                                  ": the zero_dynamics path takes no residual torque");
    // A residual torque leaves the zero dynamics: the full model from here to the impact.
    const double t = phase_time();
    const Vec5 x = current();
    if (st.ahead) {
      // A zero-dynamics step taken past t: its part up to t is folded in, the rest given up.
      st.drop_ahead();
      ZeroRhs zero_rhs{&model_, &d_.trajectory};
      if (fold_ahead(st.zero, zero_rhs, ZeroLift{&model_, &d_.trajectory, d_.e0}, t)) return true;
    }
    ClosedLoopEval e0;
    auto start = [&](auto& stepper, auto rhs, const auto& y) {
      const long before = stepper.evaluations();
      stepper.reset(rhs, t, y);
      e0 = restart_eval(rhs, t, y);
      d_.result.diagnostics.rhs_evaluations +=
          stepper.evaluations() - before + restart_evaluations(rhs);
    };
    if (full_ == StepperKind::kTaylor) {
      // W goes on by the energy balance from the same e0 (the zero dynamics' own).
      start(st.series, SeriesRhs{{&model_, &d_.trajectory, u_residual}},
            SeriesLift{&model_, &d_.trajectory, d_.e0}.drop(t, x.head<4>()));
    } else if (full_ == StepperKind::kDop853) {
      start(st.full, ErrorRhs{{&model_, &d_.trajectory, u_residual}},
            ErrorLift{&model_, &d_.trajectory}.drop(t, x));
    } else {
      start(st.dopri5, FullRhs{{&model_, &d_.trajectory, u_residual}}, x);
    }
    st.on_zero = 0;
    d_.residual = u_residual;
    const Event jump = restart_trackers(t, e0);
    if (jump.kind != Event::kNone) {  // the torque's jump lifts the stance tip off, or slips
      on_full_model(u_residual, [&](auto& stepper, auto& rhs, const auto& lift) {
        finish(stepper, rhs, lift, jump);
      });
      return true;
    }
    exact = true;  // a new torque: this advance ends a step at its end
    new_torque = true;
  }
  if (st.on_zero) {
    ZeroRhs rhs{&model_, &d_.trajectory};
    return integrate(st.zero, rhs, ZeroLift{&model_, &d_.trajectory, d_.e0}, duration, 0.0, exact,
                     false);
  }
  // (DOPRI5's steps always end at the advance's end: integrate sets `exact` for it.)
  return on_full_model(u_residual, [&](auto& stepper, auto& rhs, const auto& lift) {
    return integrate(stepper, rhs, lift, duration, u_residual, exact, new_torque);
  });
}

template <class Stepper, class Rhs, class Lift>
bool Walker::integrate(Stepper& stepper, Rhs& rhs, const Lift& lift, double duration,
                       double u_residual, bool exact, bool new_torque) {
  StrideDiagnostics& g = d_.result.diagnostics;
  Steppers& st = d_.steppers;
  if (u_residual != d_.residual) {
    // f changed: FSAL is void, and a step taken ahead is given up at the walker's time.
    const double t = phase_time();
    const typename Stepper::Vector y = st.ahead ? stepper.dense(rhs)(t) : stepper.y();
    if constexpr (!std::is_same_v<Rhs, ZeroRhs>) {
      if (st.ahead) {
        // The step taken ahead with the torque in force: its part up to t is folded in.
        st.drop_ahead();
        Rhs held = rhs;
        held.u_residual = d_.residual;
        if (fold_ahead(stepper, held, lift, t)) return true;
      }
    }
    st.drop_ahead();
    const long before = stepper.evaluations();
    // current() at t, if made: the restart is at the same point y (the stepper's, or the dense
    // output's at t, which current() read), so it stays the same numbers (re-keyed below).
    auto& c = current_point_;
    const bool same_point = c.valid && c.on_zero == st.on_zero && c.evals == before && c.t == t;
    stepper.reset(rhs, t, y, stepper.h_next());
    if (same_point) {
      c.ahead = 0;
      c.evals = stepper.evaluations();
    }
    const ClosedLoopEval e0 = restart_eval(rhs, t, y);
    g.rhs_evaluations += stepper.evaluations() - before + restart_evaluations(rhs);
    d_.residual = u_residual;
    const Event jump = restart_trackers(t, e0);
    if (jump.kind != Event::kNone) {  // the torque's jump lifts the stance tip off, or slips
      finish(stepper, rhs, lift, jump);
      return true;
    }
    exact = true;  // a torque that changes may change again at the end of this advance
    new_torque = true;
  }
  if (!d_.sampled_start) {
    const ClosedLoopEval e = evaluate_at(0.0, state());
    Event unused;
    sample(0.0, e, &unused);
    record_until(0.0);
    d_.sampled_start = true;
    // The start itself (with the first advance's torque, which may jump there from zero).
    const Event start = point_event(0.0, e);
    if (start.kind != Event::kNone) {
      finish(stepper, rhs, lift, start);
      return true;
    }
  }
  const double t_stop = phase_time() + duration;
  if (st.ahead) {
    if (t_stop < stepper.t() && t_stop < st.t_event) {  // still inside the step taken ahead
      if (ends_early(stepper, rhs, lift, t_stop, st.end[5], st.end[6])) return true;
      st.t_ahead = t_stop;
      return false;
    }
    st.drop_ahead();  // reached its end or the impact in it: fold it in as if just taken
    const ClosedLoopEval e1{Vec4(st.end[0], st.end[1], st.end[2], st.end[3]), st.end[4],
                            Vec2(st.end[5], st.end[6])};
    Geometry g0 = geometry_at(lift.state(stepper.last_t0(), stepper.last_y0()));
    if (fold_step(stepper, rhs, lift, &g0, e1)) return true;
  }
  if constexpr (std::is_same_v<Stepper, DormandPrince5<5>>) exact = true;
  if (options_.record_interval > 0) exact = true;
  const double T_set = d_.trajectory.T_set();
  Geometry g_prev = geometry_at(state());  // at the start of each step
  bool clamp = exact;
  while (stepper.t() < t_stop) {
    double t_end = options_.t_max;
    if (clamp) t_end = std::min(t_end, t_stop);
    if (stepper.t() < T_set) t_end = std::min(t_end, T_set);  // y_d is only C2 at T_set
    if (t_end - stepper.t() <= 1e-13 * std::max(1.0, std::abs(t_end))) {
      // A boundary within round-off (ticks summing to 1e-16 short of T_set): already there.
      stepper.snap_time(t_end);
      if (stepper.t() >= options_.t_max) {
        Event e;
        e.offer(Event::kTimeout, stepper.t(), false);
        finish(stepper, rhs, lift, e);
        return true;
      }
      continue;
    }
    if (g.steps >= options_.max_steps) {
      Event e;
      e.offer(Event::kStepLimit, stepper.t(), false);
      finish(stepper, rhs, lift, e);
      return true;
    }
    const double last_residual = d_.last_residual, prev_residual = d_.prev_residual;
    if (stepper.has_last()) d_.prev_residual = d_.last_residual;
    d_.last_residual = u_residual;
    const long evals0 = stepper.evaluations();
    bool ok;
    if constexpr (std::is_same_v<Stepper, Dop853<5>>) {
      // A new torque's step to the advance's end: the tolerance itself will do (Walker()).
      ok = stepper.step(rhs, t_end, new_torque && t_end == t_stop ? new_torque_stretch_ : 1.0);
    } else {
      ok = stepper.step(rhs, t_end);
    }
    g.rhs_evaluations += stepper.evaluations() - evals0;
    if (!ok) {
      Event e;
      e.offer(Event::kNumerical, stepper.t(), false);
      finish(stepper, rhs, lift, e);
      return true;
    }
    ++g.steps;
    // f(t1, y1), with u and λ (FullRhs: its last stage's, before anything else evaluates it).
    const ClosedLoopEval e1 = end_eval_of(rhs, stepper.t(), stepper.y());
    if constexpr (std::is_same_v<Rhs, ZeroRhs>) g.rhs_evaluations += rhs.end_evaluated;
    if constexpr (!std::is_same_v<Stepper, DormandPrince5<5>>) {
      if (stepper.t() > t_stop) {
        // Past the end of this advance with the torque held: keep the step for the next
        // advance if nothing happens in it (or only the impact, after t_stop), else take it
        // again to end at t_stop. Its dense output, formed here or by the guards, is counted.
        double t_event;
        const long evals1 = stepper.evaluations();
        const bool quiet = quiet_step(stepper, rhs, lift, g_prev, e1, t_stop, &t_event);
        if (quiet) stepper.dense(rhs);
        g.rhs_evaluations += stepper.evaluations() - evals1;
        if (quiet) st.ahead_fz = d_.fz;  // the advances' ends inside the step continue it
        if (quiet && ends_early(stepper, rhs, lift, t_stop, e1.lambda[0], e1.lambda[1]))
          return true;
        if (quiet) {
          st.ahead = 1;
          st.t_ahead = t_stop;
          st.t_event = t_event;
          const double end[7] = {e1.ds[0], e1.ds[1],     e1.ds[2],    e1.ds[3],
                                 e1.u,     e1.lambda[0], e1.lambda[1]};
          std::copy(end, end + 7, st.end);
          return false;
        }
        stepper.undo_last();
        --g.steps;
        d_.last_residual = last_residual;
        d_.prev_residual = prev_residual;
        clamp = true;
        continue;
      }
    }
    if (fold_step(stepper, rhs, lift, &g_prev, e1)) return true;
  }
  // The advance ends at a sample: a dip of Fz below zero in the last interval that no sample
  // shows yet ends the stride now (ends_early does so inside a step taken ahead).
  if (d_.fz.n == 2 && std::abs(d_.fz.t[1] - stepper.t()) <= 1e-12 * std::max(1.0, stepper.t())) {
    const double t_hidden = hidden_lift_off(d_.fz);
    if (t_hidden < stepper.t()) {
      Event e;
      e.offer(Event::kLiftOff, t_hidden, false);
      finish(stepper, rhs, lift, e);
      return true;
    }
  }
  return false;
}

// The parts a step is folded in by: one, but for the Taylor stepper's steps longer than
// kSampleSpacing, the environment's h_max (DOP853's were 0.028 s on average at 1e-8, and at most
// h_max), which are cut into parts of at most that: the u and λ extremes come from the samples
// at the parts' ends (within 0.2% of the located ones), and a guard that changes sign twice
// within a part goes unseen. One evaluation a cut.
constexpr double kSampleSpacing = 0.05;
// The parts of at most kSampleSpacing a stretch of h seconds is cut into (at most 1,000).
int sample_parts(double h) {
  const double parts = std::ceil(h / kSampleSpacing - 1e-9);
  return parts > 1 ? static_cast<int>(std::min(parts, 1000.0)) : 1;
}
template <class Stepper>
int fold_parts(const Stepper& stepper) {
  if constexpr (std::is_same_v<Stepper, TaylorStepper<2>> ||
                std::is_same_v<Stepper, TaylorStepper<4>>) {
    return sample_parts(stepper.t() - stepper.last_t0());
  } else {
    return 1;
  }
}

// The state at t on the last step's dense output and f there with u and λ (one evaluation, the
// zero dynamics' own where they run).
template <class Stepper, class Rhs, class Lift>
Walker::FoldPoint Walker::dense_point(Stepper& stepper, Rhs& rhs, const Lift& lift, double t) {
  const typename Stepper::Vector y = stepper.dense(rhs)(t);
  const State s = lift.state(t, y);
  if constexpr (std::is_same_v<Rhs, ZeroRhs>) {
    ++d_.result.diagnostics.rhs_evaluations;
    return {t, s, rhs.end_eval_at(t, y)};
  } else {
    return {t, s, evaluate_at(t, s)};
  }
}

// The end of part i of `parts` of the last step, its state and f there with u and λ (the step's
// own end for the last part).
template <class Stepper, class Rhs, class Lift>
Walker::FoldPoint Walker::fold_point(Stepper& stepper, Rhs& rhs, const Lift& lift, int i, int parts,
                                     const ClosedLoopEval& e1) {
  const double t0 = stepper.last_t0(), t1 = stepper.t();
  if (i == parts) return {t1, lift.state(t1, stepper.y()), e1};
  return dense_point(stepper, rhs, lift, t0 + (t1 - t0) * i / parts);
}

// The part [t0, t] of the last step, taken ahead (past t) with the torque in force and quiet
// (quiet_step), folded into the stride as fold_step folds a step: the guards and the samples, in
// parts of at most kSampleSpacing, the last at t, on the step's dense output. For a torque that
// changes at t inside the step (the rest is given up): without it the stride's extremes and a
// dip of Fz between the samples in that part were lost. Returns true when the stride has ended.
template <class Stepper, class Rhs, class Lift>
bool Walker::fold_ahead(Stepper& stepper, Rhs& rhs, const Lift& lift, double t) {
  const double t0 = stepper.last_t0();
  if (!(t > t0)) return false;
  Geometry g = geometry_at(lift.state(t0, stepper.last_y0()));
  const int parts = sample_parts(t - t0);
  return fold_points(stepper, rhs, lift, &g, parts, [&](int i) {
    return dense_point(stepper, rhs, lift, i == parts ? t : t0 + (t - t0) * i / parts);
  });
}

// An advance that ends at t_stop inside a step taken ahead reports the stride walking there. A
// lift-off or a slip between the samples is located only once a sample after it shows the
// extremum (up to two parts later, past several ticks), so Fz and |Fx/Fz| at t_stop are checked
// (one evaluation): Fz ≤ 0 or |Fx| > μ Fz there ends the stride in this advance, at the event
// located after the last sample (the step's start; the step ahead has no guard in it), and so
// does a dip of Fz below zero that the advances' ends show as a local minimum (located by Brent,
// as sample() does; StepperFlags::ahead_t). Returns true when the stride has ended. (A dip that
// shows in no advance end's window, or a slip that recovers within an advance, is still located
// when the step is folded in.)
template <class Stepper, class Rhs, class Lift>
bool Walker::ends_early(Stepper& stepper, Rhs& rhs, const Lift& lift, double t_stop, double fx1,
                        double fz1) {
  const double mu = options_.mu;
  // Only where the samples around the step (its start's, the one before, and its end's Fx and Fz)
  // leave room: Fz below twice its change between them or a quarter of the stride's largest Fz
  // so far (hidden_lift_off), or |Fx/Fz| within twice its change of μ. Elsewhere neither event
  // can happen inside the step, and no evaluation is spent.
  const Extremum &wf = d_.fz, &wr = d_.ratio;
  auto room = [](const Extremum& w, double f1) {
    const double f0 = w.n > 0 ? w.f[w.n - 1] : f1, fa = w.n == 2 ? w.f[0] : f0;
    return 2 * std::max(std::abs(f1 - f0), std::abs(f0 - fa));
  };
  const bool lift_off = options_.lift_off == LiftOffPolicy::kFail &&
                        std::min(wf.n > 0 ? wf.f[wf.n - 1] : fz1, fz1) <
                            std::max(room(wf, fz1), 0.25 * d_.result.diagnostics.fz_max);
  const double ratio1 = fx1 / fz1;
  const bool slip_check =
      mu > 0 && !(std::max(std::abs(wr.n > 0 ? wr.f[wr.n - 1] : ratio1), std::abs(ratio1)) +
                      room(wr, ratio1) <
                  mu);
  if (!lift_off && !slip_check) return false;
  auto lambda_at = [&](double t) { return dense_point(stepper, rhs, lift, t).e.lambda; };
  const Vec2 l = lambda_at(t_stop);
  const bool lifted = lift_off && l[1] <= 0;
  const bool slipped = slip_check && mu * l[1] - std::abs(l[0]) < 0;
  const double t0 = stepper.last_t0();
  auto fz = [&](double t) { return lambda_at(t)[1]; };
  Event event;
  StepperFlags& st = d_.steppers;
  if (lift_off && !lifted) {
    Extremum& w = st.ahead_fz;
    const Extremum before = w;
    const Refined rf = feed(&w, t_stop, l[1], 0);
    if (rf.found && rf.f <= 0 && before.f[0] > 0) {
      // Fz dips to zero between the advances' ends: the root lies in [t_a, t_min].
      w = before;
      const double ta = before.t[0];
      event.offer(Event::kLiftOff, stride_detail::locate(fz, ta, rf.t, fz(ta), rf.f), false);
    } else {
      const double t_hidden = hidden_lift_off(w);
      if (t_hidden < t_stop) event.offer(Event::kLiftOff, t_hidden, false);
    }
  }
  if (lifted)
    event.offer(Event::kLiftOff, stride_detail::locate(fz, t0, t_stop, fz(t0), l[1]), false);
  if (!lifted && !slipped && event.kind == Event::kNone) return false;
  if (slipped) {
    auto slack = [&](double t) {
      const Vec2 lt = lambda_at(t);
      return mu * lt[1] - std::abs(lt[0]);
    };
    event.offer(Event::kSlip,
                stride_detail::locate(slack, t0, t_stop, slack(t0), mu * l[1] - std::abs(l[0])),
                false);
  }
  d_.steppers.drop_ahead();
  finish(stepper, rhs, lift, event);
  return true;
}

// Folds the last accepted step [t0, t1] into the stride, part by part (fold_parts): every guard
// over a part (an event ends the stride there), then the diagnostics sample at its end (a dip of
// Fz below zero between the samples ends it too). `*g` is the geometry at t0 on entry, at t1 on
// return; e1 is f(t1, y1).
template <class Stepper, class Rhs, class Lift>
bool Walker::fold_step(Stepper& stepper, Rhs& rhs, const Lift& lift, Geometry* g,
                       const ClosedLoopEval& e1) {
  const double t1 = stepper.t();
  if constexpr (std::is_same_v<Stepper, Dop853<5>> || std::is_same_v<Stepper, TaylorStepper<4>>) {
    // e1 is the step end's (at_end): at (t1, s1) when the step ends at its own t0 + h, as
    // evaluate()'s.
    if (stepper.last_t1() == t1)
      end_eval_ = {true, t1, d_.residual, lift.state(t1, stepper.y()), e1};
  }
  const int parts = fold_parts(stepper);
  return fold_points(stepper, rhs, lift, g, parts,
                     [&](int i) { return fold_point(stepper, rhs, lift, i, parts, e1); });
}

// Folds the points point(1), ..., point(parts) of the last step, from its start on, into the
// stride: the guards over each part (an event ends the stride there), then the diagnostics
// sample at its end (a dip of Fz below zero between the samples ends it too). `*g` is the
// geometry at the step's start on entry, at the last point on return. Returns true when the
// stride has ended.
template <class Stepper, class Rhs, class Lift, class Point>
inline bool Walker::fold_points(Stepper& stepper, Rhs& rhs, const Lift& lift, Geometry* g,
                                int parts, const Point& point) {
  // The step's dense output, formed only if a guard needs it.
  auto at = [&](double t) -> State { return lift.state(t, stepper.dense(rhs)(t)); };
  auto lambda_at = [&](double t) { return evaluate_at(t, at(t)).lambda; };
  double ta = stepper.last_t0();
  for (int i = 1; i <= parts; ++i) {
    const FoldPoint b = point(i);
    const Geometry ga = *g, gb = geometry_at(b.s);
    *g = gb;
    bool armed = d_.armed, arm_now = false;
    Event event = stride_detail::detect(model_, options_, ta, b.t, ga, gb, b.s, b.e, &armed,
                                        &arm_now, at, lambda_at);
    d_.armed = armed;
    if (event.kind != Event::kNone || sample(b.t, b.e, &event)) {
      finish(stepper, rhs, lift, event);  // a guard, or Fz dipped below zero between samples
      return true;
    }
    record_until(b.t);
    if (arm_now) d_.armed = true;
    ta = b.t;
  }
  return false;
}

// True when folding the last step in would change nothing but the samples: no guard fires in
// it and Fz does not dip below zero between the samples; or when the one event in it is the
// impact, after t_stop: then *t_event is its time (else +∞), the time from which a later
// advance folds the step in. Changes nothing (but counts the evaluations of a located Fz
// minimum and of the parts' ends).
template <class Stepper, class Rhs, class Lift>
bool Walker::quiet_step(Stepper& stepper, Rhs& rhs, const Lift& lift, const Geometry& g0,
                        const ClosedLoopEval& e1, double t_stop, double* t_event) {
  *t_event = std::numeric_limits<double>::infinity();
  auto at = [&](double t) -> State { return lift.state(t, stepper.dense(rhs)(t)); };
  auto lambda_at = [&](double t) { return evaluate_at(t, at(t)).lambda; };
  const int parts = fold_parts(stepper);
  double ta = stepper.last_t0();
  Geometry ga = g0;
  bool armed = d_.armed;
  Extremum fz = d_.fz, ratio = d_.ratio;  // the samples sample() would take
  for (int i = 1; i <= parts; ++i) {
    const FoldPoint b = fold_point(stepper, rhs, lift, i, parts, e1);
    const Geometry gb = geometry_at(b.s);
    bool arm_now = false;
    const Event event = stride_detail::detect(model_, options_, ta, b.t, ga, gb, b.s, b.e, &armed,
                                              &arm_now, at, lambda_at);
    if (event.kind == Event::kContact && event.t > t_stop) {
      *t_event = event.t;  // detect() finds it again when the step is folded in, at the same time
      return true;
    }
    if (event.kind != Event::kNone) return false;
    const double Fz = b.e.lambda[1];
    if (options_.lift_off == LiftOffPolicy::kFail && fz.n == 2 && fz.f[1] < fz.f[0] &&
        fz.f[1] < Fz && fz.f[0] > 0) {
      const Refined rf = feed(&fz, b.t, Fz, 0);  // the minimum sample() would locate
      if (rf.found && rf.f <= 0) return false;
    } else {
      push_sample(&fz, b.t, Fz);
    }
    if (options_.mu > 0) {
      const Extremum before = ratio;
      if (slips(before, feed(&ratio, b.t, b.e.lambda[0] / Fz, 2))) return false;
    }
    if (arm_now) armed = true;
    ta = b.t;
    ga = gb;
  }
  return true;
}

// Ends the stride at `event`: the accurate state there, then conclude() (stride_events.cc).
template <class Stepper, class Rhs, class Lift>
void Walker::finish(Stepper& stepper, Rhs& rhs, const Lift& lift, const Event& event) {
  StrideDiagnostics& g = d_.result.diagnostics;
  d_.finished = true;
  if (event.kind == Event::kNumerical || event.kind == Event::kStepLimit) {
    d_.result.outcome =
        event.kind == Event::kNumerical ? Outcome::kNumericalError : Outcome::kStepLimit;
    d_.result.end = state();
    g.period = phase_time();
    return;
  }
  const long evals0 = stepper.evaluations();
  double t = event.t;
  Vec5 x;
  if (!stepper.has_last() || t >= stepper.t()) {
    x = current();
    t = phase_time();
  } else if (t >= stepper.last_t0()) {
    x = lift(t, stepper.dense(rhs)(t));
    if constexpr (!std::is_same_v<Stepper, DormandPrince5<5>>) {
      // DOP853: re-step from the step's start (8th order, not the dense output's 7th), with one
      // Newton step on a state guard along the flow.
      const double t0 = stepper.last_t0(), h = stepper.last_t1() - t0;
      auto step_to = [&](double tq) { return lift(tq, stepper.step_from_last(rhs, tq - t0)); };
      if (t > t0) x = step_to(t);
      if (event.state_guard && t > t0) {
        const double r = model_.r();
        const State s = x.template head<4>();
        const ClosedLoopEval e = ClosedLoop(model_, d_.trajectory, d_.residual).evaluate(t, s);
        const Vec4& ds = e.ds;
        double gv, dg;
        if (event.kind == Event::kContact) {
          gv = stride_detail::swing_height(r, s);
          dg = stride_detail::swing_height_rate(r, s, ds);
        } else {
          const Geometry geo = geometry(r, s);
          gv = geo.cos_1;
          dg = -geo.sin_1 * ds[0];
        }
        const double dt = dg != 0 ? -gv / dg : 0;
        if (dt != 0 && std::abs(dt) < 1e-3 * h) {
          const double t_new = std::clamp(t + dt, t0, t0 + h), dtc = t_new - t;
          if (std::abs(dtc) <= kNewtonTaylorStep) {
            x = stride_detail::taylor_step(x, e, dtc);  // a correction this short needs no re-step
          } else {
            x = step_to(t_new);
          }
          t = t_new;
        }
      }
    } else {
      // DOPRI5's dense output is 4th order: re-step from the segment start (5th order), with
      // Newton on a state guard along the flow.
      const DenseSegment<5>& seg = stepper.segment();
      const Vec5 x0 = seg.rcont[0];
      const Vec5 f0 = (seg.rcont[1] + seg.rcont[2]) / seg.h;
      auto step_to = [&](double tq) { return stepper.step_from(rhs, x0, f0, seg.t0, tq - seg.t0); };
      x = step_to(t);
      if (event.state_guard) {
        const double r = model_.r();
        for (int i = 0; i < 3; ++i) {
          const State s = x.head<4>();
          const Vec4 ds = ClosedLoop(model_, d_.trajectory, d_.residual)(t, s);
          double gv, dg;
          if (event.kind == Event::kContact) {
            gv = stride_detail::swing_height(r, s);
            dg = stride_detail::swing_height_rate(r, s, ds);
          } else {
            const Geometry geo = geometry(r, s);
            gv = geo.cos_1;
            dg = -geo.sin_1 * ds[0];
          }
          if (dg == 0) break;
          const double dt = -gv / dg;
          if (!(std::abs(dt) < seg.h) || dt == 0) break;
          t = std::clamp(t + dt, seg.t0, seg.t1());
          x = step_to(t);
        }
      }
    }
  } else {
    x = state_at(t);  // a lift-off located in the previous step
  }
  g.rhs_evaluations += stepper.evaluations() - evals0;
  Event earlier;
  if (!conclude(event, t, x, &earlier)) finish(stepper, rhs, lift, earlier);
}

StrideResult simulate_stride(const Model& model, const SimulationOptions& options,
                             const State& post) {
  Walker walker(model, options);
  walker.begin_stride(post);
  walker.advance(std::numeric_limits<double>::infinity());
  return walker.result();
}

}  // namespace wheelgait
