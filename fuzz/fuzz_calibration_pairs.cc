// The calibration pairs CSV (calibration/calibration_data.h, `fringe calibrate --pairs`):
// CalibrationPointsFromCsv on the text.
#include "calibration/calibration_data.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fringe::fuzz::ExpectClearError("calibration_pairs", [&] {
    fringe::CalibrationPointsFromCsv(fringe::fuzz::Text(data, size), "pairs.csv");
  });
  return 0;
}
