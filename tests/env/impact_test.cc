// Tests of the impact map (impact.cc): SPEC vector 1, the swing-tip constraint, angular momentum
// about the landing tip, the leg exchange and the rear-leg take-off check.
#include "wheelgait/impact.h"

#include <gtest/gtest.h>

#include <cmath>

namespace wheelgait {
namespace {

// Angular momentum of the three point masses about point P (planar, counter-clockwise positive
// with X downhill and Z up: H = Σ m (X Ż - Z Ẋ) about P, sign irrelevant to conservation).
double angular_momentum(const Model& model, const Vec4& q, const Vec4& dq, const Vec2& P) {
  const Parameters& p = model.parameters();
  const double e = 1e-6;
  const Vec4 qp = q + e * dq, qm = q - e * dq;
  double H = 0;
  auto add = [&](double m, Vec2 (Model::*pos)(const Vec4&) const) {
    const Vec2 x = (model.*pos)(q)-P;
    const Vec2 v = ((model.*pos)(qp) - (model.*pos)(qm)) / (2 * e);
    H += m * (x[0] * v[1] - x[1] * v[0]);
  };
  add(p.m_H, &Model::hip);
  add(p.m_L, &Model::stance_mass);
  add(p.m_L, &Model::swing_mass);
  return H;
}

TEST(Impact, Vector1HipLockedImpact) {
  Parameters p;
  p.alpha = 0.5;
  const Model model(p);
  const ImpactResult r = apply_impact(model, paper_initial_state(p, 1.5));
  EXPECT_NEAR(r.post[2], 1.175851750, 1e-9);  // paper, Fig. 4 caption: 1.175852
  EXPECT_NEAR(r.post[3], 0.563813983, 1e-9);
  EXPECT_NEAR(r.post[0], -0.25, 1e-15);  // θ1⁺ = θ2⁻ - 2π = -α/2
  EXPECT_NEAR(r.post[1], 0.25, 1e-15);   // θ2⁺ = θ1⁻
  EXPECT_NEAR(r.step_length, 2 * std::sin(0.25), 1e-15);
  EXPECT_TRUE(r.rear_leg_takes_off);
  EXPECT_GT(r.impulse[1], 0);  // the ground pushes up
}

TEST(Impact, LandingTipStopsAndAngularMomentumAboutItIsConserved) {
  Parameters p;
  p.m_H = 1.2;
  p.a = 0.4;
  p.b = 0.55;
  const Model model(p);
  for (double w1 : {0.5, 1.5, 2.5}) {
    for (double w2 : {-1.0, 0.7, 3.0}) {
      const State pre(0.3, 2 * M_PI - 0.3, w1, w2);
      const ImpactResult r = apply_impact(model, pre);
      const Vec4 q = coordinates(pre);
      EXPECT_LT((model.J_I(q) * r.dq_plus).norm(), 1e-13);  // Eq. (7)
      const Vec2 tip = model.swing_tip(q);
      const double H_minus = angular_momentum(model, q, velocities(pre), tip);
      const double H_plus = angular_momentum(model, q, r.dq_plus, tip);
      EXPECT_NEAR(H_plus, H_minus, 1e-9 * (1 + std::abs(H_minus))) << w1 << " " << w2;
      // Eq. (9) against Eq. (6) with the impulse: M (q̇⁺ - q̇⁻) = J_Iᵀ λ_I.
      const Vec4 lhs = model.M(q) * (r.dq_plus - velocities(pre));
      EXPECT_LT((lhs - model.J_I(q).transpose() * r.impulse).norm(), 1e-12);
      // Eq. (11): the rates swap.
      EXPECT_EQ(r.post[2], r.dq_plus[3]);
      EXPECT_EQ(r.post[3], r.dq_plus[2]);
    }
  }
}

TEST(Impact, EnergyIsLostInTheInelasticImpact) {
  const Parameters p;
  const Model model(p);
  const State pre = paper_initial_state(p, 1.5);
  const ImpactResult r = apply_impact(model, pre);
  const Vec4 q = coordinates(pre);
  const double T_minus = model.kinetic_energy(q, velocities(pre));
  const double T_plus = model.kinetic_energy(q, r.dq_plus);
  EXPECT_LT(T_plus, T_minus);
  EXPECT_GT(T_plus, 0.2 * T_minus);
}

TEST(Impact, RearLegThatCannotTakeOffIsFlagged) {
  const Model model{Parameters{}};
  // A pre-impact state whose rear tip would be driven into the ground.
  const ImpactResult r = apply_impact(model, State(0.25, 2 * M_PI - 0.25, 0.0, 1.0));
  EXPECT_LT(r.rear_tip_dz, -0.05);
  EXPECT_FALSE(r.rear_leg_takes_off);
}

TEST(Impact, NormalGaitHasNoTwoPiReset) {
  Parameters p;
  p.gait = Gait::kNormal;
  const Model model(p);
  const State pre = paper_initial_state(p, 1.0);
  EXPECT_EQ(pre[1], -0.25);
  const ImpactResult r = apply_impact(model, pre);
  EXPECT_EQ(r.post[0], -0.25);
  EXPECT_EQ(r.post[1], 0.25);
  EXPECT_NEAR(r.step_length, 2 * std::sin(0.25), 1e-15);
}

}  // namespace
}  // namespace wheelgait
