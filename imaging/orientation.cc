#include "imaging/orientation.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <stdexcept>

#include "imaging/image_io.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegree = kPi / 180.0;
// Histogram of a grain's masked pixels over [0, 1] (values outside are clamped into the end
// bins), for Otsu's threshold, the median and the median absolute deviation: 1024 bins resolve
// noise of σ 0.02 to 20 bins per σ and the smallest accepted contrast (min_contrast ≥ 0.03 is
// sensible) to 30 bins, and the 8-bit levels each fall in their own bin.
constexpr int kHistogramBins = 1024;
// Consecutive pixels often fall in the same bin; counting them into 4 histograms in turn breaks
// the chain of read-modify-writes to one counter, which otherwise costs ~6 cycles a pixel.
constexpr int kSubHistograms = 4;  // the counting loop is unrolled by this
// MAD × 1.4826 is the standard deviation of a normal distribution.
constexpr double kMadToSigma = 1.4826;
// Noise floor (fraction of full scale) so that a noise-free image has a finite contrast/noise.
constexpr double kMinNoise = 1e-9;
// The Hough transform reports lines with more than this many votes (and 10% of R − pad): a bar
// seen over fewer pixels than that is not measured.
constexpr int kMinHoughVotes = 3;
// Strongest Hough lines (by accumulator votes) whose support is recounted, per transform.
constexpr int kMaxHoughLines = 16;

[[noreturn]] void Fail(const std::string& field,
                       const std::string& value,
                       const std::string& bound) {
  ThrowOptionError("OrientationOptions", field, value, bound);
}

void CheckRange(
    const std::string& field, double value, double lo, double hi, bool lo_open, bool hi_open) {
  const bool ok = std::isfinite(value) && (lo_open ? value > lo : value >= lo) &&
                  (hi_open ? value < hi : value <= hi);
  if (!ok) {
    Fail(field, FormatValue(value),
         std::string("in ") + (lo_open ? "(" : "[") + FormatValue(lo) + ", " + FormatValue(hi) +
             (hi_open ? ")" : "]"));
  }
}

void CheckInt(const std::string& field, long long value, long long lo, long long hi) {
  if (value < lo || value > hi) {
    Fail(field, std::to_string(value), "in " + std::to_string(lo) + ".." + std::to_string(hi));
  }
}

// θ modulo π in [0, π).
double NormalizeAngle(double theta) {
  double t = std::fmod(theta, kPi);
  if (t < 0.0) t += kPi;
  if (t >= kPi) t -= kPi;  // t + π rounded up to π
  return t;
}

// Distance between two bar directions, [0, π/2].
double AngleDistance(double a, double b) {
  const double d = NormalizeAngle(a - b);
  return std::min(d, kPi - d);
}

// Per-grain buffers, reused across grains.
struct Workspace {
  cv::Mat crop;                     // CV_32F, the grain's box in [0, 1]
  cv::Mat binary;                   // CV_8U, 255 on bright masked pixels
  cv::Mat masked, weight;           // kAdaptive: crop × mask (CV_32F) and mask (CV_8U)
  cv::Mat masked_sum, weight_sum;   // kAdaptive: their integral images
  std::vector<int> span_lo;         // per crop row: first masked column (> span_hi: none)
  std::vector<int> span_hi;         // per crop row: last masked column
  std::vector<int> histogram;       // pixel counts per bin
  std::vector<int> sub_histograms;  // kSubHistograms interleaved partial histograms
  std::vector<int> row_bins;        // the bins of one row's masked pixels
  std::vector<double> cumulative;   // cumulative[i] = sum of histogram[0..i)
  std::vector<int> column_start;    // RunMidpoints: first row of each column's open run, or -1
  std::vector<int> open_columns;    // RunMidpoints: the columns with an open run
  std::vector<cv::Point2f> points;  // run midpoints, relative to the grain centre
  std::vector<cv::Vec3d> lines;     // Hough lines (votes, rho, theta)
};

