#include "codec.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace wheelgait::server::codec {
namespace {

[[noreturn]] void invalid(const std::string& message) {
  throw StatusError(v1::STATUS_CODE_INVALID_ARGUMENT, message);
}

Range decode(const v1::Range& r) { return {r.low(), r.high()}; }

}  // namespace

Parameters decode(const v1::Parameters& m, Parameters p) {
  if (m.has_m_h()) p.m_H = m.m_h();
  if (m.has_m_l()) p.m_L = m.m_l();
  if (m.has_a()) p.a = m.a();
  if (m.has_b()) p.b = m.b();
  if (m.has_g()) p.g = m.g();
  if (m.has_phi()) p.phi = m.phi();
  if (m.has_k_p()) p.k_p = m.k_p();
  if (m.has_k_d()) p.k_d = m.k_d();
  if (m.has_alpha()) p.alpha = m.alpha();
  if (m.has_t_set()) p.T_set = m.t_set();
  switch (m.gait()) {
    case v1::GAIT_UNSPECIFIED:
      break;
    case v1::GAIT_WHEEL:
      p.gait = Gait::kWheel;
      break;
    case v1::GAIT_NORMAL:
      p.gait = Gait::kNormal;
      break;
    default:
      invalid("parameters.gait = " + std::to_string(m.gait()) + ": unknown gait");
  }
  switch (m.controller()) {
    case v1::CONTROLLER_KIND_UNSPECIFIED:
      break;
    case v1::CONTROLLER_KIND_BASELINE:
      p.controller = ControllerKind::kBaseline;
      break;
    case v1::CONTROLLER_KIND_NONE:
      p.controller = ControllerKind::kNone;
      break;
    default:
      invalid("parameters.controller = " + std::to_string(m.controller()) + ": unknown");
  }
  return p;
}

SimulationOptions decode(const v1::SimulationOptions& m, SimulationOptions s) {
  if (m.has_rtol()) s.rtol = m.rtol();
  if (m.has_atol()) s.atol = m.atol();
  if (m.has_h_max()) s.h_max = m.h_max();
  if (m.has_t_max()) s.t_max = m.t_max();
  if (m.has_mu()) s.mu = m.mu();
  switch (m.early_contact()) {
    case v1::EARLY_CONTACT_POLICY_UNSPECIFIED:
      break;
    case v1::EARLY_CONTACT_POLICY_IMPACT:
      s.early_contact = EarlyContactPolicy::kImpact;
      break;
    case v1::EARLY_CONTACT_POLICY_FAIL:
      s.early_contact = EarlyContactPolicy::kFail;
      break;
    default:
      invalid("simulation.early_contact = " + std::to_string(m.early_contact()));
  }
  switch (m.lift_off()) {
    case v1::LIFT_OFF_POLICY_UNSPECIFIED:
      break;
    case v1::LIFT_OFF_POLICY_FAIL:
      s.lift_off = LiftOffPolicy::kFail;
      break;
    case v1::LIFT_OFF_POLICY_IGNORE:
      s.lift_off = LiftOffPolicy::kIgnore;
      break;
    default:
      invalid("simulation.lift_off = " + std::to_string(m.lift_off()));
  }
  switch (m.path()) {
    case v1::INTEGRATION_PATH_UNSPECIFIED:
      break;
    case v1::INTEGRATION_PATH_AUTO:
      s.path = IntegrationPath::kAuto;
      break;
    case v1::INTEGRATION_PATH_FULL:
      s.path = IntegrationPath::kFull;
      break;
    case v1::INTEGRATION_PATH_ZERO_DYNAMICS:
      s.path = IntegrationPath::kZeroDynamics;
      break;
    default:
      invalid("simulation.path = " + std::to_string(m.path()));
  }
  switch (m.stepper()) {
    case v1::STEPPER_UNSPECIFIED:
      break;
    case v1::STEPPER_DOP853:
      s.stepper = StepperKind::kDop853;
      break;
    case v1::STEPPER_DOPRI5:
      s.stepper = StepperKind::kDopri5;
      break;
    case v1::STEPPER_TAYLOR:
      s.stepper = StepperKind::kTaylor;
      break;
    case v1::STEPPER_AUTO:
      s.stepper = StepperKind::kAuto;
      break;
    default:
      invalid("simulation.stepper = " + std::to_string(m.stepper()));
  }
  return s;
}

