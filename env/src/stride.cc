#include "wheelgait/stride.h"

#include <boost/math/tools/minima.hpp>
#include <boost/math/tools/toms748_solve.hpp>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "invalid_value.h"
#include "wheelgait/trig.h"

namespace wheelgait {
namespace {

using detail::invalid_value;
using detail::require;

constexpr double kPi = 3.14159265358979323846;
// The swing tip counts as off the ground above this height [m] (arms the impact guard).
constexpr double kArmHeight = 1e-9;

// The stance right-hand side on [θ1, θ2, θ̇1, θ̇2, W], W = ∫ u ẏ dt, keeping its last evaluation.
struct StanceRhs {
  const Model* model;
  const DesiredTrajectory* trajectory;
  double u_residual;
  ClosedLoopEval last{};

  Walker::Vec5 operator()(double t, const Walker::Vec5& x) {
    const State s = x.head<4>();
    last = ClosedLoop(*model, *trajectory, u_residual).evaluate(t, s);
    Walker::Vec5 dx;
    dx << last.ds, last.u * (s[2] - s[3]);
    return dx;
  }
};

// The guards' geometry at one state (SPEC.md conventions), from one sin_cos per angle.
struct Geometry {
  double z_s;    // swing-tip height above the slope [m]
  double x_s;    // swing-tip X ahead of the stance tip [m]
  double cos_1;  // cos θ1: the hip height over r
  double sin_1, sin_2;
};
Geometry geometry(double r, const State& s) {
  Geometry g;
  double c2;
  sin_cos(s[0], &g.sin_1, &g.cos_1);
  sin_cos(s[1], &g.sin_2, &c2);
  g.z_s = r * (g.cos_1 - c2);
  g.x_s = r * (g.sin_1 - g.sin_2);
  return g;
}
double swing_height(double r, const State& s) { return geometry(r, s).z_s; }
double swing_ahead(double r, const State& s) { return geometry(r, s).x_s; }
double hip_height(const State& s) { return geometry(1.0, s).cos_1; }
double swing_height_rate(double r, const State& s, const Vec4& ds) {
  const Geometry g = geometry(r, s);
  return r * (-g.sin_1 * ds[0] + g.sin_2 * ds[1]);
}

// Root of f on [a, b], f(a) and f(b) of opposite sign (or f(b) = 0), by TOMS 748.
template <class F>
double locate(F&& f, double a, double b, double fa, double fb) {
  if (fb == 0) return b;
  if (fa == 0 || (fa > 0) == (fb > 0)) return a;  // the condition held from the start
  std::uintmax_t iterations = 100;
  auto tol = [](double lo, double hi) { return std::abs(hi - lo) <= 1e-15 * (1 + std::abs(lo)); };
  const auto r = boost::math::tools::toms748_solve(f, a, b, fa, fb, tol, iterations);
  return 0.5 * (r.first + r.second);
}

}  // namespace

std::string_view to_string(Outcome outcome) {
  switch (outcome) {
    case Outcome::kImpact:
      return "impact";
    case Outcome::kEarlyContact:
      return "early_contact";
    case Outcome::kLiftOff:
      return "lift_off";
    case Outcome::kFall:
      return "fall";
    case Outcome::kScuff:
      return "scuff";
    case Outcome::kTimeout:
      return "timeout";
    case Outcome::kSlip:
      return "slip";
    case Outcome::kNumericalError:
      return "numerical_error";
    case Outcome::kStepLimit:
      return "step_limit";
  }
  return "unknown";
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
}

// A located event within the last step.
struct Walker::Event {
  enum Kind {
    kNone,
    kContact,
    kTakeOffFailed,
    kFall,
    kLiftOff,
    kSlip,
    kTimeout,
    kNumerical,
    kStepLimit
  };
  Kind kind = kNone;
  double t = std::numeric_limits<double>::infinity();
  bool state_guard = false;  // the guard is a function of the state alone (Newton refinement)
  void offer(Kind k, double time, bool guard) {
    if (time < t) *this = Event{k, time, guard};
  }
};

struct Walker::Refined {
  bool found = false;
  double t = 0, f = 0;
};

Walker::Walker(const Model& model, const SimulationOptions& options)
    : model_(model), options_(options) {
  options_.validate();
  d_.stepper = DormandPrince5<5>(options_.rtol, options_.atol, options_.h_max);
}

void Walker::begin_stride(const State& post, double stance_x) {
  begin_stride(post, model_.parameters().T_set, model_.parameters().alpha, stance_x);
}

void Walker::begin_stride(const State& post, double T_set, double alpha, double stance_x) {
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
  d_.stepper = DormandPrince5<5>(options_.rtol, options_.atol, options_.h_max);
  d_.trajectory = DesiredTrajectory::plan(output(post), output_rate(post), p.y_set(), T_set);
  d_.stance_x = stance_x;
  d_.finished = false;
  d_.result.end = post;
  StanceRhs rhs{&model_, &d_.trajectory, 0.0};
  Vec5 x;
  x << post, 0.0;
  d_.stepper.reset(rhs, 0.0, x);
  trace_.clear();
}

void Walker::set_data(const Data& d) {
  const DormandPrince5<5>& st = d.stepper;
  auto fail = [](const char* what) {
    throw std::invalid_argument(std::string("invalid walker state: ") + what);
  };
  if (st.rtol() != options_.rtol || st.atol() != options_.atol || st.h_max() != options_.h_max)
    fail("integrator tolerances differ from this walker's options");
  if (!(std::isfinite(st.t()) && st.t() >= 0 && st.y().allFinite() && st.f().allFinite() &&
        std::isfinite(st.h_next()) && st.h_next() >= 0))
    fail("non-finite or negative integrator state");
  const DesiredTrajectory& tr = d.trajectory;
  for (double c : tr.coefficients())
    if (!std::isfinite(c)) fail("non-finite trajectory coefficient");
  if (!(std::isfinite(tr.T_set()) && tr.T_set() > 0 && std::isfinite(tr.y_set())))
    fail("bad trajectory T_set or y_set");
  for (const Extremum* x : {&d.fz, &d.u, &d.ratio})
    if (x->n < 0 || x->n > 2) fail("bad extremum tracker");
  if (!(std::isfinite(d.stance_x) && std::isfinite(d.residual) && std::isfinite(d.prev_residual) &&
        std::isfinite(d.next_record) && d.next_record >= 0))
    fail("non-finite walker fields");
  if (d.have_prev && !(d.prev_segment.h > 0 && d.prev_segment.t1() <= st.segment().t0 + 1e-9))
    fail("inconsistent previous segment");
  d_ = d;
}

Walker::Vec5 Walker::state_at(double t) const {
  const DenseSegment<5>& cur = d_.stepper.segment();
  if (d_.have_prev && t < cur.t0) return d_.prev_segment(t);
  return cur(t);
}

ClosedLoopEval Walker::evaluate_at(double t, const State& s) {
  ++d_.result.diagnostics.rhs_evaluations;
  const bool in_prev = d_.have_prev && t < d_.stepper.segment().t0;
  const double u_residual = in_prev ? d_.prev_residual : d_.residual;
  return ClosedLoop(model_, d_.trajectory, u_residual).evaluate(t, s);
}

ClosedLoopEval Walker::evaluate(double u_residual) const {
  return ClosedLoop(model_, d_.trajectory, u_residual).evaluate(phase_time(), state());
}

// Feeds one sample of quantity `which` (0: Fz, 1: u, 2: Fx/Fz). When the middle of the last
// three samples is a strict local extremum, locates it on the dense output by Brent's method.
Walker::Refined Walker::feed(Extremum* x, double t, double f, int which) {
  Refined out;
  if (x->n == 2) {
    const double fa = x->f[0], fb = x->f[1];
    const bool is_min = fb < fa && fb<f, is_max = fb> fa && fb > f;
    if (is_min || is_max) {
      const double sign = is_min ? 1.0 : -1.0;
      auto q = [&](double tq) {
        const State s = state_at(tq).head<4>();
        const ClosedLoopEval e = evaluate_at(tq, s);
        const double v = which == 0 ? e.lambda[1] : which == 1 ? e.u : e.lambda[0] / e.lambda[1];
        return sign * v;
      };
      std::uintmax_t iterations = 60;
      const auto r = boost::math::tools::brent_find_minima(q, x->t[0], t, 40, iterations);
      out = {true, r.first, sign * r.second};
      // The refined value can only improve on the sample.
      if (sign * out.f > sign * fb) out = {true, x->t[1], fb};
    }
    x->t[0] = x->t[1];
    x->f[0] = x->f[1];
    x->t[1] = t;
    x->f[1] = f;
  } else {
    x->t[x->n] = t;
    x->f[x->n] = f;
    ++x->n;
  }
  return out;
}

// Folds the sample at (t, e) into the diagnostics. Returns true and sets `lift_off` if a refined
// minimum of Fz is ≤ 0 under LiftOffPolicy::kFail.
bool Walker::sample(double t, const ClosedLoopEval& e, Event* lift_off) {
  StrideDiagnostics& g = d_.result.diagnostics;
  const double Fx = e.lambda[0], Fz = e.lambda[1];
  const Extremum fz_before = d_.fz;
  const Refined rf = feed(&d_.fz, t, Fz, 0);
  if (options_.lift_off == LiftOffPolicy::kFail && rf.found && rf.f <= 0 && fz_before.f[0] > 0) {
    // Fz dips to zero between samples: the root lies in [t_a, t_min], t_a the window's start.
    auto fz = [&](double tq) { return evaluate_at(tq, state_at(tq).head<4>()).lambda[1]; };
    const double ta = fz_before.t[0];
    lift_off->offer(Event::kLiftOff, locate(fz, ta, rf.t, fz(ta), rf.f), false);
    d_.fz = fz_before;
    return true;
  }
  auto fz_point = [&](double tq, double v) {
    if (v < g.fz_min) {
      g.fz_min = v;
      g.t_fz_min = tq;
    }
    g.fz_max = std::max(g.fz_max, v);
  };
  fz_point(t, Fz);
  if (rf.found) fz_point(rf.t, rf.f);
  g.u_max = std::max(g.u_max, std::abs(e.u));
  g.fx_fz_max = std::max(g.fx_fz_max, std::abs(Fx / Fz));
  const Refined ru = feed(&d_.u, t, e.u, 1);
  if (ru.found) g.u_max = std::max(g.u_max, std::abs(ru.f));
  const Refined rr = feed(&d_.ratio, t, Fx / Fz, 2);
  if (rr.found) g.fx_fz_max = std::max(g.fx_fz_max, std::abs(rr.f));
  return false;
}

void Walker::record_until(double t_end) {
  if (options_.record_interval <= 0) return;
  while (d_.next_record <= t_end) {
    const double t = d_.next_record;
    const State s = t == phase_time() ? state() : State(state_at(t).head<4>());
    const ClosedLoopEval e = evaluate_at(t, s);
    trace_.push_back(
        {t, coordinates(s, d_.stance_x), velocities(s), e.u, e.lambda[0], e.lambda[1]});
    d_.next_record = options_.record_interval * static_cast<double>(trace_.size());
  }
}

bool Walker::advance(double duration, double u_residual) {
  if (d_.finished) throw std::logic_error("Walker::advance: the stride has ended; begin a new one");
  if (!std::isfinite(u_residual)) throw invalid_value("u_residual", u_residual, "must be finite");
  if (!(duration >= 0)) throw invalid_value("duration", duration, "must be >= 0");
  StanceRhs rhs{&model_, &d_.trajectory, u_residual};
  DormandPrince5<5>& stepper = d_.stepper;
  StrideDiagnostics& g = d_.result.diagnostics;
  double segment_residual = d_.residual;  // the residual the current segment was integrated with
  if (u_residual != d_.residual) {
    stepper.reset(rhs, stepper.t(), stepper.y(), stepper.h_next());  // f changed: FSAL is void
    ++g.rhs_evaluations;
    d_.residual = u_residual;
    if (d_.sampled_start) {
      // u, Fx and Fz jump with the residual: extremes are located only within smooth stretches,
      // so the trackers start again from the value just after the jump.
      d_.fz = d_.u = d_.ratio = Extremum{};
      Event unused;
      sample(stepper.t(), rhs.last, &unused);
    }
  }
  const double r = model_.r();
  const bool wheel = model_.parameters().gait == Gait::kWheel;
  if (!d_.sampled_start) {
    Event unused;
    sample(0.0, evaluate_at(0.0, state()), &unused);
    record_until(0.0);
    d_.sampled_start = true;
  }
  const double t_stop = stepper.t() + duration;
  const double T_set = d_.trajectory.T_set();
  Geometry g_prev = geometry(r, state());  // at the start of each step
  while (stepper.t() < t_stop) {
    double t_end = std::min(t_stop, options_.t_max);
    if (stepper.t() < T_set) t_end = std::min(t_end, T_set);  // y_d is only C2 at T_set
    if (t_end - stepper.t() <= 1e-13 * std::max(1.0, std::abs(t_end))) {
      // A boundary within round-off (ticks summing to 1e-16 short of T_set): already there.
      stepper.snap_time(t_end);
      if (stepper.t() >= options_.t_max) {
        Event e;
        e.offer(Event::kTimeout, stepper.t(), false);
        finish(e);
        return true;
      }
      continue;
    }
    if (g.steps >= options_.max_steps) {
      Event e;
      e.offer(Event::kStepLimit, stepper.t(), false);
      finish(e);
      return true;
    }
    if (g.steps > 0) {  // the segment about to be replaced stays readable for the extremes
      d_.prev_segment = stepper.segment();
      d_.prev_residual = segment_residual;
      d_.have_prev = true;
    }
    segment_residual = u_residual;
    const long evals0 = stepper.evaluations();
    const bool ok = stepper.step(rhs, t_end);
    g.rhs_evaluations += stepper.evaluations() - evals0;
    if (!ok) {
      Event e;
      e.offer(Event::kNumerical, stepper.t(), false);
      finish(e);
      return true;
    }
    ++g.steps;
    const DenseSegment<5>& seg = stepper.segment();
    const double t0 = seg.t0, t1 = stepper.t();
    const State s1 = stepper.y().head<4>();
    auto guard_at = [&](auto&& guard) {
      return [&, guard](double t) { return guard(State(seg(t).head<4>())); };
    };
    Event event;
    // Swing-tip contact (Eqs. 6-8 apply there).
    const auto z_s = [r](const State& s) { return swing_height(r, s); };
    const Geometry g0 = g_prev, g1 = geometry(r, s1);
    g_prev = g1;
    const double z0 = g0.z_s, z1 = g1.z_s;
    bool arm_now = false;
    if (wheel) {
      if (d_.armed && z1 <= 0) {
        event.offer(Event::kContact, locate(guard_at(z_s), t0, t1, z0, z1), true);
      } else if (!d_.armed && z1 < -kArmHeight) {
        event.offer(Event::kTakeOffFailed, t0, false);  // the rear tip never left the ground
      }
      arm_now = z1 > kArmHeight;
    } else {
      // Normal gait: contacts while the swing leg is behind are ignored (foot scuffing at mid
      // stance, the classic compass-gait assumption); armed once the legs have passed.
      const bool apart = output(s1) > 0;  // y = θ1 - θ2 > 0: the swing leg is in front
      if (d_.armed && apart && (z0 > 0) != (z1 > 0)) {
        event.offer(Event::kContact, locate(guard_at(z_s), t0, t1, z0, z1), true);
      }
      if (!apart) d_.armed = false;
      arm_now = apart && g1.x_s > 0;
    }
    // Fall: the hip reaches the ground.
    if (g1.cos_1 <= 0) {
      event.offer(Event::kFall, locate(guard_at(hip_height), t0, t1, g0.cos_1, g1.cos_1), true);
    }
    // Lift-off and slip, on the ground reaction at the step end (the cached f(t1, y1)).
    const ClosedLoopEval& e1 = rhs.last;
    auto lambda_at = [&](double t) { return evaluate_at(t, seg(t).head<4>()).lambda; };
    if (options_.lift_off == LiftOffPolicy::kFail && e1.lambda[1] <= 0) {
      auto fz = [&](double t) { return lambda_at(t)[1]; };
      event.offer(Event::kLiftOff, locate(fz, t0, t1, fz(t0), e1.lambda[1]), false);
    }
    const double mu = options_.mu;
    if (mu > 0 && mu * e1.lambda[1] - std::abs(e1.lambda[0]) < 0) {
      auto slack = [&](double t) {
        const Vec2 l = lambda_at(t);
        return mu * l[1] - std::abs(l[0]);
      };
      event.offer(Event::kSlip, locate(slack, t0, t1, slack(t0), slack(t1)), false);
    }
    if (t1 >= options_.t_max) event.offer(Event::kTimeout, t1, false);
    if (event.kind == Event::kNone) {
      if (sample(t1, e1, &event)) {
        finish(event);  // Fz dipped below zero between samples
        return true;
      }
      record_until(t1);
      if (arm_now) d_.armed = true;
      continue;
    }
    finish(event);
    return true;
  }
  return false;
}

// Ends the stride at `event`: the accurate state there, the last diagnostics sample, the impact.
void Walker::finish(const Event& event) {
  StanceRhs rhs{&model_, &d_.trajectory, d_.residual};
  DormandPrince5<5>& stepper = d_.stepper;
  StrideDiagnostics& g = d_.result.diagnostics;
  const double r = model_.r();
  d_.finished = true;
  if (event.kind == Event::kNumerical || event.kind == Event::kStepLimit) {
    d_.result.outcome =
        event.kind == Event::kNumerical ? Outcome::kNumericalError : Outcome::kStepLimit;
    d_.result.end = stepper.y().head<4>();
    g.period = stepper.t();
    return;
  }
  const DenseSegment<5>& seg = stepper.segment();
  const long evals0 = stepper.evaluations();
  double t = event.t;
  Vec5 x;
  if (t >= seg.t1()) {
    x = stepper.y();
    t = stepper.t();
  } else if (t >= seg.t0) {
    // Re-step from the segment start: 5th-order accurate, unlike the 4th-order dense output.
    const Vec5 x0 = seg.rcont[0];
    const Vec5 f0 = (seg.rcont[1] + seg.rcont[2]) / seg.h;
    auto step_to = [&](double tq) { return stepper.step_from(rhs, x0, f0, seg.t0, tq - seg.t0); };
    x = step_to(t);
    if (event.state_guard) {
      // Newton on the guard along the flow.
      for (int i = 0; i < 3; ++i) {
        const State s = x.head<4>();
        const Vec4 ds = ClosedLoop(model_, d_.trajectory, d_.residual)(t, s);
        double gv, dg;
        if (event.kind == Event::kContact) {
          gv = swing_height(r, s);
          dg = swing_height_rate(r, s, ds);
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
  } else {
    x = state_at(t);  // a lift-off located in the previous segment
  }
  g.rhs_evaluations += stepper.evaluations() - evals0;
  const State s = x.head<4>();
  d_.result.end = s;
  g.period = t;
  g.hip_work = x[4];
  const ClosedLoopEval e = evaluate_at(t, s);
  Event lift_off;
  if (sample(t, e, &lift_off)) {
    if (event.kind != Event::kLiftOff && lift_off.t < t) {
      finish(lift_off);  // Fz dipped below zero before this event, between the last samples
      return;
    }
    d_.fz = Extremum{};  // this is the lift-off: record its sample without the window
    sample(t, e, &lift_off);
  }
  record_until(t);
  if (!s.allFinite()) {
    d_.result.outcome = Outcome::kNumericalError;
    return;
  }
  switch (event.kind) {
    case Event::kContact: {
      if (model_.parameters().gait == Gait::kWheel && swing_ahead(r, s) <= 0) {
        d_.result.outcome = Outcome::kScuff;  // the swing tip met the ground behind
        return;
      }
      g.early_contact =
          model_.parameters().controller == ControllerKind::kBaseline && t < d_.trajectory.T_set();
      d_.result.impact = apply_impact(model_, s);
      g.step_length = d_.result.impact.step_length;
      d_.result.post = d_.result.impact.post;
      if (!d_.result.impact.rear_leg_takes_off) {
        d_.result.outcome = Outcome::kScuff;
      } else if (g.early_contact && options_.early_contact == EarlyContactPolicy::kFail) {
        d_.result.outcome = Outcome::kEarlyContact;
      } else {
        d_.result.outcome = Outcome::kImpact;
      }
      return;
    }
    case Event::kTakeOffFailed:
      d_.result.outcome = Outcome::kScuff;
      return;
    case Event::kFall:
      d_.result.outcome = Outcome::kFall;
      return;
    case Event::kLiftOff:
      d_.result.outcome = Outcome::kLiftOff;
      return;
    case Event::kSlip:
      d_.result.outcome = Outcome::kSlip;
      return;
    case Event::kTimeout:
      d_.result.outcome = Outcome::kTimeout;
      return;
    default:
      d_.result.outcome = Outcome::kNumericalError;
      return;
  }
}

StrideResult simulate_stride(const Model& model, const SimulationOptions& options,
                             const State& post) {
  Walker walker(model, options);
  walker.begin_stride(post);
  walker.advance(std::numeric_limits<double>::infinity());
  return walker.result();
}

}  // namespace wheelgait