// The midpoints of the runs of bright pixels of every row and every column of the binary crop
// (which is zero outside the mask spans), relative to (cx, cy): points on the centre line of any
// straight bright stripe, one per row or column it crosses. Row-major, one pass: the columns
// with an open run are listed, and dark stretches are skipped 8 pixels at a time.
void RunMidpoints(Workspace& ws, double cx, double cy) {
  ws.points.clear();
  ws.open_columns.clear();
  const int rows = ws.binary.rows;
  ws.column_start.assign(ws.binary.cols, -1);
  const auto close_column = [&](int x, int end_row) {
    ws.points.emplace_back(static_cast<float>(x - cx),
                           static_cast<float>(0.5 * (ws.column_start[x] + end_row) - cy));
    ws.column_start[x] = -1;
  };
  for (int y = 0; y < rows; ++y) {
    const uchar* row = ws.binary.ptr<uchar>(y);
    for (size_t i = 0; i < ws.open_columns.size();) {
      const int x = ws.open_columns[i];
      if (row[x] != 0) {
        ++i;
        continue;
      }
      close_column(x, y - 1);
      ws.open_columns[i] = ws.open_columns.back();
      ws.open_columns.pop_back();
    }
    const int hi = ws.span_hi[y];
    int x = ws.span_lo[y];
    while (x <= hi) {
      if (x + 8 <= hi + 1) {
        std::uint64_t word;
        std::memcpy(&word, row + x, sizeof(word));
        if (word == 0) {
          x += 8;
          continue;
        }
      }
      if (row[x] == 0) {
        ++x;
        continue;
      }
      const int start = x;
      for (; x <= hi && row[x] != 0; ++x) {
        if (ws.column_start[x] < 0) {
          ws.column_start[x] = y;
          ws.open_columns.push_back(x);
        }
      }
      ws.points.emplace_back(static_cast<float>(0.5 * (start + x - 1) - cx),
                             static_cast<float>(y - cy));
    }
  }
  for (int x : ws.open_columns) close_column(x, rows - 1);
}

// The support of a Hough line (votes, rho, theta) as a length in px: the run midpoints within
// max(1.5 px, rho step) of it, divided by the |cos θ| + |sin θ| midpoints that a stripe leaves
// per px of its length (columns plus rows crossed). The accumulator's own votes split between
// neighbouring rho bins when the stripe's axis falls between them (the midpoints scatter by
// ±0.5 px), anywhere from half to all of them; the recount does not depend on that alignment,
// and the extra 0.5 px absorbs a line off by half an angle step.
double LineSupport(const std::vector<cv::Point2f>& points, const cv::Vec3d& line, double rho_res) {
  const double c = std::cos(line[2]), s = std::sin(line[2]);
  const double rho = line[1], tolerance = std::max(1.5, rho_res);
  int count = 0;
  for (const cv::Point2f& p : points) count += std::abs(p.x * c + p.y * s - rho) <= tolerance;
  return count / (std::abs(c) + std::abs(s));
}

// Statistics of the masked pixels of one grain.
struct MaskStats {
  int dark_bins = 0;  // Otsu: pixels in bins [0, dark_bins) are dark, the others bright
  double dark_mean = 0.0;
  double bright_mean = 0.0;
  long long bright_pixels = 0;
  double noise = 0.0;  // robust σ: MAD × 1.4826
};

// Histogram-based CDF: the number of values below v, values spread evenly within their bin.
double CountBelow(const Workspace& ws, double v) {
  const double t = v * kHistogramBins;
  if (!(t > 0.0)) return 0.0;
  if (t >= kHistogramBins) return ws.cumulative[kHistogramBins];
  const int b = static_cast<int>(t);
  return ws.cumulative[b] + ws.histogram[b] * (t - b);
}

// Otsu's split, the class means (from the bin centres: within half a bin, 5e-4 of full scale),
// median and MAD of the masked pixels, from their histogram. Returns false if every pixel falls
// in one bin.
bool ComputeMaskStats(Workspace& ws, MaskStats* stats) {
  ws.cumulative.assign(kHistogramBins + 1, 0.0);
  double total_sum = 0.0;
  for (int i = 0; i < kHistogramBins; ++i) {
    ws.cumulative[i + 1] = ws.cumulative[i] + ws.histogram[i];
    total_sum += (i + 0.5) * ws.histogram[i];
  }
  const double total = ws.cumulative[kHistogramBins];
  double best = -1.0, w0 = 0.0, sum0 = 0.0, best_w0 = 0.0, best_sum0 = 0.0;
  int split = -1;
  for (int k = 0; k + 1 < kHistogramBins; ++k) {
    w0 += ws.histogram[k];
    sum0 += (k + 0.5) * ws.histogram[k];
    const double w1 = total - w0;
    if (w0 == 0.0) continue;
    if (w1 == 0.0) break;
    const double d = sum0 / w0 - (total_sum - sum0) / w1;
    const double between = w0 * w1 * d * d;
    if (between > best) {
      best = between;
      split = k;
      best_w0 = w0;
      best_sum0 = sum0;
    }
  }
  if (split < 0) return false;
  stats->dark_bins = split + 1;
  stats->dark_mean = best_sum0 / best_w0 / kHistogramBins;
  stats->bright_mean = (total_sum - best_sum0) / (total - best_w0) / kHistogramBins;
  stats->bright_pixels = static_cast<long long>(total - best_w0);

  // Median, then the MAD by bisection on the CDF: the half-width d around the median that holds
  // half of the pixels.
  double lo = 0.0, hi = 1.0;
  for (int i = 0; i < 50; ++i) {
    const double mid = 0.5 * (lo + hi);
    (CountBelow(ws, mid) < 0.5 * total ? lo : hi) = mid;
  }
  const double median = 0.5 * (lo + hi);
  double dlo = 0.0, dhi = 1.0;
  for (int i = 0; i < 50; ++i) {
    const double d = 0.5 * (dlo + dhi);
    const double inside = CountBelow(ws, median + d) - CountBelow(ws, median - d);
    (inside < 0.5 * total ? dlo : dhi) = d;
  }
  stats->noise = std::max(kMadToSigma * 0.5 * (dlo + dhi), kMinNoise);
  return true;
}

