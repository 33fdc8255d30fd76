// Tests of one stride (stride.cc, stride_events.cc): SPEC.md test vectors 2, 3, 5 and 6 on every
// integration path (the full model on DOPRI5 and on DOP853, the zero dynamics), every outcome,
// the located impact time against an independent integration, and the switch from the zero
// dynamics to the full model when a residual torque is applied.
#include "wheelgait/stride.h"

#include <gtest/gtest.h>

#include <boost/numeric/odeint.hpp>
#include <cmath>
#include <functional>
#include <random>

#include "../../env/src/stride_events.h"  // stride_detail::taylor_step
#include "wheelgait/environment.h"        // default_env_simulation_options

namespace wheelgait {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

Parameters table_ii(double T_set = 1.12842) {
  Parameters p;  // Table I with Table II's φ = 0.05, α = 0.5
  p.T_set = T_set;
  return p;
}

// Post-impact state of the paper's Eq. (20) start.
State eq20_post(const Parameters& p, double dtheta_minus) {
  return apply_impact(Model(p), paper_initial_state(p, dtheta_minus)).post;
}

StrideResult first_stride(const Parameters& p, const SimulationOptions& o = {}) {
  return simulate_stride(Model(p), o, eq20_post(p, 1.5));
}

// One integration path: the options every SPEC vector runs with.
struct PathCase {
  const char* name;
  IntegrationPath path;
  StepperKind stepper;
};
class StridePaths : public ::testing::TestWithParam<PathCase> {
 protected:
  SimulationOptions options() const {
    SimulationOptions o;
    o.path = GetParam().path;
    o.stepper = GetParam().stepper;
    return o;
  }
};
INSTANTIATE_TEST_SUITE_P(
    EveryPath, StridePaths,
    ::testing::Values(PathCase{"dopri5", IntegrationPath::kFull, StepperKind::kDopri5},
                      PathCase{"dop853", IntegrationPath::kFull, StepperKind::kDop853},
                      PathCase{"taylor", IntegrationPath::kFull, StepperKind::kTaylor},
                      PathCase{"zero_dynamics", IntegrationPath::kZeroDynamics,
                               StepperKind::kDop853}),
    [](const auto& p) { return std::string(p.param.name); });

// Bisection on a predicate that is false below and true above the threshold.
double threshold(double lo, double hi, double tol, const std::function<bool(double)>& above) {
  EXPECT_FALSE(above(lo));
  EXPECT_TRUE(above(hi));
  while (hi - lo > tol) {
    const double mid = 0.5 * (lo + hi);
    (above(mid) ? hi : lo) = mid;
  }
  return 0.5 * (lo + hi);
}

TEST_P(StridePaths, Vector2FixedPointOfTableII) {
  // The T_set that returns θ̇⁻ = 1.5 to itself, by the secant method on the pre-impact rate;
  // SPEC.md's extremes are located ones.
  SimulationOptions o = options();
  o.refine_extremes = true;
  auto residual = [&](double T_set) { return first_stride(table_ii(T_set), o).end[2] - 1.5; };
  double T0 = 1.128, T1 = 1.1285, f0 = residual(T0), f1 = residual(T1);
  for (int i = 0; i < 20 && std::abs(T1 - T0) > 1e-13; ++i) {
    const double T2 = T1 - f1 * (T1 - T0) / (f1 - f0);
    T0 = T1;
    f0 = f1;
    T1 = T2;
    f1 = residual(T1);
  }
  EXPECT_NEAR(T1, 1.1284205476, 1e-8);
  const StrideResult r = first_stride(table_ii(T1), o);
  ASSERT_EQ(r.outcome, Outcome::kImpact);
  EXPECT_FALSE(r.diagnostics.early_contact);
  EXPECT_NEAR(r.post[2], 1.175851750, 1e-8);  // the post-impact state returns to itself
  EXPECT_NEAR(r.post[3], 0.563813983, 1e-8);
  EXPECT_NEAR(r.end[2], r.end[3], 1e-9);  // hip locked at impact: θ̇1⁻ = θ̇2⁻
  const StrideDiagnostics& g = r.diagnostics;
  EXPECT_NEAR(g.period, 1.228447, 1e-6);
  EXPECT_NEAR(g.fz_min, 1.7061, 1e-4);
  EXPECT_NEAR(g.fz_max, 27.719, 1e-3);
  EXPECT_NEAR(g.u_max, 5.2454, 1e-4);
  EXPECT_NEAR(g.fx_fz_max, 0.31105, 1e-5);
  EXPECT_NEAR(g.step_length, 2 * std::sin(0.25), 1e-12);
}

TEST_P(StridePaths, Vector3RolloutFailsInStride10) {
  for (LiftOffPolicy policy : {LiftOffPolicy::kFail, LiftOffPolicy::kIgnore}) {
    SimulationOptions o = options();
    o.lift_off = policy;
    const Model model(table_ii());
    Walker walker(model, o);
    State post = eq20_post(model.parameters(), 1.5);
    double previous_deviation = 0;
    int stride = 1;
    for (;; ++stride) {
      walker.begin_stride(post);
      walker.advance(kInf);
      if (!walker.result().walking()) break;
      post = walker.result().post;
      const double deviation = std::abs(post[2] - 1.175851750);
      if (stride >= 4 && stride <= 7) {
        EXPECT_NEAR(deviation / previous_deviation, 3.84, 0.15) << "stride " << stride;
      }
      previous_deviation = deviation;
      ASSERT_LT(stride, 20);
    }
    EXPECT_EQ(stride, 10);
    const StrideResult& r = walker.result();
    if (policy == LiftOffPolicy::kFail) {
      EXPECT_EQ(r.outcome, Outcome::kLiftOff);
      EXPECT_NEAR(r.diagnostics.period, 2.122, 1e-3);
      EXPECT_NEAR(r.diagnostics.fz_min, 0, 1e-6);
    } else {
      EXPECT_EQ(r.outcome, Outcome::kFall);  // it fell back: the hip reached the ground
      EXPECT_NEAR(r.diagnostics.period, 2.260, 1e-3);
      EXPECT_LT(r.end[0], 0);
      EXPECT_NEAR(std::cos(r.end[0]), 0, 1e-9);
      EXPECT_LT(r.diagnostics.fz_min, 0);
    }
  }
}

TEST_P(StridePaths, Vector5LiftOffAndEarlyContactThresholds) {
  const SimulationOptions o = options();
  auto outcome = [&](double T_set) { return first_stride(table_ii(T_set), o); };
  const double lift_off =
      threshold(1.0, 1.1, 1e-5, [&](double T) { return outcome(T).outcome != Outcome::kLiftOff; });
  EXPECT_NEAR(lift_off, 1.0766, 1e-3);
  for (double T : {1.0, 1.04, 1.07}) {
    const StrideResult r = outcome(T);
    ASSERT_EQ(r.outcome, Outcome::kLiftOff) << T;
    EXPECT_GT(r.diagnostics.period, 0.39) << T;
    EXPECT_LT(r.diagnostics.period, 0.54) << T;
  }
  const double early =
      threshold(1.1, 1.25, 1e-5, [&](double T) { return outcome(T).diagnostics.early_contact; });
  EXPECT_NEAR(early, 1.17028, 1e-3);
  EXPECT_EQ(outcome(1.15).outcome, Outcome::kImpact);
  EXPECT_EQ(outcome(1.2).outcome, Outcome::kImpact);  // flagged early contact, still an impact
  SimulationOptions fail_early = o;
  fail_early.early_contact = EarlyContactPolicy::kFail;
  EXPECT_EQ(first_stride(table_ii(1.2), fail_early).outcome, Outcome::kEarlyContact);

  // With the lift-off check off (the tip held as a pin): fall below, complete above.
  SimulationOptions pin = o;
  pin.lift_off = LiftOffPolicy::kIgnore;
  const double fall = threshold(0.95, 1.05, 1e-5, [&](double T) {
    return first_stride(table_ii(T), pin).outcome != Outcome::kFall;
  });
  EXPECT_NEAR(fall, 0.98932, 1e-3);
  const StrideResult pinned = first_stride(table_ii(1.03), pin);
  EXPECT_EQ(pinned.outcome, Outcome::kImpact);
  EXPECT_LT(pinned.diagnostics.fz_min, 0);  // reported, not failed
}

TEST_P(StridePaths, Vector6PeriodTwoGaitOfFig7) {
  Parameters p;
  p.alpha = 0.55;
  p.T_set = 1.08752;
  const Model model(p);
  Walker walker(model, options());
  State post = eq20_post(p, 1.76674);
  std::vector<StrideResult> strides;
  for (int k = 0; k < 120; ++k) {
    walker.begin_stride(post);
    walker.advance(kInf);
    ASSERT_TRUE(walker.result().walking()) << "stride " << k + 1;
    EXPECT_TRUE(walker.result().diagnostics.early_contact) << "stride " << k + 1;
    strides.push_back(walker.result());
    post = walker.result().post;
  }
  const State A(-0.2936758, 0.2936758, 1.3877550, 0.2264599);
  const State B(-0.2813238, 0.2813238, 1.3753721, 0.3850894);
  const StrideResult& last = strides.back();
  const StrideResult& before = strides[strides.size() - 2];
  const bool last_is_A = (last.post - A).norm() < (last.post - B).norm();
  const State& a = last_is_A ? last.post : before.post;
  const State& b = last_is_A ? before.post : last.post;
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(a[i], A[i], 1e-6) << i;
    EXPECT_NEAR(b[i], B[i], 1e-6) << i;
  }
  // Stride times: the stride that ends in A starts from B.
  const double to_A = last_is_A ? last.diagnostics.period : before.diagnostics.period;
  const double to_B = last_is_A ? before.diagnostics.period : last.diagnostics.period;
  EXPECT_NEAR(to_A + to_B, 1.019306 + 0.987836, 2e-6);
  EXPECT_NEAR(std::max(to_A, to_B), 1.019306, 1e-6);
  EXPECT_NEAR(std::min(to_A, to_B), 0.987836, 1e-6);
  // Settled: period 2, not period 1.
  EXPECT_LT((strides[strides.size() - 3].post - last.post).norm(), 1e-8);
  EXPECT_GT((before.post - last.post).norm(), 0.1);
}

