#include "imaging/disk_finder.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "imaging/circle_coverage.h"
#include "imaging/image_buffer.h"
#include "imaging/image_io.h"
#include "imaging/json_reader.h"
#include "imaging/option_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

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

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

// Per-channel median of a frame along the image border (BGR order for colour), as fractions of
// full scale.
template <typename T>
std::vector<double> BorderMedian(const cv::Mat& image, double full_scale) {
  const int w = image.cols, h = image.rows, ch = image.channels();
  const int band = std::max(1, std::min(w, h) / 100);
  std::vector<std::vector<double>> values(ch);
  for (int y = 0; y < h; ++y) {
    const T* row = image.ptr<T>(y);
    const bool full_row = y < band || y >= h - band;
    for (int x = 0; x < w; ++x) {
      if (!full_row && x >= band && x < w - band) {
        x = w - band - 1;
        continue;
      }
      for (int c = 0; c < ch; ++c) values[c].push_back(row[x * ch + c] / full_scale);
    }
  }
  std::vector<double> out;
  for (auto& v : values) out.push_back(Median(std::move(v)));
  return out;
}

// The foreground map straight from the input's depth (no full-frame float copy of the input).
template <typename T>
void ForegroundMapOf(const cv::Mat& image,
                     double full_scale,
                     const std::vector<double>& bg,
                     ForegroundMode mode,
                     cv::Mat* f) {
  const int ch = image.channels();
  const float inv = static_cast<float>(1.0 / full_scale);
  const float b0 = static_cast<float>(bg[0]);
  const float b1 = static_cast<float>(ch == 3 ? bg[1] : 0.0);
  const float b2 = static_cast<float>(ch == 3 ? bg[2] : 0.0);
  for (int y = 0; y < image.rows; ++y) {
    const T* p = image.ptr<T>(y);
    float* o = f->ptr<float>(y);
    for (int x = 0; x < image.cols; ++x) {
      float d;
      if (ch == 1) {
        d = p[x] * inv - b0;
      } else {
        const float d0 = p[3 * x] * inv - b0, d1 = p[3 * x + 1] * inv - b1,
                    d2 = p[3 * x + 2] * inv - b2;
        d = mode == ForegroundMode::kDistance ? std::sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                                              : (d0 + d1 + d2) / 3.0f;
      }
      switch (mode) {
        case ForegroundMode::kDistance:
          o[x] = std::abs(d);
          break;
        case ForegroundMode::kBright:
          o[x] = std::max(0.0f, d);
          break;
        case ForegroundMode::kDark:
          o[x] = std::max(0.0f, -d);
          break;
      }
    }
  }
}

// Mean colour (fractions of full scale) of the pixels whose map value is below and above
// `threshold`, on a subsample of about 1e6 pixels.
template <typename T>
void ClassColours(const cv::Mat& image,
                  double full_scale,
                  const cv::Mat& map,
                  double threshold,
                  std::vector<double>* low,
                  std::vector<double>* high) {
  const int ch = image.channels();
  const int step = std::max(1, static_cast<int>(std::sqrt(image.total() / 1e6)));
  std::vector<double> sl(ch, 0.0), sh(ch, 0.0);
  double nl = 0, nh = 0;
  for (int y = 0; y < image.rows; y += step) {
    const T* p = image.ptr<T>(y);
    const float* m = map.ptr<float>(y);
    for (int x = 0; x < image.cols; x += step) {
      const bool is_high = m[x] > threshold;
      for (int c = 0; c < ch; ++c) (is_high ? sh : sl)[c] += p[x * ch + c];
      (is_high ? nh : nl) += 1.0;
    }
  }
  low->assign(ch, 0.0);
  high->assign(ch, 0.0);
  for (int c = 0; c < ch; ++c) {
    (*low)[c] = nl > 0 ? sl[c] / nl / full_scale : 0.0;
    (*high)[c] = nh > 0 ? sh[c] / nh / full_scale : 0.0;
  }
}

// The colour coordinate along the background-to-grain axis: 0 at the background colour, 1 at
// the grain colour, linear in between, so an edge blurred between the two crosses 1/2 at the
// edge whatever the local gain of the illumination (which |c - background| does not do).
template <typename T>
void ProjectionMapOf(const cv::Mat& image,
                     double full_scale,
                     const std::vector<double>& bg,
                     const std::vector<double>& grain,
                     cv::Mat* f) {
  const int ch = image.channels();
  double d[3] = {0, 0, 0}, norm2 = 0.0;
  for (int c = 0; c < ch; ++c) {
    d[c] = grain[c] - bg[c];
    norm2 += d[c] * d[c];
  }
  float w[3], offset = 0.0f;
  for (int c = 0; c < ch; ++c) {
    w[c] = static_cast<float>(d[c] / norm2 / full_scale);
    offset += static_cast<float>(bg[c] * d[c] / norm2);
  }
  for (int y = 0; y < image.rows; ++y) {
    const T* p = image.ptr<T>(y);
    float* o = f->ptr<float>(y);
    if (ch == 1) {
      for (int x = 0; x < image.cols; ++x) o[x] = p[x] * w[0] - offset;
    } else {
      for (int x = 0; x < image.cols; ++x) {
        o[x] = p[3 * x] * w[0] + p[3 * x + 1] * w[1] + p[3 * x + 2] * w[2] - offset;
      }
    }
  }
}

template <typename F>
void WithDepth(const cv::Mat& image, F&& f) {
  switch (image.depth()) {
    case CV_8U:
      f(uint8_t{});
      break;
    case CV_16U:
      f(uint16_t{});
      break;
    case CV_32F:
      f(float{});
      break;
    default:
      throw std::invalid_argument(
          "FindGrains: unsupported image depth (expected 8-bit, 16-bit or "
          "float)");
  }
}

