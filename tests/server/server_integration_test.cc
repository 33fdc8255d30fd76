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
  expect_status(bad.c, v1::Request(), v1::STATUS_CODE_INVALID_ARGUMENT);  // no payload
  {
    v1::Request q;
    q.mutable_get_state()->set_handle(good.env.handle());
    expect_status(bad.c, q, v1::STATUS_CODE_PERMISSION_DENIED);
    q.mutable_set_state()->set_handle(h);
    q.mutable_set_state()->add_states("garbage");
    q.mutable_set_state()->add_states("garbage");
    expect_status(bad.c, q, v1::STATUS_CODE_INVALID_ARGUMENT);
    q.mutable_reset()->set_handle(h);
    q.mutable_reset()->add_seeds(1);  // three seeds for two sub-environments
    q.mutable_reset()->add_seeds(2);
    q.mutable_reset()->add_seeds(3);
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
    expect_status(bad.c, q, v1::STATUS_CODE_RESOURCE_EXHAUSTED);  // a limit, like all others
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
  raw_status(raw.receive(), v1::STATUS_CODE_INVALID_ARGUMENT);
  raw.send_frames({"", "a", "b"});
  raw_status(raw.receive(), v1::STATUS_CODE_INVALID_ARGUMENT);
  raw.send(std::string("\x0a\x05"
                       "ab",
                       4),
           /*delimiter=*/false);  // DEALER framing, truncated
  raw_status(raw.receive(), v1::STATUS_CODE_INVALID_ARGUMENT);
  v1::Request q = step({1.1, 1.1}, h);
  q.set_session(12345);
  q.set_sequence(1);
  raw.send(q);
  raw_status(raw.receive(), v1::STATUS_CODE_NOT_FOUND);
  q.set_session(bad.c.session());
  q.set_sequence(1);  // long completed
  raw.send(q);
  raw_status(raw.receive(), v1::STATUS_CODE_ABORTED);
  v1::Request hs;  // a session of its own: the refusal uses up its sequence
  hs.mutable_handshake()->set_protocol_version(1);
  hs.mutable_handshake()->set_protocol_minor(1);
  const auto opened = raw.call(hs);
  ASSERT_TRUE(opened && opened->has_handshake());
  v1::Request future;
  future.set_session(opened->handshake().session());
  future.set_sequence(100000);
  std::string bytes = future.SerializeAsString() + std::string("\xba\x06\x00", 3);  // field 103
  raw.send(bytes);
  raw_status(raw.receive(), v1::STATUS_CODE_UNIMPLEMENTED);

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
  // Over the limit but under the backstop (twice the limit): a RESOURCE_EXHAUSTED reply, and the
  // connection stays usable.
  big.send(std::string(100 * 1024, 'x'));
  const auto refused = big.receive(2000ms);
  ASSERT_TRUE(refused.has_value());
  v1::Response r;
  ASSERT_TRUE(r.ParseFromString(*refused));
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  EXPECT_NE(r.error().message().find("102400 bytes"), std::string::npos) << r.error().message();
  EXPECT_NE(r.error().message().find("65536"), std::string::npos) << r.error().message();
  v1::Request hs;
  hs.mutable_handshake()->set_protocol_version(1);
  hs.mutable_handshake()->set_protocol_minor(1);
  const auto again = big.call(hs);
  ASSERT_TRUE(again.has_value());
  EXPECT_TRUE(again->has_handshake());
  EXPECT_EQ(again->handshake().limits().hard_max_message_bytes(), 128u * 1024);
  // Over the backstop: ZeroMQ drops the connection before the server sees the frame.
  RawPeer huge(server->endpoint());
  huge.send(std::string(1 << 20, 'x'));
  EXPECT_FALSE(huge.receive(500ms).has_value());
  // A request over the limit through the client is a StatusError, not a timeout.
  client::Client c(client_options(*server, 2000ms, 0));
  c.handshake();
  v1::Request q;
  q.mutable_step()->set_handle(1);
  q.mutable_step()->mutable_actions()->Resize(10000, 1.0);
  try {
    c.call_ok(&q);
    ADD_FAILURE() << "an oversized request was served";
  } catch (const client::StatusError& e) {
    EXPECT_EQ(e.code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  }
  EXPECT_NO_THROW(good.c.step(good.env.handle(), good.actions(1.12842)));
}

TEST(ServerIntegration, RetriedRequestStepsOnce) {
  auto server = start_server(test_options(1));  // one worker: every session's jobs in one queue
  GoodClient c(*server, 2);
  // A second handle of the session at the slowest valid stride settings: a step of it is held in
  // flight by its own work (milliseconds), whichever thread runs it.
  v1::EnvConfig slow_config;
  testing::slowest_valid_stride(slow_config.mutable_simulation());
  const auto slow = c.c.create(slow_config, 2, v1::ACTION_MODE_STRIDE);
  c.c.reset(slow.handle(), {1, 2});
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
  // A retry from a second connection while the request is in flight: the reply goes to the
  // newest connection. Two connections are not ordered with each other, so every order here is
  // made by messages: a peer sends a request, then a marker the router answers itself (a request
  // for session 0, never issued: NOT_FOUND); one connection's messages are taken in order, so
  // the marker's reply means the router has taken the request. If c2's marker is answered before
  // the step, the retry found the step in flight (a replay would have been sent before the
  // marker's reply). The step is of the slow handle: before, it was of the fast one held behind
  // another session's sweep on the one worker, which the express lane (issue 16) could pass, so
  // that on a loaded machine about one run in ten never found it in flight.
  RawPeer c1(server->endpoint()), c2(server->endpoint());
  std::uint64_t marker_id = 5000;
  auto send_marker = [&](RawPeer& peer) {
    v1::Request m;
    m.set_request_id(++marker_id);
    m.set_sequence(1);
    m.mutable_get_state()->set_handle(1);
    peer.send(m);
    return marker_id;
  };
  // The replies on `peer` up to the marker's (included), in order.
  auto replies_until = [](RawPeer& peer, std::uint64_t marker) {
    std::vector<v1::Response> replies;
    while (replies.empty() || replies.back().request_id() != marker) {
      const auto body = peer.receive();
      if (!body) {
        ADD_FAILURE() << "no reply to marker " << marker;
        break;
      }
      replies.emplace_back();
      EXPECT_TRUE(replies.back().ParseFromString(*body));
    }
    return replies;
  };
  std::uint64_t sequence = 1001;  // the session's next sequence
  v1::Request held = q;
  held.set_request_id(778);
  held.mutable_step()->set_handle(slow.handle());
  auto expect_held_reply = [&](const v1::Response& r) {
    EXPECT_EQ(r.request_id(), 778u);
    EXPECT_EQ(r.sequence(), held.sequence());
    EXPECT_TRUE(r.has_step()) << r.ShortDebugString();
  };
  replies_until(c2, send_marker(c2));  // c2 is connected
  int held_steps = 0;                  // steps of the slow handle
  bool in_flight = false;
  for (int round = 0; round < 4 && !in_flight; ++round) {
    held.set_sequence(sequence++);
    ++held_steps;
    c1.send(held);
    replies_until(c1, send_marker(c1));  // the step is taken
    c2.send(held);
    const auto replies = replies_until(c2, send_marker(c2));
    ASSERT_FALSE(replies.empty());
    in_flight = replies.size() == 1;
    if (in_flight) {
      const auto body = c2.receive();  // the step's reply, routed to the retry's connection
      ASSERT_TRUE(body.has_value());
      ASSERT_TRUE(resp.ParseFromString(*body));
      expect_held_reply(resp);
    } else {
      expect_held_reply(replies.front());  // it ended first (a loaded machine): again
    }
  }
  EXPECT_TRUE(in_flight) << "every step ended before its retry came";
  // Each sequence of the slow handle ran once: one more step is its stride number held_steps + 1
  // (the Table II gait walks 9 strides).
  held.set_sequence(sequence++);
  const auto next = a.call(held);
  ASSERT_TRUE(next && next->has_step()) << (next ? next->ShortDebugString() : "no reply");
  EXPECT_EQ(next->step().info().strides(0), held_steps + 1);
  EXPECT_EQ(next->step().info().strides(1), held_steps + 1);
  // And the fast handle's sequence 1000 ran once.
  EnvConfig config;
  VectorEnvironment twin(config, 2, AutoresetMode::kNextStep, 1);
  // The server's blobs carry its MAC after the environment's blob.
  for (int i = 0; i < 2; ++i) {
    const std::string& sealed = before.states(i);
    twin.set_state(i, std::string_view(sealed).substr(0, sealed.size() - StateMac::kTagBytes));
  }
  VectorStepResult out;
  twin.step({1.12842, 1.12842}, &out);
  v1::Request g;
  g.set_session(c.c.session());
  g.set_sequence(sequence++);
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
  h.mutable_handshake()->set_protocol_minor(1);
  h.mutable_handshake()->set_client_name(name);
  const auto r = peer.call(h);
  EXPECT_TRUE(r && r->has_handshake());
  return r ? r->session() : 0;
}

TEST(ServerIntegration, TheHandshakeAnnouncesTheWorkAndMemoryLimits) {
  ServerOptions o = test_options();
  o.limits.request_deadline_ms = 1234;
  o.limits.max_queued_per_peer = 3;
  auto server = start_server(o);
  client::Client c(client_options(*server));
  const auto& l = c.handshake().limits();
  EXPECT_EQ(l.request_deadline_ms(), 1234u);
  EXPECT_EQ(l.max_queued_per_peer(), 3u);
  EXPECT_EQ(l.max_state_bytes(), 65536u);
  EXPECT_EQ(l.max_integration_steps(), 100000u);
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

// ---------------------------------------------------------------------------------------------
// Protocol 1.1.

/// A raw handshake of protocol 1.1 with `nonce`.
v1::Request handshake_request(std::uint64_t nonce, std::uint64_t request_id = 1) {
  v1::Request q;
  q.set_request_id(request_id);
  q.mutable_handshake()->set_protocol_version(1);
  q.mutable_handshake()->set_protocol_minor(1);
  q.mutable_handshake()->set_nonce(nonce);
  return q;
}

TEST(Protocol11, StatusCodesFollowGoogleRpc) {
  EXPECT_EQ(v1::STATUS_CODE_OK, 0);
  EXPECT_EQ(v1::STATUS_CODE_CANCELLED, 1);
  EXPECT_EQ(v1::STATUS_CODE_UNKNOWN, 2);
  EXPECT_EQ(v1::STATUS_CODE_INVALID_ARGUMENT, 3);
  EXPECT_EQ(v1::STATUS_CODE_DEADLINE_EXCEEDED, 4);
  EXPECT_EQ(v1::STATUS_CODE_NOT_FOUND, 5);
  EXPECT_EQ(v1::STATUS_CODE_ALREADY_EXISTS, 6);
  EXPECT_EQ(v1::STATUS_CODE_PERMISSION_DENIED, 7);
  EXPECT_EQ(v1::STATUS_CODE_RESOURCE_EXHAUSTED, 8);
  EXPECT_EQ(v1::STATUS_CODE_FAILED_PRECONDITION, 9);
  EXPECT_EQ(v1::STATUS_CODE_ABORTED, 10);
  EXPECT_EQ(v1::STATUS_CODE_OUT_OF_RANGE, 11);
  EXPECT_EQ(v1::STATUS_CODE_UNIMPLEMENTED, 12);
  EXPECT_EQ(v1::STATUS_CODE_INTERNAL, 13);
  EXPECT_EQ(v1::STATUS_CODE_UNAVAILABLE, 14);
  EXPECT_EQ(v1::STATUS_CODE_DATA_LOSS, 15);
  EXPECT_EQ(v1::STATUS_CODE_UNAUTHENTICATED, 16);
}

TEST(Protocol11, AVersion10ClientIsRefusedNamingBothVersions) {
  auto server = start_server();
  RawPeer raw(server->endpoint());
  v1::Request q = handshake_request(0);
  q.mutable_handshake()->clear_protocol_minor();  // what a 1.0 client sends
  const auto r = raw.call(q);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->error().code(), v1::STATUS_CODE_FAILED_PRECONDITION);
  EXPECT_NE(r->error().message().find("protocol 1.0 is not supported"), std::string::npos)
      << r->error().message();
  EXPECT_NE(r->error().message().find("speaks 1.1"), std::string::npos) << r->error().message();
  EXPECT_EQ(server->stats().sessions.load(), 0);
  const auto ok = raw.call(handshake_request(0));
  ASSERT_TRUE(ok && ok->has_handshake());
  EXPECT_EQ(ok->handshake().protocol_minor(), 1u);
}

TEST(Protocol11, ThousandEnvironmentsCreatedAndClosedWithDefaultLimits) {
  auto server = start_server();  // default limits: 32 sessions, 600 s idle timeout
  int refused = 0;
  for (int k = 0; k < 1000; ++k) {
    try {
      client::Client c(client_options(*server));
      c.handshake();
      const auto env = c.create(v1::EnvConfig(), 1);
      c.reset(env.handle(), {static_cast<std::uint64_t>(k)});
      c.close(env.handle());
    } catch (const client::StatusError& e) {  // the client's destructor ends the session
      ++refused;
      ADD_FAILURE() << "environment " << k << ": " << e.what();
      break;
    }
  }
  EXPECT_EQ(refused, 0);
  EXPECT_EQ(server->stats().sessions.load(), 0);
}

TEST(Protocol11, RepeatedHandshakeReturnsOneSession) {
  auto server = start_server();
  RawPeer a(server->endpoint()), b(server->endpoint());
  const v1::Request q = handshake_request(0xfeedULL);
  const auto r1 = a.call(q);
  const auto r2 = a.call(q);  // the same bytes: a lost reply, retried
  const auto r3 = b.call(handshake_request(0xfeedULL, 99));  // another connection, another id
  ASSERT_TRUE(r1 && r2 && r3);
  ASSERT_TRUE(r1->has_handshake() && r2->has_handshake() && r3->has_handshake());
  EXPECT_EQ(r1->handshake().session(), r2->handshake().session());
  EXPECT_EQ(r1->handshake().session(), r3->handshake().session());
  EXPECT_EQ(r3->request_id(), 99u);
  EXPECT_EQ(server->stats().sessions.load(), 1);
  // Another nonce, or none, opens another session.
  const auto other = a.call(handshake_request(0xbeefULL));
  const auto none1 = a.call(handshake_request(0));
  const auto none2 = a.call(handshake_request(0));
  ASSERT_TRUE(other && none1 && none2);
  EXPECT_NE(other->handshake().session(), r1->handshake().session());
  EXPECT_NE(none1->handshake().session(), none2->handshake().session());
  EXPECT_EQ(server->stats().sessions.load(), 4);
  // Through the client: handshake() twice is one session, and the sequence goes on.
  client::Client c(client_options(*server));
  const auto s1 = c.handshake().session();
  const auto env = c.create(v1::EnvConfig(), 1);
  EXPECT_EQ(c.handshake().session(), s1);
  EXPECT_NO_THROW(c.reset(env.handle()));
  EXPECT_EQ(server->stats().sessions.load(), 5);
}

TEST(Protocol11, EndSessionClosesHandlesReleasesLimitsAndIsCached) {
  ServerOptions o = test_options();
  o.limits.max_sessions = 1;
  o.limits.max_total_environments = 8;
  auto server = start_server(o);
  RawPeer raw(server->endpoint());
  const auto hs = raw.call(handshake_request(7));
  ASSERT_TRUE(hs && hs->has_handshake());
  const std::uint64_t session = hs->handshake().session();
  std::uint64_t seq = 0;
  auto request = [&](v1::Request q) {
    q.set_request_id(100 + seq);
    q.set_session(session);
    q.set_sequence(++seq);
    return q;
  };
  v1::Request create;
  create.mutable_create()->set_num_envs(5);
  const auto c1 = raw.call(request(create));
  create.mutable_create()->set_num_envs(3);
  const auto c2 = raw.call(request(create));
  ASSERT_TRUE(c1 && c1->has_create() && c2 && c2->has_create());
  v1::Request end;
  end.mutable_end_session();
  end = request(end);
  const auto e1 = raw.call(end);
  ASSERT_TRUE(e1 && e1->has_end_session()) << (e1 ? e1->ShortDebugString() : "no reply");
  EXPECT_EQ(e1->end_session().handles_closed(), 2u);
  EXPECT_EQ(e1->end_session().environments_released(), 8u);
  EXPECT_EQ(server->stats().sessions.load(), 0);
  // A retry of the same bytes gets the same reply; anything else on the session is NOT_FOUND.
  RawPeer other(server->endpoint());
  other.send(end);
  EXPECT_EQ(other.receive(), e1->SerializeAsString());
  v1::Request get;
  get.mutable_get_state()->set_handle(c1->create().handle());
  const auto gone = raw.call(request(get));
  ASSERT_TRUE(gone.has_value());
  EXPECT_EQ(gone->error().code(), v1::STATUS_CODE_NOT_FOUND);
  EXPECT_NE(gone->error().message().find("ended"), std::string::npos) << gone->error().message();
  // The session slot and the sub-environments are free again, and the nonce opens a new one.
  client::Client c(client_options(*server));
  c.handshake();
  EXPECT_NE(c.session(), session);
  EXPECT_EQ(c.create(v1::EnvConfig(), 8).num_envs(), 8u);
  EXPECT_EQ(c.end_session().handles_closed(), 1u);
  const auto again = raw.call(handshake_request(7));
  ASSERT_TRUE(again && again->has_handshake());
  EXPECT_NE(again->handshake().session(), session);
}

TEST(Protocol11, ClientDestructorEndsItsSession) {
  ServerOptions o = test_options();
  o.limits.max_sessions = 1;
  auto server = start_server(o);
  for (int k = 0; k < 3; ++k) {
    client::Client c(client_options(*server));
    EXPECT_NO_THROW(c.handshake()) << "session " << k;
    c.create(v1::EnvConfig(), 1);
  }
  EXPECT_EQ(server->stats().sessions.load(), 0);
}

TEST(Protocol11, CacheAnswersOnlyAByteIdenticalRetry) {
  auto server = start_server();
  GoodClient c(*server, 1);
  RawPeer raw(server->endpoint());
  auto step = [&](std::uint64_t seq, double action) {
    v1::Request q;
    q.set_request_id(seq);
    q.set_session(c.c.session());
    q.set_sequence(seq);
    q.mutable_step()->set_handle(c.env.handle());
    q.mutable_step()->add_actions(action);
    return q;
  };
  auto checksums = [&](std::uint64_t seq) {
    v1::Request q;
    q.set_session(c.c.session());
    q.set_sequence(seq);
    q.mutable_get_state()->set_handle(c.env.handle());
    const auto r = raw.call(q);
    EXPECT_TRUE(r && r->has_get_state());
    return r ? r->get_state().SerializeAsString() : std::string();
  };
  const auto first = raw.call(step(500, 1.12842));
  ASSERT_TRUE(first && first->has_step());
  const auto sums = checksums(501);
  // A different request on a used sequence is ABORTED and not executed.
  const auto reused = raw.call(step(501, 1.1));
  ASSERT_TRUE(reused.has_value());
  EXPECT_EQ(reused->error().code(), v1::STATUS_CODE_ABORTED);
  EXPECT_NE(reused->error().message().find("sequence 501"), std::string::npos)
      << reused->error().message();
  const auto older = raw.call(step(500, 1.12842));  // older than the last used one
  ASSERT_TRUE(older.has_value());
  EXPECT_EQ(older->error().code(), v1::STATUS_CODE_ABORTED);
  EXPECT_EQ(checksums(502), sums);
}

TEST(Protocol11, SequenceRules) {
  auto server = start_server();
  GoodClient c(*server, 1);
  RawPeer raw(server->endpoint());
  v1::Request q;
  q.set_session(c.c.session());
  q.mutable_get_state()->set_handle(c.env.handle());
  // Sequence 0 is the handshake's: refused, and it uses nothing up.
  q.set_sequence(0);
  auto r = raw.call(q);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->error().code(), v1::STATUS_CODE_INVALID_ARGUMENT);
  EXPECT_NE(r->error().message().find("sequence 0"), std::string::npos) << r->error().message();
  // A refusal after the sequence is accepted (an unknown handle) uses it up and is cached.
  q.set_sequence(50);
  q.mutable_get_state()->set_handle(424242);
  const auto unknown = raw.call(q);
  ASSERT_TRUE(unknown.has_value());
  EXPECT_EQ(unknown->error().code(), v1::STATUS_CODE_NOT_FOUND);
  const long replays = server->stats().replays.load();
  EXPECT_EQ(raw.call(q)->SerializeAsString(), unknown->SerializeAsString());
  EXPECT_EQ(server->stats().replays.load(), replays + 1);
  q.mutable_get_state()->set_handle(c.env.handle());  // a different request on sequence 50
  EXPECT_EQ(raw.call(q)->error().code(), v1::STATUS_CODE_ABORTED);
  // A refusal before acceptance (an unknown session) does not use the sequence up.
  v1::Request lost = q;
  lost.set_session(12345);
  lost.set_sequence(51);
  EXPECT_EQ(raw.call(lost)->error().code(), v1::STATUS_CODE_NOT_FOUND);
  q.set_sequence(51);
  EXPECT_TRUE(raw.call(q)->has_get_state());
}

