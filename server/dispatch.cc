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
    : mac_(std::make_unique<StateMac>(options.state_mac_key.empty() ? StateMac::random_key()
                                                                    : options.state_mac_key)),
      options_(options),
      cancel_(cancel),
      started_(started) {}

bool Dispatcher::should_stop() const {
  return (cancel_ && cancel_->load(std::memory_order_relaxed)) ||
         std::chrono::steady_clock::now() >= deadline_;
}

void Dispatcher::throw_stopped() const {
  if (cancel_ && cancel_->load(std::memory_order_relaxed)) {
    throw StatusError(v1::STATUS_CODE_UNAVAILABLE,
                      "the server is shutting down; the request changed nothing");
  }
  throw StatusError(v1::STATUS_CODE_DEADLINE_EXCEEDED,
                    "the request exceeded the deadline of " +
                        std::to_string(options_.limits.request_deadline_ms) +
                        " ms (ServerLimits.request_deadline_ms) and changed nothing");
}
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

ThreadPool& Dispatcher::pool() {
  if (!pool_) pool_ = std::make_unique<ThreadPool>(options_.threads);
  return *pool_;
}

Dispatcher::Entry& Dispatcher::find(std::uint64_t handle) {
  auto it = envs_.find(handle);
  if (it == envs_.end()) {
    throw StatusError(v1::STATUS_CODE_NOT_FOUND, "unknown handle " + std::to_string(handle));
  }
  return *it->second;
}

void Dispatcher::close(std::uint64_t handle) { envs_.erase(handle); }

void Dispatcher::run(Job* job) {
  if (job->kind == Job::Kind::kCloseHandles) {
    for (std::uint64_t h : job->handles) close(h);
    return;
  }
  v1::Response response;
  if (cancel_ && cancel_->load(std::memory_order_relaxed)) {  // queued when the server stopped
    response.set_request_id(job->request.request_id());
    response.set_session(job->request.session());
    response.set_sequence(job->request.sequence());
    set_error(&response, v1::STATUS_CODE_UNAVAILABLE,
              "the server is shutting down; the request was not started");
  } else {
    if (started_) started_->fetch_add(1, std::memory_order_release);
    serve(job->request, job->new_handle, &response);
  }
  job->ok = !response.has_error();
  job->reply = response.SerializeAsString();
}

void Dispatcher::serve(const v1::Request& q, std::uint64_t new_handle, v1::Response* r) {
  r->set_request_id(q.request_id());
  r->set_session(q.session());
  r->set_sequence(q.sequence());
  deadline_ = std::chrono::steady_clock::now() +
              std::chrono::milliseconds(options_.limits.request_deadline_ms);
  try {
    switch (q.payload_case()) {
      case v1::Request::kCreate:
        create(q.create(), new_handle, r->mutable_create());
        break;
      case v1::Request::kReset:
        reset(q.reset(), r->mutable_reset());
        break;
      case v1::Request::kStep:
        step(q.step(), r->mutable_step());
        break;
      case v1::Request::kGetState:
        get_state(q.get_state(), r->mutable_get_state());
        break;
      case v1::Request::kSetState:
        set_state(q.set_state(), r->mutable_set_state());
        break;
      case v1::Request::kClose:
        find(q.close().handle());
        close(q.close().handle());
        r->mutable_close();
        break;
      case v1::Request::kFixedPoint:
        fixed_point(q.fixed_point(), r->mutable_fixed_point());
        break;
      case v1::Request::kMultipliers:
        multipliers(q.multipliers(), r->mutable_multipliers());
        break;
      case v1::Request::kSweep:
        sweep(q.sweep(), r->mutable_sweep());
        break;
      default:
        throw StatusError(v1::STATUS_CODE_UNIMPLEMENTED, "unknown or missing request payload");
    }
  } catch (const StatusError& e) {
    set_error(r, e.code(), e.what());
  } catch (const std::invalid_argument& e) {
    set_error(r, v1::STATUS_CODE_INVALID_ARGUMENT, e.what());
  } catch (const std::out_of_range& e) {
    set_error(r, v1::STATUS_CODE_INVALID_ARGUMENT, e.what());
  } catch (const std::logic_error& e) {
    set_error(r, v1::STATUS_CODE_FAILED_PRECONDITION, e.what());
  } catch (const std::bad_alloc&) {
    set_error(r, v1::STATUS_CODE_RESOURCE_EXHAUSTED, "out of memory serving the request");
  } catch (const std::exception& e) {
    Log(LogLevel::kError) << "internal error: " << e.what();
    set_error(r, v1::STATUS_CODE_INTERNAL, std::string("internal error: ") + e.what());
  } catch (...) {
    set_error(r, v1::STATUS_CODE_INTERNAL, "internal error: unknown exception");
  }
}

