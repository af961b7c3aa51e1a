// The calibration loaders (calibration/): one JSON document through all three, each on its own —
// CalibrationFromJson (calibration.json; an accepted one must survive CalibrationToJson and
// CalibrationFromJson again), CalibrationOptionsFromJson (the --fit keys) and
// CalibrationImageSetFromJson (calib.json; paths are only stored here).
#include <optional>

#include "calibration/calibration.h"
#include "calibration/calibration_data.h"
#include "fuzz/fuzz_util.h"
#include "util/json_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::optional<nlohmann::json> parsed;
  fringe::fuzz::ExpectClearError("calibration", [&] {
    parsed = fringe::ParseJson(fringe::fuzz::Text(data, size), "calibration.json");
  });
  if (!parsed) return 0;
  const nlohmann::json& json = *parsed;
  fringe::fuzz::ExpectClearError("calibration", [&] {
    const fringe::Calibration calibration = fringe::CalibrationFromJson(json, "calibration.json");
    fringe::fuzz::ExpectNoError("calibration", "reading back CalibrationToJson", [&] {
      fringe::CalibrationFromJson(fringe::CalibrationToJson(calibration), "written calibration");
    });
  });
  fringe::fuzz::ExpectClearError("calibration",
                                 [&] { fringe::CalibrationOptionsFromJson(json, "fit.json"); });
  fringe::fuzz::ExpectClearError(
      "calibration", [&] { fringe::CalibrationImageSetFromJson(json, "calib.json", "base"); });
  return 0;
}
