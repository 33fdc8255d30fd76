// The reinforcement-learning environment over the walker: one episode of strides on the slope,
// stepped a stride at a time (the action is the baseline controller's T_set, and optionally α) or
// a control tick at a time (the action is a residual hip torque). No I/O, no transport.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "wheelgait/parameters.h"
#include "wheelgait/stride.h"

namespace wheelgait {

/// How actions are taken, fixed at creation.
enum class ActionMode {
  /// One action per walking step: [T_set] or [T_set, α]; one whole stride under the baseline
  /// controller. Observation: the post-impact state [θ1, θ2, θ̇1, θ̇2].
  kStride,
  /// One action per control period dt: [u_residual], a hip torque [N·m] added to the baseline
  /// controller and held over the tick. Observation: [θ1, θ2, θ̇1, θ̇2, time since last impact].
  kTick,
};
std::string_view to_string(ActionMode mode);          ///< "stride" | "tick"
ActionMode parse_action_mode(std::string_view name);  ///< throws std::invalid_argument

/// A closed interval [low, high] sampled uniformly (low == high gives a constant).
struct Range {
  double low = 0;
  double high = 0;
};

/// Reward weights. The reward of one step is documented per mode:
///
/// Stride mode, a stride ending in a valid impact (post-impact state x^(k+1)):
///   r = survival - velocity_change · |θ̇1^(k+1) - θ̇1^(k)|
/// where θ̇1^(k) is the post-impact θ̇1 at the start of the stride (the paper's Fig. 3 quantity),
/// so that a steady gait (a fixed point of the return map) scores highest.
///
/// Tick mode, per tick of length dt with residual u:
///   r = progress · ΔX_hip - torque · u² · dt + stride · (strides completed in the tick)
/// where ΔX_hip [m] is the hip's advance down the slope over the tick.
///
/// Both modes: a step that ends in a failure (terminated) gets, instead of / in addition to the
/// above, -failure: in stride mode r = -failure; in tick mode the tick's progress and torque terms
/// are kept and -failure is added.
struct RewardWeights {
  double survival = 1.0;         ///< stride mode, per valid stride
  double velocity_change = 1.0;  ///< stride mode, per rad/s of |Δθ̇1⁺|
  double progress = 1.0;         ///< tick mode, per metre of hip advance
  double torque = 0.001;         ///< tick mode, per (N·m)²·s of residual torque
  double stride = 1.0;           ///< tick mode, per completed stride
  double failure = 0.0;          ///< both modes, on a failure
};

/// Domain randomization: each range that is set is sampled uniformly at every reset from the
/// environment's own generator (in the order phi, m_H, m_L, a, b) and replaces that parameter
/// of EnvConfig::params for the episode; the Model is rebuilt from it.
struct DomainRandomization {
  std::optional<Range> phi;  ///< slope [rad]
  std::optional<Range> m_H;  ///< hip mass [kg]
  std::optional<Range> m_L;  ///< leg mass [kg]
  std::optional<Range> a;    ///< leg tip to leg mass [m]
  std::optional<Range> b;    ///< leg mass to hip [m]
};

/// Seeded noise on the start (Eq. 20) at reset, uniform in [-w, w], drawn after the domain
/// randomization. Zero widths draw nothing.
struct StartNoise {
  double dtheta_minus = 0;  ///< added to θ̇⁻ (both legs) [rad/s]
  double dtheta = 0;        ///< added to each pre-impact angular velocity independently [rad/s]
};

/// The environment's default integration options: SimulationOptions with rtol = atol = 1e-8 and
/// record_interval = 0, where the stride of failure is the reference's (work_precision_bench): a
/// post-impact state is within ~1e-11 of the converged one and a tick of 0.01 s costs under 1 µs.
/// Tighten EnvConfig::sim.rtol / atol for reference work: tick and stride mode agree to 1e-7 over
/// ten strides of the unstable Table II gait (×3.8 a stride) only from about 1e-11.
SimulationOptions default_env_simulation_options();

/// Everything an environment is made from. Plain data: copy, edit, validate.
struct EnvConfig {
  /// Model and baseline controller parameters (Table I/II by default), gait included.
  /// Tick mode uses params.T_set and params.alpha for the baseline; stride mode without α in the
  /// action uses params.alpha.
  Parameters params;
  /// Integration and event options: tolerances, t_max, early-contact and lift-off policies, μ.
  /// record_interval must be 0.
  SimulationOptions sim = default_env_simulation_options();
  ActionMode mode = ActionMode::kStride;
  /// Stride mode: the action is [T_set, α] instead of [T_set].
  bool stride_action_alpha = false;
  Range T_set_bounds{0.5, 2.0};  ///< stride mode action bounds on T_set [s]
  Range alpha_bounds{0.2, 1.2};  ///< stride mode action bounds on α [rad], within (0, π)
  double dt = 0.01;              ///< tick mode control period [s], in [1e-4, 0.1]
  double u_max = 5.0;            ///< tick mode residual bound |u| ≤ u_max [N·m], > 0
  double dtheta_minus = 1.5;     ///< θ̇⁻ of the start, Eq. (20) [rad/s]
  StartNoise start_noise;
  int max_strides = 100;   ///< truncate after this many completed strides; 0: no limit
  double max_seconds = 0;  ///< truncate once episode time reaches this [s]; 0: no limit
  double max_rate = 50;    ///< declared observation bound on |θ̇1|, |θ̇2| [rad/s]
  RewardWeights reward;
  DomainRandomization randomization;