ActionMode decode(v1::ActionMode mode) {
  switch (mode) {
    case v1::ACTION_MODE_UNSPECIFIED:
    case v1::ACTION_MODE_STRIDE:
      return ActionMode::kStride;
    case v1::ACTION_MODE_TICK:
      return ActionMode::kTick;
    default:
      invalid("action_mode = " + std::to_string(mode) + ": unknown action mode");
  }
}

AutoresetMode decode(v1::AutoresetMode mode) {
  switch (mode) {
    case v1::AUTORESET_MODE_UNSPECIFIED:
    case v1::AUTORESET_MODE_NEXT_STEP:
      return AutoresetMode::kNextStep;
    case v1::AUTORESET_MODE_SAME_STEP:
      return AutoresetMode::kSameStep;
    case v1::AUTORESET_MODE_DISABLED:
      return AutoresetMode::kDisabled;
    default:
      invalid("autoreset_mode = " + std::to_string(mode) + ": unknown autoreset mode");
  }
}

v1::ActionMode encode(ActionMode mode) {
  return mode == ActionMode::kTick ? v1::ACTION_MODE_TICK : v1::ACTION_MODE_STRIDE;
}

v1::AutoresetMode encode(AutoresetMode mode) {
  switch (mode) {
    case AutoresetMode::kSameStep:
      return v1::AUTORESET_MODE_SAME_STEP;
    case AutoresetMode::kDisabled:
      return v1::AUTORESET_MODE_DISABLED;
    default:
      return v1::AUTORESET_MODE_NEXT_STEP;
  }
}

v1::Outcome encode(Outcome outcome) {
  // wheelgait::Outcome + 1; OUTCOME_NONE (0) is for infos in which no stride ended.
  return static_cast<v1::Outcome>(static_cast<int>(outcome) + 1);
}

EnvConfig decode(const v1::EnvConfig& m, v1::ActionMode mode) {
  EnvConfig c;
  c.params = decode(m.parameters(), c.params);
  c.sim = decode(m.simulation(), c.sim);
  c.mode = decode(mode);
  c.stride_action_alpha = m.stride_action_alpha();
  if (m.has_t_set_bounds()) c.T_set_bounds = decode(m.t_set_bounds());
  if (m.has_alpha_bounds()) c.alpha_bounds = decode(m.alpha_bounds());
  if (m.has_dt()) c.dt = m.dt();
  if (m.has_u_max()) c.u_max = m.u_max();
  if (m.has_dtheta_minus()) c.dtheta_minus = m.dtheta_minus();
  if (m.start_noise().has_dtheta_minus())
    c.start_noise.dtheta_minus = m.start_noise().dtheta_minus();
  if (m.start_noise().has_dtheta()) c.start_noise.dtheta = m.start_noise().dtheta();
  if (m.has_max_strides()) c.max_strides = m.max_strides();
  if (m.has_max_seconds()) c.max_seconds = m.max_seconds();
  if (m.has_max_rate()) c.max_rate = m.max_rate();
  const v1::RewardWeights& w = m.reward();
  if (w.has_survival()) c.reward.survival = w.survival();
  if (w.has_velocity_change()) c.reward.velocity_change = w.velocity_change();
  if (w.has_progress()) c.reward.progress = w.progress();
  if (w.has_torque()) c.reward.torque = w.torque();
  if (w.has_stride()) c.reward.stride = w.stride();
  if (w.has_failure()) c.reward.failure = w.failure();
  const v1::DomainRandomization& r = m.randomization();
  if (r.has_phi()) c.randomization.phi = decode(r.phi());
  if (r.has_m_h()) c.randomization.m_H = decode(r.m_h());
  if (r.has_m_l()) c.randomization.m_L = decode(r.m_l());
  if (r.has_a()) c.randomization.a = decode(r.a());
  if (r.has_b()) c.randomization.b = decode(r.b());
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    invalid(std::string("config: ") + e.what());
  }
  return c;
}

