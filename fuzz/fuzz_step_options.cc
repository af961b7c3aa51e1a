// The process/detect options (imaging/step_detector.h): ParseJson, then StepOptionsFromJson (the
// centres', g2 and orientation keys). Accepted options must survive StepOptionsToJson and
// StepOptionsFromJson again (a run writes the options it used; a later run reads them).
#include "fuzz/fuzz_util.h"
#include "imaging/step_detector.h"
#include "util/json_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fringe::fuzz::ExpectClearError("step_options", [&] {
    const fringe::StepOptions options = fringe::StepOptionsFromJson(
        fringe::ParseJson(fringe::fuzz::Text(data, size), "config.json"), "config.json");
    fringe::fuzz::ExpectNoError("step_options", "reading back StepOptionsToJson", [&] {
      fringe::StepOptionsFromJson(fringe::StepOptionsToJson(options), "written options");
    });
  });
  return 0;
}
