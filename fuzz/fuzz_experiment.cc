// The experiment manifest (tracking/experiment.h): ParseJson, then ExperimentFromJson. A manifest
// it accepts must survive ExperimentToJson and ExperimentFromJson again (SaveExperiment, then
// LoadExperiment). Paths are only stored, never opened.
#include "fuzz/fuzz_util.h"
#include "tracking/experiment.h"
#include "util/json_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fringe::fuzz::ExpectClearError("experiment", [&] {
    const fringe::Experiment experiment = fringe::ExperimentFromJson(
        fringe::ParseJson(fringe::fuzz::Text(data, size), "experiment.json"), "experiment.json",
        "base");
    fringe::fuzz::ExpectNoError("experiment", "reading back ExperimentToJson", [&] {
      fringe::ExperimentFromJson(fringe::ExperimentToJson(experiment), "written experiment",
                                 "base");
    });
  });
  return 0;
}
