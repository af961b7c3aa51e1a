// Exact disk/pixel overlap areas: sums to pi r^2, agrees with brute-force integration.
#include "imaging/circle_coverage.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

double CoverageSum(double cx, double cy, double r) {
  double sum = 0.0;
  for (int row = static_cast<int>(std::floor(cy - r)) - 1; row <= std::ceil(cy + r) + 1; ++row) {
    for (int col = static_cast<int>(std::floor(cx - r)) - 1; col <= std::ceil(cx + r) + 1; ++col) {
      sum += PixelCoverage(cx, cy, r, col, row);
    }
  }
  return sum;
}

class CoverageSum_ : public ::testing::TestWithParam<double> {};

TEST_P(CoverageSum_, PixelCoveragesAddUpToTheDiskArea) {
  const double r = GetParam();
  std::mt19937_64 rng(11);  // seed 11: random sub-pixel centres
  std::uniform_real_distribution<double> frac(0.0, 1.0);
  for (int trial = 0; trial < 5; ++trial) {
    const double cx = 10 + frac(rng), cy = 20 + frac(rng);
    // Sums of O(r) edge pixels, each exact to ~1e-13: relative error far below 1e-9.
    EXPECT_NEAR(CoverageSum(cx, cy, r), kPi * r * r, 1e-9 * kPi * r * r + 1e-12) << r;
  }
}

INSTANTIATE_TEST_SUITE_P(Radii, CoverageSum_, ::testing::Values(0.2, 0.7, 2.0, 10.3, 60.0, 1000.0));

TEST(DiskRectangleArea, MatchesFineNumericalIntegration) {
  std::mt19937_64 rng(5);  // seed 5
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (int trial = 0; trial < 30; ++trial) {
    const double r = 1.0 + std::abs(u(rng)), x0 = u(rng), y0 = u(rng);
    const double x1 = x0 + std::abs(u(rng)), y1 = y0 + std::abs(u(rng));
    // Midpoint rule on a 2000 x 2000 grid: error ~ perimeter * cell ~ 1e-3 of the area scale.
    const int n = 2000;
    double numeric = 0.0;
    const double dx = (x1 - x0) / n, dy = (y1 - y0) / n;
    for (int j = 0; j < n; ++j) {
      const double y = y0 + (j + 0.5) * dy;
      for (int i = 0; i < n; ++i) {
        const double x = x0 + (i + 0.5) * dx;
        if (x * x + y * y <= r * r) numeric += dx * dy;
      }
    }
    EXPECT_NEAR(DiskRectangleArea(0, 0, r, x0, y0, x1, y1), numeric, 2e-3 * (x1 - x0 + y1 - y0))
        << "trial " << trial;
  }
}

TEST(DiskRectangleArea, HalfAndQuarterPlanes) {
  const double r = 3.0;
  EXPECT_NEAR(DiskRectangleArea(0, 0, r, -10, -10, 0, 10), 0.5 * kPi * r * r, 1e-12);
  EXPECT_NEAR(DiskRectangleArea(0, 0, r, 0, 0, 10, 10), 0.25 * kPi * r * r, 1e-12);
  EXPECT_EQ(DiskRectangleArea(0, 0, r, 4, 4, 5, 5), 0.0);
  EXPECT_EQ(DiskRectangleArea(0, 0, 0.0, -1, -1, 1, 1), 0.0);
  EXPECT_NEAR(DiskRectangleArea(0, 0, 0.1, -1, -1, 1, 1), kPi * 0.01, 1e-15);
}

}  // namespace
}  // namespace fringe
