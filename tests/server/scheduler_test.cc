// Tests of scheduler.cc: fair queuing of sessions by worker time, the express lane, slicing,
// order, cancellation.
#include "scheduler.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

namespace wheelgait::server {
namespace {

using namespace std::chrono_literals;

/// Busy for `d` of CPU time of the calling thread (not wall time: robust on a loaded machine).
void burn(std::chrono::microseconds d) {
  timespec t0{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
  for (;;) {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    const long long ns = (t.tv_sec - t0.tv_sec) * 1000000000LL + (t.tv_nsec - t0.tv_nsec);
    if (ns >= d.count() * 1000) return;
  }
}

/// One phase of `n` items, each `cost` of CPU; records what ran.
class BusyTask : public Task {
 public:
  BusyTask(std::size_t n, std::chrono::microseconds cost,
           std::atomic<std::size_t>* counter = nullptr)
      : n_(n), cost_(cost), counter_(counter), ran_(n, 0) {}
  int phases() const override { return 1; }
  std::size_t phase_items(int) override { return n_; }
  void run(int, std::size_t b, std::size_t e) override {
    for (std::size_t i = b; i < e; ++i) {
      if (stop_reason() != Stop::kNone) {
        mark_stopped();
        return;
      }
      if (started) ++*started;
      burn(cost_);
      ++ran_[i];
      if (counter_) ++*counter_;
    }
  }
  void finish() override { finished = true; }
  std::size_t n_;
  std::chrono::microseconds cost_;
  std::atomic<std::size_t>* counter_;
  std::vector<int> ran_;
  bool finished = false;
  std::atomic<std::size_t>* started = nullptr;  ///< counts the items begun, if given
};

/// Runs `threads` workers and `express` express-lane threads on `s` that collect the finished
/// tasks in order.
struct Pool {
  Pool(Scheduler& s, int threads, int express = 0) : s_(s) {
    for (int i = 0; i < threads + express; ++i) {
      const auto lane = i < threads ? Scheduler::Lane::kWorker : Scheduler::Lane::kExpress;
      workers_.emplace_back([this, lane] {
        while (std::unique_ptr<Task> t = s_.serve(lane)) {
          std::lock_guard<std::mutex> lock(mutex_);
          done_.push_back(std::move(t));
        }
      });
    }
  }
  ~Pool() {
    s_.stop();
    for (auto& w : workers_) w.join();
  }
  /// Waits until `n` tasks have finished (at most 60 s).
  bool wait(std::size_t n) {
    const auto until = std::chrono::steady_clock::now() + 60s;
    while (std::chrono::steady_clock::now() < until) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (done_.size() >= n) return true;
      }
      std::this_thread::sleep_for(1ms);
    }
    return false;
  }
  Scheduler& s_;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::vector<std::unique_ptr<Task>> done_;
};

TEST(Scheduler, RunsEveryItemOnceInSlicesOnAnyThreadCount) {
  for (int threads : {1, 2, 3}) {
    Scheduler s(threads, 100us, 300us);
    std::vector<BusyTask*> tasks;
    {
      Pool pool(s, threads);
      for (std::uint64_t session = 1; session <= 3; ++session) {
        auto t = std::make_unique<BusyTask>(200, 20us);
        tasks.push_back(t.get());
        s.submit(session, std::move(t));
      }
      ASSERT_TRUE(pool.wait(3));
      for (BusyTask* t : tasks) {
        EXPECT_TRUE(t->finished);
        EXPECT_EQ(t->ran_, std::vector<int>(200, 1)) << threads << " threads";
      }
      // 200 items of 20 us in slices of ~300 us: far more than one slice per task.
      EXPECT_GT(s.stats().slices.load(), 3 * 5);
    }
  }
}

TEST(Scheduler, AShortRequestOvertakesALongOneOfAnotherSession) {
  // Finding 1 at the scheduler: a worker served its queue in order, a request whole.
  Scheduler s(1, 200us, 1ms);
  std::atomic<std::size_t> long_done{0};
  Pool pool(s, 1);
  s.submit(1, std::make_unique<BusyTask>(2000, 1000us, &long_done));  // 2 s of work
  while (long_done < 20) std::this_thread::sleep_for(1ms);
  auto shorter = std::make_unique<BusyTask>(3, 1000us);
  s.submit(2, std::move(shorter));
  ASSERT_TRUE(pool.wait(1));
  {
    std::lock_guard<std::mutex> lock(pool.mutex_);
    ASSERT_TRUE(static_cast<BusyTask*>(pool.done_[0].get())->n_ == 3)
        << "the long one finished first";
  }
  // Fair shares: while both had work, the long one got about as much worker time as the short
  // one's 3 ms (plus its slice in progress): far less than its 2 s.
  EXPECT_LT(long_done.load(), 20u + 40u) << "items of the long request run before the short one";
  s.end_session(1, nullptr);
  ASSERT_TRUE(pool.wait(2));
}

TEST(Scheduler, TheExpressLaneServesAShortRequestWhileTheWorkerRunsALongSlice) {
  // Issue 16: a fresh client's request waited for the running slice, one 49 ms stride (or two).
  Scheduler s(1, 2ms, 2ms);
  std::atomic<std::size_t> long_done{0}, long_started{0};
  Pool pool(s, 1, Scheduler::express());  // the worker and the express lane
  auto long_task = std::make_unique<BusyTask>(1000, 200000us, &long_done);  // 200 ms items
  long_task->started = &long_started;
  s.submit(1, std::move(long_task));
  // Past the long session's start (as a new session its first slice may run on the lane too)
  // and once its next item has begun: the worker is busy with it for ~200 ms of its CPU time.
  // (Submitted between two slices, the short request would go to the worker itself, and the
  // lane would rightly stay asleep.)
  while (long_done < 2) std::this_thread::sleep_for(100us);
  while (long_started <= long_done) std::this_thread::sleep_for(100us);
  const std::size_t at_submit = long_done.load();
  s.submit(2, std::make_unique<BusyTask>(3, 100us));
  ASSERT_TRUE(pool.wait(1));
  EXPECT_EQ(long_done.load(), at_submit) << "the short request waited for the long item";
  EXPECT_GE(s.stats().express_slices.load(), 1);
  s.end_session(1, nullptr);
  ASSERT_TRUE(pool.wait(2));
}

TEST(Scheduler, BackloggedSessionsStayOffTheExpressLane) {
  Scheduler s(1, 2ms, 2ms);
  std::atomic<std::size_t> done{0};
  Pool pool(s, 1, Scheduler::express());
  for (std::uint64_t i = 1; i <= 3; ++i)
    s.submit(i, std::make_unique<BusyTask>(100000, 5000us, &done));
  // A new session may take the lane for its first slice (it starts behind the busy ones), and
  // then stays off it: it is never behind every backlogged session again.
  while (done < 20) std::this_thread::sleep_for(1ms);
  const long first = s.stats().express_slices.load();
  EXPECT_LE(first, 3);
  while (done < 60) std::this_thread::sleep_for(1ms);
  EXPECT_EQ(s.stats().express_slices.load(), first);
  for (std::uint64_t i = 1; i <= 3; ++i) s.end_session(i, nullptr);
  ASSERT_TRUE(pool.wait(3));
}

TEST(Scheduler, SessionsShareTheWorkersEvenly) {
  // Three sessions with the same backlog get about the same worker time while all have work.
  Scheduler s(2, 200us, 1ms);
  std::atomic<std::size_t> done[3] = {{0}, {0}, {0}};
  Pool pool(s, 2);
  for (int i = 0; i < 3; ++i)
    s.submit(static_cast<std::uint64_t>(i + 1),
             std::make_unique<BusyTask>(100000, 200us, &done[i]));
  while (done[0] + done[1] + done[2] < 3000) std::this_thread::sleep_for(1ms);
  const double a = static_cast<double>(done[0]), b = static_cast<double>(done[1]),
               c = static_cast<double>(done[2]);
  const double mean = (a + b + c) / 3;
  // Wide: a slice is charged its wall time, and a loaded machine preempts workers mid-slice.
  for (double x : {a, b, c}) EXPECT_NEAR(x / mean, 1.0, 0.4) << a << " " << b << " " << c;
  for (std::uint64_t i = 1; i <= 3; ++i) s.end_session(i, nullptr);
  ASSERT_TRUE(pool.wait(3));
}

TEST(Scheduler, ASessionsTasksRunInOrder) {
  Scheduler s(2, 100us, 200us);
  std::vector<int> order;
  std::mutex m;
  class Tagged : public Task {
   public:
    Tagged(int tag, std::vector<int>* order, std::mutex* m) : tag_(tag), order_(order), m_(m) {}
    int phases() const override { return 2; }
    std::size_t phase_items(int) override { return 8; }
    void run(int p, std::size_t, std::size_t) override {
      burn(50us);
      std::lock_guard<std::mutex> lock(*m_);
      order_->push_back(tag_ * 10 + p);
    }
    void finish() override {  // slow, so that a next task overlapping it would show
      burn(300us);
      std::lock_guard<std::mutex> lock(*m_);
      order_->push_back(tag_ * 10 + 9);
    }
    int tag_;
    std::vector<int>* order_;
    std::mutex* m_;
  };
  Pool pool(s, 2);
  for (int i = 0; i < 5; ++i) s.submit(7, std::make_unique<Tagged>(i, &order, &m));
  ASSERT_TRUE(pool.wait(5));
  // Each task's phase 0 before its phase 1 before its finish(), and every task before the next.
  ASSERT_FALSE(order.empty());
  for (std::size_t k = 1; k < order.size(); ++k) EXPECT_LE(order[k - 1], order[k]) << k;
}

TEST(Scheduler, EndSessionStopsTheRunningTaskAtASliceBoundaryAndRunsTheLastOne) {
  Scheduler s(1, 100us, 500us);
  std::atomic<std::size_t> done{0};
  auto running = std::make_unique<BusyTask>(100000, 100us, &done);  // 10 s of work
  BusyTask* r = running.get();
  auto last = std::make_unique<BusyTask>(1, 1us);
  BusyTask* l = last.get();
  Pool pool(s, 1);
  s.submit(3, std::move(running));
  while (done < 10) std::this_thread::sleep_for(1ms);
  s.end_session(3, std::move(last));
  ASSERT_TRUE(pool.wait(2));
  EXPECT_TRUE(r->finished);
  EXPECT_TRUE(r->stopped());
  EXPECT_LT(done.load(), 100000u);
  EXPECT_EQ(l->ran_, std::vector<int>{1});  // the session's last task is not cancelled
  EXPECT_EQ(s.pending(), 0u);
  EXPECT_EQ(s.pending(3), 0u);
}

TEST(Scheduler, ShutdownCancelsEveryTaskButStillFinishesIt) {
  Scheduler s(1, 100us, 500us);
  std::vector<BusyTask*> tasks;
  std::atomic<std::size_t> done{0};
  Pool pool(s, 1);
  for (std::uint64_t i = 1; i <= 4; ++i) {
    auto t = std::make_unique<BusyTask>(100000, 100us, &done);
    tasks.push_back(t.get());
    s.submit(i, std::move(t));
  }
  while (done < 5) std::this_thread::sleep_for(1ms);
  s.shutdown();
  ASSERT_TRUE(pool.wait(4));
  for (BusyTask* t : tasks) {
    EXPECT_TRUE(t->finished);
    EXPECT_TRUE(t->stopped());
  }
}

TEST(Scheduler, TheDeadlineCountsWorkerTime) {
  Scheduler s(1, 100us, 500us);
  Pool pool(s, 1);
  auto t = std::make_unique<BusyTask>(100000, 100us);
  t->deadline = 20ms;
  BusyTask* raw = t.get();
  s.submit(1, std::move(t));
  ASSERT_TRUE(pool.wait(1));
  EXPECT_TRUE(raw->stopped());
  EXPECT_GE(raw->worker_time(), 20ms);
  std::size_t ran = 0;
  for (int x : raw->ran_) ran += static_cast<std::size_t>(x);
  EXPECT_GT(ran, 20u);    // 20 ms of 100 us items: about 200 ran
  EXPECT_LT(ran, 5000u);  // and it stopped long before the 10 s of work
}

TEST(Scheduler, TheErrorOfTheLowestItemWinsWhateverTheSlicing) {
  class Failing : public Task {
   public:
    int phases() const override { return 1; }
    std::size_t phase_items(int) override { return 64; }
    void run(int, std::size_t b, std::size_t e) override {
      for (std::size_t i = b; i < e; ++i) {
        if (i % 16 == 5) throw std::invalid_argument("item " + std::to_string(i));
      }
    }
    void finish() override {
      try {
        std::rethrow_exception(error());
      } catch (const std::invalid_argument& e) {
        message = e.what();
      }
    }
    std::string message;
  };
  for (int threads : {1, 2}) {
    Scheduler s(threads, 100us, 1ns);  // one item per slice
    Pool pool(s, threads);
    auto t = std::make_unique<Failing>();
    Failing* f = t.get();
    s.submit(1, std::move(t));
    ASSERT_TRUE(pool.wait(1));
    EXPECT_EQ(f->message, "item 5");
  }
}

}  // namespace
}  // namespace wheelgait::server
