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

// sin(pi x) and cos(pi x) for x in [-1/2, 1/2] without a libm call: their Taylor series to
// degrees 15 and 16, whose errors are below (pi/2)^17/17! = 6e-11 and (pi/2)^18/18! = 5e-12.
inline double SinPiReduced(double x) {
  const double a = kPolarizedPi * x, a2 = a * a;
  return a * (1.0 +
              a2 * (-1.0 / 6 +
                    a2 * (1.0 / 120 +
                          a2 * (-1.0 / 5040 +
                                a2 * (1.0 / 362880 + a2 * (-1.0 / 39916800 +
                                                           a2 * (1.0 / 6227020800 +
                                                                 a2 * (-1.0 / 1307674368000))))))));
}
inline double CosPiReduced(double x) {
  const double a = kPolarizedPi * x, a2 = a * a;
  return 1.0 +
         a2 * (-1.0 / 2 +
               a2 * (1.0 / 24 +
                     a2 * (-1.0 / 720 +
                           a2 * (1.0 / 40320 + a2 * (-1.0 / 3628800 +
                                                     a2 * (1.0 / 479001600 +
                                                           a2 * (-1.0 / 87178291200 +
                                                                 a2 * (1.0 / 20922789888000))))))));
}

// sin^2(pi n): n reduced to x in [-1/2, 1/2] (sin^2 has period 1).
inline double SinSquaredPi(double n) {
  const double s = SinPiReduced(n - std::nearbyint(n));
  return s * s;
}

// sin(2 pi n) = 2 sin(pi x) cos(pi x) with the same reduction (sin(2 pi n) has period 1 too).
inline double SinTwoPi(double n) {
  const double x = n - std::nearbyint(n);
  return 2.0 * SinPiReduced(x) * CosPiReduced(x);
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
      d = kPolarizedPi * SinTwoPi(n);
    } else {
      for (size_t k = 0; k < scales.size(); ++k)
        d += weights[k] * kPolarizedPi * scales[k] * SinTwoPi(n * scales[k]);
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
