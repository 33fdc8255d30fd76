#include "dispatch.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <new>
#include <stdexcept>

#include "codec.h"
#include "logging.h"
#include "status.h"
#include "wheelgait/analysis.h"
#include "wheelgait/vector_env.h"

namespace wheelgait::server {

struct Dispatcher::Entry {
  std::unique_ptr<VectorEnvironment> env;
  VectorStepResult buffer;
  bool full_info = true;
};

Dispatcher::Dispatcher(const ServerOptions& options, const std::atomic<bool>* cancel,
                       std::atomic<long>* started)
    : options_(options),
      cancel_(cancel),
      started_(started),
      mac_(std::make_unique<StateMac>(options.state_mac_key.empty() ? StateMac::random_key()
                                                                    : options.state_mac_key)) {}

Dispatcher::~Dispatcher() = default;

std::vector<std::string> Dispatcher::capabilities() {
  return {"env",
          "state",
          "retry",
          "autoreset.next_step",
          "autoreset.same_step",
          "autoreset.disabled",
          "analysis.fixed_point",
          "analysis.multipliers",
          "analysis.sweep"};
}

std::shared_ptr<Dispatcher::Entry> Dispatcher::find(std::uint64_t handle) const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = envs_.find(handle);
  if (it == envs_.end()) {
    throw StatusError(v1::STATUS_CODE_NOT_FOUND, "unknown handle " + std::to_string(handle));
  }
  return it->second;
}

void Dispatcher::add(std::uint64_t handle, std::shared_ptr<Entry> entry) {
  std::lock_guard<std::mutex> lock(mutex_);
  envs_[handle] = std::move(entry);
}

void Dispatcher::close(std::uint64_t handle) {
  std::shared_ptr<Entry> gone;  // freed outside the lock
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = envs_.find(handle);
  if (it == envs_.end()) return;
  gone = std::move(it->second);
  envs_.erase(it);
}

std::size_t Dispatcher::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return envs_.size();
}

/// One request as phases of items (see Dispatcher::plan). Phase 0 is always one item that
/// checks the request and finds its handle; the last step of every request is finish().
class Dispatcher::RequestTask : public Task {
 public:
  RequestTask(Dispatcher* d, Job* j) : d_(d), q_(j->request) {
    job = j;
    deadline = std::chrono::milliseconds(d->options_.limits.request_deadline_ms);
    r_.set_request_id(q_.request_id());
    r_.set_session(q_.session());
    r_.set_sequence(q_.sequence());
  }
  int phases() const override { return 1 + static_cast<int>(items_.size()); }
  std::size_t phase_items(int p) override {
    return p == 0 ? 1 : items_[static_cast<std::size_t>(p - 1)]();
  }
  void run(int p, std::size_t begin, std::size_t end) override {
    if (p == 0) {
      const Stop w = why();  // queued when the server stopped or the session ended
      if (w != Stop::kNone) throw_stopped(w);
      if (d_->started_) d_->started_->fetch_add(1, std::memory_order_release);
      prepare();
      return;
    }
    runs_[static_cast<std::size_t>(p - 1)](begin, end);
  }
  void finish() override;
  bool interruptible(int p) const override {
    return p == 0 || stoppable_[static_cast<std::size_t>(p - 1)];
  }

  /// Cancelled (EndSession, shutdown) or past the deadline.
  Stop why() const {
    if (d_->cancel_ && d_->cancel_->load(std::memory_order_relaxed)) return Stop::kCancelled;
    return stop_reason();
  }
  [[noreturn]] void throw_stopped(Stop why) const {
    if (why == Stop::kCancelled) {
      throw StatusError(v1::STATUS_CODE_UNAVAILABLE,
                        began() ? "the server is shutting down or the session ended; the "
                                  "request changed nothing"
                                : "the server is shutting down or the session ended; the "
                                  "request was not started");
    }
    throw StatusError(v1::STATUS_CODE_DEADLINE_EXCEEDED,
                      "the request exceeded the deadline of " +
                          std::to_string(d_->options_.limits.request_deadline_ms) +
                          " ms (ServerLimits.request_deadline_ms) and changed nothing");
  }
  std::function<void()> interrupt() const {
    return [this] {
      const Stop w = why();
      if (w != Stop::kNone) throw_stopped(w);
    };
  }

