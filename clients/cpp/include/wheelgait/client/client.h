// C++ client of the wheelgait server (protocol wheelgait.v1, version 1.1): a DEALER socket with
// per-attempt timeouts and Lazy-Pirate retries (on a timeout the socket is closed, reopened and
// the same request bytes resent; the server's cache answers a byte-identical retry without doing
// it again). The handshake carries a random nonce, so a retried handshake returns one session;
// the session is ended on destruction.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "wheelgait/v1/wheelgait.pb.h"

namespace zmq {
class context_t;
class socket_t;
}  // namespace zmq

namespace wheelgait::client {

/// How to reach the server.
struct ClientOptions {
  std::string endpoint = "tcp://127.0.0.1:5555";
  std::chrono::milliseconds timeout{5000};  ///< per attempt
  int retries = 2;                          ///< attempts after the first
  std::string client_name = "wheelgait-cpp";
  /// The destructor's EndSessionRequest waits at most this long (one attempt, no retry).
  std::chrono::milliseconds end_session_timeout{1000};
  /// CurveZMQ: set all three (Z85 strings) to encrypt and authenticate.
  std::string server_public_key, client_public_key, client_secret_key;
};

/// The server answered with a Status.
class StatusError : public std::runtime_error {
 public:
  StatusError(v1::StatusCode code, const std::string& message)
      : std::runtime_error(v1::StatusCode_Name(code) + ": " + message), code_(code) {}
  v1::StatusCode code() const { return code_; }

 private:
  v1::StatusCode code_;
};

/// No reply within timeout × (retries + 1).
class TimeoutError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One session with a server. Not thread-safe: use one Client per thread.
class Client {
 public:
  /// Connects (lazily; nothing is sent until the first call). Throws std::invalid_argument for
  /// half-configured CURVE keys.
  explicit Client(ClientOptions options);
  /// Ends the session if one is open (EndSessionRequest, errors and timeouts ignored), so its
  /// handles and limits are released at once instead of after the idle timeout.
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  /// Opens a session (protocol 1.1, with this client's nonce: calling it again returns the same
  /// session while it is alive); must come first. Returns the server's version, capabilities and
  /// limits.
  const v1::HandshakeResponse& handshake();
  /// Ends the session: the server closes all its handles and releases its limits. A later call
  /// needs handshake() again (which opens a new session). No-op without a session.
  v1::EndSessionResponse end_session();
  /// Creates a handle of `num_envs` sub-environments; returns its id, the specs (observation,
  /// action, reward; dtype and shape), the discount and the configuration in force with every
  /// default filled in (also kept: see created()).
  v1::CreateResponse create(const v1::EnvConfig& config, std::uint32_t num_envs,
                            v1::ActionMode action_mode = v1::ACTION_MODE_STRIDE,
                            v1::AutoresetMode autoreset = v1::AUTORESET_MODE_NEXT_STEP,
                            v1::InfoDetail info_detail = v1::INFO_DETAIL_FULL);
  v1::CreateResponse create(const v1::CreateRequest& request);
  /// Resets every sub-environment; seeds: empty (fresh entropy for never-seeded ones), one
  /// (expanded to seed + i) or one per sub-environment.
  v1::ResetResponse reset(std::uint64_t handle, const std::vector<std::uint64_t>& seeds = {});
  v1::ResetResponse reset(const v1::ResetRequest& request);
  /// Steps with num_envs × action size actions (row-major); tick mode: each held for up to
  /// `ticks` control periods (StepRequest.ticks). The reference stays valid until the next call on
  /// this client.
  const v1::StepResponse& step(std::uint64_t handle, const double* actions, std::size_t size,
                               std::uint32_t ticks = 1);
  const v1::StepResponse& step(std::uint64_t handle, const std::vector<double>& actions,
                               std::uint32_t ticks = 1) {
    return step(handle, actions.data(), actions.size(), ticks);
  }
  v1::GetStateResponse get_state(std::uint64_t handle);
  v1::SetStateResponse set_state(std::uint64_t handle, const std::vector<std::string>& states);
  void close(std::uint64_t handle);
  v1::FixedPointResponse fixed_point(const v1::FixedPointRequest& request);
  v1::MultipliersResponse multipliers(const v1::MultipliersRequest& request);
  v1::SweepResponse sweep(const v1::SweepRequest& request);

  /// Sends `request` after filling request_id, session and sequence, and returns the matching
  /// reply (a Status reply is returned, not thrown). Throws TimeoutError.
  const v1::Response& call(v1::Request* request);
  /// As call(), throwing StatusError when the reply carries a Status.
  const v1::Response& call_ok(v1::Request* request);

  std::uint64_t session() const { return session_; }
  /// The handshake nonce of this client (random, nonzero).
  std::uint64_t nonce() const { return nonce_; }
  /// The CreateResponse of an open handle of this client (config, specs), or nullptr.
  const v1::CreateResponse* created(std::uint64_t handle) const;
  /// Attempts that timed out and were retried, since construction.
  long retries_done() const { return retries_done_; }
  const ClientOptions& options() const { return options_; }

 private:
  void open_socket();

  ClientOptions options_;
  std::unique_ptr<zmq::context_t> context_;
  std::unique_ptr<zmq::socket_t> socket_;
  std::uint64_t session_ = 0;
  std::uint64_t nonce_ = 0;
  std::map<std::uint64_t, v1::CreateResponse> created_;
  std::uint64_t next_sequence_ = 1;
  std::uint64_t next_request_id_ = 1;
  long retries_done_ = 0;
  v1::HandshakeResponse handshake_;
  v1::Request request_;    // reused to keep allocations
  v1::Response response_;  // the last reply
  std::string buffer_;
};

}  // namespace wheelgait::client
