// Tests of the first-return sweeps of Figs. 3 and 4 (analysis.h, sweep.cc).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#include "wheelgait/analysis.h"

namespace wheelgait {
namespace {

ReturnMap fig3_map(LiftOffPolicy lift_off = LiftOffPolicy::kFail) {
  SimulationOptions sim;
  sim.early_contact = EarlyContactPolicy::kFail;  // the paper's condition (iii)
  sim.lift_off = lift_off;
  return ReturnMap(Model(Parameters{}), sim);
}

// Every field of every point, as exact hexadecimal floats.
std::string bytes(const std::vector<SweepPoint>& points) {
  std::string out;
  char line[512];
  for (const SweepPoint& p : points) {
    std::snprintf(line, sizeof line, "%a %a %d %d %a %a %a %a\n", p.dtheta1_first, p.T_set,
                  static_cast<int>(p.outcome), p.early_contact ? 1 : 0, p.dtheta1_second,
                  p.difference, p.period, p.fz_min);
    out += line;
  }
  return out;
}

TEST(Sweep, SameBytesOnOneAndTwoThreads) {
  const ReturnMap map = fig3_map();
  SweepGrid grid{{1.05, 1.35, 7}, {0.95, 1.25, 9}};
  ThreadPool one(1), two(2);
  std::size_t calls = 0, last = 0;
  const std::vector<SweepPoint> a = sweep_first_return(map, grid, one);
  const std::vector<SweepPoint> b =
      sweep_first_return(map, grid, two, [&](std::size_t done, std::size_t total) {
        ++calls;
        EXPECT_EQ(total, 63u);
        EXPECT_GT(done, last);  // serialized and increasing
        last = done;
      });
  ASSERT_EQ(a.size(), 63u);
  EXPECT_EQ(bytes(a), bytes(b));
  EXPECT_EQ(calls, 63u);
  EXPECT_EQ(last, 63u);
  // Row-major: index i * n_T + j.
  EXPECT_DOUBLE_EQ(a[2 * 9 + 4].dtheta1_first, 1.15);
  EXPECT_DOUBLE_EQ(a[2 * 9 + 4].T_set, 1.10);
  // The grid mixes outcomes, so the comparison is not between two empty maps.
  int walking = 0, failed = 0;
  for (const SweepPoint& p : a) (p.outcome == Outcome::kImpact ? walking : failed)++;
  EXPECT_GT(walking, 0);
  EXPECT_GT(failed, 0);
}

// Fig. 4 at θ̇⁻ = 1.5 (θ̇1^(1) = 1.175852) against SPEC.md vector 5.
TEST(Sweep, FigureFourLineMatchesVector5) {
  const double first = paper_start_post_impact(Model(Parameters{}), 1.5)[2];
  ThreadPool pool(2);
  SweepGrid grid{{first, first, 1}, {1.07, 1.18, 12}};  // steps of 0.01
  const std::vector<SweepPoint> line = sweep_first_return(fig3_map(), grid, pool);
  ASSERT_EQ(line.size(), 12u);
  EXPECT_NEAR(line[0].dtheta1_first, 1.175852, 1e-6);
  EXPECT_EQ(line[0].outcome, Outcome::kLiftOff);  // 1.07 < 1.0766
  EXPECT_TRUE(std::isnan(line[0].difference));
  for (int j = 1; j <= 10; ++j) EXPECT_EQ(line[j].outcome, Outcome::kImpact) << line[j].T_set;
  EXPECT_EQ(line[11].outcome, Outcome::kEarlyContact);  // 1.18 > 1.17028
  EXPECT_TRUE(line[11].early_contact);
  // The difference changes sign at T_set* = 1.1284205476 (vector 2), between 1.12 and 1.13.
  EXPECT_LT(line[5].difference * line[6].difference, 0);
  EXPECT_NEAR(line[5].dtheta1_second - line[5].dtheta1_first, line[5].difference, 1e-15);
  // With the lift-off check off (the tip held as a pin) the walker falls back below 0.98932.
  const std::vector<SweepPoint> pinned = sweep_first_return(
      fig3_map(LiftOffPolicy::kIgnore), {{first, first, 1}, {0.98, 1.0, 2}}, pool);
  EXPECT_EQ(pinned[0].outcome, Outcome::kFall);
  EXPECT_EQ(pinned[1].outcome, Outcome::kImpact);
}

TEST(Sweep, RejectsBadGrids) {
  ThreadPool pool(1);
  EXPECT_THROW(sweep_first_return(fig3_map(), {{1.0, 1.2, 0}, {1.0, 1.2, 3}}, pool),
               std::invalid_argument);
  EXPECT_THROW(sweep_first_return(fig3_map(), {{1.0, 1.2, 2}, {-1.0, 1.2, 3}}, pool),
               std::invalid_argument);
  EXPECT_THROW(sweep_first_return(fig3_map(), {{std::nan(""), 1.2, 2}, {1.0, 1.2, 3}}, pool),
               std::invalid_argument);
  EXPECT_DOUBLE_EQ((SweepAxis{1.0, 2.0, 5}).value(4), 2.0);
  EXPECT_DOUBLE_EQ((SweepAxis{1.0, 2.0, 1}).value(0), 1.0);
}

// The message names the bound that is not finite, with its value (issue 17, finding 12).
TEST(Sweep, NamesTheNonFiniteBound) {
  const auto message = [](const SweepGrid& grid) {
    try {
      grid.validate();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(message({{0.0, inf, 2}, {1.0, 1.2, 3}}),
            "invalid dtheta1_first.max = inf: must be finite");
  EXPECT_EQ(message({{-inf, 1.0, 2}, {1.0, 1.2, 3}}),
            "invalid dtheta1_first.min = -inf: must be finite");
  EXPECT_EQ(message({{0.0, 1.0, 2}, {1.0, inf, 3}}), "invalid T_set.max = inf: must be finite");
  EXPECT_EQ(message({{0.0, 1.0, 0}, {1.0, 1.2, 3}}), "invalid dtheta1_first.n = 0: must be >= 1");
}

}  // namespace
}  // namespace wheelgait
