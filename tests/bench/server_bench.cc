// Benchmark of the server: round-trip latency (p50, p99) of a step from the C++ client at batch
// 1, 64 and 1024, and environment steps per second through the server against in-process
// stepping of the same VectorEnvironment (the server steps batches >= 64 on 2 threads; the
// in-process baseline uses the same thread count); in tick mode with single- and multi-tick
// steps (protocol 1.1), with the round trips a stride takes.
#include <benchmark/benchmark.h>
#include <dirent.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "../server/server_test_util.h"
#include "codec.h"
#include "server.h"
#include "wheelgait/client/client.h"
#include "wheelgait/vector_env.h"

namespace {

using namespace wheelgait;
constexpr int kThreads = 2;

server::Server& shared_server() {
  static std::unique_ptr<server::Server> s = [] {
    server::ServerOptions o;
    o.bind = "tcp://127.0.0.1:*";
    o.extra_binds.push_back("ipc:///tmp/wheelgait-bench-" + std::to_string(::getpid()) + ".sock");
    o.threads = kThreads;
    o.limits.max_sessions = 4096;  // every benchmark run opens sessions of its own
    o.log_level = "error";
    auto p = std::make_unique<server::Server>(o);
    p->start();
    return p;
  }();
  return *s;
}

/// A raw request on a DEALER socket, framed as the server expects (empty delimiter first).
void send_raw(zmq::socket_t& s, const v1::Request& q) {
  s.send(zmq::message_t(), zmq::send_flags::sndmore);
  s.send(zmq::buffer(q.SerializeAsString()), zmq::send_flags::none);
}

/// The next response on a DEALER socket (its last frame), parsed.
v1::Response receive_raw(zmq::socket_t& s) {
  zmq::message_t frame;
  do {
    (void)s.recv(frame, zmq::recv_flags::none);
  } while (frame.more());
  v1::Response r;
  r.ParseFromArray(frame.data(), static_cast<int>(frame.size()));
  return r;
}

ActionMode mode_of(int64_t m) { return m == 0 ? ActionMode::kTick : ActionMode::kStride; }
double action_of(int64_t m) { return m == 0 ? 0.0 : 1.12842; }

void set_percentiles(benchmark::State& state, std::vector<double>& us) {
  if (us.empty()) return;
  std::sort(us.begin(), us.end());
  state.counters["p50_us"] = us[us.size() / 2];
  state.counters["p99_us"] = us[std::min(us.size() - 1, us.size() * 99 / 100)];
}

/// Args: batch, mode (0 tick, 1 stride), full info (1) or events only (0).
void BM_ServerStep(benchmark::State& state) {
  const auto n = static_cast<std::uint32_t>(state.range(0));
  client::ClientOptions o;
  o.endpoint = shared_server().endpoint();
  o.timeout = std::chrono::milliseconds(60000);
  client::Client c(o);
  c.handshake();
  const auto env = c.create(
      v1::EnvConfig(), n, state.range(1) == 0 ? v1::ACTION_MODE_TICK : v1::ACTION_MODE_STRIDE,
      v1::AUTORESET_MODE_NEXT_STEP, state.range(2) ? v1::INFO_DETAIL_FULL : v1::INFO_DETAIL_EVENTS);
  std::vector<std::uint64_t> seeds(n);
  for (std::uint32_t i = 0; i < n; ++i) seeds[i] = i + 1;
  c.reset(env.handle(), seeds);
  const std::vector<double> actions(n, action_of(state.range(1)));
  std::vector<double> us;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto& r = c.step(env.handle(), actions);
    us.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    benchmark::DoNotOptimize(r.reward_size());
  }
  c.close(env.handle());
  set_percentiles(state, us);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * n);
}

void BM_InProcessStep(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  EnvConfig config;
  config.mode = mode_of(state.range(1));
  VectorEnvironment env(config, n, AutoresetMode::kNextStep, n >= 64 ? kThreads : 1);
  VectorStepResult out;
  std::vector<std::optional<std::uint64_t>> seeds(n);
  for (std::size_t i = 0; i < n; ++i) seeds[i] = i + 1;
  env.reset(seeds, {}, {}, &out);
  const std::vector<double> actions(n, action_of(state.range(1)));
  std::vector<double> us;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    env.step(actions, &out);
    us.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    benchmark::DoNotOptimize(out.rewards.data());
  }
  set_percentiles(state, us);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(n));
}

