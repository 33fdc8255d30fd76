// Tests of `wheelgait rollout` (rollout_command.cc, options.cc) through the built program.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <random>
#include <regex>
#include <string>
#include <vector>

#include "cli/options.h"
#include "run_cli.h"

namespace {

using wheelgait::testing::Output;
using wheelgait::testing::run;

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  size_t start = 0;
  for (size_t end; (end = text.find('\n', start)) != std::string::npos; start = end + 1)
    out.push_back(text.substr(start, end - start));
  return out;
}

// The number after "key": in a one-line JSON object.
double number(const std::string& line, const std::string& key) {
  const std::regex re("\"" + key + "\": (-?[0-9.eE+-]+)");
  std::smatch m;
  if (!std::regex_search(line, m, re)) return std::nan("");
  return std::stod(m[1]);
}

std::string text(const std::string& line, const std::string& key) {
  const std::regex re("\"" + key + "\": \"?([a-z_]+)");
  std::smatch m;
  return std::regex_search(line, m, re) ? std::string(m[1]) : "";
}

// The table's numbers go through append_fixed, which must print printf's characters: random
// values over 600 decades and the special ones, at the widths and precisions the table takes
// and beyond (printf's own fallback for the longest).
TEST(RolloutCommand, AppendFixedPrintsPrintfsCharacters) {
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> mantissa(-10.0, 10.0), decade(-300.0, 300.0);
  std::vector<double> values = {0.0,
                                -0.0,
                                0.5,
                                -0.5,
                                0.125,
                                2.5,
                                1e300,
                                -1e300,
                                1e-300,
                                std::numeric_limits<double>::infinity(),
                                -std::numeric_limits<double>::infinity(),
                                std::numeric_limits<double>::quiet_NaN(),
                                -std::numeric_limits<double>::quiet_NaN(),
                                std::numeric_limits<double>::max(),
                                std::numeric_limits<double>::denorm_min()};
  for (int i = 0; i < 20000; ++i)
    values.push_back(mantissa(rng) * std::pow(10.0, decade(rng) / 100));
  for (int i = 0; i < 2000; ++i) values.push_back(mantissa(rng) * std::pow(10.0, decade(rng)));
  int differ = 0;
  for (double v : values) {
    for (int precision : {0, 4, 6, 7, 12}) {
      for (int width : {1, 9, 11}) {
        std::string got;
        wheelgait::cli::append_fixed(&got, v, width, precision);
        std::vector<char> want(std::snprintf(nullptr, 0, "%*.*f", width, precision, v) + 1);
        std::snprintf(want.data(), want.size(), "%*.*f", width, precision, v);
        if (got != want.data()) {
          ++differ;
          ADD_FAILURE() << got << " != " << want.data();
          if (differ > 5) return;
        }
      }
    }
  }
  EXPECT_EQ(differ, 0);
}

TEST(RolloutCommand, Vector3DriftsAndFailsInStride10) {
  const Output r =
      run("rollout --phi 0.05 --alpha 0.5 --tset 1.12842 --dtheta-minus 1.5 "
          "--strides 20 --json --refine-extremes");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto rows = lines(r.out);
  ASSERT_EQ(rows.size(), 10u);
  EXPECT_EQ(number(rows[0], "stride"), 1);
  EXPECT_NEAR(number(rows[0], "dtheta1"), 1.175852, 2e-6);
  EXPECT_NEAR(number(rows[0], "theta1"), -0.25, 1e-12);
  EXPECT_NEAR(number(rows[0], "theta2"), 0.25, 1e-12);
  EXPECT_NEAR(number(rows[0], "period"), 1.228448, 1e-6);
  EXPECT_NEAR(number(rows[0], "fz_min"), 1.7061, 1e-4);
  EXPECT_NEAR(number(rows[0], "u_max"), 5.2454, 1e-4);
  EXPECT_EQ(text(rows[0], "early_contact"), "false");
  double previous = 0;
  for (int k = 0; k < 9; ++k) {
    EXPECT_EQ(text(rows[k], "outcome"), "impact") << rows[k];
    const double drift = std::abs(number(rows[k], "dtheta1") - 1.175852);
    if (k >= 3) {
      EXPECT_GT(drift, 3 * previous);
    }
    previous = drift;
  }
  EXPECT_EQ(text(rows[9], "outcome"), "lift_off");
  EXPECT_EQ(number(rows[9], "stride"), 10);
  EXPECT_NEAR(number(rows[9], "period"), 2.122, 1e-3);
}