 private:
  void prepare();
  void phase(std::function<std::size_t()> items, std::function<void(std::size_t, std::size_t)> run,
             bool stoppable = true) {
    items_.push_back(std::move(items));
    runs_.push_back(std::move(run));
    stoppable_.push_back(stoppable);
  }
  void create(const v1::CreateRequest& m);
  void reset(const v1::ResetRequest& m);
  void step(const v1::StepRequest& m);
  void get_state(const v1::GetStateRequest& m);
  void set_state(const v1::SetStateRequest& m);
  void solve(const v1::FixedPointRequest& m);  // the phases of a Newton solve into orbit_
  void fixed_point(const v1::FixedPointRequest& m);
  void multipliers(const v1::MultipliersRequest& m);
  void sweep(const v1::SweepRequest& m);

  Dispatcher* d_;
  const v1::Request& q_;
  v1::Response r_;
  std::vector<std::function<std::size_t()>> items_;
  std::vector<std::function<void(std::size_t, std::size_t)>> runs_;
  std::vector<bool> stoppable_;
  std::function<void()> encode_;  // after the phases: fills r_'s payload
  // Request state across phases.
  std::shared_ptr<Entry> entry_;
  bool stepping_ = false;  // a step was begun: end_step must be called
  codec::ResetArgs reset_args_;
  std::vector<std::string> blobs_;
  std::vector<std::string_view> views_;
  std::vector<std::uint64_t> sums_;
  std::unique_ptr<ReturnMap> map_;
  std::unique_ptr<OrbitSolve> solve_;
  Orbit orbit_;
  SweepGrid grid_;
  std::vector<SweepPoint> points_;
};

void Dispatcher::RequestTask::prepare() {
  switch (q_.payload_case()) {
    case v1::Request::kCreate:
      return create(q_.create());
    case v1::Request::kReset:
      return reset(q_.reset());
    case v1::Request::kStep:
      return step(q_.step());
    case v1::Request::kGetState:
      return get_state(q_.get_state());
    case v1::Request::kSetState:
      return set_state(q_.set_state());
    case v1::Request::kClose:
      d_->find(q_.close().handle());
      d_->close(q_.close().handle());
      encode_ = [this] { r_.mutable_close(); };
      return;
    case v1::Request::kFixedPoint:
      return fixed_point(q_.fixed_point());
    case v1::Request::kMultipliers:
      return multipliers(q_.multipliers());
    case v1::Request::kSweep:
      return sweep(q_.sweep());
    default:
      throw StatusError(v1::STATUS_CODE_UNIMPLEMENTED, "unknown or missing request payload");
  }
}

void Dispatcher::RequestTask::finish() {
  try {
    try {
      if (error()) std::rethrow_exception(error());
      const Stop w = stopped() ? why() : Stop::kNone;
      if (stopped()) throw_stopped(w == Stop::kNone ? Stop::kDeadline : w);
      if (stepping_) {
        stepping_ = false;
        entry_->env->end_step(false);
      }
      if (encode_) encode_();
    } catch (...) {
      if (stepping_) entry_->env->end_step(true);  // the step changes nothing
      throw;
    }
  } catch (const StatusError& e) {
    set_error(&r_, e.code(), e.what());
  } catch (const std::invalid_argument& e) {
    set_error(&r_, v1::STATUS_CODE_INVALID_ARGUMENT, e.what());
  } catch (const std::out_of_range& e) {
    set_error(&r_, v1::STATUS_CODE_INVALID_ARGUMENT, e.what());
  } catch (const std::logic_error& e) {
    set_error(&r_, v1::STATUS_CODE_FAILED_PRECONDITION, e.what());
  } catch (const std::bad_alloc&) {
    set_error(&r_, v1::STATUS_CODE_RESOURCE_EXHAUSTED, "out of memory serving the request");
  } catch (const std::exception& e) {
    Log(LogLevel::kError) << "internal error: " << e.what();
    set_error(&r_, v1::STATUS_CODE_INTERNAL, std::string("internal error: ") + e.what());
  } catch (...) {
    set_error(&r_, v1::STATUS_CODE_INTERNAL, "internal error: unknown exception");
  }
  // Drop the request's memory (a large batch's) before the reply goes to the router.
  entry_.reset();
  points_ = {};
  blobs_ = {};
  views_ = {};
  job->ok = !r_.has_error();
  job->reply = r_.SerializeAsString();
  job->busy_ns = worker_time().count();
}

