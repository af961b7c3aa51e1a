// G^2, the squared intensity gradient (docs/physics.md, "Grain pressure, energy and G²"), as a
// per-pixel map, with four stencils that all estimate |grad I|^2 in 1/px^2 (intensity normalised to
// [0, 1]): on a linear ramp I = a x + b y every one of them returns a^2 + b^2.
#ifndef FRINGE_IMAGING_GRADIENT_SQUARED_H_
#define FRINGE_IMAGING_GRADIENT_SQUARED_H_

#include <opencv2/core.hpp>
#include <string>

namespace fringe {

// The per-pixel estimator of |grad I|^2. Every one reads the 3 x 3 neighbourhood of the pixel.
enum class GradientOperator {
  // docs/physics.md, "Grain pressure, energy and G²": 1/2 [(gx/2)^2 + (gy/2)^2 + (gd/(2 sqrt 2))^2
  // + (ga/(2 sqrt 2))^2].
  kFourDirection,
  // ((I(x+1) - I(x-1))/2)^2 + ((I(y+1) - I(y-1))/2)^2.
  kCentral,
  // The 3 x 3 Sobel responses divided by 8 (their response to a unit ramp), squared and summed.
  kSobel,
  // The 3 x 3 Scharr responses (weights 3, 10, 3) divided by 32, squared and summed.
  kScharr,
};

// "four_direction", "central", "sobel", "scharr".
std::string ToString(GradientOperator op);
// Inverse of ToString; throws std::invalid_argument listing the known names for any other string.
GradientOperator GradientOperatorFromString(const std::string& name);

// E[G^2 of white noise of variance sigma^2] / sigma^2 for the operator: the per-pixel bias that
// additive white noise adds to G^2 is NoiseBiasFactor(op) sigma^2. For G^2 = sum_j c_j
// (sum_k a_jk I_k)^2 it is sum_j c_j sum_k a_jk^2: four-direction 3/4, central 1, Sobel 3/8,
// Scharr 59/128.
double NoiseBiasFactor(GradientOperator op);

// G^2 of `n` consecutive pixels of one row. `up`, `mid` and `down` point at the pixel left of the
// first one in the rows above, at and below it (each row is read at [0, n + 2)); out[i] is G^2 of
// the pixel at mid[i + 1]. Float arithmetic; exact on ramps whose values and differences are
// exactly representable (dyadic slopes).
void GradientSquaredRow(
    GradientOperator op, const float* up, const float* mid, const float* down, int n, float* out);

// The G^2 map of a CV_32FC1 image normalised to [0, 1]: CV_32FC1 of the same size in 1/px^2; the
// one-pixel border, where the stencil does not fit, is 0. Throws std::invalid_argument for an
// empty image or another type.
cv::Mat GradientSquared(const cv::Mat& unit_image, GradientOperator op);

// GradientSquared(unit_image, GradientOperator::kFourDirection).
cv::Mat FourDirectionGradientSquared(const cv::Mat& unit_image);

}  // namespace fringe

#endif  // FRINGE_IMAGING_GRADIENT_SQUARED_H_