TEST(Protocol11, CreateEchoesTheConfigurationInForceAndTheSpecs) {
  auto server = start_server();
  client::Client c(client_options(*server));
  c.handshake();
  v1::EnvConfig asked;
  asked.set_dt(0.02);
  const auto env = c.create(asked, 2, v1::ACTION_MODE_TICK);
  const EnvConfig d;  // the C++ defaults
  const v1::EnvConfig& k = env.config();
  EXPECT_EQ(k.dt(), 0.02);
  EXPECT_TRUE(k.has_u_max() && k.has_dtheta_minus() && k.has_max_strides());
  EXPECT_TRUE(k.has_max_seconds() && k.has_max_rate());
  EXPECT_EQ(k.u_max(), d.u_max);
  EXPECT_EQ(k.max_strides(), d.max_strides);
  EXPECT_EQ(k.max_rate(), d.max_rate);
  EXPECT_EQ(k.dtheta_minus(), d.dtheta_minus);
  ASSERT_TRUE(k.simulation().has_rtol() && k.simulation().has_atol());
  EXPECT_EQ(k.simulation().rtol(), default_env_simulation_options().rtol);
  EXPECT_EQ(k.simulation().t_max(), d.sim.t_max);
  EXPECT_EQ(k.simulation().lift_off(), v1::LIFT_OFF_POLICY_FAIL);
  EXPECT_EQ(k.parameters().m_h(), d.params.m_H);
  EXPECT_EQ(k.parameters().t_set(), d.params.T_set);
  EXPECT_EQ(k.parameters().gait(), v1::GAIT_WHEEL);
  EXPECT_EQ(k.reward().torque(), d.reward.torque);
  EXPECT_TRUE(k.reward().has_failure());
  EXPECT_EQ(k.t_set_bounds().low(), d.T_set_bounds.low);
  EXPECT_EQ(k.start_noise().dtheta(), 0.0);
  EXPECT_TRUE(k.start_noise().has_dtheta());
  EXPECT_FALSE(k.randomization().has_phi());
  // The echo is a valid request: creating from it gives the same configuration.
  EXPECT_EQ(c.create(k, 1, v1::ACTION_MODE_TICK).config().SerializeAsString(),
            k.SerializeAsString());
  EXPECT_EQ(env.observation_spec().dtype(), v1::DTYPE_FLOAT64);
  ASSERT_EQ(env.observation_spec().shape_size(), 1);
  EXPECT_EQ(env.observation_spec().shape(0), 5u);
  EXPECT_EQ(env.observation_spec().name(), "observation");
  EXPECT_EQ(env.observation_spec().names(4), "time_since_impact");
  EXPECT_EQ(env.action_spec().shape(0), 1u);
  EXPECT_EQ(env.action_spec().upper(0), d.u_max);
  EXPECT_EQ(env.reward_spec().shape_size(), 0);  // a scalar
  EXPECT_EQ(env.reward_spec().dtype(), v1::DTYPE_FLOAT64);
  EXPECT_TRUE(std::isinf(env.reward_spec().lower(0)) && env.reward_spec().lower(0) < 0);
  EXPECT_TRUE(std::isinf(env.reward_spec().upper(0)) && env.reward_spec().upper(0) > 0);
  EXPECT_EQ(env.discount(), 1.0);
  ASSERT_NE(c.created(env.handle()), nullptr);
  EXPECT_EQ(c.created(env.handle())->config().dt(), 0.02);
}

