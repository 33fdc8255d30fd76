// A fixed pool of worker threads for data-parallel loops (vectorized environments, sweeps).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace wheelgait {

/// Runs `parallel_for` loops on `threads` threads (the caller is one of them). Each loop splits
/// [0, n) into a fixed number of contiguous chunks (4 per thread) that the threads claim one at
/// a time, so which thread computes an index never changes a result that depends on the index
/// alone. A thread that is not running (the other core is busy) leaves its chunks to the
/// others: the caller never waits for a worker that has not started, so 2 threads are not
/// slower than 1 on a loaded machine. Workers wait for the next loop spinning briefly, then
/// yielding the core, then sleeping (about 50 µs in all). Not reentrant: one loop at a time.
class ThreadPool {
 public:
  /// threads in [1, 256]; throws std::invalid_argument otherwise.
  explicit ThreadPool(int threads = 2);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int threads() const { return static_cast<int>(workers_.size()) + 1; }

  /// Calls fn(begin, end) on disjoint chunks covering [0, n), in parallel, and waits. The first
  /// exception thrown by a chunk is rethrown here after every chunk has finished.
  void parallel_for(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn);

 private:
  void work();
  void run_chunks();

  std::vector<std::thread> workers_;
  std::size_t chunks_ = 1;  // constant: a stale claim can never fall inside a new loop
  std::mutex mutex_;
  std::condition_variable start_, done_;
  std::atomic<const std::function<void(std::size_t, std::size_t)>*> fn_{nullptr};
  std::atomic<std::size_t> n_{0};
  std::atomic<std::size_t> next_{0};      // next chunk to claim
  std::atomic<std::size_t> finished_{0};  // chunks finished in this loop
  std::atomic<long> generation_{0};
  std::atomic<int> sleeping_{0};      // workers blocked on start_
  std::atomic<bool> waiting_{false};  // the caller is blocked on done_
  std::atomic<bool> stop_{false};
  std::exception_ptr error_;
};

}  // namespace wheelgait