TEST(RolloutCommand, ExtremesComeFromTheSamplesUnlessRefined) {
  // Diagnostics by need (issue 18): by default max |u|, |Fx/Fz| and Fz are the vertices of the
  // parabolas through the samples; --refine-extremes locates them. No outcome, state or Fz
  // minimum depends on it (the Fz minima are always located).
  const std::string cmd = "rollout --tset 1.12842 --dtheta-minus 1.5 --strides 3 --json";
  const Output sampled = run(cmd), refined = run(cmd + " --refine-extremes"),
               old_flag = run(cmd + " --sampled-extremes");
  ASSERT_EQ(sampled.status, 0) << sampled.out;
  ASSERT_EQ(refined.status, 0) << refined.out;
  EXPECT_EQ(old_flag.out, sampled.out);
  const auto a = lines(sampled.out), b = lines(refined.out);
  ASSERT_EQ(a.size(), 3u);
  ASSERT_EQ(b.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    for (const char* key : {"period", "theta1", "theta2", "dtheta1", "dtheta2", "fz_min"})
      EXPECT_EQ(number(a[k], key), number(b[k], key)) << key;
    for (const char* key : {"u_max", "fx_fz_max", "fz_max"}) {
      const double located = number(b[k], key), estimated = number(a[k], key);
      EXPECT_NEAR(estimated, located, 2e-3 * std::abs(located)) << key;
    }
  }
  // The located maxima take Brent searches: they cost evaluations.
  EXPECT_GT(number(b[0], "rhs_evaluations"), number(a[0], "rhs_evaluations") + 20);
  const Output both = run(cmd + " --refine-extremes --sampled-extremes");
  EXPECT_EQ(both.status, 2);
  EXPECT_NE(both.out.find("contradict"), std::string::npos) << both.out;
}

TEST(RolloutCommand, PostImpactStartWithNegativeValues) {
  const Output r = run("rollout --state=-0.25,0.25,1.17585175,0.563813983 --strides 1 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NEAR(number(r.out, "dtheta1"), 1.175852, 1e-5);
  const Output spaced = run("rollout --state -0.25,0.25,1.17585175,0.563813983 --strides 1 --json");
  EXPECT_EQ(spaced.out, r.out);
}

TEST(RolloutCommand, TableAndTraceAndPolicies) {
  const std::string csv = std::string(WHEELGAIT_BINARY_DIR) + "/rollout_test_trace.csv";
  const Output r = run("rollout --strides 2 --trace " + csv + " --trace-interval 0.05");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("stride  outcome"), std::string::npos);
  EXPECT_EQ(lines(r.out).size(), 3u);
  std::ifstream in(csv);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, "time,stride,x,z,theta1,theta2,dx,dz,dtheta1,dtheta2,u,Fx,Fz");
  int rows = 0;
  for (std::string line; std::getline(in, line);) ++rows;
  EXPECT_NEAR(rows, 2 * 1.2284 / 0.05, 3);
  // The policies of SPEC.md change the outcome of a too-fast hip stroke.
  EXPECT_EQ(text(run("rollout --tset 0.95 --strides 1 --json").out, "outcome"), "lift_off");
  EXPECT_EQ(text(run("rollout --tset 0.95 --strides 1 --json --lift-off ignore").out, "outcome"),
            "fall");
  EXPECT_EQ(text(run("rollout --tset 1.25 --strides 1 --json").out, "outcome"), "impact");
  EXPECT_EQ(text(run("rollout --tset 1.25 --strides 1 --json --early-contact fail").out, "outcome"),
            "early_contact");
}

TEST(RolloutCommand, BadOptionsAreOneLineErrorsWithExitCode2) {
  for (const char* args :
       {"rollout --phi abc", "rollout --bogus 1", "rollout --alpha 4", "rollout --mH -1",
        "rollout --state 1,2,3", "rollout --gait hop", "rollout --strides -3", "rollout --tset",
        "rollout --lift-off maybe", "frobnicate", ""}) {
    const Output r = run(args);
    EXPECT_EQ(r.status, 2) << args << ": " << r.out;
    EXPECT_EQ(lines(r.out).size(), 1u) << args << ": " << r.out;
    EXPECT_NE(r.out.find("error"), std::string::npos) << args;
  }
  const Output alpha = run("rollout --alpha 4");
  EXPECT_NE(alpha.out.find("alpha = 4"), std::string::npos) << alpha.out;
  EXPECT_EQ(run("rollout --help").status, 0);
  EXPECT_NE(run("--help").out.find("rollout"), std::string::npos);
}

}  // namespace
