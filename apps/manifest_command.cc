// fringe manifest FOLDER --pattern P --walls W.csv --px-per-mm K --out experiment.json: the
// fringe.experiment/1 manifest of a folder of images named by a pattern
// (tracking/experiment_pattern.h), for fringe process and fringe track.
#include <filesystem>
#include <iostream>
#include <string>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "apps/manifest_options.h"
#include "tracking/experiment.h"

namespace fringe {

int RunManifest(int argc, char** argv) {
  CLI::App app(
      "Write the experiment manifest (fringe.experiment/1) of a folder of images named by a "
      "pattern, with walls (or strains) per step from a CSV (docs/process.md).",
      argv[0]);
  std::string folder, out;
  PatternScanOptions scan;
  app.add_option("folder", folder, "the images' folder")->required();
  AddPatternOptions(app, &scan, /*required=*/true);
  app.add_option("--out", out, "manifest to write (experiment.json)")->required();
  return RunCommand(app, argc, argv, [&] {
    scan.folder = folder;
    scan.manifest_dir = std::filesystem::path(out).parent_path().string();
    const PatternScan result = ExperimentFromPattern(scan);
    for (const std::string& w : result.warnings) std::cerr << "warning: " << w << "\n";
    if (!scan.manifest_dir.empty()) std::filesystem::create_directories(scan.manifest_dir);
    SaveExperiment(result.experiment, out);
    std::cout << out << ": " << result.experiment.steps.size() << " steps, " << result.files_matched
              << " images\n";
  });
}

}  // namespace fringe
