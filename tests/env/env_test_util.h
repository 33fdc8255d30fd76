// Helpers shared by the tests of the RL environment (environment, env_config, env_state).
#pragma once

#include <cstring>
#include <random>
#include <vector>

#include "wheelgait/environment.h"

namespace wheelgait::testing {

inline constexpr double kTableII_T_set = 1.12842;         // Table II as printed
inline constexpr double kFixedPointT_set = 1.1284205476;  // SPEC.md test vector 2

inline EnvConfig tick_config() {
  EnvConfig c;
  c.mode = ActionMode::kTick;
  return c;
}

// A config with every source of randomness on.
inline EnvConfig noisy_config(ActionMode mode) {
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
inline std::vector<double> random_action(const Environment& env, std::mt19937_64* gen) {
  std::uniform_real_distribution<double> unit(0, 1);
  if (env.config().mode == ActionMode::kTick)
    return {env.config().u_max * 0.2 * (2 * unit(*gen) - 1)};
  std::vector<double> a = {1.08 + 0.08 * unit(*gen)};
  if (env.config().stride_action_alpha) a.push_back(0.48 + 0.04 * unit(*gen));
  return a;
}

// Runs `steps` steps (resetting with no seed when an episode ends) and returns every observation,
// reward and info field concatenated as doubles.
inline std::vector<double> trajectory(Environment* env, std::uint64_t seed, int steps,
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

inline bool same_bytes(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

}  // namespace wheelgait::testing
