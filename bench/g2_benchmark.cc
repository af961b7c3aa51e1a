// Per-grain G^2 on the rig's full frame: 5184 x 3456 px, 1000 grains from MakePacking's defaults
// (seed 1), the polarized image only (16-bit, dark field). MeasureG2 reads only the grains' masks;
// BM_G2FullFrameMap is the alternative it avoids (unit-float copy plus a whole-image G^2 map).
#include <benchmark/benchmark.h>

#include <vector>

#include "imaging/gradient_squared.h"
#include "imaging/grain_g2.h"
#include "imaging/image_io.h"
#include "imaging/synthetic/reference_scenes.h"
#include "imaging/synthetic/renderer.h"

namespace fringe {
namespace {

struct Frame {
  cv::Mat polarized;
  std::vector<GrainCircle> grains;
};

Frame MakeFrame(bool noisy) {
  const Scene scene = noisy ? FullFrameWithRigEffects(7) : FullFramePacking();
  RenderOptions render;
  render.white = false;
  render.uv = false;
  Frame frame;
  frame.polarized = RenderScene(scene, render).polarized;
  for (const Grain& g : scene.grains) frame.grains.push_back({g.x_px, g.y_px, g.radius_px});
  return frame;
}

const Frame& CleanFrame() {
  static const Frame frame = MakeFrame(false);
  return frame;
}

const Frame& NoisyFrame() {
  static const Frame frame = MakeFrame(true);
  return frame;
}

// Default options: sigma estimated from the image, clipped-noise bias per pixel.
void BM_MeasureG2(benchmark::State& state) {
  const Frame& frame = state.range(0) ? NoisyFrame() : CleanFrame();
  G2Options options;
  G2Summary summary;
  for (auto _ : state) {
    benchmark::DoNotOptimize(MeasureG2(frame.polarized, frame.grains, options, &summary));
  }
  state.counters["sigma"] = summary.noise_sigma;
  state.counters["grains"] = summary.grains_measured;
}
BENCHMARK(BM_MeasureG2)->ArgName("noisy")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_MeasureG2NoCorrection(benchmark::State& state) {
  const Frame& frame = CleanFrame();
  G2Options options;
  options.noise_correction = false;
  options.gradient_operator = static_cast<GradientOperator>(state.range(0));
  for (auto _ : state) {
    benchmark::DoNotOptimize(MeasureG2(frame.polarized, frame.grains, options, nullptr));
  }
  state.SetLabel(ToString(options.gradient_operator));
}
BENCHMARK(BM_MeasureG2NoCorrection)->DenseRange(0, 3)->Unit(benchmark::kMillisecond);

void BM_EstimateNoiseSigma(benchmark::State& state) {
  const Frame& frame = NoisyFrame();
  NoiseEstimate estimate;
  for (auto _ : state) estimate = EstimateNoiseSigma(frame.polarized, 1.0, 1000000);
  state.counters["sigma"] = estimate.sigma;
  state.counters["samples"] = static_cast<double>(estimate.samples);
}
BENCHMARK(BM_EstimateNoiseSigma)->Unit(benchmark::kMillisecond);

// The whole-image alternative, for comparison: convert the frame to float, then map G^2.
void BM_G2FullFrameMap(benchmark::State& state) {
  const Frame& frame = CleanFrame();
  for (auto _ : state) {
    benchmark::DoNotOptimize(
        GradientSquared(ToUnitFloat(frame.polarized), GradientOperator::kFourDirection));
  }
}
BENCHMARK(BM_G2FullFrameMap)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace fringe
