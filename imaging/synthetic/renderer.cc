#include "imaging/synthetic/renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

#include "imaging/circle_coverage.h"
#include "imaging/image_buffer.h"
#include "imaging/synthetic/disk_stress.h"
#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/polarized_model.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Half the diagonal of a pixel: a pixel whose centre is farther than this from an edge lies
// wholly on one side of it.
constexpr double kHalfDiagonalPx = 0.7072;
constexpr int kRimTractionSamples = 360;
constexpr double kRimTractionExclusionRad = 2.0 * kPi / 180.0;

struct Box {
  int c0 = 0, r0 = 0, c1 = -1, r1 = -1;  // inclusive pixel bounds
  int width() const { return c1 - c0 + 1; }
  int height() const { return r1 - r0 + 1; }
  bool empty() const { return c1 < c0 || r1 < r0; }
};

Box GrainBox(const Grain& g, int image_width, int image_height) {
  Box b;
  b.c0 = std::max(0, static_cast<int>(std::floor(g.x_px - g.radius_px - 0.5)));
  b.r0 = std::max(0, static_cast<int>(std::floor(g.y_px - g.radius_px - 0.5)));
  b.c1 = std::min(image_width - 1, static_cast<int>(std::ceil(g.x_px + g.radius_px + 0.5)));
  b.r1 = std::min(image_height - 1, static_cast<int>(std::ceil(g.y_px + g.radius_px + 0.5)));
  return b;
}

// Renders one loaded grain's polarized contribution, pixel by pixel.
class LoadedGrainShader {
 public:
  LoadedGrainShader(const Grain& g,
                    const DiskStress& stress,
                    const PolarizedModel& model,
                    const PolarizedImageSpec& spec,
                    double fringe_value,
                    const Box& box,
                    const std::vector<float>& coverage,
                    std::vector<double>* order,
                    RenderStats* stats)
      : g_(g),
        stress_(stress),
        model_(model),
        spec_(spec),
        inv_fringe_(1.0 / fringe_value),
        box_(box),
        coverage_(coverage),
        order_(*order),
        stats_(stats) {
    // Fringe order at every covered pixel centre (a contiguous span per row of a disk): the
    // phase map the sampling decisions use.
    const int w = box.width();
    row_scratch_.resize(3 * static_cast<size_t>(w));
    for (int j = 0; j < box.height(); ++j) {
      const float* cov = &coverage_[static_cast<size_t>(j) * w];
      int first = 0, last = w - 1;
      while (first < w && cov[first] <= 0.0f) ++first;
      while (last >= first && cov[last] <= 0.0f) --last;
      if (first > last) continue;
      const int count = last - first + 1;
      stress_.PrincipalDifferenceRow(box.c0 + first, box.r0 + j, count,
                                     &order_[static_cast<size_t>(j) * w + first],
                                     row_scratch_.data());
      for (int i = 0; i < count; ++i) order_[static_cast<size_t>(j) * w + first + i] *= inv_fringe_;
      stats_->stress_evaluations += count;
    }
  }

  // Area-averaged intensity of the grain's part of pixel (i, j) of the box.
  double Shade(int i, int j, GrainRenderInfo* info) {
    const int w = box_.width(), h = box_.height();
    const size_t k = static_cast<size_t>(j) * w + i;
    const double n_centre = order_[k];
    double change = 0.0;
    for (int dj = -1; dj <= 1; ++dj) {
      for (int di = -1; di <= 1; ++di) {
        const int ii = i + di, jj = j + dj;
        if ((di == 0 && dj == 0) || ii < 0 || jj < 0 || ii >= w || jj >= h) continue;
        const size_t kk = static_cast<size_t>(jj) * w + ii;
        if (coverage_[kk] <= 0.0f) continue;
        change = std::max(change, std::abs(order_[kk] - n_centre));
      }
    }
    const double needed = change * spec_.samples_per_fringe * model_.max_scale;
    if (needed <= 1.0) return model_.Intensity(n_centre);
    const int n = static_cast<int>(std::ceil(needed));
    if (n > spec_.max_supersampling) {
      ++info->unresolved_pixels;
      ++stats_->unresolved_pixels;
      return model_.OscillationAverage();
    }
    ++info->supersampled_pixels;
    ++stats_->supersampled_pixels;
    const double x = box_.c0 + i, y = box_.r0 + j, r2 = g_.radius_px * g_.radius_px;
    double sum = 0.0;
    int inside = 0;
    for (int b = 0; b < n; ++b) {
      const double sy = y - 0.5 + (b + 0.5) / n;
      for (int a = 0; a < n; ++a) {
        const double sx = x - 0.5 + (a + 0.5) / n;
        const double dx = sx - g_.x_px, dy = sy - g_.y_px;
        if (dx * dx + dy * dy > r2) continue;
        sum += model_.Intensity(stress_.PrincipalDifference(sx, sy) * inv_fringe_);
        ++inside;
      }
    }
    stats_->stress_evaluations += inside;
    return inside > 0 ? sum / inside : model_.Intensity(n_centre);
  }

