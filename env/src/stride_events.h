// Private to stride.cc and stride_events.cc: the guards of SPEC.md's outcomes, their location on
// a step's dense output, and the event record.
#pragma once

#include <boost/math/tools/toms748_solve.hpp>
#include <cmath>
#include <cstdint>
#include <limits>

#include "wheelgait/stride.h"
#include "wheelgait/trig.h"

namespace wheelgait {
namespace stride_detail {

constexpr double kPi = 3.14159265358979323846;
// The swing tip counts as off the ground above this height [m] (arms the impact guard).
constexpr double kArmHeight = 1e-9;

// The guards' geometry at one state (SPEC.md conventions), from one sin_cos2 of both angles.
using Geometry = Walker::Geometry;
inline Geometry geometry(double r, const State& s) {
  Geometry g;
  double c2;
  sin_cos2(s[0], s[1], &g.sin_1, &g.cos_1, &g.sin_2, &c2);
  g.z_s = r * (g.cos_1 - c2);
  g.x_s = r * (g.sin_1 - g.sin_2);
  return g;
}
inline double swing_height(double r, const State& s) { return geometry(r, s).z_s; }
inline double swing_ahead(double r, const State& s) { return geometry(r, s).x_s; }
inline double hip_height(const State& s) { return geometry(1.0, s).cos_1; }
inline double swing_height_rate(double r, const State& s, const Vec4& ds) {
  const Geometry g = geometry(r, s);
  return r * (-g.sin_1 * ds[0] + g.sin_2 * ds[1]);
}

// The stance state and hip work x = [θ1, θ2, θ̇1, θ̇2, W] moved by a short dt along the flow
// whose closed loop at x is e: x + dt ẋ, with dt²/2 θ̈ on the angles (finish()'s Newton step at a
// located event, where dt is far too short for the terms left out, dt²/2 of θ⃛ and Ẅ, to count).
inline Walker::Vec5 taylor_step(const Walker::Vec5& x, const ClosedLoopEval& e, double dt) {
  const Vec4& ds = e.ds;
  const double half_dt2 = 0.5 * dt * dt;
  Walker::Vec5 out;
  out[0] = x[0] + (dt * ds[0] + half_dt2 * ds[2]);
  out[1] = x[1] + (dt * ds[1] + half_dt2 * ds[3]);
  out[2] = x[2] + dt * ds[2];
  out[3] = x[3] + dt * ds[3];
  out[4] = x[4] + dt * (e.u * (ds[0] - ds[1]));  // Ẇ = u ẏ
  return out;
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

}  // namespace stride_detail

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

namespace stride_detail {

// Every guard over one accepted step [t0, t1] (SPEC.md, "Outcomes of a stride"): g0 and g1 are
// the geometry at its ends, e1 the closed loop at t1; `at(t)` gives the stance state on the
// step's dense output and `lambda_at(t)` the ground reaction there (both used only when a guard
// changes sign in the step). Updates the impact guard's arming in `*armed` through `*arm_now`.
template <class At, class LambdaAt>
Walker::Event detect(const Model& model, const SimulationOptions& o, double t0, double t1,
                     const Geometry& g0, const Geometry& g1, const State& s1,
                     const ClosedLoopEval& e1, bool* armed, bool* arm_now, const At& at,
                     const LambdaAt& lambda_at) {
  using Event = Walker::Event;
  const double r = model.r();
  auto guard_at = [&](auto&& guard) { return [&, guard](double t) { return guard(at(t)); }; };
  Event event;
  // Swing-tip contact (Eqs. 6-8 apply there).
  const auto z_s = [r](const State& s) { return swing_height(r, s); };
  const double z0 = g0.z_s, z1 = g1.z_s;
  *arm_now = false;
  if (model.parameters().gait == Gait::kWheel) {
    if (*armed && z1 <= 0) {
      event.offer(Event::kContact, locate(guard_at(z_s), t0, t1, z0, z1), true);
    } else if (!*armed && z1 < -kArmHeight) {
      event.offer(Event::kTakeOffFailed, t0, false);  // the rear tip never left the ground
    }
    *arm_now = z1 > kArmHeight;
  } else {
    // Normal gait: contacts while the swing leg is behind are ignored (foot scuffing at mid
    // stance, the classic compass-gait assumption); armed once the legs have passed.
    const bool apart = output(s1) > 0;  // y = θ1 - θ2 > 0: the swing leg is in front
    if (*armed && apart && (z0 > 0) != (z1 > 0)) {
      event.offer(Event::kContact, locate(guard_at(z_s), t0, t1, z0, z1), true);
    }
    if (!apart) *armed = false;
    *arm_now = apart && g1.x_s > 0;
  }
  // Fall: the hip reaches the ground.
  if (g1.cos_1 <= 0) {
    event.offer(Event::kFall, locate(guard_at(hip_height), t0, t1, g0.cos_1, g1.cos_1), true);
  }
  // Lift-off and slip, on the ground reaction at the step end (the cached f(t1, y1)).
  if (o.lift_off == LiftOffPolicy::kFail && e1.lambda[1] <= 0) {
    auto fz = [&](double t) { return lambda_at(t)[1]; };
    event.offer(Event::kLiftOff, locate(fz, t0, t1, fz(t0), e1.lambda[1]), false);
  }
  const double mu = o.mu;
  if (mu > 0 && mu * e1.lambda[1] - std::abs(e1.lambda[0]) < 0) {
    auto slack = [&](double t) {
      const Vec2 l = lambda_at(t);
      return mu * l[1] - std::abs(l[0]);
    };
    event.offer(Event::kSlip, locate(slack, t0, t1, slack(t0), slack(t1)), false);
  }
  if (t1 >= o.t_max) event.offer(Event::kTimeout, t1, false);
  return event;
}

}  // namespace stride_detail
}  // namespace wheelgait
