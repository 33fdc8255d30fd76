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

}  // namespace
}  // namespace wheelgait::server
