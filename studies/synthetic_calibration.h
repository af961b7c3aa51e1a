// Calibration points from rendered disks: the renderer (imaging/synthetic) draws single disks in
// diametral compression with a camera's optics, and G^2 is measured on each exactly as
// `fringe detect` measures it. Lives in studies/ because measurement libraries never link the
// renderer.
#ifndef FRINGE_STUDIES_SYNTHETIC_CALIBRATION_H_
#define FRINGE_STUDIES_SYNTHETIC_CALIBRATION_H_

#include <functional>
#include <vector>

#include "calibration/calibration.h"
#include "imaging/grain_g2.h"
#include "imaging/synthetic/calibration_scenes.h"

namespace fringe {

struct SyntheticDisk {
  double force_N = 0.0;
  double pressure_N_per_m = 0.0;
  double center_fringe_order = 0.0;  // N0 = 8F / (pi D f_sigma)
  double g2 = 0.0;
  bool saturated = false;
  std::int64_t unresolved_pixels = 0;  // pixels the renderer set to the fringe average
};

// One point per load and repeat, in the order of optics.Forces(). When g2.noise_sigma < 0
// (estimate from the image) the optics' noise_sigma is used instead: a lone disk on a dark
// background has too few unclipped pixels to estimate it, and the camera's noise is part of
// the optics. `progress(done, total)` may be empty.
std::vector<CalibrationPoint> RenderCalibrationPoints(
    const CalibrationOptics& optics,
    const G2Options& g2,
    std::vector<SyntheticDisk>* disks = nullptr,
    const std::function<void(int, int)>& progress = {});

}  // namespace fringe

#endif  // FRINGE_STUDIES_SYNTHETIC_CALIBRATION_H_
