#include "wheelgait/vector_env.h"

#include <atomic>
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

VectorEnvironment::VectorEnvironment(const EnvConfig& config, std::size_t num_envs,
                                     AutoresetMode autoreset, ThreadPool& pool)
    : VectorEnvironment(copies(config, num_envs), autoreset, pool) {}

VectorEnvironment::VectorEnvironment(const std::vector<EnvConfig>& configs, AutoresetMode autoreset,
                                     int threads)
    : envs_(make_envs(configs)),
      autoreset_(autoreset),
      own_pool_(std::make_unique<ThreadPool>(threads)),
      pool_(own_pool_.get()) {}

VectorEnvironment::VectorEnvironment(const std::vector<EnvConfig>& configs, AutoresetMode autoreset,
                                     ThreadPool& pool)
    : envs_(make_envs(configs)), autoreset_(autoreset), pool_(&pool) {}

VectorEnvironment::~VectorEnvironment() = default;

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

void VectorEnvironment::check_state(std::size_t i, std::string_view blob) const {
  check_index(i);
  try {
    Environment probe = envs_[i];
    probe.set_state(blob);
  } catch (const std::exception& e) {
    throw std::invalid_argument("env " + std::to_string(i) + ": " + e.what());
  }
}

void VectorEnvironment::set_states(const std::vector<std::string_view>& blobs) {
  if (blobs.size() != envs_.size())
    throw std::invalid_argument("invalid set_states of " + std::to_string(blobs.size()) +
                                " blobs: expected " + std::to_string(envs_.size()));
  // Every blob is tried on a copy first (one at a time: memory for one sub-environment, not N),
  // then committed; restoring depends only on the blob and the configuration, so the second
  // pass cannot fail once the first has passed.
  for (std::size_t i = 0; i < blobs.size(); ++i) check_state(i, blobs[i]);
  for (std::size_t i = 0; i < blobs.size(); ++i) envs_[i].set_state(blobs[i]);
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
  begin_reset(seeds, options, mask, out);
  pool_->parallel_for(envs_.size(),
                      [this](std::size_t begin, std::size_t end) { reset_range(begin, end); });
}

void VectorEnvironment::begin_reset(const std::vector<std::optional<std::uint64_t>>& seeds,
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
  pending_ = Pending{};
  pending_.out = out;
  pending_.seeds = &seeds;
  pending_.options = &options;
  pending_.mask = &mask;
}

void VectorEnvironment::reset_range(std::size_t begin, std::size_t end) {
  const std::size_t o = observation_size();
  const ResetOptions none;
  VectorStepResult* out = pending_.out;
  const auto& seeds = *pending_.seeds;
  const auto& options = *pending_.options;
  const auto& mask = *pending_.mask;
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
}

void VectorEnvironment::step(const double* actions, std::size_t size, VectorStepResult* out,
                             int max_ticks, const std::function<bool()>& stop) {
  begin_step(actions, size, out, max_ticks, static_cast<bool>(stop));
  std::atomic<bool> stopped{false};
  pool_->parallel_for(envs_.size(), [&](std::size_t begin, std::size_t end) {
    if (!stop) {
      step_range(begin, end);
      return;
    }
    if (!step_range(begin, end, [&] { return stopped.load(std::memory_order_relaxed) || stop(); }))
      stopped = true;
  });
  end_step(stopped);
  if (stopped) throw StepInterrupted();
}

void VectorEnvironment::begin_step(const double* actions, std::size_t size, VectorStepResult* out,
                                   int max_ticks, bool undoable) {
  const std::size_t n = envs_.size(), a = action_size();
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
  if (undoable) {
    saved_.resize(n);  // kept for the next undoable step: saving then allocates nothing
    changed_.assign(n, 0);
  }
  pending_ = Pending{};
  pending_.actions = actions;
  pending_.out = out;
  pending_.max_ticks = max_ticks;
  pending_.undoable = undoable;
}

bool VectorEnvironment::step_range(std::size_t begin, std::size_t end,
                                   const std::function<bool()>& stop) {
  const std::size_t a = action_size(), o = observation_size();
  const ResetOptions none;
  const AutoresetMode mode = autoreset_;
  // Locals: the stores through `out` below could alias the members, which would be read again.
  VectorStepResult* out = pending_.out;
  const double* actions = pending_.actions;
  const int max_ticks = pending_.max_ticks;
  const bool undoable = pending_.undoable, check_stop = static_cast<bool>(stop);
  for (std::size_t i = begin; i < end; ++i) {
    if (check_stop && stop()) return false;
    Environment& e = envs_[i];
    if (undoable) {
      e.save(&saved_[i]);
      changed_[i] = 1;
    }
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
  return true;
}

void VectorEnvironment::end_step(bool undo) {
  if (undo) {
    if (!pending_.undoable) throw std::logic_error("end_step(undo) after a step not undoable");
    for (std::size_t i = 0; i < envs_.size(); ++i) {
      if (changed_[i]) envs_[i].restore(saved_[i]);
    }
  }
  pending_ = Pending{};
}

}  // namespace wheelgait