 private:
  const Grain& g_;
  const DiskStress& stress_;
  const PolarizedModel& model_;
  const PolarizedImageSpec& spec_;
  double inv_fringe_;
  Box box_;
  const std::vector<float>& coverage_;
  std::vector<double>& order_;
  RenderStats* stats_;
  std::vector<double> row_scratch_;
};

// Area of the unit pixel square (centred at 0) where q . n <= t, for a unit normal n with
// components of magnitude a >= b: the CDF of the sum of two uniform variables of widths a and b.
double HalfPlaneSquareArea(double t, double a, double b) {
  const double lo = 0.5 * (a - b), hi = 0.5 * (a + b);
  if (t <= -hi) return 0.0;
  if (t >= hi) return 1.0;
  if (b < 1e-12) return std::clamp(0.5 + t / a, 0.0, 1.0);
  if (t < -lo) return (t + hi) * (t + hi) / (2.0 * a * b);
  if (t <= lo) return 0.5 + t / a;
  return 1.0 - (hi - t) * (hi - t) / (2.0 * a * b);
}

// UV: dark grain, bright bar of the given width through the centre along theta, clipped to the
// disk. The bar's share of a pixel wholly inside the disk is exact (strip through a square);
// rim pixels that the bar reaches are sampled n x n.
class UvShader {
 public:
  UvShader(const Grain& g, const UvImageSpec& spec)
      : g_(g),
        spec_(spec),
        nx_(-std::sin(g.theta_rad)),
        ny_(std::cos(g.theta_rad)),
        a_(std::max(std::abs(nx_), std::abs(ny_))),
        b_(std::min(std::abs(nx_), std::abs(ny_))),
        half_(0.5 * spec.bar_width_px) {}

  double Shade(int col, int row, float coverage) const {
    const double d = (col - g_.x_px) * nx_ + (row - g_.y_px) * ny_;
    double fraction;
    if (std::abs(d) >= half_ + kHalfDiagonalPx) {
      fraction = 0.0;
    } else if (coverage >= 1.0f) {
      fraction = HalfPlaneSquareArea(half_ - d, a_, b_) - HalfPlaneSquareArea(-half_ - d, a_, b_);
    } else {
      fraction = SampledFraction(col, row, d);
    }
    return spec_.grain_level + (spec_.bar_level - spec_.grain_level) * fraction;
  }

 private:
  double SampledFraction(int col, int row, double d) const {
    const int n = spec_.supersampling;
    const double r2 = g_.radius_px * g_.radius_px;
    int inside = 0, in_bar = 0;
    for (int b = 0; b < n; ++b) {
      const double dy = row - 0.5 + (b + 0.5) / n - g_.y_px;
      for (int a = 0; a < n; ++a) {
        const double dx = col - 0.5 + (a + 0.5) / n - g_.x_px;
        if (dx * dx + dy * dy > r2) continue;
        ++inside;
        if (std::abs(dx * nx_ + dy * ny_) <= half_) ++in_bar;
      }
    }
    return inside > 0 ? static_cast<double>(in_bar) / inside : (std::abs(d) <= half_ ? 1.0 : 0.0);
  }

  const Grain& g_;
  const UvImageSpec& spec_;
  double nx_, ny_;  // unit normal of the bar
  double a_, b_;    // |n| components, larger first
  double half_;
};

