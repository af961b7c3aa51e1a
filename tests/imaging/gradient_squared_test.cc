// The four-direction stencil (docs/physics.md, "Grain pressure, energy and G²") and the central,
// Sobel and Scharr operators return |grad I|^2 exactly on linear fields, and the four-direction one
// to second order on smooth ones.
#include "imaging/gradient_squared.h"

#include <gtest/gtest.h>

#include <cmath>
#include <utility>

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
  EXPECT_THROW(GradientSquared(cv::Mat(4, 4, CV_8U), GradientOperator::kSobel),
               std::invalid_argument);
}

constexpr GradientOperator kOperators[] = {GradientOperator::kFourDirection,
                                           GradientOperator::kCentral, GradientOperator::kSobel,
                                           GradientOperator::kScharr};

cv::Mat Ramp(int rows, int cols, double offset, double a, double b) {
  cv::Mat image(rows, cols, CV_32F);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x)
      image.at<float>(y, x) = static_cast<float>(offset + a * x + b * y);
  }
  return image;
}

// Dyadic slopes: every value, difference and product is exact in float, so each operator's
// normalisation (1/2, 1/8, 1/32, the four-direction weights) must give a^2 + b^2 to the bit.
TEST(GradientSquared, EveryOperatorExactOnDyadicRamps) {
  for (GradientOperator op : kOperators) {
    for (const auto& [a, b] : {std::pair{1.0 / 256, -1.0 / 512}, std::pair{0.0, 1.0 / 64},
                               std::pair{-1.0 / 32, 0.0}, std::pair{3.0 / 1024, 5.0 / 2048}}) {
      const cv::Mat g2 = GradientSquared(Ramp(30, 40, 0.25, a, b), op);
      for (int y = 1; y + 1 < g2.rows; ++y) {
        for (int x = 1; x + 1 < g2.cols; ++x) {
          ASSERT_EQ(g2.at<float>(y, x), static_cast<float>(a * a + b * b))
              << ToString(op) << " at " << x << ", " << y;
        }
      }
      EXPECT_EQ(g2.at<float>(0, 5), 0.0f);  // border
      EXPECT_EQ(g2.at<float>(29, 39), 0.0f);
    }
  }
}

// Any slope, in float: the differences carry the values' rounding (ulp 3e-8 at 0.3 over
// differences >= 4e-3): relative error below 1e-4.
TEST(GradientSquared, EveryOperatorOnAnyRamp) {
  const double a = 0.003, b = -0.002;
  for (GradientOperator op : kOperators) {
    const cv::Mat g2 = GradientSquared(Ramp(40, 50, 0.3, a, b), op);
    constexpr double kFloatRampTol = 1e-4;
    EXPECT_NEAR(g2.at<float>(20, 25), a * a + b * b, kFloatRampTol * (a * a + b * b))
        << ToString(op);
  }
  // The four-direction map is the one FourDirectionGradientSquared always returned.
  const cv::Mat image = Ramp(40, 50, 0.3, a, b);
  EXPECT_EQ(cv::norm(FourDirectionGradientSquared(image),
                     GradientSquared(image, GradientOperator::kFourDirection), cv::NORM_INF),
            0.0);
}

// The bias factor is sum_j c_j sum_k a_jk^2; on pure white noise the mean G^2 is factor x
// sigma^2 (seed 2024, 512 x 512 values, ~2.6e5 pixels: the mean is good to ~0.5 %).
TEST(GradientSquared, NoiseBiasFactorOnWhiteNoise) {
  EXPECT_EQ(NoiseBiasFactor(GradientOperator::kFourDirection), 0.75);
  EXPECT_EQ(NoiseBiasFactor(GradientOperator::kCentral), 1.0);
  EXPECT_EQ(NoiseBiasFactor(GradientOperator::kSobel), 0.375);
  EXPECT_EQ(NoiseBiasFactor(GradientOperator::kScharr), 59.0 / 128.0);
  cv::Mat noise(512, 512, CV_32F);
  cv::RNG rng(2024);
  const double sigma = 0.1;
  rng.fill(noise, cv::RNG::NORMAL, 0.0, sigma);
  for (GradientOperator op : kOperators) {
    const cv::Mat g2 = GradientSquared(noise, op);
    const double mean = cv::mean(g2(cv::Rect(1, 1, 510, 510)))[0];
    constexpr double kFactorTol = 0.02;  // four standard errors
    EXPECT_NEAR(mean / (sigma * sigma), NoiseBiasFactor(op), kFactorTol * NoiseBiasFactor(op))
        << ToString(op);
  }
}

TEST(GradientSquared, OperatorNamesRoundTrip) {
  for (GradientOperator op : kOperators) EXPECT_EQ(GradientOperatorFromString(ToString(op)), op);
  EXPECT_EQ(ToString(GradientOperator::kFourDirection), "four_direction");
  EXPECT_THROW(GradientOperatorFromString("prewitt"), std::invalid_argument);
}

}  // namespace
}  // namespace fringe
