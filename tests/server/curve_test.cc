// Tests of curve.cc: key files, allow-lists, and the ZAP-enforced CURVE server end to end.
#include "curve.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "server_test_util.h"

namespace wheelgait::server {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

class CurveTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("wheelgait_curve_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    server_keys_ = generate_keypair();
    allowed_ = generate_keypair();
    unknown_ = generate_keypair();
    write_keypair((dir_ / "server").string(), server_keys_);
    std::ofstream(dir_ / "allow.txt") << "# allowed clients\n" << allowed_.public_key << "\n";
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::unique_ptr<Server> start() {
    ServerOptions o = testing::test_options();
    o.curve_secret_key_file = (dir_ / "server.key").string();
    o.curve_allow_file = (dir_ / "allow.txt").string();
    return testing::start_server(o);
  }
  client::ClientOptions options(const Server& s, const KeyPair& client,
                                const std::string& server_key) {
    client::ClientOptions o = testing::client_options(s, 700ms, 0);
    o.server_public_key = server_key;
    o.client_public_key = client.public_key;
    o.client_secret_key = client.secret_key;
    return o;
  }

  fs::path dir_;
  KeyPair server_keys_, allowed_, unknown_;
};

TEST_F(CurveTest, KeyFilesRoundTrip) {
  EXPECT_EQ(read_key_file((dir_ / "server.key").string()), server_keys_.secret_key);
  EXPECT_EQ(read_key_file((dir_ / "server.pub").string()), server_keys_.public_key);
  EXPECT_EQ(public_key_of(server_keys_.secret_key), server_keys_.public_key);
  EXPECT_EQ(fs::status(dir_ / "server.key").permissions() & fs::perms::others_read,
            fs::perms::none);
  const auto allow = read_allow_list((dir_ / "allow.txt").string());
  EXPECT_EQ(allow.size(), 1u);
  EXPECT_EQ(allow.count(allowed_.public_key), 1u);
}

TEST_F(CurveTest, MalformedKeyFilesAreRejected) {
  std::ofstream(dir_ / "bad.txt") << "not-a-key\n";
  EXPECT_THROW(read_key_file((dir_ / "bad.txt").string()), std::invalid_argument);
  EXPECT_THROW(read_allow_list((dir_ / "bad.txt").string()), std::invalid_argument);
  EXPECT_THROW(read_key_file((dir_ / "missing").string()), std::invalid_argument);
  std::ofstream(dir_ / "empty.txt") << "# nothing\n";
  EXPECT_THROW(read_key_file((dir_ / "empty.txt").string()), std::invalid_argument);
  EXPECT_THROW(public_key_of("short"), std::invalid_argument);
}

TEST_F(CurveTest, NonLoopbackRequiresCurveOrInsecure) {
  ServerOptions o;
  o.bind = "tcp://0.0.0.0:5555";
  EXPECT_THROW(o.validate(), std::invalid_argument);
  o.insecure = true;
  EXPECT_NO_THROW(o.validate());
  o.insecure = false;
  o.curve_secret_key_file = (dir_ / "server.key").string();
  o.curve_allow_file = (dir_ / "allow.txt").string();
  EXPECT_NO_THROW(o.validate());
}

TEST_F(CurveTest, AllowedKeyIsServed) {
  auto server = start();
  EXPECT_EQ(server->public_key(), server_keys_.public_key);
  client::Client c(options(*server, allowed_, server_keys_.public_key));
  const auto& h = c.handshake();
  EXPECT_NE(h.session(), 0u);
  const auto env = c.create(v1::EnvConfig(), 2);
  c.reset(env.handle(), {1, 2});
  EXPECT_EQ(c.step(env.handle(), std::vector<double>{1.12842, 1.12842}).reward_size(), 2);
}

TEST_F(CurveTest, UnknownKeyIsRefused) {
  auto server = start();
  client::Client c(options(*server, unknown_, server_keys_.public_key));
  EXPECT_THROW(c.handshake(), client::TimeoutError);
}

TEST_F(CurveTest, WrongServerKeyIsRefused) {
  auto server = start();
  client::Client c(options(*server, allowed_, unknown_.public_key));
  EXPECT_THROW(c.handshake(), client::TimeoutError);
}

TEST_F(CurveTest, PlainClientIsRefused) {
  auto server = start();
  client::Client c(testing::client_options(*server, 700ms, 0));
  EXPECT_THROW(c.handshake(), client::TimeoutError);
  // A served client is unaffected by the refused ones.
  client::Client good(options(*server, allowed_, server_keys_.public_key));
  EXPECT_NO_THROW(good.handshake());
}

TEST_F(CurveTest, SessionIsBoundToItsKey) {
  // Two allowed keys: the second cannot use the first's session (checked per request).
  const KeyPair second = generate_keypair();
  std::ofstream(dir_ / "allow.txt", std::ios::app) << second.public_key << "\n";
  auto server = start();
  client::Client a(options(*server, allowed_, server_keys_.public_key));
  a.handshake();
  zmq::context_t ctx(1);
  zmq::socket_t s(ctx, zmq::socket_type::dealer);
  s.set(zmq::sockopt::linger, 0);
  s.set(zmq::sockopt::curve_serverkey, server_keys_.public_key);
  s.set(zmq::sockopt::curve_publickey, second.public_key);
  s.set(zmq::sockopt::curve_secretkey, second.secret_key);
  s.connect(server->endpoint());
  v1::Request q;
  q.set_session(a.session());
  q.set_sequence(5);
  q.mutable_create()->set_num_envs(1);
  s.send(zmq::message_t(), zmq::send_flags::sndmore);
  s.send(zmq::buffer(q.SerializeAsString()), zmq::send_flags::none);
  zmq::pollitem_t item{s.handle(), 0, ZMQ_POLLIN, 0};
  ASSERT_EQ(zmq::poll(&item, 1, 3000ms), 1);
  zmq::message_t m;
  ASSERT_TRUE(s.recv(m));  // delimiter
  ASSERT_TRUE(s.recv(m));
  v1::Response r;
  ASSERT_TRUE(r.ParseFromArray(m.data(), static_cast<int>(m.size())));
  ASSERT_TRUE(r.has_error());
  EXPECT_EQ(r.error().code(), v1::STATUS_CODE_PERMISSION_DENIED);
}

}  // namespace
}  // namespace wheelgait::server
