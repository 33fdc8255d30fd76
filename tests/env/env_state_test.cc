// Tests of the environment state blobs (env/src/env_state.cc): save, restore, refuse.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "../../env/src/env_internal.h"  // fnv1a, to forge checksums
#include "env_test_util.h"
#include "wheelgait/environment.h"

namespace wheelgait {
namespace {

using namespace wheelgait::testing;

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

/// `blob` with the 8 bytes of `from` (found once, after the header) replaced by `to`, checksum
/// recomputed: what an attacker who knows the layout can craft.
std::string craft(std::string blob, double from, double to) {
  std::size_t at = std::string::npos;
  for (std::size_t i = 32; i + 16 <= blob.size(); ++i) {
    if (std::memcmp(&blob[i], &from, 8) == 0) {
      at = i;
      break;
    }
  }
  EXPECT_NE(at, std::string::npos);
  if (at == std::string::npos) return blob;
  std::memcpy(&blob[at], &to, 8);
  const std::uint64_t sum = env_detail::fnv1a(blob.data(), blob.size() - 8);
  std::memcpy(&blob[blob.size() - 8], &sum, 8);
  return blob;
}

TEST(EnvironmentTest, CraftedBlobsOfUnreachableStatesAreRefused) {
  // Finding 6: a crafted tick-mode blob was accepted and stepped to an observation of 1.4e163.
  Environment env(tick_config());
  env.reset(7);
  for (int k = 0; k < 20; ++k) env.step({0.2});
  ASSERT_TRUE(env.running());
  const std::string blob = env.get_state();
  const std::vector<double> obs = env.observation();
  auto error = [&](const std::string& forged) -> std::string {
    Environment victim = env;
    try {
      victim.set_state(forged);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(error(craft(blob, obs[2], 1.4e163)).find("out of bounds"), std::string::npos);
  // The parameters of the episode must be those configured (no randomization here).
  EXPECT_NE(error(craft(blob, env.config().params.k_d, 90.0)).find("gains"), std::string::npos);
  EXPECT_NE(error(craft(blob, env.config().params.m_H, 1.5)).find("parameter m_H"),
            std::string::npos);
  EXPECT_EQ(error(blob), "");
}

// The episode statistics and the seeded flag are part of the state (blob version 2).
TEST(EnvironmentTest, EpisodeStatisticsSurviveSaveRestore) {
  EnvConfig c;
  c.max_strides = 5;
  Environment env(c);
  env.reset(8);
  env.step({kTableII_T_set});
  env.step({kTableII_T_set});
  const std::string blob = env.get_state();
  StepResult end;
  while (!end.info.episode_over()) end = env.step({kTableII_T_set});
  ASSERT_TRUE(end.truncated);
  ASSERT_EQ(end.info.episode_length, 5);
  Environment fresh(c);
  fresh.set_state(blob);
  StepResult again;
  while (!again.info.episode_over()) again = fresh.step({kTableII_T_set});
  EXPECT_EQ(again.info.episode_length, 5);
  EXPECT_EQ(again.info.episode_return, end.info.episode_return);
  EXPECT_EQ(again.info.episode_time, end.info.episode_time);
  // A restored environment that was seeded is not reseeded from entropy at its next reset.
  EXPECT_TRUE(same_bytes(env.reset(), fresh.reset()));
  // A version 1 blob is refused, naming the version.
  std::string old = blob;
  const std::uint32_t v1 = 1;
  std::memcpy(&old[8], &v1, sizeof v1);
  const std::uint64_t resealed = env_detail::fnv1a(old.data(), old.size() - 8);
  std::memcpy(&old[old.size() - 8], &resealed, sizeof resealed);
  try {
    fresh.set_state(old);
    ADD_FAILURE() << "a version 1 blob was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("version"), std::string::npos) << e.what();
  }
}

// Issue 17, finding 8: a stride-mode blob (taken between strides) leaves out the steppers, so a
// full default batch of 4,096 blobs, each with its 32-byte MAC and 3 bytes of protobuf framing,
// fits the default 16 MiB message (4,930 bytes a blob before: 20.2 MB). A tick-mode blob taken
// mid-stride keeps only the active stepper (format 5; format 4 kept all three, 4,008 bytes), so a
// full batch of those fits too, and still restores bit for bit (SaveRestoreContinuesBitForBit).
TEST(EnvironmentTest, StrideModeBlobsFitAFullBatchInOneMessage) {
  EnvConfig c;
  Environment env(c);
  env.reset(5);
  std::size_t largest = env.get_state().size();
  for (int k = 0; k < 6; ++k) {
    if (env.step({kTableII_T_set}).info.episode_over()) env.reset();
    largest = std::max(largest, env.get_state().size());
  }
  EXPECT_LE(largest, 1024u);
  EXPECT_LT(4096 * (largest + 32 + 3), std::size_t{16} << 20);
  // Mid-stride on the zero dynamics (zero residual), then on the full model (a residual).
  Environment tick(tick_config());
  tick.reset(7);
  for (int k = 0; k < 20; ++k) tick.step({0.0});
  const std::size_t zero = tick.get_state().size();
  EXPECT_EQ(zero, largest + sizeof(Walker::StepperFlags) + sizeof(TaylorStepper<2>));
  for (int k = 0; k < 3; ++k) tick.step({0.2});
  const std::size_t full = tick.get_state().size();
  // The full model's default stepper under the baseline controller: the Taylor stepper.
  EXPECT_EQ(full, largest + sizeof(Walker::StepperFlags) + sizeof(TaylorStepper<4>));
  EXPECT_LT(4096 * (full + 32 + 4), std::size_t{16} << 20);
}

}  // namespace
}  // namespace wheelgait
