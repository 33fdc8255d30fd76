#include "scheduler.h"

#include <algorithm>
#include <cassert>
#include <stdexcept>
#include <thread>

namespace wheelgait::server {
namespace {

using SteadyClock = std::chrono::steady_clock;

// The start of the slice the calling worker is running (for Task::stop_reason).
thread_local SteadyClock::time_point t_slice_start{};
thread_local const Task* t_slice_task = nullptr;

// An idle worker spins this many pause instructions, then yields this many times (tens of µs
// in all, as ThreadPool), before it sleeps.
constexpr int kSpin = 1000;
constexpr int kYield = 100;

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

long long ns_since(SteadyClock::time_point t0) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(SteadyClock::now() - t0).count();
}

}  // namespace

Task::Stop Task::stop_reason() const {
  if (cancelled_.load(std::memory_order_relaxed)) return Stop::kCancelled;
  if (deadline.count() > 0) {
    long long used = worker_ns_.load(std::memory_order_relaxed);
    if (t_slice_task == this) used += ns_since(t_slice_start);
    if (used >= deadline.count()) return Stop::kDeadline;
  }
  return Stop::kNone;
}

Scheduler::Scheduler(int threads, std::chrono::nanoseconds quantum, std::chrono::nanoseconds slice)
    : threads_(threads), quantum_ns_(quantum.count()), slice_ns_(slice.count()) {
  if (threads < 1) throw std::invalid_argument("scheduler threads must be >= 1");
  if (quantum_ns_ <= 0 || slice_ns_ <= 0)
    throw std::invalid_argument("scheduler quantum and slice must be > 0");
}

Scheduler::~Scheduler() { stop(); }

void Scheduler::begin_task(Task* t) {
  t->phase_ = 0;
  t->items_ = t->phases() > 0 ? t->phase_items(0) : 0;
  t->next_ = t->done_ = 0;
  t->ns_per_item_ = 0;
  // An empty phase is skipped; a task with nothing to run still gets one (empty) claim, so
  // that a worker runs its finish().
  while (t->items_ == 0 && t->phase_ + 1 < t->phases()) t->items_ = t->phase_items(++t->phase_);
}

bool Scheduler::advance(Task* t) {
  if (t->error_ || t->stopped()) return false;
  while (t->phase_ + 1 < t->phases()) {
    t->items_ = t->phase_items(++t->phase_);
    t->next_ = t->done_ = 0;
    t->ns_per_item_ = 0;
    if (t->items_ > 0) return true;
  }
  return false;
}

void Scheduler::submit(std::uint64_t session, std::unique_ptr<Task> task) {
  bool wake_express = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (shutdown_) task->cancelled_ = true;
    Account& a = accounts_[session];
    a.session = session;
    a.tasks.push_back(std::move(task));
    ++pending_;
    if (a.tasks.size() == 1) begin_task(a.tasks.front().get());
    if (!a.in_ring) join_ring(&a);
    ++generation_;
    wake_express = busy_ >= threads_ && a.vtime < vclock_;
  }
  work_.notify_one();
  if (wake_express) express_.notify_one();
}

void Scheduler::end_session(std::uint64_t session, std::unique_ptr<Task> last) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = accounts_.find(session);
    if (it != accounts_.end()) {
      for (auto& t : it->second.tasks) t->cancelled_ = true;
    }
    if (!last) {
      if (it != accounts_.end() && it->second.tasks.empty()) accounts_.erase(it);
      if (it != accounts_.end() && !it->second.tasks.empty()) it->second.ended = true;
      return;
    }
    if (shutdown_) last->cancelled_ = true;
    Account& a = accounts_[session];
    a.session = session;
    a.ended = true;
    a.tasks.push_back(std::move(last));
    ++pending_;
    if (a.tasks.size() == 1) begin_task(a.tasks.front().get());
    if (!a.in_ring) join_ring(&a);
    ++generation_;
  }
  work_.notify_all();
  express_.notify_all();
}

