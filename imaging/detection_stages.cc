#include "imaging/detection_stages.h"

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
#include "util/option_util.h"

namespace fringe {
namespace detection {
namespace {

constexpr double kPi = 3.14159265358979323846;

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

// Samples of a map inside `region` only.
struct RegionMap {
  const cv::Mat& map;
  const cv::Rect2d& region;
  bool Contains(double x, double y) const {
    return x >= region.x && y >= region.y && x <= region.x + region.width &&
           y <= region.y + region.height;
  }
  float operator()(double x, double y, bool* inside) const {
    if (!Contains(x, y)) {
      *inside = false;
      return 0.0f;
    }
    return Bilinear(map, x, y, inside);
  }
};

// Coverage of a disk of radius `r` (coarse px), centred in a (2 half + 1)^2 kernel.
cv::Mat DiskKernel(double r, int half) {
  cv::Mat k(2 * half + 1, 2 * half + 1, CV_32F);
  for (int y = 0; y < k.rows; ++y) {
    for (int x = 0; x < k.cols; ++x) {
      k.at<float>(y, x) = static_cast<float>(PixelCoverage(half, half, r, x, y));
    }
  }
  return k;
}

// Fraction of non-zero pixels of an 8-bit image in each s x s block (blocks past the edge count
// only their pixels inside).
cv::Mat BlockFractions(const cv::Mat& binary, int s) {
  const int w = (binary.cols + s - 1) / s, h = (binary.rows + s - 1) / s;
  cv::Mat fill = cv::Mat::zeros(h, w, CV_32F);
  const float inv = 1.0f / static_cast<float>(s * s);
  for (int y = 0; y < binary.rows; ++y) {
    const uchar* b = binary.ptr<uchar>(y);
    float* f = fill.ptr<float>(y / s);
    for (int x = 0; x < binary.cols; ++x) {
      if (b[x]) f[x / s] += inv;
    }
  }
  return fill;
}

// Block means of a float map (blocks past the edge average their pixels inside).
cv::Mat BlockMeans(const cv::Mat& map, int s) {
  if (s == 1) return map.clone();
  const int w = (map.cols + s - 1) / s, h = (map.rows + s - 1) / s;
  cv::Mat sum = cv::Mat::zeros(h, w, CV_32F), count = cv::Mat::zeros(h, w, CV_32F);
  for (int y = 0; y < map.rows; ++y) {
    const float* m = map.ptr<float>(y);
    float* o = sum.ptr<float>(y / s);
    float* c = count.ptr<float>(y / s);
    for (int x = 0; x < map.cols; ++x) {
      o[x / s] += m[x];
      c[x / s] += 1.0f;
    }
  }
  return sum / count;
}

// Convolution of one coarse map with several centred, point-symmetric kernels by DFT. The map is
// placed `pad` pixels from the top-left of a zero frame large enough that nothing wraps around,
// so the result covers `pad` pixels beyond the map on every side. The map's spectrum is computed
// once, each kernel's once per DFT size and kept (a batch over many steps of one camera never
// recomputes it).
class SpectralConvolver {
 public:
  SpectralConvolver(const cv::Mat& map, int pad)
      : rows_(map.rows + 2 * pad), cols_(map.cols + 2 * pad) {
    const int h = cv::getOptimalDFTSize(rows_ + 1), w = cv::getOptimalDFTSize(cols_ + 1);
    cv::Mat padded = cv::Mat::zeros(h, w, CV_32F);
    map.copyTo(padded(cv::Rect(pad, pad, map.cols, map.rows)));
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

// How much of a kernel around each (padded) coarse pixel lies inside the region: the normaliser
// that lets grains cut by the image edge score like whole ones. It depends only on the region
// and the kernel, so a batch over many steps of one camera computes it once.
cv::Mat ValidityWeight(const cv::Mat& valid,
                       int pad,
                       const std::string& region_key,
                       const std::string& kernel_key,
                       const cv::Mat& kernel) {
  static std::mutex mutex;
  static std::map<std::string, cv::Mat> cache;
  const std::string key = std::to_string(valid.cols) + "x" + std::to_string(valid.rows) + "/" +
                          std::to_string(pad) + "/" + region_key + "/" + kernel_key;
  {
    std::lock_guard<std::mutex> lock(mutex);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
  }
  cv::Mat padded, w;
  cv::copyMakeBorder(valid, padded, pad, pad, pad, pad, cv::BORDER_CONSTANT, 0);
  cv::filter2D(padded, w, CV_32F, kernel, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  std::lock_guard<std::mutex> lock(mutex);
  if (cache.size() >= 32) cache.clear();  // a few cameras and size classes at a time
  cache.emplace(key, w);
  return w;
}

std::string RegionKey(const cv::Mat& inside_region, int s) {
  if (inside_region.empty()) return "all";
  // The region is a rectangle (the walls) or the whole image: its bounding box names it.
  const cv::Rect box = cv::boundingRect(inside_region);
  return std::to_string(s) + ":" + std::to_string(box.x) + "," + std::to_string(box.y) + "," +
         std::to_string(box.width) + "," + std::to_string(box.height);
}

cv::Mat ValidCoarse(const cv::Mat& inside_region, cv::Size size, int s) {
  if (!inside_region.empty()) return BlockFractions(inside_region, s);
  const cv::Mat all(size, CV_8U, cv::Scalar(255));
  return BlockFractions(all, s);
}

template <typename T>
void AccumulateColours(const cv::Mat& image, int step, std::vector<cv::Vec3d>* out) {
  const int ch = image.channels();
  const double inv = 1.0 / FullScale(image);
  for (int y = 0; y < image.rows; y += step) {
    const T* p = image.ptr<T>(y);
    for (int x = (y / step) % step; x < image.cols; x += step) {
      cv::Vec3d c(p[x * ch] * inv, 0, 0);
      if (ch == 3) c = cv::Vec3d(p[3 * x] * inv, p[3 * x + 1] * inv, p[3 * x + 2] * inv);
      out->push_back(c);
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
          "FindGrains: unsupported image depth (expected 8-bit, 16-bit or float)");
  }
}

template <typename T>
void ProjectionOf(const cv::Mat& image,
                  const std::vector<double>& bg,
                  const std::vector<double>& grain,
                  cv::Mat* f) {
  const int ch = image.channels();
  const double full_scale = FullScale(image);
  double d[3] = {0, 0, 0}, norm2 = 0.0;
  for (int c = 0; c < ch; ++c) {
    d[c] = grain[c] - bg[c];
    norm2 += d[c] * d[c];
  }
  if (!(norm2 > 0.0)) norm2 = 1.0;
  float w[3] = {0, 0, 0}, offset = 0.0f;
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

// An s for the score: the largest power of two with r_min / s >= `per_radius`, at most 8.
int CoarseScaleFor(double r_min, double per_radius) {
  int s = 1;
  while (s < 8 && r_min / (2 * s) >= per_radius) s *= 2;
  return s;
}

}  // namespace

std::string ToString(Polarity polarity) {
  switch (polarity) {
    case Polarity::kAuto:
      return "auto";
    case Polarity::kGrainDarker:
      return "dark";
    case Polarity::kGrainBrighter:
      return "bright";
  }
  return "auto";
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  return v[mid];
}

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

ColourClasses SplitColourClasses(const cv::Mat& image, int max_samples) {
  const int step = std::max(1, static_cast<int>(std::sqrt(static_cast<double>(image.total()) /
                                                          std::max(1, max_samples))));
  std::vector<cv::Vec3d> colours;
  WithDepth(image, [&](auto t) { AccumulateColours<decltype(t)>(image, step, &colours); });
  const int ch = image.channels();
  ColourClasses out;
  out.low.assign(ch, 0.0);
  out.high.assign(ch, 0.0);
  if (colours.empty()) return out;
  // First principal axis of the colours (gray: the intensity itself).
  cv::Vec3d mean(0, 0, 0);
  for (const auto& c : colours) mean += c;
  mean /= static_cast<double>(colours.size());
  cv::Vec3d axis(1, 0, 0);
  if (ch == 3) {
    cv::Matx33d cov = cv::Matx33d::zeros();
    for (const auto& c : colours) {
      const cv::Vec3d d = c - mean;
      cov += d * d.t();
    }
    cv::Mat values, vectors;
    cv::eigen(cv::Mat(cov), values, vectors);
    axis = cv::Vec3d(vectors.at<double>(0, 0), vectors.at<double>(0, 1), vectors.at<double>(0, 2));
  }
  cv::Mat projected(1, static_cast<int>(colours.size()), CV_32F);
  for (size_t i = 0; i < colours.size(); ++i) {
    projected.at<float>(0, static_cast<int>(i)) = static_cast<float>((colours[i] - mean).dot(axis));
  }
  const OtsuSplit split = Otsu(projected);
  cv::Vec3d low(0, 0, 0), high(0, 0, 0);
  double nl = 0, nh = 0;
  for (size_t i = 0; i < colours.size(); ++i) {
    if (projected.at<float>(0, static_cast<int>(i)) > split.threshold) {
      high += colours[i];
      nh += 1;
    } else {
      low += colours[i];
      nl += 1;
    }
  }
  if (nl > 0) low /= nl;
  if (nh > 0) high /= nh;
  // "low" is the darker class (the axis's sign is arbitrary).
  if (cv::sum(cv::Mat(low))[0] > cv::sum(cv::Mat(high))[0]) std::swap(low, high);
  for (int c = 0; c < ch; ++c) {
    out.low[c] = low[c];
    out.high[c] = high[c];
  }
  out.separation = nl > 0 && nh > 0 ? cv::norm(high - low) : 0.0;  // one class: no contrast
  return out;
}

double PixelNoiseSigma(const cv::Mat& image) {
  // Straight from the input's depth on a subsample of ~2e5 pixel pairs: no full-frame copy.
  std::vector<double> d;
  const int ch = image.channels();
  const double inv = 1.0 / FullScale(image);
  const int step = std::max(1, static_cast<int>(std::sqrt(image.total() / 2e5)));
  WithDepth(image, [&](auto t) {
    using T = decltype(t);
    for (int y = 0; y < image.rows; y += step) {
      const T* p = image.ptr<T>(y);
      for (int x = (y / step) % step; x + 1 < image.cols; x += step) {
        d.push_back(std::abs(static_cast<double>(p[(x + 1) * ch]) - p[x * ch]) * inv);
      }
    }
  });
  return 1.4826 * Median(d) / std::sqrt(2.0);
}

cv::Mat ProjectionMap(const cv::Mat& image,
                      const std::vector<double>& background,
                      const std::vector<double>& grain) {
  if (static_cast<int>(background.size()) != image.channels() ||
      static_cast<int>(grain.size()) != image.channels()) {
    throw std::invalid_argument("ProjectionMap: colours do not match the image's channels");
  }
  cv::Mat f = AllocateImage(image.rows, image.cols, CV_32F);
  WithDepth(image, [&](auto t) { ProjectionOf<decltype(t)>(image, background, grain, &f); });
  return f;
}

cv::Mat Binarize(const cv::Mat& map,
                 double level,
                 bool adaptive,
                 double window_radius_px,
                 const cv::Mat& inside_region) {
  cv::Mat b;
  if (adaptive && window_radius_px > 0.0) {
    const int block = 2 * static_cast<int>(4.0 * window_radius_px) + 1;
    cv::Mat local;
    cv::blur(map, local, cv::Size(block, block), cv::Point(-1, -1), cv::BORDER_REFLECT);
    cv::max(local, 0.2, local);
    cv::min(local, 0.8, local);
    b = map > local;
  } else {
    b = map > level;
  }
  if (!inside_region.empty()) b &= inside_region;
  return b;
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

std::vector<ScoreMap> DiskScores(const cv::Mat& binary,
                                 const cv::Mat& inside_region,
                                 const std::vector<double>& radii,
                                 int s,
                                 double ring_width,
                                 double min_inside) {
  const cv::Mat coarse = BlockFractions(binary, s);
  const cv::Mat valid = ValidCoarse(inside_region, binary.size(), s);
  const std::string region_key = RegionKey(inside_region, s);
  const int pad = static_cast<int>(std::ceil(radii.back() / s * (1.0 + ring_width) + 0.5)) + 1;
  const SpectralConvolver convolver(coarse, pad);
  std::vector<ScoreMap> out;
  for (double radius : radii) {
    const double rho = radius / s, rho_out = rho * (1.0 + ring_width) + 0.5;
    const int half = static_cast<int>(std::ceil(rho_out)) + 1;
    const cv::Mat disk = DiskKernel(rho, half);
    const cv::Mat ring = DiskKernel(rho_out, half) - disk;
    const std::string key = FormatValue(rho) + "/" + FormatValue(rho_out);
    const cv::Mat disk_fill = convolver.Convolve(disk, "disk/" + key);
    const cv::Mat ring_fill = convolver.Convolve(ring, "ring/" + key);
    const cv::Mat disk_norm = ValidityWeight(valid, pad, region_key, "disk/" + key, disk);
    const cv::Mat ring_norm = ValidityWeight(valid, pad, region_key, "ring/" + key, ring);
    const double disk_area = cv::sum(disk)[0], ring_area = cv::sum(ring)[0];
    ScoreMap m;
    m.scale = s;
    m.pad = pad;
    m.score.create(disk_fill.size(), CV_32F);
    for (int y = 0; y < m.score.rows; ++y) {
      for (int x = 0; x < m.score.cols; ++x) {
        const float dn = disk_norm.at<float>(y, x), rn = ring_norm.at<float>(y, x);
        m.score.at<float>(y, x) =
            dn < min_inside * disk_area || rn < 0.25 * ring_area
                ? -1.0f
                : disk_fill.at<float>(y, x) / dn - ring_fill.at<float>(y, x) / rn;
      }
    }
    out.push_back(std::move(m));
  }
  return out;
}

std::vector<ScoreMap> RimScores(const cv::Mat& gray,
                                const cv::Mat& inside_region,
                                const std::vector<double>& radii,
                                int s) {
  // Gradient of the lightly smoothed image; its noise level from the median magnitude.
  cv::Mat smooth, gx, gy;
  cv::GaussianBlur(gray, smooth, cv::Size(0, 0), 1.0, 1.0, cv::BORDER_REFLECT);
  cv::Sobel(smooth, gx, CV_32F, 1, 0, 3, 0.125, 0, cv::BORDER_REFLECT);
  cv::Sobel(smooth, gy, CV_32F, 0, 1, 3, 0.125, 0, cv::BORDER_REFLECT);
  cv::Mat m2 = gx.mul(gx) + gy.mul(gy);
  std::vector<double> sample;
  for (int y = 0; y < m2.rows; y += 7) {
    const float* p = m2.ptr<float>(y);
    for (int x = y % 5; x < m2.cols; x += 5) sample.push_back(p[x]);
  }
  // A gradient 3x the typical one (most pixels are flat) counts fully; floor 0.004 / px.
  const double g0_2 = std::max(9.0 * Median(sample), 1.6e-5);
  cv::Mat a(gray.size(), CV_32F), b(gray.size(), CV_32F);
  for (int y = 0; y < gray.rows; ++y) {
    const float* px = gx.ptr<float>(y);
    const float* py = gy.ptr<float>(y);
    const float* pm = m2.ptr<float>(y);
    const uchar* in = inside_region.empty() ? nullptr : inside_region.ptr<uchar>(y);
    float* pa = a.ptr<float>(y);
    float* pb = b.ptr<float>(y);
    for (int x = 0; x < gray.cols; ++x) {
      const float w = (in && !in[x]) ? 0.0f : pm[x] / (pm[x] + static_cast<float>(g0_2));
      const float inv = pm[x] > 0.0f ? 1.0f / pm[x] : 0.0f;
      pa[x] = w * (px[x] * px[x] - py[x] * py[x]) * inv;  // w cos 2 psi
      pb[x] = w * 2.0f * px[x] * py[x] * inv;             // w sin 2 psi
    }
  }
  const cv::Mat ca = BlockMeans(a, s), cb = BlockMeans(b, s);
  const cv::Mat valid = ValidCoarse(inside_region, gray.size(), s);
  const std::string region_key = RegionKey(inside_region, s);
  const int pad = static_cast<int>(std::ceil(radii.back() / s * 1.1)) + 2;
  const SpectralConvolver conv_a(ca, pad), conv_b(cb, pad);
  std::vector<ScoreMap> out;
  for (double radius : radii) {
    // A thin ring from 0.88 r to 1.04 r (at least a coarse pixel wide): a rim's two edges and a
    // blurred disk edge fall inside it.
    const double rho = radius / s;
    const double r_in = std::max(0.0, std::min(0.88 * rho, rho - 0.75)),
                 r_out = std::max(1.04 * rho, rho + 0.5);
    const int half = static_cast<int>(std::ceil(r_out)) + 1;
    const cv::Mat ring = DiskKernel(r_out, half) - DiskKernel(r_in, half);
    cv::Mat kc = ring.clone(), ks = ring.clone();
    for (int y = 0; y < ring.rows; ++y) {
      for (int x = 0; x < ring.cols; ++x) {
        const double phi = std::atan2(y - half, x - half);
        kc.at<float>(y, x) *= static_cast<float>(std::cos(2 * phi));
        ks.at<float>(y, x) *= static_cast<float>(std::sin(2 * phi));
      }
    }
    const std::string key = FormatValue(r_in) + "/" + FormatValue(r_out);
    const cv::Mat sa = conv_a.Convolve(kc, "rimc/" + key);
    const cv::Mat sb = conv_b.Convolve(ks, "rims/" + key);
    const cv::Mat norm = ValidityWeight(valid, pad, region_key, "rim/" + key, ring);
    const double area = cv::sum(ring)[0];
    ScoreMap m;
    m.scale = s;
    m.pad = pad;
    m.score.create(sa.size(), CV_32F);
    for (int y = 0; y < m.score.rows; ++y) {
      for (int x = 0; x < m.score.cols; ++x) {
        const float n = norm.at<float>(y, x);
        m.score.at<float>(y, x) =
            n < 0.4 * area ? -1.0f : (sa.at<float>(y, x) + sb.at<float>(y, x)) / n;
      }
    }
    out.push_back(std::move(m));
  }
  return out;
}

std::vector<Candidate> PickPeaks(const std::vector<ScoreMap>& scores,
                                 const std::vector<double>& radii,
                                 double min_score,
                                 double max_overlap) {
  std::vector<Candidate> candidates;
  for (size_t c = 0; c < scores.size(); ++c) {
    const cv::Mat& score = scores[c].score;
    cv::Mat dilated;
    cv::dilate(score, dilated, cv::Mat());
    for (int y = 0; y < score.rows; ++y) {
      for (int x = 0; x < score.cols; ++x) {
        const float v = score.at<float>(y, x);
        if (v < min_score || v < dilated.at<float>(y, x)) continue;
        double dx = 0.0, dy = 0.0;
        if (x > 0 && y > 0 && x + 1 < score.cols && y + 1 < score.rows) {
          const float l = score.at<float>(y, x - 1), r = score.at<float>(y, x + 1);
          const float u = score.at<float>(y - 1, x), d = score.at<float>(y + 1, x);
          const double cx = l - 2.0 * v + r, cy = u - 2.0 * v + d;
          if (cx < 0) dx = std::clamp(0.5 * (l - r) / cx, -0.5, 0.5);
          if (cy < 0) dy = std::clamp(0.5 * (u - d) / cy, -0.5, 0.5);
        }
        const cv::Point2d p = scores[c].FullResolution(x + dx, y + dy);
        candidates.push_back({p.x, p.y, static_cast<int>(c), v});
      }
    }
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  std::vector<Candidate> accepted;
  const int s = scores.empty() ? 1 : scores.front().scale;
  for (const Candidate& c : candidates) {
    const double rc = radii[c.size_class];
    bool clash = false;
    for (const Candidate& a : accepted) {
      const double ra = radii[a.size_class];
      // Coarse positions are good to about a coarse pixel: allow that much more here.
      const double limit = rc + ra - max_overlap * std::min(rc, ra) - s;
      const double dx = c.x - a.x, dy = c.y - a.y;
      if (dx * dx + dy * dy < limit * limit) {
        clash = true;
        break;
      }
    }
    if (!clash) accepted.push_back(c);
  }
  return accepted;
}

CircleFit FitCircle(std::vector<cv::Point2d> pts, double fixed_radius) {
  CircleFit fit;
  const bool fixed = fixed_radius > 0.0;
  for (int round = 0; round < 3; ++round) {
    if (pts.size() < (fixed ? 4u : 6u)) return fit;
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
    if (fixed) {
      // Start from the algebraic centre moved so that the mean distance is the fixed radius
      // (on a short arc the algebraic radius is poorly determined, its direction is not).
      const double scale = r > 1e-9 ? fixed_radius / r : 1.0;
      if (r > 1e-9 && std::abs(std::log(scale)) > 0.3) {
        cx *= scale;
        cy *= scale;
      }
      r = fixed_radius;
    }
    const int unknowns = fixed ? 2 : 3;
    for (int it = 0; it < 10; ++it) {  // Gauss-Newton on sum (|p - c| - r)^2
      double jtj[3][3] = {{0}}, jtr[3] = {0};
      for (const auto& p : pts) {
        const double dx = p.x - mx - cx, dy = p.y - my - cy, d = std::hypot(dx, dy);
        if (d < 1e-9) continue;
        const double res = d - r;
        const double j[3] = {-dx / d, -dy / d, -1.0};
        for (int i = 0; i < unknowns; ++i) {
          jtr[i] += j[i] * res;
          for (int k = 0; k < unknowns; ++k) jtj[i][k] += j[i] * j[k];
        }
      }
      cv::Vec3d step(0, 0, 0);
      if (fixed) {
        cv::Matx22d m(jtj[0][0], jtj[0][1], jtj[1][0], jtj[1][1]);
        cv::Vec2d s2;
        if (!cv::solve(m, cv::Vec2d(-jtr[0], -jtr[1]), s2, cv::DECOMP_SVD)) break;
        step = cv::Vec3d(s2[0], s2[1], 0.0);
      } else {
        cv::Matx33d m(jtj[0][0], jtj[0][1], jtj[0][2], jtj[1][0], jtj[1][1], jtj[1][2], jtj[2][0],
                      jtj[2][1], jtj[2][2]);
        if (!cv::solve(m, cv::Vec3d(-jtr[0], -jtr[1], -jtr[2]), step, cv::DECOMP_SVD)) break;
      }
      cx += step[0];
      cy += step[1];
      r += step[2];
      if (std::abs(step[0]) + std::abs(step[1]) + std::abs(step[2]) < 1e-7) break;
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
           std::isfinite(cx + cy + r) && r > 0.0};
    if (kept.size() == pts.size()) break;
    pts = std::move(kept);
  }
  return fit;
}

std::vector<cv::Point2d> EdgePoints(const cv::Mat& image_map,
                                    const cv::Rect2d& region,
                                    double cx,
                                    double cy,
                                    const EdgeScan& scan,
                                    bool* cut) {
  const RegionMap fn{image_map, region};
  const double global_level = 0.5 * (scan.inside_level + scan.background_level);
  std::vector<cv::Point2d> points;
  constexpr double kCoarseStep = 1.0, kFineStep = 0.25, kTangential = 0.75;
  for (int k = 0; k < scan.rays; ++k) {
    const double phi = 2.0 * kPi * k / scan.rays;
    const double ux = std::cos(phi), uy = std::sin(phi);
    bool inside = true;
    double level = global_level;
    if (scan.level_radius > 0.0) {
      // This ray's own plateaus, 3 to 6 px either side of the previous fit's edge (12 samples
      // each): the level follows an illumination gain that changes across the grain. A ray whose
      // outside is not clearly background (a neighbour near a contact) is skipped.
      float in_sum = 0.0f, out_sum = 0.0f;
      bool ok = true;
      const double lr = scan.level_radius;
      for (double dr : {3.0, 4.0, 5.0, 6.0}) {
        for (double t : {-kTangential, 0.0, kTangential}) {
          in_sum += fn(cx + (lr - dr) * ux - t * uy, cy + (lr - dr) * uy + t * ux, &ok);
          out_sum += fn(cx + (lr + dr) * ux - t * uy, cy + (lr + dr) * uy + t * ux, &ok);
        }
      }
      const double in = in_sum / 12.0, out = out_sum / 12.0;
      if (!ok) {
        *cut = true;
        continue;
      }
      if (out > scan.background_level + 0.2 * (scan.inside_level - scan.background_level)) {
        continue;
      }
      // Half-way between this ray's inside and the grain's background (the median just outside
      // it): a per-ray outside would be raised by a neighbour across a narrow gap and pull the
      // edge inwards (0.7 px at phi 0.85).
      level = 0.5 * (in + scan.background_level);
    }
    // Coarse scan: the first fall below the level that stays below for 2 px. A ray that starts
    // outside the region (a centre beyond the image edge) starts where it enters it, and only
    // if it enters inside the grain.
    double r = scan.r_lo;
    float prev = fn(cx + r * ux, cy + r * uy, &inside);
    if (!inside) {
      *cut = true;
      while (!inside && r < scan.r_hi) {
        r += kCoarseStep;
        inside = true;
        prev = fn(cx + r * ux, cy + r * uy, &inside);
      }
      if (!inside || prev < level) continue;
    }
    double found = -1.0;
    for (r += kCoarseStep; r <= scan.r_hi; r += kCoarseStep) {
      const float v = fn(cx + r * ux, cy + r * uy, &inside);
      if (!inside) {
        *cut = true;
        break;
      }
      if (prev >= level && v < level) {
        bool in2 = true;
        const float after = 0.5f * (fn(cx + (r + 1) * ux, cy + (r + 1) * uy, &in2) +
                                    fn(cx + (r + 2) * ux, cy + (r + 2) * uy, &in2));
        if (in2 && after < level) {
          found = r;
          break;
        }
      }
      prev = v;
    }
    if (found < 0.0) continue;
    // Fine scan over +-1.5 px, averaging three samples across the ray.
    auto sample = [&](double rr, bool* ok) {
      float s = 0.0f;
      for (double t : {-kTangential, 0.0, kTangential}) {
        s += fn(cx + rr * ux - t * uy, cy + rr * uy + t * ux, ok);
      }
      return s / 3.0f;
    };
    bool ok = true;
    double edge = -1.0;
    float a = sample(found - 1.5, &ok);
    for (double rr = found - 1.5 + kFineStep; rr <= found + 1.5 && ok; rr += kFineStep) {
      const float b = sample(rr, &ok);
      if (a >= level && b < level) {
        edge = rr - kFineStep + kFineStep * (a - level) / (a - b);
        break;
      }
      a = b;
    }
    if (!ok) {
      *cut = true;
      continue;
    }
    if (edge > 0.0) points.emplace_back(cx + edge * ux, cy + edge * uy);
  }
  return points;
}

namespace {

// Radial profiles of a smoothed gray image along `rays` rays from (cx, cy), from 0.8 r to 1.2 r
// in 0.5 px steps, each sample the mean of three across the ray; a ray that leaves the region
// is unusable. value[k][i + 1] is the value at the radius of deriv[k][i].
struct RayProfiles {
  static constexpr double kStep = 0.5, kTangential = 0.75;
  double r0 = 0.0;
  int n = 0;
  std::vector<std::vector<float>> value, deriv;
  std::vector<bool> usable;
  int used = 0;

  RayProfiles(const cv::Mat& gray,
              const cv::Rect2d& region,
              double cx,
              double cy,
              double radius,
              int rays,
              bool* cut)
      : r0(0.8 * radius),
        n(static_cast<int>(0.4 * radius / kStep) + 1),
        value(rays, std::vector<float>(n + 2, 0.0f)),
        deriv(rays, std::vector<float>(n, 0.0f)),
        usable(rays, true) {
    const RegionMap fn{gray, region};
    for (int k = 0; k < rays; ++k) {
      const double phi = 2.0 * kPi * k / rays;
      const double ux = std::cos(phi), uy = std::sin(phi);
      std::vector<float>& p = value[k];
      bool ok = true;
      for (int i = 0; i < n + 2 && ok; ++i) {
        const double rr = r0 + (i - 1) * kStep;
        float s = 0.0f;
        for (double t : {-kTangential, 0.0, kTangential}) {
          s += fn(cx + rr * ux - t * uy, cy + rr * uy + t * ux, &ok);
        }
        p[i] = s / 3.0f;
      }
      if (!ok) {
        usable[k] = false;
        *cut = true;
        continue;
      }
      ++used;
      for (int i = 0; i < n; ++i) deriv[k][i] = (p[i + 2] - p[i]) / (2.0f * kStep);
    }
  }
  double Radius(double i) const { return r0 + i * kStep; }
  // Median over the usable rays of f[k][i].
  double MedianOverRays(const std::vector<std::vector<float>>& f, int i) const {
    std::vector<double> v;
    for (size_t k = 0; k < f.size(); ++k) {
      if (usable[k]) v.push_back(f[k][i]);
    }
    return Median(v);
  }
  std::vector<double> MedianDerivative() const {
    std::vector<double> m(n);
    for (int i = 0; i < n; ++i) m[i] = MedianOverRays(deriv, i);
    return m;
  }
};

// The outermost local extremum of `m` (of sign `sign`, when non-zero) at least `floor`, or when
// `floor` is 0 at least half the largest; -1 if none.
int OutermostStrongExtremum(const std::vector<double>& m, int sign, double floor) {
  double peak = 0.0;
  for (double v : m) peak = std::max(peak, sign == 0 ? std::abs(v) : sign * v);
  if (!(peak > 0.0)) return -1;
  const double need = floor > 0.0 ? std::min(floor, peak) : 0.5 * peak;
  const int n = static_cast<int>(m.size());
  for (int i = n - 2; i >= 1; --i) {
    const double v = sign == 0 ? std::abs(m[i]) : sign * m[i];
    const double l = sign == 0 ? std::abs(m[i - 1]) : sign * m[i - 1];
    const double r = sign == 0 ? std::abs(m[i + 1]) : sign * m[i + 1];
    if (v >= need && v >= l && v >= r) return i;
  }
  return -1;
}

}  // namespace

RimModel MeasureRimModel(const cv::Mat& gray,
                         const cv::Rect2d& region,
                         const std::vector<Circle>& circles,
                         const std::vector<Circle>& all_grains,
                         int rays) {
  RimModel model;
  // Per circle, its median profile over the rays: the level 1 px inside its edge, and the
  // derivative there (the strongest within 1 px of r).
  std::vector<double> rim, step;
  for (const Circle& c : circles) {
    bool cut = false;
    const RayProfiles p(gray, region, c.x, c.y, c.r, rays, &cut);
    if (p.used < rays / 2) continue;
    const int at = static_cast<int>(std::lround((c.r - p.r0) / RayProfiles::kStep));
    if (at < 2 || at + 2 >= p.n) continue;
    rim.push_back(p.MedianOverRays(p.value, at + 1 - 2));
    const std::vector<double> m = p.MedianDerivative();
    double lo = m[at], hi = m[at];
    for (int i = at - 2; i <= at + 2; ++i) {
      lo = std::min(lo, m[i]);
      hi = std::max(hi, m[i]);
    }
    step.push_back(std::abs(lo) > std::abs(hi) ? lo : hi);
  }
  // The gaps' level: the median of the pixels more than 1.05 r (and 2 px) from every grain.
  const RegionMap fn{gray, region};
  cv::Mat covered(gray.size(), CV_8U, cv::Scalar(0));
  for (const Circle& c : all_grains) {
    cv::circle(
        covered, cv::Point(static_cast<int>(std::lround(c.x)), static_cast<int>(std::lround(c.y))),
        static_cast<int>(std::ceil(std::max(1.05 * c.r, c.r + 2.0))), cv::Scalar(255), cv::FILLED);
  }
  std::vector<double> gap;
  for (int y = 0; y < gray.rows; y += 2) {
    const uchar* cov = covered.ptr<uchar>(y);
    const float* g = gray.ptr<float>(y);
    for (int x = y % 4 / 2; x < gray.cols; x += 2) {
      if (!cov[x] && fn.Contains(x, y)) gap.push_back(g[x]);
    }
  }
  if (rim.size() < 8 || gap.size() < 64) return model;
  model.rim_level = Median(rim);
  model.gap_level = Median(gap);
  if (model.rim_level == model.gap_level) return model;
  model.sign = model.gap_level > model.rim_level ? 1 : -1;
  // The typical edge: the median step of that sign (circles whose edge steps the other way, or
  // not at all, count as 0).
  for (double& v : step) v = std::max(0.0, model.sign * v);
  model.edge_strength = Median(step);
  return model;
}

std::vector<cv::Point2d> RimPoints(const cv::Mat& gray,
                                   const cv::Rect2d& region,
                                   double cx,
                                   double cy,
                                   double radius,
                                   int rays,
                                   double pixel_noise,
                                   const RimModel& model,
                                   bool* cut) {
  const RayProfiles p(gray, region, cx, cy, radius, rays, cut);
  if (p.used < 8) return {};
  const int n = p.n;
  // The derivative's noise: for white pixel noise sigma, smoothed by the caller's 1 px Gaussian,
  // sampled bilinearly 0.5 px either side and averaged across the ray, about 0.17 sigma. An
  // edge must stand 4 of it above zero. The smoothed values themselves: about 0.2 sigma.
  const double noise = 0.17 * pixel_noise;
  // An edge on a ray belongs to the rim when it steps the rim's way and the level 1 px inside it
  // is the rim's: the inner boundary of a rim over a bright fringe is a stronger edge of the same
  // sign, but with the fringe inside it.
  constexpr int kLevelOffset = 2;  // samples, 1 px
  int best = -1;                   // where the edge is expected, a sample index
  double sign = 0.0, rim_level = 0.0, outside_level = 0.0, min_edge = 0.0;
  if (model.sign != 0 && model.edge_strength > 0.0) {
    // The frame's model: its sign and levels, the edge at the given radius. A grain's own median
    // profile is no guide when fringes fill it: their bright interior runs into the rim.
    best = static_cast<int>(std::lround((radius - p.r0) / RayProfiles::kStep));
    sign = model.sign;
    rim_level = model.rim_level;
    outside_level = model.gap_level;
    min_edge = std::max(0.3 * model.edge_strength, 4.0 * noise);
  } else {
    // The grain's median derivative profile: its outermost strong extremum is the rim's outer
    // boundary, the disk edge. The levels 1 px either side of each ray's strongest edge of that
    // sign near it, medians over the rays (a fringe or a neighbour changes them on a few rays
    // only; an off-centre start moves the edge along the rays, not the levels).
    const std::vector<double> mean = p.MedianDerivative();
    best = OutermostStrongExtremum(mean, 0, 0.0);
    if (best < 0) return {};
    sign = mean[best] > 0 ? 1.0 : -1.0;
    const int window = std::max(6, static_cast<int>(0.1 * radius / RayProfiles::kStep));
    std::vector<double> in, out;
    for (size_t k = 0; k < p.deriv.size(); ++k) {
      if (!p.usable[k]) continue;
      int arg = -1;
      for (int i = std::max(1, best - window); i <= std::min(n - 2, best + window); ++i) {
        if (arg < 0 || sign * p.deriv[k][i] > sign * p.deriv[k][arg]) arg = i;
      }
      in.push_back(p.value[k][std::max(0, arg + 1 - kLevelOffset)]);
      out.push_back(p.value[k][std::min(n + 1, arg + 1 + kLevelOffset)]);
    }
    rim_level = Median(in);
    outside_level = Median(out);
    min_edge = std::max(0.3 * std::abs(mean[best]), 4.0 * noise);
  }
  const double level_tol = 0.5 * std::abs(rim_level - outside_level) + 3.0 * 0.2 * pixel_noise;
  // Under uneven light a rim's level follows the light: dimmer than the frame's rim where the
  // light is weak, brighter where it is strong. Such an edge still belongs to the rim when the
  // gap's level lies just outside it (2 px out, past the blurred edge). A dimmer one is then
  // taken like a rim of the frame's level (a fringe inside is brighter than the rim, not
  // dimmer); a brighter one only when no edge of the rim's sign lies further out on the ray, as
  // the inner boundary of a rim over a bright fringe always has the rim's own boundary there.
  constexpr int kGapOffset = 4;  // samples, 2 px
  const double contrast = std::abs(rim_level - outside_level);
  const double gap_tol = 0.3 * contrast + 3.0 * 0.2 * pixel_noise;
  // +-10 % of the radius, at least +-3 px: the coarse centre's error (a coarse pixel or two).
  const int window = std::max(6, static_cast<int>(0.1 * radius / RayProfiles::kStep));
  std::vector<cv::Point2d> points;
  for (size_t k = 0; k < p.deriv.size(); ++k) {
    if (!p.usable[k]) continue;
    const std::vector<float>& d = p.deriv[k];
    const std::vector<float>& value = p.value[k];
    // Of the edges of the rim's sign and level on this ray, the one nearest the grain's edge.
    int arg = -1, outermost = -1, bright = -1;
    for (int i = std::max(1, best - window); i <= std::min(n - 2, best + window); ++i) {
      const double v = sign * d[i];
      if (v < min_edge || v < sign * d[i - 1] || v < sign * d[i + 1]) continue;
      outermost = i;
      const double inside = value[std::max(0, i + 1 - kLevelOffset)];
      const double outside = value[std::min(n + 1, i + 1 + kGapOffset)];
      // Signed heights above the gap, in the rim's direction.
      const double above_gap = (inside - outside_level) * (rim_level - outside_level);
      const bool gap_outside = std::abs(outside - outside_level) <= gap_tol;
      const bool rim_like = std::abs(inside - rim_level) <= level_tol;
      const bool dimmer = gap_outside && above_gap > 0.0 && above_gap < contrast * contrast;
      if (gap_outside && !rim_like && above_gap > contrast * contrast) bright = i;
      if (!rim_like && !dimmer) continue;
      if (arg < 0 || std::abs(i - best) < std::abs(arg - best) ||
          (std::abs(i - best) == std::abs(arg - best) && v > sign * d[arg]))
        arg = i;
    }
    if (bright >= 0 && bright == outermost &&
        (arg < 0 || std::abs(bright - best) < std::abs(arg - best)))
      arg = bright;
    if (arg < 1) continue;
    const double l = sign * d[arg - 1], c = sign * d[arg], r = sign * d[arg + 1];
    const double curv = l - 2 * c + r;
    const double off = curv < 0 ? std::clamp(0.5 * (l - r) / curv, -0.5, 0.5) : 0.0;
    const double rr = p.Radius(arg + off);
    const double phi = 2.0 * kPi * static_cast<double>(k) / static_cast<double>(p.deriv.size());
    points.emplace_back(cx + rr * std::cos(phi), cy + rr * std::sin(phi));
  }
  return points;
}

double VisibleRimFraction(double cx, double cy, double r, const cv::Rect2d& region) {
  constexpr int kSamples = 720;
  int inside = 0;
  for (int k = 0; k < kSamples; ++k) {
    const double phi = 2.0 * kPi * (k + 0.5) / kSamples;
    const double x = cx + r * std::cos(phi), y = cy + r * std::sin(phi);
    inside += x >= region.x - 0.5 && y >= region.y - 0.5 && x <= region.x + region.width + 0.5 &&
              y <= region.y + region.height + 0.5;
  }
  return static_cast<double>(inside) / kSamples;
}

void ExplainedAndPurity(const cv::Mat& binary,
                        const cv::Mat& inside_region,
                        const std::vector<Circle>& circles,
                        double* explained,
                        double* purity) {
  // On a copy reduced to about 1 MP: the shares change by well under 1 % for grains of 8 px
  // and more at that level.
  const int f = std::max(1, static_cast<int>(std::sqrt(binary.total() / 1e6)));
  cv::Mat b = binary, in = inside_region;
  if (f > 1) {  // a regular subsample: reads only the pixels it keeps
    cv::resize(binary, b, cv::Size(binary.cols / f, binary.rows / f), 0, 0, cv::INTER_NEAREST);
    if (!inside_region.empty()) {
      cv::resize(inside_region, in, b.size(), 0, 0, cv::INTER_NEAREST);
    }
  }
  cv::Mat disks = cv::Mat::zeros(b.size(), CV_8U);
  constexpr int kShift = 4;
  for (const Circle& c : circles) {
    const double x = (c.x + 0.5) / f - 0.5, y = (c.y + 0.5) / f - 0.5;
    cv::circle(disks, cv::Point(cvRound(x * (1 << kShift)), cvRound(y * (1 << kShift))),
               cvRound(c.r / f * (1 << kShift)), cv::Scalar(255), cv::FILLED, cv::LINE_8, kShift);
  }
  if (!in.empty()) disks &= in;
  const double grain = cv::countNonZero(b), disk = cv::countNonZero(disks);
  const double both = cv::countNonZero(b & disks);
  *explained = grain > 0 ? both / grain : 0.0;
  *purity = disk > 0 ? both / disk : 0.0;
}

DiskEvidence MeasureDiskEvidence(const cv::Mat& binary, const std::vector<double>& given_radii) {
  DiskEvidence e;
  const int f = std::max(1, static_cast<int>(std::sqrt(binary.total() / 0.3e6)));
  cv::Mat small = binary;
  if (f > 1) {
    cv::resize(binary, small, cv::Size(binary.cols / f, binary.rows / f), 0, 0, cv::INTER_AREA);
    small = small > 127;
  }
  std::vector<double> radii;
  for (double r : given_radii) radii.push_back(r / f);
  if (radii.empty()) {
    radii = EstimateRadii(small, cv::Rect2d(0, 0, small.cols - 1.0, small.rows - 1.0),
                          0.25 * std::min(small.cols, small.rows));
  }
  if (radii.empty() || radii.front() < 2.0) return e;
  const int s = CoarseScaleFor(radii.front(), 6.0);
  const std::vector<ScoreMap> scores = DiskScores(small, cv::Mat(), radii, s, 0.2, 0.5);
  const std::vector<Candidate> peaks = PickPeaks(scores, radii, 0.3, 0.15);
  std::vector<Circle> circles;
  for (const Candidate& c : peaks) circles.push_back({c.x, c.y, radii[c.size_class]});
  ExplainedAndPurity(small, cv::Mat(), circles, &e.explained, &e.purity);
  e.disks = static_cast<int>(circles.size());
  for (double r : radii) e.radii_px.push_back(r * f);
  return e;
}

}  // namespace detection
}  // namespace fringe
