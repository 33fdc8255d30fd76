// Tests of the model (model.cc): M symmetric positive definite; M and h equal to those derived
// from the kinetic and potential energy by finite differences; J_I the swing tip's Jacobian; the
// stance energy the total energy but for a constant, whose change along a stride is the hip work.
#include "wheelgait/model.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <random>

#include "wheelgait/impact.h"
#include "wheelgait/stride.h"

namespace wheelgait {
namespace {

TEST(Model, InertiaMatrixIsSymmetricPositiveDefiniteOverAGrid) {
  const Model model{Parameters{}};
  for (double theta1 = -M_PI; theta1 <= M_PI; theta1 += M_PI / 12) {
    for (double theta2 = -M_PI; theta2 <= 3 * M_PI; theta2 += M_PI / 12) {
      const Mat4 M = model.M(Vec4(0.3, 0, theta1, theta2));
      EXPECT_LT((M - M.transpose()).norm(), 1e-15);
      const Eigen::SelfAdjointEigenSolver<Mat4> eig(M);
      EXPECT_GT(eig.eigenvalues().minCoeff(), 1e-3) << theta1 << " " << theta2;
    }
  }
}

// Lagrangian L = T - V; the equations of motion M q̈ + h = 0 (no input) follow from
// d/dt ∂L/∂q̇ - ∂L/∂q = 0, with ∂²T/∂q̇² = M and h = (∂M/∂q · q̇) q̇ - ∂T/∂q + ∂V/∂q.
TEST(Model, MatchesTheLagrangianByFiniteDifferences) {
  Parameters p;
  p.m_H = 1.3;
  p.m_L = 0.4;
  p.a = 0.45;
  p.b = 0.6;
  p.phi = 0.07;
  const Model model(p);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> angle(-3, 3), rate(-2, 2);
  const double e = 1e-5;
  for (int trial = 0; trial < 20; ++trial) {
    const Vec4 q(angle(rng), angle(rng), angle(rng), angle(rng));
    const Vec4 dq(rate(rng), rate(rng), rate(rng), rate(rng));
    auto T = [&](const Vec4& qq, const Vec4& vv) { return model.kinetic_energy(qq, vv); };
    // M_ij = ∂²T/∂q̇_i∂q̇_j: T is quadratic in q̇, so central differences with a large step are
    // exact up to round-off.
    const double ev = 0.1;
    Mat4 M_fd;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        Vec4 pp = dq, pm = dq, mp = dq, mm = dq;
        pp[i] += ev, pp[j] += ev;
        pm[i] += ev, pm[j] -= ev;
        mp[i] -= ev, mp[j] += ev;
        mm[i] -= ev, mm[j] -= ev;
        M_fd(i, j) = (T(q, pp) - T(q, pm) - T(q, mp) + T(q, mm)) / (4 * ev * ev);
      }
    EXPECT_LT((M_fd - model.M(q)).norm(), 1e-12);
    // h = Ṁ q̇ - ∂T/∂q + ∂V/∂q, Ṁ = Σ_k ∂M/∂q_k q̇_k.
    Mat4 M_dot = Mat4::Zero();
    Vec4 dT_dq, dV_dq;
    for (int k = 0; k < 4; ++k) {
      Vec4 qp = q, qm = q;
      qp[k] += e;
      qm[k] -= e;
      M_dot += (model.M(qp) - model.M(qm)) / (2 * e) * dq[k];
      dT_dq[k] = (T(qp, dq) - T(qm, dq)) / (2 * e);
      dV_dq[k] = (model.potential_energy(qp) - model.potential_energy(qm)) / (2 * e);
    }
    const Vec4 h_fd = M_dot * dq - dT_dq + dV_dq;
    EXPECT_LT((h_fd - model.h(q, dq)).norm(), 1e-7) << "trial " << trial;
  }
}

TEST(Model, SwingTipJacobianIsTheDerivativeOfTheSwingTip) {
  const Model model{Parameters{}};
  const Vec4 q(0.2, 0.1, -0.3, 2.9);
  const double e = 1e-6;
  Mat24 J_fd;
  for (int k = 0; k < 4; ++k) {
    Vec4 qp = q, qm = q;
    qp[k] += e;
    qm[k] -= e;
    J_fd.col(k) = (model.swing_tip(qp) - model.swing_tip(qm)) / (2 * e);
  }
  EXPECT_LT((J_fd - model.J_I(q)).norm(), 1e-9);  // Eq. (8)
  Mat24 J_c;
  J_c << 1, 0, 0, 0, 0, 1, 0, 0;
  EXPECT_EQ(Model::J_c(), J_c);              // Eq. (3)
  EXPECT_EQ(Model::S(), Vec4(0, 0, 1, -1));  // Eq. (2)
}

TEST(Model, KinematicsFollowTheConventions) {
  const Model model{Parameters{}};
  // Eq. (20) posture: the swing tip on the ground, a step of 2 r sin(α/2) ahead.
  const Vec4 q(0, 0, 0.25, 2 * M_PI - 0.25);
  EXPECT_NEAR(model.hip(q)[0], std::sin(0.25), 1e-15);
  EXPECT_NEAR(model.hip(q)[1], std::cos(0.25), 1e-15);
  EXPECT_NEAR(model.swing_tip(q)[0], 2 * std::sin(0.25), 1e-15);
  EXPECT_NEAR(model.swing_tip(q)[1], 0, 1e-15);
  EXPECT_NEAR(model.stance_mass(q)[1], 0.5 * std::cos(0.25), 1e-15);
  EXPECT_NEAR((model.swing_mass(q) - model.hip(q)).norm(), 0.5, 1e-15);
  EXPECT_NEAR(model.m2(), 1.5 * 1.0 + 0.5 * 0.5, 1e-15);  // m2 = m1 r + m_L a
}

TEST(Model, BadParametersThrow) {
  Parameters p;
  p.b = -0.1;
  EXPECT_THROW(Model{p}, std::invalid_argument);
}

TEST(Model, StanceEnergyIsTheEnergyButForAConstant) {
  // E = ½ θ̇ᵀ M_θθ θ̇ + m2 g cos(θ1 + φ) - m_L b g cos(θ2 + φ) against kinetic_energy +
  // potential_energy at the tip (0, 0) and rest: one constant for 1000 seeded states (angles in
  // ±7 rad, rates in ±4 rad/s), on Table II and on other parameters. Measured: the constant is 0
  // and -3.6e-15 (round-off: it is 0), the states' deviation from it 7.1e-15 and 1.8e-14.
  Parameters other;
  other.m_H = 1.3;
  other.m_L = 0.4;
  other.a = 0.45;
  other.b = 0.6;
  other.phi = 0.07;
  for (const Parameters& p : {Parameters{}, other}) {
    const Model model(p);
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> angle(-7, 7), rate(-4, 4);
    const State s0(0.1, -0.2, 0.3, 0.4);
    const double offset =
        model.stance_energy(s0) - (model.kinetic_energy(coordinates(s0), velocities(s0)) +
                                   model.potential_energy(coordinates(s0)));
    double worst = 0;
    for (int trial = 0; trial < 1000; ++trial) {
      const State s(angle(rng), angle(rng), rate(rng), rate(rng));
      const double total = model.kinetic_energy(coordinates(s), velocities(s)) +
                           model.potential_energy(coordinates(s));
      const double d = model.stance_energy(s) - total - offset;
      worst = std::max(worst, std::abs(d));
      EXPECT_NEAR(d, 0, 1e-12) << trial;
    }
    EXPECT_NEAR(offset, 0, 1e-13);  // the constant is 0: both put the tip at height 0
    EXPECT_LT(worst, 1e-12);
  }
}

TEST(Model, StanceEnergyChangesByTheHipWork) {
  // dE/dt = u ẏ (λ does no work on the pinned tip): along a Table II stride on the full model at
  // 1e-12, under a residual torque of 0.3 N·m from 0.2 s on, advanced in 0.05 s steps, E - E(start)
  // is the hip work the walker integrates at every advance's end and at the impact. Measured: 25
  // advances, the work up to 6.9 J, E - E(start) - W within 1.5e-14 (bound 1e-12).
  Parameters p;
  p.T_set = 1.1284205476;
  const Model model(p);
  SimulationOptions o;
  o.rtol = o.atol = 1e-12;
  o.path = IntegrationPath::kFull;
  Walker walker(model, o);
  const State post = apply_impact(model, paper_initial_state(p, 1.5)).post;
  walker.begin_stride(post);
  const double e0 = model.stance_energy(post);
  double worst = 0, largest_work = 0;
  int k = 0;
  bool done = false;
  while (!done && k < 100) {
    done = walker.advance(0.05, k >= 4 ? 0.3 : 0.0);
    ++k;
    const State s = done ? walker.result().end : walker.state();
    const double work = done ? walker.result().diagnostics.hip_work : walker.hip_work();
    const double d = model.stance_energy(s) - e0 - work;
    worst = std::max(worst, std::abs(d));
    largest_work = std::max(largest_work, std::abs(work));
    EXPECT_NEAR(d, 0, 1e-12) << "t " << walker.phase_time();
  }
  ASSERT_TRUE(done);
  EXPECT_EQ(walker.result().outcome, Outcome::kImpact);
  EXPECT_GT(k, 15);
  EXPECT_GT(largest_work, 0.1);  // the balance is of a real amount of work
  EXPECT_LT(worst, 1e-12);
}

}  // namespace
}  // namespace wheelgait
