#include "imaging/gradient_squared.h"

#include <stdexcept>

namespace fringe {

cv::Mat FourDirectionGradientSquared(const cv::Mat& unit_image) {
  if (unit_image.empty() || unit_image.type() != CV_32FC1) {
    throw std::invalid_argument(
        "FourDirectionGradientSquared: expected a non-empty CV_32FC1 image");
  }
  cv::Mat g2 = cv::Mat::zeros(unit_image.size(), CV_32F);
  for (int y = 1; y + 1 < unit_image.rows; ++y) {
    const float* up = unit_image.ptr<float>(y - 1);
    const float* mid = unit_image.ptr<float>(y);
    const float* down = unit_image.ptr<float>(y + 1);
    float* out = g2.ptr<float>(y);
    for (int x = 1; x + 1 < unit_image.cols; ++x) {
      const float gx = mid[x + 1] - mid[x - 1];
      const float gy = down[x] - up[x];
      const float gd = down[x + 1] - up[x - 1];
      const float ga = up[x + 1] - down[x - 1];
      // (g/2)^2 = g^2/4 and (g/(2 sqrt 2))^2 = g^2/8.
      out[x] = 0.5f * (0.25f * (gx * gx + gy * gy) + 0.125f * (gd * gd + ga * ga));
    }
  }
  return g2;
}

}  // namespace fringe
