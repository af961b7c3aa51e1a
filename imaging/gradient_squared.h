// G^2, the squared intensity gradient (physics.md §4), as a per-pixel map.
#ifndef FRINGE_IMAGING_GRADIENT_SQUARED_H_
#define FRINGE_IMAGING_GRADIENT_SQUARED_H_

#include <opencv2/core.hpp>

namespace fringe {

// The four-direction stencil of physics.md §4 on a CV_32FC1 image normalised to [0, 1]:
// G2 = 1/2 [(gx/2)^2 + (gy/2)^2 + (gd/(2 sqrt 2))^2 + (ga/(2 sqrt 2))^2], in 1/px^2.
// Returns CV_32FC1 of the same size; the one-pixel border, where the stencil does not fit, is 0.
cv::Mat FourDirectionGradientSquared(const cv::Mat& unit_image);

}  // namespace fringe

#endif  // FRINGE_IMAGING_GRADIENT_SQUARED_H_
