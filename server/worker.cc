#include "worker.h"

#include <cerrno>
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

Worker::Worker(zmq::context_t& context, Scheduler& scheduler, const std::string& name,
               Scheduler::Lane lane)
    : scheduler_(scheduler), lane_(lane), router_end_(context, zmq::socket_type::pair) {
  const std::string endpoint = "inproc://" + name;
  router_end_.set(zmq::sockopt::linger, 0);
  router_end_.set(zmq::sockopt::sndhwm, 0);
  router_end_.set(zmq::sockopt::rcvhwm, 0);
  router_end_.bind(endpoint);
  thread_ = std::thread([this, &context, endpoint] { run(&context, endpoint); });
}

Worker::~Worker() {
  if (thread_.joinable()) thread_.join();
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
    while (std::unique_ptr<Task> task = scheduler_.serve(lane_)) {
      Job* job = task->job;
      task.reset();  // the request's own memory goes on the worker
      if (job) send_pointer(socket, job);
    }
  } catch (const std::exception& e) {
    Log(LogLevel::kError) << "worker thread stopped: " << e.what();
  }
}

}  // namespace wheelgait::server
