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
/// [0, n) into `threads` contiguous chunks, so which thread computes an index never changes a
/// result that depends on the index alone. Not reentrant: one loop at a time per pool.
/// Workers spin briefly (about 50 µs) for the next loop before they sleep, so back-to-back loops
/// (a vectorized environment's steps) do not pay a futex wake-up each.
class ThreadPool {
 public:
  /// threads ≥ 1; throws std::invalid_argument otherwise.
  explicit ThreadPool(int threads = 2);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int threads() const { return static_cast<int>(workers_.size()) + 1; }

  /// Calls fn(begin, end) on disjoint chunks covering [0, n), in parallel, and waits. The first
  /// exception thrown by a chunk is rethrown here after every chunk has finished.
  void parallel_for(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn);

 private:
  void work(int index);
  void run_chunk(int index);

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  const std::function<void(std::size_t, std::size_t)>* fn_ = nullptr;
  std::size_t n_ = 0;
  std::atomic<long> generation_{0};
  std::atomic<int> pending_{0};
  std::atomic<bool> stop_{false};
  std::exception_ptr error_;
};

}  // namespace wheelgait
