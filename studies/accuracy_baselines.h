// The baselines `fringe bench accuracy` measures the centre finder against, in the same run:
//  - OpenCV's cv::HoughCircles (the tool most users reach for first), with a small grid of its
//    settings so it can be tuned fairly on the small scene;
//  - the finder's disk-minus-ring score computed at full resolution by a spatial (direct)
//    correlation, and by cv::filter2D, instead of FindGrains' coarse level and DFT: what the
//    coarse search buys.
// Neither is a measurement Fringe offers: they exist to be compared with. They live in studies/
// beside the sweep; bench/kernels_benchmark.cc times their kernels alone.
#ifndef FRINGE_STUDIES_ACCURACY_BASELINES_H_
#define FRINGE_STUDIES_ACCURACY_BASELINES_H_

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace fringe {

// A circle found by a baseline, image coordinates (physics.md, "Coordinates and units").
struct BaselineCircle {
  double x_px = 0.0;
  double y_px = 0.0;
  double radius_px = 0.0;
};

// The settings of one cv::HoughCircles call (see OpenCV's imgproc documentation).
struct HoughCirclesSettings {
  bool alt = false;            // false: cv::HOUGH_GRADIENT; true: cv::HOUGH_GRADIENT_ALT
  double dp = 1.0;             // inverse accumulator resolution, >= 1
  double min_dist_px = 50.0;   // minimum distance between centres, px, > 0
  double param1 = 100.0;       // Canny high threshold (the low one is half of it), > 0
  double param2 = 30.0;        // accumulator threshold (GRADIENT), or circularity in (0, 1] (ALT)
  int min_radius_px = 0;       // radius range searched, px
  int max_radius_px = 0;       //
  double blur_sigma_px = 0.0;  // Gaussian pre-blur of the gray image, px; 0: none
};
// cv::HoughCircles as tuned by fringe bench accuracy on the small scene (the best of its grid,
// README "Accuracy and speed"): the baseline every full-frame Hough benchmark runs.
HoughCirclesSettings TunedHoughCircles();

nlohmann::json HoughCirclesSettingsToJson(const HoughCirclesSettings& s);
std::string Describe(const HoughCirclesSettings& s);  // "HOUGH_GRADIENT dp=1 minDist=60 ..."

// The grid searched on the small scene: both methods, their dp, thresholds and a pre-blur, with
// the radius range [0.9 r_min, 1.1 r_max] of the known radii (the same knowledge FindGrains gets
// from `radii_px`) and minDist = r_min (grains overlap by well under a radius). `quick`: four
// settings (tests).
std::vector<HoughCirclesSettings> HoughCirclesGrid(const std::vector<double>& radii_px, bool quick);

// Gray conversion (BGR or gray, 8-bit or 16-bit or float), optional blur, cv::HoughCircles.
std::vector<BaselineCircle> RunHoughCircles(const cv::Mat& image, const HoughCirclesSettings& s);

// How the full-resolution score is correlated with its disk kernels.
enum class ScoreCorrelation {
  kSpatial,   // CorrelateSpatial below: a direct spatial sum over the kernel, O(R) per pixel
  kFilter2D,  // cv::filter2D (OpenCV switches to its own DFT for kernels this large)
};
std::string ToString(ScoreCorrelation method);  // "spatial", "filter2d"

// Direct correlation with zero border: dst(x, y) = sum_{i, j} kernel(j, i) src(y + j - h, x + i -
// h) for a square kernel of odd side 2h + 1 (CV_32FC1 both). Each kernel row's longest run of taps
// exactly 1 is summed from row prefix sums, every other non-zero tap directly: the same sum as the
// tap-by-tap loop, at O(kernel rows + fractional taps) per pixel instead of O(kernel area), which
// is what makes a direct full-resolution correlation with ~180 x 180 disks finish at all. Exact
// (up to float rounding of the prefix sums) for inputs whose row sums float holds exactly, such as
// binary maps. Throws std::invalid_argument for another type or an even or non-square kernel.
void CorrelateSpatial(const cv::Mat& src, const cv::Mat& kernel, cv::Mat* dst);

// The coverage kernel of a centred disk of radius r px: side 2 half + 1, CV_32FC1.
cv::Mat DiskCoverageKernel(double radius_px, int half);

struct DirectScoreOptions {
  std::vector<double> radii_px;  // one per size class, ascending, each in [2, 10000]
  double ring_width = 0.2;       // as DetectOptions::ring_width
  double min_score = 0.3;        // as DetectOptions::min_score
  double max_overlap = 0.15;     // as DetectOptions::max_overlap
  ScoreCorrelation correlation = ScoreCorrelation::kSpatial;
};

// FindGrains' score without its coarse level: |gray - border median| thresholded by Otsu, then
// per size class disk fill minus ring fill at every full-resolution pixel, 3 x 3 maxima above
// min_score, parabolic sub-pixel peak, greedy suppression across sizes by score. No edge
// normalisation, no edge fit. Throws std::invalid_argument for an empty image or empty radii.
std::vector<BaselineCircle> FindGrainsDirectScore(const cv::Mat& white,
                                                  const DirectScoreOptions& options);

}  // namespace fringe

#endif  // FRINGE_STUDIES_ACCURACY_BASELINES_H_
