// Tests of `wheelgait sweep` (sweep_command.cc) through the built program.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "run_cli.h"

namespace {

using wheelgait::testing::Output;
using wheelgait::testing::run;

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

const std::string kGrid =
    "sweep --dtheta1-min 1.05 --dtheta1-max 1.35 --dtheta1-n 6 --tset-min 0.95 --tset-max 1.25 "
    "--tset-n 7 --no-progress";

TEST(SweepCommand, CsvIsTheSameOnOneAndTwoThreads) {
  const std::string dir = WHEELGAIT_BINARY_DIR;
  const std::string one = dir + "/sweep_command_test_1.csv",
                    two = dir + "/sweep_command_test_2.csv";
  const Output a = run(kGrid + " --threads 1 --out " + one);
  const Output b = run(kGrid + " --threads 2 --out " + two);
  ASSERT_EQ(a.status, 0) << a.out;
  ASSERT_EQ(b.status, 0) << b.out;
  const std::string csv = slurp(one);
  EXPECT_EQ(csv, slurp(two));
  EXPECT_EQ(
      csv.rfind("dtheta1_1,tset,outcome,early_contact,dtheta1_2,difference,period,fz_min\n", 0),
      0u);
  int rows = 0;
  for (char c : csv) rows += c == '\n';
  EXPECT_EQ(rows, 1 + 42);
  EXPECT_NE(a.out.find("42 points (6 x 7) on 1 threads"), std::string::npos) << a.out;
  EXPECT_NE(csv.find(",impact,"), std::string::npos);
  EXPECT_NE(csv.find(",lift_off,"), std::string::npos);
  std::remove(one.c_str());
  std::remove(two.c_str());
}

TEST(SweepCommand, FigureFourLineCountsOutcomes) {
  // θ̇⁻ = 1.5 (vector 5): T_set = 1.00, 1.05 lift off; 1.10, 1.15 walk; 1.20, 1.25 land early.
  const Output r = run(
      "sweep --dtheta-minus 1.5 --tset-min 1.0 --tset-max 1.25 --tset-n 6 --no-progress --json");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("\"points\": 6"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("\"impact\": 2, \"early_contact\": 2, \"lift_off\": 2"), std::string::npos)
      << r.out;
  // With early contacts as impacts (flagged), they walk.
  const Output impact =
      run("sweep --dtheta-minus 1.5 --tset-min 1.0 --tset-max 1.25 --tset-n 6 --no-progress --json "
          "--early-contact impact");
  EXPECT_NE(impact.out.find("\"impact\": 4, \"early_contact\": 0"), std::string::npos)
      << impact.out;
  EXPECT_NE(impact.out.find("\"impact_with_early_contact\": 2"), std::string::npos) << impact.out;
}

TEST(SweepCommand, BadOptionsAreUsageErrors) {
  EXPECT_EQ(run("sweep --tset-n 0 --no-progress").status, 2);
  EXPECT_EQ(run("sweep --threads 0 --no-progress").status, 2);
  EXPECT_EQ(run("sweep --dtheta-minus 1.5 --dtheta1-n 3 --no-progress").status, 2);
  EXPECT_EQ(run("sweep --tset-min -1 --no-progress").status, 2);
  EXPECT_EQ(run("sweep --out /nonexistent-dir/x.csv --tset-n 1 --dtheta1-n 1").status, 2);
}

}  // namespace
