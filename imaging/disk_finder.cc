#include "imaging/disk_finder.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "imaging/detection_stages.h"
#include "imaging/image_buffer.h"
#include "imaging/image_io.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

using detection::Candidate;
using detection::CircleFit;
using detection::Median;
using detection::OtsuSplit;

constexpr double kPi = 3.14159265358979323846;

// Self-check bounds (docs/detect.md "Self-check" has the measurements behind them): good frames
// of every kind tested give explained and purity >= 0.9 and rim support >= 0.7; the failure
// cases (noise, blank, wrong background, gaps taken for grains) give explained or purity
// below 0.6.
constexpr double kPoorExplained = 0.75;
constexpr double kPoorPurity = 0.75;
constexpr double kPoorRimSupport = 0.5;
constexpr double kPoorRadiusSpread = 0.1;
// A grain's edge fit is not a circle above this rms / radius; a frame is poor when more than
// kPoorNonCircular of its fitted grains are not. Good frames (every test frame, pepe, PeGS):
// at most 1.8 % of grains above 0.02 r, the worst real one 0.013 r; the gaps of a rim-only frame
// taken for grains in fill mode: 21 %; noise and a wrong background: 94-97 %.
constexpr double kNonCircularRms = 0.02;
constexpr double kPoorNonCircular = 0.1;
// Rim mode: a real disk's outline seen through a lens is not quite a circle (away from the
// optical axis the camera sees past the face onto the side wall, which widens the outline
// radially): on the PeGS2 dark-field frame (r 125 px) the rim fits leave 0.3-6 px rms, most of
// them 1-4 px, at centres agreeing with PeGS2's to 2.7 px (median). The rim points are edges of
// the rim's sign and level, so a region between grains does not make a rim; the bound only
// has to reject fits through scattered edges.
constexpr double kNonCircularRimRms = 0.04;
// Rim mode: the found circles must cover this share of the frame. Rim-only frames are dense
// packings (a dark-field frame alone is read for forces): good rendered ones, loaded or not, give
// 0.74-0.81 at phi 0.75-0.86; a size class missed by the radius estimate, 0.37-0.50. A sparse
// rim-only frame (phi below 0.6 in view) is flagged too.
constexpr double kPoorRimCoverage = 0.6;
// Fill mode: at most this share of the grain-sized regions may be dimmer than the threshold
// and left unfound (DimGrainShare). Light falling four-fold across a dark-field frame leaves the
// dim side's grains below Otsu's level: background to the binary, so explained and purity stay
// at 0.79-0.85 / 0.88-0.93 while half the grains are missed (dim share 0.34-0.41); good frames
// give 0-0.014.
constexpr double kPoorDimGrains = 0.1;
// DimGrainShare: the map outside the found disks must split into two classes this far apart
// (in units of the grain contrast) to hold dim grains at all. Measured: the dim sides of the
// four-fold falloff frames 0.50-0.57; the PeGS frame's textured background 0.23 (its disks in
// that texture would count 11 "dim grains" of 29); rendered packings and pepe 0.05-0.12 (the
// crowded frames' rest splits at 0.9-1.25, blurred edges and cut grains, but holds no dim disk).
constexpr double kMinDimContrast = 0.35;
// Rim mode: a rim must be found on this share of its rays in view. At phi 0.86 a grain's contacts
// hide its outer boundary on about 45 % of them (a neighbour's rim lies against it), and bright
// fringes at the rim on more: heavily loaded grains give 0.35-0.5.
constexpr double kMinRimShare = 0.35;
// Rim mode, a cut grain's refit (4x the rays): the same reasoning on a short arc.
constexpr double kMinCutShare = 0.3;
// Of full scale: two colour classes closer than this are no contrast.
constexpr double kMinContrast = 0.02;
// A grain with less of its rim inside the image than this is not fitted (nor reported).
constexpr double kMinVisibleRim = 0.3;

[[noreturn]] void Fail(const std::string& field,
                       const std::string& value,
                       const std::string& bound) {
  ThrowOptionError("DetectOptions", field, value, bound);
}

std::string List(const std::vector<double>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + FormatValue(v[i]);
  return s + "]";
}

// Per-channel median of a frame along the image border (BGR order for colour), as fractions of
// full scale: the legacy `foreground: distance` background.
std::vector<double> BorderMedian(const cv::Mat& image) {
  const int w = image.cols, h = image.rows, ch = image.channels();
  const int band = std::max(1, std::min(w, h) / 100);
  cv::Mat unit;
  image.convertTo(unit, CV_MAKETYPE(CV_32F, ch), 1.0 / FullScale(image));
  std::vector<std::vector<double>> values(ch);
  for (int y = 0; y < h; ++y) {
    const float* row = unit.ptr<float>(y);
    const bool full_row = y < band || y >= h - band;
    for (int x = 0; x < w; ++x) {
      if (!full_row && x >= band && x < w - band) {
        x = w - band - 1;
        continue;
      }
      for (int c = 0; c < ch; ++c) values[c].push_back(row[x * ch + c]);
    }
  }
  std::vector<double> out;
  for (auto& v : values) out.push_back(Median(std::move(v)));
  return out;
}

// |colour - background| of every pixel (the legacy distance map), and the mean colours of the
// two classes Otsu finds on it.
void DistanceClasses(const cv::Mat& image,
                     const std::vector<double>& bg,
                     std::vector<double>* low,
                     std::vector<double>* high) {
  const int ch = image.channels();
  cv::Mat unit;
  image.convertTo(unit, CV_MAKETYPE(CV_32F, ch), 1.0 / FullScale(image));
  cv::Mat d(image.size(), CV_32F);
  for (int y = 0; y < image.rows; ++y) {
    const float* p = unit.ptr<float>(y);
    float* o = d.ptr<float>(y);
    for (int x = 0; x < image.cols; ++x) {
      double s = 0;
      for (int c = 0; c < ch; ++c) s += (p[x * ch + c] - bg[c]) * (p[x * ch + c] - bg[c]);
      o[x] = static_cast<float>(std::sqrt(s));
    }
  }
  const OtsuSplit split = detection::Otsu(d);
  const cv::Mat above = d > split.threshold;
  const cv::Scalar lo = cv::mean(unit, ~above), hi = cv::mean(unit, above);
  low->assign(ch, 0.0);
  high->assign(ch, 0.0);
  for (int c = 0; c < ch; ++c) {
    (*low)[c] = lo[c];
    (*high)[c] = hi[c];
  }
}

// The region grains may occupy (pixel centres) and its mask (empty: the whole image).
void RegionOf(const cv::Mat& image,
              const DetectOptions& options,
              cv::Rect2d* region,
              cv::Mat* inside_region) {
  *region = cv::Rect2d(0.0, 0.0, image.cols - 1.0, image.rows - 1.0);
  inside_region->release();
  if (options.walls.empty()) return;
  const double x0 = std::max(0.0, options.walls[0]),
               x1 = std::min(image.cols - 1.0, options.walls[1]);
  const double y0 = std::max(0.0, options.walls[2]),
               y1 = std::min(image.rows - 1.0, options.walls[3]);
  if (!(x1 > x0 && y1 > y0)) {
    throw std::invalid_argument("DetectOptions.walls = " + List(options.walls) +
                                ": the cell lies outside the " + std::to_string(image.cols) +
                                " x " + std::to_string(image.rows) + " image");
  }
  *region = cv::Rect2d(x0, y0, x1 - x0, y1 - y0);
  *inside_region = cv::Mat::zeros(image.rows, image.cols, CV_8U);
  (*inside_region)(cv::Rect(static_cast<int>(std::ceil(x0)), static_cast<int>(std::ceil(y0)),
                            static_cast<int>(std::floor(x1)) - static_cast<int>(std::ceil(x0)) + 1,
                            static_cast<int>(std::floor(y1)) - static_cast<int>(std::ceil(y0)) + 1))
      .setTo(255);
}

