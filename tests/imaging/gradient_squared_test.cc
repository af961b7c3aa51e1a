// The four-direction stencil of physics.md §4 returns |grad I|^2 exactly on linear fields and
// to second order on smooth ones.
#include "imaging/gradient_squared.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fringe {
namespace {

TEST(FourDirectionGradientSquared, ExactOnLinearRamps) {
  const double a = 0.003, b = -0.002;
  cv::Mat image(40, 50, CV_32F);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x)
      image.at<float>(y, x) = static_cast<float>(0.3 + a * x + b * y);
  }
  const cv::Mat g2 = FourDirectionGradientSquared(image);
  EXPECT_NEAR(g2.at<float>(20, 25), a * a + b * b, 1e-9);
  EXPECT_EQ(g2.at<float>(0, 10), 0.0f);  // border
}

TEST(FourDirectionGradientSquared, SecondOrderOnASinusoid) {
  const double k = 0.05;  // radians per px: a fringe every 126 px
  cv::Mat image(60, 60, CV_32F);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      image.at<float>(y, x) = static_cast<float>(0.5 + 0.5 * std::sin(k * (x + 0.5 * y)));
    }
  }
  const cv::Mat g2 = FourDirectionGradientSquared(image);
  const double x = 30, y = 30;
  const double gx = 0.5 * k * std::cos(k * (x + 0.5 * y)), gy = 0.5 * gx;
  // Central differences over a step h underestimate a squared slope by (k h)^2 / 3: up to
  // 2e-3 here for the diagonal differences (step sqrt 2, k h up to 0.075).
  EXPECT_NEAR(g2.at<float>(30, 30), gx * gx + gy * gy, 3e-3 * (gx * gx + gy * gy) + 1e-9);
}

TEST(FourDirectionGradientSquared, RejectsWrongTypes) {
  EXPECT_THROW(FourDirectionGradientSquared(cv::Mat()), std::invalid_argument);
  EXPECT_THROW(FourDirectionGradientSquared(cv::Mat(4, 4, CV_8U)), std::invalid_argument);
}

}  // namespace
}  // namespace fringe
