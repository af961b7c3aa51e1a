// Where calibration points come from: a table of (G^2, P) pairs, or images of grains under known
// loads measured exactly as `fringe detect` measures a step.
#ifndef FRINGE_CALIBRATION_CALIBRATION_DATA_H_
#define FRINGE_CALIBRATION_CALIBRATION_DATA_H_

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibration.h"
#include "imaging/step_detector.h"

namespace fringe {

// A CSV with columns g2 and pressure, and optionally sigma (any order, other columns ignored).
// Errors name the file, the line and the column.
std::vector<CalibrationPoint> CalibrationPointsFromCsv(const std::string& text,
                                                       const std::string& source);
std::vector<CalibrationPoint> LoadCalibrationPairs(const std::string& path);

// The pressure of a disk of radius R under two opposite diametral loads F (docs/physics.md, "Grain
// pressure, energy and G²": P = sum F / (2 pi R) = F / (pi R)), in N/m.
double DiametralPressureNPerM(double force_N, double radius_px, double px_per_mm);

// calib.json ("schema": "fringe.calibration_images/1"):
// {"schema": ..., "px_per_mm": 9.4,
//  "images": [{"polarized": "disk01.tiff", "white": "disk01_white.tiff",
//              "grains": [{"x": 120.5, "y": 98.0, "radius": 74.6, "force_N": 2.0}]}]}
// Per grain: the load as force_N (two opposite diametral loads) or pressure (N/m); the centre
// (x, y, px) and radius (px) may be omitted when the image entry has a white image, from which
// the centres are then detected (an entry without x, y takes the detected grain nearest the
// image centre; one without radius takes the detected radius of the grain at x, y). Paths are
// relative to the file.
struct CalibrationGrain {
  std::optional<double> x_px, y_px, radius_px;
  std::optional<double> force_N;
  std::optional<double> pressure_N_per_m;
  std::string pointer;  // "/images/0/grains/1", for messages
};
struct CalibrationImage {
  std::string polarized;  // reference (file or file:channel), resolved against the file's folder
  std::string white;      // optional
  std::vector<CalibrationGrain> grains;
};
struct CalibrationImageSet {
  std::string source;
  double px_per_mm = 0.0;
  std::vector<CalibrationImage> images;
};
CalibrationImageSet CalibrationImageSetFromJson(const nlohmann::json& json,
                                                const std::string& source,
                                                const std::string& base_dir);
CalibrationImageSet LoadCalibrationImageSet(const std::string& path);

// Reads each image, measures every grain's G^2 with DetectStep (so with `options.g2` exactly as
// `fringe detect --config` would), and pairs it with its known pressure. Saturated grains are
// kept (the valid-range search deals with saturation) and counted in *saturated if given.
std::vector<CalibrationPoint> MeasureCalibrationImages(const CalibrationImageSet& set,
                                                       const StepOptions& options,
                                                       int* saturated = nullptr);

}  // namespace fringe

#endif  // FRINGE_CALIBRATION_CALIBRATION_DATA_H_