struct OtsuSplit {
  double threshold = 0.0;
  double low_mean = 0.0;   // mean of the values below the threshold
  double high_mean = 0.0;  // and above
};

// Otsu's threshold of a float map over 1024 bins between its minimum and maximum.
OtsuSplit Otsu(const cv::Mat& f) {
  double lo, hi;
  cv::minMaxLoc(f, &lo, &hi);
  OtsuSplit out;
  if (!(hi > lo)) {
    out.threshold = out.low_mean = out.high_mean = lo;
    return out;
  }
  constexpr int kBins = 1024;
  std::vector<double> hist(kBins, 0.0), sums(kBins, 0.0);
  const double scale = (kBins - 1) / (hi - lo);
  // Every pixel of images up to 1 MP; a regular subsample of larger ones (~1e6 values).
  const int step = std::max(1, static_cast<int>(std::sqrt(f.total() / 1e6)));
  double total = 0.0;
  for (int y = 0; y < f.rows; y += step) {
    const float* p = f.ptr<float>(y);
    for (int x = (y / step) % step; x < f.cols; x += step) {
      const int b = static_cast<int>((p[x] - lo) * scale);
      hist[b] += 1.0;
      sums[b] += p[x];
      total += 1.0;
    }
  }
  const double total_sum = std::accumulate(sums.begin(), sums.end(), 0.0);
  double w0 = 0.0, s0 = 0.0, best = -1.0;
  for (int b = 0; b + 1 < kBins; ++b) {
    w0 += hist[b];
    s0 += sums[b];
    const double w1 = total - w0;
    if (w0 <= 0.0 || w1 <= 0.0) continue;
    const double m0 = s0 / w0, m1 = (total_sum - s0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) {
      best = between;
      out.threshold = lo + (b + 1) / scale;
      out.low_mean = m0;
      out.high_mean = m1;
    }
  }
  return out;
}

float Bilinear(const cv::Mat& f, double x, double y, bool* inside);

template <typename RegionMap>
float Bilinear(const RegionMap& m, double x, double y, bool* inside) {
  if (x < m.region.x || y < m.region.y || x > m.region.x + m.region.width ||
      y > m.region.y + m.region.height) {
    *inside = false;
    return 0.0f;
  }
  return Bilinear(m.map, x, y, inside);
}

float Bilinear(const cv::Mat& f, double x, double y, bool* inside) {
  if (x < 0.0 || y < 0.0 || x > f.cols - 1.0 || y > f.rows - 1.0) {
    *inside = false;
    return 0.0f;
  }
  const int x0 = std::min(static_cast<int>(x), f.cols - 2 < 0 ? 0 : f.cols - 2);
  const int y0 = std::min(static_cast<int>(y), f.rows - 2 < 0 ? 0 : f.rows - 2);
  const double ax = x - x0, ay = y - y0;
  const int x1 = std::min(x0 + 1, f.cols - 1), y1 = std::min(y0 + 1, f.rows - 1);
  const float* r0 = f.ptr<float>(y0);
  const float* r1 = f.ptr<float>(y1);
  return static_cast<float>((1 - ay) * ((1 - ax) * r0[x0] + ax * r0[x1]) +
                            ay * ((1 - ax) * r1[x0] + ax * r1[x1]));
}

// Kernel of the coverage of a disk of radius `r` (px of the coarse level), centred.
cv::Mat DiskKernel(double r, int half) {
  cv::Mat k(2 * half + 1, 2 * half + 1, CV_32F);
  for (int y = 0; y < k.rows; ++y) {
    for (int x = 0; x < k.cols; ++x) {
      k.at<float>(y, x) = static_cast<float>(PixelCoverage(half, half, r, x, y));
    }
  }
  return k;
}

struct Candidate {
  double x = 0.0, y = 0.0;  // full-resolution px
  int size_class = 0;
  double score = 0.0;
};

// Fraction of foreground (non-zero) pixels of an 8-bit binary image in each s x s block; blocks
// past the image edge count only their pixels inside, and `valid` gets the fraction inside.
void BlockFractions(const cv::Mat& binary, int s, cv::Mat* fill, cv::Mat* valid) {
  const int w = (binary.cols + s - 1) / s, h = (binary.rows + s - 1) / s;
  *fill = cv::Mat::zeros(h, w, CV_32F);
  *valid = cv::Mat::zeros(h, w, CV_32F);
  const float inv = 1.0f / static_cast<float>(s * s);
  for (int y = 0; y < binary.rows; ++y) {
    const uchar* b = binary.ptr<uchar>(y);
    float* f = fill->ptr<float>(y / s);
    for (int x = 0; x < binary.cols; ++x) {
      if (b[x]) f[x / s] += inv;
    }
  }
  for (int y = 0; y < h; ++y) {
    const int rows_in = std::min(s, binary.rows - y * s);
    for (int x = 0; x < w; ++x) {
      valid->at<float>(y, x) = rows_in * std::min(s, binary.cols - x * s) * inv;
    }
  }
}

// Convolution of one coarse map with several centred, symmetric kernels by DFT: the map's
// spectrum is computed once, each kernel's spectrum once per DFT size and kept (a batch over many
// steps of one camera never recomputes it), then one product and one inverse DFT per kernel.
class SpectralConvolver {
 public:
  SpectralConvolver(const cv::Mat& map, int max_half) : rows_(map.rows), cols_(map.cols) {
    const int h = cv::getOptimalDFTSize(map.rows + max_half),
              w = cv::getOptimalDFTSize(map.cols + max_half);
    cv::Mat padded = cv::Mat::zeros(h, w, CV_32F);
    map.copyTo(padded(cv::Rect(0, 0, map.cols, map.rows)));
    cv::dft(padded, spectrum_, 0);
  }

