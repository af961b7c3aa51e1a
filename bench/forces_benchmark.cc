// Contact forces: CPU per grain, single thread, on crowded loaded frames at two
// camera scales (grain radius 20 px and the rig's 60 px: 12.7 mm disks at 9.4 px/mm), with the
// rig's optics (blur 1 px, noise 0.02, 16-bit). Counters: grains a second and seconds a grain;
// the restarts, tangential and coarse-search knobs as arguments.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <map>

#include "forces/contact_forces.h"
#include "imaging/synthetic/crowded_frame.h"
#include "imaging/synthetic/renderer.h"

namespace fringe {
namespace {

struct Frame {
  Scene scene;
  cv::Mat polarized;
  std::vector<size_t> grains;  // wholly in view, loaded, two contacts or more
};

const Frame& LoadedFrame(double radius) {
  static std::map<double, Frame> cache;
  auto it = cache.find(radius);
  if (it != cache.end()) return it->second;
  CrowdedFrameOptions o;
  o.small_radius_px = radius;
  o.large_radius_px = 1.25 * radius;
  o.width_px = static_cast<int>(24 * radius);
  o.height_px = static_cast<int>(18 * radius);
  o.small_per_large = 3.3;
  o.phi_in_view = 0.86;
  o.loaded = true;
  o.pressure_N_per_m = 60;
  o.seed = 3;
  o.white = false;
  o.bit_depth = 16;
  o.blur_sigma_px = 1.0;
  o.noise_sigma = 0.02;
  Frame f;
  f.scene = CrowdedFrameScene(o);
  f.polarized = RenderScene(f.scene).polarized;
  for (size_t i = 0; i < f.scene.grains.size(); ++i) {
    const Grain& g = f.scene.grains[i];
    if (g.x_px > g.radius_px + 2 && g.y_px > g.radius_px + 2 &&
        g.x_px < o.width_px - g.radius_px - 2 && g.y_px < o.height_px - g.radius_px - 2 &&
        g.contacts.size() >= 2 && g.Loaded())
      f.grains.push_back(i);
  }
  return cache.emplace(radius, std::move(f)).first->second;
}

// Every fittable grain of the frame once per iteration (a grain's cost depends on its loads:
// poorly explained ones get the G^2-matching search too). Args: radius px, restarts, tangential
// (0/1), coarse search radius px (0: full resolution). Counter s_per_grain: CPU seconds a grain,
// one thread.
void BM_FitGrainForces(benchmark::State& state) {
  const Frame& f = LoadedFrame(static_cast<double>(state.range(0)));
  ForceFitOptions o;
  o.restarts = static_cast<int>(state.range(1));
  o.tangential = state.range(2) != 0;
  o.coarse_radius_px = static_cast<double>(state.range(3));
  for (auto _ : state) {
    for (size_t i : f.grains) {
      const GrainForceFit fit = FitGrainForces(f.polarized, f.scene, i, o);
      benchmark::DoNotOptimize(fit.chi2);
    }
  }
  state.counters["grains"] = static_cast<double>(f.grains.size());
  state.counters["s_per_grain"] = benchmark::Counter(
      static_cast<double>(f.grains.size()),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_FitGrainForces)
    ->Args({20, 1, 1, 12})
    ->Args({20, 3, 1, 12})
    ->Args({20, 1, 0, 12})
    ->Args({60, 1, 1, 12})
    ->Args({60, 1, 1, 20})
    ->Args({60, 1, 1, 0})
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

// The whole frame through FitForces (every grain with a contact, the frame-level second search
// of poorly explained grains included), the network pass not. Args: radius px, threads; wall
// time (s_per_grain: wall seconds a grain), so 2 threads show the parallel speed-up.
void BM_FitForcesFrame(benchmark::State& state) {
  const Frame& f = LoadedFrame(static_cast<double>(state.range(0)));
  Scene only = f.scene;
  for (size_t i = 0; i < only.grains.size(); ++i) {
    if (std::find(f.grains.begin(), f.grains.end(), i) == f.grains.end())
      only.grains[i].contacts.clear();
  }
  ForceFitOptions o;
  o.threads = static_cast<int>(state.range(1));
  for (auto _ : state) benchmark::DoNotOptimize(FitForces(f.polarized, only, o).size());
  state.counters["grains"] = static_cast<double>(f.grains.size());
  state.counters["s_per_grain"] = benchmark::Counter(
      static_cast<double>(f.grains.size()),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_FitForcesFrame)
    ->Args({20, 1})
    ->Args({60, 1})
    ->Args({60, 2})
    ->UseRealTime()
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

// A sequence's next step: the frame with every force 3 % larger (still balanced), fitted warm
// from the step before's forces (warm_start), against the same fit cold. Arg: radius px, warm
// (0/1).
void BM_FitGrainForcesNextStep(benchmark::State& state) {
  const Frame& f = LoadedFrame(static_cast<double>(state.range(0)));
  static std::map<double, cv::Mat> next_images;
  Scene next = f.scene;
  for (Grain& g : next.grains) {
    for (Contact& c : g.contacts) {
      c.normal_N *= 1.03;
      c.tangential_N *= 1.03;
    }
  }
  cv::Mat& image = next_images[static_cast<double>(state.range(0))];
  if (image.empty()) image = RenderScene(next).polarized;
  ForceFitOptions o;
  o.warm_start = state.range(1) != 0;
  for (auto _ : state) {
    for (size_t i : f.grains) {
      const GrainForceFit fit = FitGrainForces(image, f.scene, i, o);  // starts at step 1's forces
      benchmark::DoNotOptimize(fit.chi2);
    }
  }
  state.counters["grains"] = static_cast<double>(f.grains.size());
  state.counters["s_per_grain"] = benchmark::Counter(
      static_cast<double>(f.grains.size()),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_FitGrainForcesNextStep)
    ->Args({20, 0})
    ->Args({20, 1})
    ->Args({60, 0})
    ->Args({60, 1})
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

}  // namespace
}  // namespace fringe
