// The avalanche analysis at the rig's scale: 8000 steps × 1000 grains (a synthetic run in the table
// contract, made in memory by MakeSyntheticRun, seed 1), all six local criteria, the global
// detector, and the statistics of every data set and quantity with 1000 bootstrap resamples and
// 1000 goodness-of-fit data sets (default config). Target: at most 30 s.
// BM_AvalancheBaselineSort is a fixed workload to quote the others against on a busy machine.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <random>

#include "avalanche/analysis.h"
#include "avalanche/models.h"

namespace fringe {
namespace {

const SyntheticRun& Run() {
  static const SyntheticRun run = MakeSyntheticRun(SyntheticRunOptions{});
  return run;
}

void Report(benchmark::State& state, const AvalancheAnalysis& a) {
  state.counters["global"] = static_cast<double>(a.global.avalanches.size());
  size_t local = 0;
  for (const LocalAvalancheResult& l : a.local) local += l.avalanches.size();
  state.counters["local"] = static_cast<double>(local);
}

// Everything, default statistics (arg: threads for the resampling loops, 0 = all cores).
void BM_AvalancheFullRun(benchmark::State& state) {
  const SyntheticRun& run = Run();
  AvalancheConfig config;
  config.statistics.threads = static_cast<int>(state.range(0));
  for (auto _ : state) {
    const AvalancheAnalysis a = AnalyzeRun(run.tracks, run.contacts, run.steps, config);
    Report(state, a);
  }
}
BENCHMARK(BM_AvalancheFullRun)->Arg(0)->Arg(1)->Unit(benchmark::kSecond)->Iterations(1);

// Detection only: tables to avalanches, shapes and maps, no resampling.
void BM_AvalancheDetection(benchmark::State& state) {
  const SyntheticRun& run = Run();
  AvalancheConfig config;
  config.statistics.bootstrap = 0;
  config.statistics.gof_resamples = 0;
  config.statistics.compare = false;
  for (auto _ : state) {
    const AvalancheAnalysis a = AnalyzeRun(run.tracks, run.contacts, run.steps, config);
    Report(state, a);
  }
}
BENCHMARK(BM_AvalancheDetection)->Unit(benchmark::kSecond)->Iterations(2);

// Sorting 10^7 doubles, seed 1: the yardstick.
void BM_AvalancheBaselineSort(benchmark::State& state) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> values(10000000);
  for (double& v : values) v = u(rng);
  for (auto _ : state) {
    state.PauseTiming();
    std::vector<double> copy = values;
    state.ResumeTiming();
    std::sort(copy.begin(), copy.end());
    benchmark::DoNotOptimize(copy.data());
  }
}
BENCHMARK(BM_AvalancheBaselineSort)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace
}  // namespace fringe
