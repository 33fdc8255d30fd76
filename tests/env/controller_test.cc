// Tests of the controller (controller.cc): the desired trajectory's boundary conditions
// (Eqs. 16-17), the linearizing torque (Eq. 14) and exact tracking from zero error.
#include "wheelgait/controller.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "wheelgait/impact.h"
#include "wheelgait/stride.h"

namespace wheelgait {
namespace {

TEST(Controller, DesiredTrajectoryMeetsItsBoundaryConditions) {
  const double y_plus = -0.5, dy_plus = 0.61, y_set = 0.5 - 2 * M_PI, T_set = 1.12842;
  const DesiredTrajectory d = DesiredTrajectory::plan(y_plus, dy_plus, y_set, T_set);
  const auto start = d(0.0);
  EXPECT_DOUBLE_EQ(start.y, y_plus);
  EXPECT_DOUBLE_EQ(start.dy, dy_plus);
  EXPECT_DOUBLE_EQ(start.ddy, 0);
  const auto end = d(T_set * (1 - 1e-15));
  EXPECT_NEAR(end.y, y_set, 1e-12);
  EXPECT_NEAR(end.dy, 0, 1e-12);
  EXPECT_NEAR(end.ddy, 0, 1e-10);
  const auto after = d(T_set + 0.1);
  EXPECT_EQ(after.y, y_set);
  EXPECT_EQ(after.dy, 0);
  EXPECT_EQ(after.ddy, 0);
  // Derivatives against central differences at an interior point.
  const double t = 0.4, e = 1e-6;
  EXPECT_NEAR(d(t).dy, (d(t + e).y - d(t - e).y) / (2 * e), 1e-8);
  EXPECT_NEAR(d(t).ddy, (d(t + e).dy - d(t - e).dy) / (2 * e), 1e-7);
  // Round trip through the stored coefficients.
  const DesiredTrajectory copy =
      DesiredTrajectory::from_coefficients(d.coefficients(), y_set, T_set);
  EXPECT_EQ(copy(t).y, d(t).y);
  EXPECT_EQ(d.coefficients()[2], 0);
}

TEST(Controller, LinearizingTorqueGivesTheCommandedOutputAcceleration) {
  const Model model{Parameters{}};
  for (double theta1 : {-0.4, 0.1, 0.7}) {
    for (double theta2 : {0.3, 2.0, 4.5}) {
      const State s(theta1, theta2, 1.1, -0.7);
      const StanceTerms t = stance_terms(model, s);
      for (double v : {-20.0, 0.0, 35.0}) {
        const double u = output_tracking_torque(t, v);  // Eq. (14)
        const StanceAcceleration acc = constrained_acceleration(t, u);
        EXPECT_NEAR(acc.ddtheta[0] - acc.ddtheta[1], v, 1e-10);  // ÿ = v (Eq. 13)
      }
    }
  }
}

TEST(Controller, DesiredAccelerationIsEq15) {
  const Parameters p;
  const DesiredTrajectory::Point d{0.2, -0.1, 3.0};
  EXPECT_DOUBLE_EQ(desired_acceleration(p, d, 0.25, 0.3),
                   3.0 + 100 * (-0.1 - 0.3) + 2500 * (0.2 - 0.25));
}

TEST(Controller, TracksExactlyFromZeroInitialError) {
  const Parameters p;
  const Model model(p);
  SimulationOptions o;
  o.record_interval = 0.01;
  o.rtol = o.atol = 1e-12;
  Walker walker(model, o);
  const State post = apply_impact(model, paper_initial_state(p, 1.5)).post;
  walker.begin_stride(post);
  walker.advance(std::numeric_limits<double>::infinity());
  ASSERT_EQ(walker.result().outcome, Outcome::kImpact);
  double worst = 0;
  for (const TraceSample& s : walker.trace()) {
    const double y = s.q[2] - s.q[3];
    worst = std::max(worst, std::abs(y - walker.trajectory()(s.t).y));
  }
  EXPECT_LT(worst, 1e-8);
  EXPECT_GT(walker.trace().size(), 100u);
  // With the control completed the hip is locked at α - 2π.
  EXPECT_NEAR(output(walker.result().end), p.alpha - 2 * M_PI, 1e-8);
}

TEST(Controller, PassiveControllerAppliesOnlyTheResidual) {
  Parameters p;
  p.controller = ControllerKind::kNone;
  const Model model(p);
  const DesiredTrajectory d = DesiredTrajectory::plan(-0.5, 0.6, p.y_set(), 1.0);
  const State s(-0.25, 0.25, 1.2, 0.6);
  EXPECT_EQ(ClosedLoop(model, d, 0.0).evaluate(0.1, s).u, 0.0);
  EXPECT_EQ(ClosedLoop(model, d, 0.7).evaluate(0.1, s).u, 0.7);
}

TEST(Controller, TheLeanRateAndItsCompletionAreTheWholeEvaluationBitForBit) {
  // The integrator's stages take ClosedLoop::rate (no λ) and complete a step's last stage with λ:
  // the same numbers as the whole evaluation, so the trajectories do not change. λ is also the
  // (x, z) rows of the stance blocks times θ̈ (Eq. 4), and θ̈ that of the constrained dynamics
  // (Eq. 5) under the same u (a second computation, to round-off). Seeded states, both
  // controllers, residual torques.
  std::mt19937_64 gen(11);
  std::uniform_real_distribution<double> angle(-1.5, 1.5), rate(-3, 3), time(0, 1.2);
  for (const ControllerKind kind : {ControllerKind::kBaseline, ControllerKind::kNone}) {
    Parameters p;
    p.controller = kind;
    const Model model(p);
    const DesiredTrajectory d = DesiredTrajectory::plan(-0.5, 0.6, p.y_set(), 1.1);
    for (int i = 0; i < 200; ++i) {
      const State s(angle(gen), angle(gen) + 3, rate(gen), rate(gen));
      const double t = time(gen), u_residual = 0.1 * rate(gen);
      const ClosedLoop loop(model, d, u_residual);
      const ClosedLoopEval whole = loop.evaluate(t, s);
      const ClosedLoopRate lean = loop.rate(d(t), s);
      for (int k = 0; k < 4; ++k) EXPECT_EQ(lean.ds[k], whole.ds[k]) << i << " " << k;
      EXPECT_EQ(lean.u, whole.u) << i;
      const ClosedLoopEval completed = loop.complete(lean);
      EXPECT_EQ(completed.lambda[0], whole.lambda[0]) << i;
      EXPECT_EQ(completed.lambda[1], whole.lambda[1]) << i;
      const StanceTerms terms = stance_terms(model, s);
      const Vec2 ddtheta(whole.ds[2], whole.ds[3]);
      const Vec2 lambda = terms.M_xt * ddtheta + terms.h_x;
      EXPECT_EQ(lambda[0], whole.lambda[0]) << i;
      EXPECT_EQ(lambda[1], whole.lambda[1]) << i;
      const StanceAcceleration acc = constrained_acceleration(terms, whole.u);
      EXPECT_NEAR(acc.ddtheta[0], ddtheta[0], 1e-12 * (1 + ddtheta.norm())) << i;
      EXPECT_NEAR(acc.ddtheta[1], ddtheta[1], 1e-12 * (1 + ddtheta.norm())) << i;
      EXPECT_NEAR(acc.lambda[1], whole.lambda[1], 1e-10 * (1 + whole.lambda.norm())) << i;
    }
  }
}

}  // namespace
}  // namespace wheelgait
