// Tests of codec.cc: proto <-> env conversions keep every field, and bad input is refused.
#include "codec.h"

#include <gtest/gtest.h>

#include <limits>

namespace wheelgait::server {
namespace {

std::uint64_t env_hash(const EnvConfig& c) { return Environment(c).config_hash(); }

TEST(Codec, UnsetFieldsKeepDefaults) {
  const EnvConfig c = codec::decode(v1::EnvConfig(), v1::ACTION_MODE_UNSPECIFIED);
  const EnvConfig d;
  EXPECT_EQ(c.params.m_H, d.params.m_H);
  EXPECT_EQ(c.params.T_set, d.params.T_set);
  EXPECT_EQ(c.sim.rtol, d.sim.rtol);
  EXPECT_EQ(c.dt, d.dt);
  EXPECT_EQ(c.max_strides, d.max_strides);
  EXPECT_EQ(c.mode, ActionMode::kStride);
  EXPECT_FALSE(c.randomization.phi.has_value());
}

TEST(Codec, EveryConfigFieldIsDecoded) {
  v1::EnvConfig m;
  auto* p = m.mutable_parameters();
  p->set_m_h(1.5);
  p->set_m_l(0.6);
  p->set_a(0.4);
  p->set_b(0.55);
  p->set_g(9.8);
  p->set_phi(0.04);
  p->set_k_p(2000);
  p->set_k_d(90);
  p->set_alpha(0.6);
  p->set_t_set(1.2);
  p->set_gait(v1::GAIT_NORMAL);
  p->set_controller(v1::CONTROLLER_KIND_NONE);
  auto* s = m.mutable_simulation();
  s->set_rtol(1e-8);
  s->set_atol(1e-9);
  s->set_h_max(0.02);
  s->set_t_max(5);
  s->set_early_contact(v1::EARLY_CONTACT_POLICY_FAIL);
  s->set_lift_off(v1::LIFT_OFF_POLICY_IGNORE);
  s->set_mu(0.8);
  s->set_path(v1::INTEGRATION_PATH_FULL);
  s->set_stepper(v1::STEPPER_DOPRI5);
  m.set_stride_action_alpha(true);
  m.mutable_t_set_bounds()->set_low(0.7);
  m.mutable_t_set_bounds()->set_high(1.5);
  m.mutable_alpha_bounds()->set_low(0.3);
  m.mutable_alpha_bounds()->set_high(1.0);
  m.set_dt(0.02);
  m.set_u_max(3);
  m.set_dtheta_minus(1.4);
  m.mutable_start_noise()->set_dtheta_minus(0.01);
  m.mutable_start_noise()->set_dtheta(0.02);
  m.set_max_strides(50);
  m.set_max_seconds(30);
  m.set_max_rate(40);
  m.mutable_reward()->set_survival(2);
  m.mutable_reward()->set_failure(5);
  m.mutable_randomization()->mutable_phi()->set_low(0.03);
  m.mutable_randomization()->mutable_phi()->set_high(0.05);
  const EnvConfig c = codec::decode(m, v1::ACTION_MODE_TICK);
  EXPECT_EQ(c.params.m_H, 1.5);
  EXPECT_EQ(c.params.m_L, 0.6);
  EXPECT_EQ(c.params.a, 0.4);
  EXPECT_EQ(c.params.b, 0.55);
  EXPECT_EQ(c.params.g, 9.8);
  EXPECT_EQ(c.params.phi, 0.04);
  EXPECT_EQ(c.params.k_p, 2000);
  EXPECT_EQ(c.params.k_d, 90);
  EXPECT_EQ(c.params.alpha, 0.6);
  EXPECT_EQ(c.params.T_set, 1.2);
  EXPECT_EQ(c.params.gait, Gait::kNormal);
  EXPECT_EQ(c.params.controller, ControllerKind::kNone);
  EXPECT_EQ(c.sim.rtol, 1e-8);
  EXPECT_EQ(c.sim.atol, 1e-9);
  EXPECT_EQ(c.sim.h_max, 0.02);
  EXPECT_EQ(c.sim.t_max, 5);
  EXPECT_EQ(c.sim.early_contact, EarlyContactPolicy::kFail);
  EXPECT_EQ(c.sim.lift_off, LiftOffPolicy::kIgnore);
  EXPECT_EQ(c.sim.mu, 0.8);
  EXPECT_EQ(c.sim.path, IntegrationPath::kFull);
  EXPECT_EQ(c.sim.stepper, StepperKind::kDopri5);
  EXPECT_EQ(c.mode, ActionMode::kTick);
  EXPECT_TRUE(c.stride_action_alpha);
  EXPECT_EQ(c.T_set_bounds.low, 0.7);
  EXPECT_EQ(c.alpha_bounds.high, 1.0);
  EXPECT_EQ(c.dt, 0.02);
  EXPECT_EQ(c.u_max, 3);
  EXPECT_EQ(c.dtheta_minus, 1.4);
  EXPECT_EQ(c.start_noise.dtheta_minus, 0.01);
  EXPECT_EQ(c.start_noise.dtheta, 0.02);
  EXPECT_EQ(c.max_strides, 50);
  EXPECT_EQ(c.max_seconds, 30);
  EXPECT_EQ(c.max_rate, 40);
  EXPECT_EQ(c.reward.survival, 2);
  EXPECT_EQ(c.reward.failure, 5);
  ASSERT_TRUE(c.randomization.phi.has_value());
  EXPECT_EQ(c.randomization.phi->low, 0.03);
  EXPECT_FALSE(c.randomization.m_H.has_value());
}

TEST(Codec, BadConfigIsInvalidArgument) {
  v1::EnvConfig m;
  m.mutable_parameters()->set_m_h(std::numeric_limits<double>::quiet_NaN());
  try {
    codec::decode(m, v1::ACTION_MODE_STRIDE);
    FAIL();
  } catch (const StatusError& e) {
    EXPECT_EQ(e.code(), v1::STATUS_CODE_INVALID_ARGUMENT);
    EXPECT_NE(std::string(e.what()).find("m_H"), std::string::npos) << e.what();
  }
  v1::EnvConfig g;
  g.mutable_parameters()->set_gait(static_cast<v1::Gait>(9));
  EXPECT_THROW(codec::decode(g, v1::ACTION_MODE_STRIDE), StatusError);
  EXPECT_THROW(codec::decode(static_cast<v1::AutoresetMode>(7)), StatusError);
}

TEST(Codec, EnumsRoundTrip) {
  for (auto m : {AutoresetMode::kNextStep, AutoresetMode::kSameStep, AutoresetMode::kDisabled}) {
    EXPECT_EQ(codec::decode(codec::encode(m)), m);
  }
  for (auto m : {ActionMode::kStride, ActionMode::kTick}) {
    EXPECT_EQ(codec::decode(codec::encode(m)), m);
  }
  EXPECT_EQ(codec::encode(Outcome::kImpact), v1::OUTCOME_IMPACT);
  EXPECT_EQ(codec::encode(Outcome::kLiftOff), v1::OUTCOME_LIFT_OFF);
  EXPECT_EQ(codec::encode(Outcome::kNumericalError), v1::OUTCOME_NUMERICAL_ERROR);
  EXPECT_EQ(codec::encode(Outcome::kStepLimit), v1::OUTCOME_STEP_LIMIT);
}

TEST(Codec, AnalysisWorkIsBounded) {
  v1::NewtonOptions m;
  m.set_max_iterations(1000000);
  EXPECT_THROW(codec::decode(m), StatusError);
  m.set_max_iterations(20);
  EXPECT_EQ(codec::decode(m).max_iterations, 20);
  m.set_tolerance(-1);
  EXPECT_THROW(codec::decode(m), StatusError);
}

TEST(Codec, ResetArgumentsAreCheckedAgainstTheBatch) {
  v1::ResetRequest m;
  m.add_seeds(1);
  m.add_seeds(2);
  m.add_post_impact(0.1);
  EXPECT_THROW(codec::decode(m, 3), StatusError);  // two seeds for three
  m.clear_seeds();
  EXPECT_THROW(codec::decode(m, 1), StatusError);  // one value of four
  m.clear_post_impact();
  for (double v : {-0.25, 0.25, 1.2, 0.5}) m.add_post_impact(v);
  m.add_dtheta_minus(1.5);
  const auto a = codec::decode(m, 1);
  ASSERT_EQ(a.options.size(), 1u);
  ASSERT_TRUE(a.options[0].post_impact.has_value());
  EXPECT_EQ((*a.options[0].post_impact)[2], 1.2);
  EXPECT_EQ(*a.options[0].dtheta_minus, 1.5);
}

TEST(Codec, StepReplyLayout) {
  VectorEnvironment env(EnvConfig(), 3, AutoresetMode::kSameStep, 1);
  VectorStepResult out;
  env.reset(std::uint64_t{5}, &out);
  env.step({1.12842, 1.12842, 1.12842}, &out);
  v1::StepResponse r;
  codec::encode_step(out, true, true, &r);
  EXPECT_EQ(r.observation_size(), 12);
  EXPECT_EQ(r.reward_size(), 3);
  EXPECT_EQ(r.info().outcome_size(), 3);
  EXPECT_EQ(r.info().time_size(), 3);
  EXPECT_EQ(r.final_info().outcome_size(), 3);
  EXPECT_EQ(r.final_observation_size(), 12);
  for (int i = 0; i < 12; ++i) EXPECT_EQ(r.observation(i), out.observations[i]);
  EXPECT_EQ(r.info().strides(0), out.infos[0].strides);
  EXPECT_EQ(r.info().time(1), out.infos[1].time);
  EXPECT_EQ(r.info().flags(2) & 1u, out.infos[2].stride_ended ? 1u : 0u);
  v1::StepResponse lean;
  codec::encode_step(out, false, false, &lean);
  EXPECT_EQ(lean.info().outcome_size(), 3);
  EXPECT_EQ(lean.info().time_size(), 0);
  EXPECT_EQ(lean.final_observation_size(), 0);
  v1::Spec spec;
  codec::encode(env.action_spec(), "action", &spec);
  EXPECT_EQ(spec.names(0), "T_set");
  EXPECT_EQ(spec.lower(0), env.action_spec().low[0]);
}

// Protocol 1.1: the configuration in force goes back out with every field set, and decodes to
// the same configuration.
TEST(Codec, ConfigEchoRoundTrips) {
  EnvConfig c;
  c.mode = ActionMode::kTick;
  c.params.m_H = 1.2;
  c.params.gait = Gait::kNormal;
  c.params.controller = ControllerKind::kNone;
  c.sim.rtol = 1e-8;
  c.sim.lift_off = LiftOffPolicy::kIgnore;
  c.sim.early_contact = EarlyContactPolicy::kFail;
  c.sim.path = IntegrationPath::kFull;  // (no controller: the zero dynamics are refused)
  c.sim.stepper = StepperKind::kDopri5;
  c.dt = 0.005;
  c.start_noise.dtheta = 0.01;
  c.max_seconds = 20;
  c.reward.failure = 3;
  c.randomization.m_L = Range{0.45, 0.55};
  v1::EnvConfig m;
  codec::encode(c, &m);
  EXPECT_TRUE(m.parameters().has_k_d() && m.simulation().has_h_max() && m.has_max_rate());
  EXPECT_TRUE(m.reward().has_progress() && m.start_noise().has_dtheta_minus());
  EXPECT_EQ(m.parameters().gait(), v1::GAIT_NORMAL);
  EXPECT_EQ(m.parameters().controller(), v1::CONTROLLER_KIND_NONE);
  EXPECT_EQ(m.simulation().path(), v1::INTEGRATION_PATH_FULL);
  EXPECT_EQ(m.simulation().stepper(), v1::STEPPER_DOPRI5);
  EXPECT_TRUE(m.randomization().has_m_l());
  EXPECT_FALSE(m.randomization().has_phi());
  const EnvConfig d = codec::decode(m, v1::ACTION_MODE_TICK);
  EXPECT_EQ(env_hash(d), env_hash(c));
  v1::EnvConfig again;
  codec::encode(d, &again);
  EXPECT_EQ(again.SerializeAsString(), m.SerializeAsString());
}

TEST(Codec, EveryStepperRoundTripsAndUnsetIsAuto) {
  // The wire's steppers, and the default: unset decodes to auto (Taylor under the baseline
  // controller), which encodes as STEPPER_AUTO; an unknown value is refused.
  const std::pair<v1::Stepper, StepperKind> kinds[] = {{v1::STEPPER_DOP853, StepperKind::kDop853},
                                                       {v1::STEPPER_DOPRI5, StepperKind::kDopri5},
                                                       {v1::STEPPER_TAYLOR, StepperKind::kTaylor},
                                                       {v1::STEPPER_AUTO, StepperKind::kAuto}};
  for (const auto& [wire, kind] : kinds) {
    v1::EnvConfig m;
    m.mutable_simulation()->set_stepper(wire);
    const EnvConfig c = codec::decode(m, v1::ACTION_MODE_TICK);
    EXPECT_EQ(c.sim.stepper, kind) << wire;
    v1::EnvConfig again;
    codec::encode(c, &again);
    EXPECT_EQ(again.simulation().stepper(), wire);
  }
  EXPECT_EQ(codec::decode(v1::EnvConfig{}, v1::ACTION_MODE_TICK).sim.stepper, StepperKind::kAuto);
  v1::EnvConfig bad;
  bad.mutable_simulation()->set_stepper(static_cast<v1::Stepper>(9));
  EXPECT_THROW(codec::decode(bad, v1::ACTION_MODE_TICK), StatusError);
}

TEST(Codec, OneSeedExpandsToSeedPlusIndex) {
  v1::ResetRequest m;
  m.add_seeds(std::numeric_limits<std::uint64_t>::max());
  const auto a = codec::decode(m, 3);
  ASSERT_EQ(a.seeds.size(), 3u);
  EXPECT_EQ(*a.seeds[0], std::numeric_limits<std::uint64_t>::max());
  EXPECT_EQ(*a.seeds[1], 0u);  // mod 2^64
  EXPECT_EQ(*a.seeds[2], 1u);
  m.add_seeds(5);
  EXPECT_THROW(codec::decode(m, 3), StatusError);  // two for three
  EXPECT_TRUE(codec::decode(v1::ResetRequest(), 3).seeds.empty());
}

TEST(Codec, InfoOfAResetHasNoOutcomeAndCarriesTheEpisode) {
  EnvConfig c;
  c.randomization.phi = Range{0.04, 0.06};
  VectorEnvironment env(c, 2, AutoresetMode::kNextStep, 1);
  VectorStepResult out;
  env.reset(std::uint64_t{9}, &out);
  v1::ResetResponse r;
  codec::encode_reset(out, true, &r, &env);
  EXPECT_EQ(r.info().outcome(0), v1::OUTCOME_NONE);
  EXPECT_EQ(r.info().flags(1), 8u);
  ASSERT_EQ(r.info().episode_parameters_size(), 10);
  EXPECT_EQ(r.info().episode_parameters(5), env.env(1).episode_parameters().phi);
  EXPECT_EQ(r.info().episode_parameters(6), env.env(1).episode_parameters().m_H);
  ASSERT_EQ(r.terminated_size(), 2);
  EXPECT_EQ(r.info().post_impact_size(), 8);
  // A step in which nothing was reset carries no parameters; an impact is IMPACT.
  env.step({1.12842, 1.12842}, &out);
  v1::StepResponse s;
  codec::encode_step(out, false, true, &s, &env);
  EXPECT_EQ(s.info().episode_parameters_size(), 0);
  EXPECT_EQ(s.info().outcome(0), v1::OUTCOME_IMPACT);
  EXPECT_EQ(s.ticks(0), 1u);
  for (int j = 0; j < 4; ++j) EXPECT_EQ(s.info().post_impact(j), s.observation(j));
}

// Same-step autoreset: the row is the new episode's; the step's ticks and the ended episode's
// statistics come from the terminal info.
TEST(Codec, SameStepRowsKeepTheSteppedTicks) {
  VectorEnvironment env(EnvConfig(), 2, AutoresetMode::kSameStep, 1);
  VectorStepResult out;
  env.reset(std::uint64_t{2}, &out);
  env.step({1.12842, 0.9}, &out);  // env 1: the stance tip lifts off, the episode ends
  ASSERT_EQ(out.autoreset, (std::vector<std::uint8_t>{0, 1}));
  v1::StepResponse r;
  codec::encode_step(out, true, true, &r, &env);
  EXPECT_EQ(r.ticks(0), 1u);
  EXPECT_EQ(r.ticks(1), 1u);
  EXPECT_EQ(r.info().flags(1) & 8u, 8u);  // the reset info
  EXPECT_EQ(r.final_info().episode_length(1), 1u);
  EXPECT_EQ(r.final_info().episode_return(1), r.reward(1));
  EXPECT_EQ(r.final_info().outcome(1), v1::OUTCOME_LIFT_OFF);
  EXPECT_EQ(r.info().episode_parameters_size(), 10);  // a sub-environment was reset
}

}  // namespace
}  // namespace wheelgait::server
