// fringe forces --polarized IMG --scene guess.json --out fitted.json: contact forces fitted to
// the fringes, grain by grain (forces/contact_forces.h, docs/forces.md).
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <opencv2/core.hpp>
#include <sstream>
#include <stdexcept>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "forces/contact_forces.h"
#include "imaging/atomic_file.h"
#include "imaging/image_io.h"
#include "imaging/json_reader.h"
#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/scene.h"

namespace fringe {

int RunForces(int argc, char** argv) {
  CLI::App app(
      "Fit every contact force of a scene's grains to a polarized image: the renderer run "
      "backwards. Writes the scene with the fitted forces (fringe synth render redraws it), its "
      "per-grain figures beside it (OUT.fit.json) and optionally a CSV.",
      argv[0]);
  std::string polarized, scene_path, out, config_path, csv_path, overlay_path;
  int threads = 0;
  app.add_option("--polarized", polarized, "polarized image (file or file:channel)")->required();
  app.add_option("--scene", scene_path,
                 "guess: a fringe.scene/1 with grains, radii and contact angles (forces ignored) "
                 "and the polarized image's description and effects")
      ->required();
  app.add_option("--out", out, "fitted scene JSON")->required();
  app.add_option("--config", config_path, "JSON with a \"forces\" object (ForceFitOptions)");
  app.add_option("--csv", csv_path, "per-contact table");
  app.add_option("--overlay", overlay_path,
                 "PNG: the measured image, the fitted scene redrawn (noise-free) and their "
                 "difference (x4, mid-gray = 0), side by side");
  app.add_option("--threads", threads, "grains fitted in parallel (default: the config's, 1)");

  return RunCommand(app, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    ForceFitOptions options;
    if (!config_path.empty()) {
      const nlohmann::json config = LoadJsonFile(config_path);
      if (!config.is_object() || !config.contains("forces"))
        throw std::runtime_error(config_path + ": no \"forces\" object");
      options = ForceFitOptionsFromJson(config.at("forces"), config_path + " (forces)");
    }
    if (threads != 0) {
      options.threads = threads;
      try {
        options.Check();
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error(std::string("--threads: ") + e.what());
      }
    }
    Scene scene = LoadScene(scene_path);
    if (!scene.polarized)
      throw std::runtime_error(scene_path +
                               ": the scene describes no polarized image (\"polarized\")");
    const cv::Mat image = ReadImage(polarized);
    if (image.channels() != 1)
      throw std::runtime_error(polarized + ": " + std::to_string(image.channels()) +
                               " channels; name one (" + polarized + ":green)");
    if (image.cols != scene.image.width || image.rows != scene.image.height) {
      std::ostringstream m;
      m << polarized << ": " << image.cols << " x " << image.rows << " px, but " << scene_path
        << " describes " << scene.image.width << " x " << scene.image.height << " (image.width, "
        << "image.height)";
      throw std::runtime_error(m.str());
    }
    for (const Grain& g : scene.grains) {
      if (g.x_px + g.radius_px < 0 || g.y_px + g.radius_px < 0 ||
          g.x_px - g.radius_px > image.cols - 1 || g.y_px - g.radius_px > image.rows - 1) {
        throw std::runtime_error(scene_path + ": grain " + std::to_string(g.id) +
                                 " lies outside the image (grains[].x_px, y_px)");
      }
    }
    std::vector<GrainForceFit> fits = FitForces(image, scene, options);
    NetworkReport network;
    if (options.network) network = ReconcileContacts(scene, options, &fits);
    const Scene fitted = WithFittedForces(scene, fits);

    nlohmann::json per_grain = nlohmann::json::array();
    int flagged = 0, contacts = 0;
    for (const GrainForceFit& f : fits) {
      per_grain.push_back(GrainForceFitToJson(f));
      flagged += !f.flags.empty();
      contacts += static_cast<int>(f.contacts.size());
    }
    const nlohmann::json report = {
        {"schema", "fringe.forces/1"},
        {"polarized", polarized},
        {"scene", scene_path},
        {"options", ForceFitOptionsToJson(options)},
        {"network", options.network ? NetworkReportToJson(network) : nlohmann::json(nullptr)},
        {"grains", per_grain}};
    // The overlay: measured | fitted (rendered with the scene's optics, no noise) | difference.
    cv::Mat overlay;
    if (!overlay_path.empty()) {
      Scene redraw = fitted;
      std::vector<Effect> kept;
      for (const Effect& e : redraw.effects) {
        if (e.type != EffectType::kGaussianNoise && e.type != EffectType::kPoissonNoise)
          kept.push_back(e);
      }
      redraw.effects = kept;
      redraw.polarized->bit_depth = 32;
      RenderOptions ro;
      ro.white = ro.uv = false;
      const cv::Mat model = RenderScene(redraw, ro).polarized;
      const cv::Mat measured = ToUnitFloat(image);
      cv::Mat diff = (measured - model) * 4.0 + 0.5;
      cv::Mat strip;
      cv::hconcat(std::vector<cv::Mat>{measured, model, diff}, strip);
      strip.convertTo(overlay, CV_8U, 255.0);
    }
    std::ostringstream csv;
    csv << "grain_id,contact,angle_rad,partner_id,wall,normal_N,normal_se_N,tangential_N,"
           "tangential_se_N,chi2,flags\n";
    for (const GrainForceFit& f : fits) {
      const Grain& g = scene.grains[f.grain_index];
      std::string flags;
      for (const std::string& s : f.flags) flags += (flags.empty() ? "" : ";") + s;
      for (size_t k = 0; k < f.contacts.size(); ++k) {
        const Contact& c = g.contacts[k];
        char line[512];
        std::snprintf(line, sizeof line, "%d,%zu,%.6f,%d,%s,%.6g,%.3g,%.6g,%.3g,%.4g,%s\n", g.id, k,
                      c.angle_rad, c.partner_id, ToString(c.wall).c_str(), f.contacts[k].normal_N,
                      f.contacts[k].normal_se_N, f.contacts[k].tangential_N,
                      f.contacts[k].tangential_se_N, f.chi2, flags.c_str());
        csv << line;
      }
    }
    // Every output under a temporary name first, renamed together at the end.
    const std::string tag = ".tmp." + std::to_string(::getpid());
    std::vector<std::pair<std::string, std::string>> pending;
    try {
      pending.emplace_back(out + tag, out);
      WriteFileAtomic(out + tag, SceneToJson(fitted).dump(1) + "\n");
      pending.emplace_back(out + ".fit.json" + tag, out + ".fit.json");
      WriteFileAtomic(out + ".fit.json" + tag, report.dump(1) + "\n");
      if (!csv_path.empty()) {
        pending.emplace_back(csv_path + tag, csv_path);
        WriteFileAtomic(csv_path + tag, csv.str());
      }
      if (!overlay.empty()) {
        const std::string tmp = overlay_path + tag + ".png";
        pending.emplace_back(tmp, overlay_path);
        WriteImage(tmp, overlay);
      }
      for (const auto& [tmp, final_path] : pending) std::filesystem::rename(tmp, final_path);
    } catch (...) {
      for (const auto& p : pending) std::remove(p.first.c_str());
      throw;
    }
    const double s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("forces     %zu grains, %d contacts fitted, %d grains flagged\n", fits.size(),
                contacts, flagged);
    if (options.network) {
      std::printf(
          "network    %d contacts seen from both sides (disagreement %.3g before, 0 after), %d "
          "one-sided; imbalance %.2g -> %.2g\n",
          network.pairs, network.disagreement_before, network.one_sided, network.imbalance_before,
          network.imbalance_after);
    }
    std::printf("wrote      %s, %s.fit.json%s%s%s%s\n", out.c_str(), out.c_str(),
                csv_path.empty() ? "" : ", ", csv_path.c_str(), overlay_path.empty() ? "" : ", ",
                overlay_path.c_str());
    std::printf("time       %.3f s (%.4f s a grain, %d thread(s))\n", s,
                fits.empty() ? 0.0 : s / fits.size(), options.threads);
  });
}

}  // namespace fringe