TEST(Protocol11, AResetThatIsAlreadyOverIsReportedTerminated) {
  auto server = start_server();
  client::Client c(client_options(*server));
  c.handshake();
  const auto env = c.create(v1::EnvConfig(), 2);
  v1::ResetRequest q;
  q.set_handle(env.handle());
  for (double v : {-0.25, 0.25, 1.2, 0.5}) q.add_post_impact(v);
  for (double v : {-0.25, 0.25, 60.0, 0.5}) q.add_post_impact(v);  // |rate| > max_rate = 50
  const auto r = c.reset(q);
  ASSERT_EQ(r.terminated_size(), 2);
  ASSERT_EQ(r.truncated_size(), 2);
  EXPECT_FALSE(r.terminated(0));
  EXPECT_TRUE(r.terminated(1));
  EXPECT_FALSE(r.truncated(1));
  EXPECT_EQ(r.info().outcome(0), v1::OUTCOME_NONE);  // a reset never reports IMPACT
  EXPECT_EQ(r.info().outcome(1), v1::OUTCOME_NONE);
  EXPECT_EQ(r.info().flags(0), 8u);       // a reset's info
  EXPECT_EQ(r.info().flags(1), 8u | 4u);  // ... out of the declared bounds
  // The next step resets it (next-step autoreset), ignoring its action.
  const auto& s = c.step(env.handle(), std::vector<double>{1.12842, 1.12842});
  EXPECT_FALSE(s.autoreset(0));
  EXPECT_TRUE(s.autoreset(1));
  EXPECT_EQ(s.ticks(1), 0u);
  EXPECT_EQ(s.info().flags(1) & 8u, 8u);
}