// The final value of a pixel from its accumulated coverage-weighted value and coverage: the
// background fills what the grains leave; where soft grains overlap (coverage > 1) the grains
// share the pixel in proportion to their coverage.
inline float CompositeValue(float value, float coverage, float background) {
  return coverage <= 1.0f ? value + (1.0f - coverage) * background : value / coverage;
}

template <typename T>
inline T ToPixel(float v) {
  if constexpr (std::is_same_v<T, float>) {
    return std::clamp(v, 0.0f, 1.0f);
  } else {
    return cv::saturate_cast<T>(v * static_cast<float>(std::numeric_limits<T>::max()));
  }
}

template <typename T>
void CompositeGrayTo(const cv::Mat& coverage,
                     const cv::Mat& accumulated,
                     float background,
                     cv::Mat* out) {
  for (int y = 0; y < coverage.rows; ++y) {
    const float* c = coverage.ptr<float>(y);
    const float* v = accumulated.ptr<float>(y);
    T* o = out->ptr<T>(y);
    for (int x = 0; x < coverage.cols; ++x)
      o[x] = ToPixel<T>(CompositeValue(v[x], c[x], background));
  }
}

// `rim` (CV_32F, may be null) holds each pixel's area covered by rim bands, drawn at `rim_level`
// in every channel over the grain colour.
template <typename T>
void CompositeWhiteTo(const cv::Mat& coverage,
                      const WhiteImageSpec& spec,
                      const cv::Mat* rim,
                      float rim_level,
                      cv::Mat* out) {
  const int channels = static_cast<int>(spec.background.size());
  // Scene colours are RGB; images in memory are BGR (OpenCV convention).
  float bg[3], fg[3];
  for (int c = 0; c < channels; ++c) {
    const int src = channels == 3 ? 2 - c : c;
    bg[c] = static_cast<float>(spec.background[src]);
    fg[c] = static_cast<float>(spec.grain[src]);
  }
  for (int y = 0; y < coverage.rows; ++y) {
    const float* cov = coverage.ptr<float>(y);
    T* o = out->ptr<T>(y);
    if (rim == nullptr) {
      for (int x = 0; x < coverage.cols; ++x) {
        const float a = std::min(cov[x], 1.0f);
        for (int c = 0; c < channels; ++c)
          o[x * channels + c] = ToPixel<T>(bg[c] + a * (fg[c] - bg[c]));
      }
      continue;
    }
    const float* band = rim->ptr<float>(y);
    for (int x = 0; x < coverage.cols; ++x) {
      const float a = std::min(cov[x], 1.0f);
      const float b = std::min(band[x], a);
      for (int c = 0; c < channels; ++c) {
        // Area shares of background, grain interior and band: exactly rim_level where b = 1.
        o[x * channels + c] = ToPixel<T>((1.0f - a) * bg[c] + (a - b) * fg[c] + b * rim_level);
      }
    }
  }
}

int DepthOf(int bit_depth) { return bit_depth == 8 ? CV_8U : bit_depth == 16 ? CV_16U : CV_32F; }

// Calls f.template operator()<T>() with the pixel type of `bit_depth`.
template <typename F>
void WithPixelType(int bit_depth, F&& f) {
  switch (bit_depth) {
    case 8:
      f(uint8_t{});
      break;
    case 16:
      f(uint16_t{});
      break;
    default:
      f(float{});
      break;
  }
}

// Effects the renderer draws itself rather than as a post-process.
bool IsGeometric(EffectType type) {
  return type == EffectType::kWhiteLight || type == EffectType::kRim;
}

bool HasEffects(const Scene& scene, const RenderOptions& options, ImageKind kind) {
  if (!options.apply_effects) return false;
  for (const Effect& e : scene.effects) {
    if (!IsGeometric(e.type) && e.AppliesTo(kind)) return true;
  }
  return false;
}

// The first rim effect listed for `kind`, or null (the scene parser allows one per image).
const Effect* RimFor(const Scene& scene, ImageKind kind) {
  for (const Effect& e : scene.effects) {
    if (e.type == EffectType::kRim && e.AppliesTo(kind)) return &e;
  }
  return nullptr;
}