void encode(const Spec& spec, const std::string& name, v1::Spec* out) {
  for (const auto& n : spec.names) out->add_names(n);
  out->mutable_lower()->Add(spec.low.begin(), spec.low.end());
  out->mutable_upper()->Add(spec.high.begin(), spec.high.end());
  out->set_dtype(v1::DTYPE_FLOAT64);
  out->add_shape(static_cast<std::uint32_t>(spec.size()));
  out->set_name(name);
}

void encode_reward_spec(v1::Spec* out) {
  out->add_names("reward");
  out->add_lower(-std::numeric_limits<double>::infinity());
  out->add_upper(std::numeric_limits<double>::infinity());
  out->set_dtype(v1::DTYPE_FLOAT64);  // shape [] : a scalar
  out->set_name("reward");
}

namespace {

v1::Range* set_range(const Range& r, v1::Range* out) {
  out->set_low(r.low);
  out->set_high(r.high);
  return out;
}

}  // namespace

void encode(const EnvConfig& c, v1::EnvConfig* out) {
  v1::Parameters* p = out->mutable_parameters();
  p->set_m_h(c.params.m_H);
  p->set_m_l(c.params.m_L);
  p->set_a(c.params.a);
  p->set_b(c.params.b);
  p->set_g(c.params.g);
  p->set_phi(c.params.phi);
  p->set_k_p(c.params.k_p);
  p->set_k_d(c.params.k_d);
  p->set_alpha(c.params.alpha);
  p->set_t_set(c.params.T_set);
  p->set_gait(c.params.gait == Gait::kWheel ? v1::GAIT_WHEEL : v1::GAIT_NORMAL);
  p->set_controller(c.params.controller == ControllerKind::kBaseline ? v1::CONTROLLER_KIND_BASELINE
                                                                     : v1::CONTROLLER_KIND_NONE);
  v1::SimulationOptions* s = out->mutable_simulation();
  s->set_rtol(c.sim.rtol);
  s->set_atol(c.sim.atol);
  s->set_h_max(c.sim.h_max);
  s->set_t_max(c.sim.t_max);
  s->set_early_contact(c.sim.early_contact == EarlyContactPolicy::kImpact
                           ? v1::EARLY_CONTACT_POLICY_IMPACT
                           : v1::EARLY_CONTACT_POLICY_FAIL);
  s->set_lift_off(c.sim.lift_off == LiftOffPolicy::kFail ? v1::LIFT_OFF_POLICY_FAIL
                                                         : v1::LIFT_OFF_POLICY_IGNORE);
  s->set_mu(c.sim.mu);
  s->set_path(c.sim.path == IntegrationPath::kAuto   ? v1::INTEGRATION_PATH_AUTO
              : c.sim.path == IntegrationPath::kFull ? v1::INTEGRATION_PATH_FULL
                                                     : v1::INTEGRATION_PATH_ZERO_DYNAMICS);
  s->set_stepper(c.sim.stepper == StepperKind::kDop853   ? v1::STEPPER_DOP853
                 : c.sim.stepper == StepperKind::kDopri5 ? v1::STEPPER_DOPRI5
                 : c.sim.stepper == StepperKind::kTaylor ? v1::STEPPER_TAYLOR
                                                         : v1::STEPPER_AUTO);
  out->set_stride_action_alpha(c.stride_action_alpha);
  set_range(c.T_set_bounds, out->mutable_t_set_bounds());
  set_range(c.alpha_bounds, out->mutable_alpha_bounds());
  out->set_dt(c.dt);
  out->set_u_max(c.u_max);
  out->set_dtheta_minus(c.dtheta_minus);
  out->mutable_start_noise()->set_dtheta_minus(c.start_noise.dtheta_minus);
  out->mutable_start_noise()->set_dtheta(c.start_noise.dtheta);
  out->set_max_strides(c.max_strides);
  out->set_max_seconds(c.max_seconds);
  out->set_max_rate(c.max_rate);
  v1::RewardWeights* w = out->mutable_reward();
  w->set_survival(c.reward.survival);
  w->set_velocity_change(c.reward.velocity_change);
  w->set_progress(c.reward.progress);
  w->set_torque(c.reward.torque);
  w->set_stride(c.reward.stride);
  w->set_failure(c.reward.failure);
  v1::DomainRandomization* r = out->mutable_randomization();
  const DomainRandomization& dr = c.randomization;
  if (dr.phi) set_range(*dr.phi, r->mutable_phi());
  if (dr.m_H) set_range(*dr.m_H, r->mutable_m_h());
  if (dr.m_L) set_range(*dr.m_L, r->mutable_m_l());
  if (dr.a) set_range(*dr.a, r->mutable_a());
  if (dr.b) set_range(*dr.b, r->mutable_b());
}

