#include "worker.h"

#include <cerrno>
#include <chrono>
#include <cstring>

#include "logging.h"

namespace wheelgait::server {
namespace {

bool send_pointer(zmq::socket_t& s, Job* job) {
  for (;;) {
    try {
      return s.send(zmq::buffer(&job, sizeof job), zmq::send_flags::none).has_value();
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;
    }
  }
}

}  // namespace

Worker::Worker(zmq::context_t& context, const ServerOptions& options, const std::string& name,
               const std::atomic<bool>* cancel, std::atomic<long>* started)
    : options_(options),
      cancel_(cancel),
      started_(started),
      router_end_(context, zmq::socket_type::pair) {
  const std::string endpoint = "inproc://" + name;
  router_end_.set(zmq::sockopt::linger, 0);
  router_end_.set(zmq::sockopt::sndhwm, 0);
  router_end_.set(zmq::sockopt::rcvhwm, 0);
  router_end_.bind(endpoint);
  thread_ = std::thread([this, &context, endpoint] { run(&context, endpoint); });
}

Worker::~Worker() {
  if (!stop_sent_) {
    try {
      request_stop();
    } catch (const std::exception& e) {
      Log(LogLevel::kError) << "worker stop: " << e.what();
    }
  }
  if (thread_.joinable()) thread_.join();
}

void Worker::submit(Job* job) { send_pointer(router_end_, job); }

void Worker::request_stop() {
  stop_sent_ = true;
  send_pointer(router_end_, nullptr);
}

Job* Worker::take() {
  zmq::message_t msg;
  for (;;) {
    try {
      if (!router_end_.recv(msg, zmq::recv_flags::dontwait)) return nullptr;
      break;
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) throw;
    }
  }
  Job* job = nullptr;
  if (msg.size() == sizeof job) std::memcpy(&job, msg.data(), sizeof job);
  return job;
}

void Worker::run(zmq::context_t* context, std::string endpoint) {
  try {
    zmq::socket_t socket(*context, zmq::socket_type::pair);
    socket.set(zmq::sockopt::linger, 0);
    socket.set(zmq::sockopt::sndhwm, 0);
    socket.set(zmq::sockopt::rcvhwm, 0);
    socket.connect(endpoint);
    Dispatcher dispatcher(options_, cancel_, started_);
    for (;;) {
      zmq::message_t msg;
      try {
        if (!socket.recv(msg, zmq::recv_flags::none)) continue;
      } catch (const zmq::error_t& e) {
        if (e.num() == EINTR) continue;
        throw;
      }
      Job* job = nullptr;
      if (msg.size() == sizeof job) std::memcpy(&job, msg.data(), sizeof job);
      if (job == nullptr) break;
      const auto t0 = std::chrono::steady_clock::now();
      dispatcher.run(job);  // never throws for a request
      job->busy_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                         std::chrono::steady_clock::now() - t0)
                         .count();
      send_pointer(socket, job);
    }
  } catch (const std::exception& e) {
    Log(LogLevel::kError) << "worker thread stopped: " << e.what();
  }
}

}  // namespace wheelgait::server
