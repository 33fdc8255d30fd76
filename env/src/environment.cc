// The environment: reset, the two step modes, rewards, info (environment.h).
#include "wheelgait/environment.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>

#include "env_internal.h"
#include "invalid_value.h"
#include "wheelgait/impact.h"

namespace wheelgait {
namespace {

using detail::invalid_value;
using detail::require;

using env_detail::EnvData;

constexpr double kInf = std::numeric_limits<double>::infinity();

void require_finite(const std::string& name, double value) {
  if (!std::isfinite(value)) throw invalid_value(name, value, "must be finite");
}

double hip_position(const Walker& w, double stance_x, const State& s) {
  return stance_x + w.model().r() * std::sin(s[0]);
}

}  // namespace

struct Environment::Impl : EnvData {
  explicit Impl(const EnvConfig& c) : EnvData(c) {
    obs_size = observation_spec.size();
    action_size = action_spec.size();
    assert(obs_size >= 4 && obs_size <= obs_low.size() && action_size <= action_low.size());
    for (std::size_t i = 0; i < obs_size; ++i) {
      obs_low[i] = observation_spec.low[i];
      obs_high[i] = observation_spec.high[i];
    }
    for (std::size_t i = 0; i < action_size; ++i) {
      action_low[i] = action_spec.low[i];
      action_high[i] = action_spec.high[i];
    }
  }

  // The specs' sizes and bounds, for the checks of every step (Spec::contains, inline).
  std::size_t obs_size = 0, action_size = 0;
  std::array<double, 5> obs_low{}, obs_high{};
  std::array<double, 2> action_low{}, action_high{};

