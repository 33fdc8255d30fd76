// The worker side of the server: the environments of every session, and each request planned as
// a Task of slices for the shared pool.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "options.h"
#include "scheduler.h"
#include "state_mac.h"
#include "wheelgait/v1/wheelgait.pb.h"

namespace wheelgait::server {

/// A unit of work passed from the router thread to a worker and back (by pointer over inproc).
struct Job {
  enum class Kind { kRequest, kCloseHandles };
  Kind kind = Kind::kRequest;
  std::uint64_t session = 0;
  std::string peer;                 ///< routing id the request counts against (max_queued_per_peer)
  std::uint64_t new_handle = 0;     ///< CreateRequest: the id to give the new handle
  std::uint32_t reserved_envs = 0;  ///< CreateRequest: sub-environments counted against the limit
  v1::Request request;
  std::vector<std::uint64_t> handles;  ///< kCloseHandles
  std::string reply;                   ///< out: the serialized Response
  bool ok = false;                     ///< out: the Response carries its payload (not a Status)
  long long busy_ns = 0;               ///< out: worker time spent on it (all its slices)
};

/// The environments of every session, shared by the workers of the pool. Each request is
/// planned as a Task (scheduler.h) whose phases cut it into slices: the sub-environments of a
/// step, reset, get_state or set_state, the points of a sweep; creating, closing and the
/// fixed-point analyses are one item. Thread-safe: tasks on distinct handles run concurrently
/// (the router gives a handle to one session, which has one request at a time).
class Dispatcher {
 public:
  /// `cancel`, if given, is polled with the task's own cancellation: once set, requests give up
  /// with UNAVAILABLE (the server is shutting down). `started`, if given, is incremented
  /// (release) when a request's first slice begins.
  explicit Dispatcher(const ServerOptions& options, const std::atomic<bool>* cancel = nullptr,
                      std::atomic<long>* started = nullptr);
  ~Dispatcher();
  Dispatcher(const Dispatcher&) = delete;
  Dispatcher& operator=(const Dispatcher&) = delete;

  /// The Job as a Task for the Scheduler; its finish() fills job->reply and job->ok. Never
  /// throws for a request: any failure becomes a Status, and a failed request changes nothing
  /// (a step past its deadline puts back every sub-environment it changed).
  std::unique_ptr<Task> plan(Job* job);
  /// Serves a request whose session, sequence and handle ownership the router has checked, on
  /// the calling thread, unsliced (each phase whole, in order): the reference for the sliced
  /// path.
  void serve(const v1::Request& request, std::uint64_t new_handle, v1::Response* response);
  /// Runs a Job on the calling thread, unsliced, and fills its reply.
  void run(Job* job);
  /// Drops a handle (no-op when unknown); its memory goes when no task uses it.
  void close(std::uint64_t handle);
  std::size_t size() const;

  /// Capabilities of this build ("env", "state", "analysis.fixed_point", ...).
  static std::vector<std::string> capabilities();

 private:
  struct Entry;
  class RequestTask;
  std::shared_ptr<Entry> find(std::uint64_t handle) const;
  void add(std::uint64_t handle, std::shared_ptr<Entry> entry);

  const ServerOptions options_;
  const std::atomic<bool>* cancel_;
  std::atomic<long>* started_;
  std::unique_ptr<StateMac> mac_;  // thread-safe (seal and open are const)
  mutable std::mutex mutex_;       // guards envs_
  std::unordered_map<std::uint64_t, std::shared_ptr<Entry>> envs_;
};

}  // namespace wheelgait::server
