// fringe track EXPERIMENT.json --out DIR: links the grains of every step of an experiment
// manifest into persistent tracks, with contacts and coordination, and writes tracks.csv,
// contacts.csv, steps.csv and summary.json (tracking/, docs/tracking.md).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "tracking/experiment.h"
#include "tracking/tables.h"
#include "tracking/tracker.h"
#include "util/atomic_file.h"
#include "util/json_reader.h"

namespace fringe {

int RunTrack(int argc, char** argv) {
  CLI::App app(
      "Link the grains of every step of an experiment manifest (fringe.experiment/1) into "
      "persistent tracks, find contacts and Z, and write tracks.csv, contacts.csv, steps.csv and "
      "summary.json (docs/tracking.md).",
      argv[0]);
  std::string manifest, out, config, affine;
  double gap = -1.0, gate = -1.0, confirm_g2 = -1.0;
  bool no_bridge = false, no_confirm = false, no_walls = false, quiet = false;
  app.add_option("experiment", manifest, "experiment manifest (fringe.experiment/1)")->required();
  app.add_option("--out", out, "folder for the tables (created if missing)")->required();
  app.add_option("--config", config,
                 "options JSON: {\"link\": {...}, \"contacts\": {...}, \"detect\": {...}}");
  app.add_option("--gap", gap,
                 "contact when centre distance < R_i + R_j + gap, px (default: from the frame, "
                 "docs/tracking.md)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--gate", gate, "largest link residual, px (default: one median grain radius)")
      ->check(CLI::PositiveNumber);
  app.add_option("--affine", affine, "affine map source: auto, walls, fit or none")
      ->check(CLI::IsMember({"auto", "walls", "fit", "none"}));
  app.add_option("--confirm-g2", confirm_g2,
                 "least mean G2 (1/px^2) at both ends of a confirmed contact")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--no-bridge", no_bridge, "do not link grains missed for one step");
  app.add_flag("--no-confirm", no_confirm, "do not check contacts on the polarized image");
  app.add_flag("--no-walls", no_walls, "no wall contacts");
  app.add_flag("--quiet", quiet, "print only the summary");

  return RunCommand(app, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const Experiment experiment = LoadExperiment(manifest);
    TrackOptions options;
    if (!config.empty()) options = TrackOptionsFromJson(LoadJsonFile(config), config);
    if (gap >= 0.0) {
      options.contacts.gap_px = gap;
      options.contacts.gap_auto = false;
    }
    if (gate > 0.0) options.link.gate_px = gate;
    if (!affine.empty()) options.link.affine = AffineSourceFromString(affine);
    if (confirm_g2 >= 0.0) options.contacts.confirm_g2 = confirm_g2;
    if (no_bridge) options.link.bridge = false;
    if (no_confirm) options.contacts.confirm = false;
    if (no_walls) options.contacts.walls = false;
    options.Check();

    const bool created = !std::filesystem::exists(out);
    std::error_code error;
    std::filesystem::create_directories(out, error);
    if (error) throw std::runtime_error(out + ": cannot create the folder: " + error.message());
    try {
      Tracker tracker(experiment.px_per_mm, options);
      TrackTableFiles files(out);
      PoorDetectionGate gate;
      auto write = [&](const StepTables& t) {
        if (!quiet && t.step.poor_detection) {
          std::printf("warning    step %d: poor_detection (see steps.csv)\n", t.step.step);
        }
        files.Write(t, experiment.px_per_mm);
      };
      for (size_t k = 0; k < experiment.steps.size(); ++k) {
        LoadedStep loaded;
        try {
          loaded = LoadStep(experiment, k, options);
        } catch (const std::exception& e) {
          throw std::runtime_error(manifest + ": /steps/" + std::to_string(k) + ": " + e.what());
        }
        if (!quiet) {
          for (const std::string& w : loaded.warnings) {
            std::printf("warning    step %d: %s\n", experiment.steps[k].index, w.c_str());
          }
        }
        StepTables tables;
        try {
          tables = tracker.Add(experiment.steps[k], loaded.grains,
                               loaded.g2_map.empty() ? nullptr : &loaded.g2_map);
        } catch (const std::runtime_error& e) {
          throw std::runtime_error(manifest + ": " + e.what());
        }
        if (auto done = gate.Push(std::move(tables), loaded.poor_detection)) write(*done);
      }
      if (auto last = gate.Flush()) write(*last);
      files.Commit();
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      nlohmann::json summary = TrackSummaryToJson(tracker.totals(), options, experiment.px_per_mm);
      summary["experiment"] = manifest;
      summary["files"] = {"tracks.csv", "contacts.csv", "steps.csv"};
      summary["time_s"] = seconds;
      WriteFileAtomic((std::filesystem::path(out) / "summary.json").string(),
                      summary.dump(1) + "\n");

      const TrackTotals& t = tracker.totals();
      std::printf("steps      %d, %lld grain rows, %d tracks\n", t.steps, t.grain_rows, t.tracks);
      std::printf("links      %lld matched (%lld bridged), %lld new, %lld lost, %lld ended\n",
                  t.matched, t.bridged, t.new_tracks, t.lost, t.ended);
      std::printf("residual   largest %.4g px (affine:", t.max_residual_px);
      for (const auto& [source, count] : t.affine_sources) {
        std::printf(" %s %d", source.c_str(), count);
      }
      std::printf(" steps)\n");
      std::printf("contacts   %lld pairs, %lld walls", t.pair_contacts, t.wall_contacts);
      if (t.steps_confirmed > 0) {
        std::printf(", %lld confirmed on G2 over %d steps", t.confirmed_contacts,
                    t.steps_confirmed);
      }
      if (t.z_steps > 0) {
        std::printf("; mean Z %.3f\n", t.z_sum / t.z_steps);
      } else {
        std::printf("; no force-bearing grains\n");
      }
      std::printf("wrote      %s/{tracks,contacts,steps}.csv, summary.json\n", out.c_str());
      std::printf("time       %.3f s\n", seconds);
    } catch (...) {
      if (created) std::filesystem::remove(out, error);  // only if still empty
      throw;
    }
  });
}

}  // namespace fringe
