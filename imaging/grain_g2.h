// Per-grain G^2 from the polarized image (docs/physics.md, "Grain pressure, energy and G²"),
// corrected for the bias image noise adds.
//
// G^2 of a grain is the mean of the per-pixel G^2 (imaging/gradient_squared.h) over its mask: the
// pixels whose centres lie within R - rim_pad_px of the grain's centre and whose 3 x 3 stencil
// lies inside the image (a grain cut by the image edge is measured on the pixels that remain; its
// pixel count says how many). Intensities are normalised to [0, 1] whatever the bit depth (8-bit,
// 16-bit or float gray); the gradient is computed only on the grains' masks, straight from the
// input's depth, so no full-frame buffer is made. Full frame (5184 x 3456, 1000 grains of radius
// 60-75 px, 16-bit; bench/g2_benchmark.cc, single thread): 35 ms without the noise correction,
// 60-80 ms with it (the sigma estimate 12 ms); a whole-image G^2 map alone costs 280 ms.
//
// Noise correction. Additive white noise of standard deviation sigma adds, in expectation, the
// constant NoiseBiasFactor(op) sigma^2 to every pixel's G^2 (3/4 sigma^2 for the four-direction
// stencil); MeasureG2 subtracts it from each grain's mean (clamped at 0). sigma comes from the
// options or is estimated from the image itself (EstimateNoiseSigma below). Where the noise-free
// intensity lies within a few sigma of 0 or of saturation the camera clips the noise, which then
// has a smaller variance (1/2 - 1/(2 pi) = 0.34 sigma^2 at exactly 0, typical of dark-field
// fringe minima and background); with clipped_noise_model the bias of each pixel uses the
// variance of a clipped Gaussian whose mean is the pixel's observed 3 x 3 mean. The damping of the
// mean gradient by clipping (E[clip(I + n)] is flatter than I within ~sigma of the clip) is not
// corrected: it lowers G^2 only where I itself is within ~2 sigma of a clip level.
//
// Validity: the correction is exact in expectation for noise that is white (independent between
// pixels), additive and signal-independent, added AFTER any blur (optics blur the light, the
// sensor adds noise: that is the physical order). Noise that was itself blurred, demosaiced, JPEG
// compressed or denoised is correlated: the estimator then under-reads sigma and the factor is
// wrong. Shot (Poisson) noise is signal-dependent: the estimate is then the RMS sigma over the
// smooth pixels it samples, and the correction holds only on average. Quantisation noise of
// integer images, 1/(full scale sqrt 12) (1.13e-3 for 8-bit, 4.4e-6 for 16-bit), is white when
// the other noise is above ~half a level and is then part of the estimated sigma.
#ifndef FRINGE_IMAGING_GRAIN_G2_H_
#define FRINGE_IMAGING_GRAIN_G2_H_

#include <cstdint>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "imaging/gradient_squared.h"
#include "imaging/grain_circle.h"

namespace fringe {

struct G2Options {
  // Per-pixel |grad I|^2 estimator: four_direction (docs/physics.md, "Grain pressure, energy and
  // G²"), central, sobel, scharr.
  GradientOperator gradient_operator = GradientOperator::kFourDirection;
  // The mask keeps pixel centres within radius - rim_pad_px of the centre, px, [0, 1e5].
  double rim_pad_px = 2.0;
  // Subtract the expected noise bias NoiseBiasFactor(op) sigma^2 from each grain's mean.
  bool noise_correction = true;
  // Noise sigma, fraction of full scale: < 0 estimates it from the image, else in [0, 1].
  double noise_sigma = -1.0;
  // Per-pixel bias from the variance of noise clipped at 0 and saturation_level (see above).
  bool clipped_noise_model = true;
  // Fraction of full scale at or above which a pixel is clipped (saturated), (0, 1]. Pixels at
  // exactly 0 are not "saturated": in dark field the background and fringe minima are 0 by
  // physics; they are counted in GrainG2::black_pixels and handled by clipped_noise_model.
  double saturation_level = 1.0;
  // At most this many pixels feed the noise estimate (rows are subsampled), [1e4, 1e9].
  int noise_max_samples = 1000000;

