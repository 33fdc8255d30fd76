// Private to environment.cc and env_state.cc: the environment's data and its generator.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "wheelgait/environment.h"

namespace wheelgait {
namespace env_detail {

/// xoshiro256** 1.0 (Blackman & Vigna), seeded through splitmix64: specified bit for bit.
struct Rng {
  std::array<std::uint64_t, 4> s{};

  static std::uint64_t splitmix64(std::uint64_t* x) {
    std::uint64_t z = (*x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  void seed(std::uint64_t seed) {
    for (std::uint64_t& w : s) w = splitmix64(&seed);
  }
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t next() {
    const std::uint64_t result = rotl(s[1] * 5, 7) * 9;
    const std::uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
  }
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double low, double high) { return low + (high - low) * uniform(); }
};

/// FNV-1a, 64 bit.
inline std::uint64_t fnv1a(const void* data, std::size_t n,
                           std::uint64_t h = 0xcbf29ce484222325ULL) {
  const unsigned char* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}

/// Everything an environment holds. The mutable part is what get_state serializes.
struct EnvData {
  // Constant after construction.
  EnvConfig config;
  Spec observation_spec, action_spec;
  std::uint64_t config_hash = 0;

  // Mutable.
  Parameters params;  ///< of the current episode (after randomization)
  Walker walker;      ///< tick mode: the stride in progress; stride mode: the last stride
  Rng rng;
  bool seeded = false;  ///< the generator was seeded (by a seed, or from entropy once)
  bool has_episode = false;
  bool running = false;
  State post = State::Zero();  ///< stride mode: the post-impact state the next stride starts at
  double stance_x = 0;         ///< stride mode: the stance tip of the next stride [m]
  double hip_x0 = 0;           ///< hip X at reset [m]
  double hip_x = 0;            ///< hip X now [m]
  std::int64_t ticks = 0;      ///< tick mode: ticks taken in the episode
  double time = 0;             ///< episode time [s]
  double episode_return = 0;   ///< sum of the episode's rewards so far
  std::int64_t episode_length = 0;  ///< actions applied in the episode (strides or ticks)
  std::array<double, 5> obs{};
  StepInfo info;

  explicit EnvData(const EnvConfig& c);
};

/// The blob of get_state / set_state (env_state.cc).
std::string serialize(const EnvData& d);
/// Parses `blob` into `d` (a copy the caller commits). Throws std::invalid_argument.
void deserialize(std::string_view blob, EnvData* d);
/// Hash of every configuration field (env_state.cc).
std::uint64_t hash_config(const EnvConfig& c);

}  // namespace env_detail
}  // namespace wheelgait
