// MakePacking on the rig's full frame: 1000 grains on 5184 x 3456 px at 9.4 px/mm, phi 0.80,
// compressed to the default 100 N/m (the brief's budget: 30 s). main() is in
// render_benchmark.cc (BENCHMARK_MAIN), shared by every kernel of fringe_benchmarks.
#include <benchmark/benchmark.h>

#include "imaging/synthetic/packing.h"

namespace fringe {
namespace {

void BM_MakePackingFullFrame(benchmark::State& state) {
  PackingOptions options;  // defaults: 1000 grains, 5184 x 3456 px, 9.4 px/mm, 100 N/m
  options.phi = 0.80;
  options.seed = static_cast<std::uint64_t>(state.range(0));
  PackingReport report;
  for (auto _ : state) {
    report = MakePacking(options).report;
    benchmark::DoNotOptimize(report);
  }
  state.counters["phi_final"] = report.phi_final;
  state.counters["pressure_N_per_m"] = report.mean_pressure_N_per_m;
  state.counters["fire_iterations"] = static_cast<double>(report.fire_iterations);
  state.counters["stages"] = report.stages;
  state.counters["imbalance"] = report.max_imbalance_relative;
}
BENCHMARK(BM_MakePackingFullFrame)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace
}  // namespace fringe
