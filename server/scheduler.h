// The server's shared worker pool: every session's requests cut into slices, served by one pool
// of workers, fairly across sessions by deficit round robin on worker time.
#pragma once

#include <atomic>
#include <chrono>
#include <climits>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
#include <memory>
#include <mutex>
#include <unordered_map>
#include <vector>

namespace wheelgait::server {

struct Job;

/// Work for the Scheduler: `phases()` phases run one after the other; phase p has
/// phase_items(p) independent items, which the scheduler runs in slices (contiguous ranges) on
/// any workers, concurrently for disjoint ranges. After the last phase, or after the phase in
/// which the task stopped (stop_reason()) or a slice threw, finish() runs once. A Task's own
/// fields are only touched by the scheduler's workers; run() and finish() never overlap with
/// phase_items() or finish() of the same task.
class Task {
 public:
  enum class Stop { kNone, kCancelled, kDeadline };

  virtual ~Task() = default;
  virtual int phases() const = 0;
  /// Items of phase p (called once, when phase p begins; cheap). 0 skips the phase.
  virtual std::size_t phase_items(int p) = 0;
  /// Runs items [begin, end) of phase p. An exception fails the task: the remaining items are
  /// skipped and finish() sees error() (the one of the lowest `begin`, so it never depends on
  /// the slicing).
  virtual void run(int p, std::size_t begin, std::size_t end) = 0;
  /// The end: turns the outcome into the task's result.
  virtual void finish() = 0;
  /// Whether the scheduler may stop phase p between its slices (once stop_reason() holds, the
  /// phase's remaining items are skipped and the task goes to finish()). A phase that must
  /// complete once begun (a commit) says false: it runs whole whatever happens.
  virtual bool interruptible(int /*p*/) const { return true; }

  /// Why the task should stop now: cancelled (EndSession, shutdown) or its worker time past the
  /// deadline (finished slices plus the calling worker's current one). Thread-safe; polled by
  /// run() between items, and by the scheduler before each slice.
  Stop stop_reason() const;
  /// Whether a slice of the task was skipped or stopped early because of stop_reason().
  bool stopped() const { return stopped_.load(std::memory_order_acquire); }
  void mark_stopped() { stopped_.store(true, std::memory_order_release); }
  std::exception_ptr error() const { return error_; }
  /// The worker time of the task's finished slices.
  std::chrono::nanoseconds worker_time() const {
    return std::chrono::nanoseconds(worker_ns_.load(std::memory_order_relaxed));
  }
  /// Whether any slice began to run (not skipped): the request "started".
  bool began() const { return began_; }

  /// Worker time allowed (0: none); set before submit.
  std::chrono::nanoseconds deadline{0};
  Job* job = nullptr;  ///< the server's Job this task serves (the router's, passed back)

 private:
  friend class Scheduler;
  std::atomic<bool> cancelled_{false};
  std::atomic<bool> stopped_{false};
  std::atomic<long long> worker_ns_{0};
  // Guarded by the scheduler's mutex.
  int phase_ = 0;
  std::size_t items_ = 0, next_ = 0, done_ = 0;
  int running_ = 0;
  bool began_ = false;
  double ns_per_item_ = 0;  // of the current phase's slices so far (0: none ran)
  std::exception_ptr error_;
  std::size_t error_begin_ = 0;
};

/// Counters of the scheduler (for logs, tests and benchmarks).
struct SchedulerStats {
  std::atomic<long> slices{0};          ///< slices run (or skipped)
  std::atomic<long> tasks{0};           ///< tasks finished
  std::atomic<long> express_slices{0};  ///< slices run by the express lane
};

/// The queues of the shared pool. Workers call serve() in a loop; the router thread calls
/// submit(), end_session() and shutdown(). Thread-safe.
///
/// Fairness: fair queuing of sessions by worker time (start-time fair queuing, as Linux's CFS
/// does with virtual run time; deficit round robin is its O(1) approximation). Each session
/// counts the worker time of its slices (`vtime`: charged as predicted when a slice is claimed,
/// corrected when it ends), and a free worker takes the next slice of the session with work
/// that has the least. A session that has work again is placed at no less than its own count
/// (its debt is kept) and no more than `quantum` behind the least served session with work
/// (idle time earns no credit beyond that). So an ordinary client's short request, or a new
/// session's, goes before every backlogged session and waits only for a running slice, while a
/// session that keeps the workers busy gets no more than its share: over any time in which it
/// has work, at most `quantum` plus a running slice per thread more than any other. Within a
/// session, tasks run one at a time, in the order submitted.
///
/// The express lane: `express()` more threads call serve(Lane::kExpress). The lane runs only slices
/// of sessions that are behind every backlogged session (placed with a lag they have not used up),
/// and is woken only when every worker is busy: so an ordinary client's short request is served
/// within about its own time even while every worker runs a long slice (one stride or sweep point
/// of up to 50 ms, which cannot be cut). A session leaves the lane once it has used its lag (at
/// most `quantum` and one slice), so a backlogged one runs there at most while it is new.
///
/// Slices: a phase's items are claimed in contiguous ranges sized to take about `slice` of
/// worker time by the phase's measured time per item (the first slice of a phase is one item),
/// and at most a 1/threads share of the phase's remaining items, so that several workers share
/// one large phase.
class Scheduler {
 public:
  Scheduler(int threads, std::chrono::nanoseconds quantum = std::chrono::milliseconds(2),
            std::chrono::nanoseconds slice = std::chrono::milliseconds(2));
  ~Scheduler();
  Scheduler(const Scheduler&) = delete;
  Scheduler& operator=(const Scheduler&) = delete;

