#include "imaging/grain_g2.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "imaging/image_buffer.h"
#include "imaging/image_io.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

// sigma of a normal variable over the median of its absolute value, 1 / Phi^-1(3/4).
constexpr double kMadToSigma = 1.482602218505602;
// Immerkaer's mask has sum of squared weights 36: its residual of white noise has std 6 sigma.
constexpr double kImmerkaerStd = 6.0;
// Sobel/8 gradient^2 of white noise has mean NoiseBiasFactor(kSobel) sigma^2 = 3/8 sigma^2.
constexpr double kSobelNoiseG2 = 0.375;
// Smooth pixels have a Sobel/8 gradient^2 below this multiple of that mean (4x the noise's RMS
// gradient: a noise-only pixel fails with probability e^-16). The selection cannot bias the
// residual (see the header), so the bound only trades samples against fringe structure; 1 and 16
// gave the same estimates on rendered packings, 16 with 5x the samples.
constexpr double kGradientRatio = 16.0;
// The estimator keeps 3 x 3 means at least this many sigma from 0 and from saturation.
constexpr double kClipMarginSigma = 3.0;
constexpr int kMaxNoiseIterations = 10;
constexpr double kNoiseConvergence = 1e-3;  // relative change of sigma that ends the iteration
constexpr size_t kMinNoiseSamples = 100;    // a selection smaller than this keeps the last sigma

[[noreturn]] void Fail(const std::string& field,
                       const std::string& value,
                       const std::string& bound) {
  ThrowOptionError("G2Options", field, value, bound);
}

void CheckImage(const cv::Mat& image, const char* who) {
  if (image.empty()) throw std::invalid_argument(std::string(who) + ": the image is empty");
  if (image.channels() != 1) {
    throw std::invalid_argument(std::string(who) + ": the image has " +
                                std::to_string(image.channels()) +
                                " channels: expected a gray image (select one channel, e.g. "
                                "\"frame.tiff:green\")");
  }
  const int depth = image.depth();
  if (depth != CV_8U && depth != CV_16U && depth != CV_32F) {
    throw std::invalid_argument(std::string(who) + ": unsupported image type " +
                                cv::typeToString(image.type()) +
                                ": expected 8-bit, 16-bit or 32-bit float gray");
  }
}

// Rows of an image as floats in [0, 1] (divided by the full scale, so that full scale is exactly
// 1.0f). Float images are read in place; integer rows are converted into a ring of three buffers,
// the least recently used one being replaced, so a 3-row stencil moving down converts each row
// once.
class UnitRows {
 public:
  explicit UnitRows(const cv::Mat& image) : image_(image) {}

  // Columns [x0, x0 + n) of row y; valid until three other rows have been fetched.
  const float* Get(int y, int x0, int n) {
    if (image_.depth() == CV_32F) return image_.ptr<float>(y) + x0;
    ++clock_;
    Slot* victim = &slots_[0];
    for (Slot& s : slots_) {
      if (s.y == y && s.x0 == x0 && s.n == n) {
        s.used = clock_;
        return s.values.data();
      }
      if (s.used < victim->used) victim = &s;
    }
    victim->y = y;
    victim->x0 = x0;
    victim->n = n;
    victim->used = clock_;
    if (victim->values.size() < static_cast<size_t>(n)) victim->values.resize(n);
    float* out = victim->values.data();
    if (image_.depth() == CV_8U) {
      const uint8_t* in = image_.ptr<uint8_t>(y) + x0;
      for (int i = 0; i < n; ++i) out[i] = static_cast<float>(in[i]) / 255.0f;
    } else {
      const uint16_t* in = image_.ptr<uint16_t>(y) + x0;
      for (int i = 0; i < n; ++i) out[i] = static_cast<float>(in[i]) / 65535.0f;
    }
    return out;
  }

 private:
  struct Slot {
    int y = -1, x0 = 0, n = 0;
    uint64_t used = 0;
    std::vector<float> values;
  };
  const cv::Mat& image_;
  std::array<Slot, 3> slots_;
  uint64_t clock_ = 0;
};