int ClassOfRadius(double r, const std::vector<double>& radii) {
  size_t best = 0;
  for (size_t k = 1; k < radii.size(); ++k) {
    if (std::abs(std::log(r / radii[k])) < std::abs(std::log(r / radii[best]))) best = k;
  }
  return static_cast<int>(best);
}

// A grain at a candidate, with its class radius.
DetectedGrain GrainAt(const Candidate& c, const std::vector<double>& radii) {
  DetectedGrain g;
  g.x_px = c.x;
  g.y_px = c.y;
  g.size_class = c.size_class;
  g.radius_px = radii[c.size_class];
  g.score = c.score;
  return g;
}

// A fitted circle becomes the grain's: centre, radius, the class nearest that radius.
void AdoptFit(const CircleFit& fit, const std::vector<double>& radii, DetectedGrain* g) {
  g->x_px = fit.x;
  g->y_px = fit.y;
  g->radius_px = fit.r;
  g->edge_points = fit.points;
  g->fit_rms_px = fit.rms;
  g->size_class = ClassOfRadius(fit.r, radii);
}

double MaxRadius(const DetectOptions& options, const cv::Mat& image) {
  return options.max_radius_px > 0 ? options.max_radius_px
                                   : 0.25 * std::min(image.cols, image.rows);
}

