// `fringe process`'s detection stage on the rig's full frame (5184 x 3456, 1000
// grains): TIFF decoding of the triplet, centres, G^2, theta and the atomic write of grains.json,
// one step per worker, with 1 and 2 workers, the default and the fast preset. Counters: steps/s and
// steps/s per worker (wall), and memory: the resident-set peak during the run above the resident
// set before it (the peak is reset through /proc/self/clear_refs first, so the benchmark's own
// rendering does not count), in total and per worker.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "imaging/image_buffer.h"
#include "imaging/image_io.h"
#include "imaging/step_detector.h"
#include "imaging/synthetic/reference_scenes.h"
#include "imaging/synthetic/renderer.h"
#include "pipeline/step_runner.h"
#include "tracking/contacts.h"
#include "tracking/tracker.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
constexpr int kSteps = 16;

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

// A field of /proc/self/status in MB ("VmRSS", "VmHWM"); -1 when unavailable.
double StatusMB(const std::string& field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field + ":", 0) == 0) return std::stod(line.substr(field.size() + 1)) / 1024.0;
  }
  return -1.0;
}

// Resets VmHWM to the current resident set (Linux >= 4.0); false if not possible.
bool ResetPeakRss() {
  std::ofstream out("/proc/self/clear_refs");
  out << "5";
  return static_cast<bool>(out.flush());
}

void BM_ProcessDetectFullFrame(benchmark::State& state) {
  const Experiment& e = FullFrameExperiment();
  // As fringe's main() does: OpenCV's own temporaries on huge-page buffers too.
  cv::Mat::setDefaultAllocator(state.range(2) ? LargeImageAllocator() : cv::Mat::getStdAllocator());
  StepRunOptions options;
  options.threads = static_cast<int>(state.range(0));
  options.detect = StepOptionsPreset(state.range(1) == 0 ? "default" : "fast");
  state.SetLabel(std::string(state.range(1) == 0 ? "default" : "fast") +
                 (state.range(2) ? ", huge-page allocator" : ", OpenCV allocator"));
  const std::string out = (fs::temp_directory_path() / "fringe_process_bench_out").string();
  long steps = 0;
  const double rss_before = StatusMB("VmRSS");
  const bool reset = ResetPeakRss();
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
  state.counters["steps_per_s_per_worker"] =
      benchmark::Counter(static_cast<double>(steps) / options.threads, benchmark::Counter::kIsRate);
  const double peak = StatusMB("VmHWM");
  if (reset && peak > 0 && rss_before > 0) {
    state.counters["run_peak_MB"] = peak - rss_before;
    state.counters["per_worker_MB"] = (peak - rss_before) / options.threads;
  }
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  state.counters["process_peak_rss_MB"] = usage.ru_maxrss / 1024.0;
  fs::remove_all(out);
}
// Args: workers, preset (0 default, 1 fast), OpenCV's default allocator (0) or fringe's (1).
BENCHMARK(BM_ProcessDetectFullFrame)
    ->Args({1, 0, 0})
    ->Args({2, 0, 0})
    ->Args({1, 0, 1})
    ->Args({2, 0, 1})
    ->Args({1, 1, 1})
    ->Args({2, 1, 1})
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);

// What a merge pays per step, serially, on the same frames. Arg 0: the resume
// check of a finished step (its input hash from the images' size and time, its grains.json
// parsed for the hash) and loading its grains for tracking; arg 1: with forces configured, also
// re-reading its polarized image and its G^2 map for the contact confirmation.
void BM_MergePerStep(benchmark::State& state) {
  const Experiment& e = FullFrameExperiment();
  cv::Mat::setDefaultAllocator(LargeImageAllocator());
  StepRunOptions options;
  options.threads = 2;
  const std::string out = (fs::temp_directory_path() / "fringe_merge_bench_out").string();
  fs::remove_all(out);
  RunSteps(e, out, options);  // the shards' work, once
  options.threads = 1;
  TrackOptions track;
  long steps = 0;
  for (auto _ : state) {
    for (size_t k = 0; k < e.steps.size(); ++k) {
      if (!DoneStepGrains(e, e.steps[k], out, options)) state.SkipWithError("not done");
      Experiment one = e;
      one.steps = {e.steps[k]};
      one.steps[0].images.reset();
      one.steps[0].grains = StepDir(out, e.steps[k].index) + "/grains.json";
      benchmark::DoNotOptimize(LoadStep(one, 0, track).grains.size());
      if (state.range(0) == 1) {
        const cv::Mat polarized = ReadImage(ResolveExperimentPath(e, e.steps[k].images->polarized));
        benchmark::DoNotOptimize(ContactG2Map(polarized).data);
      }
      ++steps;
    }
  }
  state.SetLabel(state.range(0) == 1 ? "resume check, grains, polarized image and G2 map"
                                     : "resume check and grains");
  state.counters["s_per_step"] = benchmark::Counter(
      static_cast<double>(steps), benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  fs::remove_all(out);
}
BENCHMARK(BM_MergePerStep)->Arg(0)->Arg(1)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

}  // namespace
}  // namespace fringe
