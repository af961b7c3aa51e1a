// The calibration run (`fringe calibrate`) as a library call: the (G2, P) points of one source
// (pairs measured elsewhere, images of loaded grains, or rendered disks under known loads), the
// fitted curve P(G2) (calibration/calibration.h, docs/calibration.md), one curve per diameter
// when rendered disks come in several, then calibration.json, the points as CSV and the report
// plot. Nothing here prints: each fitted curve is handed to a callback, the rest is the summary.
#ifndef FRINGE_PIPELINE_CALIBRATE_H_
#define FRINGE_PIPELINE_CALIBRATE_H_

#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibration.h"
#include "imaging/grain_g2.h"
#include "imaging/step_detector.h"
#include "imaging/synthetic/calibration_scenes.h"

namespace fringe {

enum class CalibrationSource { kPairs, kImages, kSynthetic };
std::string ToString(CalibrationSource source);  // "pairs", "images", "synthetic"
CalibrationSource CalibrationSourceFromString(const std::string& name);

struct CalibrateOptions {
  CalibrationSource source = CalibrationSource::kPairs;  // where the (G2, P) points come from
  // The source's file: a g2,pressure[,sigma] CSV, a fringe.calibration_images/1 JSON, or the
  // optics JSON of the rendered disks; required.
  std::string input;
  // kPairs: the operator that measured their G2, recorded so the calibration refuses G2 of
  // another; unset = unknown (any accepted, with a warning in the calibration).
  std::optional<GradientOperator> pairs_g2_operator;
  StepOptions detect;         // kImages, kSynthetic: how G2 is measured, as for fringe detect
  std::string detect_config;  // kImages: detect's file or preset, recorded; "" = the defaults
  CalibrationOptions fit;     // the fit (model, bootstrap, seed, ...)
  std::string out;            // calibration.json to write; required
  // The report plot, ending in .png or .svg; with several curves one file each, "_<label>"
  // before the extension. "" = none.
  std::string report;
  std::string points;  // CSV of the (G2, P) points of every curve; "" = none

  void Check() const;  // throws std::invalid_argument "CalibrateOptions.field = value: must be ..."
};

// The points of one curve, and what they came from.
struct CalibrationCurveData {
  std::vector<CalibrationPoint> points;
  nlohmann::json data;              // the calibration's data_summary: source, file, ...
  std::optional<double> radius_px;  // the disks' radius (rendered disks), px
  std::string label;                // "" for a single curve, "d<diameter_mm>" for one of several
};

// The points of rendered disks under known loads, G2 measured with `g2`; *saturated gets the
// number of disks with saturated pixels. The renderer's calibration lives above this library
// (beside the calibration studies), so the caller hands it in.
using SyntheticPointsRenderer = std::function<std::vector<CalibrationPoint>(
    const CalibrationOptics& optics, const G2Options& g2, int* saturated)>;

// Called after each curve is fitted, before anything is written.
using CurveFitted =
    std::function<void(const CalibrationCurveData& curve, const Calibration& calibration)>;

struct CalibrateSummary {
  Calibration result;                // written to `out` (the classes of several curves)
  std::vector<Calibration> curves;   // one per curve, as fitted
  std::vector<std::string> reports;  // the report plots written
  std::vector<std::string> written;  // every file written, `out` first
};

// The curves of options.source (kSynthetic needs `render`). Throws std::runtime_error naming the
// file (and the row or key).
std::vector<CalibrationCurveData> MeasureCalibrationCurves(const CalibrateOptions& options,
                                                           const SyntheticPointsRenderer& render);

// Measures, fits each curve (`fitted` after each, may be empty), then writes calibration.json,
// the points and the report plots. Throws std::invalid_argument from options.Check(),
// std::runtime_error for bad input.
CalibrateSummary CalibrateFromFiles(const CalibrateOptions& options,
                                    const SyntheticPointsRenderer& render,
                                    const CurveFitted& fitted = {});

}  // namespace fringe

#endif  // FRINGE_PIPELINE_CALIBRATE_H_
