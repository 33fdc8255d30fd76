#include "wheelgait/thread_pool.h"

#include <stdexcept>
#include <string>

namespace wheelgait {
namespace {

// A wait spins this many pause instructions (a few µs), then yields the core this many times
// (tens of µs when nothing else runs; at once to any other runnable thread), then blocks.
constexpr int kSpin = 1000;
constexpr int kYield = 200;

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

// Waits until done() holds, spinning, then yielding; returns false if it still does not.
template <class Done>
bool spin_wait(const Done& done) {
  for (int i = 0; i < kSpin; ++i) {
    if (done()) return true;
    cpu_relax();
  }
  for (int i = 0; i < kYield; ++i) {
    if (done()) return true;
    std::this_thread::yield();
  }
  return done();
}

}  // namespace

ThreadPool::ThreadPool(int threads) {
  if (threads < 1 || threads > 256)
    throw std::invalid_argument("invalid thread count " + std::to_string(threads) +
                                ": must be in [1, 256]");
  chunks_ = 4 * static_cast<std::size_t>(threads);
  next_ = chunks_;
  for (int i = 1; i < threads; ++i) workers_.emplace_back([this] { work(); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  start_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void ThreadPool::run_chunks() {
  for (;;) {
    const std::size_t c = next_.fetch_add(1, std::memory_order_acq_rel);
    if (c >= chunks_) return;
    const std::size_t n = n_.load(std::memory_order_relaxed);
    const std::size_t begin = n * c / chunks_, end = n * (c + 1) / chunks_;
    if (begin < end) {
      try {
        (*fn_.load(std::memory_order_relaxed))(begin, end);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
      }
    }
    // seq_cst on finished_ and waiting_ (a store-load pair on each side): either this thread
    // sees the caller waiting or the caller sees every chunk finished.
    if (finished_.fetch_add(1) + 1 == chunks_ && waiting_.load()) {
      std::lock_guard<std::mutex> lock(mutex_);
      done_.notify_one();
    }
  }
}

void ThreadPool::work() {
  long seen = 0;
  for (;;) {
    auto ready = [&] {
      return stop_.load(std::memory_order_relaxed) ||
             generation_.load(std::memory_order_acquire) != seen;
    };
    if (!spin_wait(ready)) {
      std::unique_lock<std::mutex> lock(mutex_);
      sleeping_.fetch_add(1, std::memory_order_acq_rel);
      start_.wait(lock, ready);
      sleeping_.fetch_sub(1, std::memory_order_acq_rel);
    }
    if (stop_) return;
    seen = generation_.load(std::memory_order_acquire);
    run_chunks();
  }
}

void ThreadPool::parallel_for(std::size_t n,
                              const std::function<void(std::size_t, std::size_t)>& fn) {
  if (n == 0) return;
  if (workers_.empty() || n == 1) {
    fn(0, n);
    return;
  }
  error_ = nullptr;
  fn_.store(&fn, std::memory_order_relaxed);
  n_.store(n, std::memory_order_relaxed);
  finished_.store(0, std::memory_order_relaxed);
  next_.store(0, std::memory_order_release);  // from here on, chunks can be claimed
  {
    // The lock orders the new generation against a worker about to sleep on start_.
    std::lock_guard<std::mutex> lock(mutex_);
    generation_.fetch_add(1, std::memory_order_release);
  }
  if (sleeping_.load(std::memory_order_acquire) > 0) start_.notify_all();
  run_chunks();
  auto all_done = [&] { return finished_.load() == chunks_; };
  if (!spin_wait(all_done)) {
    std::unique_lock<std::mutex> lock(mutex_);
    waiting_.store(true);
    done_.wait(lock, all_done);
    waiting_.store(false);
  }
  fn_.store(nullptr, std::memory_order_relaxed);
  if (error_) std::rethrow_exception(error_);
}

}  // namespace wheelgait
