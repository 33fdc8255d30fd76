// Tests of the RL environment (env/src/environment.cc): modes, rewards, seeds, bounds.
#include "wheelgait/environment.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "env_test_util.h"

namespace wheelgait {
namespace {

using namespace wheelgait::testing;

// SPEC.md vector 1: the Eq. (20) start with θ̇⁻ = 1.5, α = 0.5.
TEST(EnvironmentTest, ResetIsTheEq20Impact) {
  Environment env{EnvConfig{}};
  const std::vector<double> obs = env.reset(7);
  ASSERT_EQ(obs.size(), 4u);
  EXPECT_NEAR(obs[0], -0.25, 1e-15);
  EXPECT_NEAR(obs[1], 0.25, 1e-15);
  EXPECT_NEAR(obs[2], 1.175851750, 1e-9);
  EXPECT_NEAR(obs[3], 0.563813983, 1e-9);
  EXPECT_TRUE(env.running());
  EXPECT_EQ(env.last_info().strides, 0);

  ResetOptions o;
  o.post_impact = State(-0.3, 0.3, 1.2, 0.4);
  EXPECT_EQ(env.reset(1, o), (std::vector<double>{-0.3, 0.3, 1.2, 0.4}));
  ResetOptions faster;
  faster.dtheta_minus = 1.6;
  EXPECT_GT(env.reset(1, faster)[2], obs[2]);
  ResetOptions both = o;
  both.dtheta_minus = 1.6;
  EXPECT_THROW(env.reset(1, both), std::invalid_argument);
  ResetOptions nan;
  nan.dtheta_minus = std::nan("");
  EXPECT_THROW(env.reset(1, nan), std::invalid_argument);
}

TEST(EnvironmentTest, SameSeedSameTrajectoryDifferentSeedsDiffer) {
  for (ActionMode mode : {ActionMode::kStride, ActionMode::kTick}) {
    Environment a(noisy_config(mode)), b(noisy_config(mode)), c(noisy_config(mode));
    const int steps = mode == ActionMode::kTick ? 400 : 12;
    const std::vector<double> ta = trajectory(&a, 42, steps, 5);
    const std::vector<double> tb = trajectory(&b, 42, steps, 5);
    const std::vector<double> tc = trajectory(&c, 43, steps, 5);
    EXPECT_TRUE(same_bytes(ta, tb)) << to_string(mode);
    EXPECT_FALSE(same_bytes(ta, tc)) << to_string(mode);
    ASSERT_FALSE(ta.empty());
    EXPECT_NE(ta[2], tc[2]);  // the start θ̇1 differs with the seed (noise)
  }
}

TEST(EnvironmentTest, RandomizationSampledWithinRanges) {
  Environment env(noisy_config(ActionMode::kStride));
  double phi_min = 1, phi_max = 0;
  for (std::uint64_t seed = 0; seed < 50; ++seed) {
    env.reset(seed);
    const Parameters& p = env.episode_parameters();
    EXPECT_GE(p.phi, 0.04);
    EXPECT_LE(p.phi, 0.06);
    EXPECT_GE(p.m_H, 0.9);
    EXPECT_LE(p.m_H, 1.1);
    EXPECT_GE(p.a, 0.45);
    EXPECT_LE(p.a, 0.55);
    EXPECT_EQ(p.m_L, 0.5);  // not randomized
    phi_min = std::min(phi_min, p.phi);
    phi_max = std::max(phi_max, p.phi);
  }
  EXPECT_LT(phi_min, 0.042);
  EXPECT_GT(phi_max, 0.058);
}

// Every observation lies inside the declared bounds, or the step says it does not (terminated,
// out_of_bounds). Random seeded actions over the whole action range, both modes.
TEST(EnvironmentTest, ObservationsInsideDeclaredBounds) {
  for (ActionMode mode : {ActionMode::kStride, ActionMode::kTick}) {
    EnvConfig c = noisy_config(mode);
    c.sim.rtol = c.sim.atol = 1e-8;  // many steps: speed over accuracy here
    Environment env(c);
    std::mt19937_64 gen(11);
    int episodes = 0, outside = 0, steps = 0;
    for (std::uint64_t seed = 0; seed < 40; ++seed) {
      std::vector<double> obs = env.reset(seed);
      ASSERT_TRUE(env.observation_spec().contains(obs.data()));
      ++episodes;
      for (int k = 0; k < 3000; ++k) {
        std::vector<double> a(env.action_spec().size());
        for (std::size_t i = 0; i < a.size(); ++i) {
          a[i] = std::uniform_real_distribution<double>(env.action_spec().low[i],
                                                        env.action_spec().high[i])(gen);
        }
        const StepResult r = env.step(a);
        ++steps;
        if (!env.observation_spec().contains(r.observation.data())) {
          EXPECT_TRUE(r.info.out_of_bounds);
          EXPECT_TRUE(r.terminated);
          ++outside;
        }
        if (r.info.episode_over()) break;
      }
    }
    EXPECT_GT(steps, episodes);
    std::cout << to_string(mode) << ": " << steps << " steps, " << outside << " out of bounds\n";
  }
  // A declared bound that the gait exceeds: reported, the episode terminated.
  EnvConfig tight = tick_config();
  tight.max_rate = 2.0;
  Environment env(tight);
  env.reset(0);
  StepResult r;
  for (int k = 0; k < 200 && !r.info.episode_over(); ++k) r = env.step({0.0});
  EXPECT_TRUE(r.info.out_of_bounds);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(env.observation_spec().contains(r.observation.data()));
}

// Tick mode with a zero residual and stride mode at the same T_set: the same post-impact states
// to 1e-7 over the 10 strides of the Table II rollout (SPEC.md vector 3: 9 impacts, then the
// lift-off in stride 10). The deviation of the two (O(tolerance) at stride 1) grows ×3.8 a stride.
TEST(EnvironmentTest, TickWithZeroResidualMatchesStride) {
  EnvConfig c;
  c.sim.rtol = c.sim.atol = 1e-11;  // see default_env_simulation_options()
  c.params.T_set = kTableII_T_set;
  c.max_strides = 0;
  Environment stride(c);
  c.mode = ActionMode::kTick;
  Environment tick(c);
  stride.reset(0);
  tick.reset(0);
  double worst = 0;
  int impacts = 0;
  for (int k = 1; k <= 10; ++k) {
    const StepResult s = stride.step({kTableII_T_set});
    StepResult t;
    int ticks = 0;
    do {
      t = tick.step({0.0});
      ++ticks;
    } while (!t.info.stride_ended && ticks < 1000);
    ASSERT_TRUE(t.info.stride_ended);
    ASSERT_EQ(s.info.outcome, t.info.outcome) << "stride " << k;
    if (k < 10) {
      EXPECT_NEAR(s.info.stride_time, t.info.stride_time, 1e-7) << "stride " << k;
      ASSERT_EQ(s.info.outcome, Outcome::kImpact);
      for (int i = 0; i < 4; ++i) {
        EXPECT_NEAR(s.info.post_impact[i], t.info.post_impact[i], 1e-7) << "stride " << k;
        EXPECT_EQ(s.observation[i], s.info.post_impact[i]);
        worst = std::max(worst, std::abs(s.info.post_impact[i] - t.info.post_impact[i]));
      }
      ++impacts;
    } else {
      EXPECT_EQ(s.info.outcome, Outcome::kLiftOff);  // SPEC.md vector 3
      EXPECT_TRUE(s.terminated && t.terminated);
      // Fz first reaching 0 is nearly tangential: the located time amplifies the (by now
      // ~1e-7) deviation; SPEC.md gives it as 2.122 s.
      EXPECT_NEAR(s.info.stride_time, 2.122, 5e-4);
      EXPECT_NEAR(s.info.stride_time, t.info.stride_time, 1e-5);
      for (int i = 0; i < 4; ++i) EXPECT_NEAR(s.observation[i], t.observation[i], 1e-5);
    }
    EXPECT_EQ(s.info.strides, t.info.strides);
  }
  EXPECT_EQ(impacts, 9);
  std::cout << "largest tick-vs-stride post-impact difference over 9 impacts: " << worst << "\n";
}

TEST(EnvironmentTest, BadActionsChangeNothing) {
  Environment env(tick_config());
  env.reset(1);
  env.step({1.0});
  const std::uint64_t sum = env.state_checksum();
  const double nan = std::nan(""), inf = INFINITY;
  for (const std::vector<double>& a :
       std::vector<std::vector<double>>{{nan}, {inf}, {-inf}, {5.0000001}, {-6}, {}, {0.0, 0.0}}) {
    EXPECT_THROW(env.step(a), std::invalid_argument);
    EXPECT_EQ(env.state_checksum(), sum);
  }
  try {
    env.step({7.5});
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("u_residual = 7.5"), std::string::npos) << e.what();
  }
  Environment stride{EnvConfig{}};
  EXPECT_THROW(stride.step({1.1}), std::logic_error);  // before reset
  stride.reset(1);
  EXPECT_THROW(stride.step({0.4}), std::invalid_argument);  // T_set below 0.5
  EXPECT_THROW(stride.step({2.1}), std::invalid_argument);
}

// Stride mode reward: survival minus |Δθ̇1⁺|: at the fixed point T_set the change is ~0, so the
// reward is the survival term; off the fixed point it is lower. A failure ends the episode.
TEST(EnvironmentTest, StrideRewardAndTermination) {
  EnvConfig c;
  c.reward.failure = 10;
  Environment env(c);
  env.reset(0);
  const StepResult fixed = env.step({kFixedPointT_set});
  EXPECT_EQ(fixed.info.outcome, Outcome::kImpact);
  EXPECT_NEAR(fixed.reward, 1.0, 1e-6);
  EXPECT_NEAR(fixed.info.stride_time, 1.228447, 1e-6);  // SPEC.md vector 2
  EXPECT_NEAR(fixed.info.fz_min, 1.7061, 1e-4);
  EXPECT_NEAR(fixed.observation[2], 1.175851750, 1e-6);
  EXPECT_GT(fixed.info.distance, 0);
  const StepResult off = env.step({1.12});
  EXPECT_EQ(off.info.outcome, Outcome::kImpact);
  EXPECT_LT(off.reward, 1.0 - 1e-4);
  EXPECT_NEAR(off.reward, 1.0 - std::abs(off.observation[2] - fixed.observation[2]), 1e-15);
  // Below T_set ≈ 1.0766 the stance tip lifts off (SPEC.md vector 5).
  const StepResult fail = env.step({0.9});
  EXPECT_EQ(fail.info.outcome, Outcome::kLiftOff);
  EXPECT_TRUE(fail.terminated);
  EXPECT_FALSE(fail.truncated);
  EXPECT_EQ(fail.reward, -10);
  EXPECT_EQ(fail.info.strides, 2);
  EXPECT_THROW(env.step({1.1}), std::logic_error);
}

TEST(EnvironmentTest, TruncatedAtMaxStridesAndSeconds) {
  EnvConfig c;
  c.max_strides = 3;
  Environment env(c);
  env.reset(0);
  StepResult r;
  for (int k = 0; k < 3; ++k) {
    EXPECT_FALSE(r.truncated);
    r = env.step({kFixedPointT_set});
  }
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(r.info.strides, 3);

  EnvConfig t = tick_config();
  t.max_strides = 0;
  t.max_seconds = 0.5;
  Environment tick(t);
  tick.reset(0);
  int ticks = 0;
  do {
    r = tick.step({0.0});
    ++ticks;
  } while (!r.info.episode_over());
  EXPECT_EQ(ticks, 50);
  EXPECT_TRUE(r.truncated);
  EXPECT_DOUBLE_EQ(r.info.time, 0.5);
}

// Tick mode: the observation's last element is the time since the impact; progress rewards the
// hip's advance, the torque cost the residual, and each completed stride adds its term.
TEST(EnvironmentTest, TickObservationAndReward) {
  EnvConfig c = tick_config();
  c.params.T_set = kFixedPointT_set;
  c.reward.torque = 0.1;
  Environment env(c);
  env.reset(0);
  StepResult r = env.step({2.0});
  EXPECT_NEAR(r.observation[4], 0.01, 1e-15);
  EXPECT_NEAR(r.reward, r.info.distance - 0.1 * 4.0 * 0.01, 1e-15);
  double distance = r.info.distance, total_work = r.info.hip_work;
  int ticks = 1;
  do {
    r = env.step({0.0});
    total_work += r.info.hip_work;
    EXPECT_NEAR(r.reward, r.info.distance - distance + (r.info.stride_ended ? 1.0 : 0.0), 1e-12);
    distance = r.info.distance;
    ++ticks;
  } while (!r.info.stride_ended);
  EXPECT_EQ(r.info.outcome, Outcome::kImpact);
  EXPECT_EQ(r.info.strides, 1);
  EXPECT_EQ(ticks, 123);  // stride period ≈ 1.2284 s
  EXPECT_NEAR(r.observation[4], 0.01 * ticks - r.info.stride_time, 1e-12);
  EXPECT_GT(distance, 0.2);
  EXPECT_TRUE(std::isfinite(total_work));
}

// Protocol 1.1: k ticks in one step equal k single ticks bit for bit, and stop at a stride end.
TEST(EnvironmentTest, MultiTickStepEqualsSingleTicksBitForBit) {
  EnvConfig c = noisy_config(ActionMode::kTick);
  c.max_strides = 3;
  Environment multi(c), single(c);
  multi.reset(21);
  single.reset(21);
  int requests = 0, strides = 0;
  for (bool over = false; !over; ++requests) {
    ASSERT_LT(requests, 100);
    const StepResult m = multi.step({0.4}, 40);
    ASSERT_GE(m.info.ticks, 1);
    ASSERT_LE(m.info.ticks, 40);
    StepResult s;
    double reward = 0, work = 0;
    for (int k = 1; k <= m.info.ticks; ++k) {
      s = single.step({0.4});
      EXPECT_EQ(s.info.ticks, 1);
      reward = k == 1 ? s.reward : reward + s.reward;
      work = k == 1 ? s.info.hip_work : work + s.info.hip_work;
      if (k < m.info.ticks) {
        ASSERT_FALSE(s.info.stride_ended || s.info.episode_over());
      }
    }
    EXPECT_TRUE(m.info.ticks == 40 || m.info.stride_ended || m.info.episode_over());
    EXPECT_TRUE(same_bytes(m.observation, s.observation));
    EXPECT_EQ(std::memcmp(&m.reward, &reward, sizeof reward), 0);
    EXPECT_EQ(m.info.hip_work, work);
    EXPECT_EQ(m.info.time, s.info.time);
    EXPECT_EQ(m.info.u, s.info.u);
    EXPECT_EQ(m.info.fz, s.info.fz);
    EXPECT_EQ(m.info.post_impact, s.info.post_impact);
    EXPECT_EQ(m.info.stride_end_time, s.info.stride_end_time);
    EXPECT_EQ(m.info.episode_return, s.info.episode_return);
    EXPECT_EQ(m.info.episode_length, s.info.episode_length);
    EXPECT_EQ(m.terminated, s.terminated);
    EXPECT_EQ(m.truncated, s.truncated);
    ASSERT_EQ(multi.get_state(), single.get_state());
    strides += m.info.stride_ended;
    over = m.info.episode_over();
  }
  EXPECT_GE(strides, 1);
  Environment stride(EnvConfig{});
  stride.reset(1);
  EXPECT_THROW(stride.step({kTableII_T_set}, 2), std::invalid_argument);
  EXPECT_THROW(multi.validate_ticks(0), std::invalid_argument);
}

// Gymnasium: an environment never seeded draws OS entropy at its first unseeded reset; after
// that, and after a seed, resets continue the generator reproducibly.
TEST(EnvironmentTest, UnseededResetsDrawEntropy) {
  const EnvConfig c = noisy_config(ActionMode::kStride);
  Environment a(c), b(c);
  const std::vector<double> oa = a.reset(), ob = b.reset();
  EXPECT_FALSE(same_bytes(oa, ob));
  EXPECT_NE(a.episode_parameters().phi, b.episode_parameters().phi);
  // Seeded: reproducible, also the unseeded resets after it.
  EXPECT_TRUE(same_bytes(a.reset(5), b.reset(5)));
  EXPECT_TRUE(same_bytes(a.reset(), b.reset()));
  // A copy of a never-seeded environment is seeded on its own first reset.
  Environment fresh(c);
  Environment copy = fresh;
  EXPECT_FALSE(same_bytes(fresh.reset(), copy.reset()));
}

// A reset's info is a reset's: no stride ended; the loads are those of the start; the
// statistics of an episode are set on the step that ends it.
TEST(EnvironmentTest, ResetInfoLoadsAndEpisodeStatistics) {
  EnvConfig c = tick_config();
  c.max_strides = 2;
  Environment env(c);
  env.reset(4);
  const StepInfo& r = env.last_info();
  EXPECT_TRUE(r.reset);
  EXPECT_FALSE(r.stride_ended);
  EXPECT_EQ(r.ticks, 0);
  // The loads at the start equal an independent walker's at the same state, zero residual.
  Walker w(Model(env.episode_parameters()), c.sim);
  const std::vector<double> o = env.observation();
  w.begin_stride(State(o[0], o[1], o[2], o[3]), c.params.T_set, c.params.alpha, 0.0);
  const ClosedLoopEval e0 = w.evaluate(0.0);
  EXPECT_EQ(r.u, e0.u);
  EXPECT_EQ(r.fx, e0.lambda[0]);
  EXPECT_EQ(r.fz, e0.lambda[1]);
  const double weight = (c.params.m_H + 2 * c.params.m_L) * c.params.g;
  EXPECT_GT(r.fz, 0.1 * weight);
  EXPECT_LT(r.fz, 3 * weight);
  // ... and after one tick with a residual.
  w.advance(c.dt, 0.5);
  const StepResult t = env.step({0.5});
  const ClosedLoopEval e1 = w.evaluate(0.5);
  EXPECT_EQ(t.info.u, e1.u);
  EXPECT_EQ(t.info.fz, e1.lambda[1]);
  EXPECT_FALSE(t.info.reset);
  EXPECT_EQ(t.info.episode_length, 0);
  double sum = t.reward;
  int ticks = 1;
  StepResult last = t;
  while (!last.info.episode_over()) {
    last = env.step({0.0}, 1000);
    sum += last.reward;
    ticks += last.info.ticks;
    if (!last.info.episode_over()) {
      EXPECT_EQ(last.info.episode_return, 0.0);
    }
  }
  EXPECT_TRUE(last.truncated);
  EXPECT_EQ(last.info.episode_length, ticks);
  EXPECT_NEAR(last.info.episode_return, sum, 1e-12 * (1 + std::abs(sum)));
  EXPECT_EQ(last.info.episode_time, last.info.time);
  EXPECT_NEAR(last.info.episode_time, ticks * c.dt, 1e-9);
  // The impact inside the last tick: its episode time lies in that tick.
  EXPECT_TRUE(last.info.stride_ended);
  EXPECT_LE(last.info.stride_end_time, last.info.time);
  EXPECT_GT(last.info.stride_end_time, last.info.time - c.dt);
}

// A start outside the declared bounds is reported terminated, not refused.
TEST(EnvironmentTest, AStartThatIsAlreadyOverIsTerminated) {
  Environment env(EnvConfig{});
  ResetOptions o;
  o.post_impact = State(-0.25, 0.25, 60.0, 0.5);  // |θ̇1| > max_rate = 50
  env.reset(std::uint64_t{1}, o);
  EXPECT_TRUE(env.last_info().terminated);
  EXPECT_TRUE(env.last_info().out_of_bounds);
  EXPECT_TRUE(env.last_info().reset);
  EXPECT_FALSE(env.running());
  EXPECT_THROW(env.step({kTableII_T_set}), std::logic_error);
}

// Issue 16: save/restore (the deadline rollback's snapshot) undoes steps and resets bit for bit,
// also a reset that drew another model, without the blob of get_state.
TEST(EnvironmentSnapshot, RestoreUndoesStepsAndResetsBitForBit) {
  EnvConfig c = tick_config();
  c.randomization.m_H = Range{9.0, 11.0};
  Environment env(c), twin(c);
  env.reset(3);
  twin.reset(3);
  EnvSnapshot saved;
  for (int k = 0; k < 300; ++k) {
    env.save(&saved);
    const std::string before = env.get_state();
    if (k % 7 == 0) {
      env.reset();  // continues the generator: another m_H, another model
    } else if (env.running()) {
      env.step({0.3});
    } else {
      env.reset();
    }
    if (k % 3 == 0 && env.running()) env.step({-0.2});
    env.restore(saved);
    ASSERT_EQ(env.get_state(), before) << k;
    // And on, as the twin that never went astray.
    if (env.running()) {
      ASSERT_EQ(env.step({0.1}).observation, twin.step({0.1}).observation) << k;
    } else {
      ASSERT_EQ(env.reset(), twin.reset()) << k;
    }
  }
}

// The snapshot keeps only the active stepper: a step that leaves the zero dynamics (a residual)
// and is undone puts back the zero dynamics' stepper and a fresh full-model one, so that the
// walker goes on exactly as one that never took the step (also held ticks, with a step ahead).
TEST(EnvironmentSnapshot, UndoingAStepThatLeftTheZeroDynamicsContinuesBitForBit) {
  Environment env(tick_config()), twin(tick_config());
  env.reset(11);
  twin.reset(11);
  EnvSnapshot saved;
  int undone = 0;
  for (int k = 0; k < 600; ++k) {
    if (!env.running()) {
      ASSERT_EQ(env.reset(), twin.reset()) << k;
      continue;
    }
    env.save(&saved);
    const std::string before = env.get_state();
    env.step({0.4});  // onto the full model for the rest of this stride
    if (env.running()) env.step({-0.1});
    env.restore(saved);
    ++undone;
    ASSERT_EQ(env.get_state(), before) << k;
    const StepResult a = env.step({0.0}), b = twin.step({0.0});
    ASSERT_EQ(a.observation, b.observation) << k;
    ASSERT_EQ(a.reward, b.reward) << k;
    ASSERT_EQ(env.get_state(), twin.get_state()) << k;
  }
  EXPECT_GT(undone, 500);
}

}  // namespace
}  // namespace wheelgait