  cv::Mat Convolve(const cv::Mat& kernel, const std::string& kernel_key) const {
    const cv::Mat& k = KernelSpectrum(kernel, kernel_key);
    cv::Mat product, out;
    cv::mulSpectrums(spectrum_, k, product, 0);
    cv::idft(product, out, cv::DFT_SCALE | cv::DFT_REAL_OUTPUT);
    return out(cv::Rect(0, 0, cols_, rows_)).clone();
  }

 private:
  const cv::Mat& KernelSpectrum(const cv::Mat& kernel, const std::string& kernel_key) const {
    static std::mutex mutex;
    static std::map<std::string, cv::Mat> cache;
    const std::string key =
        std::to_string(spectrum_.rows) + "x" + std::to_string(spectrum_.cols) + "/" + kernel_key;
    std::lock_guard<std::mutex> lock(mutex);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
    if (cache.size() >= 64) cache.clear();
    // The kernel centred on the origin, wrapped around the edges.
    cv::Mat wrapped = cv::Mat::zeros(spectrum_.rows, spectrum_.cols, CV_32F);
    const int half = kernel.rows / 2;
    for (int y = 0; y < kernel.rows; ++y) {
      for (int x = 0; x < kernel.cols; ++x) {
        wrapped.at<float>((y - half + spectrum_.rows) % spectrum_.rows,
                          (x - half + spectrum_.cols) % spectrum_.cols) = kernel.at<float>(y, x);
      }
    }
    cv::Mat spectrum;
    cv::dft(wrapped, spectrum, 0);
    return cache.emplace(key, spectrum).first->second;  // std::map nodes are stable
  }

  int rows_, cols_;
  cv::Mat spectrum_;
};

