// Which connection a request came on, and whether it is still the one behind its routing id.
// A ZeroMQ ROUTER routes replies by routing id, which a client chooses: when a client
// disconnects, another one (another CURVE key) may connect with the same id and would receive
// the first one's reply. The tracker watches the router's closed connections (a socket monitor)
// and names each connection by its file descriptor and the number of connections closed on that
// descriptor before it: a reply goes out only while the connection its request came on is still
// up. Router thread only.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <zmq.hpp>

namespace wheelgait::server {

class ConnectionTracker {
 public:
  /// Starts monitoring `router` (before it binds, so that no connection is missed).
  ConnectionTracker(zmq::context_t& context, zmq::socket_t& router, const std::string& name);
  ~ConnectionTracker();
  ConnectionTracker(const ConnectionTracker&) = delete;
  ConnectionTracker& operator=(const ConnectionTracker&) = delete;

  /// The connection a received frame came on (never 0), or 0 when the transport has no
  /// descriptor (inproc): untracked.
  std::uint64_t connection_of(const zmq::message_t& frame);
  /// Whether `connection` (from connection_of) is still up; 0 (untracked) always is.
  bool alive(std::uint64_t connection);
  /// Reads the monitor's pending events (connection_of and alive call it).
  void update();

 private:
  std::unique_ptr<zmq::socket_t> monitor_;
  std::unordered_map<int, std::uint32_t> generation_;  ///< descriptor -> connections closed
};

}  // namespace wheelgait::server