TEST(Protocol11, SeedsFollowGymnasium) {
  auto server = start_server();
  client::Client c(client_options(*server));
  c.handshake();
  v1::EnvConfig config;
  config.mutable_start_noise()->set_dtheta_minus(0.05);
  config.mutable_randomization()->mutable_phi()->set_low(0.04);
  config.mutable_randomization()->mutable_phi()->set_high(0.06);
  const auto a = c.create(config, 3);
  const auto b = c.create(config, 3);
  // Unseeded: every sub-environment, and every handle, starts differently.
  const auto ua = c.reset(a.handle());
  const auto ub = c.reset(b.handle());
  EXPECT_NE(ua.observation(2), ua.observation(6));
  EXPECT_NE(ua.observation(6), ua.observation(10));
  EXPECT_NE(ua.observation(2), ub.observation(2));
  ASSERT_EQ(ua.info().episode_parameters_size(), 15);
  EXPECT_NE(ua.info().episode_parameters(0), ua.info().episode_parameters(5));
  for (int i = 0; i < 3; ++i) {
    const double phi = ua.info().episode_parameters(5 * i);
    EXPECT_GE(phi, 0.04);
    EXPECT_LE(phi, 0.06);
    EXPECT_EQ(ua.info().episode_parameters(5 * i + 1), Parameters().m_H);  // not randomized
  }
  // One seed is seed + i; seeded resets are reproducible bit for bit.
  const auto one = c.reset(a.handle(), {40});
  const auto each = c.reset(b.handle(), {40, 41, 42});
  EXPECT_EQ(one.SerializeAsString(), each.SerializeAsString());
  EXPECT_EQ(c.reset(a.handle(), {40}).SerializeAsString(), one.SerializeAsString());
  EnvConfig local;
  local.start_noise.dtheta_minus = 0.05;
  local.randomization.phi = Range{0.04, 0.06};
  Environment twin(local);
  const auto obs = twin.reset(std::uint64_t{41});
  for (int j = 0; j < 4; ++j) EXPECT_EQ(one.observation(4 + j), obs[j]);
  EXPECT_EQ(one.info().episode_parameters(5), twin.episode_parameters().phi);
}

