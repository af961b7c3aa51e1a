// Orientation kernel on the rig's full frame: MeasureOrientations on the UV image (5184 x 3456 px)
// of the 1000-grain packing that `fringe synth packing` makes with default options (seed 1),
// single thread. Counters: the RMS θ error over grains whose bar is not clipped, and the flags.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "imaging/orientation.h"
#include "imaging/synthetic/reference_scenes.h"
#include "imaging/synthetic/renderer.h"

namespace fringe {
namespace {

struct Frame {
  Scene scene;
  cv::Mat uv;
  std::vector<GrainCircle> grains;
};

// With `effects`, the rig's blur (1 px) and noise (σ 0.02) are added to the scene.
Frame MakeFrame(bool effects) {
  Frame f;
  f.scene = effects ? FullFrameWithRigEffects(3) : FullFramePacking();
  RenderOptions only_uv;
  only_uv.white = only_uv.polarized = false;
  f.uv = RenderScene(f.scene, only_uv).uv;
  for (const Grain& g : f.scene.grains) f.grains.push_back({g.x_px, g.y_px, g.radius_px});
  return f;
}

const Frame& CleanFrame() {
  static const Frame frame = MakeFrame(false);
  return frame;
}

const Frame& NoisyFrame() {
  static const Frame frame = MakeFrame(true);
  return frame;
}

// The CPU is shared with CI jobs: the fastest repetition is the kernel's own cost.
double Fastest(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

void Measure(benchmark::State& state, const Frame& frame, const OrientationOptions& options) {
  std::vector<GrainOrientation> result;
  for (auto _ : state) {
    result = MeasureOrientations(frame.uv, frame.grains, options);
    benchmark::DoNotOptimize(result.data());
  }
  constexpr double kPi = 3.14159265358979323846;
  double sum2 = 0.0;
  int measured = 0, no_bar = 0, ambiguous = 0, clipped = 0;
  for (size_t i = 0; i < result.size(); ++i) {
    no_bar += result[i].no_bar;
    ambiguous += result[i].ambiguous_bar;
    clipped += result[i].bar_clipped;
    if (!result[i].theta_rad || result[i].bar_clipped) continue;
    double d = std::fmod(std::abs(*result[i].theta_rad - frame.scene.grains[i].theta_rad), kPi);
    d = std::min(d, kPi - d) * 180.0 / kPi;
    sum2 += d * d;
    ++measured;
  }
  state.counters["grains"] = static_cast<double>(frame.grains.size());
  state.counters["rms_error_deg"] = measured > 0 ? std::sqrt(sum2 / measured) : 0.0;
  state.counters["no_bar"] = no_bar;
  state.counters["ambiguous"] = ambiguous;
  state.counters["clipped"] = clipped;
}

// Default options.
void BM_MeasureOrientations(benchmark::State& state) {
  Measure(state, CleanFrame(), OrientationOptions());
}
BENCHMARK(BM_MeasureOrientations)->Unit(benchmark::kMillisecond)->ComputeStatistics("min", Fastest);

void BM_MeasureOrientationsNoisy(benchmark::State& state) {
  Measure(state, NoisyFrame(), OrientationOptions());
}
BENCHMARK(BM_MeasureOrientationsNoisy)
    ->Unit(benchmark::kMillisecond)
    ->ComputeStatistics("min", Fastest);

// The cost knob: the Hough angle step (argument in thousandths of a degree), noisy frame.
void BM_MeasureOrientationsHoughStep(benchmark::State& state) {
  OrientationOptions options;
  options.hough_angle_resolution_deg = 1e-3 * static_cast<double>(state.range(0));
  Measure(state, NoisyFrame(), options);
}
BENCHMARK(BM_MeasureOrientationsHoughStep)
    ->Arg(250)
    ->Arg(500)
    ->Arg(1000)
    ->Arg(2000)
    ->Unit(benchmark::kMillisecond)
    ->ComputeStatistics("min", Fastest);

// Adaptive binarisation, noisy frame.
void BM_MeasureOrientationsAdaptive(benchmark::State& state) {
  OrientationOptions options;
  options.binarization = Binarization::kAdaptive;
  Measure(state, NoisyFrame(), options);
}
BENCHMARK(BM_MeasureOrientationsAdaptive)
    ->Unit(benchmark::kMillisecond)
    ->ComputeStatistics("min", Fastest);

}  // namespace
}  // namespace fringe
