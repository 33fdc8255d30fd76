// Cost of the core: one right-hand-side evaluation, and one Table II stride per tolerance.
#include <benchmark/benchmark.h>

#include <cmath>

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

void BM_Stride(benchmark::State& state) {
  const Model model{Parameters{}};
  SimulationOptions o;
  o.rtol = o.atol = std::pow(10.0, -static_cast<double>(state.range(0)));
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
BENCHMARK(BM_Stride)->Arg(6)->Arg(8)->Arg(10)->Arg(12)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace wheelgait

BENCHMARK_MAIN();
