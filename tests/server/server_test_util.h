// Helpers of the server tests: an in-process server on a free loopback port, raw ZeroMQ peers.
#pragma once

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <zmq.hpp>

#include "server.h"
#include "wheelgait/client/client.h"
#include "wheelgait/v1/wheelgait.pb.h"

namespace wheelgait::server::testing {

/// A loopback endpoint with a port that was free a moment ago.
inline std::string free_endpoint() {
  zmq::context_t ctx(1);
  zmq::socket_t s(ctx, zmq::socket_type::router);
  s.set(zmq::sockopt::linger, 0);
  s.bind("tcp://127.0.0.1:*");
  return s.get(zmq::sockopt::last_endpoint);
}

/// Options of a test server: loopback, a free port, quiet logs.
inline ServerOptions test_options(int threads = 2) {
  ServerOptions o;
  o.bind = "tcp://127.0.0.1:*";
  o.threads = threads;
  o.log_level = "error";
  return o;
}

/// A started server that stops when it goes out of scope.
inline std::unique_ptr<Server> start_server(const ServerOptions& options = test_options()) {
  auto s = std::make_unique<Server>(options);
  s->start();
  return s;
}

inline client::ClientOptions client_options(
    const Server& server, std::chrono::milliseconds timeout = std::chrono::milliseconds(10000),
    int retries = 0) {
  client::ClientOptions o;
  o.endpoint = server.endpoint();
  o.timeout = timeout;
  o.retries = retries;
  return o;
}

/// A protocol 1.1 handshake request.
inline v1::Request handshake_request() {
  v1::Request q;
  q.mutable_handshake()->set_protocol_version(1);
  q.mutable_handshake()->set_protocol_minor(1);
  return q;
}

/// The slowest valid sweep (issue 16's finding 1): tight tolerances, lift-off ignored, the full
/// model on DOPRI5, h_max 1e-6 and 1000 x 100 points, each running to the integration step cap
/// (~49 ms a point on an idle machine: a slice that cannot be cut; the request would keep a
/// worker busy for over an hour).
inline void slowest_valid_sweep(v1::SweepRequest* m) {
  v1::SimulationOptions* o = m->mutable_simulation();
  o->set_rtol(1e-14), o->set_atol(1e-14), o->set_h_max(1e-6), o->set_t_max(1000);
  o->set_lift_off(v1::LIFT_OFF_POLICY_IGNORE);
  o->set_path(v1::INTEGRATION_PATH_FULL);
  o->set_stepper(v1::STEPPER_DOPRI5);
  m->mutable_dtheta1_first()->set_min(1.0), m->mutable_dtheta1_first()->set_max(1.5);
  m->mutable_dtheta1_first()->set_n(1000);
  m->mutable_t_set()->set_min(0.9), m->mutable_t_set()->set_max(1.3);
  m->mutable_t_set()->set_n(100);
}

/// The slowest valid stride configuration of an environment: the tightest tolerance it accepts,
/// the full model on DOPRI5, h_max 1e-4.
inline void slowest_valid_stride(v1::SimulationOptions* o) {
  o->set_rtol(1e-12), o->set_atol(1e-12), o->set_h_max(1e-4);
  o->set_path(v1::INTEGRATION_PATH_FULL);
  o->set_stepper(v1::STEPPER_DOPRI5);
}

/// A raw DEALER peer that sends bytes as [empty, body] and reads one reply body.
class RawPeer {
 public:
  explicit RawPeer(const std::string& endpoint, const std::string& routing_id = "")
      : context_(1), socket_(context_, zmq::socket_type::dealer) {
    socket_.set(zmq::sockopt::linger, 0);
    if (!routing_id.empty()) socket_.set(zmq::sockopt::routing_id, routing_id);
    socket_.connect(endpoint);
  }
  void send(const std::string& body, bool delimiter = true) {
    if (delimiter) socket_.send(zmq::message_t(), zmq::send_flags::sndmore);
    socket_.send(zmq::buffer(body), zmq::send_flags::none);
  }
  void send_frames(const std::vector<std::string>& frames) {
    for (std::size_t i = 0; i < frames.size(); ++i) {
      socket_.send(zmq::buffer(frames[i]),
                   i + 1 < frames.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
    }
  }
  void send(const v1::Request& request) { send(request.SerializeAsString()); }
  /// The body of the next reply, or nullopt after `timeout`.
  std::optional<std::string> receive(
      std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, timeout) == 0) return std::nullopt;
    std::string body;
    zmq::message_t frame;
    bool more = true;
    while (more && socket_.recv(frame, zmq::recv_flags::none)) {
      more = frame.more();
      body = frame.to_string();
    }
    return body;
  }
  std::optional<v1::Response> call(const v1::Request& request) {
    send(request);
    auto body = receive();
    if (!body) return std::nullopt;
    v1::Response r;
    if (!r.ParseFromString(*body)) return std::nullopt;
    return r;
  }
  zmq::socket_t& socket() { return socket_; }

 private:
  zmq::context_t context_;
  zmq::socket_t socket_;
};

}  // namespace wheelgait::server::testing
