// A batch of N environments stepped together on a thread pool, with the autoreset modes of
// Gymnasium 1.x. No I/O, no transport.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "wheelgait/environment.h"
#include "wheelgait/thread_pool.h"

namespace wheelgait {

/// Thrown by VectorEnvironment::step when its stop check asked it to stop; nothing changed.
class StepInterrupted : public std::runtime_error {
 public:
  StepInterrupted() : std::runtime_error("the step was stopped; no sub-environment changed") {}
};

/// Gymnasium 1.x `AutoresetMode`.
enum class AutoresetMode {
  /// NEXT_STEP (default): a sub-environment whose episode ended in step t is reset in step t+1:
  /// its action is ignored and it returns the reset observation and info, reward 0,
  /// terminated = truncated = false, and `autoreset[i]` = 1.
  kNextStep,
  /// SAME_STEP: a sub-environment whose episode ends in a step is reset in that same step: it
  /// returns the reset observation and the reset info, with that step's reward, terminated and
  /// truncated; the terminal observation and info go to final_observations / final_infos with
  /// `autoreset[i]` = 1 (Gymnasium's info["final_obs"], info["final_info"]).
  kSameStep,
  /// DISABLED: nothing is reset automatically; call reset() with a mask. Stepping a batch in
  /// which a sub-environment's episode is over throws std::logic_error (nothing changes).
  kDisabled,
};
std::string_view to_string(AutoresetMode mode);  ///< "next_step" | "same_step" | "disabled"
AutoresetMode parse_autoreset_mode(std::string_view name);  ///< throws std::invalid_argument

/// Reusable output buffers of a batch step or reset (resized as needed; reuse one to avoid
/// allocation). N = num_envs(), O = observation size.
struct VectorStepResult {
  std::vector<double> observations;      ///< N × O, row-major (env i at [i·O, (i+1)·O))
  std::vector<double> rewards;           ///< N
  std::vector<std::uint8_t> terminated;  ///< N, 0 / 1
  std::vector<std::uint8_t> truncated;   ///< N, 0 / 1
  std::vector<StepInfo> infos;           ///< N
  /// N, 0 / 1: next-step: env i was reset in this step instead of stepped; same-step: env i's
  /// episode ended in this step and it was reset (final_* hold the terminal data); reset(): the
  /// env was reset by this call.
  std::vector<std::uint8_t> autoreset;
  std::vector<double> final_observations;  ///< same-step only: N × O, valid where autoreset[i]
  std::vector<StepInfo> final_infos;       ///< same-step only: N, valid where autoreset[i]
};

/// N independent environments as one batch. Each sub-environment's result depends only on its
/// own state and action, never on the thread count, the chunking or on which other
/// sub-environments are in the batch: results are bit for bit identical for any `threads`. Not
/// thread-safe (one call at a time). A server may hold one VectorEnvironment per handle; a single
/// environment is N = 1.
class VectorEnvironment {
 public:
  /// N copies of `config` (validated; throws std::invalid_argument), num_envs ≥ 1,
  /// threads ≥ 1 (the calling thread is one of them): the batch owns a pool of `threads`
  /// (threads - 1 of its own; none for 1). Sub-environments start without an episode: call
  /// reset() first.
  VectorEnvironment(const EnvConfig& config, std::size_t num_envs,
                    AutoresetMode autoreset = AutoresetMode::kNextStep, int threads = 2);
  /// As above, on a pool shared with others (which must outlive this object; one loop at a
  /// time, so share it only among batches used from one thread).
  VectorEnvironment(const EnvConfig& config, std::size_t num_envs, AutoresetMode autoreset,
                    ThreadPool& pool);
  /// One configuration per sub-environment. All must have the same observation and action
  /// specs (names, sizes, bounds); throws std::invalid_argument otherwise or if empty.
  VectorEnvironment(const std::vector<EnvConfig>& configs,
                    AutoresetMode autoreset = AutoresetMode::kNextStep, int threads = 2);
  VectorEnvironment(const std::vector<EnvConfig>& configs, AutoresetMode autoreset,
                    ThreadPool& pool);
  ~VectorEnvironment();
  VectorEnvironment(const VectorEnvironment&) = delete;
  VectorEnvironment& operator=(const VectorEnvironment&) = delete;

  std::size_t num_envs() const { return envs_.size(); }
  AutoresetMode autoreset_mode() const { return autoreset_; }
  int threads() const { return pool_->threads(); }
  std::size_t observation_size() const { return observation_spec().size(); }
  std::size_t action_size() const { return action_spec().size(); }
  /// The spec of one sub-environment (all are equal).
  const Spec& observation_spec() const { return envs_.front().observation_spec(); }
  const Spec& action_spec() const { return envs_.front().action_spec(); }

  /// Resets every sub-environment; env i is seeded with seed + i when `seed` is set (as
  /// Gymnasium's reset(seed=int)), otherwise continues its generator.
  void reset(std::optional<std::uint64_t> seed, VectorStepResult* out);
  /// Resets the sub-environments selected by `mask` (N entries, nonzero = reset; empty = all),
  /// env i seeded with seeds[i] when set (`seeds` N entries or empty) and with options[i]
  /// (`options` N entries or empty). Fills `out` for all N: reset ones with the reset
  /// observation and info (autoreset[i] = 1, reward 0), others with their current observation
  /// and last info. Everything is validated before anything changes (std::invalid_argument).
  void reset(const std::vector<std::optional<std::uint64_t>>& seeds,
             const std::vector<ResetOptions>& options, const std::vector<std::uint8_t>& mask,
             VectorStepResult* out);