TEST(Protocol11, MultiTickStepsEqualSingleTicksBitForBit) {
  auto server = start_server();
  client::Client c(client_options(*server));
  c.handshake();
  v1::EnvConfig config;
  config.set_max_strides(3);
  for (double action : {0.3, -0.2}) {
    const auto multi = c.create(config, 1, v1::ACTION_MODE_TICK, v1::AUTORESET_MODE_DISABLED);
    const auto single = c.create(config, 1, v1::ACTION_MODE_TICK, v1::AUTORESET_MODE_DISABLED);
    c.reset(multi.handle(), {5});
    c.reset(single.handle(), {5});
    const std::vector<double> actions = {action};
    int strides_seen = 0, requests = 0;
    bool over = false;
    while (!over && requests < 200) {
      const v1::StepResponse m = c.step(multi.handle(), actions, 25);
      ++requests;
      ASSERT_EQ(m.ticks_size(), 1);
      ASSERT_GE(m.ticks(0), 1u);
      ASSERT_LE(m.ticks(0), 25u);
      // The same ticks one by one; the sums in the same order.
      double reward = 0, work = 0;
      v1::StepResponse s;
      for (std::uint32_t k = 1; k <= m.ticks(0); ++k) {
        s = c.step(single.handle(), actions);
        reward = k == 1 ? s.reward(0) : reward + s.reward(0);
        work = k == 1 ? s.info().hip_work(0) : work + s.info().hip_work(0);
        if (k < m.ticks(0)) {
          ASSERT_EQ(s.info().flags(0) & 1u, 0u) << "a stride ended before the multi-tick end";
        }
      }
      for (int j = 0; j < 5; ++j) EXPECT_EQ(m.observation(j), s.observation(j));
      EXPECT_EQ(m.reward(0), reward);
      EXPECT_EQ(m.info().hip_work(0), work);
      EXPECT_EQ(m.terminated(0), s.terminated(0));
      EXPECT_EQ(m.truncated(0), s.truncated(0));
      EXPECT_EQ(m.info().outcome(0), s.info().outcome(0));
      EXPECT_EQ(m.info().flags(0), s.info().flags(0));
      EXPECT_EQ(m.info().strides(0), s.info().strides(0));
      EXPECT_EQ(m.info().time(0), s.info().time(0));
      EXPECT_EQ(m.info().distance(0), s.info().distance(0));
      EXPECT_EQ(m.info().u(0), s.info().u(0));
      EXPECT_EQ(m.info().fx(0), s.info().fx(0));
      EXPECT_EQ(m.info().fz(0), s.info().fz(0));
      EXPECT_EQ(m.info().stride_end_time(0), s.info().stride_end_time(0));
      EXPECT_EQ(m.info().episode_return(0), s.info().episode_return(0));
      EXPECT_EQ(m.info().episode_length(0), s.info().episode_length(0));
      for (int j = 0; j < 4; ++j) EXPECT_EQ(m.info().post_impact(j), s.info().post_impact(j));
      // The environments' whole states are equal: the same blob, the same checksum.
      ASSERT_EQ(c.get_state(multi.handle()).SerializeAsString(),
                c.get_state(single.handle()).SerializeAsString());
      if (m.info().flags(0) & 1u) ++strides_seen;
      over = m.terminated(0) || m.truncated(0);
    }
    EXPECT_TRUE(over);
    EXPECT_GE(strides_seen, 1) << "action " << action;
    EXPECT_LT(requests, 40) << "action " << action;  // ~110 ticks a stride, at most 25 a request
  }
  // Stride mode takes one stride per step.
  const auto stride = c.create(v1::EnvConfig(), 1);
  c.reset(stride.handle());
  try {
    c.step(stride.handle(), std::vector<double>{1.12842}, 2);
    ADD_FAILURE() << "stride mode took ticks = 2";
  } catch (const client::StatusError& e) {
    EXPECT_EQ(e.code(), v1::STATUS_CODE_INVALID_ARGUMENT);
    EXPECT_NE(std::string(e.what()).find("ticks = 2"), std::string::npos) << e.what();
  }
}

