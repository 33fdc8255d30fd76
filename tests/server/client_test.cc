// Tests of clients/cpp/src/client.cc: timeouts, Lazy-Pirate retries and Status errors.
#include "wheelgait/client/client.h"

#include <gtest/gtest.h>

#include <thread>

#include "server_test_util.h"

namespace wheelgait::server {
namespace {

using namespace std::chrono_literals;

using testing::free_endpoint;

TEST(Client, TimesOutWithoutServer) {
  client::ClientOptions o;
  o.endpoint = free_endpoint();
  o.timeout = 100ms;
  o.retries = 2;
  client::Client c(o);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_THROW(c.handshake(), client::TimeoutError);
  const auto elapsed = std::chrono::steady_clock::now() - t0;
  EXPECT_GE(elapsed, 280ms);
  EXPECT_LT(elapsed, 2s);
  EXPECT_EQ(c.retries_done(), 2);
}

TEST(Client, LazyPirateReachesALateServer) {
  ServerOptions o = testing::test_options();
  o.bind = free_endpoint();
  client::ClientOptions co;
  co.endpoint = o.bind;
  co.timeout = 150ms;
  co.retries = 20;
  std::unique_ptr<Server> server;
  std::thread starter([&] {
    std::this_thread::sleep_for(400ms);
    server = testing::start_server(o);
  });
  client::Client c(co);
  const auto& h = c.handshake();
  starter.join();
  EXPECT_NE(h.session(), 0u);
  EXPECT_GE(c.retries_done(), 1);
  const auto env = c.create(v1::EnvConfig(), 1);
  EXPECT_NO_THROW(c.reset(env.handle()));
}

TEST(Client, StatusBecomesStatusError) {
  auto server = testing::start_server();
  client::Client c(testing::client_options(*server));
  c.handshake();
  try {
    c.create(v1::EnvConfig(), 0);
    FAIL();
  } catch (const client::StatusError& e) {
    EXPECT_EQ(e.code(), v1::STATUS_CODE_INVALID_ARGUMENT);
    EXPECT_NE(std::string(e.what()).find("num_envs"), std::string::npos);
  }
  EXPECT_THROW(c.step(12345, std::vector<double>{1.0}), client::StatusError);
}

TEST(Client, HalfConfiguredCurveIsRejected) {
  client::ClientOptions o;
  o.server_public_key = "x";
  EXPECT_THROW(client::Client c(o), std::invalid_argument);
}

TEST(Client, HandshakeNonceAndEndSession) {
  auto server = testing::start_server();
  client::Client c(testing::client_options(*server));
  EXPECT_NE(c.nonce(), 0u);
  client::Client d(testing::client_options(*server));
  EXPECT_NE(c.nonce(), d.nonce());
  const auto session = c.handshake().session();
  EXPECT_EQ(c.handshake().protocol_minor(), 1u);
  EXPECT_EQ(c.session(), session);  // the same nonce: the same session
  const auto env = c.create(v1::EnvConfig(), 2);
  ASSERT_NE(c.created(env.handle()), nullptr);
  EXPECT_EQ(c.created(env.handle())->num_envs(), 2u);
  const auto ended = c.end_session();
  EXPECT_EQ(ended.handles_closed(), 1u);
  EXPECT_EQ(ended.environments_released(), 2u);
  EXPECT_EQ(c.session(), 0u);
  EXPECT_EQ(c.created(env.handle()), nullptr);
  EXPECT_EQ(server->stats().sessions.load(), 0);
  EXPECT_NE(c.handshake().session(), session);                   // a new session after the end
  EXPECT_THROW(c.get_state(env.handle()), client::StatusError);  // the handle went with it
}

TEST(Client, DestructorDoesNotHangWithoutServer) {
  auto server = testing::start_server();
  auto co = testing::client_options(*server);
  co.end_session_timeout = 200ms;
  auto c = std::make_unique<client::Client>(co);
  c->handshake();
  server->stop();
  const auto t0 = std::chrono::steady_clock::now();
  c.reset();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
}

}  // namespace
}  // namespace wheelgait::server
