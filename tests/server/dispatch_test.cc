// Tests of dispatch.cc: the worker-side Dispatcher maps failures to Status codes and a failed
// request changes nothing.
#include "dispatch.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <iostream>
#include <mutex>
#include <thread>
#include <vector>

#include "codec.h"
#include "scheduler.h"
#include "state_mac.h"
#include "wheelgait/analysis.h"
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

// Hardening (issue 12): the deadline, shutdown and authenticated, all-or-nothing state restore.

/// A dispatcher of its own options with one handle (id 1) of `n` reset stride environments.
struct Fixture {
  explicit Fixture(ServerOptions o, unsigned n = 2, const std::atomic<bool>* cancel = nullptr)
      : options(std::move(o)), d(options, cancel) {
    v1::Request q;
    q.mutable_create()->set_num_envs(n);
    serve(q, 1);
    v1::Request r;
    r.mutable_reset()->set_handle(1);
    for (unsigned i = 0; i < n; ++i) r.mutable_reset()->add_seeds(i + 1);
    EXPECT_TRUE(serve(r).has_reset());
  }
  v1::Response serve(const v1::Request& q, std::uint64_t handle = 0) {
    v1::Response r;
    d.serve(q, handle, &r);
    return r;
  }
  v1::GetStateResponse state() {
    v1::Request q;
    q.mutable_get_state()->set_handle(1);
    return serve(q).get_state();
  }
  v1::Response set(const std::vector<std::string>& blobs) {
    v1::Request q;
    q.mutable_set_state()->set_handle(1);
    for (const auto& b : blobs) q.mutable_set_state()->add_states(b);
    return serve(q);
  }
  v1::Response step(unsigned n) {
    v1::Request q;
    q.mutable_step()->set_handle(1);
    for (unsigned i = 0; i < n; ++i) q.mutable_step()->add_actions(1.12842);
    return serve(q);
  }
  static std::vector<std::uint64_t> sums(const v1::GetStateResponse& s) {
    return {s.checksums().begin(), s.checksums().end()};
  }
  ServerOptions options;
  Dispatcher d;
};

TEST(DispatchHardening, AStepPastTheDeadlineStopsAndChangesNothing) {
  // Finding 2: one step request could pin a worker for minutes.
  ServerOptions o;
  o.limits.request_deadline_ms = 1;
  Fixture f(o, 256);
  const auto before = Fixture::sums(f.state());
  const v1::Response r = f.step(256);  // 256 strides take far longer than 1 ms
  ASSERT_TRUE(r.has_error()) << "256 strides within 1 ms?";
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_DEADLINE_EXCEEDED);
  EXPECT_NE(r.error().message().find("deadline of 1 ms"), std::string::npos) << r.error().message();
  EXPECT_EQ(Fixture::sums(f.state()), before);
}

TEST(DispatchHardening, AnalysisStopsAtTheDeadline) {
  ServerOptions o;
  o.limits.request_deadline_ms = 1;
  Fixture f(o, 1);
  v1::Request q;
  auto* sw = q.mutable_sweep();
  sw->mutable_dtheta1_first()->set_min(1.0), sw->mutable_dtheta1_first()->set_max(1.3);
  sw->mutable_dtheta1_first()->set_n(40);
  sw->mutable_t_set()->set_min(1.0), sw->mutable_t_set()->set_max(1.2),
      sw->mutable_t_set()->set_n(40);
  const auto r = f.serve(q);
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_DEADLINE_EXCEEDED) << r.ShortDebugString();
  EXPECT_NE(r.error().message().find("deadline"), std::string::npos);
  v1::Request fp;
  fp.mutable_fixed_point()->set_solve_t_set(true);
  fp.mutable_fixed_point()->set_dtheta_minus(1.5);
  fp.mutable_fixed_point()->set_t_set(1.1);
  // Small steps so that the Newton solve takes well over the 1 ms deadline (the zero dynamics
  // solve it in under a millisecond at the default options).
  fp.mutable_fixed_point()->mutable_simulation()->set_h_max(1e-4);
  const auto g = f.serve(fp);
  EXPECT_EQ(g.error().code(), v1::STATUS_CODE_DEADLINE_EXCEEDED) << g.ShortDebugString();
}

TEST(DispatchHardening, RequestsQueuedAtShutdownAreAnsweredUnavailable) {
  std::atomic<bool> cancel{false};
  Fixture f(ServerOptions(), 2, &cancel);
  cancel = true;
  Job job;
  job.request.set_request_id(5);
  job.request.mutable_get_state()->set_handle(1);
  f.d.run(&job);
  v1::Response r;
  ASSERT_TRUE(r.ParseFromString(job.reply));
  EXPECT_EQ(r.request_id(), 5u);
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_UNAVAILABLE);
}

