// Grain centres from the white image (or one channel of an RGB frame): foreground map, threshold,
// a disk-minus-ring score per grain size at a coarse level, maxima suppressed across sizes, then
// sub-pixel refinement at full resolution. Defaults need no tuning per image set: the background
// colour, the threshold and (when not given) the grain radii are all estimated from the image.
#ifndef FRINGE_IMAGING_DISK_FINDER_H_
#define FRINGE_IMAGING_DISK_FINDER_H_

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace fringe {

// How a pixel's "grain-ness" is measured before thresholding.
enum class ForegroundMode {
  kDistance,  // |colour - background colour| (any polarity; gray images: |I - background|)
  kBright,    // grains brighter than the background: max(0, I - background)
  kDark,      // grains darker than the background: max(0, background - I)
};
std::string ToString(ForegroundMode mode);
ForegroundMode ForegroundModeFromString(const std::string& name);

enum class ThresholdMethod {
  kOtsu,      // one global Otsu threshold of the foreground map
  kAdaptive,  // local mean over a block of 4 grain diameters (illumination gradients)
};
std::string ToString(ThresholdMethod method);
ThresholdMethod ThresholdMethodFromString(const std::string& name);

enum class SubpixelMethod {
  kNone,       // the coarse maximum, mapped to full resolution
  kParabolic,  // parabolic interpolation of the coarse score around its maximum
  kCentroid,   // centroid of the foreground inside the grain's disk (iterated)
  kEdgeFit,    // circle fitted to sub-pixel edge crossings along rays (default)
};
std::string ToString(SubpixelMethod method);
SubpixelMethod SubpixelMethodFromString(const std::string& name);

struct DetectOptions {
  std::vector<double> radii_px;      // radius of each size class, px, ascending; empty: estimate
  std::vector<double> diameters_mm;  // or diameters, mm, used with px_per_mm when radii_px empty
  double px_per_mm = 0.0;            // camera scale for diameters_mm, > 0 when they are given
  ForegroundMode foreground = ForegroundMode::kDistance;
  std::vector<double> background;  // background colour, RGB (3) or gray (1), [0, 1]; empty:
                                   // the median of the image border
  ThresholdMethod threshold = ThresholdMethod::kOtsu;
  int coarse_scale = 0;       // 0: auto (power of 2 with r_min / s >= 8, at most 8); 1..16
  double ring_width = 0.2;    // width of the score's outer ring / radius, (0, 1]
  double min_score = 0.3;     // disk fill minus ring fill a candidate needs, (0, 1]
  double max_overlap = 0.15;  // overlap depth two accepted grains may share / smaller radius
  SubpixelMethod subpixel = SubpixelMethod::kEdgeFit;
  int edge_rays = 64;      // rays of the edge fit, 16..1024 (README "Accuracy and speed")
  bool drop_edge = false;  // drop grains cut by the image edge or a wall
  // Cell walls, px: [x_left, x_right, y_top, y_bottom]; empty: none. Outside them nothing is a
  // grain; grains the walls cut are found, flagged `edge`, their centres estimated.
  std::vector<double> walls;
  double max_radius_px = 0.0;  // radius estimation: largest radius considered; 0 = image/4

  void Check() const;
};
nlohmann::json DetectOptionsToJson(const DetectOptions& options);
DetectOptions DetectOptionsFromJson(const nlohmann::json& json, const std::string& source);

struct DetectedGrain {
  double x_px = 0.0;
  double y_px = 0.0;
  double radius_px = 0.0;   // fitted (edge fit) or the class radius
  int size_class = 0;       // index into DetectionResult::class_radii_px
  double score = 0.0;       // disk fill minus ring fill at the coarse level, [−1, 1]
  bool edge = false;        // the circle is cut by the image border or a wall
  int edge_points = 0;      // rays that found the edge (edge fit)
  double fit_rms_px = 0.0;  // RMS distance of those edge points from the circle
};

struct DetectionResult {
  std::vector<DetectedGrain> grains;   // in reading order (rows of grains, then x)
  std::vector<double> class_radii_px;  // per size class: given, or estimated then refined
  bool radii_estimated = false;
  std::vector<double> background;  // background colour used, [0, 1]
  double threshold = 0.0;          // threshold of the foreground map used (Otsu)
  ThresholdMethod threshold_method = ThresholdMethod::kOtsu;  // the binarisation applied
  int coarse_scale = 1;
  std::vector<std::string> warnings;  // e.g. "no grains found: the image has no contrast"
};

// Finds the grains in `white` (8/16-bit or float; gray or BGR colour). Throws
// std::invalid_argument for an empty image or options that fail Check().
DetectionResult FindGrains(const cv::Mat& white, const DetectOptions& options);

// The radii given by the options (radii_px, or diameters_mm x px_per_mm / 2); empty if none.
std::vector<double> GivenRadii(const DetectOptions& options);

}  // namespace fringe

#endif  // FRINGE_IMAGING_DISK_FINDER_H_