TEST(Protocol11, TickModePostImpactStateEqualsStrideModes) {
  auto server = start_server();
  client::Client c(client_options(*server));
  c.handshake();
  const auto stride = c.create(v1::EnvConfig(), 1, v1::ACTION_MODE_STRIDE);
  const auto tick = c.create(v1::EnvConfig(), 1, v1::ACTION_MODE_TICK);
  c.reset(stride.handle(), {3});
  c.reset(tick.handle(), {3});
  const double T_set = Parameters().T_set;  // the tick mode's baseline T_set
  const double rtol = stride.config().simulation().rtol();
  const double atol = stride.config().simulation().atol();
  for (int k = 0; k < 3; ++k) {
    const v1::StepResponse s = c.step(stride.handle(), std::vector<double>{T_set});
    const v1::StepResponse t = c.step(tick.handle(), std::vector<double>{0.0}, 100000);
    ASSERT_EQ(t.info().flags(0) & 1u, 1u) << "the tick step ended without a stride end";
    ASSERT_EQ(t.info().outcome(0), v1::OUTCOME_IMPACT);
    for (int j = 0; j < 4; ++j) {
      const double x = s.observation(j);
      EXPECT_EQ(s.info().post_impact(j), x);
      // The two modes integrate on different step sequences; each is within the tolerance in
      // force of the true flow, amplified by the gait's multiplier (x3.8 a stride).
      EXPECT_NEAR(t.info().post_impact(j), x, 10 * std::pow(3.8, k) * (rtol * std::abs(x) + atol))
          << "stride " << k << " element " << j;
    }
    EXPECT_NEAR(t.info().stride_time(0), s.info().stride_time(0), 1e-5);
    // The impact lies inside the last tick; its episode time is the stride's end.
    EXPECT_LE(t.info().stride_end_time(0), t.info().time(0));
    EXPECT_GT(t.info().stride_end_time(0), t.info().time(0) - tick.config().dt());
    EXPECT_NEAR(t.info().stride_end_time(0), s.info().time(0), 1e-5);
  }
}