// A line in crop coordinates: through `point` along direction angle `angle`.
struct Line {
  double px = 0.0, py = 0.0;
  double angle = 0.0;
};

// Calls f(row, first column, last column) for each row's run of masked pixels within
// `half_width` of `line`.
template <typename F>
void ForEachBandRun(const Workspace& ws, const Line& line, double half_width, F&& f) {
  const double nx = -std::sin(line.angle), ny = std::cos(line.angle);  // unit normal
  const int rows = static_cast<int>(ws.span_lo.size());
  for (int y = 0; y < rows; ++y) {
    int lo = ws.span_lo[y], hi = ws.span_hi[y];
    if (lo > hi) continue;
    const double off = (y - line.py) * ny;  // distance = (x - px) nx + off
    if (std::abs(nx) < 1e-12) {
      if (std::abs(off) > half_width) continue;
    } else {
      double xa = line.px + (-half_width - off) / nx;
      double xb = line.px + (half_width - off) / nx;
      if (xa > xb) std::swap(xa, xb);
      lo = std::max(lo, static_cast<int>(std::ceil(xa)));
      hi = std::min(hi, static_cast<int>(std::floor(xb)));
      if (lo > hi) continue;
    }
    f(y, lo, hi);
  }
}

// One refinement pass: the principal axis of the pixels within `half_width` of `line`, weighted
// by their intensity above the dark mean. Returns false (line untouched) if nothing is bright.
bool RefineOnce(
    const Workspace& ws, double dark_mean, double half_width, Line* line, double* bar_width) {
  double s = 0.0, sx = 0.0, sy = 0.0, sxx = 0.0, syy = 0.0, sxy = 0.0;
  const double ox = line->px, oy = line->py;  // origin for the sums: no cancellation
  ForEachBandRun(ws, *line, half_width, [&](int y, int lo, int hi) {
    const float* row = ws.crop.ptr<float>(y);
    const double dy = y - oy;
    double rs = 0.0, rsx = 0.0, rsxx = 0.0;
    for (int x = lo; x <= hi; ++x) {
      const double w = row[x] - dark_mean;
      if (!(w > 0.0)) continue;
      const double dx = x - ox;
      rs += w;
      rsx += w * dx;
      rsxx += w * dx * dx;
    }
    s += rs;
    sx += rsx;
    sy += rs * dy;
    sxx += rsxx;
    syy += rs * dy * dy;
    sxy += rsx * dy;
  });
  if (!(s > 0.0)) return false;
  const double mx = sx / s, my = sy / s;
  const double cxx = sxx / s - mx * mx, cyy = syy / s - my * my, cxy = sxy / s - mx * my;
  line->px = ox + mx;
  line->py = oy + my;
  line->angle = 0.5 * std::atan2(2.0 * cxy, cxx - cyy);
  const double half_diff = 0.5 * (cxx - cyy);
  const double minor = 0.5 * (cxx + cyy) - std::sqrt(half_diff * half_diff + cxy * cxy);
  *bar_width = std::sqrt(12.0 * std::max(minor, 0.0));  // a uniform strip of width w: w^2 / 12
  return true;
}

// The lengths of the chord that a line (through (px, py) at direction `angle`) cuts from the
// disk of radius `radius` about (cx, cy): whole, and inside the pixel-centre rectangle
// [0, width − 1] × [0, height − 1] of the image. Image coordinates.
struct Chord {
  double full = 0.0;
  double visible = 0.0;
};