namespace {

/// Sizes the repeated field `f` to n values, left unwritten: every one is then written.
template <class T>
void size_to(google::protobuf::RepeatedField<T>* f, int n) {
  f->Reserve(n);
  f->Clear();
  f->AddNAlreadyReserved(n);
}

/// Sizes the info columns for n sub-environments (episode parameters too when `params`).
void size_info(int n, bool full, bool params, v1::Info* out) {
  size_to(out->mutable_outcome(), n);
  size_to(out->mutable_flags(), n);
  size_to(out->mutable_strides(), n);
  size_to(out->mutable_episode_return(), n);
  size_to(out->mutable_episode_length(), n);
  size_to(out->mutable_episode_time(), n);
  if (params) size_to(out->mutable_episode_parameters(), 5 * n);
  if (!full) return;
  for (auto* f : {out->mutable_stride_time(), out->mutable_fz_min(), out->mutable_hip_work(),
                  out->mutable_distance(), out->mutable_time(), out->mutable_u(), out->mutable_fx(),
                  out->mutable_fz(), out->mutable_stride_end_time()})
    size_to(f, n);
  size_to(out->mutable_post_impact(), 4 * n);
}

/// Writes the info columns of sub-environments [b, e) into a sized Info (size_info); the
/// episode parameters from `episodes` when given. Disjoint ranges may be written concurrently.
void fill_info(const StepInfo* infos, int b, int e, bool full, const VectorEnvironment* episodes,
               v1::Info* out) {
  int* outcome = out->mutable_outcome()->mutable_data();
  std::uint32_t* flags = out->mutable_flags()->mutable_data();
  auto* strides = out->mutable_strides()->mutable_data();
  double* episode_return = out->mutable_episode_return()->mutable_data();
  std::uint32_t* episode_length = out->mutable_episode_length()->mutable_data();
  double* episode_time = out->mutable_episode_time()->mutable_data();
  for (int k = b; k < e; ++k) {
    const StepInfo& i = infos[k];
    outcome[k] = i.stride_ended ? encode(i.outcome) : v1::OUTCOME_NONE;
    flags[k] = (i.stride_ended ? 1u : 0u) | (i.early_contact ? 2u : 0u) |
               (i.out_of_bounds ? 4u : 0u) | (i.reset ? 8u : 0u);
    strides[k] = i.strides;
    episode_return[k] = i.episode_return;
    episode_length[k] = static_cast<std::uint32_t>(i.episode_length);
    episode_time[k] = i.episode_time;
  }
  if (episodes) {
    double* v = out->mutable_episode_parameters()->mutable_data() + 5 * b;
    for (int k = b; k < e; ++k) {
      const Parameters& p = episodes->env(static_cast<std::size_t>(k)).episode_parameters();
      for (double x : {p.phi, p.m_H, p.m_L, p.a, p.b}) *v++ = x;
    }
  }
  if (!full) return;
  double* stride_time = out->mutable_stride_time()->mutable_data();
  double* fz_min = out->mutable_fz_min()->mutable_data();
  double* hip_work = out->mutable_hip_work()->mutable_data();
  double* distance = out->mutable_distance()->mutable_data();
  double* time = out->mutable_time()->mutable_data();
  double* u = out->mutable_u()->mutable_data();
  double* fx = out->mutable_fx()->mutable_data();
  double* fz = out->mutable_fz()->mutable_data();
  double* post_impact = out->mutable_post_impact()->mutable_data();
  double* stride_end_time = out->mutable_stride_end_time()->mutable_data();
  for (int k = b; k < e; ++k) {
    const StepInfo& i = infos[k];
    stride_time[k] = i.stride_time;
    fz_min[k] = i.fz_min;
    hip_work[k] = i.hip_work;
    distance[k] = i.distance;
    time[k] = i.time;
    u[k] = i.u;
    fx[k] = i.fx;
    fz[k] = i.fz;
    for (int j = 0; j < 4; ++j) post_impact[4 * k + j] = i.post_impact[static_cast<std::size_t>(j)];
    stride_end_time[k] = i.stride_end_time;
  }
}

}  // namespace