/// The codec's share: encode a step reply of `batch` sub-environments, serialize it, parse it.
void BM_StepReplyCodec(benchmark::State& state) {
  const auto n = static_cast<std::size_t>(state.range(0));
  EnvConfig config;
  config.mode = mode_of(state.range(1));
  VectorEnvironment env(config, n, AutoresetMode::kNextStep, 1);
  VectorStepResult out;
  env.reset(std::uint64_t{1}, &out);
  env.step(std::vector<double>(n, action_of(state.range(1))), &out);
  std::string bytes;
  v1::Response parsed;
  for (auto _ : state) {
    v1::Response r;
    server::codec::encode_step(out, false, state.range(2) != 0, r.mutable_step());
    r.SerializeToString(&bytes);
    parsed.ParseFromString(bytes);
    benchmark::DoNotOptimize(parsed.step().reward_size());
  }
  state.counters["bytes"] = static_cast<double>(bytes.size());
}
BENCHMARK(BM_StepReplyCodec)
    ->ArgNames({"batch", "stride", "full_info"})
    ->Args({1, 0, 1})
    ->Args({1024, 0, 1})
    ->Args({1024, 0, 0});

/// Server and in-process stepping interleaved step by step (so that load from other processes
/// hits both alike); reports both rates and their ratio. Args: batch, mode, transport (0 loopback
/// TCP, 1 ipc).
void BM_ServerVsInProcess(benchmark::State& state) {
  const auto n = static_cast<std::uint32_t>(state.range(0));
  client::ClientOptions o;
  o.endpoint = shared_server().endpoints()[state.range(2) ? 1 : 0];
  o.timeout = std::chrono::milliseconds(60000);
  client::Client c(o);
  c.handshake();
  const auto env = c.create(v1::EnvConfig(), n,
                            state.range(1) == 0 ? v1::ACTION_MODE_TICK : v1::ACTION_MODE_STRIDE);
  std::vector<std::uint64_t> seeds(n);
  std::vector<std::optional<std::uint64_t>> local_seeds(n);
  for (std::uint32_t i = 0; i < n; ++i) seeds[i] = *(local_seeds[i] = i + 1);
  c.reset(env.handle(), seeds);
  EnvConfig config;
  config.mode = mode_of(state.range(1));
  VectorEnvironment local(config, n, AutoresetMode::kNextStep, n >= 64 ? kThreads : 1);
  VectorStepResult out;
  local.reset(local_seeds, {}, {}, &out);
  const std::vector<double> actions(n, action_of(state.range(1)));
  double server_s = 0, local_s = 0;
  const long long busy0 = shared_server().stats().worker_ns.load();
  for (auto _ : state) {
    auto t0 = std::chrono::steady_clock::now();
    local.step(actions, &out);
    auto t1 = std::chrono::steady_clock::now();
    const auto& r = c.step(env.handle(), actions);
    auto t2 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(r.reward_size());
    local_s += std::chrono::duration<double>(t1 - t0).count();
    server_s += std::chrono::duration<double>(t2 - t1).count();
  }
  c.close(env.handle());
  const double steps = static_cast<double>(state.iterations()) * n;
  state.counters["inproc_steps_per_s"] = steps / local_s;
  state.counters["server_steps_per_s"] = steps / server_s;
  state.counters["server_over_inproc"] = local_s / server_s;
  // The share of the round trip the worker spent serving (stepping, encoding, serializing).
  state.counters["worker_share"] =
      1e-9 * static_cast<double>(shared_server().stats().worker_ns.load() - busy0) / server_s;
}
BENCHMARK(BM_ServerVsInProcess)
    ->ArgNames({"batch", "stride", "ipc"})
    ->Args({1, 0, 0})
    ->Args({64, 0, 0})
    ->Args({1024, 0, 0})
    ->Args({1024, 0, 1})
    ->Args({1, 1, 0})
    ->Args({64, 1, 0})
    ->Args({1024, 1, 0})
    ->UseRealTime()
    ->MinTime(2.0);

