// Issue 7 §6: `fringe process`'s detection stage on the rig's full frame (5184 x 3456, 1000
// grains): TIFF decoding of the triplet, centres, G^2, theta and the atomic write of grains.json,
// one step per worker, with 1 and 2 workers. Counters: steps/s (wall) and the process's peak RSS
// after the run (it includes the benchmark's own rendered scene).
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <filesystem>

#include "apps/step_runner.h"
#include "bench/bench_scenes.h"
#include "imaging/image_io.h"
#include "imaging/synthetic/renderer.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
constexpr int kSteps = 6;

// kSteps rendered triplets (different noise) as TIFFs and their manifest, made once.
const Experiment& FullFrameExperiment() {
  static const Experiment* experiment = [] {
    const fs::path dir = fs::temp_directory_path() / "fringe_process_bench";
    fs::create_directories(dir);
    auto* e = new Experiment;
    e->px_per_mm = 9.4;
    e->base_dir = dir.string();
    for (int k = 0; k < kSteps; ++k) {
      const std::string name = "step_" + std::to_string(k);
      if (!fs::exists(dir / (name + "_uv.tiff"))) {
        const RenderedScene r = RenderScene(FullFrameWithRigEffects(100 + k));
        WriteImage((dir / (name + "_white.tiff")).string(), r.white);
        WriteImage((dir / (name + "_polarized.tiff")).string(), r.polarized);
        WriteImage((dir / (name + "_uv.tiff")).string(), r.uv);
      }
      ExperimentStep s;
      s.index = k;
      s.strain = 0.0025 * k;
      s.images = StepImageRefs{name + "_white.tiff", name + "_polarized.tiff", name + "_uv.tiff"};
      e->steps.push_back(s);
    }
    return e;
  }();
  return *experiment;
}

void BM_ProcessDetectFullFrame(benchmark::State& state) {
  const Experiment& e = FullFrameExperiment();
  StepRunOptions options;
  options.threads = static_cast<int>(state.range(0));
  const std::string out = (fs::temp_directory_path() / "fringe_process_bench_out").string();
  long steps = 0;
  for (auto _ : state) {
    fs::remove_all(out);  // nothing to resume: every step is computed
    const std::vector<StepOutcome> outcomes = RunSteps(e, out, options);
    for (const StepOutcome& o : outcomes) {
      if (o.status != StepStatus::kDone) state.SkipWithError(o.error.c_str());
    }
    steps += static_cast<long>(outcomes.size());
  }
  state.counters["steps_per_s"] =
      benchmark::Counter(static_cast<double>(steps), benchmark::Counter::kIsRate);
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  state.counters["peak_rss_MB"] = usage.ru_maxrss / 1024.0;
  fs::remove_all(out);
}
BENCHMARK(BM_ProcessDetectFullFrame)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
}  // namespace fringe
