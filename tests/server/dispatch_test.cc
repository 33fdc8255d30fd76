// Tests of dispatch.cc: the worker-side Dispatcher maps failures to Status codes and a failed
// request changes nothing.
#include "dispatch.h"

#include <gtest/gtest.h>

#include "wheelgait/vector_env.h"

namespace wheelgait::server {
namespace {

class DispatchTest : public ::testing::Test {
 protected:
  v1::Response serve(const v1::Request& q, std::uint64_t new_handle = 0) {
    v1::Response r;
    d_.serve(q, new_handle, &r);
    return r;
  }
  std::uint64_t create(unsigned n, v1::AutoresetMode mode = v1::AUTORESET_MODE_NEXT_STEP) {
    v1::Request q;
    q.mutable_create()->set_num_envs(n);
    q.mutable_create()->set_autoreset_mode(mode);
    const auto r = serve(q, ++next_);
    EXPECT_TRUE(r.has_create()) << r.ShortDebugString();
    return next_;
  }
  std::vector<std::uint64_t> checksums(std::uint64_t h) {
    v1::Request q;
    q.mutable_get_state()->set_handle(h);
    const auto r = serve(q);
    return {r.get_state().checksums().begin(), r.get_state().checksums().end()};
  }
  v1::Response step(std::uint64_t h, std::vector<double> a) {
    v1::Request q;
    q.mutable_step()->set_handle(h);
    q.mutable_step()->mutable_actions()->Add(a.begin(), a.end());
    return serve(q);
  }

  ServerOptions options_;
  Dispatcher d_{options_};
  std::uint64_t next_ = 0;
};

TEST_F(DispatchTest, EchoesTheEnvelope) {
  v1::Request q;
  q.set_request_id(9);
  q.set_session(8);
  q.set_sequence(7);
  const auto r = serve(q);
  EXPECT_EQ(r.request_id(), 9u);
  EXPECT_EQ(r.session(), 8u);
  EXPECT_EQ(r.sequence(), 7u);
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_UNIMPLEMENTED);
}

TEST_F(DispatchTest, StepBeforeResetIsFailedPrecondition) {
  const auto h = create(2);
  const auto sums = checksums(h);
  const auto r = step(h, {1.1, 1.1});
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_FAILED_PRECONDITION) << r.error().message();
  EXPECT_EQ(checksums(h), sums);
}

TEST_F(DispatchTest, DisabledAutoresetNeedsAMaskedReset) {
  const auto h = create(1, v1::AUTORESET_MODE_DISABLED);
  v1::Request q;
  q.mutable_reset()->set_handle(h);
  q.mutable_reset()->add_seeds(3);
  ASSERT_TRUE(serve(q).has_reset());
  // Walk until the episode ends (the open-loop gait fails within a few strides).
  bool over = false;
  for (int t = 0; t < 200 && !over; ++t) {
    const auto r = step(h, {1.0});
    ASSERT_TRUE(r.has_step()) << r.error().message();
    over = r.step().terminated(0) || r.step().truncated(0);
  }
  ASSERT_TRUE(over);
  const auto sums = checksums(h);
  EXPECT_EQ(step(h, {1.0}).error().code(), v1::STATUS_CODE_FAILED_PRECONDITION);
  EXPECT_EQ(checksums(h), sums);
  q.mutable_reset()->add_mask(true);
  const auto r = serve(q);
  ASSERT_TRUE(r.has_reset());
  EXPECT_TRUE(r.reset().reset(0));
  EXPECT_TRUE(step(h, {1.1}).has_step());
}