TEST(DispatchHardening, BlobsOfAnotherServerAreRefused) {
  // Finding 6: blobs carried only a checksum anyone can recompute.
  Fixture a{ServerOptions()}, b{ServerOptions()};
  a.step(2);
  const auto theirs = a.state();
  const auto mine = Fixture::sums(b.state());
  const auto r = b.set({theirs.states().begin(), theirs.states().end()});
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_INVALID_ARGUMENT);
  EXPECT_NE(r.error().message().find("states[0]: the state blob is not authenticated"),
            std::string::npos)
      << r.error().message();
  EXPECT_EQ(Fixture::sums(b.state()), mine);
  // Its own blobs it takes back.
  const auto own = b.state();
  EXPECT_TRUE(b.set({own.states().begin(), own.states().end()}).has_set_state());
}

TEST(DispatchHardening, SetStateIsAllOrNothingForAuthenticCorruptBlobs) {
  // Finding 6: set_state([valid, corrupt]) changed environment 0.
  ServerOptions o;
  o.state_mac_key = StateMac::random_key();
  const StateMac mac(o.state_mac_key);
  Fixture f(o);
  const auto start = f.state();
  ASSERT_TRUE(f.step(2).has_step());
  const auto after = Fixture::sums(f.state());
  // Env 0 would go back to its start; env 1's blob is authentic but its content is not valid.
  std::string bad(mac.open(start.states(1)));
  bad.resize(bad.size() - 16);
  const auto r = f.set({start.states(0), mac.seal(bad)});
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_INVALID_ARGUMENT);
  EXPECT_NE(r.error().message().find("env 1"), std::string::npos) << r.error().message();
  EXPECT_EQ(Fixture::sums(f.state()), after);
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

// Issue 16: the pool's sliced path (Scheduler workers, one item per slice, any thread count)
// gives the unsliced path's reply bytes, and a sliced step past its deadline changes nothing.
std::vector<v1::Request> slicing_requests() {
  std::vector<v1::Request> qs;
  v1::Request c;
  c.mutable_create()->set_num_envs(40);
  c.mutable_create()->set_action_mode(v1::ACTION_MODE_TICK);
  c.mutable_create()->set_autoreset_mode(v1::AUTORESET_MODE_SAME_STEP);
  qs.push_back(c);
  v1::Request r;
  r.mutable_reset()->set_handle(1);
  r.mutable_reset()->add_seeds(11);
  qs.push_back(r);
  for (int k = 0; k < 60; ++k) {
    v1::Request st;
    st.mutable_step()->set_handle(1);
    for (int i = 0; i < 40; ++i) st.mutable_step()->add_actions(((k * 7 + i * 3) % 11 - 5) * 0.2);
    st.mutable_step()->set_ticks(1 + k % 3);
    qs.push_back(st);
  }
  v1::Request g;
  g.mutable_get_state()->set_handle(1);
  qs.push_back(g);
  v1::Request sw;
  auto* m = sw.mutable_sweep();
  m->mutable_dtheta1_first()->set_min(1.0), m->mutable_dtheta1_first()->set_max(1.3);
  m->mutable_dtheta1_first()->set_n(3);
  m->mutable_t_set()->set_min(1.0), m->mutable_t_set()->set_max(1.2), m->mutable_t_set()->set_n(4);
  qs.push_back(sw);
  return qs;
}

ServerOptions keyed_options() {
  ServerOptions o;
  o.state_mac_key = std::string(32, 'k');  // the same seals in every dispatcher
  return o;
}