TEST(Stride, EachOutcomeFromAConstructedCase) {
  // impact
  EXPECT_EQ(first_stride(table_ii()).outcome, Outcome::kImpact);
  // early contact under the fail policy (and flagged under the default)
  SimulationOptions o;
  o.early_contact = EarlyContactPolicy::kFail;
  const StrideResult early = first_stride(table_ii(1.3), o);
  EXPECT_EQ(early.outcome, Outcome::kEarlyContact);
  EXPECT_TRUE(early.diagnostics.early_contact);
  EXPECT_LT(early.diagnostics.period, 1.3);
  // lift-off: a fast hip stroke pulls the stance tip off the ground
  const StrideResult lift = first_stride(table_ii(1.0));
  EXPECT_EQ(lift.outcome, Outcome::kLiftOff);
  EXPECT_NEAR(lift.diagnostics.fz_min, 0, 1e-6);
  // fall: the same stroke with the tip pinned cannot pass the potential barrier
  o = SimulationOptions{};
  o.lift_off = LiftOffPolicy::kIgnore;
  const StrideResult fall = first_stride(table_ii(0.9), o);
  EXPECT_EQ(fall.outcome, Outcome::kFall);
  EXPECT_NEAR(std::cos(fall.end[0]), 0, 1e-9);
  // scuff: the rear leg is driven into the ground right after the impact
  const Model model(table_ii());
  const StrideResult into_ground =
      simulate_stride(model, SimulationOptions{}, State(-0.25, 0.25, 1.0, -3.0));
  EXPECT_EQ(into_ground.outcome, Outcome::kScuff);
  // scuff: a passive swing leg lifts a little and falls back behind the stance tip
  Parameters passive = table_ii();
  passive.controller = ControllerKind::kNone;
  const Model passive_model(passive);
  const StrideResult behind =
      simulate_stride(passive_model, SimulationOptions{}, State(-0.25, 0.25, 1.0, -0.5));
  EXPECT_EQ(behind.outcome, Outcome::kScuff);
  EXPECT_LT(std::sin(behind.end[0]) - std::sin(behind.end[1]), 0);  // the tip is behind
  EXPECT_NEAR(std::cos(behind.end[0]) - std::cos(behind.end[1]), 0, 1e-9);
  // timeout
  o = SimulationOptions{};
  o.t_max = 0.5;
  const StrideResult timeout = first_stride(table_ii(), o);
  EXPECT_EQ(timeout.outcome, Outcome::kTimeout);
  EXPECT_DOUBLE_EQ(timeout.diagnostics.period, 0.5);
  // slip: |Fx/Fz| reaches 0.311 in the Table II stride
  o = SimulationOptions{};
  o.mu = 0.308;
  const StrideResult slip = first_stride(table_ii(), o);
  EXPECT_EQ(slip.outcome, Outcome::kSlip);
  EXPECT_NEAR(slip.diagnostics.fx_fz_max, 0.308, 1e-6);
  EXPECT_GT(slip.diagnostics.period, 0.005);
  EXPECT_LT(slip.diagnostics.period, 0.04);
  o.mu = 0.32;
  EXPECT_EQ(first_stride(table_ii(), o).outcome, Outcome::kImpact);
}

TEST(Stride, StepCapEndsTheStrideWithStepLimit) {
  SimulationOptions o;
  o.max_steps = 10;
  const StrideResult capped = first_stride(table_ii(), o);
  EXPECT_EQ(capped.outcome, Outcome::kStepLimit);
  EXPECT_EQ(to_string(capped.outcome), "step_limit");
  EXPECT_EQ(capped.diagnostics.steps, 10);
  EXPECT_GT(capped.diagnostics.period, 0);
  EXPECT_LT(capped.diagnostics.period, 1.0);
  EXPECT_FALSE(capped.walking());
  // Tick by tick the cap counts the steps of the whole stride, not of one call.
  Walker walker(Model(table_ii()), o);
  walker.begin_stride(eq20_post(table_ii(), 1.5));
  int calls = 0;
  while (!walker.advance(0.01)) ++calls;
  EXPECT_EQ(walker.result().outcome, Outcome::kStepLimit);
  EXPECT_EQ(walker.result().diagnostics.steps, 10);
  // The default is far above what legitimate strides take at the tightest tolerance: the
  // Table II stride, and a 10 s time-out of the passive walker balanced on a level slope.
  o = SimulationOptions{};
  o.rtol = o.atol = 1e-14;
  const StrideResult tight = first_stride(table_ii(), o);
  EXPECT_EQ(tight.outcome, Outcome::kImpact);
  EXPECT_LT(10 * tight.diagnostics.steps, o.max_steps);
  Parameters passive = table_ii();
  passive.controller = ControllerKind::kNone;
  passive.phi = 0;
  const StrideResult standing = simulate_stride(Model(passive), o, State(0.0, 0.0, 0.0, 0.0));
  EXPECT_EQ(standing.outcome, Outcome::kTimeout) << to_string(standing.outcome);
  EXPECT_LT(100 * standing.diagnostics.steps, o.max_steps);
  o.max_steps = 0;
  EXPECT_THROW(Walker(Model(table_ii()), o), std::invalid_argument);
}

TEST(Stride, ImpactTimeAgreesWithIndependentBisection) {
  const Parameters p = table_ii();
  const Model model(p);
  SimulationOptions o;
  o.rtol = o.atol = 1e-12;
  const State post = eq20_post(p, 1.5);
  const StrideResult r = simulate_stride(model, o, post);
  ASSERT_EQ(r.outcome, Outcome::kImpact);
  // Boost.Odeint's controlled DOPRI5 to a given time (in two legs, across T_set), then the
  // swing-tip height there; bisection on its sign.
  const DesiredTrajectory traj =
      DesiredTrajectory::plan(output(post), output_rate(post), p.y_set(), p.T_set);
  const ClosedLoop loop(model, traj, 0.0);
  using Vector = std::array<double, 4>;
  auto rhs = [&](const Vector& x, Vector& dx, double t) {
    const Vec4 d = loop(t, State(x[0], x[1], x[2], x[3]));
    for (int i = 0; i < 4; ++i) dx[i] = d[i];
  };
  auto height_at = [&](double t) {
    namespace ode = boost::numeric::odeint;
    Vector x{post[0], post[1], post[2], post[3]};
    auto stepper = ode::make_controlled(1e-13, 1e-13, ode::runge_kutta_dopri5<Vector>());
    ode::integrate_adaptive(stepper, rhs, x, 0.0, p.T_set, 1e-4);
    ode::integrate_adaptive(stepper, rhs, x, p.T_set, t, 1e-4);
    return std::cos(x[0]) - std::cos(x[1]);
  };
  double lo = r.diagnostics.period - 1e-3, hi = r.diagnostics.period + 1e-3;
  ASSERT_GT(height_at(lo), 0);
  ASSERT_LT(height_at(hi), 0);
  while (hi - lo > 1e-13) {
    const double mid = 0.5 * (lo + hi);
    (height_at(mid) > 0 ? lo : hi) = mid;
  }
  EXPECT_NEAR(r.diagnostics.period, 0.5 * (lo + hi), 1e-10);
}