Chord ChordOf(double px,
              double py,
              double angle,
              double cx,
              double cy,
              double radius,
              int width,
              int height) {
  const double ux = std::cos(angle), uy = std::sin(angle);
  const double qx = px - cx, qy = py - cy;
  const double b = ux * qx + uy * qy;
  const double disc = b * b - (qx * qx + qy * qy - radius * radius);
  Chord chord;
  if (disc <= 0.0) return chord;  // the line misses the disk
  double s0 = -b - std::sqrt(disc), s1 = -b + std::sqrt(disc);
  chord.full = s1 - s0;
  // Liang–Barsky clipping of [s0, s1] to the rectangle.
  const auto clip = [&](double p, double u, double hi) {
    if (std::abs(u) < 1e-15) {
      if (p < 0.0 || p > hi) s1 = s0 - 1.0;  // parallel and outside: empty
      return;
    }
    double a = (0.0 - p) / u, c = (hi - p) / u;
    if (a > c) std::swap(a, c);
    s0 = std::max(s0, a);
    s1 = std::min(s1, c);
  };
  clip(px, ux, width - 1.0);
  clip(py, uy, height - 1.0);
  chord.visible = std::max(0.0, s1 - s0);
  return chord;
}

// A grain's mask in the UV image: the disk of radius R - rim_pad about the grain's centre, and
// the box of it that the image holds (the crop).
struct GrainMask {
  double cx = 0.0, cy = 0.0;  // centre, image coordinates
  double radius = 0.0;
  int width = 0, height = 0;         // of the image
  int x0 = 0, y0 = 0, w = 0, h = 0;  // the crop's box in the image
  double ccx = 0.0, ccy = 0.0;       // centre in crop coordinates
};

// The grain's mask, or none when the grain is not finite, too small, or wholly outside the
// image. Sets result->bar_clipped when the mask is cut by the image edge.
std::optional<GrainMask> MaskOf(const cv::Mat& uv,
                                const GrainCircle& grain,
                                const OrientationOptions& o,
                                GrainOrientation* result) {
  GrainMask mask;
  const double cx = mask.cx = grain.x_px, cy = mask.cy = grain.y_px;
  const double radius = mask.radius = grain.radius_px - o.rim_pad_px;  // of the mask
  if (!std::isfinite(cx) || !std::isfinite(cy) || !std::isfinite(grain.radius_px) ||
      !(radius >= 1.0)) {
    return std::nullopt;
  }
  const int width = mask.width = uv.cols, height = mask.height = uv.rows;
  const bool mask_cut = cx - radius < 0.0 || cx + radius > width - 1.0 || cy - radius < 0.0 ||
                        cy + radius > height - 1.0;
  result->bar_clipped = mask_cut;  // until a bar is found

  // The mask's box, clipped to the image (computed in double: centres may be far outside).
  const double bx0 = std::max(0.0, std::ceil(cx - radius));
  const double bx1 = std::min(width - 1.0, std::floor(cx + radius));
  const double by0 = std::max(0.0, std::ceil(cy - radius));
  const double by1 = std::min(height - 1.0, std::floor(cy + radius));
  if (bx0 > bx1 || by0 > by1) return std::nullopt;
  mask.x0 = static_cast<int>(bx0);
  mask.y0 = static_cast<int>(by0);
  mask.w = static_cast<int>(bx1) - mask.x0 + 1;
  mask.h = static_cast<int>(by1) - mask.y0 + 1;
  mask.ccx = cx - mask.x0;
  mask.ccy = cy - mask.y0;
  return mask;
}

// 1. Mask spans and the partial histograms of the masked pixels of the crop; returns the number
// of masked pixels.
long long MaskSpansAndHistogram(const GrainMask& mask, Workspace& ws) {
  const int w = mask.w, h = mask.h;
  const double radius = mask.radius, ccx = mask.ccx, ccy = mask.ccy;
  ws.span_lo.assign(h, 0);
  ws.span_hi.assign(h, -1);
  ws.sub_histograms.assign(kSubHistograms * kHistogramBins, 0);
  ws.row_bins.resize(w);
  long long mask_pixels = 0;
  for (int y = 0; y < h; ++y) {
    const double dy = y - ccy, d2 = radius * radius - dy * dy;
    if (d2 < 0.0) continue;
    const double half = std::sqrt(d2);
    const int lo = std::max(0, static_cast<int>(std::ceil(ccx - half)));
    const int hi = std::min(w - 1, static_cast<int>(std::floor(ccx + half)));
    if (lo > hi) continue;
    ws.span_lo[y] = lo;
    ws.span_hi[y] = hi;
    mask_pixels += hi - lo + 1;
    // Bin floor(1024 v), clamped to the histogram, in a loop that vectorises; then the counts.
    const float* row = ws.crop.ptr<float>(y) + lo;
    const int n = hi - lo + 1;
    int* bins = ws.row_bins.data();
    for (int i = 0; i < n; ++i) {
      float t = row[i] * kHistogramBins;
      t = t > 0.0f ? t : 0.0f;  // and NaN
      t = t < kHistogramBins - 1.0f ? t : kHistogramBins - 1.0f;
      bins[i] = static_cast<int>(t);
    }
    int* h0 = ws.sub_histograms.data();
    int* h1 = h0 + kHistogramBins;
    int* h2 = h1 + kHistogramBins;
    int* h3 = h2 + kHistogramBins;
    int i = 0;
    for (; i + 4 <= n; i += 4) {
      ++h0[bins[i]];
      ++h1[bins[i + 1]];
      ++h2[bins[i + 2]];
      ++h3[bins[i + 3]];
    }
    for (; i < n; ++i) ++h0[bins[i]];
  }
  return mask_pixels;
}

