// Tests of the environment configuration and specs (env/src/env_config.cc).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "env_test_util.h"
#include "wheelgait/environment.h"

namespace wheelgait {
namespace {

using namespace wheelgait::testing;

TEST(EnvConfigTest, ValidateNamesTheValue) {
  EnvConfig c;
  EXPECT_NO_THROW(c.validate());
  auto message = [](EnvConfig bad) -> std::string {
    try {
      bad.validate();
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EnvConfig c1 = c;
  c1.dt = 0.5;
  EXPECT_NE(message(c1).find("dt = 0.5"), std::string::npos) << message(c1);
  EnvConfig c2 = c;
  c2.u_max = 0;
  EXPECT_NE(message(c2).find("u_max = 0"), std::string::npos);
  c2.u_max = 196.19;  // 10 (m_H + 2 m_L) g (a + b) = 196.2 N·m for Table I
  EXPECT_EQ(message(c2), "");
  c2.u_max = 1e6;
  EXPECT_NE(message(c2).find("u_max = 1000000"), std::string::npos) << message(c2);
  EnvConfig c3 = c;
  c3.alpha_bounds = {0.2, 3.5};
  EXPECT_NE(message(c3).find("alpha_bounds.high = 3.5"), std::string::npos);
  EnvConfig c4 = c;
  c4.randomization.m_H = Range{-0.5, 1.0};
  EXPECT_NE(message(c4).find("m_H = -0.5"), std::string::npos) << message(c4);
  EnvConfig c5 = c;
  c5.sim.record_interval = 0.01;
  EXPECT_NE(message(c5).find("record_interval"), std::string::npos);
  EnvConfig c6 = c;
  c6.params.alpha = 4;
  EXPECT_NE(message(c6).find("alpha = 4"), std::string::npos);
  EXPECT_THROW(Environment{c1}, std::invalid_argument);
}

TEST(EnvConfigTest, TheZeroDynamicsPathIsRefusedInTickMode) {
  // A residual torque cannot be integrated on the zero dynamics: refused at create, not
  // midway through a batch step.
  EnvConfig c;
  c.mode = ActionMode::kTick;
  c.sim.path = IntegrationPath::kZeroDynamics;
  EXPECT_THROW(
      {
        try {
          c.validate();
        } catch (const std::invalid_argument& e) {
          EXPECT_NE(std::string(e.what()).find("zero_dynamics' in tick mode"), std::string::npos);
          throw;
        }
      },
      std::invalid_argument);
  c.sim.path = IntegrationPath::kAuto;
  EXPECT_NO_THROW(c.validate());
  c.mode = ActionMode::kStride;
  c.sim.path = IntegrationPath::kZeroDynamics;
  EXPECT_NO_THROW(c.validate());
}

TEST(EnvConfigTest, SimulationOptionsThatPinAWorkerAreRefused) {
  // Finding 2: h_max = 1e-6 cost 0.58 s per sub-environment stride; t_max had no upper bound.
  auto message = [](void (*change)(EnvConfig&)) -> std::string {
    EnvConfig c;
    change(c);
    try {
      c.validate();
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(
      message([](EnvConfig& c) { c.sim.h_max = 1e-6; }).find("sim.h_max = 9.9999999999999995e-07"),
      std::string::npos);
  EXPECT_NE(message([](EnvConfig& c) { c.sim.t_max = 1000; }).find("sim.t_max = 1000"),
            std::string::npos);
  EXPECT_NE(message([](EnvConfig& c) { c.sim.rtol = 1e-14; }).find("sim.rtol"), std::string::npos);
  EXPECT_NE(message([](EnvConfig& c) { c.sim.atol = 0.5; }).find("sim.atol = 0.5"),
            std::string::npos);
  EXPECT_NE(message([](EnvConfig& c) { c.params.k_d = 1e7; }).find("k_d = 10000000"),
            std::string::npos);
  EXPECT_NE(message([](EnvConfig& c) { c.sim.max_steps = 10000000; }).find("sim.max_steps"),
            std::string::npos);
  EXPECT_EQ(message([](EnvConfig& c) { c.sim.rtol = c.sim.atol = 1e-11, c.sim.h_max = 1e-4; }), "");
}

TEST(EnvironmentTest, SpecsDeclaredOnce) {
  EnvConfig c;
  c.stride_action_alpha = true;
  const Environment stride(c);
  EXPECT_EQ(stride.action_spec().names, (std::vector<std::string>{"T_set", "alpha"}));
  EXPECT_EQ(stride.action_spec().low, (std::vector<double>{0.5, 0.2}));
  EXPECT_EQ(stride.action_spec().high, (std::vector<double>{2.0, 1.2}));
  EXPECT_EQ(stride.observation_spec().size(), 4u);
  const Environment tick(tick_config());
  EXPECT_EQ(tick.action_spec().names, (std::vector<std::string>{"u_residual"}));
  EXPECT_EQ(tick.action_spec().low[0], -5.0);
  EXPECT_EQ(tick.action_spec().high[0], 5.0);
  EXPECT_EQ(tick.observation_spec().names.back(), "time_since_impact");
  EXPECT_EQ(tick.observation_spec().high.back(), c.sim.t_max);
}

// The default tolerance keeps the reference's stride of failure (SPEC.md vector 3, `wheelgait
// rollout`): the Table II episode with the fixed T_set ends in stride 10 with the lift-off, in
// stride mode and in tick mode with a zero residual (at 1e-6 it ended in stride 11).
TEST(EnvConfigTest, DefaultToleranceFailsInStride10LikeTheReference) {
  for (ActionMode mode : {ActionMode::kStride, ActionMode::kTick}) {
    EnvConfig c;
    c.mode = mode;
    c.params.T_set = kTableII_T_set;
    c.max_strides = 0;
    Environment env(c);
    env.reset(0);
    StepResult r;
    const std::vector<double> action = {mode == ActionMode::kStride ? kTableII_T_set : 0.0};
    for (int k = 0; k < 100000 && !r.info.episode_over(); ++k) r = env.step(action);
    EXPECT_TRUE(r.terminated);
    EXPECT_EQ(r.info.outcome, Outcome::kLiftOff);
    EXPECT_EQ(r.info.strides, 9) << "impacts before the failing stride";
  }
}

}  // namespace
}  // namespace wheelgait