TEST_F(DispatchTest, FailedRequestsChangeNothing) {
  const auto h = create(2);
  v1::Request q;
  q.mutable_reset()->set_handle(h);
  ASSERT_TRUE(serve(q).has_reset());
  const auto sums = checksums(h);
  EXPECT_EQ(step(h, {1.1}).error().code(), v1::STATUS_CODE_INVALID_ARGUMENT);
  EXPECT_EQ(step(h, {1.1, 100}).error().code(), v1::STATUS_CODE_INVALID_ARGUMENT);
  EXPECT_EQ(step(h, {std::nan(""), 1.1}).error().code(), v1::STATUS_CODE_INVALID_ARGUMENT);
  v1::Request bad_reset;
  bad_reset.mutable_reset()->set_handle(h);
  bad_reset.mutable_reset()->add_dtheta_minus(1.5);  // one for two
  EXPECT_EQ(serve(bad_reset).error().code(), v1::STATUS_CODE_INVALID_ARGUMENT);
  bad_reset.mutable_reset()->add_dtheta_minus(std::nan(""));
  EXPECT_TRUE(serve(bad_reset).has_error());
  EXPECT_EQ(checksums(h), sums);
  EXPECT_EQ(step(9999, {1.1, 1.1}).error().code(), v1::STATUS_CODE_NOT_FOUND);
  EXPECT_EQ(d_.size(), 1u);
  v1::Request bad_create;
  bad_create.mutable_create()->set_num_envs(1);
  bad_create.mutable_create()->mutable_config()->set_dt(5);
  EXPECT_EQ(serve(bad_create, 77).error().code(), v1::STATUS_CODE_INVALID_ARGUMENT);
  EXPECT_EQ(d_.size(), 1u);
}

TEST_F(DispatchTest, SweepLimitAndBadAnalysisInput) {
  v1::Request q;
  q.mutable_sweep()->mutable_dtheta1_first()->set_n(1000);
  q.mutable_sweep()->mutable_dtheta1_first()->set_min(1);
  q.mutable_sweep()->mutable_dtheta1_first()->set_max(2);
  q.mutable_sweep()->mutable_t_set()->set_n(1000);
  q.mutable_sweep()->mutable_t_set()->set_min(1);
  q.mutable_sweep()->mutable_t_set()->set_max(2);
  EXPECT_EQ(serve(q).error().code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  v1::Request f;
  f.mutable_fixed_point()->add_guess(1.0);  // needs three
  EXPECT_EQ(serve(f).error().code(), v1::STATUS_CODE_INVALID_ARGUMENT);
}

TEST_F(DispatchTest, BatchOverTheLimitIsResourceExhausted) {
  v1::Request q;
  q.mutable_create()->set_num_envs(options_.limits.max_batch_size + 1);
  const auto r = serve(q, 5);
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  EXPECT_NE(r.error().message().find("max_batch_size"), std::string::npos) << r.error().message();
  q.mutable_create()->set_num_envs(0);
  EXPECT_EQ(serve(q, 6).error().code(), v1::STATUS_CODE_INVALID_ARGUMENT);
  EXPECT_EQ(d_.size(), 0u);
}

TEST_F(DispatchTest, MultiTickStepsAndTheirLimits) {
  v1::Request c;
  c.mutable_create()->set_num_envs(2);
  c.mutable_create()->set_action_mode(v1::ACTION_MODE_TICK);
  const auto created = serve(c, 11);
  ASSERT_TRUE(created.has_create());
  EXPECT_EQ(created.create().config().dt(), EnvConfig().dt);
  v1::Request q;
  q.mutable_reset()->set_handle(11);
  q.mutable_reset()->add_seeds(1);
  ASSERT_TRUE(serve(q).has_reset());
  v1::Request s;
  s.mutable_step()->set_handle(11);
  s.mutable_step()->add_actions(0.0);
  s.mutable_step()->add_actions(0.0);
  s.mutable_step()->set_ticks(7);
  const auto r = serve(s);
  ASSERT_TRUE(r.has_step()) << r.ShortDebugString();
  EXPECT_EQ(r.step().ticks(0), 7u);
  EXPECT_EQ(r.step().ticks(1), 7u);
  EXPECT_NEAR(r.step().info().time(0), 7 * EnvConfig().dt, 1e-12);
}

}  // namespace
}  // namespace wheelgait::server
