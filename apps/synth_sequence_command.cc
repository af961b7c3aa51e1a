// fringe synth sequence --scene packing.json --cycles C --amplitude A --strain-step S --out DIR:
// quasi-static pure shear of a relaxed packing (imaging/synthetic/sequence.h). Writes per step
// DIR/step_NNNNN/{scene,truth,grains}.json, DIR/sequence.csv (strain, energy, Z per step) and,
// last, the manifest DIR/experiment.json that `fringe track` reads.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "imaging/synthetic/scene.h"
#include "imaging/synthetic/sequence.h"
#include "tracking/experiment.h"
#include "util/atomic_file.h"
#include "util/json_reader.h"

namespace fringe {
namespace {

// scene.json -> scene.packing.json (written by `fringe synth packing`), if it exists.
std::string SidecarPath(const std::string& scene_path) {
  const std::string suffix = ".json";
  const bool has_suffix =
      scene_path.size() > suffix.size() &&
      scene_path.compare(scene_path.size() - suffix.size(), suffix.size(), suffix) == 0;
  return (has_suffix ? scene_path.substr(0, scene_path.size() - suffix.size()) : scene_path) +
         ".packing.json";
}

std::string Csv(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

}  // namespace

int RunSynthSequence(int argc, char** argv) {
  CLI::App app(
      "Quasi-static pure shear of a relaxed packing: each step moves the walls and grains "
      "affinely by the strain step and re-minimises with FIRE. Writes each step's scene, truth "
      "and grains.json, sequence.csv and the experiment manifest for `fringe track`.",
      argv[0]);
  SequenceOptions options;
  std::string scene_path, out;
  double stiffness = -1.0;
  bool quiet = false;
  app.add_option("--scene", scene_path, "relaxed packing scene (e.g. from fringe synth packing)")
      ->required();
  app.add_option("--cycles", options.cycles, "shear cycles 0 -> +A -> 0")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  app.add_option("--amplitude", options.amplitude, "strain amplitude A (ln Lx/Lx0)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--strain-step", options.strain_step, "strain per step; must divide A")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--seed", options.seed, "seed of the theta noise")->capture_default_str();
  app.add_option("--stiffness", stiffness,
                 "contact stiffness, N/m (default: the scene's .packing.json, else 25000)")
      ->check(CLI::PositiveNumber);
  app.add_option("--force-tolerance", options.relax.force_tolerance,
                 "FIRE stops when every net force < this x mean contact force")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--rotation-factor", options.rotation_factor,
                 "theta += factor x local rotation of the neighbourhood")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--theta-noise", options.theta_noise_rad, "theta noise per step, rad (sigma)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--out", out, "folder to write (created if missing)")->required();
  app.add_flag("--quiet", quiet, "print only the summary");