void encode(const std::vector<StepInfo>& infos, bool full, v1::Info* out,
            const VectorEnvironment* episodes) {
  const int n = static_cast<int>(infos.size());
  size_info(n, full, episodes != nullptr, out);
  fill_info(infos.data(), 0, n, full, episodes, out);
}

std::vector<std::optional<std::uint64_t>> decode_seeds(const v1::ResetRequest& m, std::size_t n) {
  std::vector<std::optional<std::uint64_t>> seeds;
  if (m.seeds_size() == 1) {
    for (std::size_t i = 0; i < n; ++i) seeds.emplace_back(m.seeds(0) + i);  // Gymnasium: s + i
  } else {
    for (std::uint64_t s : m.seeds()) seeds.emplace_back(s);
  }
  return seeds;
}

int decode_ticks(const v1::StepRequest& m) {
  // Bounded by the environment: a step never spans more than one stride end.
  if (m.ticks() > static_cast<std::uint32_t>(std::numeric_limits<int>::max()))
    invalid("ticks = " + std::to_string(m.ticks()) + ": too large");
  return m.ticks() == 0 ? 1 : static_cast<int>(m.ticks());
}

ResetArgs decode(const v1::ResetRequest& m, std::size_t n) {
  auto check = [n](const char* name, int size, std::size_t per) {
    if (size != 0 && static_cast<std::size_t>(size) != n * per) {
      invalid(std::string(name) + " has " + std::to_string(size) + " values; expected 0 or " +
              std::to_string(n * per) + " (num_envs = " + std::to_string(n) + ")");
    }
  };
  if (m.seeds_size() != 1) check("seeds", m.seeds_size(), 1);  // one seed expands to s + i
  check("mask", m.mask_size(), 1);
  check("dtheta_minus", m.dtheta_minus_size(), 1);
  check("post_impact", m.post_impact_size(), 4);
  ResetArgs a;
  a.seeds = decode_seeds(m, n);
  for (bool b : m.mask()) a.mask.push_back(b ? 1 : 0);
  if (m.dtheta_minus_size() || m.post_impact_size()) {
    a.options.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      if (m.dtheta_minus_size()) a.options[i].dtheta_minus = m.dtheta_minus(static_cast<int>(i));
      if (m.post_impact_size()) {
        const double* p = m.post_impact().data() + 4 * i;
        a.options[i].post_impact = State(p[0], p[1], p[2], p[3]);
      }
    }
  }
  return a;
}

