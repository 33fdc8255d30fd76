#include "wheelgait/vector_env.h"

#include <stdexcept>

namespace wheelgait {
namespace {

std::vector<Environment> make_envs(const std::vector<EnvConfig>& configs) {
  if (configs.empty()) throw std::invalid_argument("invalid VectorEnvironment: no environments");
  std::vector<Environment> envs;
  envs.reserve(configs.size());
  for (std::size_t i = 0; i < configs.size(); ++i) {
    try {
      envs.emplace_back(configs[i]);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("env " + std::to_string(i) + ": " + e.what());
    }
    if (envs[i].observation_spec() != envs[0].observation_spec() ||
        envs[i].action_spec() != envs[0].action_spec()) {
      throw std::invalid_argument("env " + std::to_string(i) +
                                  ": observation or action spec differs from env 0's");
    }
  }
  return envs;
}

std::vector<EnvConfig> copies(const EnvConfig& config, std::size_t n) {
  if (n == 0) throw std::invalid_argument("invalid num_envs = 0: must be >= 1");
  return std::vector<EnvConfig>(n, config);
}

}  // namespace

std::string_view to_string(AutoresetMode mode) {
  switch (mode) {
    case AutoresetMode::kNextStep:
      return "next_step";
    case AutoresetMode::kSameStep:
      return "same_step";
    default:
      return "disabled";
  }
}

AutoresetMode parse_autoreset_mode(std::string_view name) {
  if (name == "next_step") return AutoresetMode::kNextStep;
  if (name == "same_step") return AutoresetMode::kSameStep;
  if (name == "disabled") return AutoresetMode::kDisabled;
  throw std::invalid_argument("unknown autoreset mode '" + std::string(name) +
                              "' (expected next_step|same_step|disabled)");
}

VectorEnvironment::VectorEnvironment(const EnvConfig& config, std::size_t num_envs,
                                     AutoresetMode autoreset, int threads)
    : VectorEnvironment(copies(config, num_envs), autoreset, threads) {}

VectorEnvironment::VectorEnvironment(const std::vector<EnvConfig>& configs, AutoresetMode autoreset,
                                     int threads)
    : envs_(make_envs(configs)), autoreset_(autoreset), pool_(threads) {}

void VectorEnvironment::check_index(std::size_t i) const {
  if (i >= envs_.size())
    throw std::invalid_argument("invalid env index " + std::to_string(i) + ": num_envs is " +
                                std::to_string(envs_.size()));
}

const Environment& VectorEnvironment::env(std::size_t i) const {
  check_index(i);
  return envs_[i];
}

std::string VectorEnvironment::get_state(std::size_t i) const {
  check_index(i);
  return envs_[i].get_state();
}

void VectorEnvironment::set_state(std::size_t i, std::string_view blob) {
  check_index(i);
  envs_[i].set_state(blob);
}

void VectorEnvironment::resize(VectorStepResult* out) const {
  const std::size_t n = envs_.size(), o = observation_size();
  out->observations.resize(n * o);
  out->rewards.resize(n);
  out->terminated.resize(n);
  out->truncated.resize(n);
  out->infos.resize(n);
  out->autoreset.resize(n);
  if (autoreset_ == AutoresetMode::kSameStep) {
    out->final_observations.resize(n * o);
    out->final_infos.resize(n);
  } else {
    out->final_observations.clear();
    out->final_infos.clear();
  }
}

void VectorEnvironment::reset(std::optional<std::uint64_t> seed, VectorStepResult* out) {
  std::vector<std::optional<std::uint64_t>> seeds;
  if (seed) {
    seeds.resize(envs_.size());
    for (std::size_t i = 0; i < envs_.size(); ++i) seeds[i] = *seed + i;
  }
  reset(seeds, {}, {}, out);
}

void VectorEnvironment::reset(const std::vector<std::optional<std::uint64_t>>& seeds,
                              const std::vector<ResetOptions>& options,
                              const std::vector<std::uint8_t>& mask, VectorStepResult* out) {
  const std::size_t n = envs_.size();
  auto check_size = [n](const char* name, std::size_t size) {
    if (size != 0 && size != n)
      throw std::invalid_argument(std::string("invalid reset ") + name + " of size " +
                                  std::to_string(size) + ": expected 0 or " + std::to_string(n));
  };
  check_size("seeds", seeds.size());
  check_size("options", options.size());
  check_size("mask", mask.size());
  for (std::size_t i = 0; i < options.size(); ++i) {
    try {
      envs_[i].validate_reset_options(options[i]);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("env " + std::to_string(i) + ": " + e.what());
    }
  }
  resize(out);
  const std::size_t o = observation_size();
  const ResetOptions none;
  pool_.parallel_for(n, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      double* obs = out->observations.data() + i * o;
      out->rewards[i] = 0;
      const bool selected = mask.empty() || mask[i] != 0;
      out->autoreset[i] = selected;
      if (selected) {
        envs_[i].reset_into(seeds.empty() ? std::nullopt : seeds[i],
                            options.empty() ? none : options[i], obs, &out->infos[i]);
      } else {
        envs_[i].observation(obs);
        out->infos[i] = envs_[i].last_info();
      }
      out->terminated[i] = out->infos[i].terminated;
      out->truncated[i] = out->infos[i].truncated;
    }
  });
}

void VectorEnvironment::step(const double* actions, std::size_t size, VectorStepResult* out,
                             int max_ticks) {
  const std::size_t n = envs_.size(), a = action_size(), o = observation_size();
  envs_.front().validate_ticks(max_ticks);
  if (size != n * a)
    throw std::invalid_argument("invalid actions of size " + std::to_string(size) + ": expected " +
                                std::to_string(n) + " x " + std::to_string(a));
  for (std::size_t i = 0; i < n; ++i) {
    const Environment& e = envs_[i];
    try {
      e.validate_action(actions + i * a, a);
    } catch (const std::invalid_argument& err) {
      throw std::invalid_argument("env " + std::to_string(i) + ": " + err.what());
    }
    if (!e.has_episode())
      throw std::logic_error("env " + std::to_string(i) + ": call reset() before step()");
    if (autoreset_ == AutoresetMode::kDisabled && !e.running())
      throw std::logic_error("env " + std::to_string(i) +
                             ": the episode is over and autoreset is disabled; reset it by mask");
  }
  resize(out);
  const ResetOptions none;
  const AutoresetMode mode = autoreset_;
  pool_.parallel_for(n, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      Environment& e = envs_[i];
      double* obs = out->observations.data() + i * o;
      StepInfo& info = out->infos[i];
      if (!e.running()) {  // next-step (or same-step after a reset that ended at once)
        e.reset_into(std::nullopt, none, obs, &info);
        out->rewards[i] = 0;
        out->terminated[i] = info.terminated;
        out->truncated[i] = info.truncated;
        out->autoreset[i] = 1;
        continue;
      }
      e.step_unchecked(actions + i * a, obs, &out->rewards[i], &info, max_ticks);
      out->terminated[i] = info.terminated;
      out->truncated[i] = info.truncated;
      out->autoreset[i] = 0;
      if (mode == AutoresetMode::kSameStep && info.episode_over()) {
        double* final_obs = out->final_observations.data() + i * o;
        for (std::size_t k = 0; k < o; ++k) final_obs[k] = obs[k];
        out->final_infos[i] = info;
        e.reset_into(std::nullopt, none, obs, &info);
        out->autoreset[i] = 1;
      }
    }
  });
}

}  // namespace wheelgait