void Dispatcher::create(const v1::CreateRequest& m, std::uint64_t handle, v1::CreateResponse* out) {
  if (m.num_envs() < 1) {
    throw StatusError(v1::STATUS_CODE_INVALID_ARGUMENT, "num_envs = 0: must be >= 1");
  }
  if (m.num_envs() > options_.limits.max_batch_size) {  // a limit, like every other one
    throw StatusError(v1::STATUS_CODE_RESOURCE_EXHAUSTED,
                      "num_envs = " + std::to_string(m.num_envs()) +
                          " exceeds the server's max_batch_size of " +
                          std::to_string(options_.limits.max_batch_size));
  }
  const EnvConfig config = codec::decode(m.config(), m.action_mode());
  const AutoresetMode autoreset = codec::decode(m.autoreset_mode());
  // Large batches are split over the handle's own pool (the worker thread is one of its threads).
  const int threads = m.num_envs() >= options_.parallel_batch_threshold ? options_.threads : 1;
  auto entry = std::make_unique<Entry>();
  entry->env = std::make_unique<VectorEnvironment>(config, m.num_envs(), autoreset, threads);
  out->set_handle(handle);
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
  envs_.emplace(handle, std::move(entry));
}

void Dispatcher::reset(const v1::ResetRequest& m, v1::ResetResponse* out) {
  Entry& e = find(m.handle());
  const codec::ResetArgs args = codec::decode(m, e.env->num_envs());
  e.env->reset(args.seeds, args.options, args.mask, &e.buffer);
  codec::encode_reset(e.buffer, e.full_info, out, e.env.get());
}

void Dispatcher::step(const v1::StepRequest& m, v1::StepResponse* out) {
  Entry& e = find(m.handle());
  codec::check_action_count(m, e.env->num_envs(), e.env->action_size());
  try {
    e.env->step(m.actions().data(), static_cast<std::size_t>(m.actions_size()), &e.buffer,
                codec::decode_ticks(m), [this] { return should_stop(); });
  } catch (const StepInterrupted&) {
    throw_stopped();
  }
  codec::encode_step(e.buffer, e.env->autoreset_mode() == AutoresetMode::kSameStep, e.full_info,
                     out, e.env.get());
}

void Dispatcher::get_state(const v1::GetStateRequest& m, v1::GetStateResponse* out) {
  Entry& e = find(m.handle());
  for (std::size_t i = 0; i < e.env->num_envs(); ++i) {
    out->add_states(mac_->seal(e.env->get_state(i)));
    out->add_checksums(e.env->env(i).state_checksum());
  }
}

void Dispatcher::set_state(const v1::SetStateRequest& m, v1::SetStateResponse* out) {
  Entry& e = find(m.handle());
  const std::size_t n = e.env->num_envs();
  if (static_cast<std::size_t>(m.states_size()) != n) {
    throw StatusError(v1::STATUS_CODE_INVALID_ARGUMENT,
                      "states has " + std::to_string(m.states_size()) +
                          " blobs; expected one per sub-environment (" + std::to_string(n) + ")");
  }
  // Every MAC first (a forged or foreign blob never reaches an environment), then all or nothing.
  std::vector<std::string_view> blobs(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::string& sealed = m.states(static_cast<int>(i));
    try {
      blobs[i] = mac_->open(sealed);
    } catch (const std::invalid_argument& ex) {
      throw StatusError(v1::STATUS_CODE_INVALID_ARGUMENT,
                        "states[" + std::to_string(i) + "]: " + ex.what());
    }
  }
  try {
    e.env->set_states(blobs);
  } catch (const std::invalid_argument& ex) {
    throw StatusError(v1::STATUS_CODE_INVALID_ARGUMENT, std::string("states: ") + ex.what());
  }
  for (std::size_t j = 0; j < n; ++j) out->add_checksums(e.env->env(j).state_checksum());
}

