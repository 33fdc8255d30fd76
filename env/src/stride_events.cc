// The events and diagnostics of a stride: outcome names, the extremes of Fz, u and Fx/Fz located
// on the dense output, trace records, and the outcome at a located event (SPEC.md).
#include "stride_events.h"

#include <boost/math/tools/minima.hpp>

namespace wheelgait {

using stride_detail::swing_ahead;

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

ClosedLoopEval Walker::evaluate_on_dense(double t) { return evaluate_at(t, stance_at(t)); }

ClosedLoopEval Walker::evaluate_at(double t, const State& s) {
  ++d_.result.diagnostics.rhs_evaluations;
  const bool in_prev = t < last_step_t0();
  const double u_residual = in_prev ? d_.prev_residual : d_.residual;
  return ClosedLoop(model_, d_.trajectory, u_residual).evaluate(t, s);
}

// Feeds one sample of quantity `which` (0: Fz, 1: u, 2: Fx/Fz). When the middle of the last
// three samples is a strict local extremum, locates it: by Brent's method on the dense output
// for the Fz minima (lift-off depends on them) and, with SimulationOptions::refine_extremes,
// for every extremum; otherwise as the vertex of the parabola through the three samples.
Walker::Refined Walker::feed(Extremum* x, double t, double f, int which) {
  Refined out;
  if (x->n == 2) {
    const double fa = x->f[0], fb = x->f[1];
    const bool is_min = fb < fa && fb<f, is_max = fb> fa && fb > f;
    if (is_min || is_max) {
      const double sign = is_min ? 1.0 : -1.0;
      if (options_.refine_extremes || (which == 0 && is_min) || (which == 2 && options_.mu > 0)) {
        auto q = [&](double tq) {
          const ClosedLoopEval e = evaluate_on_dense(tq);
          const double v = which == 0 ? e.lambda[1] : which == 1 ? e.u : e.lambda[0] / e.lambda[1];
          return sign * v;
        };
        std::uintmax_t iterations = 60;
        const auto r = boost::math::tools::brent_find_minima(q, x->t[0], t, 40, iterations);
        out = {true, r.first, sign * r.second};
      } else {
        // The parabola through (t_a, f_a), (t_b, f_b), (t, f): its vertex lies in (t_a, t).
        const double ta = x->t[0], tb = x->t[1];
        const double d1 = (fb - fa) / (tb - ta), d2 = (f - fb) / (t - tb);
        const double c = (d2 - d1) / (t - ta);  // P(τ) = f_a + d1 (τ - t_a) + c (τ - t_a)(τ - t_b)
        const double tv = 0.5 * (ta + tb) - 0.5 * d1 / c;  // P'(t_v) = 0; c ≠ 0 at a strict one
        out = {true, tv, fb + (tv - tb) * (d1 + c * (tv - ta))};
      }
      // The located value can only improve on the sample.
      if (!(sign * out.f <= sign * fb)) out = {true, x->t[1], fb};
    }
  }
  push_sample(x, t, f);
  return out;
}

void Walker::push_sample(Extremum* x, double t, double f) {
  if (x->n == 2) {
    x->t[0] = x->t[1];
    x->f[0] = x->f[1];
    x->t[1] = t;
    x->f[1] = f;
  } else {
    x->t[x->n] = t;
    x->f[x->n] = f;
    ++x->n;
  }
}

// A window of Fz samples whose last, t_b, is an advance's end, falling into it: Fz may have dipped
// below zero inside (t_a, t_b) and risen again, which the samples show only once a later one
// comes, after the advance has reported the stride walking. Where Fz is near enough to zero
// (f_b below twice the last fall f_a - f_b, or below a quarter of the stride's largest Fz so far:
// the stride's Fz is smooth over a sample interval, and farther from zero no dip reaches it
// between two positive samples) and rises into t_b (one evaluation just before it), its minimum
// on [t_a, t_b] is located by Brent's method, as feed's; returns the lift-off's time if that
// minimum is ≤ 0, else +∞.
double Walker::hidden_lift_off(const Extremum& w) {
  constexpr double kNone = std::numeric_limits<double>::infinity();
  if (options_.lift_off != LiftOffPolicy::kFail || w.n != 2) return kNone;
  const double ta = w.t[0], tb = w.t[1], fa = w.f[0], fb = w.f[1];
  const double near = std::max(2 * (fa - fb), 0.25 * d_.result.diagnostics.fz_max);
  if (!(fb < fa && fa > 0 && fb > 0 && fb < near && tb > ta)) return kNone;
  auto fz = [&](double tq) { return evaluate_on_dense(tq).lambda[1]; };
  if (!(fz(tb - 1e-4 * (tb - ta)) < fb)) return kNone;
  std::uintmax_t iterations = 60;
  const auto r = boost::math::tools::brent_find_minima(fz, ta, tb, 40, iterations);
  if (!(r.second <= 0)) return kNone;
  return stride_detail::locate(fz, ta, r.first, fa, r.second);
}

// Whether a located extremum `rr` of Fx/Fz, fed to the tracker `before`, slips: |Fx/Fz| > μ (μ
// configured) there, and not at the window's start (detect() would have seen it).
bool Walker::slips(const Extremum& before, const Refined& rr) const {
  const double mu = options_.mu;
  return mu > 0 && rr.found && std::abs(rr.f) > mu && std::abs(before.f[0]) < mu;
}

// Folds the sample at (t, e) into the diagnostics. Returns true and sets `lift_off` if a refined
// minimum of Fz is ≤ 0 under LiftOffPolicy::kFail, or a refined extremum of Fx/Fz slips (μ > 0):
// the event there.
bool Walker::sample(double t, const ClosedLoopEval& e, Event* lift_off) {
  StrideDiagnostics& g = d_.result.diagnostics;
  const double Fx = e.lambda[0], Fz = e.lambda[1];
  const Extremum fz_before = d_.fz;
  const Refined rf = feed(&d_.fz, t, Fz, 0);
  if (options_.lift_off == LiftOffPolicy::kFail && rf.found && rf.f <= 0 && fz_before.f[0] > 0) {
    // Fz dips to zero between samples: the root lies in [t_a, t_min], t_a the window's start.
    auto fz = [&](double tq) { return evaluate_on_dense(tq).lambda[1]; };
    const double ta = fz_before.t[0];
    lift_off->offer(Event::kLiftOff, stride_detail::locate(fz, ta, rf.t, fz(ta), rf.f), false);
    d_.fz = fz_before;
    return true;
  }
  const Extremum ratio_before = d_.ratio;
  const Refined rr = feed(&d_.ratio, t, Fx / Fz, 2);
  if (slips(ratio_before, rr)) {
    // |Fx/Fz| peaks above μ between samples: the root lies in [t_a, t_peak]. The stride ends
    // before t: this sample is not its own.
    auto slack = [&](double tq) {
      const Vec2 l = evaluate_on_dense(tq).lambda;
      return options_.mu * l[1] - std::abs(l[0]);
    };
    const double ta = ratio_before.t[0];
    lift_off->offer(Event::kSlip, stride_detail::locate(slack, ta, rr.t, slack(ta), slack(rr.t)),
                    false);
    d_.fz = fz_before;
    d_.ratio = ratio_before;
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
  if (rr.found) g.fx_fz_max = std::max(g.fx_fz_max, std::abs(rr.f));
  return false;
}

void Walker::record_until(double t_end) {
  if (options_.record_interval <= 0) return;
  while (d_.next_record <= t_end) {
    const double t = d_.next_record;
    const State s = t == phase_time() ? state() : stance_at(t);
    const ClosedLoopEval e = evaluate_at(t, s);
    trace_.push_back(
        {t, coordinates(s, d_.stance_x), velocities(s), e.u, e.lambda[0], e.lambda[1]});
    d_.next_record = options_.record_interval * static_cast<double>(trace_.size());
  }
}

// The stride's end at `event`, given the state x there at time t: the last diagnostics sample
// and the outcome (the impact map for a contact). Returns false, with `earlier` set, when Fz
// dipped below zero between the last samples before the event: the stride ends there instead.
bool Walker::conclude(const Event& event, double t, const Vec5& x, Event* earlier) {
  StrideDiagnostics& g = d_.result.diagnostics;
  const double r = model_.r();
  const State s = x.head<4>();
  d_.result.end = s;
  g.period = t;
  g.hip_work = x[4];
  const ClosedLoopEval e = evaluate_at(t, s);
  Event lift_off;
  if (sample(t, e, &lift_off)) {
    if (event.kind != Event::kLiftOff && lift_off.t < t) {
      *earlier = lift_off;  // Fz dipped below zero before this event, between the last samples
      return false;
    }
    d_.fz = Extremum{};  // this is the lift-off: record its sample without the window
    sample(t, e, &lift_off);
  }
  record_until(t);
  if (!s.allFinite()) {
    d_.result.outcome = Outcome::kNumericalError;
    return true;
  }
  switch (event.kind) {
    case Event::kContact: {
      if (model_.parameters().gait == Gait::kWheel && swing_ahead(r, s) <= 0) {
        d_.result.outcome = Outcome::kScuff;  // the swing tip met the ground behind
        return true;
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
      return true;
    }
    case Event::kTakeOffFailed:
      d_.result.outcome = Outcome::kScuff;
      return true;
    case Event::kFall:
      d_.result.outcome = Outcome::kFall;
      return true;
    case Event::kLiftOff:
      d_.result.outcome = Outcome::kLiftOff;
      return true;
    case Event::kSlip:
      d_.result.outcome = Outcome::kSlip;
      return true;
    case Event::kTimeout:
      d_.result.outcome = Outcome::kTimeout;
      return true;
    default:
      d_.result.outcome = Outcome::kNumericalError;
      return true;
  }
}

}  // namespace wheelgait