// The partial histograms summed.
void MergeHistograms(Workspace& ws) {
  ws.histogram.assign(kHistogramBins, 0);
  for (int k = 0; k < kSubHistograms; ++k) {
    for (int i = 0; i < kHistogramBins; ++i) {
      ws.histogram[i] += ws.sub_histograms[k * kHistogramBins + i];
    }
  }
}

// 2. Otsu's binary crop: 255 on the masked pixels of a bin >= dark_bins.
void OtsuBinary(const MaskStats& stats, int w, int h, Workspace& ws) {
  ws.binary.create(h, w, CV_8U);
  ws.binary.setTo(0);
  const float split = static_cast<float>(stats.dark_bins);  // bright: bin >= dark_bins
  for (int y = 0; y < h; ++y) {
    const float* row = ws.crop.ptr<float>(y);
    uchar* out = ws.binary.ptr<uchar>(y);
    const int lo = ws.span_lo[y], n = ws.span_hi[y] - lo + 1;
    // 0 or 255 without a branch (-true is all ones), so that the loop vectorises.
    for (int i = 0; i < n; ++i) {
      out[lo + i] = static_cast<uchar>(-static_cast<int>(row[lo + i] * kHistogramBins >= split));
    }
  }
}

// 3. kAdaptive's binary crop, in place of Otsu's: a masked pixel is bright when it exceeds the
// mean of the masked pixels of its block by adaptive_offset x the contrast. Returns the number
// of bright pixels.
int AdaptiveBinary(const OrientationOptions& o, double contrast, int w, int h, Workspace& ws) {
  ws.binary.setTo(0);
  int binary_pixels = 0;
  // Local mean over the masked pixels only, from integral images of crop × mask and mask.
  ws.masked.create(h, w, CV_32F);
  ws.masked.setTo(0);
  ws.weight.create(h, w, CV_8U);
  ws.weight.setTo(0);
  for (int y = 0; y < h; ++y) {
    const float* row = ws.crop.ptr<float>(y);
    float* m = ws.masked.ptr<float>(y);
    uchar* k = ws.weight.ptr<uchar>(y);
    for (int x = ws.span_lo[y]; x <= ws.span_hi[y]; ++x) {
      m[x] = row[x];
      k[x] = 1;
    }
  }
  cv::integral(ws.masked, ws.masked_sum, CV_64F);
  cv::integral(ws.weight, ws.weight_sum, CV_32S);
  const int r = o.adaptive_block_px / 2;
  const double offset = o.adaptive_offset * contrast;
  for (int y = 0; y < h; ++y) {
    const int ya = std::max(0, y - r), yb = std::min(h, y + r + 1);
    const double* sa = ws.masked_sum.ptr<double>(ya);
    const double* sb = ws.masked_sum.ptr<double>(yb);
    const int* ka = ws.weight_sum.ptr<int>(ya);
    const int* kb = ws.weight_sum.ptr<int>(yb);
    const float* row = ws.crop.ptr<float>(y);
    uchar* out = ws.binary.ptr<uchar>(y);
    for (int x = ws.span_lo[y]; x <= ws.span_hi[y]; ++x) {
      const int xa = std::max(0, x - r), xb = std::min(w, x + r + 1);
      const double sum = sb[xb] - sa[xb] - sb[xa] + sa[xa];
      const int count = kb[xb] - ka[xb] - kb[xa] + ka[xa];  // >= 1: the pixel itself
      if ((row[x] - offset) * count > sum) {                // row[x] > sum / count + offset
        out[x] = 255;
        ++binary_pixels;
      }
    }
  }
  return binary_pixels;
}

// The bar the Hough transform finds: the line in ws.lines, its support, and the line as its
// point nearest the grain centre and a direction, in crop coordinates.
struct HoughBar {
  int best = -1;
  double votes = 0.0;
  Line line;
};

