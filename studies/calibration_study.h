// `fringe synth calibration-study`: what a lab learns before buying a camera. Disks in diametral
// compression are rendered (studies/synthetic_calibration.h) at each camera scale, blur and noise
// over loads from force_min_N to past saturation; each G2 model is fitted on one set of renders
// and tested on renders of other loads with other noise. A row says where the response saturates,
// where a model predicts P within the tolerance, and how well each model predicts P inside its
// valid range.
//
// Library code: never prints and writes no file. A callback sees each row when it is done; the
// result carries study.json, study.md and the figure for the command to write.
#ifndef FRINGE_STUDIES_CALIBRATION_STUDY_H_
#define FRINGE_STUDIES_CALIBRATION_STUDY_H_

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/plot.h"

namespace fringe {

// The widest run of consecutive training loads (ratio F_hi / F_lo, at least 3 loads) on which a
// model fitted to the run's training points predicts every test point of the run within the
// tolerance.
struct AccurateRange {
  bool found = false;
  double force_lo_N = 0, force_hi_N = 0;    // the run's loads, N
  double pressure_lo = 0, pressure_hi = 0;  // their pressures, N/m
  double max_error = 0;                     // worst |P_pred - P| / P over the run's test points
};

// "F_lo – F_hi (×ratio)" in N, or "none".
std::string FormatRange(const AccurateRange& range);

// One configuration (camera scale, blur, noise) of the study.
struct CalibrationStudyRow {
  double px_per_mm = 0.0;
  double radius_px = 0.0;
  double blur_sigma_px = 0.0;
  double noise_sigma = 0.0;
  double g2_peak_force_N = 0.0;    // the training load of the largest mean G2
  double valid_end_force_N = 0.0;  // the last load the auto fit keeps; 0 when it failed
  std::string auto_model = "-";    // the model the auto fit chose; "-" when it failed
  // The accurate range of each model, in table order: linear, affine, power, monotone.
  std::vector<AccurateRange> ranges;
};

struct CalibrationStudyOptions {
  std::vector<double> px_per_mm = {3, 5, 9.4, 15};  // camera scales, px/mm (CalibrationOptics)
  std::vector<double> blur_sigma_px = {0.7, 1.5};   // blur sigmas, px
  std::vector<double> noise_sigma = {0.005, 0.02};  // noise sigmas, fraction of full scale
  int forces = 20;                                  // loads per configuration, [4, 1000]
  int repeats = 2;              // renders per load and set (fit set, test set), [1, 100]
  double force_min_N = 0.01;    // smallest load, N, > 0; the largest is past saturation
  double diameter_mm = 15.875;  // disk diameter, mm, > 0
  double tolerance = 0.05;      // relative error that bounds an accurate range, [1e-4, 1]
  // Called with each row when it is done, in table order; may be empty.
  std::function<void(const CalibrationStudyRow&)> row_done;

  // Throws std::invalid_argument "CalibrationStudyOptions.<field> = <value>: must be ...". Each
  // scale, blur and noise is checked by CalibrationOptics::Check when its row is rendered.
  void Check() const;
};

struct CalibrationStudyResult {
  std::vector<CalibrationStudyRow> rows;  // scale by scale, then blur, then noise
  nlohmann::json study;                   // study.json ("schema": "fringe.calibration_study/1")
  std::string markdown;                   // study.md: a table row per configuration
  plot::Figure figure;                    // study.png: mean G2 against the load per configuration
};

// Runs the study. Throws std::invalid_argument from options.Check() and from CalibrationOptics
// for a scale, blur or noise out of range.
CalibrationStudyResult RunCalibrationStudy(const CalibrationStudyOptions& options);

}  // namespace fringe

#endif  // FRINGE_STUDIES_CALIBRATION_STUDY_H_
