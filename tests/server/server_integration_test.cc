// Integration tests of server.cc: a server started in-process on a free loopback port, driven by
// the C++ client and by raw ZeroMQ peers.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <limits>
#include <thread>

#include "server_test_util.h"
#include "state_mac.h"
#include "wheelgait/vector_env.h"

namespace wheelgait::server {
namespace {

using namespace std::chrono_literals;
using testing::client_options;
using testing::RawPeer;
using testing::start_server;
using testing::test_options;

/// A client with a handle of `n` sub-environments, reset with seeds 1..n.
struct GoodClient {
  client::Client c;
  v1::CreateResponse env;
  GoodClient(const Server& s, unsigned n, v1::ActionMode mode = v1::ACTION_MODE_STRIDE)
      : c(client_options(s)) {
    c.handshake();
    env = c.create(v1::EnvConfig(), n, mode);
    std::vector<std::uint64_t> seeds;
    for (unsigned i = 0; i < n; ++i) seeds.push_back(i + 1);
    c.reset(env.handle(), seeds);
  }
  std::vector<std::uint64_t> checksums() {
    const auto st = c.get_state(env.handle());
    return {st.checksums().begin(), st.checksums().end()};
  }
  std::vector<double> actions(double v) const { return std::vector<double>(env.num_envs(), v); }
};

TEST(ServerIntegration, EveryMessageRoundTrips) {
  auto server = start_server();
  client::Client c(client_options(*server));
  const auto& h = c.handshake();
  EXPECT_EQ(h.protocol_version(), 1u);
  EXPECT_NE(h.session(), 0u);
  EXPECT_EQ(h.limits().threads(), 2u);
  EXPECT_GT(h.capabilities_size(), 0);

  const auto env = c.create(v1::EnvConfig(), 3, v1::ACTION_MODE_STRIDE);
  EXPECT_NE(env.handle(), 0u);
  EXPECT_EQ(env.num_envs(), 3u);
  EXPECT_EQ(env.observation_spec().names_size(), 4);
  EXPECT_EQ(env.action_spec().names(0), "T_set");
  EXPECT_EQ(env.autoreset_mode(), v1::AUTORESET_MODE_NEXT_STEP);
  EXPECT_EQ(env.info_detail(), v1::INFO_DETAIL_FULL);

  const auto reset = c.reset(env.handle(), {7, 8, 9});
  EXPECT_EQ(reset.observation_size(), 12);
  EXPECT_EQ(reset.info().outcome_size(), 3);
  EXPECT_EQ(reset.info().time_size(), 3);

  const auto saved = c.get_state(env.handle());
  ASSERT_EQ(saved.states_size(), 3);
  const std::vector<double> a = {1.12842, 1.12842, 1.12842};
  const v1::StepResponse first = c.step(env.handle(), a);
  EXPECT_EQ(first.observation_size(), 12);
  EXPECT_EQ(first.reward_size(), 3);
  EXPECT_EQ(first.terminated_size(), 3);
  EXPECT_EQ(first.info().strides_size(), 3);
  EXPECT_EQ(first.info().distance_size(), 3);
  for (int i = 0; i < 3; ++i) EXPECT_GT(first.info().time(i), 0.0);
  // Restoring the state and stepping again reproduces the step bit for bit.
  const auto restored = c.set_state(env.handle(), {saved.states().begin(), saved.states().end()});
  EXPECT_EQ(std::vector<std::uint64_t>(restored.checksums().begin(), restored.checksums().end()),
            std::vector<std::uint64_t>(saved.checksums().begin(), saved.checksums().end()));
  const v1::StepResponse again = c.step(env.handle(), a);
  EXPECT_EQ(again.SerializeAsString(), first.SerializeAsString());

  // Tick mode, same-step autoreset.
  const auto tick =
      c.create(v1::EnvConfig(), 2, v1::ACTION_MODE_TICK, v1::AUTORESET_MODE_SAME_STEP);
  EXPECT_EQ(tick.observation_spec().names_size(), 5);
  c.reset(tick.handle(), {1, 2});
  const auto& ts = c.step(tick.handle(), std::vector<double>{0.0, 0.1});
  EXPECT_EQ(ts.final_observation_size(), 10);
  EXPECT_EQ(ts.final_info().outcome_size(), 2);
  // Events-only info: the counters without the doubles.
  const auto lean = c.create(v1::EnvConfig(), 2, v1::ACTION_MODE_TICK, v1::AUTORESET_MODE_NEXT_STEP,
                             v1::INFO_DETAIL_EVENTS);
  EXPECT_EQ(lean.info_detail(), v1::INFO_DETAIL_EVENTS);
  c.reset(lean.handle());
  const auto& ls = c.step(lean.handle(), std::vector<double>{0.0, 0.0});
  EXPECT_EQ(ls.info().flags_size(), 2);
  EXPECT_EQ(ls.info().time_size(), 0);
  c.close(lean.handle());
  c.close(tick.handle());
  c.close(env.handle());
  EXPECT_THROW(c.get_state(env.handle()), client::StatusError);

  // Analysis.
  v1::FixedPointRequest fp;
  fp.set_solve_t_set(true);
  fp.set_dtheta_minus(1.5);
  fp.set_t_set(1.1);
  const auto orbit = c.fixed_point(fp);
  EXPECT_TRUE(orbit.converged()) << orbit.message();
  EXPECT_NEAR(orbit.t_set(), 1.1284205476, 1e-8);
  v1::MultipliersRequest mr;
  *mr.mutable_orbit() = fp;
  const auto mult = c.multipliers(mr);
  EXPECT_EQ(mult.jacobian_size(), 9);
  EXPECT_NEAR(mult.spectral_radius(), 3.8439, 0.01);
  v1::SweepRequest sw;
  sw.mutable_dtheta1_first()->set_min(1.1);
  sw.mutable_dtheta1_first()->set_max(1.2);
  sw.mutable_dtheta1_first()->set_n(2);
  sw.mutable_t_set()->set_min(1.1);
  sw.mutable_t_set()->set_max(1.15);
  sw.mutable_t_set()->set_n(2);
  const auto sweep = c.sweep(sw);
  EXPECT_EQ(sweep.outcome_size(), 4);
  EXPECT_EQ(sweep.difference_size(), 4);
}

/// Sends `q` (with the session's next sequence) and expects a Status with `code`.
void expect_status(client::Client& c, v1::Request q, v1::StatusCode code) {
  const v1::Response& r = c.call(&q);
  ASSERT_TRUE(r.has_error()) << q.ShortDebugString();
  EXPECT_EQ(r.error().code(), code) << r.error().message();
  EXPECT_FALSE(r.error().message().empty());
}

TEST(ServerIntegration, BadInputGetsStatusAndChangesNothing) {
  auto server = start_server();
  GoodClient good(*server, 2);
  GoodClient bad(*server, 2);
  const auto good_sums = good.checksums();
  const auto bad_sums = bad.checksums();
  const std::uint64_t h = bad.env.handle();
  const double nan = std::numeric_limits<double>::quiet_NaN();

  auto step = [&](std::vector<double> a, std::uint64_t handle) {
    v1::Request q;
    q.mutable_step()->set_handle(handle);
    q.mutable_step()->mutable_actions()->Add(a.begin(), a.end());
    return q;
  };
  expect_status(bad.c, step({1.1}, h), v1::STATUS_CODE_INVALID_ARGUMENT);            // size
  expect_status(bad.c, step({1.1, 1.1, 1.1}, h), v1::STATUS_CODE_INVALID_ARGUMENT);  // size
  expect_status(bad.c, step({1.1, nan}, h), v1::STATUS_CODE_INVALID_ARGUMENT);       // NaN
  expect_status(bad.c, step({1.1, 99.0}, h), v1::STATUS_CODE_INVALID_ARGUMENT);      // range
  expect_status(bad.c, step({1.1, 1.1}, 987654), v1::STATUS_CODE_NOT_FOUND);         // handle
  expect_status(bad.c, step({1.1, 1.1}, good.env.handle()), v1::STATUS_CODE_PERMISSION_DENIED);
  expect_status(bad.c, v1::Request(), v1::STATUS_CODE_UNKNOWN_MESSAGE);
  {
    v1::Request q;
    q.mutable_get_state()->set_handle(good.env.handle());
    expect_status(bad.c, q, v1::STATUS_CODE_PERMISSION_DENIED);
    q.mutable_set_state()->set_handle(h);
    q.mutable_set_state()->add_states("garbage");
    q.mutable_set_state()->add_states("garbage");
    expect_status(bad.c, q, v1::STATUS_CODE_INVALID_ARGUMENT);
    q.mutable_reset()->set_handle(h);
    q.mutable_reset()->add_seeds(1);  // one seed for two sub-environments
    expect_status(bad.c, q, v1::STATUS_CODE_INVALID_ARGUMENT);
    q.mutable_create()->set_num_envs(0);
    expect_status(bad.c, q, v1::STATUS_CODE_INVALID_ARGUMENT);
    q.mutable_create()->set_num_envs(1);
    q.mutable_create()->mutable_config()->mutable_parameters()->set_m_h(-1);
    expect_status(bad.c, q, v1::STATUS_CODE_INVALID_ARGUMENT);
    q.mutable_create()->mutable_config()->mutable_parameters()->set_m_h(nan);
    expect_status(bad.c, q, v1::STATUS_CODE_INVALID_ARGUMENT);
    q.mutable_create()->Clear();
    q.mutable_create()->set_num_envs(1);
    q.mutable_create()->set_action_mode(static_cast<v1::ActionMode>(42));
    expect_status(bad.c, q, v1::STATUS_CODE_INVALID_ARGUMENT);
    q.mutable_create()->Clear();
    q.mutable_create()->set_num_envs(server->options().limits.max_batch_size + 1);
    expect_status(bad.c, q, v1::STATUS_CODE_INVALID_ARGUMENT);
  }
  // Raw peers: malformed bytes, bad framing, an unknown session, a stale sequence, a payload
  // from a future protocol (an unknown field).
  RawPeer raw(server->endpoint());
  auto raw_status = [&](const std::optional<std::string>& body, v1::StatusCode code) {
    ASSERT_TRUE(body.has_value());
    v1::Response r;
    ASSERT_TRUE(r.ParseFromString(*body));
    ASSERT_TRUE(r.has_error());
    EXPECT_EQ(r.error().code(), code) << r.error().message();
  };
  raw.send(std::string("\xff\xff\xff\xff garbage", 13));
  raw_status(raw.receive(), v1::STATUS_CODE_MALFORMED);
  raw.send_frames({"", "a", "b"});
  raw_status(raw.receive(), v1::STATUS_CODE_MALFORMED);
  raw.send(std::string("\x0a\x05"
                       "ab",
                       4),
           /*delimiter=*/false);  // DEALER framing, truncated
  raw_status(raw.receive(), v1::STATUS_CODE_MALFORMED);
  v1::Request q = step({1.1, 1.1}, h);
  q.set_session(12345);
  q.set_sequence(1);
  raw.send(q);
  raw_status(raw.receive(), v1::STATUS_CODE_NOT_FOUND);
  q.set_session(bad.c.session());
  q.set_sequence(1);  // long completed
  raw.send(q);
  raw_status(raw.receive(), v1::STATUS_CODE_ABORTED);
  v1::Request future;
  future.set_session(bad.c.session());
  future.set_sequence(100000);
  std::string bytes = future.SerializeAsString() + std::string("\xba\x06\x00", 3);  // field 103
  raw.send(bytes);
  raw_status(raw.receive(), v1::STATUS_CODE_UNKNOWN_MESSAGE);

  // Nothing changed, and both clients keep being served.
  EXPECT_EQ(good.checksums(), good_sums);
  EXPECT_GE(server->stats().errors.load(), 20);
  EXPECT_NO_THROW(good.c.step(good.env.handle(), good.actions(1.12842)));
  EXPECT_NE(good.checksums(), good_sums);
  EXPECT_EQ(bad.checksums(), bad_sums);
  EXPECT_NO_THROW(bad.c.step(h, bad.actions(1.12842)));
}

TEST(ServerIntegration, BadInputLeavesOwnEnvironmentUnchanged) {
  auto server = start_server();
  GoodClient c(*server, 3);
  const auto sums = c.checksums();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(c.c.step(c.env.handle(), {1.1, nan, 1.1}), client::StatusError);
  EXPECT_THROW(c.c.step(c.env.handle(), {1.1, 1.1, 0.01}), client::StatusError);
  EXPECT_THROW(c.c.step(c.env.handle(), {1.1, 1.1}), client::StatusError);
  EXPECT_THROW(c.c.set_state(c.env.handle(), {"x", "y", "z"}), client::StatusError);
  auto blobs = c.c.get_state(c.env.handle());
  std::vector<std::string> mixed(blobs.states().begin(), blobs.states().end());
  mixed[2] = "corrupt";  // the first two would be accepted: all or nothing
  EXPECT_THROW(c.c.set_state(c.env.handle(), mixed), client::StatusError);
  EXPECT_EQ(c.checksums(), sums);
}

TEST(ServerIntegration, SixteenClientsNoReplyLostOrMisrouted) {
  auto server = start_server();
  constexpr int kClients = 16, kSteps = 30, kEnvs = 2;
  std::atomic<int> failures{0}, replies{0};
  std::vector<std::thread> threads;
  for (int k = 0; k < kClients; ++k) {
    threads.emplace_back([&, k] {
      try {
        client::Client c(client_options(*server));
        c.handshake();
        v1::EnvConfig config;
        config.mutable_start_noise()->set_dtheta_minus(0.02);
        const auto env = c.create(config, kEnvs, v1::ACTION_MODE_TICK);
        // The in-process twin of this client's handle.
        EnvConfig ref_config;
        ref_config.mode = ActionMode::kTick;
        ref_config.start_noise.dtheta_minus = 0.02;
        VectorEnvironment twin(ref_config, kEnvs, AutoresetMode::kNextStep, 1);
        VectorStepResult out;
        const std::vector<std::optional<std::uint64_t>> seeds = {100u + k, 200u + k};
        twin.reset(seeds, {}, {}, &out);
        const auto r0 = c.reset(env.handle(), {100u + k, 200u + k});
        if (!std::equal(out.observations.begin(), out.observations.end(),
                        r0.observation().begin())) {
          ++failures;
        }
        for (int t = 0; t < kSteps; ++t) {
          const std::vector<double> a = {0.01 * (k % 5), -0.01 * (t % 3)};
          const auto& r = c.step(env.handle(), a);
          twin.step(a, &out);
          ++replies;
          if (r.observation_size() != static_cast<int>(out.observations.size()) ||
              !std::equal(out.observations.begin(), out.observations.end(),
                          r.observation().begin())) {
            ++failures;
          }
        }
        c.close(env.handle());
      } catch (const std::exception& e) {
        ADD_FAILURE() << "client " << k << ": " << e.what();
        ++failures;
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(replies.load(), kClients * kSteps);
}

TEST(ServerIntegration, ClientDyingMidRequestLeavesServerUnaffected) {
  auto server = start_server();
  GoodClient good(*server, 2);
  const auto sums = good.checksums();
  for (int k = 0; k < 5; ++k) {
    client::Client doomed(client_options(*server));
    doomed.handshake();
    const auto env = doomed.create(v1::EnvConfig(), 256, v1::ACTION_MODE_STRIDE);
    doomed.reset(env.handle());
    // Send a big step and vanish before the reply.
    v1::Request q;
    q.set_session(doomed.session());
    q.set_sequence(100);
    q.mutable_step()->set_handle(env.handle());
    for (int i = 0; i < 256; ++i) q.mutable_step()->add_actions(1.12842);
    auto raw = std::make_unique<RawPeer>(server->endpoint());
    raw->send(q);
    raw.reset();
    // A peer that sends half a multipart message and dies.
    RawPeer half(server->endpoint());
    half.socket().send(zmq::message_t(), zmq::send_flags::sndmore);
  }
  EXPECT_EQ(good.checksums(), sums);
  EXPECT_NO_THROW(good.c.step(good.env.handle(), good.actions(1.12842)));
  client::Client fresh(client_options(*server));
  EXPECT_NO_THROW(fresh.handshake());
}

TEST(ServerIntegration, OversizedFrameIsRefused) {
  ServerOptions o = test_options();
  o.limits.max_message_bytes = 64 * 1024;
  auto server = start_server(o);
  GoodClient good(*server, 1);
  RawPeer big(server->endpoint());
  big.send(std::string(1 << 20, 'x'));
  EXPECT_FALSE(big.receive(500ms).has_value());  // the connection is dropped, not served
  // A request over the limit through the client times out the same way.
  client::Client c(client_options(*server, 500ms, 0));
  c.handshake();
  v1::Request q;
  q.mutable_step()->set_handle(1);
  q.mutable_step()->mutable_actions()->Resize(20000, 1.0);
  EXPECT_THROW(c.call(&q), client::TimeoutError);
  EXPECT_NO_THROW(good.c.step(good.env.handle(), good.actions(1.12842)));
}

TEST(ServerIntegration, RetriedRequestStepsOnce) {
  auto server = start_server();
  GoodClient c(*server, 2);
  const auto before = c.c.get_state(c.env.handle());
  // The same (session, sequence) three times, the last from a new connection (Lazy Pirate).
  v1::Request q;
  q.set_request_id(777);
  q.set_session(c.c.session());
  q.set_sequence(1000);
  q.mutable_step()->set_handle(c.env.handle());
  q.mutable_step()->add_actions(1.12842);
  q.mutable_step()->add_actions(1.12842);
  RawPeer a(server->endpoint());
  a.send(q);
  const auto r1 = a.receive();
  a.send(q);
  const auto r2 = a.receive();
  RawPeer b(server->endpoint());
  b.send(q);
  const auto r3 = b.receive();
  ASSERT_TRUE(r1 && r2 && r3);
  EXPECT_EQ(*r1, *r2);
  EXPECT_EQ(*r1, *r3);
  v1::Response resp;
  ASSERT_TRUE(resp.ParseFromString(*r1));
  ASSERT_TRUE(resp.has_step()) << resp.ShortDebugString();
  EXPECT_GE(server->stats().replays.load(), 2);
  // A retry while the request is in flight: the reply goes to the newest connection.
  q.set_sequence(1001);
  RawPeer c1(server->endpoint()), c2(server->endpoint());
  c1.send(q);
  c2.send(q);
  EXPECT_TRUE(c2.receive().has_value());
  EnvConfig config;
  VectorEnvironment twin(config, 2, AutoresetMode::kNextStep, 1);
  // The server's blobs carry its MAC after the environment's blob.
  for (int i = 0; i < 2; ++i) {
    const std::string& sealed = before.states(i);
    twin.set_state(i, std::string_view(sealed).substr(0, sealed.size() - StateMac::kTagBytes));
  }
  VectorStepResult out;
  twin.step({1.12842, 1.12842}, &out);
  twin.step({1.12842, 1.12842}, &out);  // sequences 1000 and 1001, once each
  v1::Request g;
  g.set_session(c.c.session());
  g.set_sequence(1002);
  g.mutable_get_state()->set_handle(c.env.handle());
  const auto reply = a.call(g);
  ASSERT_TRUE(reply && reply->has_get_state());
  const auto& now = reply->get_state();
  EXPECT_EQ(now.checksums(0), twin.env(0).state_checksum());
  EXPECT_EQ(now.checksums(1), twin.env(1).state_checksum());
  EXPECT_NE(now.checksums(0), before.checksums(0));
}

// Hardening (issue 12).

/// A raw handshake over `peer`; the session id.
std::uint64_t raw_handshake(RawPeer& peer, const std::string& name = "raw") {
  v1::Request h;
  h.set_request_id(1);
  h.mutable_handshake()->set_protocol_version(1);
  h.mutable_handshake()->set_client_name(name);
  const auto r = peer.call(h);
  EXPECT_TRUE(r && r->has_handshake());
  return r ? r->session() : 0;
}

TEST(ServerIntegration, MessagesOverTheFrameOrByteBoundAreRefusedByTheRouter) {
  // Finding 4: --max-message-bytes bounded each frame, not a message of many frames.
  ServerOptions o = test_options();
  o.limits.max_message_bytes = 2048;
  auto server = start_server(o);
  RawPeer peer(server->endpoint());
  peer.send_frames({"", std::string(1500, 'a'), std::string(1500, 'b')});  // 3000 bytes in all
  auto body = peer.receive(2000ms);
  ASSERT_TRUE(body.has_value());
  v1::Response r;
  ASSERT_TRUE(r.ParseFromString(*body));
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  EXPECT_NE(r.error().message().find("bytes in all"), std::string::npos) << r.error().message();
  std::vector<std::string> many(256, std::string(4, 'f'));
  peer.send_frames(many);
  body = peer.receive(2000ms);
  ASSERT_TRUE(body.has_value());
  ASSERT_TRUE(r.ParseFromString(*body));
  EXPECT_NE(r.error().message().find("a message of 257 frames"), std::string::npos)
      << r.error().message();
  // The same peer is still served.
  EXPECT_NE(raw_handshake(peer), 0u);
}

TEST(ServerIntegration, AHugeRequestIsRefusedBeforeParsingAndOthersAreServed) {
  // Finding 3: 2e6 empty blobs were parsed on the router (2.5 s, 29x the size in memory).
  auto server = start_server();
  GoodClient good(*server, 1);
  RawPeer peer(server->endpoint());
  v1::Request q;
  q.set_session(raw_handshake(peer));
  q.set_sequence(1);
  q.mutable_set_state()->set_handle(1);
  for (int i = 0; i < 2000000; ++i) q.mutable_set_state()->add_states("");
  const auto r = peer.call(q);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->error().code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  EXPECT_NE(r->error().message().find("refused before parsing"), std::string::npos)
      << r->error().message();
  EXPECT_NO_THROW(good.c.step(good.env.handle(), good.actions(1.12842)));
}

TEST(ServerIntegration, RefusedRequestsKeepTheSessionAlive) {
  // Finding 8: requests the router refused (unknown handle) did not refresh the idle time.
  ServerOptions o = test_options();
  o.limits.idle_timeout_ms = 400;
  auto server = start_server(o);
  client::Client c(client_options(*server));
  c.handshake();
  for (int i = 0; i < 12; ++i) {  // 1.2 s of refused requests, 3x the idle timeout
    v1::Request q;
    q.mutable_get_state()->set_handle(987654);
    const v1::Response& r = c.call(&q);
    ASSERT_EQ(r.error().code(), v1::STATUS_CODE_NOT_FOUND) << r.error().message();
    ASSERT_NE(r.error().message().find("unknown handle"), std::string::npos)
        << "the session expired: " << r.error().message();
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_NO_THROW(c.create(v1::EnvConfig(), 1));
}

TEST(ServerIntegration, OnePeerCannotQueueMoreThanItsBound) {
  // Finding 4: one peer's requests on the workers were bounded only by the sessions it opened.
  ServerOptions o = test_options();
  o.limits.max_queued_per_peer = 1;
  auto server = start_server(o);
  RawPeer peer(server->endpoint());
  const std::uint64_t a = raw_handshake(peer), b = raw_handshake(peer);
  v1::Request sweep;
  sweep.set_sequence(1);
  auto* sw = sweep.mutable_sweep();
  sw->mutable_dtheta1_first()->set_min(1.0), sw->mutable_dtheta1_first()->set_max(1.3);
  sw->mutable_dtheta1_first()->set_n(100);
  sw->mutable_t_set()->set_min(1.0), sw->mutable_t_set()->set_max(1.2),
      sw->mutable_t_set()->set_n(50);
  sweep.set_session(a);
  sweep.set_request_id(10);
  peer.send(sweep);
  sweep.set_session(b);
  sweep.set_request_id(11);
  peer.send(sweep);
  // The second is refused at once; the first is still running.
  auto body = peer.receive(2000ms);
  ASSERT_TRUE(body.has_value());
  v1::Response r;
  ASSERT_TRUE(r.ParseFromString(*body));
  EXPECT_EQ(r.request_id(), 11u);
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  EXPECT_NE(r.error().message().find("max_queued_per_peer"), std::string::npos);
  // Another peer is served meanwhile.
  client::Client other(client_options(*server));
  EXPECT_NO_THROW(other.handshake());
  server->stop();
}

TEST(ServerIntegration, StateBlobsOfAnotherServerAreRefusedUnlessTheyShareTheKey) {
  // Finding 6: a blob carried only an FNV-1a checksum anyone can recompute.
  auto one = start_server(), two = start_server();
  GoodClient a(*one, 2), b(*two, 2);
  const auto blobs = a.c.get_state(a.env.handle());
  const std::vector<std::string> states(blobs.states().begin(), blobs.states().end());
  try {
    b.c.set_state(b.env.handle(), states);
    ADD_FAILURE() << "a blob of another server was accepted";
  } catch (const client::StatusError& e) {
    EXPECT_EQ(e.code(), v1::STATUS_CODE_INVALID_ARGUMENT);
    EXPECT_NE(std::string(e.what()).find("not authenticated"), std::string::npos) << e.what();
  }
  // A restarted server with the same --state-key takes them.
  const std::string key = std::string(WHEELGAIT_BINARY_DIR) + "/state-key-test";
  std::ofstream(key) << std::string(48, 'k');
  ServerOptions o = test_options();
  o.state_key_file = key;
  std::vector<std::uint64_t> sums;
  {
    auto first = start_server(o);
    GoodClient c(*first, 2);
    const auto saved = c.c.get_state(c.env.handle());
    c.c.set_state(c.env.handle(), {saved.states().begin(), saved.states().end()});
    sums.assign(saved.checksums().begin(), saved.checksums().end());
    std::ofstream(key + ".blobs", std::ios::binary) << saved.SerializeAsString();
  }
  auto restarted = start_server(o);
  GoodClient d(*restarted, 2);
  v1::GetStateResponse saved;
  std::ifstream in(key + ".blobs", std::ios::binary);
  ASSERT_TRUE(saved.ParseFromIstream(&in));
  const auto restored =
      d.c.set_state(d.env.handle(), {saved.states().begin(), saved.states().end()});
  EXPECT_EQ(std::vector<std::uint64_t>(restored.checksums().begin(), restored.checksums().end()),
            sums);
}

}  // namespace
}  // namespace wheelgait::server
