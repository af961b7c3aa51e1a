// fringe bench accuracy: sweeps every accuracy knob of the image stages, the renderer and the
// contact-force fit on a seeded reference scene, and writes what each costs in time
// (studies/accuracy_sweep.h, studies/accuracy_report.h).
// fringe bench g2-operators: how well each G^2 operator ranks the load on images that are not
// clean (studies/g2_operator_sweep.h).
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "studies/accuracy_report.h"
#include "studies/accuracy_sweep.h"
#include "studies/g2_operator_sweep.h"
#include "util/atomic_file.h"

namespace fringe {
namespace {

std::vector<std::string> SplitList(const std::string& text) {
  std::vector<std::string> items;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) items.push_back(item);
  }
  return items;
}

// Per stage: the configurations on its Pareto front, and where each preset's row sits.
void PrintFronts(const AccuracySweepResult& result) {
  for (const std::string& stage : AccuracyStages()) {
    std::string front, presets;
    for (const SweepRow& r : result.rows) {
      if (r.stage != stage) continue;
      if (r.on_front) front += (front.empty() ? "" : "; ") + r.config;
      for (const std::string& p : r.presets) {
        presets += " " + p +
                   (stage == "step"           ? ""
                    : r.on_front              ? " (on the front)"
                    : r.on_front_within_noise ? " (on the front within timing noise)"
                                              : " (NOT on the front)");
      }
    }
    if (front.empty() && presets.empty()) continue;
    std::printf("%-19s front: %s\n", stage.c_str(), front.empty() ? "-" : front.c_str());
    if (!presets.empty()) std::printf("%-19s presets:%s\n", "", presets.c_str());
  }
}

}  // namespace

int RunBenchAccuracy(int argc, char** argv) {
  CLI::App app(
      "Measure what accuracy costs in time: render a seeded reference scene, then time every "
      "accuracy knob of centres, G2, orientation, the renderer and the contact-force fit (median "
      "of --runs calls; forces: each grain fitted once per configuration) and score it against "
      "the truth. Writes accuracy.md, accuracy_<stage>.md, accuracy.json and a plot of time "
      "against error (accuracy.png, accuracy.svg) into --out, with the Pareto front of time and "
      "error marked per stage.",
      argv[0]);
  AccuracySweepOptions options;
  std::string size = "full", out = "bench-accuracy", stages;
  app.add_option("--size", size,
                 "full: the 5184 x 3456 frame with 1000 grains (minutes); small: 1296 x 864 px, "
                 "50 grains")
      ->capture_default_str()
      ->check(CLI::IsMember({"full", "small"}));
  app.add_option("--out", out, "folder to write the tables and accuracy.json into")
      ->capture_default_str();
  app.add_option("--runs", options.runs, "timed calls per configuration (median); >= 5 to publish")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  app.add_option("--stages", stages,
                 "comma-separated subset: detection, g2, orientation, renderer (or "
                 "renderer_polarized, renderer_uv), step, forces; default all");
  app.add_flag("--quick", options.quick,
               "two or three configurations per stage (forces: two) and a 4-setting HoughCircles "
               "grid (tests)");
  app.add_option("--error-tolerance", options.error_tolerance,
                 "relative error difference for the 'front within noise' mark")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--timing-tolerance", options.timing_tolerance,
                 "relative timing jitter for the 'front within noise' mark")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 10.0));

  return RunCommand(app, argc, argv, [&] {
    options.size = BenchSizeFromString(size);
    options.stages = SplitList(stages);
    try {
      options.Check();
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("--stages: ") + e.what());
    }
    options.progress = [](const std::string& line) {
      std::fprintf(stderr, "  %s\n", line.c_str());
    };
    const AccuracySweepResult result = RunAccuracySweep(options);
    const std::vector<OutputFile> files = AccuracyFiles(result);
    // Everything is computed before the first file is written; each file is written atomically.
    std::filesystem::create_directories(out);
    for (const OutputFile& file : files) {
      WriteFileAtomic((std::filesystem::path(out) / file.name).string(), file.bytes);
    }
    PrintFronts(result);
    std::printf("wrote      %s/{", out.c_str());
    for (size_t i = 0; i < files.size(); ++i)
      std::printf("%s%s", i ? "," : "", files[i].name.c_str());
    std::printf("}\ntime       %.1f s\n", result.total_s);
  });
}

int RunBenchG2Operators(int argc, char** argv) {
  CLI::App app(
      "Rank the G2 operators (four_direction, central, sobel, scharr) by how well per-grain G2 "
      "orders and predicts the load of rendered disks: clean, the rig's blur and noise, strong "
      "noise, JPEG and aliased. Writes g2_operators.md and g2_operators.json into --out.",
      argv[0]);
  G2OperatorSweepOptions options;
  std::string out = "bench-g2-operators", conditions;
  app.add_option("--out", out, "folder to write the tables and g2_operators.json into")
      ->capture_default_str();
  app.add_option("--disks", options.disks, "disks (loads) per condition")
      ->capture_default_str()
      ->check(CLI::Range(8, 10000));
  app.add_option("--contacts", options.contacts, "contacts per disk (2: diametral)")
      ->capture_default_str()
      ->check(CLI::Range(2, 8));
  app.add_option("--seed", options.seed, "disk k uses seed + k")->capture_default_str();
  app.add_option("--conditions", conditions,
                 "comma-separated subset: clean, rig, noise_0.05, jpeg_90, jpeg_75, aliased; "
                 "default all");

  return RunCommand(app, argc, argv, [&] {
    options.conditions = SplitList(conditions);
    try {
      options.Check();
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("--conditions: ") + e.what());
    }
    options.progress = [](const std::string& line) {
      std::fprintf(stderr, "  %s\n", line.c_str());
    };
    const G2OperatorSweepResult result = RunG2OperatorSweep(options);
    const std::string md = G2OperatorMarkdown(result);
    std::filesystem::create_directories(out);
    WriteFileAtomic((std::filesystem::path(out) / "g2_operators.md").string(), md);
    WriteFileAtomic((std::filesystem::path(out) / "g2_operators.json").string(),
                    G2OperatorToJson(result).dump(1) + "\n");
    std::printf("%s", md.c_str());
    std::printf("wrote      %s/{g2_operators.md,g2_operators.json}\n", out.c_str());
  });
}

}  // namespace fringe