  /// Throws std::invalid_argument naming the first offending value (e.g. "dt = 0.5: must be in
  /// [1e-4, 0.1]"), including params.validate(), sim.validate() and the parameters at both ends
  /// of every randomization range. An environment's simulation options are bounded tighter than
  /// SimulationOptions::validate()'s, to bound the work of a step: rtol and atol in [1e-12, 1e-2],
  /// h_max in [1e-4, 1] s, t_max in [0.01, 100] s, max_steps in [1, 100000] (the default).
  void validate() const;
};

/// Names, shape (flat, one dimension) and per-element bounds of an observation or an action.
struct Spec {
  std::vector<std::string> names;
  std::vector<double> low;
  std::vector<double> high;
  std::size_t size() const { return names.size(); }
  /// True when every element of x[0..size()) is finite and within [low, high].
  bool contains(const double* x) const;
};
bool operator==(const Spec& a, const Spec& b);
inline bool operator!=(const Spec& a, const Spec& b) { return !(a == b); }

/// Per-episode overrides of the start, for one reset. At most one of the two may be set.
struct ResetOptions {
  /// Start from Eq. (20) with this θ̇⁻ instead of EnvConfig::dtheta_minus (noise still applies).
  std::optional<double> dtheta_minus;
  /// Start from this post-impact state [θ1, θ2, θ̇1, θ̇2] directly (no noise, no impact map).
  std::optional<State> post_impact;
};

/// What happened in one step (or a reset, where the counters are zero and `reset` is set).
struct StepInfo {
  /// How the last stride that ended in this step ended. Meaningful only when stride_ended: it is
  /// kImpact when no stride ended (tick mode mid-stride, and every reset), which the wire
  /// protocol reports as OUTCOME_NONE. A failure outcome means terminated.
  Outcome outcome = Outcome::kImpact;
  bool reset = false;          ///< this is the info of a reset (no stride ended)
  bool stride_ended = false;   ///< a stride ended in this step (always, in stride mode)
  bool early_contact = false;  ///< a stride that ended in this step landed before T_set
  /// The observation left its declared bounds (Spec::contains false): the episode is
  /// terminated with the outcome of the stride (kImpact if it was walking).
  bool out_of_bounds = false;
  int strides = 0;         ///< completed strides (valid impacts) in the episode so far
  double stride_time = 0;  ///< period of the last stride that ended in this step [s], else 0
  /// Post-impact state [θ1, θ2, θ̇1, θ̇2] of the last stride that ended in a valid impact in this
  /// step, exact (from the located event, Eq. 9; in tick mode the observation is the state at
  /// the end of the tick, later); zeros when none did.
  std::array<double, 4> post_impact{};
  /// Episode time [s] at which the last stride that ended in this step ended (its impact or
  /// failure); 0 when none did. Its phase time is stride_time.
  double stride_end_time = 0;
  /// Minimum Fz [N] of the stride(s) this step touched, each since its own start (the walker
  /// tracks extremes per stride): stride mode: over the stride; tick mode: the current stride's
  /// minimum so far (and of any stride that ended in the tick). +inf when nothing was sampled.
  double fz_min = 0;
  double hip_work = 0;      ///< hip work ∫ u ẏ dt over this step [J]
  double distance = 0;      ///< hip advance down the slope since reset [m]
  double time = 0;          ///< episode time [s]
  bool terminated = false;  ///< the episode ended in a failure (or left the bounds)
  bool truncated = false;   ///< the episode hit max_strides or max_seconds
  /// Tick mode: the hip torque u = baseline + residual [N·m] and the ground reaction Fx, Fz [N]
  /// (Eq. 4) at the end of the step (of its last tick; after a failure, at the failure; after a
  /// reset, at the start with zero residual). Stride mode: 0.
  double u = 0, fx = 0, fz = 0;
  /// Ticks taken in this step (tick mode, see Environment::step_unchecked); 1 in stride mode; 0
  /// for a reset.
  int ticks = 0;
  /// Episode statistics (as Gymnasium's RecordEpisodeStatistics), set only on the step that ends
  /// the episode (episode_over()), 0 otherwise: the sum of its rewards, the actions applied
  /// (stride mode: strides stepped; tick mode: ticks, however many a step holds), its
  /// simulated time [s].
  double episode_return = 0;
  int episode_length = 0;
  double episode_time = 0;
  /// The episode is over (terminated or truncated): step() needs a reset() first.
  bool episode_over() const { return terminated || truncated; }
};

/// One step's result (the allocating form; see Environment::step_into for the other).
struct StepResult {
  std::vector<double> observation;
  double reward = 0;
  bool terminated = false;
  bool truncated = false;
  StepInfo info;
};

/// An in-memory copy of an Environment's mutable state (no configuration, specs or model), to
/// undo steps and resets in place: Environment::save fills it without allocating and
/// Environment::restore puts the state back bit for bit (VectorEnvironment's deadline rollback).
/// Unlike get_state it is not serialized, versioned or authenticated: restore it only into the
/// environment that saved it. Of the walker's steppers it keeps only the one in use, and only
/// while a stride is under way (Walker::Steppers says why that is enough): about 2.2 KB on the
/// zero dynamics, 3 KB on the full model, 0.9 KB between strides.
class EnvSnapshot {
 private:
  friend class Environment;
  Parameters params;
  Walker::Core walker;
  Walker::StepperFlags flags;
  alignas(16) unsigned char stepper[Walker::kMaxStepperBytes];  ///< the active one's bytes
  std::array<std::uint64_t, 4> rng{};
  bool seeded = false, has_episode = false, running = false;
  State post = State::Zero();
  double stance_x = 0, hip_x0 = 0, hip_x = 0, time = 0, episode_return = 0;
  std::int64_t ticks = 0, episode_length = 0;
  std::array<double, 5> obs{};
  StepInfo info;
};

/// One RL environment. Not thread-safe; distinct environments are independent (no shared
/// mutable state), so a batch may step them on any threads. Copyable: a copy continues
/// identically.
///
/// Lifecycle: reset() → step()* until info.episode_over() → reset() ... Stepping before the first
/// reset or after the episode is over throws std::logic_error and changes nothing.
///
/// Randomness: one generator per environment (xoshiro256** seeded through splitmix64, both
/// specified bit for bit, so results are portable). reset(seed) reseeds it; reset(nullopt)
/// continues its stream, and on an environment never seeded first seeds it from OS entropy
/// (std::random_device), as Gymnasium does: unseeded environments start differently, seeded ones
/// are reproducible bit for bit. It draws only at reset (randomization, then start noise).
class Environment {
 public:
  /// Validates `config` (throws std::invalid_argument). The environment must be reset before
  /// its first step.
  explicit Environment(const EnvConfig& config);
  Environment(const Environment&);
  Environment& operator=(const Environment&);
  Environment(Environment&&) noexcept;
  Environment& operator=(Environment&&) noexcept;
  ~Environment();