// The state at a located impact lies on the guard: finish()'s Newton step along the flow (a
// re-step, or Taylor's first terms for a correction of at most 1e-9 s) leaves the swing tip's
// height within 1e-14 m of zero, where the dense output's location alone is off by about 1e-10.
TEST_P(StridePaths, TheImpactStateLiesOnTheGuard) {
  const Parameters p = table_ii();
  const Model model(p);
  const State post = eq20_post(p, 1.5);
  for (double tol : {1e-6, 1e-8, 1e-10, 1e-12}) {
    SimulationOptions o = options();
    o.rtol = o.atol = tol;
    const StrideResult r = simulate_stride(model, o, post);
    ASSERT_EQ(r.outcome, Outcome::kImpact) << tol;
    const double height = model.r() * (std::cos(r.end[0]) - std::cos(r.end[1]));
    EXPECT_LT(std::abs(height), 1e-14) << tol;
  }
}

TEST_P(StridePaths, TickByTickEqualsOneGo) {
  // Advancing in control ticks gives the same stride as one call, to the tolerance.
  const Parameters p = table_ii();
  const Model model(p);
  const State post = eq20_post(p, 1.5);
  const StrideResult whole = simulate_stride(model, options(), post);
  Walker walker(model, options());
  walker.begin_stride(post);
  int ticks = 0;
  while (!walker.advance(0.01)) ++ticks;
  EXPECT_EQ(ticks, static_cast<int>(whole.diagnostics.period / 0.01));
  EXPECT_EQ(walker.result().outcome, Outcome::kImpact);
  EXPECT_LT((walker.result().post - whole.post).norm(), 1e-8);
  EXPECT_NEAR(walker.result().diagnostics.period, whole.diagnostics.period, 1e-9);
}

TEST(Stride, ResidualTorqueChangesTheStride) {
  const Parameters p = table_ii();
  const Model model(p);
  const State post = eq20_post(p, 1.5);
  Walker walker(model, SimulationOptions{});
  walker.begin_stride(post);
  walker.advance(0.1, 0.0);
  const ClosedLoopEval base = walker.evaluate(0.0), pushed = walker.evaluate(0.5);
  EXPECT_NEAR(pushed.u - base.u, 0.5, 1e-12);  // u = u_baseline + u_residual
  walker.advance(kInf, 0.5);
  ASSERT_TRUE(walker.finished());
  const StrideResult whole = simulate_stride(model, SimulationOptions{}, post);
  EXPECT_GT(std::abs(walker.result().end[2] - whole.end[2]), 1e-4);
}

TEST_P(StridePaths, HipWorkIsTheIntegralOfPower) {
  // ∫ u ẏ dt against the trapezoid rule on a fine trace.
  const Parameters p = table_ii();
  SimulationOptions o = options();
  o.record_interval = 1e-4;
  Walker walker(Model(p), o);
  walker.begin_stride(eq20_post(p, 1.5));
  walker.advance(kInf);
  const auto& trace = walker.trace();
  ASSERT_GT(trace.size(), 10000u);
  double work = 0;
  for (size_t i = 1; i < trace.size(); ++i) {
    const double P0 = trace[i - 1].u * (trace[i - 1].dq[2] - trace[i - 1].dq[3]);
    const double P1 = trace[i].u * (trace[i].dq[2] - trace[i].dq[3]);
    work += 0.5 * (P0 + P1) * (trace[i].t - trace[i - 1].t);
  }
  EXPECT_NEAR(walker.result().diagnostics.hip_work, work, 1e-5);
  EXPECT_NEAR(trace.front().t, 0, 0);
  EXPECT_NEAR(trace[1].t, 1e-4, 1e-15);
}

TEST(Stride, NormalGaitWalksThePassiveCompassGait) {
  // The classic compass gait: passive, normal gait, impact when the swing tip reaches the
  // ground ahead; the legs exchange without the 2π reset.
  Parameters p;
  p.gait = Gait::kNormal;
  p.controller = ControllerKind::kNone;
  p.phi = 0.05;
  const Model model(p);
  const StrideResult r = simulate_stride(model, SimulationOptions{}, State(-0.2, 0.2, 1.0, -1.0));
  ASSERT_EQ(r.outcome, Outcome::kImpact) << to_string(r.outcome);
  EXPECT_NEAR(r.end[0], -r.end[1], 1e-9);     // swing tip on the ground: θ2 = -θ1
  EXPECT_GT(r.end[0], 0);                     // the stance leg leans forward at heel strike
  EXPECT_NEAR(r.post[0], r.end[1], 0);        // no 2π reset
  EXPECT_FALSE(r.diagnostics.early_contact);  // no T_set without the controller
}

TEST(Stride, TicksThatSumToTSetWithinRoundOffDoNotFail) {
  // 110 ticks of 0.01 s sum to 1.0999999999999994, 6e-16 short of T_set = 1.1: the walker must
  // treat the boundary as reached rather than attempt a step below round-off.
  const Parameters p = table_ii(1.1);
  const Model model(p);
  Walker walker(model, SimulationOptions{});
  walker.begin_stride(eq20_post(p, 1.5));
  int ticks = 0;
  while (!walker.advance(0.01) && ticks < 1000) ++ticks;
  EXPECT_EQ(walker.result().outcome, Outcome::kImpact) << to_string(walker.result().outcome);
  const StrideResult whole = simulate_stride(model, SimulationOptions{}, eq20_post(p, 1.5));
  EXPECT_LT((walker.result().post - whole.post).norm(), 1e-8);
  // A time-out that falls on a tick boundary is a time-out.
  SimulationOptions o;
  o.t_max = 0.3;
  Walker short_walker(model, o);
  short_walker.begin_stride(eq20_post(p, 1.5));
  while (!short_walker.advance(0.1)) {
  }
  EXPECT_EQ(short_walker.result().outcome, Outcome::kTimeout);
}

TEST(Stride, ForgedSnapshotsAreRejectedAndChangeNothing) {
  const Model model(table_ii());
  Walker walker(model, SimulationOptions{});
  walker.begin_stride(eq20_post(table_ii(), 1.5));
  walker.advance(0.37);
  const Walker::Data good = walker.data();
  Walker::Data bad = good;
  bad.fz.n = 100000000;  // would index past the tracker
  EXPECT_THROW(walker.set_data(bad), std::invalid_argument);
  bad = good;
  bad.steppers.full = Dop853<5>(1e-3, 1e-3, 0.5);  // other tolerances
  EXPECT_THROW(walker.set_data(bad), std::invalid_argument);
  bad = good;
  bad.stance_x = NAN;
  EXPECT_THROW(walker.set_data(bad), std::invalid_argument);
  bad = good;
  ASSERT_EQ(good.steppers.ahead, 1);                  // 0.37 s is inside a step taken ahead
  bad.steppers.t_ahead = good.steppers.zero.t() + 1;  // not inside it
  EXPECT_THROW(walker.set_data(bad), std::invalid_argument);
  EXPECT_EQ(walker.phase_time(), 0.37);
  EXPECT_NO_THROW(walker.set_data(good));
  EXPECT_TRUE(walker.advance(10.0));
  EXPECT_EQ(walker.result().outcome, Outcome::kImpact);
}

TEST(Stride, ARestoredSnapshotIsReadAfreshInsideAStepTakenAhead) {
  // The state inside a step taken ahead is read from the dense output once and kept (a tick
  // reads it several times). Two strides from starts 1e-6 apart take the same steps, so at the
  // same tick their steppers have made the same number of evaluations: the state after
  // set_data is the snapshot's, bit for bit, not the one read before.
  const Parameters p = table_ii();
  const Model model(p);
  SimulationOptions o;
  o.rtol = o.atol = 1e-8;
  Walker a(model, o), b(model, o);
  State other = eq20_post(p, 1.5);
  other[2] += 1e-6;
  a.begin_stride(eq20_post(p, 1.5));
  b.begin_stride(other);
  for (int k = 0; k < 23; ++k) {
    a.advance(0.01);
    b.advance(0.01);
  }
  ASSERT_EQ(a.data().steppers.ahead, 1);
  ASSERT_EQ(a.data().steppers.zero.evaluations(), b.data().steppers.zero.evaluations());
  ASSERT_EQ(a.phase_time(), b.phase_time());
  const State before = a.state();
  ASSERT_NE(before, b.state());
  a.set_data(b.data());
  EXPECT_EQ(a.state(), b.state());
  EXPECT_EQ(a.hip_work(), b.hip_work());
  EXPECT_EQ(a.evaluate().u, b.evaluate().u);
  // And the kept state is the dense output's, read again on a copy.
  Walker c(model, o);
  c.set_data(a.data());
  EXPECT_EQ(c.state(), a.state());
}

