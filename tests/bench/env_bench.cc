// Throughput of the RL environment: ticks per second (dt 0.01 and 0.001) and strides per second,
// for one environment and for batches of 1 to 4096 on 1 and 2 threads.
//
//   ./build-env/bin/env_bench --benchmark_counters_tabular=true
//
// items_per_second counts environment steps (ticks or strides) summed over the batch. Episodes
// end (the Table II gait is unstable and fails in stride 10) and are reset inside the loop, so
// reset cost is included. "tol" is the integrator tolerance (rtol = atol): 1e-8 is the env's
// default, 1e-11 the reference setting at which tick and stride mode agree to 1e-7.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <vector>

#include "wheelgait/impact.h"
#include "wheelgait/vector_env.h"

namespace wheelgait {
namespace {

EnvConfig config(ActionMode mode, double dt, double tol) {
  EnvConfig c;
  c.mode = mode;
  c.dt = dt;
  c.sim.rtol = c.sim.atol = tol;
  c.params.T_set = 1.1284205476;
  c.max_strides = 0;
  return c;
}

// Residual torques [N·m] that change every tick (as a policy's would), or zero.
std::vector<double> residuals(std::size_t n, bool random) {
  std::mt19937_64 gen(1);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  std::vector<double> out(n, 0.0);
  if (random)
    for (double& x : out) x = u(gen);
  return out;
}

// args: dt [µs], tol exponent (-11 or -8), random residual (0/1).
void BM_TickSingle(benchmark::State& state) {
  const double dt = state.range(0) * 1e-6, tol = std::pow(10.0, state.range(1));
  Environment env(config(ActionMode::kTick, dt, tol));
  env.reset(0);
  const std::vector<double> u = residuals(1024, state.range(2) != 0);
  double obs[5], reward;
  StepInfo info;
  std::size_t k = 0;
  for (auto _ : state) {
    env.step_unchecked(&u[k++ & 1023], obs, &reward, &info);
    if (info.episode_over()) env.reset_into(std::nullopt, {}, obs, &info);
    benchmark::DoNotOptimize(obs);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["tol"] = tol;
}
BENCHMARK(BM_TickSingle)
    ->ArgNames({"dt_us", "tol_exp", "random_u"})
    ->Args({10000, -11, 0})
    ->Args({10000, -11, 1})
    ->Args({1000, -11, 0})
    ->Args({1000, -11, 1})
    ->Args({10000, -8, 0})
    ->Args({10000, -8, 1})
    ->Args({1000, -8, 0})
    ->Args({1000, -8, 1});

// Ticks with the action held to the stride end: multi-tick steps (max_ticks large) that end at
// each impact, one environment, items = ticks. args: tol exponent, residual (0: zero, the zero
// dynamics; 1: a seeded one in ±0.2 N·m per step, held over its stride, the full model).
void BM_TickHeld(benchmark::State& state) {
  const double tol = std::pow(10.0, state.range(0));
  Environment env(config(ActionMode::kTick, 0.01, tol));
  env.reset(0);
  const std::vector<double> u = residuals(1024, state.range(1) != 0);
  double obs[5], reward;
  StepInfo info;
  std::size_t k = 0;
  std::int64_t ticks = 0;
  for (auto _ : state) {
    env.step_unchecked(&u[k++ & 1023], obs, &reward, &info, 1 << 20);
    ticks += info.ticks;
    if (info.episode_over()) env.reset_into(std::nullopt, {}, obs, &info);
    benchmark::DoNotOptimize(obs);
  }
  state.SetItemsProcessed(ticks);
  state.counters["ticks_per_step"] =
      static_cast<double>(ticks) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_TickHeld)
    ->ArgNames({"tol_exp", "held_u"})
    ->Args({-8, 0})
    ->Args({-8, 1})
    ->Args({-11, 0})
    ->Args({-11, 1});

// The floor of BM_TickHeld/held_u:0: the walker alone, advanced a tick of 0.01 s at a time with
// no residual, the state and the hip work read at every tick end (what an environment's tick
// needs of it), over the episodes BM_TickHeld runs (reset(0)'s start, T_set 1.1284205476, the
// next stride begun at each impact, the start again after a failure). items = ticks; the gap to
// BM_TickHeld is the environment's own per-tick work. arg: tol exponent.
void BM_WalkerHeld(benchmark::State& state) {
  const double tol = std::pow(10.0, state.range(0));
  const EnvConfig c = config(ActionMode::kTick, 0.01, tol);
  const Model model(c.params);
  const State start = apply_impact(model, paper_initial_state(c.params, c.dtheta_minus)).post;
  Walker walker(model, c.sim);
  walker.begin_stride(start);
  std::int64_t ticks = 0;
  double sink = 0;
  for (auto _ : state) {
    while (!walker.advance(c.dt)) {
      ++ticks;
      sink += walker.state()[0] + walker.hip_work();
    }
    ++ticks;
    const State post = walker.result().walking() ? walker.result().post : start;  // a copy
    walker.begin_stride(post);
    benchmark::DoNotOptimize(sink);
  }
  state.SetItemsProcessed(ticks);
  state.counters["ticks_per_stride"] =
      static_cast<double>(ticks) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_WalkerHeld)->ArgNames({"tol_exp"})->Arg(-8)->Arg(-11);

// args: tol exponent.
void BM_StrideSingle(benchmark::State& state) {
  const double tol = std::pow(10.0, state.range(0));
  Environment env(config(ActionMode::kStride, 0.01, tol));
  env.reset(0);
  const double T_set = 1.1284205476;
  double obs[4], reward;
  StepInfo info;
  for (auto _ : state) {
    env.step_unchecked(&T_set, obs, &reward, &info);
    if (info.episode_over()) env.reset_into(std::nullopt, {}, obs, &info);
    benchmark::DoNotOptimize(obs);
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_StrideSingle)->ArgNames({"tol_exp"})->Arg(-11)->Arg(-8);

// args: batch, threads, dt [µs] (0: stride mode), tol exponent.
void BM_Batch(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  const bool stride = state.range(2) == 0;
  const double dt = stride ? 0.01 : state.range(2) * 1e-6, tol = std::pow(10.0, state.range(3));
  VectorEnvironment venv(config(stride ? ActionMode::kStride : ActionMode::kTick, dt, tol), n,
                         AutoresetMode::kNextStep, threads);
  VectorStepResult r;
  venv.reset(0, &r);
  // Four batches of actions, cycled: each env gets a changing residual (or T_set near 1.128).
  std::vector<double> actions = residuals(4 * n, true);
  if (stride)
    for (double& a : actions) a = 1.1284205476 + 0.01 * a;
  std::size_t k = 0;
  for (auto _ : state) {
    venv.step(actions.data() + (k++ & 3) * n, n, &r);
    benchmark::DoNotOptimize(r.observations.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(n));
  state.counters["tol"] = tol;
}

void batch_args(benchmark::internal::Benchmark* b) {
  b->ArgNames({"batch", "threads", "dt_us", "tol_exp"});
  for (int tol : {-11, -8}) {
    for (int dt : {10000, 1000, 0}) {
      for (int n : {1, 4, 16, 64, 256, 1024, 4096}) {
        if (dt == 0 && n > 1024 && tol == -11) continue;  // > 2 s an iteration; see 1024
        for (int threads : {1, 2}) b->Args({n, threads, dt, tol});
      }
    }
  }
}
BENCHMARK(BM_Batch)->Apply(batch_args)->UseRealTime()->MeasureProcessCPUTime();

/// Issue 16: the cost of the deadline rollback. A step that can be undone (a stop check given)
/// saves each sub-environment's EnvSnapshot just before it changes, against a plain step; the
/// copies of whole Environment objects that this replaced cost x1.56 at batch 64 and x3.4 at
/// 1024. Interleaved step by step. Args: batch (tick mode, dt 0.01, tol 1e-8, 1 thread).
void BM_UndoableStep(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(state.range(0));
  VectorEnvironment plain(config(ActionMode::kTick, 0.01, 1e-8), n, AutoresetMode::kNextStep, 1);
  VectorEnvironment undoable(config(ActionMode::kTick, 0.01, 1e-8), n, AutoresetMode::kNextStep, 1);
  VectorStepResult r;
  plain.reset(0, &r);
  undoable.reset(0, &r);
  const std::vector<double> actions = residuals(4 * n, true);
  const std::function<bool()> never = [] { return false; };
  std::size_t k = 0;
  double plain_s = 0, undoable_s = 0;
  for (auto _ : state) {
    const double* a = actions.data() + (k++ & 3) * n;
    const auto t0 = std::chrono::steady_clock::now();
    plain.step(a, n, &r);
    const auto t1 = std::chrono::steady_clock::now();
    undoable.step(a, n, &r, 1, never);
    const auto t2 = std::chrono::steady_clock::now();
    plain_s += std::chrono::duration<double>(t1 - t0).count();
    undoable_s += std::chrono::duration<double>(t2 - t1).count();
  }
  state.counters["undoable_over_plain"] = undoable_s / plain_s;
  state.counters["snapshot_bytes"] = static_cast<double>(sizeof(EnvSnapshot));
}
BENCHMARK(BM_UndoableStep)->ArgName("batch")->Arg(64)->Arg(1024)->Arg(4096)->UseRealTime();

}  // namespace
}  // namespace wheelgait

BENCHMARK_MAIN();
