// Whole-step detection (centres + G2 + theta) on the rig's full frame: 5184 x 3456 px, 1000
// grains from `fringe synth packing` (seed 1), rendered with blur 1 px and noise 0.02. Images are
// in memory: decoding is not counted (issue 3, §6).
#include <benchmark/benchmark.h>

#include "bench/bench_scenes.h"
#include "imaging/step_detector.h"
#include "imaging/synthetic/renderer.h"

namespace fringe {
namespace {

const StepImages& FullFrameStep() {
  static const StepImages images = [] {
    const RenderedScene r = RenderScene(FullFrameWithRigEffects(1));
    return StepImages{r.white, r.polarized, r.uv};
  }();
  return images;
}

void BM_DetectStep(benchmark::State& state) {
  StepOptions options;
  if (state.range(0)) options.centres.radii_px = {59.69, 74.61};
  const StepImages& images = FullFrameStep();
  size_t grains = 0;
  for (auto _ : state) grains = DetectStep(images, options).grains.size();
  state.counters["grains"] = static_cast<double>(grains);
}
// Arg 1: radii given (--radii 59.69,74.61); arg 0: estimated from the image.
BENCHMARK(BM_DetectStep)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->MinTime(3.0);

void BM_FindGrains(benchmark::State& state) {
  DetectOptions options;
  options.radii_px = {59.69, 74.61};
  for (auto _ : state) benchmark::DoNotOptimize(FindGrains(FullFrameStep().white, options));
}
BENCHMARK(BM_FindGrains)->Unit(benchmark::kMillisecond)->MinTime(3.0);

}  // namespace
}  // namespace fringe