TEST(Stride, TicksEndTheStrideNoLaterThanItsEvent) {
  // A lift-off (or a slip) between the samples is located once a later sample shows the extremum
  // of Fz (or Fx/Fz): up to two Taylor steps of 0.05 s, several ticks. Tick mode must not have
  // reported the stride walking at a tick end after the event: each advance ends the stride if
  // the event has happened by its end (Walker::ends_early inside a step taken ahead, and
  // hidden_lift_off at a step's end). 160 starts near the two gaits (T_set within ±5%, θ̇⁻ in
  // [1.3, 1.7]), ticks of 0.01 and 0.037 s, the environment's options: every stride ends at a
  // time no earlier than the last tick reported walking, with stride mode's outcome and time
  // (within 1e-7 s). Before the checks 30 of 400 such strides ended before their last tick.
  std::mt19937_64 gen(11);
  std::uniform_real_distribution<double> U(0, 1);
  int lift_offs = 0;
  for (int trial = 0; trial < 160; ++trial) {
    Parameters p = table_ii(1.1284205476);
    if (trial % 2) {
      p.alpha = 0.55;
      p.T_set = 1.08752;
    }
    p.T_set *= 0.95 + 0.1 * U(gen);
    const double dtheta_minus = 1.3 + 0.4 * U(gen);
    const double dt = U(gen) < 0.5 ? 0.01 : 0.037;
    const Model model(p);
    const State post = eq20_post(p, dtheta_minus);
    const SimulationOptions o = default_env_simulation_options();
    const StrideResult whole = simulate_stride(model, o, post);
    Walker w(model, o);
    w.begin_stride(post);
    double last = 0;
    while (!w.advance(dt)) last = w.phase_time();
    EXPECT_GE(w.result().diagnostics.period, last) << trial;
    EXPECT_EQ(w.result().outcome, whole.outcome) << trial;
    EXPECT_NEAR(w.result().diagnostics.period, whole.diagnostics.period, 1e-7) << trial;
    lift_offs += whole.outcome == Outcome::kLiftOff;
  }
  EXPECT_GT(lift_offs, 50);  // the case is exercised (measured: about 60%)
  // The reviewer's case: the ticks at 0.54 and 0.55 s came back walking with Fz < 0 there, and
  // the tick from 0.56 s ended the stride at 0.5357 s.
  Parameters p = table_ii(1.0639496223036273);
  p.alpha = 0.55;
  const Model model(p);
  const State post = eq20_post(p, 1.6541218227002028);
  Walker w(model, default_env_simulation_options());
  w.begin_stride(post);
  int ticks = 0;
  while (!w.advance(0.01)) {
    ++ticks;
    EXPECT_GT(w.evaluate().lambda[1], 0) << w.phase_time();
  }
  EXPECT_EQ(w.result().outcome, Outcome::kLiftOff);
  EXPECT_NEAR(w.result().diagnostics.period, 0.535706, 1e-6);
  EXPECT_EQ(ticks, 53);
}

TEST(Stride, ASlipBetweenSamplesEndsTheStrideThere) {
  // Table II with μ just below the stride's |Fx/Fz| peak (0.311 near 0.03 s, between the samples
  // of the 0.05 s Taylor steps): the located Fx/Fz maximum slips, at the slack's root, with the
  // extremum reported at μ; the sample that showed it is not the stride's (sample() restores the
  // trackers and extremes it had taken: fz_max 20.7 N, 25.9 before; over [0, 0.0313] it is 17.1:
  // an earlier sample after the slip stays in). Tick mode ends it at the same time.
  const Parameters p = table_ii(1.1284205476);
  const Model model(p);
  SimulationOptions o = default_env_simulation_options();
  o.mu = 0.3109532;
  const StrideResult r = simulate_stride(model, o, eq20_post(p, 1.5));
  ASSERT_EQ(r.outcome, Outcome::kSlip);
  EXPECT_GT(r.diagnostics.period, 0.02);
  EXPECT_LT(r.diagnostics.period, 0.04);
  EXPECT_NEAR(r.diagnostics.fx_fz_max, o.mu, 1e-6);
  EXPECT_LT(r.diagnostics.fz_max, 21.0);
  Walker w(model, o);
  w.begin_stride(eq20_post(p, 1.5));
  double last = 0;
  while (!w.advance(0.01)) last = w.phase_time();
  EXPECT_EQ(w.result().outcome, Outcome::kSlip);
  EXPECT_GE(w.result().diagnostics.period, last);
  EXPECT_NEAR(w.result().diagnostics.period, r.diagnostics.period, 1e-9);
}

TEST(Stride, HeldTicksKeepTheStepWithTheImpactInIt) {
  // Ticks of 0.01 s with the torque held: the step in which the impact lies after the tick's end
  // is kept (its tick ends read from the dense output) and the tick that reaches the impact
  // ends the stride there. So the ticks take the steps of the stride in one go: the same steps
  // and the same post-impact state, bit for bit (on DOP853 the step with the impact was taken
  // again tick by tick: 48 steps against 44 at 1e-8, and the post-impact state differed by
  // 3e-15). h_max 0.04: at the environment's 0.05 the Taylor steps after T_set end 47 µs before
  // the impact (at T_set + 0.1 s), and no step holds it after a tick's end.
  const Parameters p = table_ii(1.1284205476);
  const Model model(p);
  SimulationOptions o = default_env_simulation_options();  // 1e-8
  o.h_max = 0.04;
  const State post = eq20_post(p, 1.5);
  const StrideResult whole = simulate_stride(model, o, post);
  ASSERT_EQ(whole.outcome, Outcome::kImpact);
  Walker w(model, o), copy(model, o);
  w.begin_stride(post);
  bool pending = false;
  while (!w.advance(0.01)) {
    if (!pending && w.data().steppers.ahead && std::isfinite(w.data().steppers.t_event)) {
      pending = true;  // the impact is in the step ahead: a snapshot here continues the same
      copy.set_data(w.data());
      EXPECT_GT(w.data().steppers.t_event, w.phase_time());
      Walker::Data forged = w.data();
      forged.steppers.t_event = w.phase_time() - 1e-3;  // before the tick's end
      Walker bad(model, o);
      EXPECT_THROW(bad.set_data(forged), std::invalid_argument);
    }
  }
  ASSERT_TRUE(pending);
  EXPECT_EQ(w.result().outcome, Outcome::kImpact);
  EXPECT_EQ(w.result().diagnostics.steps, whole.diagnostics.steps);
  EXPECT_EQ(w.result().post, whole.post);
  EXPECT_EQ(w.result().diagnostics.period, whole.diagnostics.period);
  while (!copy.advance(0.01)) {
  }
  EXPECT_EQ(copy.result().post, w.result().post);
}

TEST(Stride, ANewStrideMayStartFromTheWalkersOwnResult) {
  // begin_stride(walker.result().post): the reference is read before the walker's data is reset
  // (it started from a zero state, silently, when it was read after).
  const Parameters p = table_ii(1.1284205476);
  const Model model(p);
  Walker a(model, SimulationOptions{}), b(model, SimulationOptions{});
  a.begin_stride(eq20_post(p, 1.5));
  a.advance(kInf);
  ASSERT_TRUE(a.result().walking());
  const State copy = a.result().post;
  a.begin_stride(a.result().post);
  b.begin_stride(copy);
  EXPECT_EQ(a.state(), b.state());
  EXPECT_LE((a.state() - copy).cwiseAbs().maxCoeff(), 1e-15);  // θ2 = θ1 - y_d(0) rounds
  a.advance(kInf);
  b.advance(kInf);
  ASSERT_EQ(a.result().outcome, Outcome::kImpact);
  EXPECT_EQ(a.result().post, b.result().post);
}

TEST(Stride, BadInputThrows) {
  const Model model(table_ii());
  Walker walker(model, SimulationOptions{});
  EXPECT_THROW(walker.begin_stride(State(NAN, 0, 0, 0)), std::invalid_argument);
  EXPECT_THROW(walker.begin_stride(State(-0.25, 0.25, 1, 0.5), -1.0, 0.5), std::invalid_argument);
  EXPECT_THROW(walker.begin_stride(State(-0.25, 0.25, 1, 0.5), 1.0, 4.0), std::invalid_argument);
  EXPECT_THROW(walker.advance(0.1), std::logic_error);  // nothing begun
  walker.begin_stride(State(-0.25, 0.25, 1.17, 0.56));
  EXPECT_THROW(walker.advance(0.1, NAN), std::invalid_argument);
  SimulationOptions o;
  o.rtol = 0;
  EXPECT_THROW(Walker(model, o), std::invalid_argument);
  o = SimulationOptions{};
  o.mu = -1;
  EXPECT_THROW(Walker(model, o), std::invalid_argument);
  o = SimulationOptions{};
  o.h_max = 1e-12;  // would let one stride take 1e12 steps
  EXPECT_THROW(Walker(model, o), std::invalid_argument);
  o = SimulationOptions{};
  o.t_max = 1e9;
  EXPECT_THROW(Walker(model, o), std::invalid_argument);
}