// ---- Foreground model ------------------------------------------------------------------------
// The normalised map (background 0, grain 1) of the white image, with the background colour and
// polarity chosen, and Otsu's level on it. False when the frame has no contrast (a warning says
// so).
bool ModelForeground(const cv::Mat& white,
                     const DetectOptions& options,
                     DetectionResult* result,
                     cv::Mat* map,
                     double* level) {
  const int channels = white.channels();
  auto to_bgr = [&](const std::vector<double>& rgb) {
    return channels == 3 ? std::vector<double>{rgb[2], rgb[1], rgb[0]} : rgb;
  };
  std::vector<double> bg, grain;
  if (!options.background.empty() || options.foreground == ForegroundMode::kDistance) {
    // A given background (or the legacy border median): the classes by distance from it.
    if (!options.background.empty()) {
      if (static_cast<int>(options.background.size()) != channels) {
        throw std::invalid_argument(
            "DetectOptions.background has " + std::to_string(options.background.size()) +
            " values but the white image has " + std::to_string(channels) + " channels");
      }
      bg = to_bgr(options.background);
      result->background_source = "given";
    } else {
      bg = BorderMedian(white);
      result->background_source = "border";
    }
    std::vector<double> low, high;
    DistanceClasses(white, bg, &low, &high);
    double d2 = 0;
    for (int c = 0; c < channels; ++c) d2 += (high[c] - bg[c]) * (high[c] - bg[c]);
    if (!(std::sqrt(d2) > kMinContrast)) {
      result->warnings.push_back("no grains found: the white image has no contrast (" +
                                 FormatValue(std::sqrt(d2)) + " of full scale)");
      return false;
    }
    // Grain colour: the class far from the background; the background: the near class.
    grain = high;
    bg = low;
    double sum_g = 0, sum_b = 0;
    for (int c = 0; c < channels; ++c) {
      sum_g += grain[c];
      sum_b += bg[c];
    }
    result->polarity = options.foreground == ForegroundMode::kDistance
                           ? "distance"
                           : (sum_g < sum_b ? "dark" : "bright");
  } else {
    // On a noisy frame (pixel noise above 0.1 of the class separation: pepe's test images) the
    // model works on a smoothed copy, as the edge fit does.
    cv::Mat frame = white;
    detection::ColourClasses classes = detection::SplitColourClasses(white);
    const double noise = detection::PixelNoiseSigma(white);
    if (classes.separation > 0.0 && noise > 0.1 * classes.separation) {
      const double sigma = std::clamp(10.0 * noise / classes.separation, 1.0, 3.0);
      cv::GaussianBlur(white, frame, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
      classes = detection::SplitColourClasses(frame);
      result->warnings.push_back("noisy frame: pixel noise " + FormatValue(noise) +
                                 " of full scale; the foreground model used a copy smoothed by " +
                                 FormatValue(std::round(sigma * 100) / 100) + " px");
    }
    if (!(classes.separation > kMinContrast)) {
      result->warnings.push_back("no grains found: the white image has no contrast (" +
                                 FormatValue(classes.separation) + " of full scale)");
      return false;
    }
    bool dark = options.foreground == ForegroundMode::kDark;
    if (options.foreground == ForegroundMode::kAuto) {
      // Each class in turn as the grain class, on a copy of about 0.3 MP: the one whose regions
      // disks explain is the grain class.
      const int f = std::max(1, static_cast<int>(std::sqrt(white.total() / 0.3e6)));
      // A regular subsample (reads only what it keeps); a noisy frame was smoothed above.
      cv::Mat small = frame;
      if (f > 1) {
        cv::resize(frame, small, cv::Size(frame.cols / f, frame.rows / f), 0, 0, cv::INTER_NEAREST);
      }
      std::vector<double> given;
      for (double r : GivenRadii(options)) given.push_back(r / f);
      for (int k = 0; k < 2; ++k) {
        const cv::Mat m = detection::ProjectionMap(small, k == 0 ? classes.high : classes.low,
                                                   k == 0 ? classes.low : classes.high);
        const detection::DiskEvidence e = detection::MeasureDiskEvidence(m > 0.5f, given);
        result->polarity_evidence[k] = e.Score();
      }
      dark = result->polarity_evidence[0] >= result->polarity_evidence[1];
    }
    grain = dark ? classes.low : classes.high;
    bg = dark ? classes.high : classes.low;
    result->polarity = dark ? "dark" : "bright";
    result->background_source = "model";
  }
  result->background = channels == 3 ? std::vector<double>{bg[2], bg[1], bg[0]} : bg;
  *map = detection::ProjectionMap(white, bg, grain);
  const OtsuSplit split = detection::Otsu(*map);
  const double contrast = split.high_mean - split.low_mean;
  if (!(contrast > 0.1)) {  // the projection is in units of the class separation (~1)
    result->warnings.push_back("no grains found: the two colour classes do not separate");
    return false;
  }
  map->convertTo(*map, CV_32F, 1.0 / contrast, -split.low_mean / contrast);
  result->threshold = split.threshold;
  *level = (split.threshold - split.low_mean) / contrast;  // Otsu's level on the normalised map
  return true;
}

// Flattens a background trend (illumination gradient, vignette) of the normalised map: the
// opening with a square larger than any grain (every such square holds some background),
// smoothed; subtracted where it varies by more than 0.15 of the contrast. Returns the new Otsu
// level, or a negative value when the map was uniform enough and left alone.
double FlattenBackground(double r_max, cv::Mat* fn, std::vector<std::string>* warnings) {
  const int f = std::max(1, static_cast<int>(r_max / 8.0));
  cv::Mat small, opened, trend;
  cv::resize(*fn, small, cv::Size(std::max(1, fn->cols / f), std::max(1, fn->rows / f)), 0, 0,
             cv::INTER_AREA);
  const int k = 2 * static_cast<int>(1.5 * r_max / f) + 1;
  cv::morphologyEx(small, opened, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
  cv::GaussianBlur(opened, opened, cv::Size(0, 0), 0.5 * k, 0.5 * k, cv::BORDER_REFLECT);
  double lo, hi;
  cv::minMaxLoc(opened, &lo, &hi);
  if (!(hi - lo > 0.15)) return -1.0;
  cv::resize(opened, trend, fn->size(), 0, 0, cv::INTER_LINEAR);
  *fn -= trend;
  const OtsuSplit flat = detection::Otsu(*fn);
  const double c = flat.high_mean - flat.low_mean;
  fn->convertTo(*fn, CV_32F, 1.0 / c, -flat.low_mean / c);
  warnings->push_back("uneven illumination: the background level varied by " +
                      FormatValue(std::round(100 * (hi - lo)) / 100) +
                      " of the contrast and was flattened");
  return (flat.threshold - flat.low_mean) / c;
}

// Background plateau pixels: the binary calls background the pixel and its eight neighbours
// at 2 px (tested per sample, no full-frame erosion; grain edges are smooth at this scale).
struct Plateau {
  const cv::Mat& binary;
  bool operator()(int x, int y) const {
    for (int dy = -2; dy <= 2; dy += 2) {
      const int yy = std::clamp(y + dy, 0, binary.rows - 1);
      const uchar* b = binary.ptr<uchar>(yy);
      for (int dx = -2; dx <= 2; dx += 2) {
        if (b[std::clamp(x + dx, 0, binary.cols - 1)]) return false;
      }
    }
    return true;
  }
};

// The map's robust background spread and, above 0.05 of the contrast, a smoothed copy for the
// edge fit (a symmetric blur moves no edge of a disk; it shrinks the radius by ~sigma^2 / 2R).
cv::Mat EdgeMap(const cv::Mat& fn, const Plateau& plateau, double* background_level) {
  auto background_values = [&](const cv::Mat& m) {
    std::vector<double> v;
    for (int y = 0; y < m.rows; y += 3) {
      const float* p = m.ptr<float>(y);
      for (int x = y % 7; x < m.cols; x += 7) {
        if (plateau(x, y)) v.push_back(p[x]);
      }
    }
    return v;
  };
  std::vector<double> values = background_values(fn);
  const double centre = Median(values);
  for (double& v : values) v = std::abs(v - centre);
  const double spread = 1.4826 * Median(values);
  cv::Mat edge_map = fn;
  if (spread > 0.05) {
    const double sigma = std::min(3.0, 10.0 * spread);
    cv::GaussianBlur(fn, edge_map, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
  }
  *background_level = Median(background_values(edge_map));
  return edge_map;
}

// Median of the map over a grain's central disk (its inside level for the edge fit).
double InsideLevel(const cv::Mat& map, double cx, double cy, double rr) {
  std::vector<double> inside;
  for (int y = std::max(0, static_cast<int>(cy - rr));
       y <= std::min(map.rows - 1, static_cast<int>(cy + rr)); y += 2) {
    for (int x = std::max(0, static_cast<int>(cx - rr));
         x <= std::min(map.cols - 1, static_cast<int>(cx + rr)); x += 2) {
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= rr * rr)
        inside.push_back(map.at<float>(y, x));
    }
  }
  return inside.empty() ? 1.0 : Median(inside);
}

// Median background level just outside a fitted circle, on background plateau pixels (2 px or
// more from any grain pixel: in a dense packing the rest of a gap is raised by the blurred
// edges around it, which would pull every edge crossing inwards).
bool OutsideLevel(const cv::Mat& edge_map,
                  const Plateau& plateau,
                  const cv::Rect2d& region,
                  const CircleFit& fit,
                  double* level) {
  std::vector<double> outside;
  for (int k = 0; k < 256; ++k) {
    const double phi = 2.0 * kPi * k / 256;
    for (double dr : {4.5, 6.0, 8.0}) {
      const int x = static_cast<int>(std::lround(fit.x + (fit.r + dr) * std::cos(phi)));
      const int y = static_cast<int>(std::lround(fit.y + (fit.r + dr) * std::sin(phi)));
      if (x < region.x || y < region.y || x > region.x + region.width ||
          y > region.y + region.height || !plateau(x, y)) {
        continue;
      }
      outside.push_back(edge_map.at<float>(y, x));
    }
  }
  if (outside.size() < 32) return false;
  *level = Median(outside);
  return true;
}

// Per-grain boundary points for a refit: what the fill or rim mode measures at a circle.
using PointSource =
    std::function<std::vector<cv::Point2d>(double x, double y, double r, bool* cut)>;

// The shared tail of both modes: grains whose refined circles overlap too much lose to the
// better score; class radii from the uncut fits; cut grains refitted with their class radius on
// their visible arc; grains with too little rim in view dropped; reading order.
void FinishGrains(const std::vector<double>& radii,
                  const cv::Rect2d& region,
                  const DetectOptions& options,
                  const PointSource& points_at,
                  double min_cut_support,
                  DetectionResult* result) {
  std::vector<DetectedGrain>& grains = result->grains;
  {
    std::vector<size_t> order(grains.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(),
              [&](size_t a, size_t b) { return grains[a].score > grains[b].score; });
    std::vector<DetectedGrain> kept;
    for (size_t i : order) {
      const DetectedGrain& g = grains[i];
      bool clash = false;
      for (const DetectedGrain& k : kept) {
        const double limit =
            g.radius_px + k.radius_px - options.max_overlap * std::min(g.radius_px, k.radius_px);
        if (std::hypot(g.x_px - k.x_px, g.y_px - k.y_px) < limit) {
          clash = true;
          break;
        }
      }
      if (!clash) kept.push_back(g);
    }
    grains = std::move(kept);
  }
  // Refitted radii refine the class radii (reported); a class keeps its given or estimated
  // radius when it has no uncut refined grain.
  result->class_radii_px = radii;
  result->quality.radius_spread.assign(radii.size(), 0.0);
  for (size_t k = 0; k < radii.size(); ++k) {
    std::vector<double> fitted;
    for (const DetectedGrain& g : grains) {
      if (g.size_class == static_cast<int>(k) && g.edge_points > 0 && !g.edge)
        fitted.push_back(g.radius_px);
    }
    if (fitted.empty()) continue;
    const double m = Median(fitted);
    result->class_radii_px[k] = m;
    for (double& v : fitted) v = std::abs(v - m);
    result->quality.radius_spread[k] = 1.4826 * Median(fitted) / m;
  }
  // Cut grains: the centre alone on the visible arc, with the radius of the class whose fixed
  // fit leaves the smaller residual. A free fit of a short arc trades centre against radius.
  std::vector<DetectedGrain> kept;
  for (DetectedGrain g : grains) {
    if (g.edge && points_at) {
      CircleFit best;
      int best_class = g.size_class;
      // The free fit's class when it had one (on 40 % of a rim the free radius is good to a few
      // per cent, classes differ by 25 %); otherwise every class is tried.
      for (size_t k = 0; k < result->class_radii_px.size(); ++k) {
        if (g.edge_points > 0 && static_cast<int>(k) != g.size_class) continue;
        const double r = result->class_radii_px[k];
        bool cut = false;
        CircleFit f = detection::FitCircle(points_at(g.x_px, g.y_px, r, &cut), r);
        if (f.ok && std::hypot(f.x - g.x_px, f.y - g.y_px) < 0.5 * r) {
          // Once more from the refined centre: the rays are then radial.
          const CircleFit again = detection::FitCircle(points_at(f.x, f.y, r, &cut), r);
          if (again.ok && again.points >= f.points / 2) f = again;
        }
        // The class whose radius keeps the most edge points (a wrong radius fits only part of
        // the arc), the smaller residual between near-equals.
        const bool better = !best.ok || f.points > 1.1 * best.points ||
                            (f.points >= best.points / 1.1 && f.rms < best.rms);
        if (f.ok && better) {
          best = f;
          best_class = static_cast<int>(k);
        }
      }
      if (best.ok && best.points >= 8) {
        g.x_px = best.x;
        g.y_px = best.y;
        g.radius_px = best.r;
        g.size_class = best_class;
        g.edge_points = best.points;
        g.fit_rms_px = best.rms;
        g.radius_fixed = true;
      }
    }
    g.visible_rim = detection::VisibleRimFraction(g.x_px, g.y_px, g.radius_px, region);
    const bool centre_inside = region.contains(cv::Point2d(g.x_px, g.y_px));
    if (g.visible_rim < kMinVisibleRim || (!centre_inside && g.edge_points == 0)) continue;
    // A cut grain's refit must find its edge on this share of the rays in view (4x the rays).
    if (g.radius_fixed && g.edge_points < min_cut_support * 4 * options.edge_rays * g.visible_rim)
      continue;
    if (g.edge && options.drop_edge) continue;
    kept.push_back(g);
  }
  grains = std::move(kept);
  const double r_min = radii.front();
  std::sort(grains.begin(), grains.end(), [&](const DetectedGrain& a, const DetectedGrain& b) {
    const int ra = static_cast<int>(std::floor(a.y_px / r_min)),
              rb = static_cast<int>(std::floor(b.y_px / r_min));
    return ra != rb ? ra < rb : a.x_px < b.x_px;
  });
}

bool IsCut(const DetectedGrain& g, const cv::Rect2d& region) {
  return g.x_px - g.radius_px < region.x - 0.5 || g.y_px - g.radius_px < region.y - 0.5 ||
         g.x_px + g.radius_px > region.x + region.width + 0.5 ||
         g.y_px + g.radius_px > region.y + region.height + 0.5;
}

// ---- Fill mode -------------------------------------------------------------------------------
// Share of the grains (found or not) that are dim: disks of the class radii on the map outside
// the found disks, binarised at Otsu's level of that rest, whose interior stays below the fill
// threshold `level`. Light falling across the frame leaves whole grains under the threshold;
// the binary calls them background, so explained and purity cannot see the holes they leave,
// but the rest of the map then splits into gaps and dim grains, which disks explain. On a good
// frame the rest is background alone: no second class, or no disks in it. The check runs on the
// map averaged over the fill's coarse `scale` (a dim grain needs finding, not placing): on the
// 18 MP crowded frame at full resolution it cost 0.18-0.58 s, a third of the detection.
double DimGrainShare(const cv::Mat& fn,
                     const cv::Mat& inside_region,
                     const std::vector<double>& radii,
                     int scale,
                     double level,
                     const DetectOptions& options,
                     const std::vector<DetectedGrain>& grains) {
  if (grains.empty()) return 0.0;
  const int f = std::max(1, scale);
  cv::Mat map, inside;
  if (f > 1) {
    cv::resize(fn, map, cv::Size(std::max(1, fn.cols / f), std::max(1, fn.rows / f)), 0, 0,
               cv::INTER_AREA);
    if (!inside_region.empty())
      cv::resize(inside_region, inside, map.size(), 0, 0, cv::INTER_NEAREST);
  } else {
    map = fn;
    inside = inside_region;
  }
  const double fx = static_cast<double>(map.cols) / fn.cols,
               fy = static_cast<double>(map.rows) / fn.rows;
  cv::Mat rest = inside.empty() ? cv::Mat(map.size(), CV_8U, cv::Scalar(255)) : inside.clone();
  // The found disks and their blurred edges (a few px) are not part of the rest.
  for (const DetectedGrain& g : grains) {
    cv::circle(rest,
               cv::Point(static_cast<int>(std::lround((g.x_px + 0.5) * fx - 0.5)),
                         static_cast<int>(std::lround((g.y_px + 0.5) * fy - 0.5))),
               static_cast<int>(std::ceil((g.radius_px + std::max(2.0, 0.1 * g.radius_px)) * fx)),
               cv::Scalar(0), cv::FILLED);
  }
  // A regular subsample of about 1e6 pixels, as Otsu takes of the whole map.
  const int step = std::max(1, static_cast<int>(std::sqrt(map.total() / 1e6)));
  std::vector<float> values;
  for (int y = 0; y < map.rows; y += step) {
    const float* p = map.ptr<float>(y);
    const uchar* m = rest.ptr<uchar>(y);
    for (int x = 0; x < map.cols; x += step) {
      if (m[x]) values.push_back(p[x]);
    }
  }
  if (values.size() < 16) return 0.0;
  const OtsuSplit split =
      detection::Otsu(cv::Mat(1, static_cast<int>(values.size()), CV_32F, values.data()));
  if (!(split.high_mean - split.low_mean > kMinDimContrast) || !(split.threshold < level))
    return 0.0;
  const cv::Mat dim = (map > split.threshold) & rest;
  std::vector<double> small_radii;
  for (double r : radii) small_radii.push_back(r * fx);
  // Scored coarser still, while the smallest disk keeps a radius of 4 score pixels.
  int score_scale = 1;
  while (score_scale < 8 && small_radii.front() / (2 * score_scale) >= 4.0) score_scale *= 2;
  const std::vector<detection::ScoreMap> scores =
      detection::DiskScores(dim, inside, small_radii, score_scale, options.ring_width, 0.5);
  int dim_grains = 0;
  for (const Candidate& c :
       detection::PickPeaks(scores, small_radii, options.min_score, options.max_overlap)) {
    // Dim: the interior lies below the fill threshold (a brighter region the binary holds and
    // the disks missed counts against `explained` instead).
    if (InsideLevel(map, c.x, c.y, 0.5 * small_radii[c.size_class]) < level) ++dim_grains;
  }
  return static_cast<double>(dim_grains) / (dim_grains + static_cast<double>(grains.size()));
}

DetectionResult DetectFill(const cv::Mat& white,
                           const DetectOptions& options,
                           const cv::Rect2d& region,
                           const cv::Mat& inside_region) {
  DetectionResult result;
  result.mode = DetectionMode::kFill;
  cv::Mat fn;
  double otsu_level = 0.5;
  if (!ModelForeground(white, options, &result, &fn, &otsu_level)) {
    result.class_radii_px = GivenRadii(options);
    return result;
  }
  std::vector<double> radii = GivenRadii(options);
  const bool adaptive = options.threshold == ThresholdMethod::kAdaptive;
  auto binarize = [&](double lvl) {
    const bool local = adaptive && !radii.empty();
    result.threshold_method = local ? ThresholdMethod::kAdaptive : ThresholdMethod::kOtsu;
    return detection::Binarize(fn, lvl, local, radii.empty() ? 0.0 : radii.back(), inside_region);
  };
  cv::Mat binary = binarize(otsu_level);
  if (radii.empty()) {
    radii = detection::EstimateRadii(binary, region, MaxRadius(options, white));
    result.radii_estimated = true;
    if (radii.empty()) {
      result.warnings.push_back("no grains found: no particle region is 4 px or more across");
      return result;
    }
    if (adaptive) binary = binarize(otsu_level);
  }
  const double flat_level = FlattenBackground(radii.back(), &fn, &result.warnings);
  if (flat_level >= 0.0) {
    otsu_level = flat_level;
    binary = binarize(otsu_level);
    if (result.radii_estimated) {
      const std::vector<double> again =
          detection::EstimateRadii(binary, region, MaxRadius(options, white));
      if (!again.empty()) radii = again;
    }
  }
  const double r_min = radii.front(), r_max = radii.back();

  int s = options.coarse_scale;
  if (s == 0) {
    s = 1;
    while (s < 8 && r_min / (2 * s) >= 8.0) s *= 2;
  }
  result.coarse_scale = s;
  const std::vector<detection::ScoreMap> scores =
      detection::DiskScores(binary, inside_region, radii, s, options.ring_width,
                            // The edge fit can place a grain whose centre lies beyond the image
                            // edge (a quarter of its disk in view); the others cannot.
                            options.subpixel == SubpixelMethod::kEdgeFit ? 0.25 : 0.5);
  const std::vector<Candidate> accepted =
      detection::PickPeaks(scores, radii, options.min_score, options.max_overlap);

  double background_level = 0.0;
  const Plateau plateau{binary};
  const cv::Mat edge_map =
      options.subpixel == SubpixelMethod::kEdgeFit ? EdgeMap(fn, plateau, &background_level) : fn;
  // Cut grains are refitted on 4x the rays: their visible arc is short and neighbours take
  // some of it.
  auto fill_points = [&](double x, double y, double r, bool* cut) {
    detection::EdgeScan scan;
    scan.r_lo = 0.85 * r;
    scan.r_hi = 1.15 * r + 2.0;
    scan.inside_level = InsideLevel(edge_map, x, y, 0.5 * r_min);
    scan.background_level = background_level;
    scan.rays = 4 * options.edge_rays;
    scan.level_radius = r;
    double outside = 0.0;
    CircleFit at{x, y, r, 0, 0, true};
    if (OutsideLevel(edge_map, plateau, region, at, &outside)) scan.background_level = outside;
    return detection::EdgePoints(edge_map, region, x, y, scan, cut);
  };
  for (const Candidate& c : accepted) {
    DetectedGrain g = GrainAt(c, radii);
    bool cut = false;
    if (options.subpixel == SubpixelMethod::kEdgeFit) {
      detection::EdgeScan scan;
      scan.r_lo = 0.7 * r_min;
      scan.r_hi = 1.3 * r_max + s;
      scan.inside_level = InsideLevel(edge_map, c.x, c.y, 0.5 * r_min);
      scan.background_level = background_level;
      scan.rays = options.edge_rays;
      CircleFit fit =
          detection::FitCircle(detection::EdgePoints(edge_map, region, c.x, c.y, scan, &cut));
      // Second pass with the background level measured just outside this grain: unbiased under
      // illumination gradients and vignetting.
      double outside = 0.0;
      if (fit.ok && OutsideLevel(edge_map, plateau, region, fit, &outside)) {
        bool cut2 = false;
        scan.r_lo = 0.85 * fit.r;
        scan.r_hi = 1.15 * fit.r + 2.0;
        scan.background_level = outside;
        scan.level_radius = fit.r;
        const CircleFit second = detection::FitCircle(
            detection::EdgePoints(edge_map, region, fit.x, fit.y, scan, &cut2));
        if (second.ok && second.points >= fit.points / 2) {
          fit = second;
          cut = cut2;
        }
      }
      if (fit.ok && fit.points >= std::max(8, options.edge_rays / 8) &&
          std::hypot(fit.x - c.x, fit.y - c.y) < 0.5 * r_min) {
        AdoptFit(fit, radii, &g);
      }
    } else if (options.subpixel == SubpixelMethod::kCentroid) {
      for (int it = 0; it < 3; ++it) {
        const double r = radii[g.size_class];
        double sw = 0, sx = 0, sy = 0;
        for (int y = std::max(0, static_cast<int>(g.y_px - r));
             y <= std::min(fn.rows - 1, static_cast<int>(g.y_px + r) + 1); ++y) {
          for (int x = std::max(0, static_cast<int>(g.x_px - r));
               x <= std::min(fn.cols - 1, static_cast<int>(g.x_px + r) + 1); ++x) {
            if ((x - g.x_px) * (x - g.x_px) + (y - g.y_px) * (y - g.y_px) > r * r) continue;
            const double w = std::clamp(static_cast<double>(fn.at<float>(y, x)), 0.0, 1.0);
            sw += w;
            sx += w * x;
            sy += w * y;
          }
        }
        if (sw > 0) {
          g.x_px = sx / sw;
          g.y_px = sy / sw;
        }
      }
    }
    g.edge = cut || IsCut(g, region);
    result.grains.push_back(g);
  }
  FinishGrains(
      radii, region, options,
      options.subpixel == SubpixelMethod::kEdgeFit ? PointSource(fill_points) : PointSource(), 0.0,
      &result);
  std::vector<detection::Circle> circles;
  for (const DetectedGrain& g : result.grains) circles.push_back({g.x_px, g.y_px, g.radius_px});
  detection::ExplainedAndPurity(binary, inside_region, circles, &result.quality.explained,
                                &result.quality.purity);
  result.quality.dim_grains =
      DimGrainShare(fn, inside_region, radii, s, otsu_level, options, result.grains);
  std::vector<double> support;
  for (const DetectedGrain& g : result.grains) {
    if (g.edge_points > 0) support.push_back(g.edge_points / (options.edge_rays * g.visible_rim));
  }
  result.quality.rim_support = std::min(1.0, Median(support));
  return result;
}

// ---- Rim mode --------------------------------------------------------------------------------
cv::Mat GrayUnit(const cv::Mat& image) {
  cv::Mat gray = image;
  if (image.channels() == 3) cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  cv::Mat unit;
  gray.convertTo(unit, CV_32F, 1.0 / FullScale(image));
  return unit;
}

// Radii of rim-only grains when none are given: the rim score on a copy of about 0.5 MP over a
// geometric ladder of radii (6 % apart); the radius whose strongest peaks stand highest above
// the radii 18 % either side, and a second class where another radius stands out enough.
constexpr double kLadderStep = 1.06;         // ratio of successive radii tried
constexpr size_t kSpectrumSide = 3;          // ladder steps either side of a radius peak
constexpr double kSecondClassExcess = 0.25;  // a second class's excess / the first's
constexpr double kRadiusCopyPixels =
    0.15e6;  // size of the copy the radii are estimated on  // size of the copy the radii are
             // estimated on  // size of the copy the radii are estimated on  // size of the copy
             // the radii are estimated on

std::vector<double> EstimateRimRadii(const cv::Mat& gray, double max_radius) {
  // A copy of about 0.15 MP: the ladder's smallest radius, 6 px there, is a radius of 6 f px in
  // the frame. Each radius costs a few FFTs of the copy; at 0.5 MP the 10 MP PeGS2 frame took
  // 7 s for the ladder alone.
  const int f = std::max(1, static_cast<int>(std::sqrt(gray.total() / kRadiusCopyPixels)));
  cv::Mat small = gray;
  if (f > 1) cv::resize(gray, small, cv::Size(gray.cols / f, gray.rows / f), 0, 0, cv::INTER_AREA);
  std::vector<double> ladder;
  for (double r = 6.0; r <= max_radius / f; r *= kLadderStep) ladder.push_back(r);
  if (ladder.empty()) return {};
  // The strength of a radius: the mean score of as many peaks as grains of that radius would
  // fill 40 % of the frame (missing peaks count 0). Fringes draw circles too (isochromatics are
  // circles tangent to the rim at a contact), but a few per loaded grain: they cannot supply the
  // peaks a whole frame of grains of their radius would.
  // One call for the whole ladder: the gradients and the spectra of the orientation maps are
  // then computed once.
  std::vector<std::vector<Candidate>> peaks_at;
  {
    const std::vector<detection::ScoreMap> maps = detection::RimScores(small, cv::Mat(), ladder, 1);
    for (size_t i = 0; i < ladder.size(); ++i)
      peaks_at.push_back(detection::PickPeaks({maps[i]}, {ladder[i]}, 0.05, 0.15));
  }
  auto strength_of = [&](size_t i, size_t k) {
    double sum = 0;
    for (size_t j = 0; j < std::min(k, peaks_at[i].size()); ++j) sum += peaks_at[i][j].score;
    return sum / static_cast<double>(k);
  };
  auto count_for = [&](double r) {
    return std::max<size_t>(3, static_cast<size_t>(0.4 * small.total() / (kPi * r * r)));
  };
  std::vector<double> strength;
  for (size_t i = 0; i < ladder.size(); ++i)
    strength.push_back(strength_of(i, count_for(ladder[i])));
  // Grains of one radius make a narrow peak in that spectrum (a ring 6 % off misses a thin rim);
  // noise and fringes a broad rise towards small radii that can be higher. So a radius is judged
  // by how far its strength stands above the mean of its neighbours 3 steps (18 %) either side.
  auto excess = [&](const std::vector<double>& v, size_t i) {
    if (i < kSpectrumSide || i + kSpectrumSide >= v.size()) return 0.0;
    return v[i] - 0.5 * (v[i - kSpectrumSide] + v[i + kSpectrumSide]);
  };
  size_t best = 0;
  for (size_t i = 0; i < ladder.size(); ++i) {
    if (excess(strength, i) > excess(strength, best)) best = i;
  }
  if (!(strength[best] > 0.05) || !(excess(strength, best) > 0.0)) return {};
  // Between ladder steps: the vertex of a parabola through the strengths either side, in log r.
  auto refined = [&](const std::vector<double>& v, size_t i) {
    if (i == 0 || i + 1 >= v.size()) return ladder[i] * f;
    const double curv = v[i - 1] - 2 * v[i] + v[i + 1];
    const double off = curv < 0 ? std::clamp(0.5 * (v[i - 1] - v[i + 1]) / curv, -0.5, 0.5) : 0.0;
    return ladder[i] * std::pow(kLadderStep, off) * f;
  };
  std::vector<double> radii{refined(strength, best)};
  // A second class: on the strength over a minority's count of peaks (a quarter of the first
  // class's), the radius 10 % to a factor 2 away whose excess is a local maximum and the largest,
  // at least a quarter of the first class's excess there (measured: 0.32 for the larger grains
  // of a loaded frame, 0.07 for the best other radius of a one-size frame).
  const size_t minority = std::max<size_t>(3, count_for(ladder[best]) / 4);
  std::vector<double> minor;
  for (size_t i = 0; i < ladder.size(); ++i) minor.push_back(strength_of(i, minority));
  size_t second = best;
  for (size_t i = 1; i + 1 < ladder.size(); ++i) {
    const double e = excess(minor, i);
    const bool local = e >= excess(minor, i - 1) && e >= excess(minor, i + 1);
    const double ratio = ladder[i] / ladder[best];
    if (local && ((ratio >= 1.1 && ratio <= 2.0) || (ratio <= 1 / 1.1 && ratio >= 0.5)) &&
        e >= kSecondClassExcess * excess(minor, best) && minor[i] >= 0.5 * minor[best] &&
        (second == best || e > excess(minor, second)))
      second = i;
  }
  if (second != best) radii.push_back(refined(minor, second));
  std::sort(radii.begin(), radii.end());
  return radii;
}

// Each class radius from the median of the first fits of its candidates (at least 8): a given
// radius a few per cent off the grains' (120 px given for rims of 125 px) would centre the
// search window of every ray off their edge.
void RefineRimRadii(const std::vector<detection::Circle>& fitted, std::vector<double>* radii) {
  for (size_t k = 0; k < radii->size(); ++k) {
    std::vector<double> r;
    for (const detection::Circle& c : fitted) {
      if (ClassOfRadius(c.r, *radii) == static_cast<int>(k)) r.push_back(c.r);
    }
    if (r.size() >= 8) (*radii)[k] = Median(r);
  }
  std::sort(radii->begin(), radii->end());
}

// Share of the part of the frame the grains occupy that their circles cover: the convex hull of
// the circles (inside the region), not the whole frame, so that a cell narrower than the frame
// (a wedge, a round tray) or the dark surround of an image does not count as missed grains.
double RimCoverage(cv::Size size,
                   const cv::Mat& inside_region,
                   const std::vector<DetectedGrain>& grains) {
  if (grains.empty()) return 0.0;
  std::vector<cv::Point> rim;
  std::vector<detection::Circle> circles;
  for (const DetectedGrain& g : grains) {
    circles.push_back({g.x_px, g.y_px, g.radius_px});
    for (int k = 0; k < 32; ++k) {
      const double a = 2.0 * kPi * k / 32;
      rim.emplace_back(static_cast<int>(std::lround(g.x_px + g.radius_px * std::cos(a))),
                       static_cast<int>(std::lround(g.y_px + g.radius_px * std::sin(a))));
    }
  }
  std::vector<cv::Point> hull;
  cv::convexHull(rim, hull);
  cv::Mat occupied = cv::Mat::zeros(size, CV_8U);
  cv::fillConvexPoly(occupied, hull, cv::Scalar(255));
  if (!inside_region.empty()) occupied &= inside_region;
  double coverage = 0.0, unused = 0.0;
  detection::ExplainedAndPurity(occupied, inside_region, circles, &coverage, &unused);
  return coverage;
}

DetectionResult DetectRim(const cv::Mat& image,
                          const DetectOptions& options,
                          const cv::Rect2d& region,
                          const cv::Mat& inside_region) {
  DetectionResult result;
  result.mode = DetectionMode::kRim;
  result.polarity = "rim";
  result.background_source = "none";
  const cv::Mat gray = GrayUnit(image);
  std::vector<double> radii = GivenRadii(options);
  if (radii.empty()) {
    radii = EstimateRimRadii(gray, MaxRadius(options, image));
    result.radii_estimated = true;
    if (radii.empty()) {
      result.warnings.push_back("no grains found: no circular rims in the image");
      return result;
    }
  }
  const double r_min = radii.front();
  int s = options.coarse_scale;
  if (s == 0) {
    s = 1;
    while (s < 8 && r_min / (2 * s) >= 8.0) s *= 2;
  }
  result.coarse_scale = s;
  // Rim scores are edge fills of a thin ring (a perfect rim ~0.2-0.5 at the coarse level):
  // candidates from a quarter of the options' min_score, the fits sort out the rest.
  auto candidates = [&] {
    return detection::PickPeaks(detection::RimScores(gray, inside_region, radii, s), radii,
                                0.25 * options.min_score, options.max_overlap);
  };
  std::vector<Candidate> accepted = candidates();
  cv::Mat smooth;
  cv::GaussianBlur(gray, smooth, cv::Size(0, 0), 1.0, 1.0, cv::BORDER_REFLECT);
  const double noise = detection::PixelNoiseSigma(gray);
  auto fit_candidate = [&](const Candidate& c, const detection::RimModel& model, int rays,
                           DetectedGrain* out) {
    auto points = [&](double x, double y, double r, bool* cut) {
      return detection::RimPoints(smooth, region, x, y, r, rays, noise, model, cut);
    };
    DetectedGrain g = GrainAt(c, radii);
    bool cut = false;
    CircleFit fit = detection::FitCircle(points(c.x, c.y, g.radius_px, &cut));
    if (fit.ok && std::hypot(fit.x - c.x, fit.y - c.y) < 0.5 * r_min) {
      bool cut2 = false;
      const CircleFit again = detection::FitCircle(points(fit.x, fit.y, fit.r, &cut2));
      if (again.ok && again.points >= fit.points / 2) {
        fit = again;
        cut = cut2;
      }
    }
    const double visible = detection::VisibleRimFraction(c.x, c.y, g.radius_px, region);
    // A rim found on too few of its visible rays is not a grain's rim.
    if (!fit.ok || std::hypot(fit.x - c.x, fit.y - c.y) >= 0.5 * r_min ||
        fit.points < kMinRimShare * rays * visible || fit.r < 0.7 * radii.front() ||
        fit.r > 1.3 * radii.back()) {
      return false;
    }
    AdoptFit(fit, radii, &g);
    g.edge = cut || IsCut(g, region);
    *out = g;
    return true;
  };
  // The frame's rim model from the strongest candidates fitted without one (each on its own
  // median profile): which way the rims step, their level and the gaps', a typical edge.
  std::vector<detection::Circle> first;
  for (const Candidate& c : accepted) {
    if (first.size() >= 64) break;
    DetectedGrain g;
    if (region.contains(cv::Point2d(c.x, c.y)) && fit_candidate(c, {}, 32, &g) && !g.edge)
      first.push_back({g.x_px, g.y_px, g.radius_px});
  }
  // Candidates again when the fits moved a class radius by more than 1.5 %: a ring of the
  // wrong radius peaks off the centre of crowded grains (neighbours' rims pull it).
  const std::vector<double> before = radii;
  RefineRimRadii(first, &radii);
  for (size_t k = 0; k < radii.size(); ++k) {
    if (std::abs(std::log(radii[k] / before[k])) > 0.015) {
      accepted = candidates();
      break;
    }
  }
  std::vector<detection::Circle> everywhere;
  for (const Candidate& c : accepted) everywhere.push_back({c.x, c.y, radii[c.size_class]});
  const detection::RimModel model =
      detection::MeasureRimModel(smooth, region, first, everywhere, 32);
  for (const Candidate& c : accepted) {
    DetectedGrain g;
    if (fit_candidate(c, model, options.edge_rays, &g)) result.grains.push_back(g);
  }
  auto rim_points_cut = [&](double x, double y, double r, bool* cut) {
    return detection::RimPoints(smooth, region, x, y, r, 4 * options.edge_rays, noise, model, cut);
  };
  // Rim mode: a cut candidate's rim must show on kMinCutShare of its rays in view (its rays are
  // read with the frame's rim model, which neighbours' rims do not pass); fill mode's rays meet
  // neighbours by design, so there the fit's own checks decide.
  FinishGrains(radii, region, options, rim_points_cut, kMinCutShare, &result);
  result.quality.coverage = RimCoverage(image.size(), inside_region, result.grains);
  std::vector<double> support;
  for (const DetectedGrain& g : result.grains) {
    support.push_back(g.edge_points / (options.edge_rays * std::max(0.05, g.visible_rim)));
  }
  result.quality.rim_support = std::min(1.0, Median(support));
  return result;
}

void FlagQuality(DetectionResult* r) {
  DetectionQuality& q = r->quality;
  const double circular_rms = r->mode == DetectionMode::kRim ? kNonCircularRimRms : kNonCircularRms;
  {
    int fitted = 0, off = 0;
    for (const DetectedGrain& g : r->grains) {
      if (g.edge_points <= 0) continue;
      ++fitted;
      off += g.fit_rms_px > circular_rms * g.radius_px;
    }
    q.noncircular = fitted > 0 ? static_cast<double>(off) / fitted : 0.0;
  }
  q.flags.clear();
  std::vector<std::string> why;
  if (r->grains.empty()) {
    q.flags.push_back("no_grains");
  } else {
    if (r->mode == DetectionMode::kFill) {
      if (q.explained < kPoorExplained)
        why.push_back("the disks explain " + FormatValue(std::round(q.explained * 100) / 100) +
                      " of the foreground (bound " + FormatValue(kPoorExplained) + ")");
      if (q.purity < kPoorPurity)
        why.push_back(FormatValue(std::round(q.purity * 100) / 100) +
                      " of the disks' pixels are foreground (bound " + FormatValue(kPoorPurity) +
                      ")");
      if (q.dim_grains > kPoorDimGrains)
        why.push_back(FormatValue(std::round(q.dim_grains * 100) / 100) +
                      " of the grain-sized regions are dimmer than the threshold and not found "
                      "(bound " +
                      FormatValue(kPoorDimGrains) + ")");
    }
    // In fill mode rays that meet a neighbour are skipped by design (a dense packing leaves
    // fewer than half of them), so rim support speaks only for the rim mode.
    if (r->mode == DetectionMode::kRim && q.coverage < kPoorRimCoverage)
      why.push_back("the rims found cover " + FormatValue(std::round(q.coverage * 100) / 100) +
                    " of the frame (bound " + FormatValue(kPoorRimCoverage) + ")");
    if (r->mode == DetectionMode::kRim && q.rim_support < kPoorRimSupport)
      why.push_back("the median grain's edge was found on " +
                    FormatValue(std::round(q.rim_support * 100) / 100) + " of its rays (bound " +
                    FormatValue(kPoorRimSupport) + ")");
    if (q.noncircular > kPoorNonCircular)
      why.push_back(FormatValue(std::round(q.noncircular * 100) / 100) +
                    " of the grains' edge fits are not circles (rms above " +
                    FormatValue(circular_rms) + " r; bound " + FormatValue(kPoorNonCircular) + ")");
    for (size_t k = 0; k < q.radius_spread.size(); ++k) {
      if (q.radius_spread[k] > kPoorRadiusSpread)
        why.push_back("the fitted radii of class " + std::to_string(k) + " spread by " +
                      FormatValue(std::round(q.radius_spread[k] * 1000) / 1000) + " (bound " +
                      FormatValue(kPoorRadiusSpread) + ")");
    }
  }
  if (!why.empty() || r->grains.empty()) q.flags.push_back("poor_detection");
  if (!why.empty()) {
    std::string w = "poor_detection: ";
    for (size_t i = 0; i < why.size(); ++i) w += (i ? "; " : "") + why[i];
    r->warnings.push_back(w);
  }
}

}  // namespace

bool DetectionQuality::Poor() const {
  return std::find(flags.begin(), flags.end(), "poor_detection") != flags.end();
}

nlohmann::json DetectionQualityToJson(const DetectionQuality& q) {
  return {{"explained", q.explained},
          {"purity", q.purity},
          {"rim_support", q.rim_support},
          {"coverage", q.coverage},
          {"radius_spread", q.radius_spread},
          {"noncircular", q.noncircular},
          {"dim_grains", q.dim_grains},
          {"flags", q.flags},
          {"bounds",
           {{"explained", kPoorExplained},
            {"purity", kPoorPurity},
            {"rim_support", kPoorRimSupport},
            {"coverage", kPoorRimCoverage},
            {"radius_spread", kPoorRadiusSpread},
            {"noncircular", kPoorNonCircular},
            {"dim_grains", kPoorDimGrains}}}};
}

std::string ToString(ForegroundMode mode) {
  switch (mode) {
    case ForegroundMode::kAuto:
      return "auto";
    case ForegroundMode::kDistance:
      return "distance";
    case ForegroundMode::kBright:
      return "bright";
    case ForegroundMode::kDark:
      return "dark";
  }
  return "auto";
}
ForegroundMode ForegroundModeFromString(const std::string& name) {
  return EnumFromName(name,
                      {ForegroundMode::kAuto, ForegroundMode::kDistance, ForegroundMode::kBright,
                       ForegroundMode::kDark},
                      "foreground mode");
}
std::string ToString(DetectionMode mode) {
  switch (mode) {
    case DetectionMode::kAuto:
      return "auto";
    case DetectionMode::kFill:
      return "fill";
    case DetectionMode::kRim:
      return "rim";
  }
  return "auto";
}
DetectionMode DetectionModeFromString(const std::string& name) {
  return EnumFromName(name, {DetectionMode::kAuto, DetectionMode::kFill, DetectionMode::kRim},
                      "detection mode");
}
std::string ToString(ThresholdMethod method) {
  return method == ThresholdMethod::kOtsu ? "otsu" : "adaptive";
}
ThresholdMethod ThresholdMethodFromString(const std::string& name) {
  return EnumFromName(name, {ThresholdMethod::kOtsu, ThresholdMethod::kAdaptive},
                      "threshold method");
}
std::string ToString(SubpixelMethod method) {
  switch (method) {
    case SubpixelMethod::kNone:
      return "none";
    case SubpixelMethod::kParabolic:
      return "parabolic";
    case SubpixelMethod::kCentroid:
      return "centroid";
    case SubpixelMethod::kEdgeFit:
      return "edge_fit";
  }
  return "edge_fit";
}
SubpixelMethod SubpixelMethodFromString(const std::string& name) {
  return EnumFromName(name,
                      {SubpixelMethod::kNone, SubpixelMethod::kParabolic, SubpixelMethod::kCentroid,
                       SubpixelMethod::kEdgeFit},
                      "sub-pixel method");
}

void DetectOptions::Check() const {
  for (size_t i = 0; i < radii_px.size(); ++i) {
    if (!(radii_px[i] >= 2.0 && radii_px[i] <= 1e4))
      Fail("radii_px", List(radii_px), "each in [2, 10000]");
    if (i > 0 && !(radii_px[i] > radii_px[i - 1])) Fail("radii_px", List(radii_px), "ascending");
  }
  if (!diameters_mm.empty()) {
    if (!(px_per_mm > 0.0))
      Fail("px_per_mm", FormatValue(px_per_mm), "> 0 when diameters_mm is given");
    for (size_t i = 0; i < diameters_mm.size(); ++i) {
      if (!(diameters_mm[i] > 0.0)) Fail("diameters_mm", List(diameters_mm), "each > 0");
      if (i > 0 && !(diameters_mm[i] > diameters_mm[i - 1])) {
        Fail("diameters_mm", List(diameters_mm), "ascending");
      }
    }
    if (!radii_px.empty())
      Fail("diameters_mm", List(diameters_mm), "absent when radii_px is given");
  }
  if (!background.empty() && background.size() != 1 && background.size() != 3) {
    Fail("background", List(background), "1 (gray) or 3 (RGB) values");
  }
  for (double b : background) {
    if (!(b >= 0.0 && b <= 1.0)) Fail("background", List(background), "each in [0, 1]");
  }
  if (coarse_scale < 0 || coarse_scale > 16)
    Fail("coarse_scale", FormatValue(coarse_scale), "in [0, 16]");
  if (!(ring_width > 0.0 && ring_width <= 1.0))
    Fail("ring_width", FormatValue(ring_width), "in (0, 1]");
  if (!(min_score > 0.0 && min_score <= 1.0))
    Fail("min_score", FormatValue(min_score), "in (0, 1]");
  if (!(max_overlap >= 0.0 && max_overlap < 1.0))
    Fail("max_overlap", FormatValue(max_overlap), "in [0, 1)");
  if (edge_rays < 16 || edge_rays > 1024)
    Fail("edge_rays", FormatValue(edge_rays), "in [16, 1024]");
  if (!(max_radius_px >= 0.0)) Fail("max_radius_px", FormatValue(max_radius_px), ">= 0");
  if (!walls.empty() && (walls.size() != 4 || !(walls[1] > walls[0]) || !(walls[3] > walls[2]))) {
    Fail("walls", List(walls),
         "[x_left, x_right, y_top, y_bottom] with x_left < x_right and "
         "y_top < y_bottom, or empty");
  }
}

nlohmann::json DetectOptionsToJson(const DetectOptions& o) {
  return {{"radii_px", o.radii_px},
          {"diameters_mm", o.diameters_mm},
          {"px_per_mm", o.px_per_mm},
          {"mode", ToString(o.mode)},
          {"foreground", ToString(o.foreground)},
          {"background", o.background},
          {"threshold", ToString(o.threshold)},
          {"coarse_scale", o.coarse_scale},
          {"ring_width", o.ring_width},
          {"min_score", o.min_score},
          {"max_overlap", o.max_overlap},
          {"subpixel", ToString(o.subpixel)},
          {"edge_rays", o.edge_rays},
          {"drop_edge", o.drop_edge},
          {"max_radius_px", o.max_radius_px}};
}

DetectOptions DetectOptionsFromJson(const nlohmann::json& json, const std::string& source) {
  JsonObjectReader r(json, "", source);
  DetectOptions o;
  o.radii_px = r.Numbers("radii_px", o.radii_px, Bounds::Any(), 0, 16);
  o.diameters_mm = r.Numbers("diameters_mm", o.diameters_mm, Bounds::Any(), 0, 16);
  o.px_per_mm = r.Number("px_per_mm", o.px_per_mm, Bounds::Any());
  o.mode = DetectionModeFromString(r.Choice("mode", ToString(o.mode), {"auto", "fill", "rim"}));
  o.foreground = ForegroundModeFromString(
      r.Choice("foreground", ToString(o.foreground), {"auto", "distance", "bright", "dark"}));
  o.background = r.Numbers("background", o.background, Bounds::Any(), 0, 3);
  o.threshold =
      ThresholdMethodFromString(r.Choice("threshold", ToString(o.threshold), {"otsu", "adaptive"}));
  o.coarse_scale = r.Integer("coarse_scale", o.coarse_scale, -1000, 1000);
  o.ring_width = r.Number("ring_width", o.ring_width, Bounds::Any());
  o.min_score = r.Number("min_score", o.min_score, Bounds::Any());
  o.max_overlap = r.Number("max_overlap", o.max_overlap, Bounds::Any());
  o.subpixel = SubpixelMethodFromString(
      r.Choice("subpixel", ToString(o.subpixel), {"none", "parabolic", "centroid", "edge_fit"}));
  o.edge_rays = r.Integer("edge_rays", o.edge_rays, -100000, 100000);
  o.drop_edge = r.Bool("drop_edge", o.drop_edge);
  o.max_radius_px = r.Number("max_radius_px", o.max_radius_px, Bounds::Any());
  o.walls = r.Numbers("walls", o.walls, Bounds::Any(), 0, 4);
  r.Finish();
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(source + ": " + e.what());
  }
  return o;
}

