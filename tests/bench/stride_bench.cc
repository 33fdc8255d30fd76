// Cost of the core: one right-hand-side evaluation, one Table II stride per tolerance (extremes
// sampled or located), and tick mode's ticks/s held to the stride end or new every tick.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "wheelgait/environment.h"
#include "wheelgait/stride.h"

namespace wheelgait {
namespace {

State table_ii_post(const Model& model) {
  return apply_impact(model, paper_initial_state(model.parameters(), 1.5)).post;
}

void BM_ClosedLoopRhs(benchmark::State& state) {
  const Model model{Parameters{}};
  const State post = table_ii_post(model);
  const Parameters& p = model.parameters();
  const DesiredTrajectory d =
      DesiredTrajectory::plan(output(post), output_rate(post), p.y_set(), p.T_set);
  const ClosedLoop loop(model, d, 0.0);
  State s = post;
  double t = 0;
  for (auto _ : state) {
    const ClosedLoopEval e = loop.evaluate(t, s);
    benchmark::DoNotOptimize(e);
    t += 1e-6;
    s[0] += 1e-9;
  }
}
BENCHMARK(BM_ClosedLoopRhs);

// args: tol exponent, extremes located (1) or from the samples (0, the default).
void BM_Stride(benchmark::State& state) {
  const Model model{Parameters{}};
  SimulationOptions o;
  o.rtol = o.atol = std::pow(10.0, -static_cast<double>(state.range(0)));
  o.refine_extremes = state.range(1) != 0;
  const State post = table_ii_post(model);
  long evaluations = 0, strides = 0;
  for (auto _ : state) {
    const StrideResult r = simulate_stride(model, o, post);
    benchmark::DoNotOptimize(r.post);
    evaluations += r.diagnostics.rhs_evaluations;
    ++strides;
  }
  state.counters["rhs_per_stride"] = static_cast<double>(evaluations) / strides;
  state.counters["strides_per_s"] =
      benchmark::Counter(static_cast<double>(strides), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Stride)
    ->ArgNames({"tol_exp", "located"})
    ->ArgsProduct({{6, 8, 10, 12}, {0, 1}})
    ->Unit(benchmark::kMicrosecond);

// Tick mode, one environment (dt 0.01, the environment's default tolerance): ticks/s with the
// residual held to the stride end (one multi-tick step a stride), and with a new residual every
// tick (random in ±0.2 N·m, single ticks). arg: 0 held zero, 1 held 0.2 N·m, 2 new every tick.
void BM_Ticks(benchmark::State& state) {
  EnvConfig c;
  c.mode = ActionMode::kTick;
  c.params.T_set = 1.1284205476;
  c.max_strides = 0;
  Environment env(c);
  env.reset(0);
  std::mt19937_64 gen(1);
  std::uniform_real_distribution<double> noise(-0.2, 0.2);
  std::vector<double> u(1024, state.range(0) == 1 ? 0.2 : 0.0);
  if (state.range(0) == 2)
    for (double& x : u) x = noise(gen);
  const int max_ticks = state.range(0) == 2 ? 1 : 1 << 20;
  double obs[5], reward;
  StepInfo info;
  std::size_t k = 0;
  long ticks = 0;
  for (auto _ : state) {
    env.step_unchecked(&u[k++ & 1023], obs, &reward, &info, max_ticks);
    ticks += info.ticks;
    if (info.episode_over()) env.reset_into(std::nullopt, {}, obs, &info);
    benchmark::DoNotOptimize(obs);
  }
  state.counters["ticks_per_s"] =
      benchmark::Counter(static_cast<double>(ticks), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Ticks)->ArgNames({"u"})->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace wheelgait

BENCHMARK_MAIN();
