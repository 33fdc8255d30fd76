// Lifecycle tests of server.cc: limits, idle expiry, extra endpoints and stopping.
#include <gtest/gtest.h>
#include <unistd.h>

#include <thread>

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

TEST(ServerLifecycle, StopsWithinASecondEvenDuringASweep) {
  auto server = start_server();
  client::Client c(client_options(*server));
  c.handshake();
  // A sweep of 20000 strides keeps a worker busy for seconds: stop() cancels it.
  std::thread sweeper([&] {
    client::Client s(client_options(*server, 3000ms, 0));
    s.handshake();
    v1::SweepRequest sw;
    sw.mutable_dtheta1_first()->set_min(1.0);
    sw.mutable_dtheta1_first()->set_max(1.3);
    sw.mutable_dtheta1_first()->set_n(200);
    sw.mutable_t_set()->set_min(1.0);
    sw.mutable_t_set()->set_max(1.2);
    sw.mutable_t_set()->set_n(100);
    try {
      s.sweep(sw);
      ADD_FAILURE() << "the sweep was not cancelled";
    } catch (const client::StatusError& e) {
      EXPECT_EQ(e.code(), v1::STATUS_CODE_UNAVAILABLE);
    } catch (const client::TimeoutError&) {  // the router closed before the reply
    }
  });
  std::this_thread::sleep_for(300ms);
  const auto t0 = std::chrono::steady_clock::now();
  server->stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
  EXPECT_FALSE(server->running());
  sweeper.join();
}

}  // namespace
}  // namespace wheelgait::server