// Variance, over sigma^2, of Gaussian noise clipped below at 0, as a function of the clipped mean
// u = E[max(0, mu + sigma n)] / sigma: with t = mu / sigma, u = t Phi(t) + phi(t) and
// E[J^2] / sigma^2 = (t^2 + 1) Phi(t) + t phi(t). Tabulated in u on [0, kMaxU]; 1 beyond.
class ClippedNoiseVariance {
 public:
  static constexpr double kMaxU = 8.0;
  static constexpr int kSteps = 1024;

  static const ClippedNoiseVariance& Get() {
    static const ClippedNoiseVariance table;
    return table;
  }

  double operator()(double u) const {
    if (u >= kMaxU) return 1.0;
    if (u <= 0.0) return 0.0;
    const double s = u * (kSteps / kMaxU);
    const int i = static_cast<int>(s);
    const double f = s - i;
    return values_[i] + f * (values_[i + 1] - values_[i]);
  }

 private:
  ClippedNoiseVariance() {
    values_[0] = 0.0;
    for (int i = 1; i <= kSteps; ++i) {
      const double u = i * (kMaxU / kSteps);
      double lo = -40.0, hi = kMaxU + 1.0;  // M(t) is increasing: bisect M(t) = u
      for (int k = 0; k < 100; ++k) {
        const double mid = 0.5 * (lo + hi);
        (Mean(mid) < u ? lo : hi) = mid;
      }
      const double t = 0.5 * (lo + hi);
      const double second = (t * t + 1.0) * Cdf(t) + t * Pdf(t);
      values_[i] = std::clamp(second - u * u, 0.0, 1.0);
    }
  }
  static double Pdf(double t) { return 0.3989422804014327 * std::exp(-0.5 * t * t); }
  static double Cdf(double t) { return 0.5 * std::erfc(-t / std::sqrt(2.0)); }
  static double Mean(double t) { return t * Cdf(t) + Pdf(t); }

  std::array<double, kSteps + 1> values_;
};

// The 3 x 3 windows the noise estimator looked at (struct of arrays, n of each).
struct NoiseWindows {
  const float* abs_r = nullptr;  // |Immerkaer residual|
  const float* g2 = nullptr;     // Sobel/8 gradient^2
  const float* mean = nullptr;   // 3 x 3 mean
  size_t n = 0;
};

// The median of abs_r over the windows with g2 <= g2_max and mean in [mean_lo, mean_hi], from a
// histogram whose bins are `bin` wide and centred on multiples of it (an integer multiple of one
// grey level for integer images: the residuals are multiples of a level, so every bin holds the
// same levels), interpolated linearly inside the median's bin. That interpolation also removes
// the up-to-half-level bias a plain median has on integer data. Values above `range` count in
// an overflow; returns false if the median lies there. *count: windows selected.
bool SelectedMedian(const NoiseWindows& windows,
                    float g2_max,
                    float mean_lo,
                    float mean_hi,
                    double bin,
                    double range,
                    std::vector<int64_t>* histogram,
                    double* median,
                    int64_t* count) {
  const size_t bins = static_cast<size_t>(std::ceil(range / bin)) + 1;
  histogram->assign(bins, 0);
  const float inv_bin = static_cast<float>(1.0 / bin);
  const float top = static_cast<float>(bins) - 0.5f;  // values mapping at or beyond the last bin
  int64_t selected = 0, overflow = 0;
  for (size_t i = 0; i < windows.n; ++i) {
    if (!(windows.g2[i] <= g2_max && windows.mean[i] >= mean_lo && windows.mean[i] <= mean_hi)) {
      continue;
    }
    ++selected;
    const float b = windows.abs_r[i] * inv_bin + 0.5f;
    if (b < top) {
      ++(*histogram)[static_cast<size_t>(b)];
    } else {
      ++overflow;
    }
  }
  *count = selected;
  if (selected == 0) return false;
  const double half = 0.5 * static_cast<double>(selected);
  int64_t below = 0;
  for (size_t b = 0; b < bins; ++b) {
    const int64_t in_bin = (*histogram)[b];
    if (static_cast<double>(below + in_bin) >= half && in_bin > 0) {
      const double lo = std::max(0.0, (static_cast<double>(b) - 0.5) * bin);
      const double hi = (static_cast<double>(b) + 0.5) * bin;
      *median = lo + (hi - lo) * (half - static_cast<double>(below)) / static_cast<double>(in_bin);
      return true;
    }
    below += in_bin;
  }
  return false;  // in the overflow
}