  void write_observation(const State& s, double time_since_impact) {
    for (int i = 0; i < 4; ++i) obs[i] = s[i];
    obs[4] = time_since_impact;
  }
  /// observation_spec.contains(obs): 4 elements in stride mode, 5 in tick mode.
  bool observation_in_bounds() const {
    bool in = true;
    for (std::size_t i = 0; i < 4; ++i) in &= obs[i] >= obs_low[i] && obs[i] <= obs_high[i];
    if (obs_size == 5) in &= obs[4] >= obs_low[4] && obs[4] <= obs_high[4];
    return in;  // NaN fails too
  }
  void step_stride(const double* action, double* reward);
  double step_tick(double u, double work_start, double* reward);
  void finish_step(double* reward);
  void fresh_info() {
    const int strides = info.strides;
    info = StepInfo{};
    info.strides = strides;
  }
  /// u, Fx, Fz of the tick-mode walker at the end of a step with residual `u`.
  void record_loads(double u) {
    ClosedLoopEval e;
    if (walker.finished()) {  // a failure: at the failure
      const StrideResult& r = walker.result();
      e = ClosedLoop(walker.model(), walker.trajectory(), u).evaluate(r.diagnostics.period, r.end);
    } else {
      e = walker.evaluate(u);
    }
    info.u = e.u;
    info.fx = e.lambda[0];
    info.fz = e.lambda[1];
  }
};

// Stride mode: one whole stride under the baseline controller with T_set (and α) from the action.
void Environment::Impl::step_stride(const double* action, double* reward) {
  const double T_set = action[0];
  const double alpha = config.stride_action_alpha ? action[1] : params.alpha;
  const double dtheta1_before = post[2];
  walker.begin_stride(post, T_set, alpha, stance_x);
  walker.advance(kInf);
  const StrideResult& r = walker.result();
  const StrideDiagnostics& g = r.diagnostics;
  info.stride_ended = true;
  info.outcome = r.outcome;
  info.early_contact = g.early_contact;
  info.stride_time = g.period;
  info.fz_min = g.fz_min;
  info.hip_work = g.hip_work;
  time += g.period;
  info.stride_end_time = time;
  if (r.walking()) {
    ++info.strides;
    post = r.post;
    for (int i = 0; i < 4; ++i) info.post_impact[i] = post[i];
    stance_x += g.step_length;
    write_observation(post, 0);
    hip_x = hip_position(walker, stance_x, post);
    *reward =
        config.reward.survival - config.reward.velocity_change * std::abs(post[2] - dtheta1_before);
  } else {
    info.terminated = true;
    write_observation(r.end, g.period);
    hip_x = hip_position(walker, stance_x, r.end);
    *reward = -config.reward.failure;
  }
}

// Tick mode: dt seconds with the residual held; an impact inside the tick starts the next stride
// (baseline T_set and α from the config) and the rest of the tick runs in the new stance.
// `work_start` is walker.hip_work() now; returns walker.hip_work() at the end of the tick.
inline double Environment::Impl::step_tick(double u, double work_start, double* reward) {
  const double x_start = hip_x;
  double remaining = config.dt;
  double work = -work_start, work_end = 0;
  double fz_min = kInf;
  int completed = 0;
  bool failed = false;
  while (true) {
    const double t0 = walker.phase_time();
    if (!walker.advance(remaining, u)) {
      work_end = walker.hip_work();
      work += work_end;
      fz_min = std::min(fz_min, walker.result().diagnostics.fz_min);
      const State s = walker.state();  // on a step's dense output when the tick ends inside it
      write_observation(s, walker.phase_time());
      hip_x = hip_position(walker, walker.stance_x(), s);
      break;
    }
    const StrideResult& r = walker.result();
    const StrideDiagnostics& g = r.diagnostics;
    work += g.hip_work;
    fz_min = std::min(fz_min, g.fz_min);
    info.stride_ended = true;
    info.outcome = r.outcome;
    info.early_contact = info.early_contact || g.early_contact;
    info.stride_time = g.period;
    remaining -= g.period - t0;
    info.stride_end_time = time + (config.dt - remaining);
    if (!r.walking()) {
      failed = true;
      write_observation(r.end, g.period);
      hip_x = hip_position(walker, walker.stance_x(), r.end);
      break;
    }
    ++completed;
    ++info.strides;
    const State next = r.post;
    for (int i = 0; i < 4; ++i) info.post_impact[i] = next[i];
    walker.begin_stride(next, params.T_set, params.alpha, walker.stance_x() + g.step_length);
    if (!(remaining > 0)) {
      write_observation(next, 0);
      hip_x = hip_position(walker, walker.stance_x(), next);
      break;
    }
  }
  ++ticks;
  time = failed ? time + (config.dt - remaining) : static_cast<double>(ticks) * config.dt;
  info.fz_min = fz_min;
  info.hip_work = work;
  info.terminated = failed;
  const RewardWeights& w = config.reward;
  *reward = w.progress * (hip_x - x_start) - w.torque * u * u * config.dt + w.stride * completed -
            (failed ? w.failure : 0.0);
  return work_end;
}

inline void Environment::Impl::finish_step(double* reward) {
  info.distance = hip_x - hip_x0;
  info.time = time;
  if (!info.terminated && !observation_in_bounds()) {
    info.terminated = true;
    info.out_of_bounds = true;
  }
  if (info.terminated) {
    if (info.out_of_bounds && info.outcome == Outcome::kImpact) *reward -= config.reward.failure;
  } else {
    const bool strides_done = config.max_strides > 0 && info.strides >= config.max_strides;
    const bool time_done = config.max_seconds > 0 && time >= config.max_seconds * (1 - 1e-12);
    info.truncated = strides_done || time_done;
  }
  running = !info.episode_over();
  info.ticks = 1;  // one tick or one stride (a multi-tick step's count is its caller's)
  episode_return += *reward;
  ++episode_length;
  if (!running) {
    info.episode_return = episode_return;
    info.episode_length = static_cast<int>(episode_length);
    info.episode_time = time;
  }
}

Environment::Environment(const EnvConfig& config) : impl_(std::make_unique<Impl>(config)) {}
Environment::Environment(const Environment& o) : impl_(std::make_unique<Impl>(*o.impl_)) {}
Environment& Environment::operator=(const Environment& o) {
  if (this != &o) impl_ = std::make_unique<Impl>(*o.impl_);
  return *this;
}
Environment::Environment(Environment&&) noexcept = default;
Environment& Environment::operator=(Environment&&) noexcept = default;
Environment::~Environment() = default;

const EnvConfig& Environment::config() const { return impl_->config; }
const Spec& Environment::observation_spec() const { return impl_->observation_spec; }
const Spec& Environment::action_spec() const { return impl_->action_spec; }
bool Environment::running() const { return impl_->running; }
bool Environment::has_episode() const { return impl_->has_episode; }
const StepInfo& Environment::last_info() const { return impl_->info; }
const Parameters& Environment::episode_parameters() const { return impl_->params; }
std::uint64_t Environment::config_hash() const { return impl_->config_hash; }

void Environment::observation(double* out) const {
  for (std::size_t i = 0; i < impl_->obs_size; ++i) out[i] = impl_->obs[i];
}

std::vector<double> Environment::observation() const {
  std::vector<double> out(impl_->observation_spec.size());
  observation(out.data());
  return out;
}

void Environment::validate_reset_options(const ResetOptions& o) const {
  if (o.dtheta_minus && o.post_impact)
    throw std::invalid_argument("invalid reset options: set dtheta_minus or post_impact, not both");
  if (o.dtheta_minus) require_finite("reset dtheta_minus", *o.dtheta_minus);
  if (o.post_impact) {
    for (int i = 0; i < 4; ++i)
      require_finite("reset post_impact[" + std::to_string(i) + "]", (*o.post_impact)[i]);
  }
}

std::vector<double> Environment::reset(std::optional<std::uint64_t> seed,
                                       const ResetOptions& options) {
  std::vector<double> out(impl_->observation_spec.size());
  reset_into(seed, options, out.data(), nullptr);
  return out;
}

void Environment::reset_into(std::optional<std::uint64_t> seed, const ResetOptions& options,
                             double* observation, StepInfo* info) {
  validate_reset_options(options);
  Impl& d = *impl_;
  if (seed) {
    d.rng.seed(*seed);
    d.seeded = true;
  } else if (!d.seeded) {  // Gymnasium: an environment never seeded draws OS entropy once
    std::random_device entropy;
    d.rng.seed((static_cast<std::uint64_t>(entropy()) << 32) ^ entropy());
    d.seeded = true;
  }
  const EnvConfig& c = d.config;
  Parameters p = c.params;
  auto draw = [&d](const std::optional<Range>& r, double* v) {
    if (r) *v = d.rng.uniform(r->low, r->high);
  };
  draw(c.randomization.phi, &p.phi);
  draw(c.randomization.m_H, &p.m_H);
  draw(c.randomization.m_L, &p.m_L);
  draw(c.randomization.a, &p.a);
  draw(c.randomization.b, &p.b);
  const Model model(p);  // valid: validate() checked both ends of every range
  State post;
  if (options.post_impact) {
    post = *options.post_impact;
  } else {
    double dtheta_minus = options.dtheta_minus.value_or(c.dtheta_minus);
    if (c.start_noise.dtheta_minus > 0)
      dtheta_minus += d.rng.uniform(-c.start_noise.dtheta_minus, c.start_noise.dtheta_minus);
    State pre = paper_initial_state(p, dtheta_minus);
    if (c.start_noise.dtheta > 0) {
      pre[2] += d.rng.uniform(-c.start_noise.dtheta, c.start_noise.dtheta);
      pre[3] += d.rng.uniform(-c.start_noise.dtheta, c.start_noise.dtheta);
    }
    post = apply_impact(model, pre).post;  // Eq. (20) then Eq. (9)
  }
  const bool same_model = p.phi == d.params.phi && p.m_H == d.params.m_H && p.m_L == d.params.m_L &&
                          p.a == d.params.a && p.b == d.params.b;
  if (!same_model) d.walker = Walker(model, c.sim);
  d.params = p;
  d.has_episode = true;
  d.running = true;
  d.post = post;
  d.stance_x = 0;
  d.ticks = 0;
  d.time = 0;
  d.episode_return = 0;
  d.episode_length = 0;
  d.info = StepInfo{};
  d.info.reset = true;
  d.info.fz_min = kInf;
  if (c.mode == ActionMode::kTick) {
    d.walker.begin_stride(post, p.T_set, p.alpha, 0.0);
    d.record_loads(0.0);
  }
  d.write_observation(post, 0);
  d.hip_x0 = d.hip_x = hip_position(d.walker, 0.0, post);
  if (!d.observation_in_bounds()) {
    d.info.terminated = true;  // a start outside the declared bounds
    d.info.out_of_bounds = true;
    d.running = false;
  }
  this->observation(observation);
  if (info) *info = d.info;
}

void Environment::validate_action(const double* action, std::size_t size) const {
  const Impl& d = *impl_;
  if (size == d.action_size) {
    bool in = true;
    for (std::size_t i = 0; i < size; ++i)
      in &= action[i] >= d.action_low[i] && action[i] <= d.action_high[i];  // NaN fails too
    if (in) return;
  }
  const Spec& s = d.action_spec;
  if (size != s.size()) {
    throw std::invalid_argument("invalid action size " + std::to_string(size) + ": expected " +
                                std::to_string(s.size()));
  }
  for (std::size_t i = 0; i < size; ++i) {
    if (!(action[i] >= s.low[i] && action[i] <= s.high[i])) {
      std::ostringstream msg;
      msg.precision(17);
      msg << "invalid action " << s.names[i] << " = " << action[i] << ": must be finite and in ["
          << s.low[i] << ", " << s.high[i] << "]";
      throw std::invalid_argument(msg.str());
    }
  }
}

void Environment::validate_ticks(int max_ticks) const {
  if (impl_->config.mode == ActionMode::kStride ? max_ticks != 1 : max_ticks < 1) {
    throw std::invalid_argument("invalid ticks = " + std::to_string(max_ticks) +
                                (impl_->config.mode == ActionMode::kStride
                                     ? ": stride mode takes one stride per step (ticks 0 or 1)"
                                     : ": must be >= 1"));
  }
}

StepResult Environment::step(const std::vector<double>& action, int max_ticks) {
  StepResult r;
  r.observation.resize(impl_->observation_spec.size());
  step_into(action.data(), action.size(), r.observation.data(), &r.reward, &r.info, max_ticks);
  r.terminated = r.info.terminated;
  r.truncated = r.info.truncated;
  return r;
}

void Environment::step_into(const double* action, std::size_t size, double* observation,
                            double* reward, StepInfo* info, int max_ticks) {
  validate_action(action, size);
  validate_ticks(max_ticks);
  step_unchecked(action, observation, reward, info, max_ticks);
}

void Environment::step_unchecked(const double* action, double* observation, double* reward,
                                 StepInfo* info, int max_ticks) {
  Impl& d = *impl_;
  if (!d.running) {
    throw std::logic_error(d.has_episode ? "Environment::step: the episode is over; reset first"
                                         : "Environment::step: call reset() first");
  }
  double r = 0;
  if (d.config.mode == ActionMode::kStride) {
    d.fresh_info();
    d.step_stride(action, &r);
    d.finish_step(&r);
    if (info) *info = d.info;
  } else {
    // Tick by tick, each exactly as a single-tick step; the sums start from the first tick's
    // values (not from 0, which would turn a -0.0 into +0.0). A tick that does not end the step
    // leaves the info as fresh_info() makes it but for the fields every tick writes, so the info
    // is made fresh once; and the walker's hip work at a tick's start is the last tick's end.
    double work = 0, fz_min = kInf, w = d.walker.hip_work();
    d.fresh_info();
    for (int k = 1;; ++k) {
      double rk = 0;
      w = d.step_tick(action[0], w, &rk);
      d.finish_step(&rk);
      r = k == 1 ? rk : r + rk;
      work = k == 1 ? d.info.hip_work : work + d.info.hip_work;
      fz_min = std::min(fz_min, d.info.fz_min);
      if (d.info.stride_ended || d.info.episode_over() || k >= max_ticks) {
        d.record_loads(action[0]);  // of the last tick only: the earlier ticks' info is dropped
        // The environment keeps the last tick's info (last_info(), the state), exactly as after
        // single ticks; the caller gets the step's.
        if (info) {
          *info = d.info;
          info->hip_work = work;
          info->fz_min = fz_min;
          info->ticks = k;
        }
        break;
      }
    }
  }
  if (observation) this->observation(observation);
  if (reward) *reward = r;
}

std::string Environment::get_state() const { return env_detail::serialize(*impl_); }

void Environment::set_state(std::string_view blob) {
  Impl restored(*impl_);
  env_detail::deserialize(blob, &restored);
  *impl_ = std::move(restored);
}

template <class From, class To>
void Environment::copy_episode(const From& f, To* t) {
  t->seeded = f.seeded;
  t->has_episode = f.has_episode;
  t->running = f.running;
  t->post = f.post;
  t->stance_x = f.stance_x;
  t->hip_x0 = f.hip_x0;
  t->hip_x = f.hip_x;
  t->time = f.time;
  t->episode_return = f.episode_return;
  t->ticks = f.ticks;
  t->episode_length = f.episode_length;
  t->obs = f.obs;
  t->info = f.info;
}

void Environment::save(EnvSnapshot* s) const {
  const Impl& d = *impl_;
  s->params = d.params;
  const Walker::Data& w = d.walker.data();
  s->walker = w;          // the Core part
  s->flags = w.steppers;  // the StepperFlags part
  if (!w.finished) {
    const auto a = Walker::active_stepper(w.steppers, d.walker.full_stepper());
    std::memcpy(s->stepper, a.first, a.second);
  }
  s->rng = d.rng.s;
  copy_episode(d, s);
}

void Environment::restore(const EnvSnapshot& s) {
  Impl& d = *impl_;
  const Parameters& p = s.params;
  if (!(p.phi == d.params.phi && p.m_H == d.params.m_H && p.m_L == d.params.m_L &&
        p.a == d.params.a && p.b == d.params.b))
    d.walker = Walker(Model(p), d.config.sim);  // a reset since save() drew another model
  // The walker's data: the inactive steppers fresh (as the state blob restores them).
  Walker::Data w;
  static_cast<Walker::Core&>(w) = s.walker;
  w.steppers = Walker::fresh_steppers(d.walker.options());
  static_cast<Walker::StepperFlags&>(w.steppers) = s.flags;
  if (!w.finished) {
    const auto a = Walker::active_stepper(w.steppers, d.walker.full_stepper());
    std::memcpy(a.first, s.stepper, a.second);
  }
  d.walker.set_data(w);
  d.params = p;
  d.rng.s = s.rng;
  copy_episode(s, &d);
}

std::uint64_t Environment::state_checksum() const {
  const std::string blob = get_state();
  return env_detail::fnv1a(blob.data(), blob.size());
}

}  // namespace wheelgait
