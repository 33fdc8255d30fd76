// Tests of server/main.cc: the wheelgait-server binary's command line, key generation and its
// clean shutdown on SIGINT and SIGTERM.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <thread>

#include "server_test_util.h"

namespace wheelgait::server {
namespace {

using namespace std::chrono_literals;
const std::string kServer = std::string(WHEELGAIT_BINARY_DIR) + "/bin/wheelgait-server";

pid_t spawn(const std::vector<std::string>& args) {
  const pid_t pid = fork();
  if (pid == 0) {
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(kServer.c_str()));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    freopen("/dev/null", "w", stdout);
    freopen("/dev/null", "w", stderr);
    execv(kServer.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

/// The exit status of `pid`, or -1 if it is still running after `timeout`.
int wait_for(pid_t pid, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  int status = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
    std::this_thread::sleep_for(5ms);
  }
  return -1;
}

int run(const std::vector<std::string>& args) {
  const pid_t pid = spawn(args);
  const int code = wait_for(pid, 10s);
  if (code < 0) kill(pid, SIGKILL), waitpid(pid, nullptr, 0);
  return code;
}

using testing::free_endpoint;

TEST(ServerMain, HelpAndBadOptions) {
  ASSERT_TRUE(std::filesystem::exists(kServer)) << kServer << ": build wheelgait-server first";
  EXPECT_EQ(run({"--help"}), 0);
  EXPECT_EQ(run({"--frobnicate"}), 2);
  EXPECT_EQ(run({"--threads", "0"}), 2);
  EXPECT_EQ(run({"--bind", "tcp://0.0.0.0:0"}), 2);  // not loopback, no CURVE
}

TEST(ServerMain, GeneratesKeys) {
  const auto prefix =
      std::filesystem::temp_directory_path() / ("wg_keys_" + std::to_string(getpid()));
  ASSERT_EQ(run({"--gen-keys", prefix.string()}), 0);
  std::ifstream pub(prefix.string() + ".pub"), sec(prefix.string() + ".key");
  EXPECT_TRUE(pub.good());
  EXPECT_TRUE(sec.good());
  std::filesystem::remove(prefix.string() + ".pub");
  std::filesystem::remove(prefix.string() + ".key");
}

// Issue 16: on a slow host (here: stalled for 1.2 s right after the signal), main's forced exit
// after 900 ms came before the router's drain and 0 of 8 requests in flight were answered.
TEST(ServerMain, AnswersEveryRequestInFlightAtShutdownOnASlowHost) {
  const std::string endpoint = free_endpoint();
  const pid_t pid = spawn({"--bind", endpoint, "--threads", "2"});
  std::vector<std::unique_ptr<testing::RawPeer>> peers;
  for (int i = 0; i < 8; ++i) {
    peers.push_back(std::make_unique<testing::RawPeer>(endpoint));
    v1::Request h;
    h.mutable_handshake()->set_protocol_version(1);
    h.mutable_handshake()->set_protocol_minor(1);
    std::optional<v1::Response> r;
    for (int attempt = 0; attempt < 50 && !r; ++attempt) r = peers.back()->call(h);
    ASSERT_TRUE(r && r->has_handshake());
    v1::Request q;
    q.set_session(r->session());
    q.set_sequence(1);
    q.set_request_id(100 + i);
    // A sweep of strides at the integration step cap (~50 ms each): minutes of work.
    v1::SweepRequest* m = q.mutable_sweep();
    m->mutable_simulation()->set_h_max(1e-6);
    m->mutable_simulation()->set_t_max(1000);
    m->mutable_simulation()->set_lift_off(v1::LIFT_OFF_POLICY_IGNORE);
    m->mutable_simulation()->set_path(v1::INTEGRATION_PATH_FULL);
    m->mutable_dtheta1_first()->set_min(1.0), m->mutable_dtheta1_first()->set_max(1.5);
    m->mutable_dtheta1_first()->set_n(100);
    m->mutable_t_set()->set_min(0.9), m->mutable_t_set()->set_max(1.3),
        m->mutable_t_set()->set_n(100);
    peers.back()->send(q);
  }
  std::this_thread::sleep_for(300ms);
  kill(pid, SIGTERM);
  std::this_thread::sleep_for(20ms);
  kill(pid, SIGSTOP);  // the host stalls
  std::this_thread::sleep_for(1200ms);
  kill(pid, SIGCONT);
  int answered = 0;
  for (int i = 0; i < 8; ++i) {
    const auto body = peers[static_cast<std::size_t>(i)]->receive(15s);
    v1::Response r;
    if (body && r.ParseFromString(*body) && r.request_id() == static_cast<std::uint64_t>(100 + i) &&
        r.error().code() == v1::STATUS_CODE_UNAVAILABLE)
      ++answered;
  }
  EXPECT_EQ(answered, 8);
  const int code = wait_for(pid, 20s);
  if (code < 0) kill(pid, SIGKILL), waitpid(pid, nullptr, 0);
  EXPECT_EQ(code, 0);
}

class ServerMainSignal : public ::testing::TestWithParam<int> {};

TEST_P(ServerMainSignal, ShutsDownWithinASecond) {
  const std::string endpoint = free_endpoint();
  const pid_t pid = spawn({"--bind", endpoint});
  client::ClientOptions o;
  o.endpoint = endpoint;
  o.timeout = 200ms;
  o.retries = 25;
  {
    client::Client c(o);
    ASSERT_NO_THROW(c.handshake());  // it is serving
    const auto env = c.create(v1::EnvConfig(), 4);
    c.reset(env.handle());
  }
  const auto t0 = std::chrono::steady_clock::now();
  kill(pid, GetParam());
  const int code = wait_for(pid, 3s);
  const auto elapsed = std::chrono::steady_clock::now() - t0;
  if (code < 0) kill(pid, SIGKILL), waitpid(pid, nullptr, 0);
  EXPECT_EQ(code, 0);
  EXPECT_LT(elapsed, 1s);
}

INSTANTIATE_TEST_SUITE_P(Signals, ServerMainSignal, ::testing::Values(SIGINT, SIGTERM));

}  // namespace
}  // namespace wheelgait::server