// The exact column range [*xa, *xb] of pixel centres with (x - cx)^2 + dy^2 <= r^2 on one row;
// false if empty.
bool DiskRow(double cx, double dy, double r, int64_t* xa, int64_t* xb) {
  const double h2 = r * r - dy * dy;
  if (h2 < 0.0) return false;
  const double h = std::sqrt(h2);
  auto inside = [&](int64_t x) { return (x - cx) * (x - cx) + dy * dy <= r * r; };
  int64_t a = static_cast<int64_t>(std::ceil(cx - h));
  int64_t b = static_cast<int64_t>(std::floor(cx + h));
  while (a <= b && !inside(a)) ++a;
  while (inside(a - 1)) --a;
  while (b >= a && !inside(b)) --b;
  while (inside(b + 1)) ++b;
  if (a > b) return false;
  *xa = a;
  *xb = b;
  return true;
}

// Sum of g2[0, n) (in 8 float lanes, so that it vectorises; the lanes are added in double), and
// the counts of values[0, n) at or above `saturated_at` and at exactly 0.
double AccumulateRow(const float* g2,
                     const float* values,
                     int n,
                     float saturated_at,
                     int64_t* saturated,
                     int64_t* black) {
  constexpr int kLanes = 8;
  float sum[kLanes] = {};
  int32_t high[kLanes] = {}, zero[kLanes] = {};
  int i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    for (int j = 0; j < kLanes; ++j) {
      sum[j] += g2[i + j];
      high[j] += values[i + j] >= saturated_at;
      zero[j] += values[i + j] == 0.0f;
    }
  }
  for (; i < n; ++i) {
    sum[0] += g2[i];
    high[0] += values[i] >= saturated_at;
    zero[0] += values[i] == 0.0f;
  }
  double total = 0.0;
  for (int j = 0; j < kLanes; ++j) {
    total += sum[j];
    *saturated += high[j];
    *black += zero[j];
  }
  return total;
}

// 3 x 3 means of n consecutive pixels; the pointers are laid out as for GradientSquaredRow.
void BoxMeanRow(const float* up, const float* mid, const float* down, int n, float* out) {
  for (int i = 0; i < n; ++i) {
    out[i] = ((up[i] + up[i + 1] + up[i + 2]) + (mid[i] + mid[i + 1] + mid[i + 2]) +
              (down[i] + down[i + 1] + down[i + 2])) *
             (1.0f / 9.0f);
  }
}

}  // namespace

void G2Options::Check() const {
  switch (gradient_operator) {
    case GradientOperator::kFourDirection:
    case GradientOperator::kCentral:
    case GradientOperator::kSobel:
    case GradientOperator::kScharr:
      break;
    default:
      Fail("gradient_operator", std::to_string(static_cast<int>(gradient_operator)),
           "one of four_direction, central, sobel, scharr");
  }
  if (!(rim_pad_px >= 0.0 && rim_pad_px <= 1e5))
    Fail("rim_pad_px", FormatValue(rim_pad_px), "in [0, 1e5]");
  if (!(noise_sigma < 0.0 || noise_sigma <= 1.0)) {
    Fail("noise_sigma", FormatValue(noise_sigma), "< 0 (estimate from the image) or in [0, 1]");
  }
  if (!(saturation_level > 0.0 && saturation_level <= 1.0)) {
    Fail("saturation_level", FormatValue(saturation_level), "in (0, 1]");
  }
  if (noise_max_samples < 10000 || noise_max_samples > 1000000000) {
    Fail("noise_max_samples", std::to_string(noise_max_samples), "in [10000, 1000000000]");
  }
}

nlohmann::json G2OptionsToJson(const G2Options& o) {
  return {{"gradient_operator", ToString(o.gradient_operator)},
          {"rim_pad_px", o.rim_pad_px},
          {"noise_correction", o.noise_correction},
          {"noise_sigma", o.noise_sigma},
          {"clipped_noise_model", o.clipped_noise_model},
          {"saturation_level", o.saturation_level},
          {"noise_max_samples", o.noise_max_samples}};
}