  /// Steps the batch: `actions` holds N × action_size() doubles, row-major. Every action is
  /// validated (size, finite, within bounds — also those of sub-environments that the next-step
  /// mode resets instead of stepping) before any sub-environment changes: std::invalid_argument
  /// naming the env index and value. std::logic_error if a sub-environment has no episode (never
  /// reset) or, in disabled mode, its episode is over. `max_ticks` > 1 (tick mode) holds each
  /// action for up to that many ticks (Environment::step_unchecked; invalid counts are
  /// std::invalid_argument); infos[i].ticks is what env i took (0 where it was reset instead).
  ///
  /// `stop`, if given, is polled (from the pool's threads: it must be thread-safe) before each
  /// sub-environment. Once it returns true the remaining sub-environments are skipped, every
  /// sub-environment is put back as it was before the call, and StepInterrupted is thrown.
  void step(const double* actions, std::size_t size, VectorStepResult* out, int max_ticks = 1,
            const std::function<bool()>& stop = {});
  void step(const std::vector<double>& actions, VectorStepResult* out, int max_ticks = 1) {
    step(actions.data(), actions.size(), out, max_ticks);
  }

  /// The same work cut into chunks, for a scheduler of its own (a server's shared workers):
  /// step() is begin_step, step_range over [0, N) in chunks on the pool, end_step. Each
  /// sub-environment's result depends only on its own state and action, so the chunks may run in
  /// any order, on any threads, concurrently for disjoint ranges: the result is bit for bit that
  /// of step().
  ///
  /// begin_step validates as step() does (throws, changing nothing) and sizes `out`; `actions`
  /// and `out` must stay valid until end_step. With `undoable`, each sub-environment is saved
  /// (EnvSnapshot, no allocation after the first undoable step of the batch) just before it
  /// changes, so that end_step(true) can put back what ran.
  void begin_step(const double* actions, std::size_t size, VectorStepResult* out, int max_ticks,
                  bool undoable);
  /// Steps sub-environments [begin, end) of the begun step. `stop`, if given, is polled before
  /// each; once it returns true nothing more of the range is stepped and false is returned.
  bool step_range(std::size_t begin, std::size_t end, const std::function<bool()>& stop = {});
  /// Ends the begun step: keeps it, or (`undo`, after an undoable begin_step) puts every
  /// sub-environment that step_range changed back as it was.
  void end_step(bool undo);

  /// Resetting in chunks: begin_reset validates as reset() does (throws, changing nothing); the
  /// arguments must stay valid until the last reset_range, which may run as step_range does.
  void begin_reset(const std::vector<std::optional<std::uint64_t>>& seeds,
                   const std::vector<ResetOptions>& options, const std::vector<std::uint8_t>& mask,
                   VectorStepResult* out);
  void reset_range(std::size_t begin, std::size_t end);

  /// Sub-environment i, read-only (its spec, config, current observation, last info).
  const Environment& env(std::size_t i) const;
  /// Environment::get_state of sub-environment i (its pending next-step autoreset is part of it:
  /// an episode that is over is reset on the next step).
  std::string get_state(std::size_t i) const;
  /// Environment::set_state on sub-environment i; throws std::invalid_argument (also for i out of
  /// range), nothing changes then.
  void set_state(std::size_t i, std::string_view blob);
  /// Restores every sub-environment from `blobs` (N of them), all or nothing: if any blob is
  /// refused (std::invalid_argument "env i: ...", whatever the failure) no sub-environment
  /// changes.
  void set_states(const std::vector<std::string_view>& blobs);
  /// Throws what set_state(i, blob) would throw (std::invalid_argument "env i: ..."), changing
  /// nothing: set_states in chunks is check_state over every i, then set_state over every i.
  /// Thread-safe for distinct i (as set_state).
  void check_state(std::size_t i, std::string_view blob) const;

 private:
  void check_index(std::size_t i) const;
  void resize(VectorStepResult* out) const;

  std::vector<Environment> envs_;
  AutoresetMode autoreset_;
  std::unique_ptr<ThreadPool> own_pool_;  // when constructed with a thread count
  ThreadPool* pool_;
  // The begun step or reset (begin_step / begin_reset).
  struct Pending {
    const double* actions = nullptr;
    VectorStepResult* out = nullptr;
    int max_ticks = 1;
    bool undoable = false;
    const std::vector<std::optional<std::uint64_t>>* seeds = nullptr;
    const std::vector<ResetOptions>* options = nullptr;
    const std::vector<std::uint8_t>* mask = nullptr;
  } pending_;
  std::vector<EnvSnapshot> saved_;     // undoable steps: sub-environment i before it changed
  std::vector<std::uint8_t> changed_;  // undoable steps: 1 where step_range changed env i
};

}  // namespace wheelgait
