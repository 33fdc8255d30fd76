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
  }
  work_.notify_one();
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
}

void Scheduler::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    ++generation_;
  }
  work_.notify_all();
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
  if (a->deficit >= 0) {
    // A session without debt (new, or its requests so far took less than their quanta) joins
    // at the head with one quantum, as a new flow in fq_codel: a short request of an ordinary
    // client is served at the next free worker, not after a round of backlogged sessions.
    a->deficit = quantum_ns_;
    ring_.insert(ring_.begin() + static_cast<std::ptrdiff_t>(head_), a);
    return;
  }
  // In debt: at the tail of the round, just before the head.
  ring_.insert(ring_.begin() + static_cast<std::ptrdiff_t>(head_), a);
  if (ring_.size() > 1) ++head_;
  head_ %= ring_.size();
}

void Scheduler::leave_ring(Account* a) {
  const auto it = std::find(ring_.begin(), ring_.end(), a);
  assert(it != ring_.end());
  const std::size_t i = static_cast<std::size_t>(it - ring_.begin());
  ring_.erase(it);
  if (i < head_) --head_;
  if (ring_.empty() || head_ >= ring_.size()) head_ = 0;
  a->in_ring = false;
  a->deficit = std::min(a->deficit, 0LL);  // debt is kept, credit is not saved up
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
  s->predicted = static_cast<long long>(t->ns_per_item_ * static_cast<double>(s->end - s->begin));
  a->deficit -= s->predicted;
  ++t->running_;
}

bool Scheduler::pick(Slice* s) {
  const std::size_t n = ring_.size();
  if (n == 0) return false;
  for (int round = 0; round < 2; ++round) {
    bool any = false;
    long long least_rounds = -1;
    for (std::size_t j = 0; j < n; ++j) {
      const std::size_t i = (head_ + j) % n;
      Account* a = ring_[i];
      if (!claimable(*a)) continue;
      any = true;
      if (a->deficit > 0) {
        head_ = i;
        claim(a, s);
        return true;
      }
      a->deficit += quantum_ns_;
      const long long rounds = (quantum_ns_ - a->deficit) / quantum_ns_;  // more to get > 0
      if (least_rounds < 0 || rounds < least_rounds) least_rounds = rounds;
    }
    if (!any) return false;
    // The rounds in which no session would get above zero, at once.
    if (least_rounds > 0) {
      for (Account* a : ring_) {
        if (claimable(*a)) a->deficit += least_rounds * quantum_ns_;
      }
    }
  }
  // Not reached: after the catch-up every claimable session's turn comes with a positive deficit.
  for (std::size_t j = 0; j < n; ++j) {
    Account* a = ring_[(head_ + j) % n];
    if (claimable(*a)) {
      claim(a, s);
      return true;
    }
  }
  return false;
}

std::unique_ptr<Task> Scheduler::serve() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    if (stop_) return nullptr;
    Slice s;
    if (!pick(&s)) {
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
    ++stats_.slices;
    Account* a = s.account;
    a->deficit -= elapsed - s.predicted;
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
