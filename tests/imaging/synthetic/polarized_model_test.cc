// The photoelastic law the renderer draws with and the force fit inverts: sin^2(pi N) and its
// derivative without libm calls, against libm over many fringe orders, and the derivative
// against a central difference of the intensity.
#include "imaging/synthetic/polarized_model.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fringe {
namespace {

TEST(PolarizedModel, SinePolynomialsMatchLibmOverManyFringes) {
  double worst_sq = 0.0, worst_two = 0.0;
  for (double n = -12.0; n <= 40.0; n += 0.000731) {
    const double s = std::sin(kPolarizedPi * n);
    worst_sq = std::max(worst_sq, std::abs(SinSquaredPi(n) - s * s));
    worst_two = std::max(worst_two, std::abs(SinTwoPi(n) - std::sin(2.0 * kPolarizedPi * n)));
  }
  // The series' own bounds (6e-11 and 5e-12) plus libm's argument rounding at |n| = 40.
  EXPECT_LT(worst_sq, 2e-10);
  EXPECT_LT(worst_two, 2e-10);
}

TEST(PolarizedModel, DerivativeIsTheSlopeOfTheIntensity) {
  for (bool bright : {false, true}) {
    PolarizedModel m;
    m.bright = bright;
    m.i0 = 0.7;
    for (double n : {0.0, 0.1, 0.25, 0.49, 0.5, 0.77, 1.3, 3.999, 7.25}) {
      const double h = 1e-6;
      const double slope = (m.Intensity(n + h) - m.Intensity(n - h)) / (2 * h);
      EXPECT_NEAR(m.Derivative(n), slope, 1e-7) << "n " << n << " bright " << bright;
    }
    // Two spectral samples (white light): the weighted sum of each sample's slope.
    m.scales = {1.0, 0.8};
    m.weights = {0.6, 0.4};
    for (double n : {0.3, 2.2}) {
      const double h = 1e-6;
      const double slope = (m.Intensity(n + h) - m.Intensity(n - h)) / (2 * h);
      EXPECT_NEAR(m.Derivative(n), slope, 1e-7) << "n " << n;
    }
  }
}

}  // namespace
}  // namespace fringe
