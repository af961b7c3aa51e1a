// fringe synth render-sequence EXPERIMENT.json --out DIR: renders every step of a sequence made by
// `fringe synth sequence` (each step's scene.json sits beside its grains.json) into
// DIR/step_NNNNN/{white,polarized,uv}.tiff and truth.json, in parallel, and writes
// DIR/experiment.json whose steps refer to the images: the input of `fringe process`.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "imaging/image_io.h"
#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/scene.h"
#include "imaging/synthetic/truth.h"
#include "pipeline/progress.h"
#include "tracking/experiment.h"
#include "util/atomic_file.h"

namespace fringe {

int RunSynthRenderSequence(int argc, char** argv) {
  CLI::App app(
      "Render every step of a `fringe synth sequence` experiment (each step's scene.json beside "
      "its grains.json) into DIR/step_NNNNN/*.tiff + truth.json, and write DIR/experiment.json "
      "referring to the images.",
      argv[0]);
  std::string manifest, out;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  double blur = 0.0, noise = 0.0;
  unsigned long long seed = 1;
  bool no_effects = false;
  app.add_option("experiment", manifest, "experiment.json written by fringe synth sequence")
      ->required();
  app.add_option("--out", out, "output folder (created if missing)")->required();
  app.add_option("--threads", threads, "steps rendered at once")->check(CLI::Range(1, 256));
  app.add_option("--blur", blur, "add a Gaussian blur of this sigma (px) to every image")
      ->check(CLI::Range(0.0, 50.0));
  app.add_option("--noise", noise, "then additive noise of this sigma (fraction of full scale)")
      ->check(CLI::Range(0.0, 0.5));
  app.add_option("--seed", seed, "noise seed of step 0 (step k uses seed + k)");
  app.add_flag("--no-effects", no_effects, "skip the scenes' own effects");

  return RunCommand(app, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const Experiment in = LoadExperiment(manifest);
    namespace fs = std::filesystem;
    CreateOutputFolder("--out", out);
    std::vector<std::string> scenes;
    for (const ExperimentStep& s : in.steps) {
      if (s.grains.empty()) {
        throw std::runtime_error(manifest + ": step " + std::to_string(s.index) +
                                 " has no grains.json beside which a scene.json would be");
      }
      const fs::path scene =
          fs::path(ResolveExperimentPath(in, s.grains)).parent_path() / "scene.json";
      if (!fs::exists(scene)) {
        throw std::runtime_error(scene.string() + ": no such scene (step " +
                                 std::to_string(s.index) +
                                 "); make the sequence with "
                                 "`fringe synth sequence`");
      }
      scenes.push_back(scene.string());
    }
    Experiment result = in;
    result.base_dir = out;
    std::vector<std::string> errors(in.steps.size());
    std::atomic<size_t> next{0};
    std::mutex mutex;
    int done = 0;
    ProgressReporter progress("steps", static_cast<int>(in.steps.size()));
    auto work = [&] {
      while (true) {
        const size_t k = next.fetch_add(1);
        if (k >= in.steps.size()) return;
        const ExperimentStep& step = in.steps[k];
        char name[32];
        std::snprintf(name, sizeof name, "step_%05d", step.index);
        try {
          Scene scene = LoadScene(scenes[k]);
          if (no_effects) scene.effects.clear();
          if (blur > 0.0 || noise > 0.0) {
            for (const Effect& e : BlurThenNoise(blur, noise, seed + step.index)) {
              if (e.type == EffectType::kBlur && blur <= 0.0) continue;
              if (e.type == EffectType::kGaussianNoise && noise <= 0.0) continue;
              scene.effects.push_back(e);
            }
          }
          const RenderedScene r = RenderScene(scene);
          const fs::path dir = fs::path(out) / name;
          fs::create_directories(dir);
          std::map<std::string, std::string> files;
          for (const auto& [kind, image] :
               {std::pair<const char*, const cv::Mat*>{"white", &r.white},
                {"polarized", &r.polarized},
                {"uv", &r.uv}}) {
            if (image->empty()) continue;
            WriteImage((dir / (std::string(kind) + ".tiff")).string(), *image);
            files[kind] = std::string(kind) + ".tiff";
          }
          WriteFileAtomic((dir / "truth.json").string(), MakeTruth(scene, r, files).dump(1) + "\n");
          StepImageRefs refs;
          if (files.count("white")) refs.white = std::string(name) + "/white.tiff";
          if (files.count("polarized")) refs.polarized = std::string(name) + "/polarized.tiff";
          if (files.count("uv")) refs.uv = std::string(name) + "/uv.tiff";
          std::lock_guard<std::mutex> lock(mutex);
          result.steps[k].images = refs;
          result.steps[k].grains.clear();
          progress.Update(++done, 0, 0);
        } catch (const std::exception& e) {
          std::lock_guard<std::mutex> lock(mutex);
          errors[k] = scenes[k] + ": " + e.what();
          progress.Update(++done, 0, 1);
        }
      }
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
    for (std::thread& t : pool) t.join();
    progress.Finish();
    for (const std::string& e : errors) {
      if (!e.empty()) throw std::runtime_error(e);
    }
    result.metadata["rendered_from"] = manifest;
    result.metadata["render"] = {{"blur_sigma_px", blur},
                                 {"noise_sigma", noise},
                                 {"seed", seed},
                                 {"scene_effects", !no_effects}};
    const std::string out_manifest = (fs::path(out) / "experiment.json").string();
    SaveExperiment(result, out_manifest);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("rendered   %zu steps in %.2f s (%.3f s per step, %d threads)\n", in.steps.size(),
                seconds, seconds / std::max<size_t>(1, in.steps.size()), threads);
    std::printf("wrote      %s\n", out_manifest.c_str());
  });
}

}  // namespace fringe