/// A bare ZeroMQ DEALER -> ROUTER exchange on loopback TCP of fixed sizes: no protobuf, no worker
/// hop, no work; what any server reached over this transport must pay for a request and its reply.
class BareExchange {
 public:
  BareExchange(std::size_t request_bytes, std::size_t reply_bytes)
      : router_(server_ctx_, zmq::socket_type::router),
        dealer_(client_ctx_, zmq::socket_type::dealer),
        request_(request_bytes, 'q'),
        reply_(reply_bytes, 'r') {
    router_.set(zmq::sockopt::linger, 0);
    router_.bind("tcp://127.0.0.1:*");
    dealer_.set(zmq::sockopt::linger, 0);
    dealer_.connect(router_.get(zmq::sockopt::last_endpoint));
    echo_ = std::thread([this] {
      zmq::pollitem_t item{router_.handle(), 0, ZMQ_POLLIN, 0};
      while (!stop_) {
        if (zmq::poll(&item, 1, std::chrono::milliseconds(20)) == 0) continue;
        zmq::message_t id, body;
        (void)router_.recv(id);
        (void)router_.recv(body);
        router_.send(id, zmq::send_flags::sndmore);
        router_.send(zmq::buffer(reply_), zmq::send_flags::none);
      }
    });
  }
  ~BareExchange() {
    stop_ = true;
    echo_.join();
  }
  void round_trip() {
    dealer_.send(zmq::buffer(request_), zmq::send_flags::none);
    zmq::message_t m;
    (void)dealer_.recv(m);
  }

 private:
  zmq::context_t server_ctx_{1}, client_ctx_{1};
  zmq::socket_t router_, dealer_;
  std::string request_, reply_;
  std::atomic<bool> stop_{false};
  std::thread echo_;
};

