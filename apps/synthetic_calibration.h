// RenderCalibrationPoints lives in studies/synthetic_calibration.h; this header keeps the
// include of `fringe calibrate --synthetic` (calibrate_command.cc) building until that command
// includes the studies header itself.
#ifndef FRINGE_APPS_SYNTHETIC_CALIBRATION_H_
#define FRINGE_APPS_SYNTHETIC_CALIBRATION_H_

#include "studies/synthetic_calibration.h"

#endif  // FRINGE_APPS_SYNTHETIC_CALIBRATION_H_