void check_action_count(const v1::StepRequest& m, std::size_t num_envs, std::size_t action_size) {
  const std::size_t want = num_envs * action_size;
  if (static_cast<std::size_t>(m.actions_size()) != want) {
    invalid("actions has " + std::to_string(m.actions_size()) + " values; expected num_envs (" +
            std::to_string(num_envs) + ") x action size (" + std::to_string(action_size) +
            ") = " + std::to_string(want));
  }
}

void encode_reset(const VectorStepResult& r, bool full_info, v1::ResetResponse* out,
                  const VectorEnvironment* env) {
  out->mutable_observation()->Add(r.observations.begin(), r.observations.end());
  encode(r.infos, full_info, out->mutable_info(), env);
  for (std::uint8_t b : r.autoreset) out->add_reset(b != 0);
  for (std::uint8_t b : r.terminated) out->add_terminated(b != 0);
  for (std::uint8_t b : r.truncated) out->add_truncated(b != 0);
}

void begin_step_reply(std::size_t n, std::size_t observation_size, bool same_step, bool full_info,
                      bool params, v1::StepResponse* out) {
  const int k = static_cast<int>(n);
  size_to(out->mutable_observation(), k * static_cast<int>(observation_size));
  size_to(out->mutable_reward(), k);
  size_to(out->mutable_terminated(), k);
  size_to(out->mutable_truncated(), k);
  size_to(out->mutable_autoreset(), k);
  size_to(out->mutable_ticks(), k);
  size_info(k, full_info, params, out->mutable_info());
  if (same_step) {
    size_to(out->mutable_final_observation(), k * static_cast<int>(observation_size));
    size_info(k, full_info, /*params=*/false, out->mutable_final_info());
  }
}

void encode_step_range(const VectorStepResult& r, std::size_t begin, std::size_t end,
                       bool same_step, bool full_info, const VectorEnvironment* env,
                       v1::StepResponse* out) {
  const int b = static_cast<int>(begin), e = static_cast<int>(end);
  const std::size_t o = r.observations.size() / std::max<std::size_t>(r.rewards.size(), 1);
  std::copy(r.observations.begin() + static_cast<std::ptrdiff_t>(begin * o),
            r.observations.begin() + static_cast<std::ptrdiff_t>(end * o),
            out->mutable_observation()->mutable_data() + begin * o);
  double* reward = out->mutable_reward()->mutable_data();
  bool* terminated = out->mutable_terminated()->mutable_data();
  bool* truncated = out->mutable_truncated()->mutable_data();
  bool* autoreset = out->mutable_autoreset()->mutable_data();
  std::uint32_t* ticks = out->mutable_ticks()->mutable_data();
  for (int k = b; k < e; ++k) {
    const std::size_t i = static_cast<std::size_t>(k);
    reward[k] = r.rewards[i];
    terminated[k] = r.terminated[i] != 0;
    truncated[k] = r.truncated[i] != 0;
    autoreset[k] = r.autoreset[i] != 0;
    // Same-step: the stepped episode's, in final_infos.
    ticks[k] = static_cast<std::uint32_t>(
        (same_step && r.autoreset[i] ? r.final_infos[i] : r.infos[i]).ticks);
  }
  fill_info(r.infos.data(), b, e, full_info, env, out->mutable_info());
  if (same_step) {
    std::copy(r.final_observations.begin() + static_cast<std::ptrdiff_t>(begin * o),
              r.final_observations.begin() + static_cast<std::ptrdiff_t>(end * o),
              out->mutable_final_observation()->mutable_data() + begin * o);
    fill_info(r.final_infos.data(), b, e, full_info, nullptr, out->mutable_final_info());
  }
}

