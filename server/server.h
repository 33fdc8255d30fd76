// The wheelgait ZeroMQ server: a ROUTER socket served by one router thread, which owns the
// session table and the reply cache, and hands environment work to one shared pool of workers.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <unordered_map>
#include <vector>
#include <zmq.hpp>

#include "ipc_path.h"
#include "options.h"
#include "request_digest.h"

namespace wheelgait::v1 {
class Request;
}  // namespace wheelgait::v1

namespace wheelgait::server {

class ConnectionTracker;
class Dispatcher;
class Scheduler;
class Worker;
class ZapHandler;
class SessionTable;
struct Job;
struct Route;

/// Counters for logs and tests (updated by the router thread unless said, read from anywhere).
struct ServerStats {
  std::atomic<long> requests{0};        ///< request messages received
  std::atomic<long> served{0};          ///< requests executed on a worker
  std::atomic<long> replays{0};         ///< replies resent from the cache
  std::atomic<long> errors{0};          ///< replies carrying a Status
  std::atomic<long> dropped{0};         ///< replies that could not be delivered
  std::atomic<long> sessions{0};        ///< open sessions
  std::atomic<long long> worker_ns{0};  ///< total time workers spent serving requests
  /// Requests whose first slice a worker has begun (by the workers, released after their
  /// shutdown check: a stop() that follows an acquired count finds the request running, to be
  /// cancelled).
  std::atomic<long> started{0};
};

/// Usage: Server s(options); s.start(); ... s.stop(). The constructor validates the options and
/// reads the key files; start() binds. Thread-safe: stop() may be called from any thread.
class Server {
 public:
  /// Throws std::invalid_argument on bad options or key files.
  explicit Server(ServerOptions options);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// Binds and starts the threads; throws std::runtime_error when the bind fails.
  void start();
  /// Stops the threads and closes the sockets: requests in flight stop at their next slice
  /// boundary and every one is answered UNAVAILABLE first. Idempotent.
  void stop();
  bool running() const { return running_; }

  /// The bound endpoint (the actual port when the bind asked for "*").
  const std::string& endpoint() const { return endpoints_.front(); }
  /// Every bound endpoint: options().bind, then options().extra_binds.
  const std::vector<std::string>& endpoints() const { return endpoints_; }
  /// The server's CURVE public key (Z85), or "" without CURVE.
  const std::string& public_key() const { return public_key_; }
  const ServerOptions& options() const { return options_; }
  const ServerStats& stats() const { return stats_; }

 private:
  void run();
  void on_message(std::vector<zmq::message_t>& frames);
  void on_request(const Route& route, const std::string& user, zmq::message_t& body);
  void on_done(int worker, Job* job);
  void expire_sessions();
  void reply(const Route& route, const std::string& bytes);
  /// Replaces a reply over max_message_bytes with RESOURCE_EXHAUSTED naming its size.
  void hold_to_message_limit(const v1::Request& q, std::string* reply) const;
  void reply_error(const Route& route, std::uint64_t request_id, std::uint64_t session,
                   std::uint64_t sequence, int code, const std::string& message);

  ServerOptions options_;
  std::string secret_key_, public_key_;
  std::vector<std::string> endpoints_{""};
  std::vector<IpcFile> ipc_files_;                  ///< the socket files bound (issue 17)
  std::unique_ptr<ConnectionTracker> connections_;  ///< router thread: replies' connections
  std::unordered_map<std::string, std::chrono::steady_clock::time_point>
      slow_peers_;  ///< last "does not read" log
  zmq::context_t context_;
  std::unique_ptr<ZapHandler> zap_;
  std::unique_ptr<zmq::socket_t> router_;
  // The shared pool: every session's environments, the fair queues of slices, the workers.
  std::unique_ptr<Dispatcher> dispatcher_;
  std::unique_ptr<Scheduler> scheduler_;
  std::vector<std::unique_ptr<Worker>> workers_;
  std::unique_ptr<SessionTable> sessions_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> running_{false};
  std::thread thread_;
  ServerStats stats_;
  // Router thread only: sub-environments per live handle, and their sum (Limits).
  std::unordered_map<std::uint64_t, std::uint32_t> handle_envs_;
  std::uint64_t total_envs_ = 0;
  void release_handle(std::uint64_t handle);
  /// Frees the handles of a session that is over on the pool, after its queued and running
  /// requests (cancelled); their sub-environments count against the limit until then.
  void close_session_handles(std::uint64_t session, const std::set<std::uint64_t>& handles);
  // Hardening (router thread only): requests on the workers per peer routing id, Jobs not yet
  // returned by the workers, and the shutdown drain.
  std::unordered_map<std::string, std::uint32_t> peer_queued_;
  std::size_t outstanding_ = 0;
  std::size_t queued_request_bytes_ = 0;  ///< parsed bytes of the requests on the workers
  std::unordered_map<std::uint64_t, std::size_t> queued_bytes_of_;  ///< session -> its share
  bool receive_message(std::vector<zmq::message_t>* frames);
  void drain_at_shutdown();

  // Protocol 1.1, router thread only: idempotent handshakes and ended sessions.
  struct Ended {  ///< an ended session: answers byte-identical retries of its EndSessionRequest
    std::string owner_key, reply;
    RequestDigest request;
    std::chrono::steady_clock::time_point at;
  };
  std::map<std::pair<std::string, std::uint64_t>, std::uint64_t> nonces_;  ///< (key, nonce) -> id
  std::unordered_map<std::uint64_t, Ended> ended_;
  void on_handshake(const Route& route, const std::string& user, const v1::Request& q);
  void end_session(const Route& route, std::uint64_t id, const RequestDigest& digest,
                   const v1::Request& q);
  /// A refusal after the session accepted the sequence: cached like any reply.
  void refuse_accepted(const Route& route, std::uint64_t session, const RequestDigest& digest,
                       const v1::Request& q, int code, const std::string& message);
  void forget_session(std::uint64_t id, std::uint64_t nonce, const std::string& owner_key);
};

}  // namespace wheelgait::server