std::vector<double> GivenRadii(const DetectOptions& options) {
  if (!options.radii_px.empty()) return options.radii_px;
  std::vector<double> radii;
  for (double d : options.diameters_mm) radii.push_back(0.5 * d * options.px_per_mm);
  return radii;
}

DetectionResult FindGrains(const cv::Mat& white, const DetectOptions& options) {
  options.Check();
  if (white.empty()) throw std::invalid_argument("FindGrains: the white image is empty");
  if (white.channels() != 1 && white.channels() != 3) {
    throw std::invalid_argument("FindGrains: the white image has " +
                                std::to_string(white.channels()) + " channels (expected 1 or 3)");
  }
  if (white.depth() != CV_8U && white.depth() != CV_16U && white.depth() != CV_32F) {
    throw std::invalid_argument(
        "FindGrains: unsupported image depth (expected 8-bit, 16-bit or float)");
  }
  cv::Rect2d region;
  cv::Mat inside_region;
  RegionOf(white, options, &region, &inside_region);
  DetectionResult result;
  if (options.mode == DetectionMode::kRim) {
    result = DetectRim(white, options, region, inside_region);
  } else {
    result = DetectFill(white, options, region, inside_region);
    FlagQuality(&result);
    // A background or polarity the user gave is their model of the frame: it is kept, and the
    // self-check speaks for it.
    const bool model_given =
        !options.background.empty() || options.foreground != ForegroundMode::kAuto;
    if (options.mode == DetectionMode::kAuto && !model_given && result.quality.Poor()) {
      // The fill failed its self-check: grains seen only by their edges? The rim result
      // replaces it when it passes its own.
      DetectionResult rim = DetectRim(white, options, region, inside_region);
      FlagQuality(&rim);
      if (!rim.quality.Poor()) {
        rim.warnings.insert(rim.warnings.begin(),
                            "rim mode: interior contrast does not separate the grains (" +
                                (result.warnings.empty() ? std::string("fill found none")
                                                         : result.warnings.back()) +
                                ")");
        return rim;
      }
    }
    return result;
  }
  FlagQuality(&result);
  return result;
}

}  // namespace fringe