G2Options G2OptionsFromJson(const nlohmann::json& json, const std::string& source) {
  // Types and unknown keys here; ranges are Check()'s.
  JsonObjectReader r(json, "", source);
  const G2Options d;
  constexpr int kIntMax = std::numeric_limits<int>::max();
  G2Options o;
  o.gradient_operator =
      GradientOperatorFromString(r.Choice("gradient_operator", ToString(d.gradient_operator),
                                          {"four_direction", "central", "sobel", "scharr"}));
  o.rim_pad_px = r.Number("rim_pad_px", d.rim_pad_px, Bounds::Any());
  o.noise_correction = r.Bool("noise_correction", d.noise_correction);
  o.noise_sigma = r.Number("noise_sigma", d.noise_sigma, Bounds::Any());
  o.clipped_noise_model = r.Bool("clipped_noise_model", d.clipped_noise_model);
  o.saturation_level = r.Number("saturation_level", d.saturation_level, Bounds::Any());
  o.noise_max_samples = r.Integer("noise_max_samples", d.noise_max_samples, -kIntMax, kIntMax);
  r.Finish();
  return o;
}

NoiseEstimate EstimateNoiseSigma(const cv::Mat& image, double saturation_level, int max_samples) {
  CheckImage(image, "EstimateNoiseSigma");
  if (!(saturation_level > 0.0 && saturation_level <= 1.0)) {
    throw std::invalid_argument("EstimateNoiseSigma: saturation_level = " +
                                FormatValue(saturation_level) + ": must be in (0, 1]");
  }
  NoiseEstimate estimate;
  const int w = image.cols, h = image.rows;
  if (w < 3 || h < 3 || max_samples < 1) return estimate;
  const int64_t interior = static_cast<int64_t>(w - 2) * (h - 2);
  const int stride =
      static_cast<int>(std::max<int64_t>(1, (interior + max_samples - 1) / max_samples));
  const float sat = static_cast<float>(saturation_level);

  // Every unclipped window of the sampled rows. The buffer (12 MB at the default max_samples)
  // comes from the huge-page allocator: page faults on a fresh one would cost more than the rest.
  const int capacity = ((h - 2 + stride - 1) / stride) * (w - 2);
  cv::Mat buffer = AllocateImage(3, capacity, CV_32F);
  float* abs_r = buffer.ptr<float>(0);
  float* g2 = buffer.ptr<float>(1);
  float* mean = buffer.ptr<float>(2);
  size_t n = 0;
  UnitRows rows(image);
  for (int y = 1; y + 1 < h; y += stride) {
    const float* up = rows.Get(y - 1, 0, w);
    const float* mid = rows.Get(y, 0, w);
    const float* down = rows.Get(y + 1, 0, w);
    for (int x = 1; x + 1 < w; ++x) {
      const float a = up[x - 1], b = up[x], c = up[x + 1];
      const float d = mid[x - 1], e = mid[x], f = mid[x + 1];
      const float g = down[x - 1], k = down[x], l = down[x + 1];
      const float lo = std::min(std::min(std::min(a, b), std::min(c, d)),
                                std::min(std::min(e, f), std::min(std::min(g, k), l)));
      const float hi = std::max(std::max(std::max(a, b), std::max(c, d)),
                                std::max(std::max(e, f), std::max(std::max(g, k), l)));
      if (!(lo > 0.0f && hi < sat)) continue;  // clipped (or NaN) somewhere in the window
      const float r = (a + c + g + l) - 2.0f * (b + d + f + k) + 4.0f * e;
      const float gx = ((c - a) + (l - g) + 2.0f * (f - d)) * 0.125f;
      const float gy = ((g - a) + (l - c) + 2.0f * (k - b)) * 0.125f;
      abs_r[n] = std::abs(r);
      g2[n] = gx * gx + gy * gy;
      mean[n] = (a + b + c + d + e + f + g + k + l) * (1.0f / 9.0f);
      ++n;
    }
  }
  if (n == 0) return estimate;
  const NoiseWindows windows{abs_r, g2, mean, n};

  // Starting point: the median of every window (inflated by fringes and rims), from a subsample.
  std::vector<float> subsample;
  const size_t step = std::max<size_t>(1, n / 65536);
  for (size_t i = 0; i < n; i += step) subsample.push_back(abs_r[i]);
  std::nth_element(subsample.begin(), subsample.begin() + subsample.size() / 2, subsample.end());
  double sigma = kMadToSigma * subsample[subsample.size() / 2] / kImmerkaerStd;
  int64_t samples = static_cast<int64_t>(n);

  // Histogram bins: ~1e-4 of the residual's scale, a whole number of grey levels if integer.
  const double level = image.depth() == CV_32F ? 0.0 : 1.0 / FullScale(image);
  std::vector<int64_t> histogram;
  int iterations = 0;
  for (int it = 0; it < kMaxNoiseIterations && sigma > 0.0; ++it) {
    const float g2_max = static_cast<float>(kGradientRatio * kSobelNoiseG2 * sigma * sigma);
    const float m_lo = static_cast<float>(kClipMarginSigma * sigma);
    const float m_hi = static_cast<float>(saturation_level - kClipMarginSigma * sigma);
    double range = 8.0 * kImmerkaerStd * sigma;  // the median of |r| is ~0.67 x 6 sigma
    double median = 0.0;
    int64_t count = 0;
    bool found = false;
    for (int grow = 0; grow < 4 && !found; ++grow, range *= 8.0) {
      double bin = range / 16384.0;
      if (level > 0.0) bin = level * std::max(1.0, std::floor(bin / level));
      found = SelectedMedian(windows, g2_max, m_lo, m_hi, bin, range, &histogram, &median, &count);
      if (count < static_cast<int64_t>(kMinNoiseSamples)) break;
    }
    if (!found || count < static_cast<int64_t>(kMinNoiseSamples)) break;
    ++iterations;
    samples = count;
    const double next = kMadToSigma * median / kImmerkaerStd;
    const bool converged = std::abs(next - sigma) <= kNoiseConvergence * sigma;
    sigma = next;
    if (converged) break;
  }
  estimate.sigma = sigma;
  estimate.samples = samples;
  estimate.iterations = iterations;
  return estimate;
}

