// Tests of `wheelgait fixed-point` (fixed_point_command.cc) through the built program.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "run_cli.h"

namespace {

using wheelgait::testing::Output;
using wheelgait::testing::run;

// The text right after "key": in a one-line JSON object.
std::string field(const std::string& json, const std::string& key) {
  const size_t at = json.find("\"" + key + "\": ");
  if (at == std::string::npos) return "";
  return json.substr(at + key.size() + 4);
}
double number(const std::string& json, const std::string& key) {
  const std::string rest = field(json, key);
  return rest.empty() ? std::nan("") : std::strtod(rest.c_str(), nullptr);
}
bool starts(const std::string& rest, const std::string& prefix) {
  return rest.rfind(prefix, 0) == 0;
}

TEST(FixedPointCommand, TsetSolveOfTableTwo) {
  const Output r = run("fixed-point --solve tset --dtheta-minus 1.5 --tset 1.12842 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(starts(field(r.out, "converged"), "true"));
  EXPECT_NEAR(number(r.out, "tset"), 1.1284205476, 1e-8);
  EXPECT_LE(number(r.out, "residual"), 1e-12);
  EXPECT_GE(number(r.out, "iterations"), 1);
  EXPECT_TRUE(starts(field(r.out, "orbit"), "[[-0.25, 0.25, 1.17585175"));
  EXPECT_NEAR(std::strtod(field(r.out, "periods").c_str() + 1, nullptr), 1.228447, 1e-6);
  EXPECT_NEAR(std::strtod(field(r.out, "multipliers").c_str() + 2, nullptr), 3.8439, 1e-3);
  EXPECT_NEAR(number(r.out, "multiplier_1d"), 3.8439, 1e-3);
  EXPECT_TRUE(starts(field(r.out, "stable"), "false"));
}

TEST(FixedPointCommand, PeriodTwoOfFigureSeven) {
  const Output r =
      run("fixed-point --alpha 0.55 --tset 1.08752 --dtheta-minus 1.76674 --settle 50 --period 2 "
          "--json");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(starts(field(r.out, "converged"), "true"));
  EXPECT_EQ(number(r.out, "period"), 2);
  EXPECT_NE(r.out.find("1.38775496"), std::string::npos) << r.out;  // θ̇1 of one state
  EXPECT_NE(r.out.find("1.37537213"), std::string::npos) << r.out;  // θ̇1 of the other
  EXPECT_TRUE(starts(field(r.out, "multiplier_1d"), "null"));
  EXPECT_TRUE(starts(field(r.out, "stable"), "true"));
  EXPECT_LT(number(r.out, "spectral_radius"), 0.2);
}

TEST(FixedPointCommand, PoorGuessExitsOneWithTheReason) {
  const Output r = run("fixed-point --guess -0.25,3,0 --json");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(starts(field(r.out, "converged"), "false"));
  EXPECT_TRUE(starts(field(r.out, "status"), "\"map_failed\""));
  EXPECT_TRUE(starts(field(r.out, "residual"), "null"));  // infinite
  EXPECT_NE(r.out.find("lift_off"), std::string::npos);
  const Output text = run("fixed-point --guess -0.25,3,0");
  EXPECT_EQ(text.status, 1);
  EXPECT_NE(text.out.find("map_failed"), std::string::npos) << text.out;
}

TEST(FixedPointCommand, BadOptionsAreUsageErrors) {
  EXPECT_EQ(run("fixed-point --solve foo").status, 2);
  EXPECT_EQ(run("fixed-point --period 0").status, 2);
  EXPECT_EQ(run("fixed-point --guess 1,2").status, 2);
  EXPECT_EQ(run("fixed-point --solve tset --guess -0.25,1.1,0.5").status, 2);
  EXPECT_EQ(run("fixed-point --fd-step 0").status, 2);
  const Output help = run("fixed-point --help");
  EXPECT_EQ(help.status, 0);
  EXPECT_NE(help.out.find("--solve"), std::string::npos);
}

}  // namespace