  // Throws std::invalid_argument "G2Options.<field> = <value>: must be ..." naming the first
  // violated bound.
  void Check() const;
};

nlohmann::json G2OptionsToJson(const G2Options& options);
// Strict: an unknown key or a wrong type throws std::runtime_error naming `source` and the JSON
// path (util/json_reader.h). Missing keys keep their defaults. Does not call Check().
G2Options G2OptionsFromJson(const nlohmann::json& json, const std::string& source);

// One grain's measurement. Fields that could not be measured are absent, never 0.
struct GrainG2 {
  std::optional<double> mean;      // noise-corrected mean G^2, 1/px^2, >= 0; absent if no pixels
  std::optional<double> sum;       // mean x pixels, 1/px^2; absent if no pixels
  std::optional<double> mean_raw;  // mean G^2 before the noise correction; absent if no pixels
  double noise_bias = 0.0;         // mean per-pixel bias subtracted from mean_raw, 1/px^2
  int64_t pixels = 0;              // usable mask pixels (stencil inside the image)
  int64_t mask_pixels = 0;         // pixel centres within R - pad, inside the image or not
  bool cut_by_edge = false;        // pixels < mask_pixels
  bool saturated = false;          // some mask pixel is at or above the saturation level
  int64_t saturated_pixels = 0;    // mask pixels at or above the saturation level
  int64_t black_pixels = 0;        // mask pixels at exactly 0
};

struct G2Summary {
  double noise_sigma = 0.0;            // sigma used for the correction, fraction of full scale
  bool noise_sigma_estimated = false;  // sigma came from EstimateNoiseSigma
  int64_t noise_samples = 0;           // pixels behind the estimate (0 if not estimated)
  double bias_factor = 0.0;            // NoiseBiasFactor(operator)
  double bias_per_pixel = 0.0;  // bias_factor sigma^2, 1/px^2: subtracted where not near a clip
  int grains_measured = 0;      // grains with pixels > 0
  int grains_saturated = 0;
  int grains_cut_by_edge = 0;
};

// Measures every grain (same order as `grains`). `polarized`: non-empty CV_8UC1, CV_16UC1 or
// CV_32FC1 (float: already in [0, 1]). Throws std::invalid_argument for another image, a grain
// with a non-finite centre or a radius that is not finite and > 0, non-finite float pixels in a
// mask, or options that fail Check(). `summary` may be null.
std::vector<GrainG2> MeasureG2(const cv::Mat& polarized,
                               const std::vector<GrainCircle>& grains,
                               const G2Options& options,
                               G2Summary* summary);

struct NoiseEstimate {
  double sigma = 0.0;   // fraction of full scale
  int64_t samples = 0;  // pixels in the final selection
  int iterations = 0;
};

// Estimates the standard deviation of additive white noise from the image itself: the MAD of the
// residual of Immerkaer's mask [1 -2 1; -2 4 -2; 1 -2 1] (J. Immerkaer, "Fast noise variance
// estimation", CVIU 64, 300 (1996); for white noise the residual has variance 36 sigma^2, and it
// cancels any field linear in x or in y), over the pixels where the image is smooth and
// unclipped. A naive global estimate is inflated by the sharp fringes and grain rims, and
// clipped noise (dark-field background, fringe minima, saturation) has a smaller variance; so a
// pixel is used only if no value of its 3 x 3 window is <= 0 or >= saturation_level, its 3 x 3
// mean lies at least 3 sigma from both, and its Sobel/8 gradient^2 is below 16 x the noise-only
// mean 3/8 sigma^2. Starting from the all-pixel estimate, the selection and the estimate are
// iterated (at most 10 times, until sigma changes by < 0.1 %). For Gaussian noise the residual is
// independent of the gradient and the mean (orthogonal symmetric and antisymmetric kernels), so
// the selection does not bias it. The median comes from a fine histogram interpolated in its bin;
// for integer images the bins are whole grey levels, which removes a plain median's bias of up to
// half a level (1.3 % of sigma at sigma = 5 levels). At most max_samples pixels are visited (rows
// subsampled evenly). An image without unclipped interior pixels gives sigma 0 and samples 0.
//
// Measured on rendered 16-bit packings (blur 1 px, then noise): within 1 % of sigma = 0.01, 0.02,
// 0.05, and < 2e-5 without noise, at the rig's 9.4 px/mm and 100 N/m. Limitation: fringe extrema
// have no gradient but a large residual; where dense fringes dominate the image (400 N/m at
// 6.5 px/mm) they leak into the selection and sigma reads high by ~+10 %, +5 %, +2 %, +0.5 % at
// sigma = 0.005, 0.01, 0.02, 0.05: an excess of ~1e-5 in sigma^2, i.e. ~1e-5 /px^2 in the bias.
// Same image requirements as MeasureG2; saturation_level in (0, 1] (std::invalid_argument).
NoiseEstimate EstimateNoiseSigma(const cv::Mat& image, double saturation_level, int max_samples);

}  // namespace fringe

#endif  // FRINGE_IMAGING_GRAIN_G2_H_
