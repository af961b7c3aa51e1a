// fringe synth render SCENE.json --out DIR: renders the images the scene asks for and truth.json.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <stdexcept>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "imaging/image_io.h"
#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/scene.h"
#include "imaging/synthetic/truth.h"
#include "util/atomic_file.h"

namespace fringe {

int RunSynthRender(int argc, char** argv) {
  CLI::App app(
      "Render a scene's white, polarized and UV images (only those the scene lists) "
      "and truth.json into DIR.",
      argv[0]);
  std::string scene_path, out_dir, only;
  bool no_effects = false;
  app.add_option("scene", scene_path, "scene JSON (schema fringe.scene/1, see docs/scene.md)")
      ->required();
  app.add_option("--out", out_dir, "output folder (created if missing)")->required();
  app.add_option("--only", only,
                 "comma-separated subset of the scene's images: white,polarized,uv");
  app.add_flag("--no-effects", no_effects, "skip the scene's effects (exact area-averaged images)");

  return RunCommand(app, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const Scene scene = LoadScene(scene_path);
    RenderOptions options;
    options.apply_effects = !no_effects;
    if (!only.empty()) {
      options.white = options.polarized = options.uv = false;
      size_t pos = 0;
      while (pos <= only.size()) {
        const size_t comma = std::min(only.find(',', pos), only.size());
        const std::string name = only.substr(pos, comma - pos);
        ImageKind kind;
        try {
          kind = ImageKindFromString(name);
        } catch (const std::invalid_argument& e) {
          throw std::runtime_error(std::string("--only: ") + e.what());
        }
        if (kind == ImageKind::kWhite) options.white = true;
        if (kind == ImageKind::kPolarized) options.polarized = true;
        if (kind == ImageKind::kUv) options.uv = true;
        pos = comma + 1;
      }
    }
    const RenderedScene rendered = RenderScene(scene, options);
    const double render_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    std::filesystem::create_directories(out_dir);
    // Write every file under a temporary name first and rename them all at the end, so a failure
    // leaves neither a partial file nor a mixed set of old and new images.
    std::map<std::string, std::string> files;
    PendingFiles pending;
    auto stage = [&](const char* name, const cv::Mat& image) {
      if (image.empty()) return;
      const std::string file = std::string(name) + ".tiff";
      WriteImage(pending.Add((std::filesystem::path(out_dir) / file).string()), image);
      files[name] = file;
    };
    stage("white", rendered.white);
    stage("polarized", rendered.polarized);
    stage("uv", rendered.uv);
    pending.AddBytes((std::filesystem::path(out_dir) / "truth.json").string(),
                     MakeTruth(scene, rendered, files).dump(1) + "\n");
    pending.Commit();
    const double total_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    int loaded = 0, unresolved = 0;
    double mean_pressure = 0.0;
    for (const GrainRenderInfo& g : rendered.grains) {
      loaded += g.loaded;
      unresolved += g.unresolved_pixels > 0;
      mean_pressure += g.pressure_N_per_m;
    }
    if (!rendered.grains.empty()) mean_pressure /= static_cast<double>(rendered.grains.size());
    std::printf("scene      %s: %zu grains (%d loaded), %d x %d px at %.3g px/mm\n",
                scene_path.c_str(), scene.grains.size(), loaded, scene.image.width,
                scene.image.height, scene.image.px_per_mm);
    std::printf("pressure   mean %.4g N/m over all grains\n", mean_pressure);
    std::printf(
        "stress     %lld evaluations, %lld pixels supersampled, %lld unresolved "
        "(in %d grains)\n",
        static_cast<long long>(rendered.stats.stress_evaluations),
        static_cast<long long>(rendered.stats.supersampled_pixels),
        static_cast<long long>(rendered.stats.unresolved_pixels), unresolved);
    std::printf("wrote      ");
    for (const auto& [name, file] : files) std::printf("%s ", file.c_str());
    std::printf("truth.json in %s\n", out_dir.c_str());
    std::printf("time       %.3f s render, %.3f s total\n", render_s, total_s);
  });
}

}  // namespace fringe
