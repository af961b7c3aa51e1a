// Image effects a scene may ask for, applied to a rendered float image in [0, 1] (one or three
// channels) in the scene's order. Each runs only when listed.
#ifndef FRINGE_IMAGING_SYNTHETIC_EFFECTS_H_
#define FRINGE_IMAGING_SYNTHETIC_EFFECTS_H_

#include <opencv2/core.hpp>
#include <vector>

#include "imaging/synthetic/scene.h"

namespace fringe {

// Applies `effect` to `image` (CV_32FC1 or CV_32FC3, values in [0, 1]) in place, then clamps to
// [0, 1]. Noise seeds are mixed with `kind`, so the images of one scene get independent noise.
// white_light and rim are not post-processing effects (the renderer draws them while it renders
// the grains, before every other effect, whatever their place in the list); here they are no-ops.
void ApplyEffect(const Effect& effect, ImageKind kind, cv::Mat* image);

// The spectrum sampled for white light: wavelengths (nm) and weights summing to 1. Without
// explicit samples: 21 wavelengths over 420-680 nm weighted by a Gaussian camera response centred
// on lambda0 with a 50 nm standard deviation (a green-channel camera under flat white light).
struct Spectrum {
  std::vector<double> wavelengths_nm;
  std::vector<double> weights;
};
Spectrum WhiteLightSpectrum(const Effect& effect, double reference_wavelength_nm);

// The camera's optics in the usual order: a Gaussian blur of sigma_px, then additive Gaussian
// noise of sigma (fraction of full scale) with its seed.
std::vector<Effect> BlurThenNoise(double blur_sigma_px,
                                  double noise_sigma,
                                  unsigned long long seed);

// Quantises a float image in [0, 1] to `bit_depth` (8, 16: rounded; 32: float copy).
cv::Mat QuantizeImage(const cv::Mat& unit_float, int bit_depth);

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_EFFECTS_H_
