// The calibration report figure: the points and the fitted curve P(G^2) with its 95 % band
// (curve) and the point-scatter band, the valid range (outside it shaded), the excluded points
// marked, and the relative residuals below.
#ifndef FRINGE_PIPELINE_CALIBRATION_REPORT_H_
#define FRINGE_PIPELINE_CALIBRATION_REPORT_H_

#include <string>
#include <vector>

#include "calibration/calibration.h"

namespace fringe {

// Writes .png or .svg (by extension) atomically.
void WriteCalibrationReport(const Calibration& calibration,
                            const std::vector<CalibrationPoint>& points,
                            const std::string& path);

}  // namespace fringe

#endif  // FRINGE_PIPELINE_CALIBRATION_REPORT_H_