/// Protocol 1.1, tick mode: env ticks per second through the server against in-process stepping
/// of the same VectorEnvironment, with single-tick steps (ticks = 1) or multi-tick steps held until
/// the stride ends (ticks = 100000: a step ends at the first stride end). Args: batch, ticks.
///
/// The two alternate in blocks (32 single ticks or 4 multi-tick steps), so that load from other
/// processes hits both alike while neither runs beside the other: a server in the same process,
/// still spinning or sending, would take the in-process pool's cores (stepped one after the other,
/// the in-process batch-1024 single tick measured 0.82 ms, against 0.50-0.55 ms alone). Two more
/// blocks are bare transport (BareExchange): of the same bytes (the request's and the reply's
/// sizes), whence `bound`, the ratio a server would reach whose stepping cost what in-process
/// stepping costs and that added nothing to the transport, inproc / (inproc + bare); and of 16
/// bytes each way, whence `bound_streamed`, the same for a server whose transfer of the bytes
/// overlapped its stepping entirely (only a small message's round trip left outside), inproc /
/// (inproc + bare_small). A fifth block steps in process while the same bytes cross the transport
/// beside it (`inproc_beside_us`): on 2 cores the transfer takes CPU from the stepping it would
/// overlap, whence `bound_overlapped` = inproc / (inproc_beside + bare_small).
void BM_TickServerVsInProcess(benchmark::State& state) {
  const auto n = static_cast<std::uint32_t>(state.range(0));
  const auto ticks = static_cast<std::uint32_t>(state.range(1));
  const int block = ticks == 1 ? 32 : 4;
  client::ClientOptions o;
  o.endpoint = shared_server().endpoint();
  o.timeout = std::chrono::milliseconds(120000);
  client::Client c(o);
  c.handshake();
  const auto env = c.create(v1::EnvConfig(), n, v1::ACTION_MODE_TICK);
  std::vector<std::uint64_t> seeds(n);
  std::vector<std::optional<std::uint64_t>> local_seeds(n);
  for (std::uint32_t i = 0; i < n; ++i) seeds[i] = *(local_seeds[i] = i + 1);
  c.reset(env.handle(), seeds);
  EnvConfig config;
  config.mode = ActionMode::kTick;
  VectorEnvironment local(config, n, AutoresetMode::kNextStep, n >= 64 ? kThreads : 1);
  VectorStepResult out;
  local.reset(local_seeds, {}, {}, &out);
  const std::vector<double> actions(n, 0.0);
  // The sizes of a step's request and reply on the wire (their protobuf bodies).
  v1::Request probe;
  probe.mutable_step()->set_handle(env.handle());
  for (double a : actions) probe.mutable_step()->add_actions(a);
  probe.mutable_step()->set_ticks(ticks);
  const std::size_t reply_bytes = c.step(env.handle(), actions, ticks).ByteSizeLong() + 16;
  BareExchange bare(probe.ByteSizeLong() + 16, reply_bytes), bare_small(16, 16);
  using Clock = std::chrono::steady_clock;
  const auto secs = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  };
  double server_s = 0, local_s = 0, bare_s = 0, small_s = 0, beside_s = 0, server_ticks = 0,
         local_ticks = 0, strides = 0;
  long requests = 0;
  for (auto _ : state) {
    auto t0 = Clock::now();
    for (int k = 0; k < block; ++k) {
      local.step(actions.data(), actions.size(), &out, static_cast<int>(ticks));
      for (const StepInfo& i : out.infos) local_ticks += i.ticks;
    }
    auto t1 = Clock::now();
    for (int k = 0; k < block; ++k) {
      const auto& r = c.step(env.handle(), actions, ticks);
      for (int i = 0; i < r.ticks_size(); ++i) {
        server_ticks += r.ticks(i);
        strides += (r.info().flags(i) & 1u) != 0;
      }
    }
    auto t2 = Clock::now();
    for (int k = 0; k < block; ++k) bare.round_trip();
    auto t3 = Clock::now();
    for (int k = 0; k < block; ++k) bare_small.round_trip();
    auto t4 = Clock::now();
    // In-process steps while the same bytes cross the transport beside them, one exchange a step:
    // the stepping a streamed reply would overlap its transfer with, on the same cores.
    std::thread mover([&] {
      for (int k = 0; k < block; ++k) bare.round_trip();
    });
    for (int k = 0; k < block; ++k)
      local.step(actions.data(), actions.size(), &out, static_cast<int>(ticks));
    auto t5 = Clock::now();
    mover.join();
    requests += block;
    local_s += secs(t0, t1);
    server_s += secs(t1, t2);
    bare_s += secs(t2, t3);
    small_s += secs(t3, t4);
    beside_s += secs(t4, t5);
  }
  c.close(env.handle());
  const double local_rate = local_ticks / local_s, server_rate = server_ticks / server_s;
  state.counters["inproc_ticks_per_s"] = local_rate;
  state.counters["server_ticks_per_s"] = server_rate;
  state.counters["server_over_inproc"] = server_rate / local_rate;
  state.counters["inproc_us"] = 1e6 * local_s / static_cast<double>(requests);
  state.counters["server_us"] = 1e6 * server_s / static_cast<double>(requests);
  state.counters["bare_us"] = 1e6 * bare_s / static_cast<double>(requests);
  state.counters["bare_small_us"] = 1e6 * small_s / static_cast<double>(requests);
  state.counters["bound"] = local_s / (local_s + bare_s);
  state.counters["bound_streamed"] = local_s / (local_s + small_s);
  state.counters["inproc_beside_us"] = 1e6 * beside_s / static_cast<double>(requests);
  state.counters["bound_overlapped"] = local_s / (beside_s + small_s);
  state.counters["reply_bytes"] = static_cast<double>(reply_bytes);
  state.counters["strides_ended"] = strides;
  state.counters["requests"] = static_cast<double>(requests);
}
/// The round trips one tick-mode environment (batch 1, zero residual, next-step autoreset) takes
/// per stride end, over 40 stride ends (autoreset requests included). Args: ticks per request.
void BM_TickRoundTripsPerStride(benchmark::State& state) {
  const auto ticks = static_cast<std::uint32_t>(state.range(0));
  client::ClientOptions o;
  o.endpoint = shared_server().endpoint();
  client::Client c(o);
  c.handshake();
  const auto env = c.create(v1::EnvConfig(), 1, v1::ACTION_MODE_TICK);
  c.reset(env.handle(), {1});
  constexpr int kStrides = 40;
  long requests = 0;
  for (auto _ : state) {
    for (int strides = 0; strides < kStrides; ++requests) {
      const auto& r = c.step(env.handle(), std::vector<double>{0.0}, ticks);
      strides += (r.info().flags(0) & 1u) != 0;
    }
  }
  c.close(env.handle());
  state.counters["round_trips_per_stride"] =
      static_cast<double>(requests) / (kStrides * static_cast<double>(state.iterations()));
}
BENCHMARK(BM_TickRoundTripsPerStride)->ArgName("ticks")->Arg(1)->Arg(100000)->Iterations(1);

BENCHMARK(BM_TickServerVsInProcess)
    ->ArgNames({"batch", "ticks"})
    ->ArgsProduct({{1, 16, 256, 1024}, {1, 100000}})
    ->UseRealTime()
    ->MinTime(2.0);

