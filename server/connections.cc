#include "connections.h"

#include <zmq.h>

#include <cstring>
#include <stdexcept>

namespace wheelgait::server {

ConnectionTracker::ConnectionTracker(zmq::context_t& context, zmq::socket_t& router,
                                     const std::string& name) {
  const std::string endpoint = "inproc://" + name;
  // Only closes count: ZeroMQ reports a connection's close before its descriptor is closed (so
  // before the descriptor can be reused), while an accept may be reported after the
  // connection's first message.
  if (zmq_socket_monitor(router.handle(), endpoint.c_str(), ZMQ_EVENT_DISCONNECTED) != 0) {
    throw std::runtime_error(std::string("cannot monitor the router socket: ") +
                             zmq_strerror(zmq_errno()));
  }
  monitor_ = std::make_unique<zmq::socket_t>(context, zmq::socket_type::pair);
  monitor_->set(zmq::sockopt::linger, 0);
  monitor_->connect(endpoint);
}

ConnectionTracker::~ConnectionTracker() = default;

void ConnectionTracker::update() {
  for (;;) {
    zmq::message_t event;
    if (!monitor_->recv(event, zmq::recv_flags::dontwait)) return;
    // Frame 1: uint16 event, uint32 value (the descriptor); frame 2: the endpoint.
    std::uint16_t id = 0;
    std::uint32_t fd = 0;
    if (event.size() >= 6) {
      std::memcpy(&id, event.data(), 2);
      std::memcpy(&fd, static_cast<const char*>(event.data()) + 2, 4);
    }
    for (bool more = event.more(); more;) {
      zmq::message_t rest;
      if (!monitor_->recv(rest, zmq::recv_flags::none)) break;
      more = rest.more();
    }
    if (id == ZMQ_EVENT_DISCONNECTED) ++generation_[static_cast<int>(fd)];
  }
}

std::uint64_t ConnectionTracker::connection_of(const zmq::message_t& frame) {
  update();
  const int fd = zmq_msg_get(const_cast<zmq_msg_t*>(frame.handle()), ZMQ_SRCFD);
  if (fd < 0) return 0;
  return (std::uint64_t{generation_[fd]} + 1) << 32 | static_cast<std::uint32_t>(fd);
}

bool ConnectionTracker::alive(std::uint64_t connection) {
  if (connection == 0) return true;
  update();
  const int fd = static_cast<int>(connection & 0xffffffffu);
  const auto it = generation_.find(fd);
  const std::uint32_t now = it == generation_.end() ? 0 : it->second;
  return (std::uint64_t{now} + 1) == connection >> 32;
}

}  // namespace wheelgait::server