void Scheduler::shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    shutdown_ = true;
    for (auto& [id, a] : accounts_) {
      for (auto& t : a.tasks) t->cancelled_ = true;
    }
    ++generation_;
  }
  work_.notify_all();
  express_.notify_all();
}

void Scheduler::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    ++generation_;
  }
  work_.notify_all();
  express_.notify_all();
}

std::size_t Scheduler::pending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return pending_;
}

std::size_t Scheduler::pending(std::uint64_t session) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = accounts_.find(session);
  return it == accounts_.end() ? 0 : it->second.tasks.size();
}

void Scheduler::join_ring(Account* a) {
  a->in_ring = true;
  // Placed at most `quantum` behind the least served session with work (its lag is bounded:
  // idle time earns no credit), and never ahead of its own worker time (its debt is kept).
  a->vtime = std::max(a->vtime, vclock_ - quantum_ns_);
  ring_.push_back(a);
}

void Scheduler::leave_ring(Account* a) {
  const auto it = std::find(ring_.begin(), ring_.end(), a);
  assert(it != ring_.end());
  ring_.erase(it);
  a->in_ring = false;
}

bool Scheduler::claimable(const Account& a) const {
  if (a.tasks.empty()) return false;
  const Task& t = *a.tasks.front();
  return t.next_ < t.items_ || (t.items_ == 0 && t.running_ == 0 && t.next_ == 0);
}

void Scheduler::claim(Account* a, Slice* s) {
  Task* t = a->tasks.front().get();
  const std::size_t remaining = t->items_ - t->next_;
  std::size_t k = 1;
  if (t->ns_per_item_ > 0) {
    k = static_cast<std::size_t>(std::max(1.0, static_cast<double>(slice_ns_) / t->ns_per_item_));
  }
  const std::size_t share =
      (remaining + static_cast<std::size_t>(threads_) - 1) / static_cast<std::size_t>(threads_);
  k = std::min({k, std::max<std::size_t>(share, 1), std::max<std::size_t>(remaining, 1)});
  s->account = a;
  s->task = t;
  s->begin = t->next_;
  s->end = t->items_ == 0 ? 0 : t->next_ + k;
  t->next_ = t->items_ == 0 ? 1 : s->end;  // an empty task is claimed once
  // Charged as predicted now (a slice of unknown cost as a whole slice), corrected at its end:
  // a second worker looking meanwhile sees the session's running work.
  s->predicted =
      t->ns_per_item_ > 0
          ? static_cast<long long>(t->ns_per_item_ * static_cast<double>(s->end - s->begin))
          : slice_ns_;
  a->vtime += s->predicted;
  ++t->running_;
}

bool Scheduler::pick(Slice* s) {
  // The claimable session with the least worker time (the first of equals in ring order).
  Account* best = nullptr;
  for (Account* a : ring_) {
    if (claimable(*a) && (!best || a->vtime < best->vtime)) best = a;
  }
  if (!best) return false;
  vclock_ = std::max(vclock_, best->vtime);
  claim(best, s);
  return true;
}

bool Scheduler::pick_express(Slice* s) {
  // Only a session behind every backlogged one (it joined with a lag it has not used up): an
  // ordinary client's short request, never a backlogged session's slice.
  Account* best = nullptr;
  for (Account* a : ring_) {
    if (a->vtime < vclock_ && claimable(*a) && (!best || a->vtime < best->vtime)) best = a;
  }
  if (!best) return false;
  claim(best, s);
  return true;
}

