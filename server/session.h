// The session table of the router thread: sessions, their (session, sequence) reply cache, the
// handles they own and idle expiry. Single-threaded by design (only the router thread uses it).
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

#include "request_digest.h"

namespace wheelgait::server {

using Clock = std::chrono::steady_clock;

/// Where a reply goes: the ZeroMQ routing id of the peer and whether it framed its request with
/// an empty delimiter (REQ style). Only used to send, never to key state.
struct Route {
  std::string routing_id;
  bool delimiter = true;
  /// The connection the request came on (ConnectionTracker): a reply goes only to that same
  /// connection, never to a later one that took over the routing id (0: not tracked).
  std::uint64_t connection = 0;
};

struct Session {
  std::uint64_t id = 0;
  std::string owner_key;  ///< CURVE public key (Z85) of the client that opened it, or ""
  std::string opened_by;  ///< routing id of the connection that opened it
  std::string client_name;
  int worker = 0;  ///< the worker that owns this session's environments
  Clock::time_point last_seen;
  std::uint64_t last_sequence = 0;  ///< of the last completed request
  std::string cached_reply;         ///< its serialized Response
  bool has_cached = false;
  bool evicted = false;  ///< the reply to last_sequence was dropped from the cache (its budget)
  Clock::time_point completed_at;  ///< when cached_reply was stored (eviction goes oldest first)
  bool in_flight = false;
  std::uint64_t in_flight_sequence = 0;
  Route in_flight_route;    ///< the latest route of the in-flight request (retries update it)
  std::string queued_peer;  ///< routing id the in-flight request is counted against
  std::size_t in_flight_bytes = 0;  ///< its parsed size (ServerLimits.max_queued_request_bytes)
  std::set<std::uint64_t> handles;
  // Protocol 1.1 (server.cc): the digest of the in-flight or last completed request (the cache
  // answers only a byte-identical retry), and the handshake nonce that opened the session.
  RequestDigest request;
  std::uint64_t nonce = 0;
  /// Issue 20: the peer timeout of a heartbeat session (HandshakeRequest.heartbeats); 0: the
  /// table's idle timeout.
  std::chrono::milliseconds timeout{0};
};

/// What to do with a request's sequence number.
enum class SequenceDecision {
  kNew,       ///< a new request: serve it
  kReplay,    ///< the last completed request again: resend the cached reply
  kInFlight,  ///< a retry of the request being served: its reply will go to the new route
  kBusy,      ///< another request of the session is in flight
  kStale,     ///< older than the last completed request
  kEvicted,   ///< the last completed request again, but its reply was evicted from the cache
};

/// Whether a handle may be used by a session.
enum class HandleAccess { kOwned, kNotFound, kOtherSession };

class SessionTable {
 public:
  /// Session ids are 64 random bits from the operating system's CSPRNG (getrandom(2)), drawn
  /// afresh for every session: no id can be predicted or derived from other ids.
  /// At most `max_per_peer` sessions are open per connection (routing id) and, with CURVE, per
  /// client key; the cached replies of all sessions take at most `max_cache_bytes` (the oldest
  /// are evicted first; the newest reply is always kept, so the budget must hold one reply).
  SessionTable(std::uint32_t max_sessions, std::chrono::milliseconds idle_timeout,
               std::uint32_t max_per_peer = UINT32_MAX, std::size_t max_cache_bytes = SIZE_MAX);

  /// Why a session cannot be opened for this key and connection ("" if it can): the server's
  /// or the peer's maximum is reached. `owner_key` "" (no CURVE) is not counted per key.
  std::string refusal(const std::string& owner_key, const std::string& peer) const;
  /// Opens a session owned by `owner_key` on `worker`, opened by connection `peer`; nullptr
  /// when refusal() is not empty.
  Session* open(const std::string& owner_key, const std::string& client_name, int worker,
                Clock::time_point now, const std::string& peer = "");
  Session* find(std::uint64_t id);
  std::size_t size() const { return sessions_.size(); }

  /// Classifies `sequence` for `session` (does not change anything).
  static SequenceDecision classify(const Session& session, std::uint64_t sequence);
  /// Marks a new request in flight.
  static void begin(Session* session, std::uint64_t sequence, const Route& route,
                    Clock::time_point now);
  /// Completes the in-flight request, caching its reply (evicting the oldest other cached
  /// replies while the cache would exceed its budget). Returns the reply to send.
  const std::string& complete(Session* session, std::string reply, Clock::time_point now);
  /// Bytes of the cached replies (all sessions).
  std::size_t cache_bytes() const { return cache_bytes_; }
  /// Replies evicted so far.
  std::size_t evictions() const { return evictions_; }

  HandleAccess access(const Session& session, std::uint64_t handle) const;
  /// A new, never used handle id (not yet owned).
  std::uint64_t next_handle() { return ++last_handle_; }
  void add_handle(Session* session, std::uint64_t handle);
  void remove_handle(Session* session, std::uint64_t handle);

  /// Removes the sessions idle for longer than the timeout that have nothing in flight, and
  /// returns them (with their handles, which the caller must close on their workers).
  std::vector<Session> expire(Clock::time_point now);
  /// The sessions with a request in flight.
  std::vector<Session*> in_flight();
  /// Removes one session (and its handles from the ownership map); returns it.
  Session close(std::uint64_t id);

 private:
  std::uint32_t max_sessions_;
  std::chrono::milliseconds idle_timeout_;
  std::unordered_map<std::uint64_t, Session> sessions_;
  std::unordered_map<std::uint64_t, std::uint64_t> handle_owner_;  ///< handle -> session id
  std::uint64_t last_handle_ = 0;
  std::uint32_t max_per_peer_;
  std::size_t max_cache_bytes_;
  std::size_t cache_bytes_ = 0, evictions_ = 0;
  std::unordered_map<std::string, std::uint32_t> per_peer_, per_key_;  ///< open sessions
  void drop_cached(Session* session);
};

}  // namespace wheelgait::server