// 4. Hough: the strongest line through (near) the centre. False when there is none, or it is too
// short for a bar across the disk (a spot, a scratch).
bool FindBar(const GrainMask& mask, const OrientationOptions& o, Workspace& ws, HoughBar* bar) {
  const double rho_res = o.hough_distance_resolution_px;
  const double theta_res = o.hough_angle_resolution_deg * kDegree;
  RunMidpoints(ws, mask.ccx, mask.ccy);
  const int threshold = std::max(kMinHoughVotes, static_cast<int>(0.1 * mask.radius / rho_res));
  if (static_cast<int>(ws.points.size()) <= threshold) return false;
  const double band_rho = o.hough_centre_band_px + 0.5 * rho_res;
  cv::HoughLinesPointSet(ws.points, ws.lines, kMaxHoughLines, threshold, -band_rho, band_rho,
                         rho_res, 0.0, kPi, theta_res);
  int best = -1;
  double best_votes = 0.0;
  for (int i = 0; i < static_cast<int>(ws.lines.size()); ++i) {
    const double votes = LineSupport(ws.points, ws.lines[i], rho_res);
    if (best < 0 || votes > best_votes ||
        (votes == best_votes && std::abs(ws.lines[i][1]) < std::abs(ws.lines[best][1]))) {
      best = i;
      best_votes = votes;
    }
  }
  if (best < 0) return false;
  // The Hough line as its point nearest the grain centre and a direction, in crop coordinates.
  const double rho = ws.lines[best][1], normal = ws.lines[best][2];
  Line line{mask.ccx + rho * std::cos(normal), mask.ccy + rho * std::sin(normal),
            normal + 0.5 * kPi};
  // A bar spans the disk: a shorter line (a spot, a scratch) is not one.
  const Chord hough_chord = ChordOf(line.px + mask.x0, line.py + mask.y0, line.angle, mask.cx,
                                    mask.cy, mask.radius, mask.width, mask.height);
  if (best_votes < o.min_bar_length_fraction * hough_chord.visible) return false;
  bar->best = best;
  bar->votes = best_votes;
  bar->line = line;
  return true;
}

// 5. Refinement: the principal axis of the bright pixels near the line, each pass within half
// the bar's width plus the margin of the last. Returns the band half-width at the end.
double RefineBar(const OrientationOptions& o, double dark_mean, const Workspace& ws, Line* line) {
  double band = o.refine_band_px;
  if (o.refine) {
    for (int i = 0; i < o.refine_iterations; ++i) {
      Line refined = *line;
      double bar_width = 0.0;
      if (!RefineOnce(ws, dark_mean, band, &refined, &bar_width)) break;
      *line = refined;
      band = 0.5 * bar_width + o.refine_margin_px;
    }
  }
  return band;
}

// 6. Ambiguity: the support of the strongest distinct line, anywhere in the disk, among the
// bright pixels the bar (within `band` of it) does not explain.
double RivalVotes(const GrainMask& mask,
                  const OrientationOptions& o,
                  const HoughBar& bar,
                  double band,
                  int binary_pixels,
                  Workspace& ws) {
  const double rho_res = o.hough_distance_resolution_px;
  const double theta_res = o.hough_angle_resolution_deg * kDegree;
  const double theta = NormalizeAngle(bar.line.angle);
  ForEachBandRun(ws, bar.line, band, [&](int y, int lo, int hi) {
    uchar* out = ws.binary.ptr<uchar>(y);
    for (int x = lo; x <= hi; ++x) {
      binary_pixels -= out[x] != 0;
      out[x] = 0;
    }
  });
  // The weakest rival that matters for the confidence: 10% of the winner. Every pixel is in one
  // row run and one column run, so n pixels give at most 2 n votes.
  const int residual_threshold =
      std::max(kMinHoughVotes, static_cast<int>(0.1 * ws.lines[bar.best][0]));
  double second_votes = 0.0;
  if (2 * binary_pixels > residual_threshold) {
    RunMidpoints(ws, mask.ccx, mask.ccy);
    const double disk_rho = mask.radius + 0.5 * rho_res;
    cv::HoughLinesPointSet(ws.points, ws.lines, kMaxHoughLines, residual_threshold, -disk_rho,
                           disk_rho, rho_res, 0.0, kPi, theta_res);
    for (const cv::Vec3d& l : ws.lines) {
      if (AngleDistance(l[2] + 0.5 * kPi, theta) <= o.ambiguity_min_angle_deg * kDegree) continue;
      second_votes = std::max(second_votes, LineSupport(ws.points, l, rho_res));
    }
  }
  return second_votes;
}

