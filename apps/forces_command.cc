// fringe forces --polarized IMG --scene guess.json --out fitted.json: contact forces fitted to
// the fringes, grain by grain (forces/contact_forces.h, docs/forces.md).
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/core.hpp>
#include <set>
#include <sstream>
#include <stdexcept>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "forces/contact_forces.h"
#include "forces/scene_guess.h"
#include "imaging/image_io.h"
#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/scene.h"
#include "pipeline/forces_stage.h"
#include "tracking/contacts.h"
#include "util/atomic_file.h"
#include "util/csv_table.h"
#include "util/json_reader.h"

namespace fringe {
namespace {

// contacts.csv (the columns `fringe track` writes: grain_a, grain_b, wall, confirmed; grain ids
// those of the grains.json): rows not confirmed ("0") are left out. With a step column naming
// more than one step, `step` picks one.
std::vector<ContactGuess> ReadContactGuess(const std::string& path,
                                           const std::vector<GrainRecord>& grains,
                                           int step) {
  const CsvTable t = CsvTable::Load(path);
  const int ca = t.RequiredColumn("grain_a"), cb = t.RequiredColumn("grain_b");
  const int cw = t.Column("wall"), cc = t.Column("confirmed"), cs = t.Column("step");
  std::set<long long> steps;
  if (cs >= 0) {
    for (size_t r = 0; r < t.rows(); ++r) steps.insert(std::llround(t.Number(r, cs)));
  }
  if (steps.size() > 1 && step < 0) {
    throw std::runtime_error(path + ": rows of " + std::to_string(steps.size()) +
                             " steps; name one with --step");
  }
  std::map<int, int> index;
  for (size_t i = 0; i < grains.size(); ++i) index[grains[i].id] = static_cast<int>(i);
  auto grain = [&](size_t r, int column) {
    const double v = t.Number(r, column);
    const auto it = index.find(static_cast<int>(std::llround(v)));
    if (v != std::round(v) || it == index.end())
      t.Fail(r, column, "no grain with this id in the grains");
    return it->second;
  };
  std::vector<ContactGuess> out;
  for (size_t r = 0; r < t.rows(); ++r) {
    if (cs >= 0 && step >= 0 && std::llround(t.Number(r, cs)) != step) continue;
    if (cc >= 0 && t.Field(r, cc) == "0") continue;
    ContactGuess g;
    g.a = grain(r, ca);
    const double b = t.Number(r, cb);
    if (b >= 0) {
      g.b = grain(r, cb);
    } else {
      if (cw < 0 || t.Field(r, cw).empty()) t.Fail(r, cb, "a wall contact (-1) names no wall");
      const std::string w = t.Field(r, cw);
      for (WallSide side :
           {WallSide::kXLeft, WallSide::kXRight, WallSide::kYTop, WallSide::kYBottom}) {
        if (ToString(side) == w) g.wall = SceneWall(side);
      }
      if (g.wall == Wall::kNone) t.Fail(r, cw, "not x_left, x_right, y_top or y_bottom");
    }
    out.push_back(g);
  }
  return out;
}

}  // namespace

int RunForces(int argc, char** argv) {
  CLI::App app(
      "Fit every contact force of a scene's grains to a polarized image: the renderer run "
      "backwards. Writes the scene with the fitted forces (fringe synth render redraws it), its "
      "per-grain figures beside it (OUT.fit.json) and optionally a CSV.",
      argv[0]);
  std::string polarized, scene_path, out, config_path, csv_path, overlay_path;
  std::string grains_path, contacts_path, walls_mode = "packing";
  int threads = 0, step = -1;
  double px_per_mm = 0.0;
  bool confirmed_only = false;
  app.add_option("--polarized", polarized, "polarized image (file or file:channel)")->required();
  app.add_option("--scene", scene_path,
                 "guess: a fringe.scene/1 with grains, radii and contact angles (forces ignored) "
                 "and the polarized image's description and effects; with --grains, only its "
                 "optics (image scale, material, polarized image, effects) are used");
  app.add_option("--grains", grains_path,
                 "guess from a detected step: grains.json (fringe detect); contacts from the "
                 "tracking rule, confirmed on the polarized image's G2 (docs/tracking.md)");
  app.add_option("--contacts", contacts_path,
                 "with --grains: contacts.csv (grain_a, grain_b, wall, confirmed; the grains' "
                 "ids) instead of the rule");
  app.add_flag("--confirmed-only", confirmed_only,
               "with --grains and the rule: only the contacts G2 confirms (default: every "
               "candidate, the fit decides; G2 misses the strongest contacts, whose fringes the "
               "camera does not resolve)");
  app.add_option("--step", step, "with --contacts: the step of contacts.csv to use");
  app.add_option("--walls", walls_mode,
                 "with --grains: packing (walls at the packing's extremes) or none")
      ->check(CLI::IsMember({"packing", "none"}));
  app.add_option("--px-per-mm", px_per_mm,
                 "with --grains: image scale (default: the grains.json's, else the --scene's)")
      ->check(CLI::PositiveNumber);
  app.add_option("--out", out, "fitted scene JSON")->required();
  app.add_option("--config", config_path, "JSON with a \"forces\" object (ForceFitOptions)");
  app.add_option("--csv", csv_path, "per-contact table");
  app.add_option("--overlay", overlay_path,
                 "PNG: the measured image, the fitted scene redrawn (noise-free, each grain with "
                 "its fitted gain and offset) and their difference (x4, mid-gray = 0), side by "
                 "side");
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
    if (scene_path.empty() && grains_path.empty())
      throw std::runtime_error("give --scene (a guess) or --grains (a detected step)");
    if (grains_path.empty() &&
        (!contacts_path.empty() || px_per_mm > 0.0 || step >= 0 || confirmed_only))
      throw std::runtime_error(
          "--contacts, --step, --px-per-mm and --confirmed-only go with --grains");
    const cv::Mat image = ReadImage(polarized);
    if (image.channels() != 1)
      throw std::runtime_error(polarized + ": " + std::to_string(image.channels()) +
                               " channels; name one (" + polarized + ":green)");
    Scene scene;
    nlohmann::json guess_report = nullptr;
    if (!scene_path.empty()) {
      scene = LoadScene(scene_path);
      if (!scene.polarized)
        throw std::runtime_error(scene_path +
                                 ": the scene describes no polarized image (\"polarized\")");
    }
    if (!grains_path.empty()) {
      // The guess from a detected step; the optics from --scene or the defaults.
      const nlohmann::json gj = LoadJsonFile(grains_path);
      const std::vector<GrainRecord> grains = GrainsFromJson(gj, grains_path);
      if (grains.empty()) throw std::runtime_error(grains_path + ": no grains");
      if (scene_path.empty()) {
        scene.image.width = image.cols;
        scene.image.height = image.rows;
        scene.polarized = PolarizedImageSpec{};
        scene.polarized->bit_depth = image.depth() == CV_8U ? 8 : image.depth() == CV_16U ? 16 : 32;
      }
      std::string scale_source = scene_path.empty() ? "the default" : scene_path;
      if (px_per_mm > 0.0) {
        scene.image.px_per_mm = px_per_mm;
        scale_source = "--px-per-mm";
      } else if (gj.contains("options") && gj["options"].is_object() &&
                 gj["options"].contains("px_per_mm") && gj["options"]["px_per_mm"].is_number() &&
                 gj["options"]["px_per_mm"].get<double>() > 0.0) {
        scene.image.px_per_mm = gj["options"]["px_per_mm"].get<double>();
        scale_source = grains_path;
      }
      std::vector<ContactGuess> guess;
      if (!contacts_path.empty()) {
        guess = ReadContactGuess(contacts_path, grains, step);
        guess_report = {{"source", contacts_path}, {"contacts", guess.size()}};
      } else {
        const ContactOptions co;
        std::optional<Walls> walls;
        if (walls_mode == "packing") walls = WallsFromPacking(grains);
        ContactRule rule;
        std::vector<GrainContact> found = FindContacts(grains, walls, co, &rule);
        int confirmed = 0;
        ConfirmContacts(grains, ContactG2Map(image), co, &found, &rule);
        for (const GrainContact& c : found) {
          confirmed += c.confirmed.value_or(false);
          if (confirmed_only && !c.confirmed.value_or(false)) continue;
          ContactGuess g;
          g.a = c.a;
          g.b = c.b;
          g.wall = SceneWall(c.wall);
          guess.push_back(g);
        }
        guess_report = {{"source", "rule"},
                        {"walls", walls_mode},
                        {"candidates", found.size()},
                        {"confirmed", confirmed},
                        {"confirmed_only", confirmed_only},
                        {"contacts", guess.size()},
                        {"offset_px", rule.offset_px},
                        {"tolerance_px", rule.tolerance_px},
                        {"baseline_g2", rule.baseline_g2},
                        {"threshold_g2", rule.threshold_g2}};
      }
      guess_report["px_per_mm"] = scene.image.px_per_mm;
      guess_report["px_per_mm_from"] = scale_source;
      try {
        scene = SceneFromDetection(grains, guess, scene);
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error((contacts_path.empty() ? grains_path : contacts_path) + ": " +
                                 e.what());
      }
      if (scene_path.empty()) scene_path = grains_path;
    }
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
        {"guess", guess_report},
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
      cv::Mat model = RenderScene(redraw, ro).polarized;
      // Each fitted grain's light as the fit found it: gain x model + offset inside the grain.
      for (const GrainForceFit& f : fits) {
        const Grain& g = fitted.grains[f.grain_index];
        const int x0 = std::max(0, static_cast<int>(std::floor(g.x_px - g.radius_px)));
        const int x1 = std::min(model.cols - 1, static_cast<int>(std::ceil(g.x_px + g.radius_px)));
        const int y0 = std::max(0, static_cast<int>(std::floor(g.y_px - g.radius_px)));
        const int y1 = std::min(model.rows - 1, static_cast<int>(std::ceil(g.y_px + g.radius_px)));
        for (int y = y0; y <= y1; ++y) {
          float* row = model.ptr<float>(y);
          for (int x = x0; x <= x1; ++x) {
            if (std::hypot(x - g.x_px, y - g.y_px) <= g.radius_px)
              row[x] = static_cast<float>(f.gain * row[x] + f.offset);
          }
        }
      }
      const cv::Mat measured = ToUnitFloat(image);
      cv::Mat diff = (measured - model) * 4.0 + 0.5;
      cv::Mat strip;
      cv::hconcat(std::vector<cv::Mat>{measured, model, diff}, strip);
      strip.convertTo(overlay, CV_8U, 255.0);
    }
    std::ostringstream csv;
    csv << "grain_id,contact,angle_rad,partner_id,wall,normal_N,normal_se_N,tangential_N,"
           "tangential_se_N,chi2,flags,residual_rms\n";
    for (const GrainForceFit& f : fits) {
      const Grain& g = scene.grains[f.grain_index];
      std::string flags;
      for (const std::string& s : f.flags) flags += (flags.empty() ? "" : ";") + s;
      for (size_t k = 0; k < f.contacts.size(); ++k) {
        const Contact& c = g.contacts[k];
        char line[512];
        std::snprintf(line, sizeof line, "%d,%zu,%.6f,%d,%s,%.6g,%.3g,%.6g,%.3g,%.4g,%s,%.4g\n",
                      g.id, k, f.contacts[k].angle_rad, c.partner_id, ToString(c.wall).c_str(),
                      f.contacts[k].normal_N, f.contacts[k].normal_se_N, f.contacts[k].tangential_N,
                      f.contacts[k].tangential_se_N, f.chi2, flags.c_str(),
                      f.contacts[k].residual_rms);
        csv << line;
      }
    }
    // Every output under a temporary name first, renamed together at the end.
    PendingFiles pending;
    pending.AddBytes(out, SceneToJson(fitted).dump(1) + "\n");
    pending.AddBytes(out + ".fit.json", report.dump(1) + "\n");
    if (!csv_path.empty()) pending.AddBytes(csv_path, csv.str());
    if (!overlay.empty()) WriteImage(pending.Add(overlay_path), overlay);
    pending.Commit();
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
