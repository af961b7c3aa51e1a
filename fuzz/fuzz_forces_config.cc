// The forces stage's configuration (pipeline/forces_stage.h, the "forces" object of a process
// config): ParseJson, then ForcesStageConfigFromJson, whose options must then pass their Check().
// Its "optics" names a scene file relative to the base folder: the scratch folder holds a small
// valid one, optics.json, so that an input naming it reaches the rest of the reader.
#include <fstream>

#include "forces/contact_forces.h"
#include "fuzz/fuzz_util.h"
#include "pipeline/forces_stage.h"
#include "util/json_reader.h"

namespace {

constexpr const char kOpticsScene[] = R"({"schema": "fringe.scene/1",
  "image": {"width": 64, "height": 48, "px_per_mm": 4.0},
  "grains": [{"id": 0, "x": 32, "y": 24, "radius": 10}],
  "images": {"polarized": {"bit_depth": 16}}})";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool optics_written = [] {
    std::ofstream(fringe::fuzz::ScratchDir() + "/optics.json") << kOpticsScene;
    return true;
  }();
  (void)optics_written;
  fringe::fuzz::ExpectClearError("forces_config", [&] {
    const fringe::ForcesStageConfig config = fringe::ForcesStageConfigFromJson(
        fringe::ParseJson(fringe::fuzz::Text(data, size), "process.json"), "process.json",
        fringe::fuzz::ScratchDir());
    config.fit.Check();
  });
  return 0;
}