void ApplyEffects(const Scene& scene, ImageKind kind, cv::Mat* image) {
  for (const Effect& e : scene.effects) {
    if (e.AppliesTo(kind)) ApplyEffect(e, kind, image);
  }
}

// Composites a gray image (polarized, uv) into its final bit depth. Without effects this is one
// pass straight into the output; with effects the float accumulator is composited in place,
// processed, then quantised.
cv::Mat FinishGray(const Scene& scene,
                   const RenderOptions& options,
                   ImageKind kind,
                   const cv::Mat& coverage,
                   cv::Mat accumulated,
                   double background,
                   int bit_depth) {
  const float bg = static_cast<float>(background);
  if (!HasEffects(scene, options, kind)) {
    cv::Mat out = AllocateImage(coverage.rows, coverage.cols, DepthOf(bit_depth));
    WithPixelType(bit_depth,
                  [&](auto t) { CompositeGrayTo<decltype(t)>(coverage, accumulated, bg, &out); });
    return out;
  }
  CompositeGrayTo<float>(coverage, accumulated, bg, &accumulated);
  ApplyEffects(scene, kind, &accumulated);
  return QuantizeImage(accumulated, bit_depth);
}

cv::Mat FinishWhite(const Scene& scene,
                    const RenderOptions& options,
                    const cv::Mat& coverage,
                    const cv::Mat* rim,
                    float rim_level) {
  const WhiteImageSpec& spec = *scene.white;
  const int channels = static_cast<int>(spec.background.size());
  const bool effects = HasEffects(scene, options, ImageKind::kWhite);
  const int bit_depth = effects ? 32 : spec.bit_depth;
  cv::Mat out =
      AllocateImage(coverage.rows, coverage.cols, CV_MAKETYPE(DepthOf(bit_depth), channels));
  WithPixelType(bit_depth, [&](auto t) {
    CompositeWhiteTo<decltype(t)>(coverage, spec, rim, rim_level, &out);
  });
  if (!effects) return out;
  ApplyEffects(scene, ImageKind::kWhite, &out);
  return QuantizeImage(out, spec.bit_depth);
}

// The grain's part of a pixel split between interior and band: contribution of shade `s` over
// coverage c of which b is band.
float Blend(float c, float b, double s, const Effect* rim) {
  return rim == nullptr ? static_cast<float>(c * s)
                        : static_cast<float>((c - b) * s + b * rim->level);
}

// What RenderScene draws the grains into: the float accumulators of the images asked for and
// the coverage, the rims listed for them (null where none), and per-grain buffers reused from
// grain to grain.
class GrainPainter {
 public:
  GrainPainter(const Scene& scene, bool want_white, bool want_polarized, bool want_uv)
      : scene_(scene), want_polarized_(want_polarized), want_uv_(want_uv) {
    const int width = scene.image.width, height = scene.image.height;
    coverage = AllocateZeroImage(height, width, CV_32F);
    if (want_polarized) {
      polarized = AllocateZeroImage(height, width, CV_32F);
      model = MakePolarizedModel(scene);
    }
    if (want_uv) uv = AllocateZeroImage(height, width, CV_32F);
    // Rim bands (docs/scene.md): the annulus R - width <= r <= R of every grain, at its level,
    // over the grain's own shade. Only computed for the images that list a rim.
    rim_white = want_white ? RimFor(scene, ImageKind::kWhite) : nullptr;
    rim_polarized = want_polarized ? RimFor(scene, ImageKind::kPolarized) : nullptr;
    rim_uv = want_uv ? RimFor(scene, ImageKind::kUv) : nullptr;
    if (rim_white != nullptr) white_rim = AllocateZeroImage(height, width, CV_32F);
  }