std::unique_ptr<Task> Scheduler::serve(Lane lane) {
  const bool express = lane == Lane::kExpress;
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    if (stop_) return nullptr;
    Slice s;
    if (express) {
      if (!pick_express(&s)) {
        // Woken by submit() when every worker is busy; no spinning (it would take a core the
        // busy workers need).
        const long seen = generation_.load(std::memory_order_relaxed);
        express_.wait(lock, [&] { return stop_ || generation_.load() != seen; });
        continue;
      }
    } else if (!pick(&s)) {
      // Nothing to claim: spin briefly for the next slice (a phase of the task running on
      // another worker may end in microseconds), then sleep.
      const long seen = generation_.load(std::memory_order_relaxed);
      lock.unlock();
      const auto changed = [&] { return generation_.load(std::memory_order_acquire) != seen; };
      bool woke = false;
      for (int i = 0; i < kSpin && !(woke = changed()); ++i) cpu_relax();
      for (int i = 0; i < kYield && !woke; ++i) {
        std::this_thread::yield();
        woke = changed();
      }
      lock.lock();
      if (!woke) work_.wait(lock, [&] { return stop_ || changed(); });
      continue;
    }
    Task* t = s.task;
    const bool more = ring_.size() > 1 || t->next_ < t->items_;
    const bool skip = t->error_ || (t->interruptible(t->phase_) &&
                                    (t->stopped() || t->stop_reason() != Task::Stop::kNone));
    if (skip) {  // the rest of the phase is skipped at once
      t->mark_stopped();
      if (t->items_ > 0) s.end = t->next_ = t->items_;
    } else if (s.end > s.begin) {
      t->began_ = true;
    }
    const int phase = t->phase_;
    if (more) ++generation_;
    if (!express) ++busy_;
    lock.unlock();
    if (more) work_.notify_one();
    const auto t0 = SteadyClock::now();
    std::exception_ptr error;
    if (!skip && s.end > s.begin) {
      t_slice_start = t0;
      t_slice_task = t;
      try {
        t->run(phase, s.begin, s.end);
      } catch (...) {
        error = std::current_exception();
      }
      t_slice_task = nullptr;
    }
    const long long elapsed = ns_since(t0);
    lock.lock();
    if (!express) --busy_;
    ++stats_.slices;
    if (express) ++stats_.express_slices;
    Account* a = s.account;
    a->vtime += elapsed - s.predicted;
    t->worker_ns_.fetch_add(elapsed, std::memory_order_relaxed);
    if (!skip && s.end > s.begin) {
      t->ns_per_item_ = static_cast<double>(elapsed) / static_cast<double>(s.end - s.begin);
    }
    if (error && (!t->error_ || s.begin < t->error_begin_)) {
      t->error_ = error;
      t->error_begin_ = s.begin;
    }
    --t->running_;
    t->done_ += s.end - s.begin;
    if (t->running_ > 0 || t->done_ < t->items_) continue;
    if (advance(t)) {
      ++generation_;
      work_.notify_all();
      continue;
    }
    // Every item has run: finish() (nothing of the task is claimable meanwhile), then the
    // session's next task becomes current, so that it never overlaps this one's finish().
    lock.unlock();
    try {
      t->finish();
    } catch (...) {
    }
    lock.lock();
    assert(a->tasks.front().get() == t);
    std::unique_ptr<Task> done = std::move(a->tasks.front());
    a->tasks.pop_front();
    --pending_;
    if (!a->tasks.empty()) {
      begin_task(a->tasks.front().get());
      ++generation_;
      work_.notify_one();
    } else {
      leave_ring(a);
      if (a->ended) accounts_.erase(a->session);
    }
    lock.unlock();
    ++stats_.tasks;
    return done;
  }
}

void Scheduler::run_inline(Task* t) {
  const auto t0 = SteadyClock::now();
  t_slice_start = t0;
  t_slice_task = t;
  for (int p = 0; p < t->phases(); ++p) {
    t->phase_ = p;
    const std::size_t n = t->phase_items(p);
    if (n == 0) continue;
    if (t->interruptible(p) && t->stop_reason() != Task::Stop::kNone) {
      t->mark_stopped();
      break;
    }
    t->began_ = true;
    try {
      t->run(p, 0, n);
    } catch (...) {
      t->error_ = std::current_exception();
      break;
    }
    if (t->stopped()) break;
  }
  t_slice_task = nullptr;
  t->worker_ns_ = ns_since(t0);
  try {
    t->finish();
  } catch (...) {
  }
}

}  // namespace wheelgait::server