// How much of the disk and of the ring around each coarse pixel lies inside the image: the
// normalisers that let grains cut by the image edge score like whole ones. They depend only on
// the image size and the kernels, so a batch over many steps of one camera computes them once.
std::pair<cv::Mat, cv::Mat> ValidityWeights(const cv::Mat& valid,
                                            cv::Size image,
                                            const std::string& walls,
                                            int s,
                                            double rho,
                                            double rho_out,
                                            const cv::Mat& disk,
                                            const cv::Mat& ring) {
  static std::mutex mutex;
  static std::map<std::string, std::pair<cv::Mat, cv::Mat>> cache;
  const std::string key = std::to_string(image.width) + "x" + std::to_string(image.height) + "/" +
                          walls + "/" + std::to_string(s) + "/" + FormatValue(rho) + "/" +
                          FormatValue(rho_out);
  {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
  }
  std::pair<cv::Mat, cv::Mat> w;
  cv::filter2D(valid, w.first, CV_32F, disk, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  cv::filter2D(valid, w.second, CV_32F, ring, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  std::lock_guard<std::mutex> lock(mutex);
  if (cache.size() >= 16) cache.clear();  // a few cameras and size classes at a time
  cache.emplace(key, w);
  return w;
}

std::vector<double> EstimateRadii(const cv::Mat& full_binary,
                                  const cv::Rect2d& region,
                                  double max_radius) {
  // On a copy of about 2 MP at most: grains of a few tens of px stay well resolved, and the edge
  // fit refines the radii at full resolution afterwards.
  const int f = std::max(1, static_cast<int>(std::sqrt(full_binary.total() / 2e6)));
  cv::Mat binary = full_binary;
  if (f > 1) {
    cv::resize(full_binary, binary, cv::Size(full_binary.cols / f, full_binary.rows / f), 0, 0,
               cv::INTER_AREA);
    binary = binary > 127;
    max_radius /= f;
  }
  cv::Mat opened, dist;
  cv::morphologyEx(binary, opened, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3)));
  cv::distanceTransform(opened, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::Mat dilated;
  cv::dilate(dist, dilated, cv::Mat());
  struct Peak {
    float value;
    int x, y;
  };
  std::vector<Peak> peaks;
  const float kMinRadius = 4.0f / f;
  for (int y = 0; y < dist.rows; ++y) {
    const float* d = dist.ptr<float>(y);
    const float* m = dilated.ptr<float>(y);
    for (int x = 0; x < dist.cols; ++x) {
      // A peak whose inscribed circle reaches the image border or a wall belongs to a cut
      // grain: its value is not a radius.
      const double cx = (x + 0.5) * f - 0.5, cy = (y + 0.5) * f - 0.5, r = f * (d[x] + 1.5);
      const bool whole = cx - r >= region.x && cy - r >= region.y &&
                         cx + r <= region.x + region.width && cy + r <= region.y + region.height;
      if (whole && d[x] >= kMinRadius && d[x] >= m[x] && d[x] <= max_radius) {
        peaks.push_back({d[x], x, y});
      }
    }
  }
  std::sort(peaks.begin(), peaks.end(),
            [](const Peak& a, const Peak& b) { return a.value > b.value; });
  // One peak per grain: a peak within 0.8 of an accepted one's value of it is the same grain.
  std::vector<Peak> kept;
  for (const Peak& p : peaks) {
    bool near = false;
    for (const Peak& k : kept) {
      const double dx = p.x - k.x, dy = p.y - k.y;
      if (dx * dx + dy * dy < 0.64 * k.value * k.value) {
        near = true;
        break;
      }
    }
    if (!near) kept.push_back(p);
    if (kept.size() > 20000) break;
  }
  std::vector<double> v;
  // The distance transform reaches the nearest background pixel centre: +0.5 px.
  for (const Peak& k : kept) v.push_back(f * (k.value + 0.5));
  if (v.empty()) return {};
  // Ignore fragments (edge-cut grains, specks): keep values above half the largest cluster.
  std::sort(v.begin(), v.end());
  const double top = v[static_cast<size_t>(0.9 * (v.size() - 1))];
  v.erase(v.begin(), std::lower_bound(v.begin(), v.end(), 0.55 * top));
  // One or two size classes: the best split of the sorted values (2-means in 1-D).
  const size_t n = v.size();
  std::vector<double> prefix(n + 1, 0.0), prefix2(n + 1, 0.0);
  for (size_t i = 0; i < n; ++i) {
    prefix[i + 1] = prefix[i] + v[i];
    prefix2[i + 1] = prefix2[i] + v[i] * v[i];
  }
  auto sse = [&](size_t a, size_t b) {  // [a, b)
    const double m = (prefix[b] - prefix[a]) / (b - a);
    return prefix2[b] - prefix2[a] - m * m * (b - a);
  };
  const double one = sse(0, n);
  double best = one;
  size_t split = 0;
  const size_t min_count = std::max<size_t>(2, n / 10);
  for (size_t k = min_count; k + min_count <= n; ++k) {
    const double s = sse(0, k) + sse(k, n);
    if (s < best) {
      best = s;
      split = k;
    }
  }
  if (split > 0) {
    const double a = Median(std::vector<double>(v.begin(), v.begin() + split));
    const double b = Median(std::vector<double>(v.begin() + split, v.end()));
    if (b / a >= 1.1 && best < 0.5 * one) return {a, b};
  }
  return {Median(v)};
}

struct CircleFit {
  double x = 0.0, y = 0.0, r = 0.0, rms = 0.0;
  int points = 0;
  bool ok = false;
};

// Least-squares circle through points: algebraic (Kasa) start, then Gauss-Newton on the
// geometric distances, rejecting points beyond 3 robust sigmas twice.
CircleFit FitCircle(std::vector<cv::Point2d> pts) {
  CircleFit fit;
  for (int round = 0; round < 3; ++round) {
    if (pts.size() < 6) return fit;
    double sx = 0, sy = 0;
    for (const auto& p : pts) {
      sx += p.x;
      sy += p.y;
    }
    const double mx = sx / pts.size(), my = sy / pts.size();
    cv::Mat a(static_cast<int>(pts.size()), 3, CV_64F), b(static_cast<int>(pts.size()), 1, CV_64F);
    for (size_t i = 0; i < pts.size(); ++i) {
      const double u = pts[i].x - mx, v = pts[i].y - my;
      a.at<double>(static_cast<int>(i), 0) = u;
      a.at<double>(static_cast<int>(i), 1) = v;
      a.at<double>(static_cast<int>(i), 2) = 1.0;
      b.at<double>(static_cast<int>(i), 0) = -(u * u + v * v);
    }
    cv::Mat sol;
    if (!cv::solve(a, b, sol, cv::DECOMP_SVD)) return fit;
    double cx = -0.5 * sol.at<double>(0), cy = -0.5 * sol.at<double>(1);
    double r = std::sqrt(std::max(0.0, cx * cx + cy * cy - sol.at<double>(2)));
    for (int it = 0; it < 5; ++it) {  // Gauss-Newton on sum (|p - c| - r)^2
      double jtj[3][3] = {{0}}, jtr[3] = {0};
      for (const auto& p : pts) {
        const double dx = p.x - mx - cx, dy = p.y - my - cy, d = std::hypot(dx, dy);
        if (d < 1e-9) continue;
        const double res = d - r;
        const double j[3] = {-dx / d, -dy / d, -1.0};
        for (int i = 0; i < 3; ++i) {
          jtr[i] += j[i] * res;
          for (int k = 0; k < 3; ++k) jtj[i][k] += j[i] * j[k];
        }
      }
      cv::Matx33d m(jtj[0][0], jtj[0][1], jtj[0][2], jtj[1][0], jtj[1][1], jtj[1][2], jtj[2][0],
                    jtj[2][1], jtj[2][2]);
      cv::Vec3d step;
      if (!cv::solve(m, cv::Vec3d(-jtr[0], -jtr[1], -jtr[2]), step, cv::DECOMP_SVD)) break;
      cx += step[0];
      cy += step[1];
      r += step[2];
      if (std::abs(step[0]) + std::abs(step[1]) + std::abs(step[2]) < 1e-6) break;
    }
    std::vector<double> res;
    for (const auto& p : pts) res.push_back(std::abs(std::hypot(p.x - mx - cx, p.y - my - cy) - r));
    const double mad = Median(res);
    const double limit = std::max(0.5, 3.0 * 1.4826 * mad);
    std::vector<cv::Point2d> kept;
    double ss = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
      if (res[i] <= limit) {
        kept.push_back(pts[i]);
        ss += res[i] * res[i];
      }
    }
    fit = {cx + mx,
           cy + my,
           r,
           std::sqrt(ss / std::max<size_t>(1, kept.size())),
           static_cast<int>(kept.size()),
           true};
    if (kept.size() == pts.size()) break;
    pts = std::move(kept);
  }
  return fit;
}

