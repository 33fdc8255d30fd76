// Command-line options of wheelgait-server and the limits it enforces.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace wheelgait::server {

/// Resource limits, announced in the handshake. max_total_environments bounds the memory that
/// clients can make the server hold (~3 KB a sub-environment).
struct Limits {
  std::uint32_t max_sessions = 32;
  std::uint32_t max_environments_per_session = 8;
  std::uint32_t max_batch_size = 4096;             ///< sub-environments per handle
  std::uint64_t max_message_bytes = 16u << 20;     ///< per frame (ZMQ_MAXMSGSIZE)
  std::uint32_t idle_timeout_ms = 10 * 60 * 1000;  ///< idle sessions are closed
  std::uint32_t max_sweep_points = 100000;         ///< grid points of one SweepRequest
  std::uint64_t max_total_environments = 65536;    ///< sub-environments over all sessions
  // Work and memory per request (hardening).
  std::uint32_t request_deadline_ms = 60000;  ///< worker time of one request; then it stops
  std::uint32_t max_queued_per_peer = 8;      ///< requests of one peer on the workers at once
  std::uint32_t max_state_bytes = 64 << 10;   ///< one state blob
  /// Sessions opened with HandshakeRequest.heartbeats end after this long without a request or
  /// heartbeat (a vanished client's slots come back in seconds); 0: the idle timeout for all.
  std::uint32_t peer_timeout_ms = 10000;
  // Memory and routing (issue 17): byte budgets, announced in ServerLimits 16-20.
  /// Bytes ZeroMQ may buffer received from one connection (its RCVHWM in messages of the
  /// largest size: at least one). 0: 2 x max_message_bytes.
  std::uint64_t max_receive_bytes_per_connection = 0;
  /// Bytes of the requests on the workers (queued or running) in all; more: RESOURCE_EXHAUSTED.
  /// At least max_message_bytes in force.
  std::uint64_t max_queued_request_bytes = 256ull << 20;
  /// Bytes of replies queued to one connection that does not read, as ZeroMQ's SNDHWM in
  /// replies of the largest size (at least 8: a connection's sessions each have one reply in
  /// flight); past it the connection's replies are dropped (and logged) until it reads.
  /// 0: 8 x max_message_bytes.
  std::uint64_t max_queued_reply_bytes_per_peer = 0;
  /// Bytes of the cached replies of all sessions (the oldest go first); at least
  /// max_message_bytes in force (the newest reply is always kept).
  std::uint64_t max_reply_cache_bytes = 256ull << 20;
  /// Sessions open per connection and, with CURVE, per client key.
  std::uint32_t max_sessions_per_peer = 8;

  /// The per-connection budgets with their defaults resolved.
  std::uint64_t receive_bytes_per_connection() const {
    return max_receive_bytes_per_connection ? max_receive_bytes_per_connection
                                            : 2 * max_message_bytes;
  }
  std::uint64_t reply_cache_bytes() const {
    return max_reply_cache_bytes > max_message_bytes ? max_reply_cache_bytes : max_message_bytes;
  }
  std::uint64_t queued_request_bytes() const {
    return max_queued_request_bytes > max_message_bytes ? max_queued_request_bytes
                                                        : max_message_bytes;
  }
  std::uint64_t queued_reply_bytes_per_peer() const {
    return max_queued_reply_bytes_per_peer ? max_queued_reply_bytes_per_peer
                                           : 8 * max_message_bytes;
  }
};

/// Everything the server is configured with.
struct ServerOptions {
  std::string bind = "tcp://127.0.0.1:5555";  ///< "tcp://127.0.0.1:*" picks a free port
  /// More endpoints on the same socket, e.g. "ipc:///tmp/wheelgait.sock" (local clients: large
  /// replies are several times faster over ipc than over loopback TCP).
  std::vector<std::string> extra_binds;
  int threads = 2;  ///< worker threads, >= 1
  Limits limits;
  std::string curve_secret_key_file;  ///< server secret key (Z85 text); enables CURVE
  std::string curve_allow_file;       ///< allowed client public keys (Z85, one per line)
  bool insecure = false;              ///< allow a non-loopback bind without CURVE
  std::string log_level = "info";
  /// File whose contents (>= 32 bytes, hashed with BLAKE2b) key the MAC of state blobs, so blobs
  /// survive a restart; empty: a random key per server (blobs of another server are refused).
  std::string state_key_file;
  /// The MAC key itself (crypto_auth_KEYBYTES bytes), shared by the workers; the Server fills it
  /// from state_key_file, or at random, when it is empty.
  std::string state_mac_key;

  /// Throws std::invalid_argument naming the offending option: threads < 1, zero limits, CURVE
  /// half configured, or a non-loopback bind without CURVE or --insecure.
  void validate() const;
  bool curve() const { return !curve_secret_key_file.empty(); }
};

/// What the command line asks for.
struct CommandLine {
  enum class Action { kServe, kHelp, kGenKeys } action = Action::kServe;
  ServerOptions options;
  std::string gen_keys_prefix;  ///< kGenKeys: writes PREFIX.key (secret) and PREFIX.pub
};

/// Parses argv (without argv[0]); throws std::invalid_argument with a message on a bad option.
CommandLine parse_command_line(const std::vector<std::string>& args);
/// The --help text.
std::string help_text();
/// True for endpoints reachable only from this host: ipc://, inproc://, tcp on 127.0.0.0/8,
/// [::1] or localhost.
bool is_loopback_endpoint(const std::string& endpoint);

}  // namespace wheelgait::server
