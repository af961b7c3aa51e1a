// Grain centres from the white image (or one channel of an RGB frame, or a dark-field polarized
// frame alone). Two modes, each a choice of the stages in imaging/detection_stages.h:
// - fill: a model of the whole frame (two colour classes, the grain class the one that disks
//   explain), threshold, radius estimate, a disk-minus-ring score per grain size at a coarse
//   level, maxima suppressed across sizes, sub-pixel edge fit at full resolution;
// - rim: for frames where grains are seen only by their edges (PeGS-style dark-field frames):
//   oriented edge evidence accumulated along circles of each radius, the same peak picking, a
//   sub-pixel fit to the rim's outer boundary.
// `auto` runs fill and falls back to rim when the self-check finds the fill poor. Grains cut by
// the image edge or a wall are fitted on their visible arc with the class radius. Every result
// carries a self-check (DetectionQuality) and the flag poor_detection where it fails its bounds.
// Defaults need no tuning per image set: background, polarity, threshold, mode and (when not
// given) the grain radii are all estimated from the image (docs/detect.md).
#ifndef FRINGE_IMAGING_DISK_FINDER_H_
#define FRINGE_IMAGING_DISK_FINDER_H_

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace fringe {

// How a pixel's "grain-ness" is measured before thresholding.
enum class ForegroundMode {
  kAuto,      // two colour classes of the frame; the grain class is the one disks explain best
  kDistance,  // |colour - background colour| (any polarity; gray images: |I - background|)
  kBright,    // grains brighter than the background: max(0, I - background)
  kDark,      // grains darker than the background: max(0, background - I)
};
std::string ToString(ForegroundMode mode);
ForegroundMode ForegroundModeFromString(const std::string& name);

enum class DetectionMode {
  kAuto,  // fill; rim when the fill's self-check fails and the rim evidence is good
  kFill,  // grains as regions of their own colour (white light, the red channel of RGB)
  kRim,   // grains seen only by their edges (a dark-field polarized frame used alone)
};
std::string ToString(DetectionMode mode);
DetectionMode DetectionModeFromString(const std::string& name);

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
  DetectionMode mode = DetectionMode::kAuto;
  ForegroundMode foreground = ForegroundMode::kAuto;  // bright/dark force the grain polarity
  std::vector<double> background;  // background colour, RGB (3) or gray (1), [0, 1]; empty:
                                   // from the frame model (distance: the border median)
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
  double radius_px = 0.0;     // fitted (edge fit) or the class radius
  int size_class = 0;         // index into DetectionResult::class_radii_px
  double score = 0.0;         // disk fill minus ring fill at the coarse level, [−1, 1]
  bool edge = false;          // the circle is cut by the image border or a wall
  int edge_points = 0;        // rays that found the edge (edge fit)
  double fit_rms_px = 0.0;    // RMS distance of those edge points from the circle
  double visible_rim = 1.0;   // share of the circle inside the image (and walls), [0, 1]
  bool radius_fixed = false;  // cut grain: centre fitted with its class radius
};

// The self-check of one frame's detection. Bounds (kPoor* in disk_finder.cc, from measurements
// in docs/detect.md): below them the flag "poor_detection" and a warning.
struct DetectionQuality {
  double explained = 0.0;    // fill: share of the foreground inside the found disks, [0, 1]
  double purity = 0.0;       // fill: share of the found disks' pixels that is foreground, [0, 1]
  double rim_support = 0.0;  // median share of a grain's visible rays that found its edge
  double coverage = 0.0;     // share of the frame inside the found circles, [0, 1]
  std::vector<double> radius_spread;  // per class: 1.4826 MAD / median of uncut fitted radii
  // Share of the edge-fitted grains whose fit leaves an rms above 2 % of their radius: regions
  // between grains taken for grains are not circles, [0, 1].
  double noncircular = 0.0;
  // fill: share of the grain-sized regions (found or not) that are dimmer than the threshold
  // and not found: light falling across the frame leaves whole grains below it, [0, 1].
  double dim_grains = 0.0;
  std::vector<std::string> flags;  // "poor_detection", "no_grains"
  bool Poor() const;
};
nlohmann::json DetectionQualityToJson(const DetectionQuality& quality);

struct DetectionResult {
  std::vector<DetectedGrain> grains;   // in reading order (rows of grains, then x)
  std::vector<double> class_radii_px;  // per size class: given, or estimated then refined
  bool radii_estimated = false;
  DetectionMode mode = DetectionMode::kFill;  // the mode that ran (auto resolved)
  std::string polarity;                       // fill: "dark" or "bright" grains, or "distance"
  std::string background_source;              // "model", "given" or "border"
  double polarity_evidence[2] = {0.0, 0.0};   // auto polarity: disk evidence dark, bright
  DetectionQuality quality;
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
