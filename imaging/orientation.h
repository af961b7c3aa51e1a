// Per-grain orientation θ from the UV image (docs/physics.md, "Coordinates and units"): the rig's
// UV light shows one bright fluorescent bar through each disk's centre along the grain's
// orientation; θ is the bar's direction in [0, π), from +x (columns) towards +y (rows, pointing
// down the image), and θ and θ + π are the same bar.
//
// Per grain, touching only the grain's bounding box (clipped to the image):
//  1. Mask: the pixels whose centres lie within R − rim_pad_px of the grain centre.
//  2. Statistics of the masked pixels, from their 1024-bin histogram over [0, 1] of full scale
//     (values outside clamped): Otsu's threshold and class means (dark = grain, bright = bar;
//     means from the bin centres, within 5e-4), and the noise as the median absolute deviation
//     × 1.4826 (robust to the bar, which covers well under half of the disk).
//     contrast = bright mean − dark mean; contrast_to_noise = contrast / noise.
//  3. no_bar when contrast < min_contrast, contrast_to_noise < min_contrast_to_noise, or fewer
//     than min_bar_pixels bright pixels: θ is then absent and confidence 0.
//  4. Binarisation within the mask: Otsu's threshold, or (kAdaptive) brighter than the masked
//     local mean by adaptive_offset × contrast, which follows illumination gradients.
//  5. Hough transform (cv::HoughLinesPointSet) of the midpoints of the bright runs of every row
//     and every column of the binary crop: points on the centre line of any straight stripe. The
//     bar passes through the centre, so the accumulator spans only the lines passing within
//     hough_centre_band_px of it. Each of the strongest accumulator lines has its votes
//     recounted as the midpoints within max(1.5 px, rho step) of it (the accumulator splits a
//     stripe's votes between neighbouring rho bins by its sub-pixel position), as a length:
//     / (|cos θ| + |sin θ|), the midpoints a stripe leaves per px. The winner has the most,
//     ties going to the line nearest the centre. no_bar if there is no such line or if its votes,
//     as a length, are below min_bar_length_fraction × its chord through the visible part of the
//     disk: a bar spans the disk, a spot or a short scratch does not. Voting with ~1.4 L midpoints
//     instead of the L w pixels of an L × w bar is w / 1.4 times cheaper, and gives a sharp peak in
//     angle instead of the asin(w / L) wide plateau of a thick binary bar.
//  6. Refinement (refine = true): the principal axis of the second moments of the pixels within
//     a band about the current line, each weighted by its intensity above the dark-class mean
//     (the bar's share of the pixel, blur and edge coverage included). The band's half-width is
//     refine_band_px on the first pass, then half the bar width measured from the minor-axis
//     moment (w = sqrt(12 λ_min)) plus refine_margin_px; it is repeated refine_iterations times.
//     Without refinement θ is the Hough line's angle (quantised to hough_angle_resolution_deg).
//     The refinement, not the Hough step, sets the accuracy: from a seed within a few degrees it
//     converges to the same θ, so steps of 0.25° to 2° give the same RMS error on the 1000-grain
//     frame (bench/orientation_benchmark.cc), while the Hough cost goes as 1 / step; hence the
//     1° default.
//  7. ambiguous_bar: the bright pixels outside the final band are Hough-transformed again, over
//     every line of the disk; a line among them at more than ambiguity_min_angle_deg from θ with
//     at least ambiguity_ratio × the winner's votes (crossed bars, a second stripe) sets the
//     flag. θ is still reported (the winner's).
//  8. bar_clipped: the chord of the bar's centre line through the R − rim_pad_px disk leaves the
//     image's pixel-centre rectangle [0, width − 1] × [0, height − 1] (θ is still estimated from
//     the part that is seen). A no_bar grain whose mask is cut by the image border (or lies outside
//     it entirely) is flagged bar_clipped too: the bar may be outside the image.
//
// confidence in [0, 1] is the product of two factors, each 1 for an unambiguous, clean bar:
//   vote margin    1 − (votes of the strongest distinct residual line) / (winner's votes);
//   contrast score 1 − min_contrast_to_noise / contrast_to_noise (0 at the no_bar limit).
// E.g. the rig's bar (contrast ~0.85 under noise σ 0.02, blurred) scores ≈ 0.76; crossed bars of
// equal length ≈ 0.1.
//
// Cost: ~0.1 ms a grain of radius 60–75 px, single thread (1000 grains on the 5184 × 3456 frame:
// ~0.1 s, bench/orientation_benchmark.cc); nothing per grain touches more than its box.
#ifndef FRINGE_IMAGING_ORIENTATION_H_
#define FRINGE_IMAGING_ORIENTATION_H_

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "imaging/grain_circle.h"