// Sub-pixel edge crossings along rays from (cx, cy) between radii r_lo and r_hi of the
// normalised foreground map (grain ~1, background ~0), crossing the level half-way between the
// grain's inside and the background.
CircleFit EdgeFit(const cv::Mat& image_map,
                  const cv::Rect2d& region,
                  double cx,
                  double cy,
                  double r_lo,
                  double r_hi,
                  double inside_level,
                  double background_level,
                  int rays,
                  bool* touches_border,
                  double level_radius = 0.0) {
  // Samples of the map inside `region` (the image, or the cell inside the walls) only.
  struct RegionMap {
    const cv::Mat& map;
    const cv::Rect2d& region;
  } fn{image_map, region};
  const double global_level = 0.5 * (inside_level + background_level);
  std::vector<cv::Point2d> points;
  constexpr double kCoarseStep = 1.0, kFineStep = 0.25, kTangential = 0.75;
  for (int k = 0; k < rays; ++k) {
    const double phi = 2.0 * kPi * k / rays;
    const double ux = std::cos(phi), uy = std::sin(phi);
    bool inside = true;
    double level = global_level;
    if (level_radius > 0.0) {
      // This ray's own plateaus, 3 to 6 px either side of the previous fit's edge (12 samples
      // each): the level follows an illumination gain that changes across the grain. A ray whose
      // outside is not clearly background (a neighbour near a contact) is skipped.
      float in_sum = 0.0f, out_sum = 0.0f;
      bool ok = true;
      for (double dr : {3.0, 4.0, 5.0, 6.0}) {
        for (double t : {-kTangential, 0.0, kTangential}) {
          in_sum += Bilinear(fn, cx + (level_radius - dr) * ux - t * uy,
                             cy + (level_radius - dr) * uy + t * ux, &ok);
          out_sum += Bilinear(fn, cx + (level_radius + dr) * ux - t * uy,
                              cy + (level_radius + dr) * uy + t * ux, &ok);
        }
      }
      const double in = in_sum / 12.0, out = out_sum / 12.0;
      if (!ok) {
        *touches_border = true;
        continue;
      }
      if (out > background_level + 0.2 * (inside_level - background_level)) continue;
      level = 0.5 * (in + out);
    }
    // Coarse scan: the first fall below the level that stays below for 2 px.
    double found = -1.0;
    float prev = Bilinear(fn, cx + r_lo * ux, cy + r_lo * uy, &inside);
    if (!inside) {
      *touches_border = true;
      continue;
    }
    for (double r = r_lo + kCoarseStep; r <= r_hi; r += kCoarseStep) {
      const float v = Bilinear(fn, cx + r * ux, cy + r * uy, &inside);
      if (!inside) {
        *touches_border = true;
        break;
      }
      if (prev >= level && v < level) {
        bool in2 = true;
        const float after = 0.5f * (Bilinear(fn, cx + (r + 1) * ux, cy + (r + 1) * uy, &in2) +
                                    Bilinear(fn, cx + (r + 2) * ux, cy + (r + 2) * uy, &in2));
        if (in2 && after < level) {
          found = r;
          break;
        }
      }
      prev = v;
    }
    if (found < 0.0) continue;
    // Fine scan over +-1.5 px, averaging three samples across the ray.
    auto sample = [&](double r, bool* ok) {
      float s = 0.0f;
      for (double t : {-kTangential, 0.0, kTangential}) {
        s += Bilinear(fn, cx + r * ux - t * uy, cy + r * uy + t * ux, ok);
      }
      return s / 3.0f;
    };
    bool ok = true;
    double edge = -1.0;
    float a = sample(found - 1.5, &ok);
    for (double r = found - 1.5 + kFineStep; r <= found + 1.5 && ok; r += kFineStep) {
      const float b = sample(r, &ok);
      if (a >= level && b < level) {
        edge = r - kFineStep + kFineStep * (a - level) / (a - b);
        break;
      }
      a = b;
    }
    if (!ok) {
      *touches_border = true;
      continue;
    }
    if (edge > 0.0) points.emplace_back(cx + edge * ux, cy + edge * uy);
  }
  return FitCircle(std::move(points));
}

}  // namespace

std::string ToString(ForegroundMode mode) {
  switch (mode) {
    case ForegroundMode::kDistance:
      return "distance";
    case ForegroundMode::kBright:
      return "bright";
    case ForegroundMode::kDark:
      return "dark";
  }
  return "distance";
}
ForegroundMode ForegroundModeFromString(const std::string& name) {
  return EnumFromName(name,
                      {ForegroundMode::kDistance, ForegroundMode::kBright, ForegroundMode::kDark},
                      "foreground mode");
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
  return {{"radii_px", o.radii_px},           {"diameters_mm", o.diameters_mm},
          {"px_per_mm", o.px_per_mm},         {"foreground", ToString(o.foreground)},
          {"background", o.background},       {"threshold", ToString(o.threshold)},
          {"coarse_scale", o.coarse_scale},   {"ring_width", o.ring_width},
          {"min_score", o.min_score},         {"max_overlap", o.max_overlap},
          {"subpixel", ToString(o.subpixel)}, {"edge_rays", o.edge_rays},
          {"drop_edge", o.drop_edge},         {"max_radius_px", o.max_radius_px}};
}

