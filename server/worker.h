// A worker thread: owns a Dispatcher (its sessions' environments) and serves the Jobs the router
// thread passes it, by pointer, over an inproc PAIR socket. Each socket stays in one thread.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <zmq.hpp>

#include "dispatch.h"
#include "options.h"

namespace wheelgait::server {

class Worker {
 public:
  /// Binds the router's end of inproc://`name` and starts the thread.
  /// `cancel` (may be null) is set when the server stops; long analyses poll it. `started` (may
  /// be null) counts the requests begun (Dispatcher).
  Worker(zmq::context_t& context, const ServerOptions& options, const std::string& name,
         const std::atomic<bool>* cancel = nullptr, std::atomic<long>* started = nullptr);
  /// Stops the thread (after its current Job) and joins it.
  ~Worker();
  Worker(const Worker&) = delete;
  Worker& operator=(const Worker&) = delete;

  /// The router thread's end of the pair: send Job* with submit(), receive them back with
  /// take() when it polls readable.
  zmq::socket_t& socket() { return router_end_; }
  /// Hands a Job to the worker (router thread only). Ownership passes until take() returns it.
  void submit(Job* job);
  /// A finished Job, or nullptr when none is ready (router thread only).
  Job* take();
  /// Asks the thread to finish (router thread only); the destructor joins.
  void request_stop();

 private:
  void run(zmq::context_t* context, std::string endpoint);

  ServerOptions options_;
  const std::atomic<bool>* cancel_;
  std::atomic<long>* started_;
  zmq::socket_t router_end_;
  std::thread thread_;
  bool stop_sent_ = false;
};

}  // namespace wheelgait::server
