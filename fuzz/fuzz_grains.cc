// The grains table (imaging/step_detector.h, grains.json "fringe.grains/1"): ParseJson, then
// GrainsFromJson, G2OperatorFromGrainsJson and GrainsJsonPoorDetection, each on its own.
#include <optional>

#include "fuzz/fuzz_util.h"
#include "imaging/step_detector.h"
#include "util/json_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::optional<nlohmann::json> parsed;
  fringe::fuzz::ExpectClearError(
      "grains", [&] { parsed = fringe::ParseJson(fringe::fuzz::Text(data, size), "grains.json"); });
  if (!parsed) return 0;
  const nlohmann::json& json = *parsed;
  fringe::fuzz::ExpectClearError("grains", [&] { fringe::GrainsFromJson(json, "grains.json"); });
  fringe::fuzz::ExpectClearError("grains",
                                 [&] { fringe::G2OperatorFromGrainsJson(json, "grains.json"); });
  fringe::fuzz::ExpectClearError("grains", [&] { fringe::GrainsJsonPoorDetection(json); });
  return 0;
}
