// Tests of the RL environment (env/src/environment.cc, env/src/env_state.cc).
#include "wheelgait/environment.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "../../env/src/env_internal.h"  // fnv1a, to forge checksums

namespace wheelgait {
namespace {

constexpr double kTableII_T_set = 1.12842;         // Table II as printed
constexpr double kFixedPointT_set = 1.1284205476;  // SPEC.md test vector 2

EnvConfig tick_config() {
  EnvConfig c;
  c.mode = ActionMode::kTick;
  return c;
}

// A config with every source of randomness on.
EnvConfig noisy_config(ActionMode mode) {
  EnvConfig c;
  c.mode = mode;
  c.stride_action_alpha = mode == ActionMode::kStride;
  c.start_noise.dtheta_minus = 0.05;
  c.start_noise.dtheta = 0.02;
  c.randomization.phi = Range{0.04, 0.06};
  c.randomization.m_H = Range{0.9, 1.1};
  c.randomization.a = Range{0.45, 0.55};
  c.max_strides = 4;
  return c;
}

// Seeded actions inside the spec: stride mode near the valid T_set window, tick mode a small
// random residual.
std::vector<double> random_action(const Environment& env, std::mt19937_64* gen) {
  std::uniform_real_distribution<double> unit(0, 1);
  if (env.config().mode == ActionMode::kTick)
    return {env.config().u_max * 0.2 * (2 * unit(*gen) - 1)};
  std::vector<double> a = {1.08 + 0.08 * unit(*gen)};
  if (env.config().stride_action_alpha) a.push_back(0.48 + 0.04 * unit(*gen));
  return a;
}

// Runs `steps` steps (resetting with no seed when an episode ends) and returns every observation,
// reward and info field concatenated as doubles.
std::vector<double> trajectory(Environment* env, std::uint64_t seed, int steps,
                               std::uint64_t action_seed) {
  std::mt19937_64 gen(action_seed);
  std::vector<double> out = env->reset(seed);
  for (int k = 0; k < steps; ++k) {
    const StepResult r = env->step(random_action(*env, &gen));
    out.insert(out.end(), r.observation.begin(), r.observation.end());
    out.push_back(r.reward);
    out.push_back(r.info.distance);
    out.push_back(r.info.hip_work);
    out.push_back(static_cast<double>(r.info.outcome));
    if (r.info.episode_over()) {
      const std::vector<double> o = env->reset();
      out.insert(out.end(), o.begin(), o.end());
    }
  }
  return out;
}

bool same_bytes(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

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

// Save at a random step, run on, restore, run again: the same bits (both modes, and into a
// fresh environment with the same configuration).
TEST(EnvironmentTest, SaveRestoreContinuesBitForBit) {
  for (ActionMode mode : {ActionMode::kStride, ActionMode::kTick}) {
    const EnvConfig c = noisy_config(mode);
    Environment env(c);
    std::mt19937_64 gen(3);
    const int save_at = mode == ActionMode::kTick ? 137 : 2;
    const int run_on = mode == ActionMode::kTick ? 300 : 8;
    env.reset(99);
    for (int k = 0; k < save_at; ++k) {
      if (!env.step(random_action(env, &gen)).info.episode_over()) continue;
      env.reset();
    }
    const std::string blob = env.get_state();
    const std::uint64_t sum = env.state_checksum();
    auto run = [&](Environment* e) {
      std::mt19937_64 g(17);
      std::vector<double> out;
      for (int k = 0; k < run_on; ++k) {
        const StepResult r = e->step(random_action(*e, &g));
        out.insert(out.end(), r.observation.begin(), r.observation.end());
        out.push_back(r.reward);
        out.push_back(r.info.fz_min);
        out.push_back(r.info.hip_work);
        if (r.info.episode_over()) {
          const std::vector<double> o = e->reset();  // continues the generator
          out.insert(out.end(), o.begin(), o.end());
        }
      }
      return out;
    };
    const std::vector<double> first = run(&env);
    env.set_state(blob);
    EXPECT_EQ(env.state_checksum(), sum);
    EXPECT_EQ(env.get_state(), blob);
    const std::vector<double> second = run(&env);
    EXPECT_TRUE(same_bytes(first, second)) << to_string(mode);
    Environment fresh(c);
    fresh.set_state(blob);
    EXPECT_TRUE(same_bytes(first, run(&fresh))) << to_string(mode);
  }
}

TEST(EnvironmentTest, SetStateRejectsBadAndForeignBlobs) {
  Environment env(tick_config());
  env.reset(5);
  for (int k = 0; k < 30; ++k) env.step({0.5});
  const std::string blob = env.get_state();
  const std::uint64_t sum = env.state_checksum();
  auto rejected = [&](const std::string& b) {
    try {
      env.set_state(b);
    } catch (const std::invalid_argument&) {
      return env.state_checksum() == sum;  // and nothing changed
    }
    return false;
  };
  EXPECT_TRUE(rejected(""));
  EXPECT_TRUE(rejected(blob.substr(0, blob.size() / 2)));
  std::string flipped = blob;
  flipped[blob.size() / 2] ^= 0x10;
  EXPECT_TRUE(rejected(flipped));
  std::string magic = blob;
  magic[0] = 'X';
  EXPECT_TRUE(rejected(magic));
  EnvConfig other = tick_config();
  other.dt = 0.005;
  Environment foreign(other);
  foreign.reset(5);
  EXPECT_TRUE(rejected(foreign.get_state()));
  Environment stride{EnvConfig{}};
  stride.reset(5);
  EXPECT_TRUE(rejected(stride.get_state()));
  EXPECT_THROW(stride.set_state(blob), std::invalid_argument);
  EXPECT_NO_THROW(env.set_state(blob));
}

// Forged blobs (a byte rewritten, the checksum recomputed, as anyone can) are either refused or
// leave an environment that steps without crashing: a server takes blobs from clients.
TEST(EnvironmentTest, ForgedBlobsNeverCrash) {
  for (ActionMode mode : {ActionMode::kTick, ActionMode::kStride}) {
    Environment env(mode == ActionMode::kTick ? tick_config() : EnvConfig{});
    env.reset(7);
    for (int k = 0; k < (mode == ActionMode::kTick ? 20 : 5); ++k)
      env.step({mode == ActionMode::kTick ? 0.2 : 1.12842});
    const std::string blob = env.get_state();
    std::mt19937_64 rng(99);
    int accepted = 0;
    for (int trial = 0; trial < 3000; ++trial) {
      std::string forged = blob;
      const std::size_t at = 24 + rng() % (forged.size() - 32);  // past the header, before the sum
      forged[at] = static_cast<char>(rng());
      const std::uint64_t sum = env_detail::fnv1a(forged.data(), forged.size() - 8);
      std::memcpy(&forged[forged.size() - 8], &sum, 8);
      Environment victim = env;
      try {
        victim.set_state(forged);
      } catch (const std::invalid_argument&) {
        continue;
      }
      ++accepted;
      for (int k = 0; k < 5 && victim.running(); ++k) {
        try {
          victim.step({mode == ActionMode::kTick ? 0.0 : 1.12842});
        } catch (const std::exception&) {
          break;  // refused, never undefined behaviour
        }
      }
    }
    EXPECT_GT(accepted, 100);  // most bytes are doubles: accepted values, however odd
  }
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

}  // namespace
}  // namespace wheelgait