void Dispatcher::RequestTask::create(const v1::CreateRequest& m) {
  const ServerOptions& o = d_->options_;
  if (m.num_envs() < 1) {
    throw StatusError(v1::STATUS_CODE_INVALID_ARGUMENT, "num_envs = 0: must be >= 1");
  }
  if (m.num_envs() > o.limits.max_batch_size) {  // a limit, like every other one
    throw StatusError(v1::STATUS_CODE_RESOURCE_EXHAUSTED,
                      "num_envs = " + std::to_string(m.num_envs()) +
                          " exceeds the server's max_batch_size of " +
                          std::to_string(o.limits.max_batch_size));
  }
  const EnvConfig config = codec::decode(m.config(), m.action_mode());
  const AutoresetMode autoreset = codec::decode(m.autoreset_mode());
  auto entry = std::make_shared<Entry>();
  // No threads of its own: the pool's workers step it in slices.
  entry->env = std::make_unique<VectorEnvironment>(config, m.num_envs(), autoreset, 1);
  v1::CreateResponse* out = r_.mutable_create();
  out->set_handle(job->new_handle);
  out->set_num_envs(m.num_envs());
  codec::encode(entry->env->observation_spec(), "observation", out->mutable_observation_spec());
  codec::encode(entry->env->action_spec(), "action", out->mutable_action_spec());
  codec::encode_reward_spec(out->mutable_reward_spec());
  out->set_discount(1.0);
  codec::encode(config, out->mutable_config());
  out->set_action_mode(codec::encode(config.mode));
  out->set_autoreset_mode(codec::encode(autoreset));
  switch (m.info_detail()) {
    case v1::INFO_DETAIL_UNSPECIFIED:
    case v1::INFO_DETAIL_FULL:
      entry->full_info = true;
      break;
    case v1::INFO_DETAIL_EVENTS:
      entry->full_info = false;
      break;
    default:
      throw StatusError(v1::STATUS_CODE_INVALID_ARGUMENT,
                        "info_detail = " + std::to_string(m.info_detail()) + ": unknown");
  }
  out->set_info_detail(entry->full_info ? v1::INFO_DETAIL_FULL : v1::INFO_DETAIL_EVENTS);
  d_->add(job->new_handle, std::move(entry));
}

void Dispatcher::RequestTask::reset(const v1::ResetRequest& m) {
  entry_ = d_->find(m.handle());
  Entry& e = *entry_;
  reset_args_ = codec::decode(m, e.env->num_envs());
  e.env->begin_reset(reset_args_.seeds, reset_args_.options, reset_args_.mask, &e.buffer);
  phase([&e] { return e.env->num_envs(); },
        [&e](std::size_t b, std::size_t end) { e.env->reset_range(b, end); },
        /*stoppable=*/false);  // a reset is not undone: once begun it completes
  encode_ = [this, &e] {
    codec::encode_reset(e.buffer, e.full_info, r_.mutable_reset(), e.env.get());
  };
}

void Dispatcher::RequestTask::step(const v1::StepRequest& m) {
  entry_ = d_->find(m.handle());
  Entry& e = *entry_;
  codec::check_action_count(m, e.env->num_envs(), e.env->action_size());
  e.env->begin_step(m.actions().data(), static_cast<std::size_t>(m.actions_size()), &e.buffer,
                    codec::decode_ticks(m), /*undoable=*/true);
  stepping_ = true;
  // Each slice encodes the sub-environments it stepped into the sized reply, so that the encoding
  // is shared by the workers and done while the results are in cache; finish() only serializes.
  const bool same_step = e.env->autoreset_mode() == AutoresetMode::kSameStep;
  v1::StepResponse* reply = r_.mutable_step();
  codec::begin_step_reply(e.env->num_envs(), e.env->observation_size(), same_step, e.full_info,
                          /*params=*/true, reply);
  phase([&e] { return e.env->num_envs(); },
        [this, &e, same_step, reply](std::size_t b, std::size_t end) {
          if (!e.env->step_range(b, end, [this] { return why() != Stop::kNone; })) {
            mark_stopped();
            return;
          }
          codec::encode_step_range(e.buffer, b, end, same_step, e.full_info, e.env.get(), reply);
        });
  encode_ = [&e, reply] { codec::end_step_reply(e.buffer, reply); };
}

