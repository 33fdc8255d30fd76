// Tests of options.cc: command-line parsing, validation and the loopback check.
#include "options.h"

#include <gtest/gtest.h>

namespace wheelgait::server {
namespace {

TEST(Options, Defaults) {
  const CommandLine cl = parse_command_line({});
  EXPECT_EQ(cl.action, CommandLine::Action::kServe);
  EXPECT_EQ(cl.options.bind, "tcp://127.0.0.1:5555");
  EXPECT_EQ(cl.options.threads, 2);
  EXPECT_FALSE(cl.options.curve());
}

TEST(Options, ParsesEveryOption) {
  const CommandLine cl = parse_command_line(
      {"--bind", "tcp://127.0.0.1:6000", "--threads", "4", "--max-sessions", "5",
       "--max-envs-per-session", "3", "--max-batch", "100", "--max-message-bytes", "2048",
       "--idle-timeout", "7", "--max-sweep-points", "9", "--log-level", "debug"});
  EXPECT_EQ(cl.options.bind, "tcp://127.0.0.1:6000");
  EXPECT_EQ(cl.options.threads, 4);
  EXPECT_EQ(cl.options.limits.max_sessions, 5u);
  EXPECT_EQ(cl.options.limits.max_environments_per_session, 3u);
  EXPECT_EQ(cl.options.limits.max_batch_size, 100u);
  EXPECT_EQ(cl.options.limits.max_message_bytes, 2048u);
  EXPECT_EQ(cl.options.limits.idle_timeout_ms, 7000u);
  EXPECT_EQ(cl.options.limits.max_sweep_points, 9u);
  EXPECT_EQ(parse_command_line({"--help"}).action, CommandLine::Action::kHelp);
  const CommandLine keys = parse_command_line({"--gen-keys", "/tmp/k"});
  EXPECT_EQ(keys.action, CommandLine::Action::kGenKeys);
  EXPECT_EQ(keys.gen_keys_prefix, "/tmp/k");
}

TEST(Options, ParsesTheMemoryBudgets) {
  const CommandLine cl =
      parse_command_line({"--max-sessions-per-peer", "3", "--max-reply-cache-bytes", "40000000",
                          "--max-queued-request-bytes", "50000000", "--max-receive-bytes",
                          "20000000", "--max-queued-reply-bytes", "30000000"});
  const Limits& l = cl.options.limits;
  EXPECT_EQ(l.max_sessions_per_peer, 3u);
  EXPECT_EQ(l.reply_cache_bytes(), 40000000u);
  EXPECT_EQ(l.queued_request_bytes(), 50000000u);
  EXPECT_EQ(l.receive_bytes_per_connection(), 20000000u);
  EXPECT_EQ(l.queued_reply_bytes_per_peer(), 30000000u);
  // Defaults: derived from max_message_bytes, and never below one message.
  const Limits d;
  EXPECT_EQ(d.max_sessions_per_peer, 8u);
  EXPECT_EQ(d.receive_bytes_per_connection(), 2 * d.max_message_bytes);
  EXPECT_EQ(d.queued_reply_bytes_per_peer(), 8 * d.max_message_bytes);
  Limits small;
  small.max_reply_cache_bytes = 1;
  EXPECT_EQ(small.reply_cache_bytes(), small.max_message_bytes);
  EXPECT_THROW(parse_command_line({"--max-sessions-per-peer", "0"}), std::invalid_argument);
  EXPECT_THROW(parse_command_line({"--max-receive-bytes", "1000"}), std::invalid_argument);
  EXPECT_THROW(parse_command_line({"--max-queued-reply-bytes", "1000"}), std::invalid_argument);
}

TEST(Options, RepeatedBindAddsEndpoints) {
  const CommandLine cl =
      parse_command_line({"--bind", "tcp://127.0.0.1:7000", "--bind", "ipc:///tmp/wg.sock"});
  EXPECT_EQ(cl.options.bind, "tcp://127.0.0.1:7000");
  ASSERT_EQ(cl.options.extra_binds.size(), 1u);
  EXPECT_EQ(cl.options.extra_binds[0], "ipc:///tmp/wg.sock");
  EXPECT_THROW(parse_command_line({"--bind", "ipc:///tmp/wg.sock", "--bind", "tcp://*:7000"}),
               std::invalid_argument);
}

TEST(Options, RejectsBadValues) {
  EXPECT_THROW(parse_command_line({"--threads", "0"}), std::invalid_argument);
  EXPECT_THROW(parse_command_line({"--threads", "-2"}), std::invalid_argument);
  EXPECT_THROW(parse_command_line({"--threads", "two"}), std::invalid_argument);
  EXPECT_THROW(parse_command_line({"--threads"}), std::invalid_argument);
  EXPECT_THROW(parse_command_line({"--frobnicate"}), std::invalid_argument);
  EXPECT_THROW(parse_command_line({"--max-message-bytes", "10"}), std::invalid_argument);
  EXPECT_THROW(parse_command_line({"--curve-secret-key", "x"}), std::invalid_argument);
  try {
    parse_command_line({"--bind", "tcp://0.0.0.0:5555"});
    FAIL() << "a non-loopback bind without CURVE was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--insecure"), std::string::npos);
  }
  EXPECT_NO_THROW(parse_command_line({"--bind", "tcp://0.0.0.0:5555", "--insecure"}));
}

TEST(Options, LoopbackEndpoints) {
  EXPECT_TRUE(is_loopback_endpoint("tcp://127.0.0.1:5555"));
  EXPECT_TRUE(is_loopback_endpoint("tcp://127.0.0.1:*"));
  EXPECT_TRUE(is_loopback_endpoint("tcp://localhost:1"));
  EXPECT_TRUE(is_loopback_endpoint("tcp://[::1]:1"));
  EXPECT_TRUE(is_loopback_endpoint("ipc:///tmp/x"));
  EXPECT_FALSE(is_loopback_endpoint("tcp://*:5555"));
  EXPECT_FALSE(is_loopback_endpoint("tcp://0.0.0.0:5555"));
  EXPECT_FALSE(is_loopback_endpoint("tcp://10.0.0.1:5555"));
  EXPECT_FALSE(is_loopback_endpoint("tcp://eth0:5555"));
  EXPECT_FALSE(is_loopback_endpoint("tcp://localhost.example.com:5555"));
  EXPECT_FALSE(is_loopback_endpoint("tcp://127.0.0.1.example.com:5555"));
}

}  // namespace
}  // namespace wheelgait::server