  /// Queues `task` behind the session's other tasks.
  void submit(std::uint64_t session, std::unique_ptr<Task> task);
  /// The session is over: cancels its queued and running tasks (they end at their next slice
  /// boundary or item check, and still finish()), queues `last` (may be null; not cancelled,
  /// e.g. freeing the session's environments) behind them, and forgets the session's account
  /// once its queue is empty.
  void end_session(std::uint64_t session, std::unique_ptr<Task> last);
  /// Cancels every task; serve() still runs their finish() (and the tasks submitted later).
  void shutdown();
  /// Makes serve() return nullptr at once in every worker (after shutdown(), once drained).
  void stop();
  /// Tasks queued or running.
  std::size_t pending() const;
  /// Tasks of one session queued or running.
  std::size_t pending(std::uint64_t session) const;

  /// Which of the pool's threads calls serve(): one of its threads() workers, or one of the
  /// express() threads of the express lane.
  enum class Lane { kWorker, kExpress };
  /// Runs slices until a task finishes (returns it, after its finish()) or stop() (nullptr).
  /// Called in a loop by each of threads() workers and express() express-lane threads.
  std::unique_ptr<Task> serve(Lane lane = Lane::kWorker);
  /// Runs a task on the calling thread, unsliced: each phase whole, in order, with the same
  /// checks between phases, then finish(). The reference for the sliced path.
  static void run_inline(Task* task);

  int threads() const { return threads_; }
  /// Threads of the express lane to start besides the workers.
  static constexpr int express() { return 1; }
  std::chrono::nanoseconds quantum() const { return std::chrono::nanoseconds(quantum_ns_); }
  std::chrono::nanoseconds slice() const { return std::chrono::nanoseconds(slice_ns_); }
  const SchedulerStats& stats() const { return stats_; }

 private:
  struct Account {
    std::uint64_t session = 0;
    std::deque<std::unique_ptr<Task>> tasks;  // front: the current one
    long long vtime = LLONG_MIN;  // worker time charged [ns]; MIN: new (placed on joining)
    bool in_ring = false;
    bool ended = false;  // forgotten when its queue is empty
  };
  struct Slice {
    Account* account = nullptr;
    Task* task = nullptr;
    std::size_t begin = 0, end = 0;
    long long predicted = 0;
  };
  bool claimable(const Account& a) const;
  bool pick(Slice* slice);
  bool pick_express(Slice* slice);
  void claim(Account* a, Slice* slice);
  void join_ring(Account* a);
  void leave_ring(Account* a);
  void begin_task(Task* t);  // sets up phase 0 (skipping empty phases)
  bool advance(Task* t);     // after a phase: next non-empty phase; false when it is finished

  const int threads_;
  const long long quantum_ns_, slice_ns_;
  mutable std::mutex mutex_;
  std::condition_variable work_;
  std::condition_variable express_;  // the express lane waits here
  int busy_ = 0;                     // workers (not the lane) running a slice
  std::unordered_map<std::uint64_t, Account> accounts_;
  std::vector<Account*> ring_;  // the sessions with work, in the order they joined
  long long vclock_ = 0;        // the least vtime of the sessions served so far (monotonic)
  std::size_t pending_ = 0;
  bool stop_ = false;
  bool shutdown_ = false;
  std::atomic<long> generation_{0};  // bumped (under the mutex) when work may have become claimable
  SchedulerStats stats_;
};

}  // namespace wheelgait::server