void Dispatcher::RequestTask::get_state(const v1::GetStateRequest& m) {
  entry_ = d_->find(m.handle());
  Entry& e = *entry_;
  const std::size_t n = e.env->num_envs();
  blobs_.resize(n);
  sums_.resize(n);
  phase([n] { return n; },
        [this, &e](std::size_t b, std::size_t end) {
          for (std::size_t i = b; i < end; ++i) {
            blobs_[i] = d_->mac_->seal(e.env->get_state(i));
            sums_[i] = e.env->env(i).state_checksum();
          }
        });
  encode_ = [this] {
    v1::GetStateResponse* out = r_.mutable_get_state();
    for (std::size_t i = 0; i < blobs_.size(); ++i) {
      out->add_states(std::move(blobs_[i]));
      out->add_checksums(sums_[i]);
    }
  };
}

void Dispatcher::RequestTask::set_state(const v1::SetStateRequest& m) {
  entry_ = d_->find(m.handle());
  Entry& e = *entry_;
  const std::size_t n = e.env->num_envs();
  if (static_cast<std::size_t>(m.states_size()) != n) {
    throw StatusError(v1::STATUS_CODE_INVALID_ARGUMENT,
                      "states has " + std::to_string(m.states_size()) +
                          " blobs; expected one per sub-environment (" + std::to_string(n) + ")");
  }
  // Every MAC first (a forged or foreign blob never reaches an environment), then every blob on
  // a probe, then all are committed: all or nothing.
  views_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::string& sealed = m.states(static_cast<int>(i));
    try {
      views_[i] = d_->mac_->open(sealed);
    } catch (const std::invalid_argument& ex) {
      throw StatusError(v1::STATUS_CODE_INVALID_ARGUMENT,
                        "states[" + std::to_string(i) + "]: " + ex.what());
    }
  }
  phase([n] { return n; },
        [this, &e](std::size_t b, std::size_t end) {
          for (std::size_t i = b; i < end; ++i) {
            try {
              e.env->check_state(i, views_[i]);
            } catch (const std::invalid_argument& ex) {
              throw StatusError(v1::STATUS_CODE_INVALID_ARGUMENT,
                                std::string("states: ") + ex.what());
            }
          }
        });
  // Committing cannot fail once every blob passed: it is never stopped half way.
  sums_.resize(n);
  phase([n] { return n; },
        [this, &e](std::size_t b, std::size_t end) {
          for (std::size_t i = b; i < end; ++i) {
            e.env->set_state(i, views_[i]);
            sums_[i] = e.env->env(i).state_checksum();
          }
        },
        /*stoppable=*/false);
  encode_ = [this] {
    for (std::uint64_t c : sums_) r_.mutable_set_state()->add_checksums(c);
  };
}

void Dispatcher::RequestTask::solve(const v1::FixedPointRequest& m) {
  const Parameters p = codec::decode(m.parameters());
  const SimulationOptions sim = codec::decode(m.simulation(), SimulationOptions{});
  const NewtonOptions newton = codec::decode(m.newton());
  p.validate();
  map_ = std::make_unique<ReturnMap>(Model(p), sim);
  map_->set_interrupt(interrupt());  // every stride checks the deadline and cancellation
  const int period = m.period() == 0 ? 1 : static_cast<int>(m.period());
  if (period > 16) throw std::invalid_argument("period = " + std::to_string(period) + ": max 16");
  if (m.solve_t_set()) {
    solve_ = std::make_unique<OrbitSolve>(OrbitSolve::tset(
        *map_, m.dtheta_minus(), m.t_set() > 0 ? m.t_set() : p.T_set, period, newton));
  } else {
    if (m.guess_size() != 3) {
      throw std::invalid_argument("guess has " + std::to_string(m.guess_size()) +
                                  " values; expected 3 (theta1, dtheta1, dtheta2)");
    }
    const SectionState guess(m.guess(0), m.guess(1), m.guess(2));
    solve_ = std::make_unique<OrbitSolve>(
        OrbitSolve::state(*map_, guess, m.t_set() > 0 ? m.t_set() : p.T_set, period, newton));
  }
  // One slice per unit of the solve: the start, then each Newton iteration (at most
  // max_iterations); the phases after the solve has stopped are empty and skipped.
  for (int k = 0; k <= newton.max_iterations; ++k) {
    phase([this] { return solve_->done() ? std::size_t{0} : std::size_t{1}; },
          [this](std::size_t, std::size_t) { solve_->iterate(); });
  }
  phase([] { return std::size_t{1}; },
        [this](std::size_t, std::size_t) { orbit_ = solve_->take(); });
}

