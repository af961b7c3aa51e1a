// G^2 -> pressure: fitting a calibration to (G^2, P) pairs, with uncertainty and a valid range,
// and applying it to a step's grains.
//
// The fit (FitCalibration):
//  1. Every point is checked (finite, G^2 >= 0, P >= 0, sigma > 0); a bad point is an error
//     naming its row. Fewer than 3 points, or all G^2 equal, is an error.
//  2. Valid range (docs/physics.md, "Grain pressure, energy and G²": G^2 saturates, then
//     falls, once fringes come closer than a few pixels). Points are grouped into load bins (equal
//     P, or runs of `bin_points` points in P order) and the bins walked upwards in P. A bin is
//     accepted when its mean G^2 has risen from the last accepted bin's with a log-log slope e = d
//     ln G^2 / d ln P of at least min_elasticity (a 1 % error in G^2 is then at most a
//     1/min_elasticity % error in P) and at least relative_elasticity x the median e of the steps
//     accepted so far (the onset of the saturation, where the response bends away from its low-load
//     law). A bin that fails does not end the walk: later bins are compared with the last accepted
//     one, so a single noisy bin is bridged. The range ends at the last accepted bin; points beyond
//     it are excluded from the fit and counted, and the calibration's valid G^2 range is [min G^2,
//     max G^2] of the points kept. Bins at loads so small that G^2 is not yet above the noise (mean
//     G^2 <= 0 after noise correction) take no part in the walk but stay in the fit.
//  3. Models: linear P = a G^2; affine P = a G^2 + b; power P = a (G^2)^b; monotone, a monotone
//     piecewise-cubic (Fritsch-Carlson) through the knots of a weighted isotonic regression;
//     auto, the model with the least cross-validated error (within 2 % of the best, the one
//     with fewer parameters; the error is relative by default, see cv_relative). All solves
//     are on data scaled to unit magnitude (QR with column pivoting), so predictions do not
//     change when G^2 or P is rescaled by any power of 10.
//  4. Uncertainty: the parameter covariance s^2 (J^T W J)^-1 (s^2 the reduced chi-square when no
//     sigmas are given, 1 when they are), Student-t intervals at `confidence`, and, with
//     bootstrap > 0, seeded percentile intervals from resampled pairs. The monotone model's
//     curve uncertainty is from the bootstrap only. A prediction's sigma combines the curve's
//     uncertainty at that G^2 with the scatter of single points about the curve at that load
//     (per load bin, so a scatter that grows with P is followed).
#ifndef FRINGE_CALIBRATION_CALIBRATION_H_
#define FRINGE_CALIBRATION_CALIBRATION_H_

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "imaging/step_detector.h"

namespace fringe {

enum class CalibrationModel { kLinear, kAffine, kPower, kMonotone, kAuto };
std::string ToString(CalibrationModel model);  // "linear", "affine", "power", "monotone", "auto"
CalibrationModel CalibrationModelFromString(const std::string& name);  // throws invalid_argument

struct CalibrationPoint {
  double g2 = 0.0;              // grain (or packing-mean) G^2, in the calibration's G^2 unit
  double pressure = 0.0;        // known pressure, in the calibration's pressure unit
  std::optional<double> sigma;  // 1-sigma uncertainty of the pressure, same unit, > 0
  std::string row;              // where it came from, for messages ("pairs.csv: line 4")
};

struct CalibrationOptions {
  CalibrationModel model = CalibrationModel::kAuto;  // see CalibrationModel
  double confidence = 0.95;                          // level of the reported intervals, (0, 1)
  int bootstrap = 1000;    // bootstrap resamples for the intervals, 0 (none) or 20..1e6
  std::uint64_t seed = 1;  // seed of the bootstrap and of the cross-validation folds
  int folds = 0;           // cross-validation folds for auto, 0 = leave-one-out up to 60
                           // points, else 10; otherwise 2..1000
  // Cross-validation error of auto: relative |P' - P| / P, capped at 1, over points with P > 0
  // and G^2 > 0 (a calibration spans decades of load, where absolute errors would weigh only the
  // largest loads; the cap keeps loads hidden in the noise from deciding), or
  // absolute, weighted by 1/sigma^2 when sigmas are given.
  bool cv_relative = true;
  bool detect_saturation = true;  // end the valid range where G^2 stops rising (step 2)
  double min_elasticity = 0.25;   // smallest accepted d ln G^2 / d ln P between load bins, (0, 10]
  double relative_elasticity = 0.4;   // and at least this x its median at lower loads, [0, 1)
  int bin_points = 3;                 // points per load bin when loads are not repeated, 1..1000
  int monotone_knots = 12;            // most knots of the monotone model, 2..1000
  std::string g2_unit = "1/px^2";     // unit of G^2, for the file and the report
  std::string pressure_unit = "N/m";  // unit of P (energy is in its square)