  return RunCommand(app, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const Scene scene = LoadScene(scene_path);
    std::string stiffness_from = "--stiffness";
    if (stiffness > 0.0) {
      options.relax.stiffness_N_per_m = stiffness;
    } else if (std::filesystem::exists(SidecarPath(scene_path))) {
      const std::string sidecar = SidecarPath(scene_path);
      const nlohmann::json record = LoadJsonFile(sidecar);
      if (!record.contains("options") || !record["options"].contains("stiffness_N_per_m") ||
          !record["options"]["stiffness_N_per_m"].is_number()) {
        ThrowJsonError(sidecar, "/options/stiffness_N_per_m", "expected a number");
      }
      options.relax.stiffness_N_per_m = record["options"]["stiffness_N_per_m"].get<double>();
      stiffness_from = sidecar;
    } else {
      stiffness_from = "default";
    }
    options.Check();
    if (!scene.cell) {
      throw std::runtime_error(scene_path +
                               ": the scene has no cell; shear needs walls (make it with "
                               "`fringe synth packing`)");
    }
    std::error_code error;
    std::filesystem::create_directories(out, error);
    if (error) throw std::runtime_error(out + ": cannot create the folder: " + error.message());

    Experiment experiment;
    experiment.px_per_mm = scene.image.px_per_mm;
    experiment.base_dir = out;
    std::string table =
        "step,strain,direction,sum_p2,mean_pressure_N_per_m,z,contacts,rattlers,"
        "fire_iterations,converged\n";
    const int total = options.StepCount();
    options.progress = [&](const SequenceProgress& p) {
      if (quiet) return;
      if (p.step % 20 == 0 || p.step + 1 == p.steps) {
        std::printf("step       %d / %d, strain %+.5f, %lld FIRE iterations%s\n", p.step,
                    p.steps - 1, p.strain, p.fire_iterations,
                    p.converged ? "" : " (NOT converged)");
        std::fflush(stdout);
      }
    };
    const SequenceSummary summary = MakeSequence(scene, options, [&](const SequenceStep& step) {
      const std::string name = SequenceStepName(step.index);
      WriteSequenceStep(step, (std::filesystem::path(out) / name).string());
      ExperimentStep e;
      e.index = step.index;
      e.strain = step.strain;
      e.direction = step.direction;
      const Cell& c = *step.scene.cell;
      e.walls = Walls{c.x_left, c.x_right, c.y_top, c.y_bottom};
      e.grains = name + "/grains.json";
      experiment.steps.push_back(e);
      table += std::to_string(step.index) + "," + Csv(step.strain) + "," +
               std::to_string(step.direction) + "," + Csv(step.sum_p2) + "," +
               Csv(step.relax.mean_pressure_N_per_m) + "," + Csv(step.relax.mean_coordination) +
               "," + std::to_string(step.relax.contacts) + "," +
               std::to_string(step.relax.rattlers) + "," +
               std::to_string(step.relax.fire_iterations) + "," +
               (step.relax.converged ? "1" : "0") + "\n";
    });
    WriteFileAtomic((std::filesystem::path(out) / "sequence.csv").string(), table);
    experiment.metadata = {
        {"generator", "fringe synth sequence"},       {"scene", scene_path},
        {"stiffness_from", stiffness_from},           {"options", SequenceOptionsToJson(options)},
        {"fire_iterations", summary.fire_iterations}, {"converged", summary.converged}};
    DeriveReversals(&experiment.steps);
    const std::string manifest = (std::filesystem::path(out) / "experiment.json").string();
    SaveExperiment(experiment, manifest);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    // The stored energy's largest drops between steps (the avalanches to come).
    std::vector<std::pair<double, int>> drops;
    for (int k = 1; k < summary.steps; ++k) {
      const double drop = summary.sum_p2[k - 1] - summary.sum_p2[k];
      if (drop > 0.0) drops.emplace_back(drop, k);
    }
    std::sort(drops.rbegin(), drops.rend());
    double mean = 0.0;
    for (const double e : summary.sum_p2) mean += e;
    mean /= std::max(1, summary.steps);
    std::printf("steps      %d (%d cycles of 2 x %d steps of %.4g, amplitude %.4g), %d grains\n",
                total, options.cycles, options.StepsPerLeg(), options.strain_step,
                options.amplitude, static_cast<int>(scene.grains.size()));
    std::printf("fire       %lld iterations, %s; stiffness %.6g N/m (%s)\n",
                summary.fire_iterations,
                summary.converged ? "every step converged" : "NOT every step converged",
                options.relax.stiffness_N_per_m, stiffness_from.c_str());
    std::printf("energy     sum P^2 mean %.4g (N/m)^2; largest drops:", mean);
    for (size_t i = 0; i < std::min<size_t>(5, drops.size()); ++i) {
      std::printf(" %.3g%% at step %d", 100.0 * drops[i].first / mean, drops[i].second);
    }
    std::printf("\n");
    std::printf("wrote      %s, %s/sequence.csv, %d step folders\n", manifest.c_str(), out.c_str(),
                summary.steps);
    std::printf("time       %.3f s\n", seconds);
  });
}

}  // namespace fringe