void Dispatcher::RequestTask::fixed_point(const v1::FixedPointRequest& m) {
  solve(m);
  encode_ = [this] { codec::encode(orbit_, r_.mutable_fixed_point()); };
}

void Dispatcher::RequestTask::multipliers(const v1::MultipliersRequest& m) {
  solve(m.orbit());
  const double fd_step = m.fd_step() > 0 ? m.fd_step() : 1e-6;
  auto* out = r_.mutable_multipliers();
  // The multipliers of the converged orbit on the solve's map: one slice.
  phase([] { return std::size_t{1}; },
        [this, out, fd_step](std::size_t, std::size_t) {
          codec::encode(orbit_, out->mutable_orbit());
          if (!orbit_.converged()) {
            throw StatusError(v1::STATUS_CODE_FAILED_PRECONDITION,
                              "the orbit did not converge: " + orbit_.report.message);
          }
          try {
            codec::encode(orbit_multipliers(*map_, orbit_, fd_step), out);
          } catch (const StatusError&) {
            throw;  // the deadline or shutdown
          } catch (const std::runtime_error& e) {
            throw StatusError(v1::STATUS_CODE_FAILED_PRECONDITION, e.what());
          }
        });
}

void Dispatcher::RequestTask::sweep(const v1::SweepRequest& m) {
  // The size first: decoding validates the axes point by point.
  const std::uint64_t points = static_cast<std::uint64_t>(std::max(0, m.dtheta1_first().n())) *
                               static_cast<std::uint64_t>(std::max(0, m.t_set().n()));
  if (points > d_->options_.limits.max_sweep_points) {
    throw StatusError(v1::STATUS_CODE_RESOURCE_EXHAUSTED,
                      "sweep of " + std::to_string(points) + " points exceeds the limit of " +
                          std::to_string(d_->options_.limits.max_sweep_points));
  }
  grid_ = codec::decode(m);
  grid_.validate();
  const Parameters p = codec::decode(m.parameters());
  p.validate();
  map_ = std::make_unique<ReturnMap>(Model(p), codec::decode(m.simulation(), SimulationOptions{}));
  // Every stride checks the deadline and cancellation (a slice stops at its next point).
  map_->set_interrupt(interrupt());
  points_.resize(points);
  phase([this] { return points_.size(); },
        [this](std::size_t b, std::size_t end) {
          sweep_first_return_range(*map_, grid_, b, end, points_.data());
        });
  encode_ = [this] { codec::encode(points_, r_.mutable_sweep()); };
}

std::unique_ptr<Task> Dispatcher::plan(Job* job) {
  if (job->kind == Job::Kind::kCloseHandles) {
    class Close : public Task {
     public:
      Close(Dispatcher* d, Job* j) : d_(d) { job = j; }
      int phases() const override { return 1; }
      std::size_t phase_items(int) override { return job->handles.size(); }
      void run(int, std::size_t b, std::size_t e) override {
        for (std::size_t i = b; i < e; ++i) d_->close(job->handles[i]);
      }
      void finish() override { job->ok = true; }

     private:
      Dispatcher* d_;
    };
    return std::make_unique<Close>(this, job);
  }
  return std::make_unique<RequestTask>(this, job);
}

void Dispatcher::run(Job* job) {
  std::unique_ptr<Task> task = plan(job);
  Scheduler::run_inline(task.get());
}

void Dispatcher::serve(const v1::Request& q, std::uint64_t new_handle, v1::Response* r) {
  Job job;
  job.request = q;
  job.new_handle = new_handle;
  run(&job);
  r->ParseFromString(job.reply);
}

}  // namespace wheelgait::server