  // Adds the grain to every image asked for (and its rim band to white_rim).
  void Paint(const Grain& g, GrainRenderInfo* info, RenderStats* stats) {
    const Box box = GrainBox(g, scene_.image.width, scene_.image.height);
    if (box.empty()) return;
    Cover(g, box, stats);
    band_width_ = -1.0;
    if (const float* band = BandFor(g, box, rim_white)) {
      const int bw = box.width(), bh = box.height();
      for (int j = 0; j < bh; ++j) {
        float* row = white_rim.ptr<float>(box.r0 + j);
        for (int i = 0; i < bw; ++i) row[box.c0 + i] += band[static_cast<size_t>(j) * bw + i];
      }
    }
    if (want_polarized_ && info->loaded) {
      ShadeLoaded(g, box, info, stats);
    } else if (want_polarized_) {
      ShadeUnloaded(g, box);
    }
    if (want_uv_) ShadeUv(g, box);
  }

  cv::Mat coverage, polarized, uv, white_rim;  // CV_32F
  PolarizedModel model;                        // when the polarized image is asked for
  const Effect* rim_white = nullptr;
  const Effect* rim_polarized = nullptr;
  const Effect* rim_uv = nullptr;

 private:
  // The grain's coverage of its box's pixels, added to the coverage image.
  void Cover(const Grain& g, const Box& box, RenderStats* stats) {
    const int bw = box.width(), bh = box.height();
    grain_coverage_.assign(static_cast<size_t>(bw) * bh, 0.0f);
    for (int j = 0; j < bh; ++j) {
      float* cov_row = coverage.ptr<float>(box.r0 + j);
      for (int i = 0; i < bw; ++i) {
        const float c =
            static_cast<float>(PixelCoverage(g.x_px, g.y_px, g.radius_px, box.c0 + i, box.r0 + j));
        grain_coverage_[static_cast<size_t>(j) * bw + i] = c;
        cov_row[box.c0 + i] += c;
        if (c > 0.0f) ++stats->covered_pixels;
      }
    }
  }

  // Band coverage of the box's pixels for a rim of `width`: coverage(R) - coverage(R - w).
  void FillBand(const Grain& g, const Box& box, double width) {
    const int bw = box.width(), bh = box.height();
    band_coverage_.resize(grain_coverage_.size());
    const double inner = g.radius_px - width;
    for (int j = 0; j < bh; ++j) {
      for (int i = 0; i < bw; ++i) {
        const size_t k = static_cast<size_t>(j) * bw + i;
        const float c = grain_coverage_[k];
        if (c <= 0.0f) {
          band_coverage_[k] = 0.0f;
          continue;
        }
        const double in =
            inner > 0 ? PixelCoverage(g.x_px, g.y_px, inner, box.c0 + i, box.r0 + j) : 0.0;
        band_coverage_[k] = std::clamp(static_cast<float>(c - in), 0.0f, c);
      }
    }
  }

  // The band coverage for `rim` (null without one), computed once per grain and width (the
  // images' rims usually share one width).
  const float* BandFor(const Grain& g, const Box& box, const Effect* rim) {
    if (rim == nullptr) return nullptr;
    if (rim->width_px != band_width_) {
      FillBand(g, box, rim->width_px);
      band_width_ = rim->width_px;
    }
    return band_coverage_.data();
  }

  // A loaded grain's fringes, with its centre fringe order and rim traction residual.
  void ShadeLoaded(const Grain& g, const Box& box, GrainRenderInfo* info, RenderStats* stats) {
    const int bw = box.width(), bh = box.height();
    const DiskStress stress(g, scene_.image.px_per_mm);
    const double fringe_value = scene_.material.fringe_value_N_per_m;
    info->center_fringe_order = stress.PrincipalDifference(g.x_px, g.y_px) / fringe_value;
    info->rim_traction_residual_N_per_m =
        stress.MaxRimTraction(kRimTractionSamples, kRimTractionExclusionRad);
    info->rim_traction_relative =
        info->rim_traction_residual_N_per_m / std::max(stress.isotropic_N_per_m(), 1e-300);
    order_.assign(grain_coverage_.size(), 0.0);
    LoadedGrainShader shader(g, stress, model, *scene_.polarized, fringe_value, box,
                             grain_coverage_, &order_, stats);
    const float* band = BandFor(g, box, rim_polarized);
    for (int j = 0; j < bh; ++j) {
      float* row = polarized.ptr<float>(box.r0 + j);
      for (int i = 0; i < bw; ++i) {
        const size_t k = static_cast<size_t>(j) * bw + i;
        const float c = grain_coverage_[k];
        if (c <= 0.0f) continue;
        if (band == nullptr) {
          row[box.c0 + i] += static_cast<float>(c * shader.Shade(i, j, info));
        } else {
          // A pixel wholly in the band needs no fringe shade.
          const double shade = band[k] < c ? shader.Shade(i, j, info) : 0.0;
          row[box.c0 + i] += Blend(c, band[k], shade, rim_polarized);
        }
      }
    }
  }