TEST(Stride, ZeroDynamicsAndFullModelAgreeTo1e12) {
  // The first strides of Table II and of the Fig. 7 gait (both strides of its period-2 orbit)
  // on the two paths at the tightest tolerance: they integrate the same motion.
  Parameters fig7;
  fig7.alpha = 0.55;
  fig7.T_set = 1.08752;
  const struct {
    Parameters p;
    State post;
  } cases[] = {{table_ii(), eq20_post(table_ii(), 1.5)},
               {fig7, State(-0.2936758, 0.2936758, 1.3877550, 0.2264599)},
               {fig7, State(-0.2813238, 0.2813238, 1.3753721, 0.3850894)}};
  SimulationOptions full, zero;
  full.rtol = full.atol = zero.rtol = zero.atol = 1e-14;
  full.refine_extremes = zero.refine_extremes = true;
  full.path = IntegrationPath::kFull;
  zero.path = IntegrationPath::kZeroDynamics;
  for (const auto& c : cases) {
    const Model model(c.p);
    const StrideResult a = simulate_stride(model, full, c.post);
    const StrideResult b = simulate_stride(model, zero, c.post);
    ASSERT_EQ(a.outcome, Outcome::kImpact);
    ASSERT_EQ(b.outcome, Outcome::kImpact);
    EXPECT_LT((a.post - b.post).cwiseAbs().maxCoeff(), 1e-12) << a.post.transpose();
    EXPECT_LT((a.end - b.end).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_NEAR(a.diagnostics.period, b.diagnostics.period, 1e-12);
    EXPECT_NEAR(a.diagnostics.hip_work, b.diagnostics.hip_work, 1e-12);
    EXPECT_NEAR(a.diagnostics.fz_min, b.diagnostics.fz_min, 1e-9);
    EXPECT_NEAR(a.diagnostics.u_max, b.diagnostics.u_max, 1e-9);
    EXPECT_EQ(a.diagnostics.early_contact, b.diagnostics.early_contact);
    // The full model on DOP853 steps in output-error coordinates (e = y - y_d stays near 0):
    // 1,370-1,600 evaluations at 1e-10 (it took 6x as many in θ2, which turns 2π - α); the
    // zero dynamics' Taylor steps 690-780 orders of their series and step-end evaluations.
    EXPECT_LT(a.diagnostics.rhs_evaluations, 1700);
    EXPECT_LT(b.diagnostics.rhs_evaluations, 850);
  }
}

// Leaving the zero dynamics under a residual samples the diagnostics at the switch, on either
// stepper of the full model: their u_max, Fz and |Fx/Fz| extremes agree. (The restart's sample
// was once the initial-step heuristic's trial point: DOPRI5's u_max was 1.6% off.)
TEST(Stride, LeavingTheZeroDynamicsSamplesTheSwitchOnEitherStepper) {
  const Parameters p = table_ii();
  const Model model(p);
  const State post = eq20_post(p, 1.5);
  auto run = [&](StepperKind stepper) {
    SimulationOptions o;
    o.stepper = stepper;
    Walker w(model, o);
    w.begin_stride(post);
    for (int i = 0; i < 30; ++i) w.advance(0.01, 0.0, true);
    EXPECT_TRUE(w.on_zero_dynamics());
    for (int i = 0; i < 400 && !w.data().finished; ++i) w.advance(0.01, -2.0, true);
    EXPECT_TRUE(w.data().finished);
    return w.result();
  };
  const StrideResult a = run(StepperKind::kDop853), b = run(StepperKind::kDopri5);
  ASSERT_EQ(a.outcome, b.outcome);
  EXPECT_NEAR(a.diagnostics.u_max, b.diagnostics.u_max, 1e-7 * a.diagnostics.u_max);
  EXPECT_NEAR(a.diagnostics.fz_min, b.diagnostics.fz_min, 1e-7 * std::abs(a.diagnostics.fz_min));
  EXPECT_NEAR(a.diagnostics.fz_max, b.diagnostics.fz_max, 1e-7 * a.diagnostics.fz_max);
  EXPECT_NEAR(a.diagnostics.fx_fz_max, b.diagnostics.fx_fz_max, 1e-7 * a.diagnostics.fx_fz_max);
}

// finish()'s Newton step at a located event takes corrections up to kNewtonTaylorStep by
// stride_detail::taylor_step: against one RK4 step of the same dt (exact to dt⁵), its error is
// of the order of the terms it leaves out, dt³ θ⃛ on the angles and dt² on the rates and W,
// whatever the sign of dt; a wrong or missing term shows at dt = 1e-5.
TEST(Stride, TaylorStepFollowsTheFlowToItsOrder) {
  const Parameters p = table_ii();
  const Model model(p);
  Walker w(model, SimulationOptions{});
  w.begin_stride(eq20_post(p, 1.5));
  w.advance(0.3, 0.0, true);
  const double t0 = w.phase_time();
  const ClosedLoop loop(model, w.data().trajectory, 0.7);
  auto f = [&](double t, const Walker::Vec5& x) {
    const ClosedLoopEval e = loop.evaluate(t, x.head<4>());
    Walker::Vec5 dx;
    dx << e.ds, e.u * (e.ds[0] - e.ds[1]);
    return dx;
  };
  Walker::Vec5 x0;
  x0 << w.state(), 0.25;
  for (double dt : {1e-9, -1e-9, 1e-7, 1e-5, -1e-5}) {
    const Walker::Vec5 k1 = f(t0, x0), k2 = f(t0 + dt / 2, x0 + dt / 2 * k1),
                       k3 = f(t0 + dt / 2, x0 + dt / 2 * k2), k4 = f(t0 + dt, x0 + dt * k3);
    const Walker::Vec5 rk4 = x0 + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    const Walker::Vec5 x = stride_detail::taylor_step(x0, loop.evaluate(t0, x0.head<4>()), dt);
    const double d2 = dt * dt, d3 = d2 * std::abs(dt);
    for (int i : {0, 1}) EXPECT_LT(std::abs(x[i] - rk4[i]), 2e-15 + 1e3 * d3) << dt << " " << i;
    for (int i : {2, 3, 4}) EXPECT_LT(std::abs(x[i] - rk4[i]), 2e-15 + 1e3 * d2) << dt << " " << i;
  }
}

TEST(Stride, AResidualTorqueLeavesTheZeroDynamics) {
  // Under the auto path a residual torque switches the walker to the full model for the rest
  // of the stride: the stride equals the full model's with the same torques, and not the
  // zero dynamics' (which cannot take the torque).
  const Parameters p = table_ii();
  const Model model(p);
  const State post = eq20_post(p, 1.5);
  auto schedule = [&](const SimulationOptions& o, bool* left) {
    Walker w(model, o);
    w.begin_stride(post);
    w.advance(0.3, 0.0);
    const bool before = w.on_zero_dynamics();
    w.advance(0.1, 0.5);
    *left = before && !w.on_zero_dynamics();
    w.advance(kInf, 0.0);  // the error is no longer zero: the full model to the end
    EXPECT_FALSE(w.on_zero_dynamics());
    return w.result();
  };
  SimulationOptions automatic, full;
  full.path = IntegrationPath::kFull;
  bool left = false, unused;
  const StrideResult a = schedule(automatic, &left);
  const StrideResult f = schedule(full, &unused);
  EXPECT_TRUE(left);
  ASSERT_EQ(a.outcome, f.outcome);
  EXPECT_LT((a.post - f.post).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_NEAR(a.diagnostics.period, f.diagnostics.period, 1e-9);
  const StrideResult unpushed = simulate_stride(model, automatic, post);
  EXPECT_GT((a.post - unpushed.post).cwiseAbs().maxCoeff(), 1e-4);
  // Forced onto the zero dynamics, a residual torque is an error, never silently dropped.
  SimulationOptions zero;
  zero.path = IntegrationPath::kZeroDynamics;
  Walker w(model, zero);
  w.begin_stride(post);
  EXPECT_TRUE(w.on_zero_dynamics());
  EXPECT_THROW(w.advance(0.1, 0.5), std::invalid_argument);
  EXPECT_NO_THROW(w.advance(0.1, 0.0));
  Parameters passive = p;
  passive.controller = ControllerKind::kNone;
  EXPECT_THROW(Walker(Model(passive), zero), std::invalid_argument);
  Walker passive_auto(Model(passive), automatic);
  passive_auto.begin_stride(post);
  EXPECT_FALSE(passive_auto.on_zero_dynamics());  // no zero dynamics without the controller
}

TEST(Stride, ParsesPathsAndSteppers) {
  EXPECT_EQ(parse_integration_path("auto"), IntegrationPath::kAuto);
  EXPECT_EQ(parse_integration_path("full"), IntegrationPath::kFull);
  EXPECT_EQ(parse_integration_path("zero_dynamics"), IntegrationPath::kZeroDynamics);
  EXPECT_THROW(parse_integration_path("zero"), std::invalid_argument);
  EXPECT_EQ(parse_stepper("dop853"), StepperKind::kDop853);
  EXPECT_EQ(parse_stepper("dopri5"), StepperKind::kDopri5);
  EXPECT_EQ(parse_stepper("taylor"), StepperKind::kTaylor);
  EXPECT_EQ(parse_stepper("auto"), StepperKind::kAuto);
  EXPECT_THROW(parse_stepper("rk4"), std::invalid_argument);
  for (IntegrationPath path :
       {IntegrationPath::kAuto, IntegrationPath::kFull, IntegrationPath::kZeroDynamics})
    EXPECT_EQ(parse_integration_path(to_string(path)), path);
  for (StepperKind k :
       {StepperKind::kDop853, StepperKind::kDopri5, StepperKind::kTaylor, StepperKind::kAuto})
    EXPECT_EQ(parse_stepper(to_string(k)), k);
}

TEST(Stride, TheAutoStepperIsTaylorUnderTheBaselineControllerAndDop853Without) {
  // The full model's series needs the output error's linear dynamics (error_series.h): `auto`
  // (the default) resolves to it under the baseline controller and to DOP853 without; `taylor`
  // without the baseline controller is refused. Both walkers walk the Table II stride.
  Parameters p = table_ii();
  SimulationOptions o;
  EXPECT_EQ(o.stepper, StepperKind::kAuto);
  EXPECT_EQ(Walker(Model(p), o).full_stepper(), StepperKind::kTaylor);
  o.stepper = StepperKind::kDop853;
  EXPECT_EQ(Walker(Model(p), o).full_stepper(), StepperKind::kDop853);
  p.controller = ControllerKind::kNone;
  o.stepper = StepperKind::kAuto;
  EXPECT_EQ(Walker(Model(p), o).full_stepper(), StepperKind::kDop853);
  o.stepper = StepperKind::kTaylor;
  EXPECT_THROW(Walker(Model(p), o), std::invalid_argument);
  EXPECT_EQ(resolve_stepper(StepperKind::kAuto, ControllerKind::kBaseline), StepperKind::kTaylor);
  EXPECT_EQ(resolve_stepper(StepperKind::kDopri5, ControllerKind::kBaseline), StepperKind::kDopri5);
}

}  // namespace
}  // namespace wheelgait