  void Check() const;  // throws std::invalid_argument naming the field and the bound
};
nlohmann::json CalibrationOptionsToJson(const CalibrationOptions& options);
CalibrationOptions CalibrationOptionsFromJson(const nlohmann::json& json,
                                              const std::string& source);

struct CalibrationParameter {
  std::string name;  // "a", "b", or "knot3_g2", ...
  double value = 0.0;
  std::optional<double> standard_error;                 // from the covariance (parametric models)
  std::optional<double> ci_low, ci_high;                // Student-t interval at `confidence`
  std::optional<double> bootstrap_low, bootstrap_high;  // percentile interval
};

struct ModelScore {
  CalibrationModel model = CalibrationModel::kLinear;
  double cv_rmse = 0.0;  // cross-validated RMS error of P: relative, or in P's unit (cv_relative)
  bool usable = true;    // false when the model cannot fit these data (say why in `reason`)
  std::string reason;
};

struct BinSummary {
  double pressure = 0.0;  // mean P of the bin
  double g2 = 0.0;        // mean G^2
  int points = 0;
  bool kept = true;             // inside the valid range
  double relative_error = 0.0;  // (P(mean G^2) - mean P) / mean P of the fitted model; 0 if P = 0
};

struct Prediction {
  std::optional<double> pressure;     // absent when out of range
  std::optional<double> sigma;        // 1-sigma: curve uncertainty and point scatter combined
  std::optional<double> curve_sigma;  // curve uncertainty only
  bool out_of_range = false;
};

struct Calibration {
  CalibrationModel model = CalibrationModel::kLinear;  // never kAuto once fitted
  std::vector<CalibrationParameter> parameters;
  std::vector<std::vector<double>> covariance;  // of the parameters (parametric models), unit^2
  // Monotone model: the knots (G^2 ascending, P non-decreasing) and their end slopes.
  std::vector<double> knot_g2, knot_pressure, knot_slope;
  // Curve uncertainty on a grid of G^2 (bootstrap; the monotone model's only source).
  std::vector<double> sigma_grid_g2, sigma_grid;
  double scatter_sigma = 0.0;  // RMS scatter of single points about the curve (P unit)
  // The scatter as it varies with load: RMS residual of each load bin in the valid range (median
  // of 3 neighbouring bins), at the bins' mean G^2; a prediction interpolates it. Empty with
  // fewer than 2 bins (scatter_sigma is used).
  std::vector<double> scatter_grid_g2, scatter_grid;
  double g2_min = 0.0;  // valid range of G^2
  double g2_max = 0.0;
  bool saturation_detected = false;  // points beyond the valid range were excluded
  double r_squared = 0.0;
  double rmse = 0.0;  // of the fit on its own points
  int points_used = 0;
  int points_excluded = 0;
  std::vector<ModelScore> scores;  // cross-validation of every model (auto), or of the one fitted
  std::vector<BinSummary> bins;
  std::vector<std::string> warnings;
  CalibrationOptions options;
  nlohmann::json data_summary;      // provenance: source, counts, ranges (set by the caller or fit)
  std::optional<double> radius_px;  // the grain radius (px) the curve was made for, if known
  // The operator whose G^2 the curve was fitted to (imaging/gradient_squared.h): a calibration
  // belongs to its operator (docs/physics.md, "Grain pressure, energy and G²"), so ApplyCalibration
  // refuses G^2 of another. Absent when not known (`fringe calibrate --pairs` without
  // --g2-operator): then any G^2 is accepted.
  std::optional<GradientOperator> g2_operator;

  // One curve per grain size: a calibration made for several radii holds each complete curve
  // here (every one with its radius_px, ascending) and no curve of its own; a grain takes the
  // curve whose radius is nearest its own (in ratio). Empty for a single curve.
  std::vector<Calibration> classes;
  // The curve for a grain of this radius: itself when there are no classes.
  const Calibration& ForRadius(double radius_px) const;

  // P at a G^2 with its uncertainty; out of range (outside [g2_min, g2_max], or not finite)
  // gives no pressure and out_of_range = true. With classes, the radius chooses the curve (and
  // is required: std::invalid_argument without it).
  Prediction Predict(double g2, std::optional<double> radius_px = std::nullopt) const;
  // The fitted curve alone (no range check): for plotting; monotone extrapolates linearly.
  double Curve(double g2) const;
};

// Fits the calibration. Throws std::invalid_argument for unusable data (naming the row or the
// reason) and for options failing Check().
Calibration FitCalibration(const std::vector<CalibrationPoint>& points,
                           const CalibrationOptions& options);

// "schema": "fringe.calibration/1". FromJson is strict and errors name `source` and the path.
// With classes: {"schema", "classes": [each class as a calibration of its own], "data"}. The
// operator is "g2_operator" (of each class); a file without it that records the G2Options it
// was measured with (data.g2_options.gradient_operator, as every `fringe calibrate --images` and
// `--synthetic` file has since G2Options had an operator) takes the operator from there.
nlohmann::json CalibrationToJson(const Calibration& calibration);
// Combines single-curve calibrations, each with radius_px, into one with classes (sorted by
// radius; throws std::invalid_argument for a missing or repeated radius).
Calibration CalibrationClasses(std::vector<Calibration> curves, nlohmann::json data_summary);
Calibration CalibrationFromJson(const nlohmann::json& json, const std::string& source);

// Empty when G^2 measured with `g2_operator` may go through the calibration: the operators are
// the same, or either is unknown (nullopt). Otherwise the message naming both, e.g. "the
// calibration was fitted to G2 of the sobel operator, this G2 was measured with four_direction:
// measure with \"g2\": {\"gradient_operator\": \"sobel\"} or calibrate with four_direction".
std::string G2OperatorMismatch(const Calibration& calibration,
                               std::optional<GradientOperator> g2_operator);

// Sets pressure, pressure_sigma, energy (P^2) and out_of_range on every grain that has G^2 (the
// curve of its radius when the calibration has classes); grains without G^2 are left unchanged.
// `g2_operator` made the grains' G^2 (nullopt: not known). Returns the number flagged out of
// range. Throws std::invalid_argument with G2OperatorMismatch's message, before changing any
// grain, when the operators differ.
int ApplyCalibration(const Calibration& calibration,
                     std::optional<GradientOperator> g2_operator,
                     std::vector<GrainRecord>* grains);

// The Student-t quantile t such that P(T <= t) = p for `dof` > 0 degrees of freedom.
double StudentTQuantile(double p, double dof);

}  // namespace fringe

#endif  // FRINGE_CALIBRATION_CALIBRATION_H_
