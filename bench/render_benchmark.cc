// Renderer kernels on the rig's full frame: 5184 x 3456 px, 1000 grains from
// `fringe synth packing` (seed 1, phi 0.80). Shows what each image costs, and that the renderer
// is lazy: the same scene without loads renders its polarized image far faster.
#include <benchmark/benchmark.h>

#include "imaging/synthetic/reference_scenes.h"
#include "imaging/synthetic/renderer.h"

namespace fringe {
namespace {

const Scene& FullFrameScene() { return FullFramePacking(); }

const Scene& UnloadedFullFrameScene() {
  static const Scene scene = [] {
    Scene s = FullFrameScene();
    for (Grain& g : s.grains) g.contacts.clear();
    return s;
  }();
  return scene;
}

RenderOptions Only(bool white, bool polarized, bool uv) {
  RenderOptions o;
  o.white = white;
  o.polarized = polarized;
  o.uv = uv;
  return o;
}

void BM_RenderTriplet(benchmark::State& state) {
  const Scene& scene = FullFrameScene();
  for (auto _ : state) benchmark::DoNotOptimize(RenderScene(scene));
}
BENCHMARK(BM_RenderTriplet)->Unit(benchmark::kMillisecond)->MinTime(5.0);

void BM_RenderWhite(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(RenderScene(FullFrameScene(), Only(1, 0, 0)));
}
BENCHMARK(BM_RenderWhite)->Unit(benchmark::kMillisecond);

void BM_RenderUv(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(RenderScene(FullFrameScene(), Only(0, 0, 1)));
}
BENCHMARK(BM_RenderUv)->Unit(benchmark::kMillisecond);

void BM_RenderPolarizedLoaded(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(RenderScene(FullFrameScene(), Only(0, 1, 0)));
}
BENCHMARK(BM_RenderPolarizedLoaded)->Unit(benchmark::kMillisecond);

void BM_RenderPolarizedUnloaded(benchmark::State& state) {
  for (auto _ : state) {
    benchmark::DoNotOptimize(RenderScene(UnloadedFullFrameScene(), Only(0, 1, 0)));
  }
}
BENCHMARK(BM_RenderPolarizedUnloaded)->Unit(benchmark::kMillisecond);

// The accuracy knob: the supersampling cap of the polarized image.
void BM_RenderPolarizedSupersampling(benchmark::State& state) {
  Scene scene = FullFrameScene();
  scene.polarized->max_supersampling = static_cast<int>(state.range(0));
  int64_t unresolved = 0;
  for (auto _ : state) {
    const RenderedScene r = RenderScene(scene, Only(0, 1, 0));
    unresolved = r.stats.unresolved_pixels;
  }
  state.counters["unresolved_px"] = static_cast<double>(unresolved);
}
BENCHMARK(BM_RenderPolarizedSupersampling)
    ->Arg(4)
    ->Arg(8)
    ->Arg(16)
    ->Arg(32)
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace fringe

BENCHMARK_MAIN();