DetectOptions DetectOptionsFromJson(const nlohmann::json& json, const std::string& source) {
  JsonObjectReader r(json, "", source);
  DetectOptions o;
  o.radii_px = r.Numbers("radii_px", o.radii_px, Bounds::Any(), 0, 16);
  o.diameters_mm = r.Numbers("diameters_mm", o.diameters_mm, Bounds::Any(), 0, 16);
  o.px_per_mm = r.Number("px_per_mm", o.px_per_mm, Bounds::Any());
  o.foreground = ForegroundModeFromString(
      r.Choice("foreground", ToString(o.foreground), {"distance", "bright", "dark"}));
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
  DetectionResult result;
  const int channels = white.channels();
  const double full_scale = FullScale(white);

  // 1. Foreground map, normalised so that background ~ 0 and grains ~ 1.
  std::vector<double> bg_bgr;
  if (options.background.empty()) {
    WithDepth(white, [&](auto t) { bg_bgr = BorderMedian<decltype(t)>(white, full_scale); });
  } else if (channels == 3 && options.background.size() == 3) {
    bg_bgr = {options.background[2], options.background[1], options.background[0]};
  } else if (channels == 1 && options.background.size() == 1) {
    bg_bgr = options.background;
  } else {
    throw std::invalid_argument(
        "DetectOptions.background has " + std::to_string(options.background.size()) +
        " values but the white image has " + std::to_string(channels) + " channels");
  }
  result.background = channels == 3 ? std::vector<double>{bg_bgr[2], bg_bgr[1], bg_bgr[0]} : bg_bgr;
  cv::Mat fn = AllocateImage(white.rows, white.cols, CV_32F);
  WithDepth(white, [&](auto t) {
    ForegroundMapOf<decltype(t)>(white, full_scale, bg_bgr, options.foreground, &fn);
  });
  OtsuSplit split = Otsu(fn);
  double contrast = split.high_mean - split.low_mean;
  constexpr double kMinContrast = 0.02;  // of full scale: below it there is nothing to find
  if (!(contrast > kMinContrast)) {
    result.warnings.push_back("no grains found: the white image has no contrast (" +
                              FormatValue(contrast) + " of full scale)");
    result.class_radii_px = GivenRadii(options);
    return result;
  }
  if (options.foreground == ForegroundMode::kDistance && channels == 3) {
    // The distance found the two classes; their mean colours give the axis to project on.
    std::vector<double> low, high;
    WithDepth(white, [&](auto t) {
      ClassColours<decltype(t)>(white, full_scale, fn, split.threshold, &low, &high);
    });
    WithDepth(white,
              [&](auto t) { ProjectionMapOf<decltype(t)>(white, full_scale, low, high, &fn); });
    split = Otsu(fn);
    contrast = split.high_mean - split.low_mean;
    if (!(contrast > 0.1)) {  // the projection is in units of the class separation (~1)
      result.warnings.push_back("no grains found: the two colour classes do not separate");
      result.class_radii_px = GivenRadii(options);
      return result;
    }
  }
  fn.convertTo(fn, CV_32F, 1.0 / contrast, -split.low_mean / contrast);
  result.threshold = split.threshold;
  const double level = (split.threshold - split.low_mean) / contrast;

  // 2. The region grains may occupy: the image, or the cell inside the walls (pixel centres).
  cv::Rect2d region(0.0, 0.0, white.cols - 1.0, white.rows - 1.0);
  cv::Mat inside_region(white.rows, white.cols, CV_8U, cv::Scalar(255));
  if (!options.walls.empty()) {
    const double x0 = std::max(0.0, options.walls[0]),
                 x1 = std::min(white.cols - 1.0, options.walls[1]);
    const double y0 = std::max(0.0, options.walls[2]),
                 y1 = std::min(white.rows - 1.0, options.walls[3]);
    if (!(x1 > x0 && y1 > y0)) {
      throw std::invalid_argument("DetectOptions.walls = " + List(options.walls) +
                                  ": the cell lies outside the " + std::to_string(white.cols) +
                                  " x " + std::to_string(white.rows) + " image");
    }
    region = cv::Rect2d(x0, y0, x1 - x0, y1 - y0);
    inside_region.setTo(0);
    inside_region(cv::Rect(static_cast<int>(std::ceil(x0)), static_cast<int>(std::ceil(y0)),
                           static_cast<int>(std::floor(x1)) - static_cast<int>(std::ceil(x0)) + 1,
                           static_cast<int>(std::floor(y1)) - static_cast<int>(std::ceil(y0)) + 1))
        .setTo(255);
  }

  // Binary particle / background image of the normalised map: the global (Otsu) level, or the
  // local mean over a window of 4 large radii (clamped to [0.2, 0.8] of the contrast). The
  // adaptive window needs a radius: when none is given, the Otsu binary estimates the radii first
  // and the adaptive binary replaces it below.
  std::vector<double> radii = GivenRadii(options);
  auto binarize = [&](const cv::Mat& map, double global_level) {
    cv::Mat b;
    if (options.threshold == ThresholdMethod::kAdaptive && !radii.empty()) {
      const int block = 2 * static_cast<int>(4.0 * radii.back()) + 1;
      cv::Mat local;
      cv::blur(map, local, cv::Size(block, block), cv::Point(-1, -1), cv::BORDER_REFLECT);
      cv::max(local, 0.2, local);
      cv::min(local, 0.8, local);
      b = map > local;
      result.threshold_method = ThresholdMethod::kAdaptive;
    } else {
      b = map > global_level;
      result.threshold_method = ThresholdMethod::kOtsu;
    }
    if (!options.walls.empty()) b &= inside_region;
    return b;
  };
  cv::Mat binary = binarize(fn, level);

  // 3. Radii: given, or estimated from the distance transform of the particles.
  if (radii.empty()) {
    const double max_radius =
        options.max_radius_px > 0 ? options.max_radius_px : 0.25 * std::min(white.cols, white.rows);
    radii = EstimateRadii(binary, region, max_radius);
    result.radii_estimated = true;
    if (radii.empty()) {
      result.warnings.push_back("no grains found: no particle region is 4 px or more across");
      return result;
    }
  }
  if (options.threshold == ThresholdMethod::kAdaptive && result.radii_estimated) {
    binary = binarize(fn, level);
  }
  // 3b. Uneven illumination (a gradient, a vignette) shifts the background level of the map
  // across the image. Its trend is the opening of the map with a square larger than any grain
  // (every such square holds some background between grains), smoothed; where it varies by more
  // than 0.15 of the contrast it is subtracted and the threshold, the binary image and (when
  // estimated) the radii are redone. Uniform images are left exactly as they are.
  {
    const int f = std::max(1, static_cast<int>(radii.back() / 8.0));
    cv::Mat small, opened, trend;
    cv::resize(fn, small, cv::Size(std::max(1, fn.cols / f), std::max(1, fn.rows / f)), 0, 0,
               cv::INTER_AREA);
    const int k = 2 * static_cast<int>(1.5 * radii.back() / f) + 1;
    cv::morphologyEx(small, opened, cv::MORPH_OPEN,
                     cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
    cv::GaussianBlur(opened, opened, cv::Size(0, 0), 0.5 * k, 0.5 * k, cv::BORDER_REFLECT);
    double lo, hi;
    cv::minMaxLoc(opened, &lo, &hi);
    if (hi - lo > 0.15) {
      cv::resize(opened, trend, fn.size(), 0, 0, cv::INTER_LINEAR);
      fn -= trend;
      const OtsuSplit flat = Otsu(fn);
      const double c = flat.high_mean - flat.low_mean;
      fn.convertTo(fn, CV_32F, 1.0 / c, -flat.low_mean / c);
      binary = binarize(fn, (flat.threshold - flat.low_mean) / c);
      result.warnings.push_back("uneven illumination: the background level varied by " +
                                FormatValue(std::round(100 * (hi - lo)) / 100) +
                                " of the contrast and was flattened");
      if (result.radii_estimated) {
        const double max_radius = options.max_radius_px > 0
                                      ? options.max_radius_px
                                      : 0.25 * std::min(white.cols, white.rows);
        const std::vector<double> again = EstimateRadii(binary, region, max_radius);
        if (!again.empty()) radii = again;
      }
    }
  }
  const double r_min = radii.front(), r_max = radii.back();

  // 4. Coarse level and the disk-minus-ring score per size class.
  int s = options.coarse_scale;
  if (s == 0) {
    s = 1;
    while (s < 8 && r_min / (2 * s) >= 8.0) s *= 2;
  }
  result.coarse_scale = s;
  cv::Mat coarse, valid, unused;
  BlockFractions(binary, s, &coarse, &unused);
  BlockFractions(inside_region, s, &valid, &unused);
  std::vector<Candidate> candidates;
  const int max_half =
      static_cast<int>(std::ceil(radii.back() / s * (1.0 + options.ring_width) + 0.5)) + 1;
  const SpectralConvolver convolver(coarse, max_half);
  for (size_t c = 0; c < radii.size(); ++c) {
    const double rho = radii[c] / s, rho_out = rho * (1.0 + options.ring_width) + 0.5;
    const int half = static_cast<int>(std::ceil(rho_out)) + 1;
    const cv::Mat disk = DiskKernel(rho, half);
    cv::Mat ring = DiskKernel(rho_out, half) - disk;
    const std::string key = FormatValue(rho) + "/" + FormatValue(rho_out);
    const cv::Mat disk_fill = convolver.Convolve(disk, "disk/" + key);
    const cv::Mat ring_fill = convolver.Convolve(ring, "ring/" + key);
    const auto [disk_norm, ring_norm] =
        ValidityWeights(valid, binary.size(), List(options.walls), s, rho, rho_out, disk, ring);
    const double disk_area = cv::sum(disk)[0], ring_area = cv::sum(ring)[0];
    cv::Mat score(coarse.size(), CV_32F);
    for (int y = 0; y < score.rows; ++y) {
      for (int x = 0; x < score.cols; ++x) {
        const float dn = disk_norm.at<float>(y, x), rn = ring_norm.at<float>(y, x);
        // Centres need half the disk in the image; the ring a quarter of itself.
        score.at<float>(y, x) =
            dn < 0.5 * disk_area || rn < 0.25 * ring_area
                ? -1.0f
                : disk_fill.at<float>(y, x) / dn - ring_fill.at<float>(y, x) / rn;
      }
    }
    cv::Mat dilated;
    cv::dilate(score, dilated, cv::Mat());
    for (int y = 0; y < score.rows; ++y) {
      for (int x = 0; x < score.cols; ++x) {
        const float v = score.at<float>(y, x);
        if (v < options.min_score || v < dilated.at<float>(y, x)) continue;
        double dx = 0.0, dy = 0.0;
        if (options.subpixel != SubpixelMethod::kNone && x > 0 && y > 0 && x + 1 < score.cols &&
            y + 1 < score.rows) {
          const float l = score.at<float>(y, x - 1), r = score.at<float>(y, x + 1);
          const float u = score.at<float>(y - 1, x), d = score.at<float>(y + 1, x);
          const double cx = l - 2.0 * v + r, cy = u - 2.0 * v + d;
          if (cx < 0) dx = std::clamp(0.5 * (l - r) / cx, -0.5, 0.5);
          if (cy < 0) dy = std::clamp(0.5 * (u - d) / cy, -0.5, 0.5);
        }
        candidates.push_back(
            {s * (x + dx) + 0.5 * (s - 1), s * (y + dy) + 0.5 * (s - 1), static_cast<int>(c), v});
      }
    }
  }

  // 5. Greedy suppression across sizes, best score first.
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  std::vector<Candidate> accepted;
  for (const Candidate& c : candidates) {
    const double rc = radii[c.size_class];
    bool clash = false;
    for (const Candidate& a : accepted) {
      const double ra = radii[a.size_class];
      // Coarse positions are good to about a coarse pixel: allow that much more here; the
      // refined circles are held to max_overlap exactly below.
      const double limit = rc + ra - options.max_overlap * std::min(rc, ra) - s;
      const double dx = c.x - a.x, dy = c.y - a.y;
      if (dx * dx + dy * dy < limit * limit) {
        clash = true;
        break;
      }
    }
    if (!clash) accepted.push_back(c);
  }

  // 6. Sub-pixel refinement at full resolution. On a noisy map (background spread above 0.05 of
  // the contrast, e.g. pepe's test images) the edge crossings are taken on a smoothed copy:
  // a symmetric blur moves no edge of a disk (it only shrinks the radius by ~sigma^2 / 2R).
  cv::Mat edge_map = fn;
  double background_level = 0.0;  // of edge_map, where the binary image is background
  if (options.subpixel == SubpixelMethod::kEdgeFit) {
    std::vector<double> background;
    for (int y = 0; y < fn.rows; y += 3) {
      const float* p = fn.ptr<float>(y);
      const uchar* b = binary.ptr<uchar>(y);
      for (int x = y % 7; x < fn.cols; x += 7) {
        if (!b[x]) background.push_back(p[x]);
      }
    }
    const double centre = Median(background);
    for (double& v : background) v = std::abs(v - centre);
    const double spread = 1.4826 * Median(background);
    if (spread > 0.05) {
      const double sigma = std::min(3.0, 10.0 * spread);
      cv::GaussianBlur(fn, edge_map, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
    }
    background.clear();
    for (int y = 0; y < fn.rows; y += 3) {
      const float* p = edge_map.ptr<float>(y);
      const uchar* b = binary.ptr<uchar>(y);
      for (int x = y % 7; x < fn.cols; x += 7) {
        if (!b[x]) background.push_back(p[x]);
      }
    }
    background_level = Median(background);
  }
  std::vector<double> inside;
  for (const Candidate& c : accepted) {
    DetectedGrain g;
    g.x_px = c.x;
    g.y_px = c.y;
    g.size_class = c.size_class;
    g.radius_px = radii[c.size_class];
    g.score = c.score;
    bool touches_border = false;
    if (options.subpixel == SubpixelMethod::kEdgeFit) {
      // The grain's inside level: the median of the map over its central disk.
      inside.clear();
      const int rr = static_cast<int>(0.5 * r_min);
      for (int y = std::max(0, static_cast<int>(c.y) - rr);
           y <= std::min(fn.rows - 1, static_cast<int>(c.y) + rr); y += 2) {
        for (int x = std::max(0, static_cast<int>(c.x) - rr);
             x <= std::min(fn.cols - 1, static_cast<int>(c.x) + rr); x += 2) {
          if ((x - c.x) * (x - c.x) + (y - c.y) * (y - c.y) <= rr * rr) {
            inside.push_back(edge_map.at<float>(y, x));
          }
        }
      }
      const double inside_level = inside.empty() ? 1.0 : Median(inside);
      CircleFit fit = EdgeFit(edge_map, region, c.x, c.y, 0.7 * r_min, 1.3 * r_max + s,
                              inside_level, background_level, options.edge_rays, &touches_border);
      // Second pass with the background level measured just outside this grain (on pixels the
      // threshold calls background): unbiased under illumination gradients and vignetting.
      if (fit.ok) {
        std::vector<double> outside;
        for (int k = 0; k < 256; ++k) {
          const double phi = 2.0 * kPi * k / 256;
          for (double dr : {3.0, 4.5, 6.0}) {
            const int x = static_cast<int>(std::lround(fit.x + (fit.r + dr) * std::cos(phi)));
            const int y = static_cast<int>(std::lround(fit.y + (fit.r + dr) * std::sin(phi)));
            if (x < region.x || y < region.y || x > region.x + region.width ||
                y > region.y + region.height || binary.at<uchar>(y, x)) {
              continue;
            }
            outside.push_back(edge_map.at<float>(y, x));
          }
        }
        if (outside.size() >= 32) {
          bool border2 = false;
          const CircleFit second =
              EdgeFit(edge_map, region, fit.x, fit.y, 0.85 * fit.r, 1.15 * fit.r + 2.0,
                      inside_level, Median(outside), options.edge_rays, &border2, fit.r);
          if (second.ok && second.points >= fit.points / 2) {
            fit = second;
            touches_border = border2;
          }
        }
      }
      if (fit.ok && fit.points >= std::max(8, options.edge_rays / 8) &&
          std::hypot(fit.x - c.x, fit.y - c.y) < 0.5 * r_min) {
        g.x_px = fit.x;
        g.y_px = fit.y;
        g.radius_px = fit.r;
        g.edge_points = fit.points;
        g.fit_rms_px = fit.rms;
        size_t best = 0;
        for (size_t k = 1; k < radii.size(); ++k) {
          if (std::abs(std::log(fit.r / radii[k])) < std::abs(std::log(fit.r / radii[best])))
            best = k;
        }
        g.size_class = static_cast<int>(best);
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
    g.edge = touches_border || g.x_px - g.radius_px < region.x - 0.5 ||
             g.y_px - g.radius_px < region.y - 0.5 ||
             g.x_px + g.radius_px > region.x + region.width + 0.5 ||
             g.y_px + g.radius_px > region.y + region.height + 0.5;
    if (g.edge && options.drop_edge) continue;
    result.grains.push_back(g);
  }
  // No two refined grains may overlap by more than max_overlap of the smaller radius: of such a
  // pair (two candidates refined onto one grain, or a spurious candidate) the better score stays.
  {
    std::vector<size_t> order(result.grains.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(),
              [&](size_t a, size_t b) { return result.grains[a].score > result.grains[b].score; });
    std::vector<DetectedGrain> kept;
    for (size_t i : order) {
      const DetectedGrain& g = result.grains[i];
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
    result.grains = std::move(kept);
  }
  // Refitted edge-fit radii refine the class radii (reported); a class keeps its given or
  // estimated radius when it has no refined grain.
  result.class_radii_px = radii;
  if (options.subpixel == SubpixelMethod::kEdgeFit) {
    for (size_t k = 0; k < radii.size(); ++k) {
      std::vector<double> fitted;
      for (const DetectedGrain& g : result.grains) {
        if (g.size_class == static_cast<int>(k) && g.edge_points > 0 && !g.edge)
          fitted.push_back(g.radius_px);
      }
      if (!fitted.empty()) result.class_radii_px[k] = Median(fitted);
    }
  }
  std::sort(result.grains.begin(), result.grains.end(),
            [&](const DetectedGrain& a, const DetectedGrain& b) {
              const int ra = static_cast<int>(std::floor(a.y_px / r_min)),
                        rb = static_cast<int>(std::floor(b.y_px / r_min));
              return ra != rb ? ra < rb : a.x_px < b.x_px;
            });
  if (result.grains.empty()) result.warnings.push_back("no grains found");
  return result;
}

}  // namespace fringe