  const EnvConfig& config() const;
  /// Declared once at creation from the config. Stride mode: θ1, θ2 ∈ [-π, π] (normal gait) or
  /// θ1 ∈ [-π, π], θ2 ∈ [-π, 3π] (wheel gait), rates ∈ [-max_rate, max_rate]; tick mode adds
  /// "time_since_impact" ∈ [0, sim.t_max].
  const Spec& observation_spec() const;
  /// Stride mode: "T_set" ∈ T_set_bounds (and "alpha" ∈ alpha_bounds); tick mode: "u_residual"
  /// ∈ [-u_max, u_max].
  const Spec& action_spec() const;

  /// Starts an episode: reseeds the generator if `seed` is set, samples the randomization, builds
  /// the model, applies the Eq. (20) impact (θ̇⁻ from the config or options, plus noise) or takes
  /// options.post_impact. Returns the first observation. Throws std::invalid_argument on bad
  /// options (nothing changes then).
  std::vector<double> reset(std::optional<std::uint64_t> seed = std::nullopt,
                            const ResetOptions& options = {});
  /// Allocation-free reset: writes observation_spec().size() doubles to `observation` and the
  /// reset info (zero counters) to `info` (may be null). A start outside the declared
  /// observation bounds (e.g. options.post_impact with a rate above max_rate) is not refused: the
  /// info reports it terminated with out_of_bounds, and running() is false.
  void reset_into(std::optional<std::uint64_t> seed, const ResetOptions& options,
                  double* observation, StepInfo* info);
  /// Throws std::invalid_argument if reset() would reject `options` (both set, a non-finite
  /// value). Does not change anything.
  void validate_reset_options(const ResetOptions& options) const;

