// Tests of the stance dynamics (dynamics.cc): the θ-block solution against Eqs. (4)-(5) on the
// full 4-DOF system, and energy conservation with u = 0.
#include "wheelgait/dynamics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "wheelgait/controller.h"
#include "wheelgait/integrator.h"

namespace wheelgait {
namespace {

TEST(Dynamics, ReducedSolutionEqualsEqs4And5) {
  Parameters p;
  p.phi = 0.08;
  p.m_L = 0.7;
  const Model model(p);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> angle(-3, 6), rate(-3, 3), torque(-5, 5);
  for (int trial = 0; trial < 50; ++trial) {
    const State s(angle(rng), angle(rng), rate(rng), rate(rng));
    const double u = torque(rng);
    const StanceAcceleration fast = constrained_acceleration(stance_terms(model, s), u);
    Vec4 ddq;
    Vec2 lambda;
    constrained_acceleration_full(model, coordinates(s), velocities(s), u, &ddq, &lambda);
    EXPECT_NEAR(ddq[0], 0, 1e-10);  // the tip is pinned (Eq. 3)
    EXPECT_NEAR(ddq[1], 0, 1e-10);
    EXPECT_NEAR(fast.ddtheta[0], ddq[2], 1e-10 * (1 + std::abs(ddq[2])));
    EXPECT_NEAR(fast.ddtheta[1], ddq[3], 1e-10 * (1 + std::abs(ddq[3])));
    EXPECT_NEAR(fast.lambda[0], lambda[0], 1e-10 * (1 + std::abs(lambda[0])));
    EXPECT_NEAR(fast.lambda[1], lambda[1], 1e-10 * (1 + std::abs(lambda[1])));
  }
}

TEST(Dynamics, StandingStillTheGroundCarriesTheWeight) {
  // Both legs vertical (the swing leg straight up, θ2 = π), at rest, on level ground: no
  // acceleration and Fz = m g.
  Parameters p;
  p.phi = 0;
  const Model model(p);
  const StanceAcceleration acc =
      constrained_acceleration(stance_terms(model, State(0, M_PI, 0, 0)), 0);
  EXPECT_NEAR(acc.ddtheta.norm(), 0, 1e-12);
  EXPECT_NEAR(acc.lambda[0], 0, 1e-12);
  EXPECT_NEAR(acc.lambda[1], model.m() * p.g, 1e-12);
}

TEST(Dynamics, EnergyIsConservedWithoutInput) {
  Parameters p;
  p.controller = ControllerKind::kNone;
  const Model model(p);
  const DesiredTrajectory unused = DesiredTrajectory::plan(0, 0, p.y_set(), 1.0);
  const ClosedLoop loop(model, unused, 0.0);
  auto rhs = [&](double t, const Vec4& x) { return loop(t, x); };
  auto energy = [&](const State& s) {
    return model.kinetic_energy(coordinates(s), velocities(s)) +
           model.potential_energy(coordinates(s));
  };
  DormandPrince5<4> stepper(1e-13, 1e-13, 0.05);
  const State start(-0.3, 0.4, 1.2, -2.0);
  stepper.reset(rhs, 0.0, start);
  const double E0 = energy(start);
  double worst = 0;
  while (stepper.t() < 2.0) {
    ASSERT_TRUE(stepper.step(rhs, 2.0));
    worst = std::max(worst, std::abs(energy(stepper.y()) - E0));
  }
  EXPECT_EQ(stepper.t(), 2.0);
  EXPECT_LT(worst, 1e-9 * std::abs(E0));
  EXPECT_GT(std::abs(stepper.y()[0] - start[0]), 0.1);  // it moved
}

}  // namespace
}  // namespace wheelgait