namespace {

Orbit solve(const v1::FixedPointRequest& m, const std::function<void()>& interrupt) {
  const Parameters p = codec::decode(m.parameters());
  const SimulationOptions sim = codec::decode(m.simulation(), SimulationOptions{});
  const NewtonOptions newton = codec::decode(m.newton());
  p.validate();
  ReturnMap map(Model(p), sim);
  map.set_interrupt(interrupt);
  const int period = m.period() == 0 ? 1 : static_cast<int>(m.period());
  if (period > 16) throw std::invalid_argument("period = " + std::to_string(period) + ": max 16");
  if (m.solve_t_set()) {
    return find_orbit_tset(map, m.dtheta_minus(), m.t_set() > 0 ? m.t_set() : p.T_set, period,
                           newton);
  }
  if (m.guess_size() != 3) {
    throw std::invalid_argument("guess has " + std::to_string(m.guess_size()) +
                                " values; expected 3 (theta1, dtheta1, dtheta2)");
  }
  const SectionState guess(m.guess(0), m.guess(1), m.guess(2));
  return find_orbit(map, guess, m.t_set() > 0 ? m.t_set() : p.T_set, period, newton);
}

}  // namespace

void Dispatcher::fixed_point(const v1::FixedPointRequest& m, v1::FixedPointResponse* out) {
  codec::encode(solve(m,
                      [this] {
                        if (should_stop()) throw_stopped();
                      }),
                out);
}

void Dispatcher::multipliers(const v1::MultipliersRequest& m, v1::MultipliersResponse* out) {
  const auto interrupt = [this] {
    if (should_stop()) throw_stopped();
  };
  const Orbit orbit = solve(m.orbit(), interrupt);
  codec::encode(orbit, out->mutable_orbit());
  if (!orbit.converged()) {
    throw StatusError(v1::STATUS_CODE_FAILED_PRECONDITION,
                      "the orbit did not converge: " + orbit.report.message);
  }
  const Parameters p = codec::decode(m.orbit().parameters());
  const SimulationOptions sim = codec::decode(m.orbit().simulation(), SimulationOptions{});
  ReturnMap map(Model(p), sim);
  map.set_interrupt(interrupt);
  try {
    codec::encode(orbit_multipliers(map, orbit, m.fd_step() > 0 ? m.fd_step() : 1e-6), out);
  } catch (const StatusError&) {
    throw;  // the deadline or shutdown
  } catch (const std::runtime_error& e) {
    throw StatusError(v1::STATUS_CODE_FAILED_PRECONDITION, e.what());
  }
}

void Dispatcher::sweep(const v1::SweepRequest& m, v1::SweepResponse* out) {
  // The size first: decoding validates the axes point by point.
  const std::uint64_t points = static_cast<std::uint64_t>(std::max(0, m.dtheta1_first().n())) *
                               static_cast<std::uint64_t>(std::max(0, m.t_set().n()));
  if (points > options_.limits.max_sweep_points) {
    throw StatusError(v1::STATUS_CODE_RESOURCE_EXHAUSTED,
                      "sweep of " + std::to_string(points) + " points exceeds the limit of " +
                          std::to_string(options_.limits.max_sweep_points));
  }
  const SweepGrid grid = codec::decode(m);
  const Parameters p = codec::decode(m.parameters());
  p.validate();
  ReturnMap map(Model(p), codec::decode(m.simulation(), SimulationOptions{}));
  // Every stride checks the deadline and shutdown (every chunk stops at its next point).
  map.set_interrupt([this] {
    if (should_stop()) throw_stopped();
  });
  const auto progress = [this](std::size_t, std::size_t) {
    if (should_stop()) throw_stopped();
  };
  codec::encode(sweep_first_return(map, grid, pool(), progress), out);
}

}  // namespace wheelgait::server