  /// Throws std::invalid_argument unless `size` == action_spec().size() and every element is
  /// finite and within its bounds. Does not change anything.
  void validate_action(const double* action, std::size_t size) const;

  /// Throws std::invalid_argument unless `max_ticks` is valid for this mode: ≥ 1 in tick mode,
  /// exactly 1 in stride mode.
  void validate_ticks(int max_ticks) const;

  /// One step (see ActionMode). Validates the action first.
  StepResult step(const std::vector<double>& action, int max_ticks = 1);
  /// Allocation-free step: writes observation_spec().size() doubles to `observation`; `reward`
  /// and `info` receive the rest (info carries terminated / truncated).
  void step_into(const double* action, std::size_t size, double* observation, double* reward,
                 StepInfo* info, int max_ticks = 1);
  /// As step_into, with the action and max_ticks already validated (for batches).
  ///
  /// Multi-tick steps (tick mode, max_ticks = k > 1): the action is held for k ticks, or until
  /// a stride ends (impact or failure) or the episode ends, whichever is first; the tick in which
  /// the stride ends is completed. The result is the last tick's observation and info with
  /// reward = r1 + r2 + ... (summed in order), hip_work summed, fz_min the least and `ticks` the
  /// count: bit for bit what the same ticks taken one at a time give (and the same state after;
  /// last_info() is the last tick's).
  void step_unchecked(const double* action, double* observation, double* reward, StepInfo* info,
                      int max_ticks = 1);

  /// True after reset() until the episode is over.
  bool running() const;
  /// True once reset() has been called at least once.
  bool has_episode() const;
  /// The current observation (of the last reset or step); zeros before the first reset.
  void observation(double* out) const;
  std::vector<double> observation() const;
  /// The info of the last reset or step.
  const StepInfo& last_info() const;
  /// The parameters of the current episode (after randomization).
  const Parameters& episode_parameters() const;

  /// An opaque, versioned snapshot of everything mutable (model parameters of the episode, walker
  /// state including the integrator, stance leg position, phase time, trajectory coefficients,
  /// counters, last observation and info, generator state). set_state() on an environment with
  /// the same configuration continues bit for bit as the saved one would have. Host byte order.
  std::string get_state() const;
  /// Restores get_state()'s blob. Throws std::invalid_argument on a truncated, corrupt or
  /// foreign blob (wrong magic, version, or a different configuration); nothing changes then.
  void set_state(std::string_view blob);
  /// Saves everything a step or a reset changes into `snapshot` (a copy of plain data).
  void save(EnvSnapshot* snapshot) const;
  /// Puts back the state of save(); steps and resets in between are undone bit for bit (the
  /// episode's model is rebuilt if a reset changed it).
  void restore(const EnvSnapshot& snapshot);
  /// A 64-bit hash (FNV-1a) of the mutable state: equal states give equal checksums.
  std::uint64_t state_checksum() const;
  /// A 64-bit hash of the configuration: blobs are accepted only by an environment whose
  /// configuration hashes the same.
  std::uint64_t config_hash() const;

 private:
  struct Impl;
  /// save and restore: the episode's fields that EnvSnapshot and Impl both hold, either way.
  template <class From, class To>
  static void copy_episode(const From& from, To* to);
  std::unique_ptr<Impl> impl_;
};

}  // namespace wheelgait