GrainOrientation MeasureOne(const cv::Mat& uv,
                            double full_scale,
                            const GrainCircle& grain,
                            const OrientationOptions& o,
                            Workspace& ws) {
  GrainOrientation result;
  result.no_bar = true;
  const std::optional<GrainMask> found = MaskOf(uv, grain, o, &result);
  if (!found) return result;
  const GrainMask& mask = *found;
  const int w = mask.w, h = mask.h;
  uv(cv::Rect(mask.x0, mask.y0, w, h)).convertTo(ws.crop, CV_32F, 1.0 / full_scale);

  // 1. Mask spans and the histogram of the masked pixels.
  const long long mask_pixels = MaskSpansAndHistogram(mask, ws);
  if (mask_pixels < std::max(o.min_bar_pixels, 2)) return result;
  MergeHistograms(ws);

  // 2. Otsu's classes, the noise, and Otsu's binary crop.
  MaskStats stats;
  if (!ComputeMaskStats(ws, &stats)) return result;
  OtsuBinary(stats, w, h, ws);
  const double contrast = stats.bright_mean - stats.dark_mean;
  if (stats.bright_pixels == 0 || stats.bright_pixels == mask_pixels || contrast < o.min_contrast ||
      contrast < o.min_contrast_to_noise * stats.noise || stats.bright_pixels < o.min_bar_pixels) {
    return result;
  }

  // 3. Binary crop: Otsu's is made; kAdaptive replaces it.
  int binary_pixels = static_cast<int>(stats.bright_pixels);
  if (o.binarization == Binarization::kAdaptive)
    binary_pixels = AdaptiveBinary(o, contrast, w, h, ws);
  if (binary_pixels < o.min_bar_pixels) return result;

  // 4. Hough, 5. refinement, 6. ambiguity.
  HoughBar bar;
  if (!FindBar(mask, o, ws, &bar)) return result;
  const double band = RefineBar(o, stats.dark_mean, ws, &bar.line);
  const double theta = NormalizeAngle(bar.line.angle);
  const double second_votes = RivalVotes(mask, o, bar, band, binary_pixels, ws);

  const double best_votes = bar.votes;
  const Line& line = bar.line;
  result.no_bar = false;
  result.theta_rad = theta;
  result.ambiguous_bar = second_votes >= o.ambiguity_ratio * best_votes;
  const Chord chord = ChordOf(line.px + mask.x0, line.py + mask.y0, line.angle, mask.cx, mask.cy,
                              mask.radius, mask.width, mask.height);
  result.bar_clipped = chord.visible < chord.full - 1e-9;
  const double margin = std::clamp(1.0 - second_votes / best_votes, 0.0, 1.0);
  const double contrast_score =
      std::clamp(1.0 - o.min_contrast_to_noise * stats.noise / contrast, 0.0, 1.0);
  result.confidence = margin * contrast_score;
  return result;
}

}  // namespace

std::string ToString(Binarization binarization) {
  switch (binarization) {
    case Binarization::kOtsu:
      return "otsu";
    case Binarization::kAdaptive:
      return "adaptive";
  }
  throw std::logic_error("unknown Binarization");
}

Binarization BinarizationFromString(const std::string& name) {
  return EnumFromName(name, {Binarization::kOtsu, Binarization::kAdaptive}, "binarization");
}

void OrientationOptions::Check() const {
  if (binarization != Binarization::kOtsu && binarization != Binarization::kAdaptive) {
    Fail("binarization", std::to_string(static_cast<int>(binarization)), "otsu or adaptive");
  }
  CheckRange("rim_pad_px", rim_pad_px, 0.0, 1000.0, false, false);
  if (adaptive_block_px < 3 || adaptive_block_px > 1001 || adaptive_block_px % 2 == 0) {
    Fail("adaptive_block_px", std::to_string(adaptive_block_px), "odd and in 3..1001");
  }
  CheckRange("adaptive_offset", adaptive_offset, 0.0, 1.0, false, true);
  CheckRange("hough_angle_resolution_deg", hough_angle_resolution_deg, 0.0, 10.0, true, false);
  CheckRange("hough_distance_resolution_px", hough_distance_resolution_px, 0.0, 10.0, true, false);
  CheckRange("hough_centre_band_px", hough_centre_band_px, 0.0, 1000.0, false, false);
  CheckRange("refine_band_px", refine_band_px, 0.0, 1000.0, true, false);
  CheckRange("refine_margin_px", refine_margin_px, 0.0, 1000.0, false, false);
  CheckInt("refine_iterations", refine_iterations, 1, 100);
  CheckRange("ambiguity_ratio", ambiguity_ratio, 0.0, 1.0, true, false);
  CheckRange("ambiguity_min_angle_deg", ambiguity_min_angle_deg, 0.0, 90.0, false, true);
  CheckInt("min_bar_pixels", min_bar_pixels, 1, 10000000);
  CheckRange("min_bar_length_fraction", min_bar_length_fraction, 0.0, 1.0, false, false);
  CheckRange("min_contrast", min_contrast, 0.0, 1.0, false, false);
  CheckRange("min_contrast_to_noise", min_contrast_to_noise, 0.0, 1e6, false, false);
}

