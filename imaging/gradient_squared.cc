#include "imaging/gradient_squared.h"

#include <stdexcept>

#include "imaging/image_buffer.h"
#include "util/option_util.h"

namespace fringe {

std::string ToString(GradientOperator op) {
  switch (op) {
    case GradientOperator::kFourDirection:
      return "four_direction";
    case GradientOperator::kCentral:
      return "central";
    case GradientOperator::kSobel:
      return "sobel";
    case GradientOperator::kScharr:
      return "scharr";
  }
  throw std::invalid_argument("unknown GradientOperator");
}

GradientOperator GradientOperatorFromString(const std::string& name) {
  return EnumFromName(name,
                      {GradientOperator::kFourDirection, GradientOperator::kCentral,
                       GradientOperator::kSobel, GradientOperator::kScharr},
                      "gradient operator");
}

double NoiseBiasFactor(GradientOperator op) {
  switch (op) {
    case GradientOperator::kFourDirection:
      // 1/2 [2 (1/4)(1 + 1) + 2 (1/8)(1 + 1)]: each difference has variance 2 sigma^2.
      return 0.75;
    case GradientOperator::kCentral:
      // 2 x (1/4)(1 + 1).
      return 1.0;
    case GradientOperator::kSobel:
      // 2 x (2 (1 + 4 + 1)) / 8^2 = 24/64.
      return 24.0 / 64.0;
    case GradientOperator::kScharr:
      // 2 x (2 (9 + 100 + 9)) / 32^2 = 472/1024.
      return 472.0 / 1024.0;
  }
  throw std::invalid_argument("unknown GradientOperator");
}

void GradientSquaredRow(
    GradientOperator op, const float* up, const float* mid, const float* down, int n, float* out) {
  // Loops over i address pixel i + 1 of the three rows; each is branch-free so it vectorises.
  switch (op) {
    case GradientOperator::kFourDirection:
      for (int i = 0; i < n; ++i) {
        const float gx = mid[i + 2] - mid[i];
        const float gy = down[i + 1] - up[i + 1];
        const float gd = down[i + 2] - up[i];
        const float ga = up[i + 2] - down[i];
        // (g/2)^2 = g^2/4 and (g/(2 sqrt 2))^2 = g^2/8.
        out[i] = 0.5f * (0.25f * (gx * gx + gy * gy) + 0.125f * (gd * gd + ga * ga));
      }
      return;
    case GradientOperator::kCentral:
      for (int i = 0; i < n; ++i) {
        const float gx = 0.5f * (mid[i + 2] - mid[i]);
        const float gy = 0.5f * (down[i + 1] - up[i + 1]);
        out[i] = gx * gx + gy * gy;
      }
      return;
    case GradientOperator::kSobel:
    case GradientOperator::kScharr: {
      // Sobel: side weight 1, centre weight 2, response to a unit ramp 8; Scharr: 3, 10, 32.
      const bool sobel = op == GradientOperator::kSobel;
      const float side = sobel ? 1.0f : 3.0f;
      const float centre = sobel ? 2.0f : 10.0f;
      const float inv_norm = sobel ? 1.0f / 8.0f : 1.0f / 32.0f;
      for (int i = 0; i < n; ++i) {
        const float gx =
            (side * (up[i + 2] - up[i] + down[i + 2] - down[i]) + centre * (mid[i + 2] - mid[i])) *
            inv_norm;
        const float gy = (side * (down[i] - up[i] + down[i + 2] - up[i + 2]) +
                          centre * (down[i + 1] - up[i + 1])) *
                         inv_norm;
        out[i] = gx * gx + gy * gy;
      }
      return;
    }
  }
}

cv::Mat GradientSquared(const cv::Mat& unit_image, GradientOperator op) {
  if (unit_image.empty() || unit_image.type() != CV_32FC1) {
    throw std::invalid_argument("GradientSquared: expected a non-empty CV_32FC1 image");
  }
  cv::Mat g2 = AllocateZeroImage(unit_image.rows, unit_image.cols, CV_32F);
  const int n = unit_image.cols - 2;
  if (n <= 0) return g2;
  for (int y = 1; y + 1 < unit_image.rows; ++y) {
    GradientSquaredRow(op, unit_image.ptr<float>(y - 1), unit_image.ptr<float>(y),
                       unit_image.ptr<float>(y + 1), n, g2.ptr<float>(y) + 1);
  }
  return g2;
}

cv::Mat FourDirectionGradientSquared(const cv::Mat& unit_image) {
  if (unit_image.empty() || unit_image.type() != CV_32FC1) {
    throw std::invalid_argument(
        "FourDirectionGradientSquared: expected a non-empty CV_32FC1 image");
  }
  return GradientSquared(unit_image, GradientOperator::kFourDirection);
}

}  // namespace fringe
