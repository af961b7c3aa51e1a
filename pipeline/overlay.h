// Overlay images for people: detected circles, ids, orientation bars and G^2 as colour.
#ifndef FRINGE_PIPELINE_OVERLAY_H_
#define FRINGE_PIPELINE_OVERLAY_H_

#include <opencv2/core.hpp>
#include <vector>

#include "imaging/step_detector.h"

namespace fringe {

// Draws `grains` on `base` (any depth, gray or colour), scaled so that the longer side is at
// most `max_side_px`. Circles are coloured by G^2 (a log scale from blue, low, to red, high;
// white where G^2 was not measured, dashed-looking grey for edge grains), bars along theta,
// ids at the centres, and a legend with the G^2 range.
cv::Mat DrawOverlay(const cv::Mat& base, const std::vector<GrainRecord>& grains, int max_side_px);

}  // namespace fringe

#endif  // FRINGE_PIPELINE_OVERLAY_H_
