// Tests of the batched environment (env/src/vector_env.cc).
#include "wheelgait/vector_env.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <memory>
#include <random>
#include <stdexcept>
#include <vector>

namespace wheelgait {
namespace {

constexpr double kFixedPointT_set = 1.1284205476;
constexpr double kLiftOffT_set = 0.9;  // SPEC.md vector 5: the stance tip lifts off

EnvConfig tick_config() {
  EnvConfig c;
  c.mode = ActionMode::kTick;
  c.start_noise.dtheta_minus = 0.05;
  c.randomization.phi = Range{0.045, 0.055};
  c.max_seconds = 1.5;
  return c;
}

// Serializes everything a batch step returned, for byte comparisons.
std::vector<double> flatten(const VectorStepResult& r) {
  std::vector<double> out = r.observations;
  out.insert(out.end(), r.rewards.begin(), r.rewards.end());
  for (std::size_t i = 0; i < r.infos.size(); ++i) {
    const StepInfo& f = r.infos[i];
    out.insert(out.end(), {r.terminated[i] * 1.0, r.truncated[i] * 1.0, r.autoreset[i] * 1.0,
                           static_cast<double>(f.outcome), f.fz_min, f.hip_work, f.distance, f.time,
                           f.stride_time, static_cast<double>(f.strides)});
  }
  out.insert(out.end(), r.final_observations.begin(), r.final_observations.end());
  return out;
}

bool same_bytes(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

// Next-step (the default): the env that ended at step t is reset at step t+1, its action ignored,
// reward 0, terminated false; others go on.
TEST(VectorEnvTest, NextStepAutoreset) {
  VectorEnvironment venv(EnvConfig{}, 2, AutoresetMode::kNextStep);
  VectorStepResult r;
  venv.reset(10, &r);
  EXPECT_EQ(r.autoreset, (std::vector<std::uint8_t>{1, 1}));
  Environment ref{EnvConfig{}};  // env 1 alone, seeded as the batch seeds it (10 + 1)
  const std::vector<double> ref_start = ref.reset(11);
  EXPECT_TRUE(std::equal(ref_start.begin(), ref_start.end(), r.observations.begin() + 4));

  venv.step({kFixedPointT_set, kLiftOffT_set}, &r);
  EXPECT_EQ(r.terminated, (std::vector<std::uint8_t>{0, 1}));
  EXPECT_EQ(r.infos[1].outcome, Outcome::kLiftOff);
  EXPECT_EQ(r.autoreset, (std::vector<std::uint8_t>{0, 0}));
  const StepResult ref_fail = ref.step({kLiftOffT_set});
  EXPECT_TRUE(std::equal(ref_fail.observation.begin(), ref_fail.observation.end(),
                         r.observations.begin() + 4));  // the terminal observation
  EXPECT_EQ(r.rewards[1], ref_fail.reward);

  venv.step({kFixedPointT_set, kLiftOffT_set}, &r);  // env 1's action is ignored
  EXPECT_EQ(r.autoreset, (std::vector<std::uint8_t>{0, 1}));
  EXPECT_EQ(r.terminated, (std::vector<std::uint8_t>{0, 0}));
  EXPECT_EQ(r.truncated, (std::vector<std::uint8_t>{0, 0}));
  EXPECT_EQ(r.rewards[1], 0);
  EXPECT_EQ(r.infos[1].strides, 0);
  EXPECT_EQ(r.infos[0].strides, 2);
  const std::vector<double> ref_reset = ref.reset();  // continues env 1's generator
  EXPECT_TRUE(std::equal(ref_reset.begin(), ref_reset.end(), r.observations.begin() + 4));
  EXPECT_TRUE(r.final_observations.empty());

  venv.step({kFixedPointT_set, kFixedPointT_set}, &r);
  EXPECT_EQ(r.infos[1].strides, 1);
  EXPECT_EQ(r.autoreset, (std::vector<std::uint8_t>{0, 0}));
}

// Same-step: the env is reset in the step it ended; the terminal observation and info are in
// final_*, the returned observation and info are the reset ones, reward/terminated the step's.
TEST(VectorEnvTest, SameStepAutoreset) {
  VectorEnvironment venv(EnvConfig{}, 2, AutoresetMode::kSameStep);
  VectorStepResult r;
  venv.reset(10, &r);
  Environment ref{EnvConfig{}};
  ref.reset(11);
  venv.step({kFixedPointT_set, kLiftOffT_set}, &r);
  const StepResult ref_fail = ref.step({kLiftOffT_set});
  const std::vector<double> ref_reset = ref.reset();
  EXPECT_EQ(r.terminated, (std::vector<std::uint8_t>{0, 1}));
  EXPECT_EQ(r.autoreset, (std::vector<std::uint8_t>{0, 1}));
  EXPECT_EQ(r.rewards[1], ref_fail.reward);
  EXPECT_TRUE(std::equal(ref_reset.begin(), ref_reset.end(), r.observations.begin() + 4));
  EXPECT_TRUE(std::equal(ref_fail.observation.begin(), ref_fail.observation.end(),
                         r.final_observations.begin() + 4));
  EXPECT_EQ(r.final_infos[1].outcome, Outcome::kLiftOff);
  EXPECT_TRUE(r.final_infos[1].terminated);
  EXPECT_EQ(r.infos[1].strides, 0);  // the reset info
  EXPECT_FALSE(r.infos[1].terminated);
  EXPECT_TRUE(venv.env(1).running());
  // The next step steps the new episode with its action.
  venv.step({kFixedPointT_set, kFixedPointT_set}, &r);
  const StepResult ref_next = ref.step({kFixedPointT_set});
  EXPECT_EQ(r.autoreset, (std::vector<std::uint8_t>{0, 0}));
  EXPECT_TRUE(std::equal(ref_next.observation.begin(), ref_next.observation.end(),
                         r.observations.begin() + 4));
  EXPECT_EQ(r.infos[1].strides, 1);
}

// Disabled: nothing resets by itself; stepping an ended episode is refused (nothing changes);
// reset(mask) resets only the masked env.
TEST(VectorEnvTest, DisabledAutoresetAndMaskedReset) {
  VectorEnvironment venv(EnvConfig{}, 3, AutoresetMode::kDisabled);
  VectorStepResult r;
  venv.reset(0, &r);
  venv.step({kFixedPointT_set, kLiftOffT_set, kFixedPointT_set}, &r);
  EXPECT_EQ(r.terminated, (std::vector<std::uint8_t>{0, 1, 0}));
  const std::uint64_t s0 = venv.env(0).state_checksum(), s2 = venv.env(2).state_checksum();
  EXPECT_THROW(venv.step({kFixedPointT_set, kFixedPointT_set, kFixedPointT_set}, &r),
               std::logic_error);
  EXPECT_EQ(venv.env(0).state_checksum(), s0);
  EXPECT_EQ(venv.env(2).state_checksum(), s2);
  ResetOptions start;
  start.dtheta_minus = 1.6;
  venv.reset({std::nullopt, 77, std::nullopt}, {ResetOptions{}, start, ResetOptions{}}, {0, 1, 0},
             &r);
  EXPECT_EQ(r.autoreset, (std::vector<std::uint8_t>{0, 1, 0}));
  EXPECT_EQ(venv.env(0).state_checksum(), s0);
  EXPECT_EQ(venv.env(2).state_checksum(), s2);
  Environment ref{EnvConfig{}};
  EXPECT_TRUE(std::equal(r.observations.begin() + 4, r.observations.begin() + 8,
                         ref.reset(77, start).begin()));
  EXPECT_EQ(r.observations[0], venv.env(0).observation()[0]);  // current observation kept
  EXPECT_EQ(r.infos[0].strides, 1);                            // and last info
  EXPECT_NO_THROW(venv.step({kFixedPointT_set, kFixedPointT_set, kFixedPointT_set}, &r));
  EXPECT_THROW(venv.reset({}, {}, {1, 0}, &r), std::invalid_argument);  // mask size
}

// Per-environment seeds: env i of a batch seeded s is the standalone env seeded s + i, whatever
// the thread count; 1 and 2 threads give the same bytes.
TEST(VectorEnvTest, ThreadCountDoesNotChangeBytes) {
  const EnvConfig c = tick_config();
  const std::size_t n = 37;
  auto run = [&](int threads) {
    VectorEnvironment venv(c, n, AutoresetMode::kNextStep, threads);
    std::mt19937_64 gen(8);
    std::uniform_real_distribution<double> u(-1, 1);
    VectorStepResult r;
    venv.reset(1000, &r);
    std::vector<double> all = flatten(r);
    std::vector<double> actions(n);
    int ended = 0;
    for (int k = 0; k < 400; ++k) {
      for (double& a : actions) a = u(gen);
      venv.step(actions, &r);
      for (std::uint8_t t : r.autoreset) ended += t;
      const std::vector<double> f = flatten(r);
      all.insert(all.end(), f.begin(), f.end());
    }
    EXPECT_GT(ended, 0);  // autoresets happened (max_seconds = 1.5 → every 150 ticks)
    return all;
  };
  const std::vector<double> one = run(1), two = run(2), three = run(3);
  EXPECT_TRUE(same_bytes(one, two));
  EXPECT_TRUE(same_bytes(one, three));

  // Env 5 of the batch is the standalone environment seeded 1000 + 5, stepped with its actions.
  VectorEnvironment venv(c, n, AutoresetMode::kNextStep, 2);
  Environment ref(c);
  VectorStepResult r;
  venv.reset(1000, &r);
  ref.reset(1005);
  std::vector<double> actions(n, 0.3);
  for (int k = 0; k < 50; ++k) {
    venv.step(actions, &r);
    const StepResult s = ref.step({0.3});
    EXPECT_TRUE(
        std::memcmp(s.observation.data(), r.observations.data() + 5 * 5, 5 * sizeof(double)) == 0);
    EXPECT_EQ(s.reward, r.rewards[5]);
  }
}

// A bad action anywhere in the batch (NaN, infinite, out of bounds, wrong size) is rejected
// before any environment changes.
TEST(VectorEnvTest, BadActionsLeaveEveryEnvironmentUnchanged) {
  VectorEnvironment venv(tick_config(), 8, AutoresetMode::kNextStep, 2);
  VectorStepResult r;
  venv.reset(3, &r);
  venv.step(std::vector<double>(8, 0.1), &r);
  auto sums = [&] {
    std::vector<std::uint64_t> s;
    for (std::size_t i = 0; i < venv.num_envs(); ++i) s.push_back(venv.env(i).state_checksum());
    return s;
  };
  const std::vector<std::uint64_t> before = sums();
  for (double bad : {std::nan(""), double(INFINITY), -double(INFINITY), 5.5, -100.0}) {
    std::vector<double> a(8, 0.1);
    a[6] = bad;
    try {
      venv.step(a, &r);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("env 6"), std::string::npos) << e.what();
    }
    EXPECT_EQ(sums(), before);
  }
  EXPECT_THROW(venv.step(std::vector<double>(7, 0.1), &r), std::invalid_argument);
  EXPECT_THROW(venv.step(std::vector<double>(9, 0.1), &r), std::invalid_argument);
  EXPECT_EQ(sums(), before);
  ResetOptions bad_start;
  bad_start.post_impact = State(0, 0, NAN, 0);
  std::vector<ResetOptions> opts(8);
  opts[7] = bad_start;
  EXPECT_THROW(venv.reset({}, opts, {}, &r), std::invalid_argument);
  EXPECT_EQ(sums(), before);
  EXPECT_NO_THROW(venv.step(std::vector<double>(8, 0.1), &r));
  EXPECT_NE(sums(), before);
}

TEST(VectorEnvTest, PerEnvConfigsAndState) {
  EnvConfig a, b;
  b.params.m_H = 1.2;
  VectorEnvironment venv({a, b}, AutoresetMode::kNextStep, 1);
  VectorStepResult r;
  venv.reset(0, &r);
  EXPECT_EQ(venv.env(1).episode_parameters().m_H, 1.2);
  EXPECT_NE(r.observations[2], r.observations[6]);  // another hip mass, another impact
  EnvConfig tick = tick_config();
  EXPECT_THROW(VectorEnvironment({a, tick}), std::invalid_argument);  // specs differ
  EXPECT_THROW(VectorEnvironment(a, 0), std::invalid_argument);
  EXPECT_THROW(VectorEnvironment(a, 2, AutoresetMode::kNextStep, 0), std::invalid_argument);

  const std::string s1 = venv.get_state(1);
  venv.step({1.1, 1.1}, &r);
  const std::vector<double> after(r.observations.begin() + 4, r.observations.end());
  venv.set_state(1, s1);
  venv.step({1.1, 1.1}, &r);
  EXPECT_TRUE(std::equal(after.begin(), after.end(), r.observations.begin() + 4));
  EXPECT_THROW(venv.set_state(0, s1), std::invalid_argument);  // a foreign config (m_H)
  EXPECT_THROW(venv.get_state(2), std::invalid_argument);
  EXPECT_EQ(parse_autoreset_mode("same_step"), AutoresetMode::kSameStep);
  EXPECT_EQ(to_string(AutoresetMode::kDisabled), "disabled");
  EXPECT_THROW(parse_autoreset_mode("sometimes"), std::invalid_argument);
}

// Hardening (issue 12): a stopped step and a refused batch restore change nothing.
std::vector<std::uint64_t> checksums(const VectorEnvironment& v) {
  std::vector<std::uint64_t> out;
  for (std::size_t i = 0; i < v.num_envs(); ++i) out.push_back(v.env(i).state_checksum());
  return out;
}

TEST(VectorEnvironmentTest, AStoppedStepPutsEverySubEnvironmentBack) {
  for (int threads : {1, 3}) {
    VectorEnvironment v(tick_config(), 8, AutoresetMode::kSameStep, threads);
    VectorStepResult out;
    v.reset(std::optional<std::uint64_t>(5), &out);
    const auto before = checksums(v);
    std::atomic<int> polls{0};
    const std::vector<double> actions(8, 0.1);
    // Stops after 5 sub-environments have been stepped.
    EXPECT_THROW(v.step(actions.data(), actions.size(), &out, 1, [&] { return ++polls > 5; }),
                 StepInterrupted);
    EXPECT_EQ(checksums(v), before) << threads << " threads";
    // Never stopped: the same as step() without a check.
    VectorEnvironment w(tick_config(), 8, AutoresetMode::kSameStep, threads);
    VectorStepResult a, b;
    w.reset(std::optional<std::uint64_t>(5), &a);
    v.step(actions.data(), actions.size(), &a, 1, [] { return false; });
    w.step(actions, &b);
    EXPECT_EQ(flatten(a), flatten(b));
    EXPECT_EQ(checksums(v), checksums(w));
  }
}

TEST(VectorEnvironmentTest, SetStatesIsAllOrNothing) {
  VectorEnvironment v(tick_config(), 2);
  VectorStepResult out;
  v.reset(std::optional<std::uint64_t>(1), &out);
  const std::string start0 = v.get_state(0), start1 = v.get_state(1);
  v.step(std::vector<double>{0.1, 0.1}, &out);
  const auto stepped = checksums(v);
  std::string corrupt = start1;
  corrupt[corrupt.size() / 2] ^= 0x40;  // checksum mismatch
  try {
    v.set_states({start0, corrupt});
    ADD_FAILURE() << "a corrupt blob was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("env 1: invalid environment state"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(checksums(v), stepped);
  EXPECT_THROW(v.set_states({start0}), std::invalid_argument);
  v.set_states({start0, start1});
  VectorEnvironment fresh(tick_config(), 2);
  fresh.reset(std::optional<std::uint64_t>(1), &out);
  EXPECT_EQ(checksums(v), checksums(fresh));
}

// Protocol 1.1: a batch's multi-tick step equals each environment stepped alone; reset results
// carry terminated per sub-environment.
TEST(VectorEnvTest, MultiTickBatchAndTerminatedResets) {
  EnvConfig c;
  c.mode = ActionMode::kTick;
  VectorEnvironment venv(c, 3, AutoresetMode::kNextStep, 2);
  VectorStepResult r;
  venv.reset(std::uint64_t{30}, &r);
  std::vector<Environment> refs(3, Environment(c));
  for (std::size_t i = 0; i < 3; ++i) refs[i].reset(30 + i);
  const std::vector<double> actions = {0.0, 0.2, -0.2};
  for (int t = 0; t < 8; ++t) {
    venv.step(actions, &r, 30);
    for (std::size_t i = 0; i < 3; ++i) {
      if (r.autoreset[i]) {
        EXPECT_EQ(r.infos[i].ticks, 0);
        refs[i].reset();
        continue;
      }
      const StepResult s = refs[i].step({actions[i]}, 30);
      EXPECT_EQ(r.infos[i].ticks, s.info.ticks);
      EXPECT_EQ(r.rewards[i], s.reward);
      EXPECT_TRUE(
          std::equal(s.observation.begin(), s.observation.end(), r.observations.begin() + 5 * i));
      EXPECT_EQ(venv.get_state(i), refs[i].get_state());
    }
  }
  EXPECT_THROW(venv.step(actions, &r, 0), std::invalid_argument);
  std::vector<ResetOptions> opts(3);
  opts[2].post_impact = State(-0.25, 0.25, 1.2, 99.0);  // |θ̇2| > max_rate
  venv.reset({}, opts, {}, &r);
  EXPECT_EQ(r.terminated, (std::vector<std::uint8_t>{0, 0, 1}));
  EXPECT_TRUE(r.infos[2].out_of_bounds && r.infos[2].reset);
}

// Issue 16: the batch in chunks (a server's scheduler slices it) gives step()'s bytes for any
// chunking and order, on an own or shared pool; an undone step puts back every sub-environment
// bit for bit, also those it reset (next-step and same-step autoresets).
TEST(VectorEnvTest, ChunksInAnyOrderGiveTheBytesOfStep) {
  const EnvConfig c = tick_config();
  const std::size_t n = 23;
  auto run = [&](std::size_t chunk, bool reverse, ThreadPool* shared) {
    std::unique_ptr<VectorEnvironment> venv =
        shared ? std::make_unique<VectorEnvironment>(c, n, AutoresetMode::kSameStep, *shared)
               : std::make_unique<VectorEnvironment>(c, n, AutoresetMode::kSameStep, 1);
    std::mt19937_64 gen(4);
    std::uniform_real_distribution<double> u(-1, 1);
    VectorStepResult r;
    venv->reset(50, &r);
    std::vector<double> all = flatten(r), actions(n);
    for (int k = 0; k < 300; ++k) {
      for (double& a : actions) a = u(gen);
      if (chunk == 0) {
        venv->step(actions, &r);
      } else {
        venv->begin_step(actions.data(), actions.size(), &r, 1, k % 2 == 0);
        std::vector<std::pair<std::size_t, std::size_t>> ranges;
        for (std::size_t b = 0; b < n; b += chunk) ranges.emplace_back(b, std::min(n, b + chunk));
        if (reverse) std::reverse(ranges.begin(), ranges.end());
        for (const auto& [b, e] : ranges) EXPECT_TRUE(venv->step_range(b, e));
        venv->end_step(false);
      }
      const std::vector<double> f = flatten(r);
      all.insert(all.end(), f.begin(), f.end());
    }
    return all;
  };
  ThreadPool pool(2);
  const std::vector<double> ref = run(0, false, nullptr);
  EXPECT_TRUE(same_bytes(ref, run(0, false, &pool)));
  for (std::size_t chunk : {1, 5, 23}) {
    EXPECT_TRUE(same_bytes(ref, run(chunk, false, nullptr))) << chunk;
    EXPECT_TRUE(same_bytes(ref, run(chunk, true, &pool))) << chunk;
  }
}

TEST(VectorEnvTest, AnUndoneStepPutsBackEverySubEnvironment) {
  for (AutoresetMode mode : {AutoresetMode::kNextStep, AutoresetMode::kSameStep}) {
    EnvConfig c = tick_config();
    c.max_seconds = 0.05;  // an episode every 5 ticks: undone steps include resets
    c.randomization.m_H = Range{9.5, 10.5};  // a reset draws another model
    const std::size_t n = 9;
    VectorEnvironment venv(c, n, mode, 1);
    VectorStepResult r;
    venv.reset(8, &r);
    std::vector<double> actions(n, 0.2);
    int undone_resets = 0;
    for (int k = 0; k < 40; ++k) {
      std::vector<std::string> before(n);
      for (std::size_t i = 0; i < n; ++i) before[i] = venv.get_state(i);
      venv.begin_step(actions.data(), actions.size(), &r, 1, true);
      EXPECT_TRUE(venv.step_range(0, n - 3));  // the last 3 are not stepped
      for (std::size_t i = 0; i < n - 3; ++i) undone_resets += r.autoreset[i];
      venv.end_step(true);
      for (std::size_t i = 0; i < n; ++i) EXPECT_EQ(venv.get_state(i), before[i]) << k << " " << i;
      venv.step(actions, &r);  // and on: the undone step left no trace
    }
    EXPECT_GT(undone_resets, 5);
  }
}

TEST(VectorEnvTest, AStopCheckEndsARangeEarly) {
  VectorEnvironment venv(tick_config(), 6, AutoresetMode::kNextStep, 1);
  VectorStepResult r;
  venv.reset(1, &r);
  const std::string untouched = venv.get_state(4);
  std::vector<double> actions(6, 0.1);
  venv.begin_step(actions.data(), actions.size(), &r, 1, true);
  int polled = 0;
  EXPECT_FALSE(venv.step_range(0, 6, [&] { return ++polled > 3; }));
  EXPECT_EQ(polled, 4);  // envs 0-2 stepped, then stopped before env 3
  EXPECT_EQ(venv.get_state(4), untouched);
  venv.end_step(true);
  EXPECT_THROW(
      {
        venv.begin_step(actions.data(), actions.size(), &r, 1, false);
        venv.end_step(true);
      },
      std::logic_error);
}

TEST(VectorEnvTest, ChunkedResetAndStateChecksMatchTheWholeCalls) {
  const EnvConfig c = tick_config();
  VectorEnvironment whole(c, 7, AutoresetMode::kNextStep, 2),
      chunked(c, 7, AutoresetMode::kNextStep, 1);
  VectorStepResult a, b;
  whole.reset(5, &a);
  std::vector<std::optional<std::uint64_t>> seeds(7);
  for (std::size_t i = 0; i < 7; ++i) seeds[i] = 5 + i;
  const std::vector<ResetOptions> none;
  const std::vector<std::uint8_t> all;
  chunked.begin_reset(seeds, none, all, &b);
  chunked.reset_range(4, 7);
  chunked.reset_range(0, 4);
  EXPECT_TRUE(same_bytes(flatten(a), flatten(b)));
  for (std::size_t i = 0; i < 7; ++i) EXPECT_EQ(whole.get_state(i), chunked.get_state(i));
  EXPECT_NO_THROW(chunked.check_state(3, whole.get_state(3)));
  try {
    chunked.check_state(2, "garbage");
    ADD_FAILURE() << "a bad blob passed";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("env 2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace wheelgait
