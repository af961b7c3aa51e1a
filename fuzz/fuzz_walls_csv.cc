// The steps CSV of `fringe manifest` (tracking/experiment_pattern.h: step, walls and/or strain,
// direction): read only inside ExperimentFromPattern, so the bytes go to a scratch file and the
// scan runs on a scratch folder holding the images of steps 0, 1 and 2 (empty files: the scan
// never opens them). A manifest it builds must survive ExperimentToJson and ExperimentFromJson.
#include <filesystem>
#include <fstream>

#include "fuzz/fuzz_util.h"
#include "tracking/experiment.h"
#include "tracking/experiment_pattern.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string folder = [] {
    const std::string images = fringe::fuzz::ScratchDir() + "/images";
    std::filesystem::create_directories(images);
    for (int step = 0; step < 3; ++step) {
      std::ofstream(images + "/step_" + std::to_string(step) + ".tif");
    }
    return images;
  }();
  static fringe::fuzz::ScratchFile file("steps.csv");
  fringe::PatternScanOptions options;
  options.folder = folder;
  options.pattern = "step_%d.tif";
  options.steps_csv = file.Write(data, size);
  options.px_per_mm = 10.0;
  options.manifest_dir = fringe::fuzz::ScratchDir();
  fringe::fuzz::ExpectClearError("walls_csv", [&] {
    const fringe::PatternScan scan = fringe::ExperimentFromPattern(options);
    fringe::fuzz::ExpectNoError("walls_csv", "reading back ExperimentToJson", [&] {
      fringe::ExperimentFromJson(fringe::ExperimentToJson(scan.experiment), "written manifest",
                                 options.manifest_dir);
    });
  });
  return 0;
}
