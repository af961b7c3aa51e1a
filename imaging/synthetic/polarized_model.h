// The polarized image's intensity as a function of the fringe order N (docs/physics.md, "The
// photoelastic law"): dark field I = I0 sin^2(pi N), bright field I0 cos^2(pi N), or with the
// scene's white-light effect the spectrum-weighted sum over wavelengths. The renderer draws with it
// and the contact-force fit (forces/) inverts it, so both read a grain's fringes through the same
// code.
#ifndef FRINGE_IMAGING_SYNTHETIC_POLARIZED_MODEL_H_
#define FRINGE_IMAGING_SYNTHETIC_POLARIZED_MODEL_H_

#include <cmath>
#include <vector>

#include "imaging/synthetic/scene.h"

namespace fringe {

constexpr double kPolarizedPi = 3.14159265358979323846;

// sin^2(pi n) without a libm call: reduce n to x in [-1/2, 1/2] (sin^2 has period 1), then the
// Taylor series of sin(pi x) to degree 15, whose error is below (pi/2)^17/17! = 6e-11.
inline double SinSquaredPi(double n) {
  const double x = kPolarizedPi * (n - std::nearbyint(n));
  const double x2 = x * x;
  const double s =
      x * (1.0 + x2 * (-1.0 / 6 +
                       x2 * (1.0 / 120 + x2 * (-1.0 / 5040 +
                                               x2 * (1.0 / 362880 +
                                                     x2 * (-1.0 / 39916800 +
                                                           x2 * (1.0 / 6227020800 +
                                                                 x2 * (-1.0 / 1307674368000))))))));
  return s * s;
}

// Intensity as a function of the fringe order N at the reference wavelength.
struct PolarizedModel {
  bool bright = false;
  double i0 = 1.0;
  double background = 0.0;
  std::vector<double> scales{1.0};  // N(lambda) / N(lambda0) = lambda0 / lambda per sample
  std::vector<double> weights{1.0};
  double max_scale = 1.0;  // the fastest-varying spectral component

  double Intensity(double n) const {
    double dark = 0.0;
    if (scales.size() == 1) {
      dark = SinSquaredPi(n);
    } else {
      for (size_t k = 0; k < scales.size(); ++k) dark += weights[k] * SinSquaredPi(n * scales[k]);
    }
    return i0 * (bright ? 1.0 - dark : dark);
  }
  // dI/dN: d sin^2(pi s N)/dN = pi s sin(2 pi s N).
  double Derivative(double n) const {
    double d = 0.0;
    if (scales.size() == 1) {
      d = kPolarizedPi * std::sin(2.0 * kPolarizedPi * n);
    } else {
      for (size_t k = 0; k < scales.size(); ++k)
        d += weights[k] * kPolarizedPi * scales[k] * std::sin(2.0 * kPolarizedPi * n * scales[k]);
    }
    return i0 * (bright ? -d : d);
  }
  double Unloaded() const { return bright ? i0 : 0.0; }
  // Area average of the intensity over many fringes: sin^2 and cos^2 both average 1/2.
  double OscillationAverage() const { return 0.5 * i0; }
};

// The model of a scene's polarized image (its field, light and background levels, and its
// white-light effect if listed). The scene must have a polarized image.
PolarizedModel MakePolarizedModel(const Scene& scene);

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_POLARIZED_MODEL_H_