nlohmann::json OrientationOptionsToJson(const OrientationOptions& o) {
  return {{"binarization", ToString(o.binarization)},
          {"rim_pad_px", o.rim_pad_px},
          {"adaptive_block_px", o.adaptive_block_px},
          {"adaptive_offset", o.adaptive_offset},
          {"hough_angle_resolution_deg", o.hough_angle_resolution_deg},
          {"hough_distance_resolution_px", o.hough_distance_resolution_px},
          {"hough_centre_band_px", o.hough_centre_band_px},
          {"refine", o.refine},
          {"refine_band_px", o.refine_band_px},
          {"refine_margin_px", o.refine_margin_px},
          {"refine_iterations", o.refine_iterations},
          {"ambiguity_ratio", o.ambiguity_ratio},
          {"ambiguity_min_angle_deg", o.ambiguity_min_angle_deg},
          {"min_bar_pixels", o.min_bar_pixels},
          {"min_bar_length_fraction", o.min_bar_length_fraction},
          {"min_contrast", o.min_contrast},
          {"min_contrast_to_noise", o.min_contrast_to_noise}};
}

OrientationOptions OrientationOptionsFromJson(const nlohmann::json& json,
                                              const std::string& source) {
  // Types and unknown keys here; ranges are Check()'s.
  JsonObjectReader r(json, "", source);
  const OrientationOptions d;
  constexpr int kIntMax = std::numeric_limits<int>::max();
  OrientationOptions o;
  o.binarization = BinarizationFromString(
      r.Choice("binarization", ToString(d.binarization), {"otsu", "adaptive"}));
  o.rim_pad_px = r.Number("rim_pad_px", d.rim_pad_px, Bounds::Any());
  o.adaptive_block_px = r.Integer("adaptive_block_px", d.adaptive_block_px, -kIntMax, kIntMax);
  o.adaptive_offset = r.Number("adaptive_offset", d.adaptive_offset, Bounds::Any());
  o.hough_angle_resolution_deg =
      r.Number("hough_angle_resolution_deg", d.hough_angle_resolution_deg, Bounds::Any());
  o.hough_distance_resolution_px =
      r.Number("hough_distance_resolution_px", d.hough_distance_resolution_px, Bounds::Any());
  o.hough_centre_band_px = r.Number("hough_centre_band_px", d.hough_centre_band_px, Bounds::Any());
  o.refine = r.Bool("refine", d.refine);
  o.refine_band_px = r.Number("refine_band_px", d.refine_band_px, Bounds::Any());
  o.refine_margin_px = r.Number("refine_margin_px", d.refine_margin_px, Bounds::Any());
  o.refine_iterations = r.Integer("refine_iterations", d.refine_iterations, -kIntMax, kIntMax);
  o.ambiguity_ratio = r.Number("ambiguity_ratio", d.ambiguity_ratio, Bounds::Any());
  o.ambiguity_min_angle_deg =
      r.Number("ambiguity_min_angle_deg", d.ambiguity_min_angle_deg, Bounds::Any());
  o.min_bar_pixels = r.Integer("min_bar_pixels", d.min_bar_pixels, -kIntMax, kIntMax);
  o.min_bar_length_fraction =
      r.Number("min_bar_length_fraction", d.min_bar_length_fraction, Bounds::Any());
  o.min_contrast = r.Number("min_contrast", d.min_contrast, Bounds::Any());
  o.min_contrast_to_noise =
      r.Number("min_contrast_to_noise", d.min_contrast_to_noise, Bounds::Any());
  r.Finish();
  return o;
}

std::vector<GrainOrientation> MeasureOrientations(const cv::Mat& uv,
                                                  const std::vector<GrainCircle>& grains,
                                                  const OrientationOptions& options) {
  if (uv.empty()) throw std::invalid_argument("MeasureOrientations: the UV image is empty");
  if (uv.channels() != 1 || (uv.depth() != CV_8U && uv.depth() != CV_16U && uv.depth() != CV_32F)) {
    throw std::invalid_argument("MeasureOrientations: the UV image is " +
                                cv::typeToString(uv.type()) +
                                "; expected a gray CV_8UC1, CV_16UC1 or CV_32FC1 image");
  }
  options.Check();
  const double full_scale = FullScale(uv);
  std::vector<GrainOrientation> results;
  results.reserve(grains.size());
  Workspace ws;
  for (const GrainCircle& g : grains) results.push_back(MeasureOne(uv, full_scale, g, options, ws));
  return results;
}

}  // namespace fringe