namespace fringe {

// How the bar's pixels are separated from the rest of the disk before the Hough transform.
enum class Binarization {
  kOtsu,      // one Otsu threshold over the masked pixels of the grain
  kAdaptive,  // brighter than the local masked mean by adaptive_offset × contrast
};
std::string ToString(Binarization binarization);  // "otsu", "adaptive"
// Inverse of ToString; throws std::invalid_argument listing the known names for any other.
Binarization BinarizationFromString(const std::string& name);

struct OrientationOptions {
  Binarization binarization = Binarization::kOtsu;  // see Binarization
  double rim_pad_px = 3.0;       // ignore pixels within this of the rim, px, [0, 1000]
  int adaptive_block_px = 31;    // kAdaptive: side of the local-mean window, px, odd, 3..1001
  double adaptive_offset = 0.3;  // kAdaptive: threshold above the local mean, × contrast, [0, 1)
  // Hough angle step, degrees, (0, 10]. The refinement (step 5) takes θ from the winner's ±2°
  // to the bar's axis; finer steps give the same θ at up to 3× the time (README "Accuracy and
  // speed"); they matter only with refine = false.
  double hough_angle_resolution_deg = 4.0;
  double hough_distance_resolution_px = 1.0;  // Hough distance (rho) step, px, (0, 10]
  double hough_centre_band_px = 8.0;  // the winner passes this close to the centre, px, [0, 1000]
  bool refine = true;                 // sub-degree refinement by the weighted principal axis
  double refine_band_px = 10.0;       // half-width of the first refinement band, px, (0, 1000]
  double refine_margin_px = 3.0;      // added to half the measured bar width (blur), px, [0, 1000]
  int refine_iterations = 3;          // refinement passes, 1..100
  double ambiguity_ratio = 0.5;       // a distinct line with ≥ this × the winner's votes, (0, 1]
  double ambiguity_min_angle_deg = 10.0;  // "distinct": angle from θ above this, deg, [0, 90)
  int min_bar_pixels = 20;                // fewer bright pixels: no_bar, 1..10^7
  double min_bar_length_fraction = 0.5;   // winner's votes (px) / its visible chord, [0, 1]
  double min_contrast = 0.03;  // bright − dark class means, fraction of full scale, [0, 1]
  double min_contrast_to_noise = 8.0;  // contrast / noise below this: no_bar, [0, 10^6]

  // Throws std::invalid_argument "OrientationOptions.<field> = <value>: must be ..." naming the
  // first violated bound.
  void Check() const;
};

nlohmann::json OrientationOptionsToJson(const OrientationOptions& options);
// Strict (util/json_reader.h): an unknown key or a wrong type throws std::runtime_error naming
// `source` and the JSON path. Missing keys keep their defaults. Does not call Check().
OrientationOptions OrientationOptionsFromJson(const nlohmann::json& json,
                                              const std::string& source);

struct GrainOrientation {
  std::optional<double> theta_rad;  // bar direction, rad, [0, π); absent when no_bar
  double confidence = 0.0;          // [0, 1], see the file comment; 0 when no_bar
  bool no_bar = false;              // no bar found: too few bright pixels, too little contrast
  bool ambiguous_bar = false;       // a second distinct strong line competes with the winner
  bool bar_clipped = false;         // part of the bar (or of a no_bar disk) is outside the image
};

// One result per grain, in the order of `grains`. `uv` is a gray image, CV_8UC1, CV_16UC1 or
// CV_32FC1 (intensities taken as fractions of imaging/image_io.h's FullScale). Throws
// std::invalid_argument for an empty image, another type, or options that fail Check(); grains
// of non-positive or non-finite radius or centre get no_bar.
std::vector<GrainOrientation> MeasureOrientations(const cv::Mat& uv,
                                                  const std::vector<GrainCircle>& grains,
                                                  const OrientationOptions& options);

}  // namespace fringe

#endif  // FRINGE_IMAGING_ORIENTATION_H_