void end_step_reply(const VectorStepResult& r, v1::StepResponse* out) {
  // The episode parameters go only in a reply in which a sub-environment was reset.
  if (std::none_of(r.autoreset.begin(), r.autoreset.end(), [](std::uint8_t b) { return b != 0; }))
    out->mutable_info()->clear_episode_parameters();
}

void encode_step(const VectorStepResult& r, bool same_step, bool full_info, v1::StepResponse* out,
                 const VectorEnvironment* env) {
  const std::size_t n = r.rewards.size();
  begin_step_reply(n, n ? r.observations.size() / n : 0, same_step, full_info, env != nullptr, out);
  encode_step_range(r, 0, n, same_step, full_info, env, out);
  end_step_reply(r, out);
}

NewtonOptions decode(const v1::NewtonOptions& m) {
  NewtonOptions o;
  if (m.has_tolerance()) o.tolerance = m.tolerance();
  if (m.has_fd_step()) o.fd_step = m.fd_step();
  if (m.has_max_iterations()) o.max_iterations = m.max_iterations();
  if (m.has_max_step()) o.max_step = m.max_step();
  if (m.has_max_halvings()) o.max_halvings = m.max_halvings();
  if (m.has_periodic_tolerance()) o.periodic_tolerance = m.periodic_tolerance();
  // Bounds on the work one request may ask of a worker.
  if (o.max_iterations > 200) {
    invalid("newton.max_iterations = " + std::to_string(o.max_iterations) + ": at most 200");
  }
  if (o.max_halvings > 60) {
    invalid("newton.max_halvings = " + std::to_string(o.max_halvings) + ": at most 60");
  }
  try {
    o.validate();
  } catch (const std::invalid_argument& e) {
    invalid(std::string("newton: ") + e.what());
  }
  return o;
}

void encode(const Orbit& o, v1::FixedPointResponse* out) {
  out->set_converged(o.converged());
  out->set_status(std::string(to_string(o.report.status)));
  out->set_message(o.report.message);
  out->set_iterations(static_cast<std::uint32_t>(o.report.iterations));
  out->set_residual(o.report.residual);
  out->set_period(static_cast<std::uint32_t>(o.period));
  out->set_t_set(o.T_set);
  out->set_dtheta_minus(o.dtheta_minus);
  for (const State& s : o.states) out->mutable_states()->Add(s.data(), s.data() + 4);
  out->mutable_periods()->Add(o.periods.begin(), o.periods.end());
  for (bool b : o.early_contact) out->add_early_contact(b);
}

void encode(const Multipliers& m, v1::MultipliersResponse* out) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) out->add_jacobian(m.jacobian(i, j));
  }
  for (const auto& e : m.eigenvalues) {
    out->add_eigenvalue_real(e.real());
    out->add_eigenvalue_imag(e.imag());
  }
  if (m.multiplier_1d) out->set_multiplier_1d(*m.multiplier_1d);
  out->set_spectral_radius(m.spectral_radius);
  out->set_stable(m.stable);
}

SweepGrid decode(const v1::SweepRequest& m) {
  SweepGrid g;
  g.dtheta1_first = {m.dtheta1_first().min(), m.dtheta1_first().max(), m.dtheta1_first().n()};
  g.T_set = {m.t_set().min(), m.t_set().max(), m.t_set().n()};
  try {
    g.validate();
  } catch (const std::invalid_argument& e) {
    invalid(std::string("sweep grid: ") + e.what());
  }
  return g;
}

void encode(const std::vector<SweepPoint>& points, v1::SweepResponse* out) {
  for (const SweepPoint& p : points) {
    out->add_dtheta1_first(p.dtheta1_first);
    out->add_t_set(p.T_set);
    out->add_outcome(encode(p.outcome));
    out->add_early_contact(p.early_contact);
    out->add_dtheta1_second(p.dtheta1_second);
    out->add_difference(p.difference);
    out->add_period(p.period);
    out->add_fz_min(p.fz_min);
  }
}

}  // namespace wheelgait::server::codec
