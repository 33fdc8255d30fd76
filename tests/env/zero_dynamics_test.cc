// Tests of the hybrid zero dynamics (zero_dynamics.cc): on the manifold y = y_d(t) they give
// the closed loop's θ̈, u and λ (Eqs. 4, 5, 14 with e = ė = 0), and the θ rows of Eq. (1) hold.
#include "wheelgait/zero_dynamics.h"

#include <gtest/gtest.h>

#include <random>

namespace wheelgait {
namespace {

TEST(ZeroDynamics, AgreesWithTheClosedLoopOnTheManifold) {
  const Model model{Parameters{}};
  const Parameters& p = model.parameters();
  std::mt19937_64 gen(7);
  std::uniform_real_distribution<double> angle(-0.4, 0.4), rate(-2.0, 2.0), time(0.0, 1.3);
  for (int i = 0; i < 200; ++i) {
    const State post(angle(gen), -angle(gen), rate(gen), rate(gen));
    const DesiredTrajectory traj =
        DesiredTrajectory::plan(output(post), output_rate(post), p.y_set(), p.T_set);
    const double t = time(gen);
    const DesiredTrajectory::Point d = traj(t);
    const double theta1 = angle(gen), dtheta1 = rate(gen);
    const State s = zero_dynamics_state(d, theta1, dtheta1);
    EXPECT_NEAR(output(s), d.y, 1e-15);  // y = θ1 - θ2 = y_d (Eq. 12)
    EXPECT_NEAR(output_rate(s), d.dy, 1e-15);
    const ClosedLoopEval z = zero_dynamics_evaluate(model, d, theta1, dtheta1);
    const ClosedLoopEval f = ClosedLoop(model, traj, 0.0).evaluate(t, s);
    const double scale = 1 + f.ds.cwiseAbs().maxCoeff();
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(z.ds[k], f.ds[k], 1e-12 * scale) << i << " " << k;
    EXPECT_NEAR(z.u, f.u, 1e-12 * (1 + std::abs(f.u))) << i;
    EXPECT_NEAR(z.lambda[0], f.lambda[0], 1e-11 * (1 + f.lambda.norm())) << i;
    EXPECT_NEAR(z.lambda[1], f.lambda[1], 1e-11 * (1 + f.lambda.norm())) << i;
    EXPECT_NEAR(z.ds[2] - z.ds[3], d.ddy, 1e-12 * scale);  // ÿ = ÿ_d
    // The θ rows of Eq. (1): M_θθ θ̈ + h_θ = S_θ u, S_θ = [1, -1].
    const StanceTerms terms = stance_terms(model, s);
    const Vec2 lhs = terms.M_tt * z.ds.tail<2>() + terms.h_t;
    EXPECT_NEAR(lhs[0], z.u, 1e-11 * scale);
    EXPECT_NEAR(lhs[1], -z.u, 1e-11 * scale);
  }
}

TEST(ZeroDynamics, TheLeanRateIsTheEvaluationsBitForBit) {
  // The integrator's stages take zero_dynamics_rate: the same θ̈1 and u, without λ.
  const Model model{Parameters{}};
  const Parameters& p = model.parameters();
  std::mt19937_64 gen(11);
  std::uniform_real_distribution<double> angle(-0.4, 0.4), rate(-2.0, 2.0), time(0.0, 1.3);
  for (int i = 0; i < 200; ++i) {
    const DesiredTrajectory traj =
        DesiredTrajectory::plan(-2 * angle(gen), rate(gen), p.y_set(), p.T_set);
    const DesiredTrajectory::Point d = traj(time(gen));
    const double theta1 = angle(gen), dtheta1 = rate(gen);
    const ClosedLoopEval z = zero_dynamics_evaluate(model, d, theta1, dtheta1);
    const ZeroDynamicsRate r = zero_dynamics_rate(model, d, theta1, dtheta1);
    EXPECT_EQ(r.ddtheta1, z.ds[2]) << i;
    EXPECT_EQ(r.u, z.u) << i;
  }
}

TEST(ZeroDynamics, AfterTSetTheHipIsLocked) {
  const Model model{Parameters{}};
  const Parameters& p = model.parameters();
  const DesiredTrajectory traj = DesiredTrajectory::plan(-0.5, 0.6, p.y_set(), p.T_set);
  const DesiredTrajectory::Point d = traj(p.T_set + 0.05);
  const ClosedLoopEval z = zero_dynamics_evaluate(model, d, 0.2, 0.9);
  EXPECT_EQ(d.dy, 0);
  EXPECT_EQ(z.ds[0], z.ds[1]);  // θ̇1 = θ̇2
  EXPECT_NEAR(z.ds[2], z.ds[3], 1e-15);
}

}  // namespace
}  // namespace wheelgait
