// A worker thread of the shared pool: serves slices of every session's requests (Scheduler) and
// passes each finished Job back to the router thread, by pointer, over its own inproc PAIR
// socket. Each socket stays in one thread.
#pragma once

#include <string>
#include <thread>
#include <zmq.hpp>

#include "dispatch.h"
#include "scheduler.h"

namespace wheelgait::server {

class Worker {
 public:
  /// Binds the router's end of inproc://`name` and starts the thread, which runs
  /// scheduler.serve(lane) until it returns nullptr (Scheduler::stop).
  Worker(zmq::context_t& context, Scheduler& scheduler, const std::string& name,
         Scheduler::Lane lane = Scheduler::Lane::kWorker);
  /// Joins the thread: call Scheduler::stop() first.
  ~Worker();
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  /// The router thread's end of the pair: finished Jobs come back with take() when it polls
  /// readable.
  zmq::socket_t& socket() { return router_end_; }
  /// A finished Job (ownership passes back to the router thread), or nullptr when none is ready
  /// (router thread only).
  Job* take();

 private:
  void run(zmq::context_t* context, std::string endpoint);

  Scheduler& scheduler_;
  Scheduler::Lane lane_;
  zmq::socket_t router_end_;
  std::thread thread_;
};

}  // namespace wheelgait::server
