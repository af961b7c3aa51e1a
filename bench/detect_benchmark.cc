// Whole-step detection (centres + G2 + theta) on the rig's full frame: 5184 x 3456 px, 1000
// grains from `fringe synth packing` (seed 1), rendered with blur 1 px and noise 0.02. Images are
// in memory: decoding is not counted.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "imaging/image_io.h"
#include "imaging/step_detector.h"
#include "imaging/synthetic/crowded_frame.h"
#include "imaging/synthetic/reference_scenes.h"
#include "imaging/synthetic/renderer.h"
#include "studies/accuracy_baselines.h"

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

// One-shot detection of an 18 MP crowded triplet (grains cut by all four edges,
// phi 0.8 in view, +-40 % illumination, blur 1 px, noise 0.02, radii 59.69 / 74.61 px), decode
// included, against decoding its white image and running the tuned cv::HoughCircles (centres
// only) in the same run. Files: 8-bit RGB white, 16-bit polarized and 8-bit UV TIFF in a
// temporary folder, written once.
struct CrowdedTriplet {
  std::string dir, white, polarized, uv;
};

const CrowdedTriplet& CrowdedFiles() {
  static const CrowdedTriplet files = [] {
    CrowdedFrameOptions o;
    o.width_px = 5184;
    o.height_px = 3456;
    o.small_radius_px = 59.69;
    o.large_radius_px = 74.61;
    o.small_per_large = 3.3;
    o.phi_in_view = 0.8;
    o.seed = 3;
    o.uv = true;
    o.background = {0.78, 0.75, 0.47};
    o.grain = {0.35, 0.24, 0.24};
    o.illumination_amplitude = 0.4;
    o.blur_sigma_px = 1.0;
    o.noise_sigma = 0.02;
    Scene scene = CrowdedFrameScene(o);
    scene.polarized->bit_depth = 16;
    const RenderedScene r = RenderScene(scene);
    CrowdedTriplet t;
    t.dir = (std::filesystem::temp_directory_path() / "fringe_bench_crowded").string();
    std::filesystem::create_directories(t.dir);
    t.white = t.dir + "/white.tiff";
    t.polarized = t.dir + "/polarized.tiff";
    t.uv = t.dir + "/uv.tiff";
    WriteImage(t.white, r.white);
    WriteImage(t.polarized, r.polarized);
    WriteImage(t.uv, r.uv);
    return t;
  }();
  return files;
}

void BM_DetectCrowdedTripletFromFiles(benchmark::State& state) {
  const CrowdedTriplet& f = CrowdedFiles();
  size_t grains = 0;
  bool poor = true;
  for (auto _ : state) {
    StepImages images{ReadImage(f.white), ReadImage(f.polarized), ReadImage(f.uv)};
    const StepResult r = DetectStep(images, StepOptions{});
    grains = r.grains.size();
    poor = r.detection->quality.Poor();
  }
  state.counters["grains"] = static_cast<double>(grains);
  state.counters["poor_detection"] = poor ? 1.0 : 0.0;
}
BENCHMARK(BM_DetectCrowdedTripletFromFiles)->Unit(benchmark::kMillisecond)->MinTime(3.0);

void BM_DecodeWhiteAndHoughCircles(benchmark::State& state) {
  const CrowdedTriplet& f = CrowdedFiles();
  const HoughCirclesSettings s = TunedHoughCircles();
  size_t found = 0;
  for (auto _ : state) found = RunHoughCircles(ReadImage(f.white), s).size();
  state.counters["circles"] = static_cast<double>(found);
}
BENCHMARK(BM_DecodeWhiteAndHoughCircles)->Unit(benchmark::kMillisecond)->MinTime(3.0);

}  // namespace
}  // namespace fringe