  // An unloaded grain's uniform polarized level.
  void ShadeUnloaded(const Grain& g, const Box& box) {
    const int bw = box.width(), bh = box.height();
    const double value = model.Unloaded();
    const float* band = BandFor(g, box, rim_polarized);
    for (int j = 0; j < bh; ++j) {
      float* row = polarized.ptr<float>(box.r0 + j);
      for (int i = 0; i < bw; ++i) {
        const size_t k = static_cast<size_t>(j) * bw + i;
        if (band == nullptr) {
          row[box.c0 + i] += static_cast<float>(grain_coverage_[k] * value);
        } else {
          row[box.c0 + i] += Blend(grain_coverage_[k], band[k], value, rim_polarized);
        }
      }
    }
  }

  // The grain's UV shade (its fluorescent bar).
  void ShadeUv(const Grain& g, const Box& box) {
    const int bw = box.width(), bh = box.height();
    const UvShader shader(g, *scene_.uv);
    const float* band = BandFor(g, box, rim_uv);
    for (int j = 0; j < bh; ++j) {
      float* row = uv.ptr<float>(box.r0 + j);
      for (int i = 0; i < bw; ++i) {
        const size_t k = static_cast<size_t>(j) * bw + i;
        const float c = grain_coverage_[k];
        if (c > 0.0f) {
          if (band == nullptr) {
            row[box.c0 + i] += static_cast<float>(c * shader.Shade(box.c0 + i, box.r0 + j, c));
          } else {
            row[box.c0 + i] += Blend(c, band[k], shader.Shade(box.c0 + i, box.r0 + j, c), rim_uv);
          }
        }
      }
    }
  }

  const Scene& scene_;
  bool want_polarized_, want_uv_;
  std::vector<float> grain_coverage_;  // the grain's coverage of its box's pixels, row-major
  std::vector<float> band_coverage_;   // the rim band's part of it
  double band_width_ = -1.0;           // width band_coverage_ holds, < 0: none yet
  std::vector<double> order_;          // the loaded shader's fringe orders
};

}  // namespace

RenderedScene RenderScene(const Scene& scene, const RenderOptions& options) {
  RenderedScene out;
  const bool want_white = options.white && scene.white.has_value();
  const bool want_polarized = options.polarized && scene.polarized.has_value();
  const bool want_uv = options.uv && scene.uv.has_value();
  const double px_per_mm = scene.image.px_per_mm;
  for (const Grain& g : scene.grains) {
    GrainRenderInfo info;
    info.id = g.id;
    info.loaded = g.Loaded();
    info.pressure_N_per_m = GrainPressureNPerM(g, px_per_mm);
    out.grains.push_back(info);
  }
  if (!want_white && !want_polarized && !want_uv) return out;

  GrainPainter painter(scene, want_white, want_polarized, want_uv);
  for (size_t gi = 0; gi < scene.grains.size(); ++gi) {
    painter.Paint(scene.grains[gi], &out.grains[gi], &out.stats);
    if (options.progress) options.progress(gi + 1, scene.grains.size());
  }

  const Effect* rim_white = painter.rim_white;
  if (want_white) {
    out.white =
        FinishWhite(scene, options, painter.coverage, rim_white ? &painter.white_rim : nullptr,
                    rim_white ? static_cast<float>(rim_white->level) : 0.0f);
  }
  if (want_polarized) {
    out.polarized =
        FinishGray(scene, options, ImageKind::kPolarized, painter.coverage, painter.polarized,
                   painter.model.background, scene.polarized->bit_depth);
  }
  if (want_uv) {
    out.uv = FinishGray(scene, options, ImageKind::kUv, painter.coverage, painter.uv,
                        scene.uv->background_level, scene.uv->bit_depth);
  }
  return out;
}

}  // namespace fringe