/// The replies of `qs`, served in order by one session on a pool of `threads`.
std::vector<std::string> serve_sliced(const std::vector<v1::Request>& qs, int threads,
                                      const ServerOptions& o = keyed_options()) {
  Dispatcher d(o);
  Scheduler s(threads, std::chrono::microseconds(1), std::chrono::nanoseconds(1));
  std::vector<Job> jobs(qs.size());
  std::atomic<std::size_t> finished{0};
  std::vector<std::thread> workers;
  for (int i = 0; i < threads; ++i) {
    workers.emplace_back([&] {
      while (s.serve()) ++finished;
    });
  }
  for (std::size_t i = 0; i < qs.size(); ++i) {
    jobs[i].request = qs[i];
    jobs[i].new_handle = 1;
    s.submit(1, d.plan(&jobs[i]));
  }
  while (finished < qs.size()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  s.stop();
  for (auto& w : workers) w.join();
  std::vector<std::string> replies;
  for (const Job& j : jobs) replies.push_back(j.reply);
  return replies;
}

TEST(DispatchSlicing, SlicedRepliesAreTheUnslicedBytesOnAnyThreadCount) {
  const std::vector<v1::Request> qs = slicing_requests();
  Dispatcher whole(keyed_options());
  std::vector<std::string> ref;
  for (const v1::Request& q : qs) {
    Job j;
    j.request = q;
    j.new_handle = 1;
    whole.run(&j);
    v1::Response r;
    ASSERT_TRUE(r.ParseFromString(j.reply));
    ASSERT_FALSE(r.has_error()) << r.ShortDebugString();
    ref.push_back(j.reply);
  }
  for (int threads : {1, 2, 3}) {
    const std::vector<std::string> sliced = serve_sliced(qs, threads);
    ASSERT_EQ(sliced.size(), ref.size());
    for (std::size_t i = 0; i < ref.size(); ++i) {
      EXPECT_EQ(sliced[i], ref[i]) << "request " << i << " on " << threads << " threads";
    }
  }
}

TEST(DispatchSlicing, ASlicedStepPastTheDeadlineChangesNothing) {
  ServerOptions o = keyed_options();
  o.limits.request_deadline_ms = 2;
  std::vector<v1::Request> qs;
  v1::Request c;
  c.mutable_create()->set_num_envs(256);
  qs.push_back(c);
  v1::Request r;
  r.mutable_reset()->set_handle(1);
  r.mutable_reset()->add_seeds(3);
  qs.push_back(r);
  v1::Request g;
  g.mutable_get_state()->set_handle(1);
  qs.push_back(g);
  v1::Request st;
  st.mutable_step()->set_handle(1);
  for (int i = 0; i < 256; ++i) st.mutable_step()->add_actions(1.12842);
  qs.push_back(st);  // 256 strides: far more than 2 ms
  qs.push_back(g);
  for (int threads : {1, 2}) {
    const auto replies = serve_sliced(qs, threads, o);
    v1::Response step, before, after;
    ASSERT_TRUE(step.ParseFromString(replies[3]));
    ASSERT_TRUE(before.ParseFromString(replies[2]) && after.ParseFromString(replies[4]));
    EXPECT_EQ(step.error().code(), v1::STATUS_CODE_DEADLINE_EXCEEDED) << step.ShortDebugString();
    EXPECT_EQ(before.get_state().SerializeAsString(), after.get_state().SerializeAsString());
  }
}

// Issue 16: a fixed-point solve is cut into one slice per Newton iteration (it was one slice:
// a long solve held a worker from start to end), with the whole solve's reply bytes.
TEST(DispatchSlicing, AFixedPointSolveIsSlicedPerNewtonIterationWithTheWholeSolvesReply) {
  v1::Request fp;
  fp.set_request_id(4);
  auto* m = fp.mutable_fixed_point();
  m->set_solve_t_set(true);
  m->set_dtheta_minus(1.5);
  m->set_t_set(1.1);
  m->mutable_simulation()->set_h_max(2e-4);  // small steps: a solve of ~80 ms
  v1::Request mp;
  *mp.mutable_multipliers()->mutable_orbit() = *m;
  // The whole solve, as the analysis library runs it.
  const Parameters p = codec::decode(m->parameters());
  const ReturnMap map(Model(p), codec::decode(m->simulation(), SimulationOptions{}));
  const Orbit orbit = find_orbit_tset(map, 1.5, 1.1, 1, codec::decode(m->newton()));
  ASSERT_TRUE(orbit.converged()) << orbit.report.message;
  ASSERT_GE(orbit.report.iterations, 3);
  v1::Response whole;
  whole.set_request_id(4);
  codec::encode(orbit, whole.mutable_fixed_point());
  v1::Response whole_m;
  codec::encode(orbit, whole_m.mutable_multipliers()->mutable_orbit());
  codec::encode(orbit_multipliers(map, orbit, 1e-6), whole_m.mutable_multipliers());

  std::atomic<long> started{0};
  Dispatcher d(keyed_options(), nullptr, &started);
  Scheduler s(1);           // the server's slice and quantum
  std::vector<Job*> order;  // as the tasks finish
  std::mutex mutex;
  std::thread worker([&] {
    while (std::unique_ptr<Task> t = s.serve()) {
      std::lock_guard<std::mutex> lock(mutex);
      order.push_back(t->job);
    }
  });
  Job solve, multipliers, create;
  solve.request = fp;
  multipliers.request = mp;
  create.request.mutable_create()->set_num_envs(1);
  create.new_handle = 1;
  s.submit(1, d.plan(&solve));
  s.submit(1, d.plan(&multipliers));
  while (started.load() < 1) std::this_thread::yield();
  s.submit(2, d.plan(&create));  // another session's short request, once the solve has begun
  for (;;) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (order.size() == 3) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  s.stop();
  worker.join();
  EXPECT_EQ(solve.reply, whole.SerializeAsString());
  EXPECT_EQ(multipliers.reply, whole_m.SerializeAsString());
  // The start and each iteration is a slice (and the phase 0, the end, the multipliers).
  EXPECT_GE(s.stats().slices.load(), 2 * (2 + orbit.report.iterations));
  // The create ran between the solve's slices: it did not wait for the whole solve.
  EXPECT_EQ(order[0], &create) << "the create waited for the solve (" << solve.busy_ns / 1000
                               << " us of worker time)";
  std::cout << "solve: " << orbit.report.iterations << " iterations, " << solve.busy_ns / 1000
            << " us; multipliers " << multipliers.busy_ns / 1000 << " us; create "
            << create.busy_ns / 1000 << " us\n";
}

}  // namespace
}  // namespace wheelgait::server