TEST(Protocol11, EpisodeStatisticsOnTheStepThatEndsAnEpisode) {
  auto server = start_server();
  client::Client c(client_options(*server));
  c.handshake();
  v1::EnvConfig config;
  config.set_max_strides(4);
  const auto env = c.create(config, 1, v1::ACTION_MODE_STRIDE, v1::AUTORESET_MODE_NEXT_STEP,
                            v1::INFO_DETAIL_EVENTS);
  c.reset(env.handle(), {1});
  double sum = 0;
  for (int k = 1; k <= 4; ++k) {
    const auto& r = c.step(env.handle(), std::vector<double>{1.12842});
    sum += r.reward(0);
    ASSERT_EQ(r.info().episode_return_size(), 1);  // in events-only detail too
    if (k < 4) {
      EXPECT_FALSE(r.truncated(0));
      EXPECT_EQ(r.info().episode_length(0), 0u);
      EXPECT_EQ(r.info().episode_return(0), 0.0);
    } else {
      ASSERT_TRUE(r.truncated(0));
      EXPECT_EQ(r.info().episode_length(0), 4u);
      EXPECT_DOUBLE_EQ(r.info().episode_return(0), sum);
      EXPECT_GT(r.info().episode_time(0), 4.0);  // four strides of ~1.13 s
      EXPECT_LT(r.info().episode_time(0), 5.0);
    }
  }
}

}  // namespace
}  // namespace wheelgait::server