namespace wheelgait {
namespace {

// Post-impact states after each of up to n strides (fewer if the walker fails) from Eq. (20).
std::vector<StrideResult> walk_strides(const Parameters& p, double dtheta_minus,
                                       const SimulationOptions& o, int n) {
  const Model model(p);
  Walker walker(model, o);
  State post = eq20_post(p, dtheta_minus);
  std::vector<StrideResult> out;
  for (int k = 0; k < n; ++k) {
    walker.begin_stride(post);
    walker.advance(std::numeric_limits<double>::infinity());
    out.push_back(walker.result());
    if (!walker.result().walking()) break;
    post = walker.result().post;
  }
  return out;
}

TEST_P(StridePaths, SampledExtremesLeaveEveryOutcomeAsTheLocatedOnes) {
  // Diagnostics by need: by default only the Fz minima are located (lift-off depends on them);
  // max |u|, |Fx/Fz| and Fz come from the samples. Every stride of the SPEC vectors ends the same,
  // bit for bit, as with every extremum located, and costs fewer evaluations.
  Parameters fig7 = table_ii(1.08752);
  fig7.alpha = 0.55;
  const struct {
    Parameters p;
    double dtheta_minus;
    int strides;
    LiftOffPolicy lift_off;
  } cases[] = {{table_ii(1.1284205476), 1.5, 1, LiftOffPolicy::kFail},  // vector 2
               {table_ii(), 1.5, 12, LiftOffPolicy::kFail},             // vector 3: lift-off
               {table_ii(), 1.5, 12, LiftOffPolicy::kIgnore},           // vector 3: fall
               {table_ii(1.05), 1.5, 1, LiftOffPolicy::kFail},          // vector 5: lift-off
               {table_ii(1.2), 1.5, 1, LiftOffPolicy::kFail},           // vector 5: early
               {table_ii(0.95), 1.5, 1, LiftOffPolicy::kIgnore},        // vector 5: pinned fall
               {fig7, 1.76674, 30, LiftOffPolicy::kFail}};              // vector 6
  long sampled_evaluations = 0, located_evaluations = 0;
  for (const auto& c : cases) {
    SimulationOptions sampled = options(), located = options();
    sampled.lift_off = located.lift_off = c.lift_off;
    located.refine_extremes = true;
    const auto a = walk_strides(c.p, c.dtheta_minus, sampled, c.strides);
    const auto b = walk_strides(c.p, c.dtheta_minus, located, c.strides);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 0; k < a.size(); ++k) {
      const StrideDiagnostics &g = a[k].diagnostics, &h = b[k].diagnostics;
      EXPECT_EQ(a[k].outcome, b[k].outcome) << k;
      EXPECT_EQ(a[k].end, b[k].end) << k;
      EXPECT_EQ(a[k].post, b[k].post) << k;
      EXPECT_EQ(g.period, h.period) << k;
      EXPECT_EQ(g.fz_min, h.fz_min) << k;
      EXPECT_EQ(g.t_fz_min, h.t_fz_min) << k;
      EXPECT_EQ(g.hip_work, h.hip_work) << k;
      EXPECT_EQ(g.steps, h.steps) << k;
      EXPECT_EQ(g.early_contact, h.early_contact) << k;
      sampled_evaluations += g.rhs_evaluations;
      located_evaluations += h.rhs_evaluations;
      if (a[k].outcome != Outcome::kImpact || h.fz_min < 0.5) continue;  // |Fx/Fz| → ∞
      // The sampled extremes of walking strides: within 0.2% of the located ones.
      EXPECT_NEAR(g.u_max, h.u_max, 2e-3 * h.u_max) << k;
      EXPECT_NEAR(g.fx_fz_max, h.fx_fz_max, 2e-3 * h.fx_fz_max) << k;
      EXPECT_NEAR(g.fz_max, h.fz_max, 2e-3 * h.fz_max) << k;
    }
    if (c.strides == 12) {
      EXPECT_EQ(a.size(), 10u);  // vector 3 ends in stride 10
    }
  }
  // Fewer evaluations (the share saved grows with the steps: 1% at 1e-12 on DOPRI5, about 30%
  // at the environment's 1e-8 on the zero dynamics; stride_bench measures the time).
  EXPECT_LT(sampled_evaluations, located_evaluations);
}

TEST_P(StridePaths, ErrorFollowsTheTolerance) {
  // The post-impact error against the full model on DOP853 at 1e-14, for rtol = atol = 1e-4 ...
  // 1e-12 (h_max at its default, which does not cap it): after stride 1 of Table II (θ̇⁻ = 1.5,
  // T_set* = 1.1284205476) and after stride 20 of the Fig. 7 gait, whose transient amplifies a
  // stride's error about x5000. Both within 10x the tolerance; below 1e-10 the Fig. 7 bound is
  // 4e-10, the floor of double precision there: the amplified round-off, by which the paths at
  // their tightest tolerance differ by 1e-10 to 4e-10.
  Parameters fig7 = table_ii(1.08752);
  fig7.alpha = 0.55;
  SimulationOptions ref;
  ref.rtol = ref.atol = 1e-14;
  ref.path = IntegrationPath::kFull;
  const State t2_ref = walk_strides(table_ii(1.1284205476), 1.5, ref, 1)[0].post;
  const auto f7_ref = walk_strides(fig7, 1.76674, ref, 20);
  ASSERT_EQ(f7_ref.size(), 20u);
  for (int k = 4; k <= 12; ++k) {
    const double tol = std::pow(10.0, -k);
    SimulationOptions o = options();
    o.rtol = o.atol = tol;
    const State t2 = walk_strides(table_ii(1.1284205476), 1.5, o, 1)[0].post;
    const auto f7 = walk_strides(fig7, 1.76674, o, 20);
    ASSERT_EQ(f7.size(), 20u) << tol;
    const double e1 = (t2 - t2_ref).cwiseAbs().maxCoeff();
    const double e20 = (f7.back().post - f7_ref.back().post).cwiseAbs().maxCoeff();
    EXPECT_LE(e1, 10 * tol) << "tol " << tol;
    EXPECT_LE(e20, std::max(10 * tol, 4e-10)) << "tol " << tol;
  }
}

TEST(Stride, TicksUnderAResidualFollowTheTolerance) {
  // Tick mode under a residual torque, on the auto path (the environment's): one Table II stride
  // in ticks of 0.01 s, with 0.3 N·m held from 0.2 s on and with a new seeded residual in
  // ±0.2 N·m every tick. The post-impact error against the full model at 1e-14 stepped to every
  // tick end is within 0.1x the tolerance for 1e-4 ... 1e-12, on the full model's default Taylor
  // stepper (at 1/3 of it under kAuto, stepper_tolerance_factor; measured: at most 0.059x) and
  // on DOP853 (at 1/40 of it, but for the step to the end of a tick whose torque is new,
  // accepted at the tolerance itself; measured: at most 0.0081x).
  const Parameters p = table_ii(1.1284205476);
  const Model model(p);
  auto stride = [&](const SimulationOptions& o, bool random, bool exact) {
    Walker w(model, o);
    w.begin_stride(eq20_post(p, 1.5));
    std::mt19937_64 gen(7);
    std::uniform_real_distribution<double> noise(-0.2, 0.2);
    int k = 0;
    while (!w.advance(0.01, random ? noise(gen) : (k >= 20 ? 0.3 : 0.0), exact)) ++k;
    EXPECT_EQ(w.result().outcome, Outcome::kImpact);
    return w.result().post;
  };
  for (const bool random : {false, true}) {
    SimulationOptions ref;
    ref.rtol = ref.atol = 1e-14;
    ref.path = IntegrationPath::kFull;
    ref.stepper = StepperKind::kDop853;
    const State r = stride(ref, random, true);
    for (const StepperKind kind : {StepperKind::kAuto, StepperKind::kDop853}) {
      for (int k = 4; k <= 12; ++k) {
        SimulationOptions o;
        o.rtol = o.atol = std::pow(10.0, -k);
        o.h_max = 0.05;  // the environment's
        o.stepper = kind;
        const State s = stride(o, random, false);
        EXPECT_LE((s - r).cwiseAbs().maxCoeff(), 0.1 * o.rtol)
            << to_string(kind) << " random " << random << " tol " << o.rtol;
      }
    }
  }
}

TEST(Stride, ANewTorqueEveryTickTakesOneStepATick) {
  // The environment's default 1e-8 and dt = 0.01 s, a new seeded residual in ±0.2 N·m every tick
  // (the auto path), on the full model's default Taylor stepper and on DOP853, plus the steps the
  // stride's end and T_set add. Taylor: one series a tick to the order the tick's 0.01 s needs
  // (measured 124 steps, 1,522 orders and step-end evaluations for 123 ticks: 12.4 a tick). DOP853
  // at 1/40 of the tolerance proposes 0.008-0.009 s: the step to each tick end is stretched to it
  // and accepted at the tolerance, one step a tick (measured 126 steps and 1,667 evaluations; two
  // a tick before the stretch: 229 steps and 3,014 evaluations). The stride's error is in
  // TicksUnderAResidualFollowTheTolerance.
  const Parameters p = table_ii(1.1284205476);
  const Model model(p);
  for (const StepperKind kind : {StepperKind::kAuto, StepperKind::kDop853}) {
    SimulationOptions o = default_env_simulation_options();  // 1e-8, h_max 0.05
    o.stepper = kind;
    Walker w(model, o);
    w.begin_stride(eq20_post(p, 1.5));
    std::mt19937_64 gen(1);
    std::uniform_real_distribution<double> noise(-0.2, 0.2);
    int ticks = 1;
    while (!w.advance(0.01, noise(gen))) ++ticks;
    ASSERT_EQ(w.result().outcome, Outcome::kImpact);
    EXPECT_EQ(ticks, static_cast<int>(std::ceil(w.result().diagnostics.period / 0.01)));
    EXPECT_LE(w.result().diagnostics.steps, ticks + 3) << to_string(kind);
    EXPECT_LE(w.result().diagnostics.rhs_evaluations,
              (kind == StepperKind::kAuto ? 13 : 14) * ticks)
        << to_string(kind);
  }
}

TEST(Stride, TheZeroDynamicsTakeFewTaylorSteps) {
  // A Table II stride on the zero dynamics' Taylor stepper at the environment's options (1e-8,
  // h_max 0.05): DOP853 took 44 steps and 610 evaluations there. The Taylor steps run to h_max
  // (25 and the stop at T_set; measured 26), each to the order whose last terms are within the
  // tolerance (411 orders and step-end evaluations in all); with h_max 1, 19 steps. The
  // post-impact error against the full model at 1e-14 is 9.5e-12 (ErrorFollowsTheTolerance
  // bounds the rest).
  const Parameters p = table_ii(1.1284205476);
  const Model model(p);
  SimulationOptions o = default_env_simulation_options();  // 1e-8, h_max 0.05
  SimulationOptions ref;
  ref.rtol = ref.atol = 1e-14;
  ref.path = IntegrationPath::kFull;
  const State post = eq20_post(p, 1.5);
  const StrideResult r = simulate_stride(model, o, post), r_ref = simulate_stride(model, ref, post);
  ASSERT_EQ(r.outcome, Outcome::kImpact);
  EXPECT_LE(r.diagnostics.steps, 27);
  EXPECT_LE(r.diagnostics.rhs_evaluations, 480);
  EXPECT_LE((r.post - r_ref.post).cwiseAbs().maxCoeff(), 2e-11);
  o.h_max = 1;
  const StrideResult longer = simulate_stride(model, o, post);
  ASSERT_EQ(longer.outcome, Outcome::kImpact);
  EXPECT_LE(longer.diagnostics.steps, 21);
  EXPECT_LE((longer.post - r_ref.post).cwiseAbs().maxCoeff(), 2e-11);
}

TEST(Stride, EvaluateAtATickEndIsTheClosedLoopsBitForBit) {
  // Walker::evaluate reuses the last step's end evaluation where the tick ends there: the same
  // numbers as the closed loop evaluated afresh at the walker's time and state, for a new torque
  // every tick, for one held, and asked with another torque than the step's.
  const Parameters p = table_ii(1.1284205476);
  const Model model(p);
  const SimulationOptions o = default_env_simulation_options();  // 1e-8, h_max 0.05
  for (const bool random : {true, false}) {
    Walker w(model, o);
    w.begin_stride(eq20_post(p, 1.5));
    std::mt19937_64 gen(5);
    std::uniform_real_distribution<double> noise(-0.2, 0.2);
    int ticks = 0;
    for (double u = 0.1; !w.advance(0.01, u); u = random ? noise(gen) : 0.1) {
      ++ticks;
      for (const double asked : {u, u + 0.05}) {
        const ClosedLoopEval a = w.evaluate(asked);
        const ClosedLoopEval b =
            ClosedLoop(model, w.trajectory(), asked).evaluate(w.phase_time(), w.state());
        EXPECT_EQ(a.ds, b.ds) << ticks;
        EXPECT_EQ(a.u, b.u) << ticks;
        EXPECT_EQ(a.lambda, b.lambda) << ticks;
      }
    }
    EXPECT_GT(ticks, 100);
  }
}

TEST(Stride, DefaultsGiveTheFig7Stride20ErrorWithin2e9) {
  // The analysis' and the command line's default options (auto path, 1e-10).
  Parameters fig7 = table_ii(1.08752);
  fig7.alpha = 0.55;
  SimulationOptions ref;
  ref.rtol = ref.atol = 1e-14;
  ref.path = IntegrationPath::kFull;
  const auto a = walk_strides(fig7, 1.76674, SimulationOptions{}, 20);
  const auto b = walk_strides(fig7, 1.76674, ref, 20);
  ASSERT_EQ(a.size(), 20u);
  EXPECT_LE((a.back().post - b.back().post).cwiseAbs().maxCoeff(), 2e-9);
}

TEST_P(StridePaths, HeldTorqueTickEndsFromTheDenseOutputEqualSteppingToThem) {
  // Ticks of 0.01 s with the torque held: stepping across the tick ends and reading them from
  // the dense output gives, at every tick end, the state, rate and hip work of steps that end
  // there, to the tolerance in force (rtol = atol = 1e-8 here: within 1e-8), and the same stride
  // end, with fewer steps. A zero torque on the Table II stride (the zero dynamics under auto),
  // and 0.3 N·m held from 0.2 s on (the full model).
  const Parameters p = table_ii();
  const Model model(p);
  SimulationOptions o = options();
  o.rtol = o.atol = 1e-8;
  if (o.path == IntegrationPath::kZeroDynamics) o.path = IntegrationPath::kAuto;
  for (const double u : {0.0, 0.3}) {
    Walker ahead(model, o), exact(model, o);
    ahead.begin_stride(eq20_post(p, 1.5));
    exact.begin_stride(eq20_post(p, 1.5));
    double worst = 0;
    int ticks = 0;
    for (bool done = false; !done; ++ticks) {
      const double torque = ticks >= 20 ? u : 0.0;
      done = ahead.advance(0.01, torque);
      ASSERT_EQ(done, exact.advance(0.01, torque, true)) << ticks;
      if (done) break;
      EXPECT_EQ(ahead.phase_time(), exact.phase_time());
      worst = std::max({worst, (ahead.state() - exact.state()).cwiseAbs().maxCoeff(),
                        std::abs(ahead.hip_work() - exact.hip_work())});
    }
    EXPECT_LT(worst, 1e-8) << "u " << u;
    if (GetParam().stepper != StepperKind::kDopri5) {
      EXPECT_GT(worst, 0) << "u " << u;  // two computations
    }
    const StrideResult &a = ahead.result(), &b = exact.result();
    EXPECT_EQ(a.outcome, Outcome::kImpact);
    EXPECT_EQ(a.outcome, b.outcome);
    EXPECT_LT((a.post - b.post).cwiseAbs().maxCoeff(), 1e-8) << "u " << u;
    EXPECT_NEAR(a.diagnostics.period, b.diagnostics.period, 1e-9);
    EXPECT_NEAR(a.diagnostics.fz_min, b.diagnostics.fz_min, 1e-6);
    if (GetParam().stepper != StepperKind::kDopri5) {
      // About the steps of one advance over the stride (with the torque from 0.2 s on).
      Walker whole(model, o);
      whole.begin_stride(eq20_post(p, 1.5));
      whole.advance(0.2);
      whole.advance(kInf, u);
      const int one_go = whole.result().diagnostics.steps;
      EXPECT_LT(a.diagnostics.steps, b.diagnostics.steps) << "u " << u;
      EXPECT_LE(a.diagnostics.steps, one_go + one_go / 10 + 3) << "u " << u;
    } else {
      EXPECT_EQ(a.diagnostics.steps, b.diagnostics.steps);  // DOPRI5 always ends at the ticks
    }
  }
}

TEST(Stride, ATorqueThatJumpsTheGroundReactionOutOfBoundsEndsTheStrideThere) {
  // A residual torque that jumps at a tick end moves u, Fx and Fz with it. Where Fz jumps below
  // zero (lift-off) or |Fx| above μ Fz (slip) and recovers within the tick, no step end and no
  // minimum between samples shows it; the point just after the jump does (Walker::point_event).
  // Table II stride, ticks of 0.01 s at 1e-8 (the environment's): zero torque for 0.6 s, or
  // 0.3 N·m from 0.1 s on, then -4 N·m: Fz just after the jump is -0.8349 N (-1.0525 after the
  // 0.3 N·m), back above zero by the tick's end (before this, the Taylor stepper's one series a
  // tick walked on to the impact; DOP853's first short step still saw Fz < 0). With μ = 0.4 and
  // lift-offs ignored, +3 N·m after the 0.3 N·m slips at the jump (|Fx/Fz| 0.81 > μ).
  const Parameters p = table_ii(1.1284205476);
  const Model model(p);
  for (const StepperKind kind : {StepperKind::kAuto, StepperKind::kDop853}) {
    for (const bool held : {false, true}) {
      for (const bool slip : {false, true}) {
        if (slip && !held) continue;
        SimulationOptions o = default_env_simulation_options();
        o.stepper = kind;
        if (slip) {
          o.mu = 0.4;
          o.lift_off = LiftOffPolicy::kIgnore;
        }
        Walker w(model, o);
        w.begin_stride(eq20_post(p, 1.5));
        int k = 0;
        double fz_jump = 0;
        for (;; ++k) {
          const double u = k < 60 ? (held && k >= 10 ? 0.3 : 0.0) : (slip ? 3.0 : -4.0);
          if (k == 60) fz_jump = w.evaluate(u).lambda[1];
          if (w.advance(0.01, u)) break;
        }
        const std::string what = std::string(to_string(kind)) + (held ? " held" : " zero") +
                                 (slip ? " slip" : " lift-off");
        EXPECT_EQ(k, 60) << what;
        EXPECT_EQ(w.result().outcome, slip ? Outcome::kSlip : Outcome::kLiftOff) << what;
        EXPECT_NEAR(w.result().diagnostics.period, 0.6, 1e-12) << what;
        if (!slip) {
          EXPECT_LT(fz_jump, -0.4) << what;
          EXPECT_NEAR(w.result().diagnostics.fz_min, fz_jump, 1e-9) << what;
        }
      }
    }
  }
}

TEST(Stride, AStepTakenAheadIsFoldedInUpToATorqueChange) {
  // A held torque's step taken ahead past a tick end where the torque then changes: its part up
  // to that tick is folded into the stride (guards, samples, extremes) before the new torque
  // starts there. Table II stride at 1e-8 in ticks of 0.01 s, 0.3 N·m from 0.1 s, 1 N·m from
  // 0.6 s: the stride's Fz minimum, 1.725469 N at 0.574406 s, lies in the part of a Taylor step
  // [0.55, 0.6x] given up at 0.6 s; it was lost there (2.007228 N at 0.591708 s reported). Now
  // the Taylor stepper and DOP853 both give it, as at 1e-12.
  const Parameters p = table_ii(1.1284205476);
  const Model model(p);
  auto stride = [&](StepperKind kind, double tol) {
    SimulationOptions o = default_env_simulation_options();
    o.stepper = kind;
    o.rtol = o.atol = tol;
    Walker w(model, o);
    w.begin_stride(eq20_post(p, 1.5));
    int k = 0;
    while (!w.advance(0.01, k < 60 ? (k >= 10 ? 0.3 : 0.0) : 1.0)) ++k;
    EXPECT_EQ(w.result().outcome, Outcome::kImpact);
    return w.result().diagnostics;
  };
  const StrideDiagnostics ref = stride(StepperKind::kDop853, 1e-12);
  EXPECT_NEAR(ref.fz_min, 1.725469, 1e-6);
  for (const StepperKind kind : {StepperKind::kAuto, StepperKind::kDop853}) {
    const StrideDiagnostics g = stride(kind, 1e-8);
    EXPECT_NEAR(g.fz_min, ref.fz_min, 1e-6) << to_string(kind);
    EXPECT_NEAR(g.t_fz_min, ref.t_fz_min, 1e-5) << to_string(kind);
  }
}

TEST(Stride, ANewTorqueStartsFromTheTickEndOfAStepTakenAhead) {
  // Held zero torque, then a new torque at a tick end inside a step taken ahead: the stride goes
  // on from the dense output's state there, and equals the one stepped to every tick end, to
  // the tolerance (1e-8: within 1e-7, the two step differently from there).
  const Parameters p = table_ii();
  const Model model(p);
  SimulationOptions o;
  o.rtol = o.atol = 1e-8;
  Walker ahead(model, o), exact(model, o);
  ahead.begin_stride(eq20_post(p, 1.5));
  exact.begin_stride(eq20_post(p, 1.5));
  for (int k = 0; k < 37; ++k) {
    ahead.advance(0.01);
    exact.advance(0.01, 0.0, true);
  }
  ASSERT_EQ(ahead.data().steppers.ahead, 1);
  const double u[] = {0.5, -0.25, -0.25, -0.25, 1.0};
  int ticks = 0;
  while (true) {
    const double torque = u[std::min(ticks, 4)];
    const bool done = ahead.advance(0.01, torque);
    ASSERT_EQ(done, exact.advance(0.01, torque, true));
    ++ticks;
    if (done) break;
    EXPECT_LT((ahead.state() - exact.state()).cwiseAbs().maxCoeff(), 1e-7) << ticks;
  }
  EXPECT_EQ(ahead.result().outcome, exact.result().outcome);
  EXPECT_LT((ahead.result().post - exact.result().post).cwiseAbs().maxCoeff(), 1e-7);
}

}  // namespace
}  // namespace wheelgait