/// The transport floor: a bare ZeroMQ DEALER -> ROUTER exchange on loopback TCP of 150 bytes each
/// way (the size of a batch-1 step), no protobuf, no worker hop (two contexts, as a client and a
/// server in two processes have).
void BM_ZmqEchoFloor(benchmark::State& state) {
  BareExchange bare(150, 150);
  std::vector<double> us;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    bare.round_trip();
    us.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  set_percentiles(state, us);
}
BENCHMARK(BM_ZmqEchoFloor)->UseRealTime()->MinTime(1.0);

/// A request the router thread answers itself (no payload: INVALID_ARGUMENT): transport, parse and
/// session lookup without the worker hop.
void BM_ServerRouterOnly(benchmark::State& state) {
  client::ClientOptions o;
  o.endpoint = shared_server().endpoint();
  client::Client c(o);
  c.handshake();
  std::vector<double> us;
  v1::Request q;
  for (auto _ : state) {
    q.Clear();
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(c.call(&q).has_error());
    us.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  set_percentiles(state, us);
}
BENCHMARK(BM_ServerRouterOnly)->UseRealTime()->MinTime(1.0);

/// Issue 16: a fresh client's handshake, create (1 env), reset and step latency (p50, p99 over
/// the tries) while `sweeps` sessions run the slowest valid sweep (rtol = atol = 1e-14, h_max
/// 1e-6, t_max 1000 s, lift-off ignored, path full, DOPRI5, 1000 x 100 points, each ~49 ms at
/// the step cap) and two more the slowest valid max-batch step (4096 envs, tolerance 1e-12,
/// full model, DOPRI5, h_max 1e-4). Args: threads, sweeps.
void BM_FreshClientUnderAttack(benchmark::State& state) {
  server::ServerOptions so;
  so.bind = "tcp://127.0.0.1:*";
  so.threads = static_cast<int>(state.range(0));
  so.log_level = "error";
  so.limits.max_sessions = 64;
  server::Server server(so);
  server.start();
  const int sweeps = static_cast<int>(state.range(1));
  zmq::context_t context(1);
  std::vector<std::unique_ptr<zmq::socket_t>> peers;
  const auto send = send_raw;
  const auto receive = receive_raw;
  for (int i = 0; i < sweeps + 2; ++i) {
    peers.push_back(std::make_unique<zmq::socket_t>(context, zmq::socket_type::dealer));
    zmq::socket_t& s = *peers.back();
    s.set(zmq::sockopt::linger, 0);
    s.connect(server.endpoint());
    send(s, server::testing::handshake_request());
    const std::uint64_t id = receive(s).session();
    v1::Request q;
    q.set_session(id);
    q.set_sequence(1);
    if (i < sweeps) {
      server::testing::slowest_valid_sweep(q.mutable_sweep());
      send(s, q);
      continue;
    }
    q.mutable_create()->set_num_envs(4096);
    server::testing::slowest_valid_stride(
        q.mutable_create()->mutable_config()->mutable_simulation());
    send(s, q);
    const std::uint64_t handle = receive(s).create().handle();
    v1::Request r;
    r.set_session(id);
    r.set_sequence(2);
    r.mutable_reset()->set_handle(handle);
    r.mutable_reset()->add_seeds(1);
    send(s, r);
    receive(s);
    v1::Request st;
    st.set_session(id);
    st.set_sequence(3);
    st.mutable_step()->set_handle(handle);
    for (int k = 0; k < 4096; ++k) st.mutable_step()->add_actions(1.12842);
    send(s, st);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::vector<double> ms[4];
  for (auto _ : state) {
    client::ClientOptions o;
    o.endpoint = server.endpoint();
    o.timeout = std::chrono::milliseconds(120000);
    client::Client c(o);
    auto t0 = std::chrono::steady_clock::now();
    auto lap = [&](int i) {
      const auto t = std::chrono::steady_clock::now();
      ms[i].push_back(std::chrono::duration<double, std::milli>(t - t0).count());
      t0 = t;
    };
    c.handshake();
    lap(0);
    const auto env = c.create(v1::EnvConfig(), 1);
    lap(1);
    c.reset(env.handle(), {1});
    lap(2);
    c.step(env.handle(), std::vector<double>{1.12842});
    lap(3);
  }
  // The attack was still running when the last try ended (a hostile reply would mean that
  // its request failed or ended, and the measurement would not be under attack).
  for (auto& p : peers) {
    zmq::message_t frame;
    if (p->recv(frame, zmq::recv_flags::dontwait)) {
      state.SkipWithError("a hostile request ended during the measurement");
      return;
    }
  }
  const char* names[] = {"handshake", "create", "reset", "step"};
  for (int i = 0; i < 4; ++i) {
    std::sort(ms[i].begin(), ms[i].end());
    if (std::getenv("WHEELGAIT_BENCH_VERBOSE")) {
      std::fprintf(stderr, "%s:", names[i]);
      for (double x : ms[i]) std::fprintf(stderr, " %.1f", x);
      std::fprintf(stderr, "\n");
    }
    state.counters[std::string(names[i]) + "_p50_ms"] = ms[i][ms[i].size() / 2];
    state.counters[std::string(names[i]) + "_p99_ms"] =
        ms[i][std::min(ms[i].size() - 1, (ms[i].size() * 99 + 99) / 100 - 1)];
  }
  server.stop();
}
BENCHMARK(BM_FreshClientUnderAttack)
    ->ArgNames({"threads", "sweeps"})
    ->Args({1, 2})
    ->Args({2, 2})
    ->Args({2, 30})
    ->Iterations(50)
    ->UseRealTime();

int process_threads() {
  int n = 0;
  if (DIR* d = opendir("/proc/self/task")) {
    while (dirent* e = readdir(d)) n += e->d_name[0] != '.';
    closedir(d);
  }
  return n;
}

/// Issue 16: the server's threads with `sessions` sessions x 8 handles x 64 sub-environments,
/// each handle created, reset and stepped (clients on one ZeroMQ context started before the
/// count). Args: threads, sessions.
void BM_ServerThreads(benchmark::State& state) {
  auto call = [](zmq::socket_t& s, const v1::Request& q) {
    send_raw(s, q);
    return receive_raw(s);
  };
  for (auto _ : state) {
    server::ServerOptions so;
    so.bind = "tcp://127.0.0.1:*";
    so.threads = static_cast<int>(state.range(0));
    so.log_level = "error";
    zmq::context_t context(1);
    zmq::socket_t first(context, zmq::socket_type::dealer);
    const int before = process_threads();
    server::Server server(so);
    server.start();
    std::vector<std::unique_ptr<zmq::socket_t>> peers;
    for (int i = 0; i < state.range(1); ++i) {
      peers.push_back(std::make_unique<zmq::socket_t>(context, zmq::socket_type::dealer));
      zmq::socket_t& s = *peers.back();
      s.set(zmq::sockopt::linger, 0);
      s.connect(server.endpoint());
      const std::uint64_t id = call(s, server::testing::handshake_request()).session();
      std::uint64_t seq = 0;
      for (int k = 0; k < 8; ++k) {
        v1::Request c;
        c.set_session(id), c.set_sequence(++seq);
        c.mutable_create()->set_num_envs(64);
        const std::uint64_t handle = call(s, c).create().handle();
        v1::Request r;
        r.set_session(id), r.set_sequence(++seq);
        r.mutable_reset()->set_handle(handle);
        call(s, r);
        v1::Request st;
        st.set_session(id), st.set_sequence(++seq);
        st.mutable_step()->set_handle(handle);
        for (int a = 0; a < 64; ++a) st.mutable_step()->add_actions(1.12842);
        call(s, st);
      }
    }
    state.counters["server_threads"] = process_threads() - before;
    peers.clear();
    server.stop();
  }
}
BENCHMARK(BM_ServerThreads)
    ->ArgNames({"threads", "sessions"})
    ->ArgsProduct({{2, 8}, {1, 8, 32}})
    ->Iterations(1)
    ->UseRealTime();

void args(benchmark::internal::Benchmark* b) {
  for (int mode : {0, 1}) {
    for (int n : {1, 64, 1024}) b->Args({n, mode, 1});
  }
  b->ArgNames({"batch", "stride", "full_info"})->UseRealTime()->MinTime(1.0);
}

BENCHMARK(BM_InProcessStep)->Apply(args);
BENCHMARK(BM_ServerStep)->Apply(args)->Args({64, 0, 0})->Args({1024, 0, 0});

}  // namespace

BENCHMARK_MAIN();
