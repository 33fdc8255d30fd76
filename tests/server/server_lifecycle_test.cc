// Lifecycle tests of server.cc: limits, idle expiry, extra endpoints and stopping.
#include <gtest/gtest.h>
#include <unistd.h>

#include <thread>
#include <tuple>

#include "server_test_util.h"

namespace wheelgait::server {
namespace {

using namespace std::chrono_literals;
using testing::client_options;
using testing::start_server;
using testing::test_options;

TEST(ServerLifecycle, ServesEveryBoundEndpoint) {
  ServerOptions o = test_options();
  const std::string ipc = "ipc:///tmp/wheelgait-test-" + std::to_string(::getpid()) + ".sock";
  o.extra_binds.push_back(ipc);
  auto server = start_server(o);
  ASSERT_EQ(server->endpoints().size(), 2u);
  EXPECT_EQ(server->endpoints()[1], ipc);
  for (const auto& e : server->endpoints()) {
    client::ClientOptions co = client_options(*server);
    co.endpoint = e;
    client::Client c(co);
    c.handshake();
    const auto env = c.create(v1::EnvConfig(), 2);
    c.reset(env.handle(), {1, 2});
    EXPECT_EQ(c.step(env.handle(), std::vector<double>{1.12842, 1.12842}).reward_size(), 2) << e;
  }
  const std::string path = ipc.substr(6);
  EXPECT_EQ(::access(path.c_str(), F_OK), 0);
  server->stop();
  EXPECT_NE(::access(path.c_str(), F_OK), 0) << path << " is left after stop()";
}

TEST(ServerLifecycle, LimitsAreEnforced) {
  ServerOptions o = test_options();
  o.limits.max_sessions = 2;
  o.limits.max_environments_per_session = 1;
  auto server = start_server(o);
  client::Client a(client_options(*server)), b(client_options(*server)), c(client_options(*server));
  a.handshake();
  b.handshake();
  try {
    c.handshake();
    ADD_FAILURE() << "a third session was opened";
  } catch (const client::StatusError& e) {
    EXPECT_EQ(e.code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  }
  a.create(v1::EnvConfig(), 1);
  try {
    a.create(v1::EnvConfig(), 1);
    ADD_FAILURE() << "a second handle was created";
  } catch (const client::StatusError& e) {
    EXPECT_EQ(e.code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
  }
}

TEST(ServerLifecycle, TotalSubEnvironmentsAreCappedAndReleased) {
  ServerOptions o = test_options();
  o.limits.max_total_environments = 10;
  auto server = start_server(o);
  client::Client a(client_options(*server)), b(client_options(*server));
  EXPECT_EQ(a.handshake().limits().max_total_environments(), 10u);
  b.handshake();
  const auto first = a.create(v1::EnvConfig(), 6);
  try {
    b.create(v1::EnvConfig(), 5);  // 6 + 5 > 10, whoever asks
    ADD_FAILURE() << "the server went past its sub-environment limit";
  } catch (const client::StatusError& e) {
    EXPECT_EQ(e.code(), v1::STATUS_CODE_RESOURCE_EXHAUSTED);
    EXPECT_NE(std::string(e.what()).find("limit of 10"), std::string::npos) << e.what();
  }
  b.create(v1::EnvConfig(), 4);  // exactly at the limit
  try {
    b.create(v1::EnvConfig(), 0);  // a failed create gives its reservation back
  } catch (const client::StatusError&) {
  }
  a.close(first.handle());  // closing releases the six
  EXPECT_EQ(b.create(v1::EnvConfig(), 6).num_envs(), 6u);
}

TEST(ServerLifecycle, IdleSessionsExpire) {
  ServerOptions o = test_options();
  o.limits.idle_timeout_ms = 300;
  auto server = start_server(o);
  client::Client c(client_options(*server));
  c.handshake();
  const auto env = c.create(v1::EnvConfig(), 1);
  std::this_thread::sleep_for(1200ms);
  EXPECT_EQ(server->stats().sessions.load(), 0);
  try {
    c.reset(env.handle());
    ADD_FAILURE() << "the expired session was served";
  } catch (const client::StatusError& e) {
    EXPECT_EQ(e.code(), v1::STATUS_CODE_NOT_FOUND);
  }
}

// A sweep of 200 x 100 = 20000 strides: it keeps a worker busy for seconds, until stop().
v1::SweepRequest long_sweep() {
  v1::SweepRequest sw;
  sw.mutable_dtheta1_first()->set_min(1.0), sw.mutable_dtheta1_first()->set_max(1.3);
  sw.mutable_dtheta1_first()->set_n(200);
  sw.mutable_t_set()->set_min(1.0), sw.mutable_t_set()->set_max(1.2);
  sw.mutable_t_set()->set_n(100);
  return sw;
}

// Waits until the server's workers have begun `n` requests in all (ServerStats::started, counted
// after the worker's shutdown check: a stop() after this finds them running). A condition, not a
// time: the bound only ends a broken run.
bool await_started(const Server& server, long n) {
  const auto give_up = std::chrono::steady_clock::now() + 30s;
  while (server.stats().started.load(std::memory_order_acquire) < n) {
    if (std::chrono::steady_clock::now() > give_up) return false;
    std::this_thread::sleep_for(1ms);
  }
  return true;
}

// A request the router answers itself (session 0 was never issued: NOT_FOUND). One connection's
// messages are taken in order, so its reply on `peer` means the router has taken everything
// `peer` sent before it.
void await_marker(testing::RawPeer& peer, std::uint64_t id) {
  v1::Request m;
  m.set_request_id(id);
  m.set_sequence(1);
  m.mutable_get_state()->set_handle(1);
  peer.send(m);
  const auto body = peer.receive(30000ms);
  ASSERT_TRUE(body.has_value()) << "no reply to marker " << id;
  v1::Response r;
  ASSERT_TRUE(r.ParseFromString(*body));
  ASSERT_EQ(r.request_id(), id) << r.ShortDebugString();
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_NOT_FOUND) << r.ShortDebugString();
}

TEST(ServerLifecycle, StopsWithinASecondEvenDuringASweep) {
  auto server = start_server();
  client::Client c(client_options(*server));
  c.handshake();
  ASSERT_EQ(server->stats().started.load(), 0);  // handshakes are the router's
  std::string cancelled;
  std::thread sweeper([&] {
    client::Client s(client_options(*server, 30000ms, 0));
    s.handshake();
    try {
      s.sweep(long_sweep());
      ADD_FAILURE() << "the sweep was not cancelled";
    } catch (const client::StatusError& e) {
      EXPECT_EQ(e.code(), v1::STATUS_CODE_UNAVAILABLE);
      cancelled = e.what();
    } catch (const client::TimeoutError& e) {
      ADD_FAILURE() << "no reply to the cancelled sweep: " << e.what();
    }
  });
  // The sweep is running on a worker (not queued: that would be answered without running).
  ASSERT_TRUE(await_started(*server, 1)) << "the sweep never began";
  const auto t0 = std::chrono::steady_clock::now();
  server->stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
  EXPECT_FALSE(server->running());
  sweeper.join();
  EXPECT_NE(cancelled.find("changed nothing"), std::string::npos) << cancelled;  // stopped mid-run
}

TEST(ServerLifecycle, InFlightRequestsAreAnsweredUnavailableAtShutdown) {
  // Finding 7: in-flight requests got no reply at shutdown (and their Job leaked). One worker:
  // a running sweep, and a second session's sweep that shares the worker with it (issue 16: it
  // may have begun by the time the server stops); both are answered.
  ServerOptions o = test_options(1);
  auto server = start_server(o);
  testing::RawPeer peer(server->endpoint()), peer2(server->endpoint());
  v1::Request h;
  h.mutable_handshake()->set_protocol_version(1);
  h.mutable_handshake()->set_protocol_minor(1);
  const auto session = peer.call(h)->session();
  const auto session2 = peer2.call(h)->session();
  ASSERT_NE(session, session2);
  v1::Request sweep;
  sweep.set_session(session);
  sweep.set_sequence(1);
  sweep.set_request_id(42);
  *sweep.mutable_sweep() = long_sweep();
  peer.send(sweep);
  await_marker(peer, 5001);                // the router has taken the sweep
  ASSERT_TRUE(await_started(*server, 1));  // and the worker runs it
  sweep.set_session(session2);
  sweep.set_request_id(43);
  peer2.send(sweep);
  await_marker(peer2, 5002);  // the second sweep is on the pool
  EXPECT_LE(server->stats().started.load(), 2);
  server->stop();
  for (auto [p, id] : {std::tuple{&peer, 42u}, std::tuple{&peer2, 43u}}) {
    const auto body = p->receive(3000ms);
    ASSERT_TRUE(body.has_value()) << "no reply at shutdown to " << id;
    v1::Response r;
    ASSERT_TRUE(r.ParseFromString(*body));
    EXPECT_EQ(r.request_id(), id);
    EXPECT_EQ(r.error().code(), v1::STATUS_CODE_UNAVAILABLE) << r.ShortDebugString();
    const std::string& m = r.error().message();
    // Stopped mid-run, or (the second) before its first slice.
    EXPECT_TRUE(m.find("changed nothing") != std::string::npos ||
                (id == 43u && m.find("not started") != std::string::npos))
        << r.ShortDebugString();
  }
}

}  // namespace
}  // namespace wheelgait::server