std::vector<GrainG2> MeasureG2(const cv::Mat& polarized,
                               const std::vector<GrainCircle>& grains,
                               const G2Options& options,
                               G2Summary* summary) {
  CheckImage(polarized, "MeasureG2");
  options.Check();
  for (size_t i = 0; i < grains.size(); ++i) {
    const GrainCircle& g = grains[i];
    const std::string name = "MeasureG2: grains[" + std::to_string(i) + "].";
    if (!std::isfinite(g.x_px) || !std::isfinite(g.y_px)) {
      throw std::invalid_argument(name + "x_px, y_px = " + FormatValue(g.x_px) + ", " +
                                  FormatValue(g.y_px) + ": must be finite");
    }
    if (!(g.radius_px > 0.0 && std::isfinite(g.radius_px))) {
      throw std::invalid_argument(name + "radius_px = " + FormatValue(g.radius_px) +
                                  ": must be finite and > 0");
    }
  }

  G2Summary s;
  s.bias_factor = NoiseBiasFactor(options.gradient_operator);
  if (options.noise_correction) {
    if (options.noise_sigma >= 0.0) {
      s.noise_sigma = options.noise_sigma;
    } else if (!grains.empty()) {
      const NoiseEstimate e =
          EstimateNoiseSigma(polarized, options.saturation_level, options.noise_max_samples);
      s.noise_sigma = e.sigma;
      s.noise_sigma_estimated = true;
      s.noise_samples = e.samples;
    }
  }
  const double sigma = s.noise_sigma;
  s.bias_per_pixel = s.bias_factor * sigma * sigma;
  const bool per_pixel_bias = options.noise_correction && options.clipped_noise_model && sigma > 0;
  const ClippedNoiseVariance& clipped_variance = ClippedNoiseVariance::Get();
  // Box means farther than kMaxU sigma from both clip levels have the full noise variance.
  const double sat = options.saturation_level;
  const float fast_lo = static_cast<float>(ClippedNoiseVariance::kMaxU * sigma);
  const float fast_hi = static_cast<float>(sat - ClippedNoiseVariance::kMaxU * sigma);
  const float sat_f = static_cast<float>(sat);
  const double inv_sigma = sigma > 0.0 ? 1.0 / sigma : 0.0;

  const int w = polarized.cols, h = polarized.rows;
  UnitRows rows(polarized);
  std::vector<float> g2_row, box_row;
  std::vector<GrainG2> results(grains.size());
  for (size_t gi = 0; gi < grains.size(); ++gi) {
    const GrainCircle& grain = grains[gi];
    GrainG2& out = results[gi];
    const double r = grain.radius_px - options.rim_pad_px;
    if (r < 0.0) continue;
    const double cx = grain.x_px, cy = grain.y_px;
    // Count the whole mask, and find the usable rows' column bounds (stencil inside the image).
    const int64_t y_first = static_cast<int64_t>(std::ceil(cy - r)) - 1;
    const int64_t y_last = static_cast<int64_t>(std::floor(cy + r)) + 1;
    int64_t ux0 = std::numeric_limits<int64_t>::max(), ux1 = std::numeric_limits<int64_t>::min();
    int64_t uy0 = ux0, uy1 = ux1;
    for (int64_t y = y_first; y <= y_last; ++y) {
      int64_t xa, xb;
      if (!DiskRow(cx, static_cast<double>(y) - cy, r, &xa, &xb)) continue;
      out.mask_pixels += xb - xa + 1;
      if (y < 1 || y > h - 2) continue;
      xa = std::max<int64_t>(xa, 1);
      xb = std::min<int64_t>(xb, w - 2);
      if (xa > xb) continue;
      ux0 = std::min(ux0, xa);
      ux1 = std::max(ux1, xb);
      uy0 = std::min(uy0, y);
      uy1 = std::max(uy1, y);
    }
    double sum_raw = 0.0, rho_sum = 0.0;
    if (uy0 <= uy1) {
      // Rows are fetched over the usable bounding box plus the stencil's one-pixel margin.
      const int x_first = static_cast<int>(ux0) - 1;
      const int width = static_cast<int>(ux1 - ux0) + 3;
      if (g2_row.size() < static_cast<size_t>(width)) {
        g2_row.resize(width);
        box_row.resize(width);
      }
      for (int y = static_cast<int>(uy0); y <= static_cast<int>(uy1); ++y) {
        int64_t xa, xb;
        if (!DiskRow(cx, y - cy, r, &xa, &xb)) continue;
        xa = std::max<int64_t>(xa, 1);
        xb = std::min<int64_t>(xb, w - 2);
        if (xa > xb) continue;
        const int n = static_cast<int>(xb - xa + 1);
        const int offset = static_cast<int>(xa - 1) - x_first;
        const float* up = rows.Get(y - 1, x_first, width) + offset;
        const float* mid = rows.Get(y, x_first, width) + offset;
        const float* down = rows.Get(y + 1, x_first, width) + offset;
        GradientSquaredRow(options.gradient_operator, up, mid, down, n, g2_row.data());
        sum_raw += AccumulateRow(g2_row.data(), mid + 1, n, sat_f, &out.saturated_pixels,
                                 &out.black_pixels);
        out.pixels += n;
        if (per_pixel_bias) {
          BoxMeanRow(up, mid, down, n, box_row.data());
          int64_t unclipped = 0;
          double clipped = 0.0;
          for (int i = 0; i < n; ++i) {
            const float m = box_row[i];
            if (m >= fast_lo && m <= fast_hi) {
              ++unclipped;
            } else {
              // Near both clip levels at once (sigma > sat / 16) the one-sided factors multiply.
              const double low = m < fast_lo ? clipped_variance(m * inv_sigma) : 1.0;
              const double high = m > fast_hi ? clipped_variance((sat - m) * inv_sigma) : 1.0;
              clipped += low * high;
            }
          }
          rho_sum += static_cast<double>(unclipped) + clipped;
        }
      }
    }
    out.cut_by_edge = out.pixels < out.mask_pixels;
    out.saturated = out.saturated_pixels > 0;
    if (out.pixels > 0) {
      if (!std::isfinite(sum_raw)) {
        throw std::invalid_argument(
            "MeasureG2: the image has non-finite values in the mask of "
            "grains[" +
            std::to_string(gi) + "]");
      }
      const double pixels = static_cast<double>(out.pixels);
      const double mean_raw = sum_raw / pixels;
      out.mean_raw = mean_raw;
      if (options.noise_correction) {
        out.noise_bias = s.bias_per_pixel * (per_pixel_bias ? rho_sum / pixels : 1.0);
      }
      out.mean = std::max(0.0, mean_raw - out.noise_bias);
      out.sum = *out.mean * pixels;
      ++s.grains_measured;
    }
    s.grains_saturated += out.saturated;
    s.grains_cut_by_edge += out.cut_by_edge;
  }
  if (summary != nullptr) *summary = s;
  return results;
}

}  // namespace fringe
