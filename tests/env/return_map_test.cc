// Tests of the post-impact return map P and the paper's one-dimensional map (analysis.h).
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "wheelgait/analysis.h"

namespace wheelgait {
namespace {

constexpr double kTsetStar = 1.1284205476;  // SPEC.md vector 2

ReturnMap table_map(EarlyContactPolicy early = EarlyContactPolicy::kImpact) {
  SimulationOptions sim;
  sim.early_contact = early;
  return ReturnMap(Model(Parameters{}), sim);
}

TEST(Section, RoundTripKeepsThetaTwoMinusThetaOne) {
  const SectionState x(-0.3, 1.2, 0.4);
  const State s = from_section(x);
  EXPECT_DOUBLE_EQ(s[0], -0.3);
  EXPECT_DOUBLE_EQ(s[1], 0.3);
  EXPECT_DOUBLE_EQ(s[2], 1.2);
  EXPECT_DOUBLE_EQ(s[3], 0.4);
  EXPECT_EQ(to_section(s), x);
}

TEST(PaperStart, MatchesSpecVector1) {
  const State post = paper_start_post_impact(Model(Parameters{}), 1.5);
  EXPECT_NEAR(post[0], -0.25, 1e-15);  // θ1⁺ = -α/2
  EXPECT_NEAR(post[1], 0.25, 1e-15);
  EXPECT_NEAR(post[2], 1.175851750, 1e-9);
  EXPECT_NEAR(post[3], 0.563813983, 1e-9);
  EXPECT_THROW(paper_start_post_impact(Model(Parameters{}), std::nan("")), std::invalid_argument);
}

TEST(ReturnMap, IteratesComposeAndMatchStrides) {
  const ReturnMap map = table_map();
  const SectionState x0 = to_section(paper_start_post_impact(map.model(), 1.5));
  const MapResult one = map.apply(x0, kTsetStar);
  ASSERT_TRUE(one.ok);
  const MapResult two = map.apply(x0, kTsetStar, 2);
  ASSERT_TRUE(two.ok);
  ASSERT_EQ(two.strides.size(), 2u);
  const MapResult again = map.apply(one.x, kTsetStar);
  ASSERT_TRUE(again.ok);
  EXPECT_EQ(two.x, again.x);  // same strides, same bits
  // After every impact θ2 = -θ1 (the section drops nothing).
  EXPECT_NEAR(one.strides[0].post[1], -one.strides[0].post[0], 1e-14);
  // At T_set* the fixed point returns to itself (vector 2), to the integration accuracy.
  EXPECT_LT((one.x - x0).lpNorm<Eigen::Infinity>(), 1e-9);
  EXPECT_NEAR(one.strides[0].diagnostics.period, 1.228447, 1e-6);
}

TEST(ReturnMap, PaperMapIsTheSectionMapThroughEq20) {
  // With the control completed the landing is an Eq. (20) state: P(x0) must equal the impact of
  // Eq. (20) at the returned θ̇⁻ (two computations of the same post-impact state).
  const ReturnMap map = table_map();
  const double T_set = 1.12;
  std::vector<StrideResult> strides;
  const std::optional<double> next = map.paper_map(1.5, T_set, 1, &strides);
  ASSERT_TRUE(next.has_value());
  ASSERT_EQ(strides.size(), 1u);
  EXPECT_FALSE(strides[0].diagnostics.early_contact);
  EXPECT_NEAR(strides[0].end[2], strides[0].end[3], 1e-9);  // hip locked: θ̇1 = θ̇2
  EXPECT_NEAR(strides[0].end[0], 0.25, 1e-9);               // θ1⁻ = α/2
  const State via_eq20 = paper_start_post_impact(map.model(), *next);
  EXPECT_LT((via_eq20 - strides[0].post).lpNorm<Eigen::Infinity>(), 1e-9);
}

TEST(ReturnMap, ReportsFailuresAndEarlyContactPolicy) {
  const ReturnMap map = table_map();
  const SectionState x0 = to_section(paper_start_post_impact(map.model(), 1.5));
  // Vector 5: below T_set ≈ 1.0766 the stance tip lifts off.
  const MapResult low = map.apply(x0, 1.0);
  EXPECT_FALSE(low.ok);
  EXPECT_EQ(low.failed_stride, 1);
  EXPECT_EQ(low.outcome, Outcome::kLiftOff);
  EXPECT_FALSE(map.paper_map(1.5, 1.0).has_value());
  // Above T_set ≈ 1.17028 the contact is early: an impact by default, a failure under kFail.
  const MapResult early = map.apply(x0, 1.2);
  ASSERT_TRUE(early.ok);
  EXPECT_TRUE(early.strides[0].diagnostics.early_contact);
  const MapResult failed = table_map(EarlyContactPolicy::kFail).apply(x0, 1.2);
  EXPECT_FALSE(failed.ok);
  EXPECT_EQ(failed.outcome, Outcome::kEarlyContact);
}

TEST(ReturnMap, RejectsBadArguments) {
  const ReturnMap map = table_map();
  const SectionState x0(-0.25, 1.17, 0.56);
  EXPECT_THROW(map.apply(x0, kTsetStar, 0), std::invalid_argument);
  EXPECT_THROW(map.apply(x0, 0.0), std::invalid_argument);
  EXPECT_THROW(map.apply(x0, std::nan("")), std::invalid_argument);
  EXPECT_THROW(map.apply(SectionState(std::nan(""), 1, 0), kTsetStar), std::invalid_argument);
  SimulationOptions bad;
  bad.rtol = -1;
  EXPECT_THROW(ReturnMap(Model(Parameters{}), bad), std::invalid_argument);
}

}  // namespace
}  // namespace wheelgait
