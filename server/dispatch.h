// The worker side of the server: the environments a worker owns, and serving one request on them.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "options.h"
#include "state_mac.h"
#include "wheelgait/v1/wheelgait.pb.h"

namespace wheelgait {
class ThreadPool;
class VectorEnvironment;
struct VectorStepResult;
}  // namespace wheelgait

namespace wheelgait::server {

/// A unit of work passed from the router thread to a worker and back (by pointer over inproc).
struct Job {
  enum class Kind { kRequest, kCloseHandles };
  Kind kind = Kind::kRequest;
  std::uint64_t session = 0;
  std::uint64_t new_handle = 0;     ///< CreateRequest: the id to give the new handle
  std::uint32_t reserved_envs = 0;  ///< CreateRequest: sub-environments counted against the limit
  v1::Request request;
  std::vector<std::uint64_t> handles;  ///< kCloseHandles
  std::string reply;                   ///< out: the serialized Response
  bool ok = false;                     ///< out: the Response carries its payload (not a Status)
  long long busy_ns = 0;               ///< out: time the worker spent on it
};

/// The environments of one worker. Not thread-safe: one worker thread uses it.
class Dispatcher {
 public:
  /// `cancel`, if given, is polled by long analyses (sweeps), which give up with UNAVAILABLE
  /// once it is set (the server is shutting down). `started`, if given, is incremented (release)
  /// when run() begins a request, after its check of `cancel`.
  explicit Dispatcher(const ServerOptions& options, const std::atomic<bool>* cancel = nullptr,
                      std::atomic<long>* started = nullptr);
  ~Dispatcher();
  Dispatcher(const Dispatcher&) = delete;
  Dispatcher& operator=(const Dispatcher&) = delete;

  /// Serves a request whose session, sequence and handle ownership the router has checked.
  /// Never throws: any failure becomes a Status, and a failed request changes nothing.
  void serve(const v1::Request& request, std::uint64_t new_handle, v1::Response* response);
  /// Runs a Job and fills its reply.
  void run(Job* job);
  /// Drops a handle (no-op when unknown).
  void close(std::uint64_t handle);
  std::size_t size() const { return envs_.size(); }

  /// Capabilities of this build ("env", "state", "analysis.fixed_point", ...).
  static std::vector<std::string> capabilities();

 private:
  struct Entry;
  Entry& find(std::uint64_t handle);
  void create(const v1::CreateRequest& m, std::uint64_t handle, v1::CreateResponse* out);
  void reset(const v1::ResetRequest& m, v1::ResetResponse* out);
  void step(const v1::StepRequest& m, v1::StepResponse* out);
  void get_state(const v1::GetStateRequest& m, v1::GetStateResponse* out);
  void set_state(const v1::SetStateRequest& m, v1::SetStateResponse* out);
  void fixed_point(const v1::FixedPointRequest& m, v1::FixedPointResponse* out);
  void multipliers(const v1::MultipliersRequest& m, v1::MultipliersResponse* out);
  void sweep(const v1::SweepRequest& m, v1::SweepResponse* out);
  ThreadPool& pool();
  // Hardening: the per-request deadline (set when a request starts) and the state-blob MAC.
  bool should_stop() const;
  [[noreturn]] void throw_stopped() const;
  std::chrono::steady_clock::time_point deadline_{};
  std::unique_ptr<StateMac> mac_;

  ServerOptions options_;
  const std::atomic<bool>* cancel_;
  std::atomic<long>* started_;
  std::unordered_map<std::uint64_t, std::unique_ptr<Entry>> envs_;
  std::unique_ptr<ThreadPool> pool_;
};

}  // namespace wheelgait::server
