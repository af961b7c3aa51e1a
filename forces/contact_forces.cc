#include "forces/contact_forces.h"

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <stdexcept>
#include <thread>

#include "imaging/detection_stages.h"
#include "imaging/image_io.h"
#include "imaging/synthetic/disk_stress.h"
#include "imaging/synthetic/polarized_model.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Equal-force starts: centre fringe orders on a log grid (docs/physics.md, "Stress in a disk
// under point loads": N = 8F / (pi D f_sigma) for a diametral pair).
constexpr double kGridLowestOrder = 0.02, kGridHighestOrder = 30.0;
constexpr int kGridPoints = 40;
// A fit is poor when its residual exceeds the noise by this factor in chi^2.
constexpr double kPoorChi2 = 2.0;
// Two solutions differ when some force differs by more than this share of the largest force.
constexpr double kDistinctSolutions = 0.1;
// Coordinate scans: points per contact's log grid, and sweeps over the contacts.
constexpr int kScanPoints = 40;
constexpr int kScanSweeps = 2;
// Fitted fringes fainter than this many noise levels everywhere: unloaded.
constexpr double kUnloadedSignal = 2.0;
// The noise of a frame whose noise is not known, from its grains: the robust spread (1.4826 MAD)
// of the image about a Gaussian smoothing of kTextureScale x R, within (1 - kTextureRimShare) R
// of the centre and farther than kTextureContactShare x R from every contact; the median over the
// grains with contacts. It holds the camera noise and the disks' own texture (scratches,
// residual birefringence, JPEG blocks) at scales below the smoothing, which the stress field does
// not have away from the contacts: the residual a right model leaves.
// Pixels whose fringe term (the smoothing's Laplacian residue) exceeds kTextureFringeShare x the
// spread are left out: fringes are signal, not noise. At least kTextureMinPixels pixels a grain.
constexpr double kTextureScale = 0.08, kTextureRimShare = 0.15, kTextureContactShare = 0.35;
constexpr double kTextureFringeShare = 0.5;
constexpr size_t kTextureMinPixels = 50;
// Levenberg-Marquardt iterations that judge one trial contact angle.
constexpr int kAngleTrialIterations = 2;
// Lags of the residual's autocorrelation summed into its correlation area, px.
constexpr int kCorrelationLagPx = 8;
// A grain's redrawn G^2 over its measured G^2 more than this times the frame's median ratio:
// fringes the image does not have (invented_fringes), judged over at least this many grains.
constexpr double kInventedRatio = 3.0;
constexpr size_t kInventedMinGrains = 5;
// More than this share of the pad's pixels unresolved: saturated.
constexpr double kSaturatedShare = 0.25;

[[noreturn]] void Fail(const std::string& field,
                       const std::string& value,
                       const std::string& bound) {
  ThrowOptionError("ForceFitOptions", field, value, bound);
}

// Blur sigmas of the scene's blur effects on the polarized image, in order.
std::vector<double> PolarizedBlurs(const Scene& scene) {
  std::vector<double> out;
  for (const Effect& e : scene.effects) {
    if (!e.AppliesTo(ImageKind::kPolarized)) continue;
    if (e.type == EffectType::kBlur && e.sigma_px > 0) out.push_back(e.sigma_px);
    if (e.type == EffectType::kJpeg) {
      throw std::runtime_error("forces: the scene's " + ToString(e.type) +
                               " effect on the polarized image is not part of the force model "
                               "(blur, noise, illumination, white light, rim and gamma are)");
    }
  }
  return out;
}

// The Gaussian noise sigma the scene lists for its polarized image, 0 if none.
double SceneNoise(const Scene& scene) {
  double sigma = 0.0;
  for (const Effect& e : scene.effects) {
    if (e.type == EffectType::kGaussianNoise && e.AppliesTo(ImageKind::kPolarized)) sigma = e.sigma;
  }
  return sigma;
}

double RimWidth(const Scene& scene) {
  for (const Effect& e : scene.effects) {
    if (e.type == EffectType::kRim && e.AppliesTo(ImageKind::kPolarized)) return e.width_px;
  }
  return 0.0;
}

// The camera clips to [0, 1] after the noise: the mean of clip(v + n) for Gaussian n of sigma,
// and its derivative in v. A dark-field pixel near 0 reads brighter than its light on average.
// Each bound's term is exact to 1e-15 sigma (the Gaussian's tail beyond 8 sigma) without erfc
// when v lies more than 8 sigma from it: most pixels of a grain.
constexpr double kClipTail = 8.0;
double ClippedMean(double v, double sigma) {
  auto part = [&](double a) {  // E[max(a + n, 0)] = a Phi(a / s) + s phi(a / s)
    const double z = a / sigma;
    if (z > kClipTail) return a;
    if (z < -kClipTail) return 0.0;
    return a * 0.5 * std::erfc(-z / std::sqrt(2.0)) +
           sigma * std::exp(-0.5 * z * z) / std::sqrt(2.0 * kPi);
  };
  return part(v) - part(v - 1.0);
}
double ClippedSlope(double v, double sigma) {
  auto phi = [&](double a) {
    const double z = a / sigma;
    if (z > kClipTail) return 1.0;
    if (z < -kClipTail) return 0.0;
    return 0.5 * std::erfc(-z / std::sqrt(2.0));
  };
  return phi(v) - phi(v - 1.0);
}

// Per-grain light gain bounds: an illumination gradient, a vignette or a light level off by up
// to 5x; never 0 (a gain of 0 would explain a grain by no light at all).
constexpr double kMinGain = 0.2, kMaxGain = 5.0;
constexpr double kGainPriorWidth = 1.0;  // in ln(gain)
// Levenberg-Marquardt stops when a full Gauss-Newton step would lower the cost (a sum of squares in
// noise units) by less.
constexpr double kConvergedCost = 1e-3;
constexpr double kOffsetPriorWidth = 0.05;  // fraction of full scale

void Blur(const std::vector<double>& sigmas, cv::Mat* m) {
  for (double s : sigmas) cv::GaussianBlur(*m, *m, cv::Size(0, 0), s, s, cv::BORDER_REFLECT);
}

// |sum f| / sum F_n of a grain's contacts with forces (fn, ft) per contact.
double Imbalance(const Grain& g, const std::vector<ContactForceFit>& f) {
  double sx = 0, sy = 0, sn = 0;
  for (size_t k = 0; k < g.contacts.size(); ++k) {
    const double ca = std::cos(g.contacts[k].angle_rad), sa = std::sin(g.contacts[k].angle_rad);
    sx += -f[k].normal_N * ca - f[k].tangential_N * sa;
    sy += -f[k].normal_N * sa + f[k].tangential_N * ca;
    sn += f[k].normal_N;
  }
  return sn > 0 ? std::hypot(sx, sy) / sn : 0.0;
}

// The patch half-width contact k of `g` is fitted with: `override_px` when >= 0 (the options'
// contact_half_width_px), else the contact's own; at most half the radius.
double FittedHalfWidth(const Grain& g, size_t k, double override_px) {
  return std::min(override_px >= 0 ? override_px : g.contacts[k].half_width_px, 0.5 * g.radius_px);
}

// One grain's forward model on its patch of the image.
class GrainModel {
 public:
  // With `bin` > 1 the model works on the grain's neighbourhood binned bin x bin (area
  // averages, as a camera with bin-times larger pixels would see it): the coarse level of the
  // search. The stress is always evaluated at the sub-samples' full-resolution positions.
  GrainModel(const cv::Mat& full,
             const Scene& scene,
             const Grain& g0,
             const ForceFitOptions& o,
             int bin = 1)
      : grain_(g0),
        full_grain_(g0),
        model_(MakePolarizedModel(scene)),
        blurs_(PolarizedBlurs(scene)),
        f_sigma_(scene.material.fringe_value_N_per_m),
        s_(o.sampling),
        contacts_(static_cast<int>(g0.contacts.size())),
        tangential_(o.tangential) {
    double blur = 0.0;
    for (double b : blurs_) blur += b * b;
    cv::Mat binned;
    if (bin > 1) {
      // The neighbourhood in full-resolution pixels, aligned to the bins.
      const int reach =
          static_cast<int>(std::ceil(g0.radius_px + 4.0 * std::sqrt(blur))) + 2 * bin + 2;
      const int x0 = std::max(0, (static_cast<int>(std::floor(g0.x_px)) - reach) / bin * bin);
      const int y0 = std::max(0, (static_cast<int>(std::floor(g0.y_px)) - reach) / bin * bin);
      const int x1 = std::min(full.cols, static_cast<int>(std::ceil(g0.x_px)) + reach);
      const int y1 = std::min(full.rows, static_cast<int>(std::ceil(g0.y_px)) + reach);
      const int bw = (x1 - x0) / bin, bh = (y1 - y0) / bin;
      if (bw < 3 || bh < 3)
        throw std::runtime_error("forces: grain " + std::to_string(g0.id) +
                                 " lies outside the image");
      cv::resize(full(cv::Rect(x0, y0, bw * bin, bh * bin)), binned, cv::Size(bw, bh), 0, 0,
                 cv::INTER_AREA);
      ox_ = x0;
      oy_ = y0;
      grain_.x_px = (g0.x_px - x0 + 0.5) / bin - 0.5;
      grain_.y_px = (g0.y_px - y0 + 0.5) / bin - 0.5;
      grain_.radius_px = g0.radius_px / bin;
      for (double& b : blurs_) b /= bin;
      blur /= bin * bin;
    }
    const cv::Mat& unit = bin > 1 ? binned : full;
    const Grain& g = grain_;
    const int margin = static_cast<int>(std::ceil(4.0 * std::sqrt(blur))) + 2;
    margin_ = margin;
    c0_ = std::max(0, static_cast<int>(std::floor(g.x_px - g.radius_px)) - margin);
    r0_ = std::max(0, static_cast<int>(std::floor(g.y_px - g.radius_px)) - margin);
    const int c1 =
        std::min(unit.cols - 1, static_cast<int>(std::ceil(g.x_px + g.radius_px)) + margin);
    const int r1 =
        std::min(unit.rows - 1, static_cast<int>(std::ceil(g.y_px + g.radius_px)) + margin);
    if (c1 < c0_ || r1 < r0_)
      throw std::runtime_error("forces: grain " + std::to_string(g.id) + " lies outside the image");
    w_ = c1 - c0_ + 1;
    h_ = r1 - r0_ + 1;
    observed_ = unit(cv::Rect(c0_, r0_, w_, h_)).clone();
    pad_ = std::max(o.rim_pad_px, RimWidth(scene) > 0 ? RimWidth(scene) + 1.0 : 0.0) / bin;
    if (bin > 1) pad_ = std::max(pad_, 1.0);
    // Sub-samples inside the disk, and per sub-sample and parameter the basis (sxx - syy, 2 sxy).
    px_per_mm_ = scene.image.px_per_mm;
    half_width_override_ = o.contact_half_width_px;
    std::vector<DiskStress> unit_loads;
    for (int k = 0; k < contacts_; ++k) {
      for (int t = 0; t < (tangential_ ? 2 : 1); ++t) unit_loads.push_back(UnitLoad(k, t));
    }
    params_ = static_cast<int>(unit_loads.size());
    const double r2 = g.radius_px * g.radius_px;
    for (int j = 0; j < h_; ++j) {
      for (int i = 0; i < w_; ++i) {
        for (int b = 0; b < s_; ++b) {
          const double y = r0_ + j - 0.5 + (b + 0.5) / s_;
          for (int a = 0; a < s_; ++a) {
            const double x = c0_ + i - 0.5 + (a + 0.5) / s_;
            const double dx = x - g.x_px, dy = y - g.y_px;
            if (dx * dx + dy * dy > r2) continue;
            pixel_of_.push_back(j * w_ + i);
            const double fx = (x + 0.5) * bin - 0.5 + ox_, fy = (y + 0.5) * bin - 0.5 + oy_;
            sample_xy_.push_back(fx);
            sample_xy_.push_back(fy);
            for (const DiskStress& d : unit_loads) {
              const Stress2 st = d.At(fx, fy);
              basis_.push_back(st.xx - st.yy);
              basis_.push_back(2.0 * st.xy);
            }
          }
        }
      }
    }
    coverage_ = cv::Mat(h_, w_, CV_64F, cv::Scalar(0.0));
    for (int p : pixel_of_) coverage_.at<double>(p / w_, p % w_) += 1.0 / (s_ * s_);
    // 1 / (sub-samples of each pixel in the disk): the mean order from a sum.
    per_sample_.assign(static_cast<size_t>(w_) * h_, 0.0);
    for (int p = 0; p < w_ * h_; ++p) {
      const double c = coverage_.ptr<double>()[p] * s_ * s_;
      per_sample_[p] = c > 0 ? 1.0 / c : 0.0;
    }
    // Pixel centres within R - pad: the residual's candidates.
    for (int j = 0; j < h_; ++j) {
      for (int i = 0; i < w_; ++i) {
        const double dx = c0_ + i - g.x_px, dy = r0_ + j - g.y_px;
        if (std::hypot(dx, dy) <= g.radius_px - pad_) inner_.push_back(j * w_ + i);
      }
    }
  }

  // Moves contact k to rim angle `angle` (full-resolution model, bin 1): only its basis columns
  // are recomputed, so an angle trial costs one contact's stress, not the grain's.
  void SetContactAngle(int k, double angle) {
    full_grain_.contacts[k].angle_rad = angle;
    grain_.contacts[k].angle_rad = angle;
    const int per_contact = tangential_ ? 2 : 1;
    std::vector<DiskStress> loads;
    for (int t = 0; t < per_contact; ++t) loads.push_back(UnitLoad(k, t));
    for (size_t s = 0; s < pixel_of_.size(); ++s) {
      for (int t = 0; t < per_contact; ++t) {
        const Stress2 st = loads[t].At(sample_xy_[2 * s], sample_xy_[2 * s + 1]);
        const size_t at = s * 2 * params_ + 2 * (k * per_contact + t);
        basis_[at] = st.xx - st.yy;
        basis_[at + 1] = 2.0 * st.xy;
      }
    }
  }

  int params() const { return params_; }
  int inner_pixels() const { return static_cast<int>(inner_.size()); }
  double observed(int p) const { return observed_.at<float>(p / w_, p % w_); }
  const std::vector<int>& inner() const { return inner_; }

  // Model intensity per patch pixel (blurred) and, when `jac` is given, its derivative per
  // force parameter (each a patch image, blurred). Pixels whose fringes the sampling cannot
  // follow take the oscillation average, as the renderer's unresolved pixels do, with no
  // derivative: every inner pixel stays in the residual whatever the forces. With `window`,
  // only the pixels inside it are computed (and blurred there).
  cv::Mat Render(const std::vector<double>& p,
                 std::vector<cv::Mat>* jac,
                 const cv::Rect* window = nullptr) const {
    const cv::Rect all(0, 0, w_, h_);
    const cv::Rect box = window ? (*window & all) : all;
    // Pass 1: u = sum p_j b_j per sub-sample (and |u|), and the mean fringe order per pixel.
    // The window test only when a window is given (no integer division per sub-sample else).
    const bool whole = box == all;
    auto outside = [&](int pix) {
      if (whole) return false;
      const int i = pix % w_, j = pix / w_;
      return i < box.x || j < box.y || i >= box.x + box.width || j >= box.y + box.height;
    };
    thread_local std::vector<double> u;
    u.resize(3 * pixel_of_.size());
    cv::Mat order(h_, w_, CV_64F, cv::Scalar(0.0));
    double* ord = order.ptr<double>();
    for (size_t k = 0; k < pixel_of_.size(); ++k) {
      const int pix = pixel_of_[k];
      if (outside(pix)) continue;
      const double* b = &basis_[k * 2 * params_];
      double u0 = 0.0, u1 = 0.0;
      for (int q = 0; q < params_; ++q) {
        u0 += p[q] * b[2 * q];
        u1 += p[q] * b[2 * q + 1];
      }
      const double mag = std::sqrt(u0 * u0 + u1 * u1);
      u[3 * k] = u0;
      u[3 * k + 1] = u1;
      u[3 * k + 2] = mag;
      ord[pix] += mag / f_sigma_ * per_sample_[pix];
    }
    const cv::Mat skip = UnresolvedFromOrders(order, box);
    cv::Mat m(h_, w_, CV_64F, cv::Scalar(0.0));
    thread_local std::vector<double*> jp;
    jp.assign(params_, nullptr);
    if (jac) {
      jac->resize(params_);
      for (int q = 0; q < params_; ++q) {
        cv::Mat& c = (*jac)[q];
        c.create(h_, w_, CV_64F);
        c.setTo(0.0);
        jp[q] = c.ptr<double>();
      }
    }
    const double inv = 1.0 / (s_ * s_);
    const uchar* sk = skip.ptr<uchar>();
    double* mv = m.ptr<double>();
    // A pixel's sub-samples are consecutive: their derivatives are summed here and written to
    // the Jacobian images once a pixel.
    thread_local std::vector<double> acc;
    acc.assign(params_, 0.0);
    int open = -1;  // the pixel acc holds
    auto flush = [&] {
      if (open < 0) return;
      for (int q = 0; q < params_; ++q) {
        jp[q][open] += acc[q];
        acc[q] = 0.0;
      }
      open = -1;
    };
    for (size_t k = 0; k < pixel_of_.size(); ++k) {
      const int pix = pixel_of_[k];
      if (sk[pix] || outside(pix)) continue;
      const double u0 = u[3 * k], u1 = u[3 * k + 1], mag = u[3 * k + 2];
      const double n = mag / f_sigma_;
      mv[pix] += inv * model_.Intensity(n);
      if (jac && mag > 0.0) {
        if (pix != open) {
          flush();
          open = pix;
        }
        const double* b = &basis_[k * 2 * params_];
        const double dn = inv * model_.Derivative(n) / (mag * f_sigma_);
        for (int q = 0; q < params_; ++q) acc[q] += dn * (u0 * b[2 * q] + u1 * b[2 * q + 1]);
      }
    }
    if (jac) flush();
    for (int j = box.y; j < box.y + box.height; ++j) {
      for (int i = box.x; i < box.x + box.width; ++i) {
        const int pix = j * w_ + i;
        const double cov = coverage_.ptr<double>()[pix];
        double& v = m.ptr<double>()[pix];
        if (sk[pix]) v = cov * model_.OscillationAverage();
        v += (1.0 - cov) * model_.background;
      }
    }
    cv::Mat roi = m(box);
    Blur(blurs_, &roi);
    if (jac) {
      for (auto& c : *jac) {
        cv::Mat r = c(box);
        Blur(blurs_, &r);
      }
    }
    return m;
  }

  // Pixels of the disk (inside `box`) whose fringes the sampling cannot follow (255): the
  // largest change of the mean order N to a 4-neighbour in the disk above sampling / 4.
  cv::Mat UnresolvedFromOrders(const cv::Mat& n, const cv::Rect& box) const {
    const double limit = 0.25 * s_;
    cv::Mat out(h_, w_, CV_8U, cv::Scalar(0));
    const double* cov = coverage_.ptr<double>();
    const double* nv = n.ptr<double>();
    uchar* o = out.ptr<uchar>();
    const int x1 = box.x + box.width, y1 = box.y + box.height;
    for (int j = box.y; j < y1; ++j) {
      for (int i = box.x; i < x1; ++i) {
        const int pix = j * w_ + i;
        if (cov[pix] <= 0.0) continue;
        const double c = nv[pix];
        double change = 0.0;
        if (i > box.x && cov[pix - 1] > 0.0) change = std::max(change, std::abs(nv[pix - 1] - c));
        if (i + 1 < x1 && cov[pix + 1] > 0.0) change = std::max(change, std::abs(nv[pix + 1] - c));
        if (j > box.y && cov[pix - w_] > 0.0) change = std::max(change, std::abs(nv[pix - w_] - c));
        if (j + 1 < y1 && cov[pix + w_] > 0.0)
          change = std::max(change, std::abs(nv[pix + w_] - c));
        if (change > limit) o[pix] = 255;
      }
    }
    return out;
  }

  // Inner pixels that are unresolved for forces `p`.
  int UnresolvedInner(const std::vector<double>& p) const {
    cv::Mat order(h_, w_, CV_64F, cv::Scalar(0.0));
    for (size_t k = 0; k < pixel_of_.size(); ++k) {
      const double* b = &basis_[k * 2 * params_];
      double u0 = 0.0, u1 = 0.0;
      for (int q = 0; q < params_; ++q) {
        u0 += p[q] * b[2 * q];
        u1 += p[q] * b[2 * q + 1];
      }
      order.ptr<double>()[pixel_of_[k]] +=
          std::sqrt(u0 * u0 + u1 * u1) / f_sigma_ * per_sample_[pixel_of_[k]];
    }
    const cv::Mat u = UnresolvedFromOrders(order, cv::Rect(0, 0, w_, h_));
    int n = 0;
    for (int pix : inner_) n += u.ptr<uchar>()[pix] != 0;
    return n;
  }

  // The patch window holding pixels `pixels` and the blur's reach around them.
  cv::Rect WindowAround(const std::vector<int>& pixels) const {
    int x0 = w_, y0 = h_, x1 = -1, y1 = -1;
    for (int pix : pixels) {
      x0 = std::min(x0, pix % w_);
      x1 = std::max(x1, pix % w_);
      y0 = std::min(y0, pix / w_);
      y1 = std::max(y1, pix / w_);
    }
    const int m = margin_;
    return cv::Rect(x0 - m, y0 - m, x1 - x0 + 1 + 2 * m, y1 - y0 + 1 + 2 * m) &
           cv::Rect(0, 0, w_, h_);
  }

  // Inner pixels within `share` x R of contact k's rim point.
  std::vector<int> NearContact(int k, double share) const {
    const double ax = grain_.x_px + grain_.radius_px * std::cos(grain_.contacts[k].angle_rad) - c0_;
    const double ay = grain_.y_px + grain_.radius_px * std::sin(grain_.contacts[k].angle_rad) - r0_;
    std::vector<int> out;
    for (int pix : inner_) {
      if (std::hypot(pix % w_ - ax, pix / w_ - ay) <= share * grain_.radius_px) out.push_back(pix);
    }
    return out;
  }

  // Force on the grain of parameter q at unit value (x, y), and its tangential share.
  void Direction(int q, double* fx, double* fy, double* ft) const {
    const int k = tangential_ ? q / 2 : q;
    const bool t = tangential_ && q % 2 == 1;
    const double ca = std::cos(grain_.contacts[k].angle_rad),
                 sa = std::sin(grain_.contacts[k].angle_rad);
    *fx = t ? -sa : -ca;
    *fy = t ? ca : -sa;
    *ft = t ? 1.0 : 0.0;
  }
  bool IsNormal(int q) const { return !tangential_ || q % 2 == 0; }
  int ContactOf(int q) const { return tangential_ ? q / 2 : q; }
  int contacts() const { return contacts_; }

  // G^2 (mean squared gradient of the observed patch) in a disk of 0.2 R at 0.75 R towards each
  // contact.
  std::vector<double> ContactG2() const { return ContactG2Of(observed_, -1); }
  // The same of a patch image (any depth), for every contact or only contact `only`.
  std::vector<double> ContactG2Of(const cv::Mat& image, int only) const {
    cv::Mat patch = image, gx, gy;
    if (image.depth() != CV_32F) image.convertTo(patch, CV_32F);
    cv::Sobel(patch, gx, CV_32F, 1, 0, 3, 0.125);
    cv::Sobel(patch, gy, CV_32F, 0, 1, 3, 0.125);
    std::vector<double> out;
    for (size_t ci = 0; ci < grain_.contacts.size(); ++ci) {
      const Contact& c = grain_.contacts[ci];
      if (only >= 0 && static_cast<int>(ci) != only) {
        out.push_back(0.0);
        continue;
      }
      const double cx = grain_.x_px + 0.75 * grain_.radius_px * std::cos(c.angle_rad) - c0_;
      const double cy = grain_.y_px + 0.75 * grain_.radius_px * std::sin(c.angle_rad) - r0_;
      const double rr = 0.2 * grain_.radius_px;
      double sum = 0.0;
      int n = 0;
      for (int j = std::max(0, static_cast<int>(cy - rr));
           j <= std::min(h_ - 1, static_cast<int>(cy + rr)); ++j) {
        for (int i = std::max(0, static_cast<int>(cx - rr));
             i <= std::min(w_ - 1, static_cast<int>(cx + rr)); ++i) {
          if (std::hypot(i - cx, j - cy) > rr) continue;
          const float a = gx.at<float>(j, i), b = gy.at<float>(j, i);
          sum += a * a + b * b;
          ++n;
        }
      }
      out.push_back(n > 0 ? sum / n : 0.0);
    }
    return out;
  }

  // G^2 (mean squared Sobel gradient, the same 1/8 scale) of a patch image over the inner pixels
  // (centres within R - pad): the redrawn grain's against the measured one's.
  double InnerG2(const cv::Mat& image) const {
    cv::Mat patch = image, gx, gy;
    if (image.depth() != CV_32F) image.convertTo(patch, CV_32F);
    cv::Sobel(patch, gx, CV_32F, 1, 0, 3, 0.125);
    cv::Sobel(patch, gy, CV_32F, 0, 1, 3, 0.125);
    double sum = 0.0;
    for (int pix : inner_) {
      const float a = gx.ptr<float>()[pix], b = gy.ptr<float>()[pix];
      sum += static_cast<double>(a) * a + static_cast<double>(b) * b;
    }
    return inner_.empty() ? 0.0 : sum / static_cast<double>(inner_.size());
  }
  const cv::Mat& observed_patch() const { return observed_; }

  double f_sigma() const { return f_sigma_; }
  int pixel_count() const { return w_ * h_; }  // of the model's patch

 private:
  // The unit load of contact k of the full-resolution grain: normal (t 0) or tangential (t 1),
  // over the contact's patch (the options' half-width when given, at most R / 2).
  DiskStress UnitLoad(int k, int t) const {
    Grain one = full_grain_;
    one.contacts.assign(1, full_grain_.contacts[k]);
    one.contacts[0].half_width_px =
        FittedHalfWidth(full_grain_, static_cast<size_t>(k), half_width_override_);
    one.contacts[0].normal_N = t == 0 ? 1.0 : 0.0;
    one.contacts[0].tangential_N = t == 0 ? 0.0 : 1.0;
    return DiskStress(one, px_per_mm_);
  }

 public:
  int patch_width() const { return w_; }

 private:
  Grain grain_;       // in the model's pixels (binned when bin > 1)
  Grain full_grain_;  // at full resolution
  double px_per_mm_ = 1.0;
  double half_width_override_ = -1.0;
  std::vector<double> sample_xy_;  // full-resolution position of each sub-sample
  PolarizedModel model_;
  std::vector<double> blurs_;
  double f_sigma_;
  int s_;
  int contacts_;
  bool tangential_;
  int ox_ = 0, oy_ = 0;  // full-resolution origin of the binned neighbourhood
  int params_ = 0;
  int c0_ = 0, r0_ = 0, w_ = 0, h_ = 0;
  double pad_ = 0.0;
  cv::Mat observed_;
  cv::Mat coverage_;
  std::vector<double> per_sample_;
  int margin_ = 2;
  std::vector<int> pixel_of_;
  std::vector<double> basis_;
  std::vector<int> inner_;
};

struct Solution {
  std::vector<double> p;  // force parameters
  double gain = 1.0, offset = 0.0;
  double cost = std::numeric_limits<double>::infinity();  // sum of squared normalised residuals
  int iterations = 0;
  std::vector<int> pixels;
  Eigen::MatrixXd jtj;  // at the solution, for the covariance
};

class Solver {
 public:
  Solver(const GrainModel& m, const ForceFitOptions& o, double noise, double clip_sigma)
      : m_(m), o_(o), inv_sigma_(1.0 / noise), clip_sigma_(clip_sigma) {}

  // The predicted pixel from the light model's value v (clipped mean), and its slope.
  double Predict(double v) const { return clip_sigma_ > 0 ? ClippedMean(v, clip_sigma_) : v; }
  double Slope(double v) const { return clip_sigma_ > 0 ? ClippedSlope(v, clip_sigma_) : 1.0; }

  // Residual vector and (optionally) its Jacobian over forces, gain, offset.
  Eigen::VectorXd Residual(const std::vector<double>& p,
                           double gain,
                           double offset,
                           const std::vector<int>& pixels,
                           double f_ref,
                           Eigen::MatrixXd* jac) const {
    std::vector<cv::Mat> cols;
    const cv::Mat model = m_.Render(p, jac ? &cols : nullptr);
    const int np = m_.params(), nl = o_.fit_light ? 2 : 0;
    const int rows = static_cast<int>(pixels.size()) + 3 + nl;
    Eigen::VectorXd r(rows);
    if (jac) *jac = Eigen::MatrixXd::Zero(rows, np + nl);
    for (size_t k = 0; k < pixels.size(); ++k) {
      const int pix = pixels[k];
      const double mv = model.ptr<double>()[pix];
      const double v = gain * mv + offset;
      r[k] = (Predict(v) - m_.observed(pix)) * inv_sigma_;
      if (jac) {
        const double sl = Slope(v) * inv_sigma_;
        for (int q = 0; q < np; ++q) (*jac)(k, q) = gain * cols[q].ptr<double>()[pix] * sl;
        if (nl) {
          (*jac)(k, np) = mv * sl;
          (*jac)(k, np + 1) = sl;
        }
      }
    }
    // Newton's laws, weighted: an imbalance of balance_tolerance x f_ref costs one noise unit.
    const double wb = 1.0 / (o_.balance_tolerance * f_ref);
    double sx = 0, sy = 0, st = 0;
    const int b0 = static_cast<int>(pixels.size());
    for (int q = 0; q < np; ++q) {
      double fx, fy, ft;
      m_.Direction(q, &fx, &fy, &ft);
      sx += p[q] * fx;
      sy += p[q] * fy;
      st += p[q] * ft;
      if (jac) {
        (*jac)(b0, q) = wb * fx;
        (*jac)(b0 + 1, q) = wb * fy;
        (*jac)(b0 + 2, q) = wb * ft;
      }
    }
    r[b0] = wb * sx;
    r[b0 + 1] = wb * sy;
    r[b0 + 2] = wb * st;
    if (nl) {
      // Weak priors on the light: a gain e times off, or an offset of 0.05, cost one noise unit.
      // Without them a grain could be "explained" by huge forces whose fringes no sampling
      // resolves (the oscillation average) dimmed to the grain's level.
      r[b0 + 3] = std::log(gain) / kGainPriorWidth;
      r[b0 + 4] = offset / kOffsetPriorWidth;
      if (jac) {
        (*jac)(b0 + 3, np) = 1.0 / (gain * kGainPriorWidth);
        (*jac)(b0 + 4, np + 1) = 1.0 / kOffsetPriorWidth;
      }
    }
    return r;
  }

  // Levenberg-Marquardt from `start`, normal forces projected onto >= 0, gain onto > 0.
  Solution Run(std::vector<double> p, double gain, double offset) const {
    Solution best;
    double f_ref = 0.0;
    for (int q = 0; q < m_.params(); ++q) {
      if (m_.IsNormal(q)) f_ref += std::abs(p[q]);
    }
    f_ref = std::max(f_ref, 1e-9);
    const int np = m_.params(), nl = o_.fit_light ? 2 : 0;
    double lambda = 1e-3;
    int it = 0;
    for (int round = 0; round < 1; ++round) {
      const std::vector<int>& pixels = m_.inner();
      if (pixels.size() < static_cast<size_t>(np + nl + 3)) break;
      Eigen::MatrixXd j;
      Eigen::VectorXd r = Residual(p, gain, offset, pixels, f_ref, &j);
      double cost = r.squaredNorm();
      for (int k = 0; k < o_.max_iterations; ++k, ++it) {
        const Eigen::MatrixXd jtj = j.transpose() * j;
        const Eigen::VectorXd g = j.transpose() * r;
        // Projected Levenberg-Marquardt: a normal force held at 0, or the gain held at its
        // bound, with the gradient pushing it beyond, is fixed for this iteration. A step
        // solved with it free would move it where the projection cannot follow, and the other
        // parameters' share of that step is then wrong: the fit crawls (0.5 of a predicted 250
        // per iteration on real frames) until the iteration cap.
        std::vector<int> free;
        for (int q = 0; q < jtj.rows(); ++q) {
          const bool normal_at_zero = q < np && m_.IsNormal(q) && p[q] <= 0.0 && g[q] > 0.0;
          const bool gain_at_bound =
              nl && q == np &&
              ((gain <= kMinGain && g[q] > 0.0) || (gain >= kMaxGain && g[q] < 0.0));
          if (!normal_at_zero && !gain_at_bound) free.push_back(q);
        }
        if (free.empty()) break;  // every parameter held at its bound: a KKT point
        const Eigen::MatrixXd jf = jtj(free, free);
        const Eigen::VectorXd gf = g(free);
        // Converged when a full Gauss-Newton step would lower the cost by less than
        // kConvergedCost times the misfit (the Newton decrement, in noise units scaled by chi^2
        // when above 1, as the standard errors are: the forces are within ~0.03 standard errors
        // of the minimum). A grain the model explains only to chi^2 20 is not refined to a
        // precision 20 times finer than its errors.
        if (k > 0) {
          const Eigen::VectorXd newton = jf.ldlt().solve(-gf);
          const double misfit = std::max(1.0, cost / static_cast<double>(pixels.size()));
          if (newton.allFinite() && -gf.dot(newton) < kConvergedCost * misfit) break;
        }
        bool improved = false;
        for (int tries = 0; tries < 12 && !improved; ++tries) {
          Eigen::MatrixXd a = jf;
          for (int d = 0; d < a.rows(); ++d) a(d, d) += lambda * std::max(jf(d, d), 1e-12);
          const Eigen::VectorXd free_step = a.ldlt().solve(-gf);
          Eigen::VectorXd step = Eigen::VectorXd::Zero(jtj.rows());
          step(free) = free_step;
          std::vector<double> p2 = p;
          for (int q = 0; q < np; ++q) {
            p2[q] += step[q];
            if (m_.IsNormal(q)) p2[q] = std::max(0.0, p2[q]);
          }
          const double g2 = nl ? std::clamp(gain + step[np], kMinGain, kMaxGain) : gain;
          const double o2 = nl ? std::clamp(offset + step[np + 1], -0.5, 0.5) : offset;
          // The trial's residual with its Jacobian: most steps are taken (lambda falls after
          // each), and one render with derivatives costs less than a plain one and then a
          // second with them.
          Eigen::MatrixXd j2;
          Eigen::VectorXd r2 = Residual(p2, g2, o2, pixels, f_ref, &j2);
          const double c2 = r2.squaredNorm();
          if (c2 < cost) {
            const double gain_rel = (cost - c2) / std::max(cost, 1e-300);
            p = std::move(p2);
            gain = g2;
            offset = o2;
            r = std::move(r2);
            j = std::move(j2);
            cost = c2;
            lambda = std::max(1e-9, lambda * 0.3);
            improved = true;
            if (gain_rel < 1e-10) k = o_.max_iterations;  // converged
          } else {
            lambda *= 10.0;
          }
        }
        if (!improved) break;
      }
      best.p = p;
      best.gain = gain;
      best.offset = offset;
      best.cost = cost;
      best.pixels = pixels;
      best.jtj = j.transpose() * j;
    }
    best.iterations = it;
    return best;
  }

  // Cost of forces p with the gain and offset solved linearly, on `pixels`.
  double LinearLightCost(const std::vector<double>& p,
                         const std::vector<int>& pixels,
                         double* gain,
                         double* offset,
                         const cv::Rect* window = nullptr) const {
    const cv::Mat model = m_.Render(p, nullptr, window);
    double g = 1.0, o = 0.0;
    if (o_.fit_light) {
      double sm = 0, so = 0, smm = 0, smo = 0;
      for (int pix : pixels) {
        const double mv = model.ptr<double>()[pix], ov = m_.observed(pix);
        sm += mv;
        so += ov;
        smm += mv * mv;
        smo += mv * ov;
      }
      const double n = static_cast<double>(pixels.size());
      const double det = n * smm - sm * sm;
      if (det > 1e-12) {
        g = std::clamp((n * smo - sm * so) / det, kMinGain, kMaxGain);
        o = std::clamp((so - g * sm) / n, -0.5, 0.5);
      }
    }
    double cost = 0.0;
    for (int pix : pixels) {
      const double d = Predict(g * model.ptr<double>()[pix] + o) - m_.observed(pix);
      cost += d * d;
    }
    if (o_.fit_light) {
      const double sigma2 = 1.0 / (inv_sigma_ * inv_sigma_);
      cost += sigma2 *
              (std::pow(std::log(g) / kGainPriorWidth, 2) + std::pow(o / kOffsetPriorWidth, 2));
    }
    *gain = g;
    *offset = o;
    return cost;
  }

  // Cost of equal normal forces f (tangential 0), gain and offset solved linearly, on `pixels`.
  double GridCost(double f, const std::vector<int>& pixels, double* gain, double* offset) const {
    std::vector<double> p(m_.params(), 0.0);
    for (int q = 0; q < m_.params(); ++q) {
      if (m_.IsNormal(q)) p[q] = f;
    }
    return LinearLightCost(p, pixels, gain, offset);
  }

 private:
  const GrainModel& m_;
  const ForceFitOptions& o_;
  double inv_sigma_;
  double clip_sigma_;
};

// Contact by contact, kScanSweeps sweeps: each normal force alone over a log grid (0 first when
// `with_zero`, then 1/30 to 30 x `scale`), the others held, scored by
// score(forces, contact, pixels within 0.45 R of it, their render window), lower better; the
// best value kept. Returns the forces.
template <typename Score>
std::vector<double> ScanContacts(
    const GrainModel& m, std::vector<double> p, double scale, bool with_zero, const Score& score) {
  for (int sweep = 0; sweep < kScanSweeps; ++sweep) {
    for (int q = 0; q < m.params(); ++q) {
      if (!m.IsNormal(q)) continue;
      const int k = m.ContactOf(q);
      const std::vector<int> near = m.NearContact(k, 0.45);
      if (near.size() < 8) continue;
      const cv::Rect window = m.WindowAround(near);
      double best_v = p[q], best_c = std::numeric_limits<double>::infinity();
      for (int i = with_zero ? 0 : 1; i <= kScanPoints; ++i) {
        p[q] = i == 0 ? 0.0 : scale / 30.0 * std::pow(900.0, (i - 1.0) / (kScanPoints - 1.0));
        const double c = score(p, k, near, window);
        if (c < best_c) {
          best_c = c;
          best_v = p[q];
        }
      }
      p[q] = best_v;
    }
  }
  return p;
}

bool Distinct(const std::vector<double>& a, const std::vector<double>& b) {
  double top = 0.0, diff = 0.0;
  for (size_t i = 0; i < a.size(); ++i) {
    top = std::max({top, std::abs(a[i]), std::abs(b[i])});
    diff = std::max(diff, std::abs(a[i] - b[i]));
  }
  return diff > kDistinctSolutions * std::max(top, 1e-12);
}

std::vector<ContactForceFit> ToContacts(const GrainModel& m,
                                        const std::vector<double>& p,
                                        const std::vector<double>& se) {
  std::vector<ContactForceFit> out(m.contacts());
  for (int q = 0; q < m.params(); ++q) {
    ContactForceFit& c = out[m.ContactOf(q)];
    if (m.IsNormal(q)) {
      c.normal_N = p[q];
      if (!se.empty()) c.normal_se_N = se[q];
    } else {
      c.tangential_N = p[q];
      if (!se.empty()) c.tangential_se_N = se[q];
    }
  }
  return out;
}

}  // namespace

void ForceFitOptions::Check() const {
  if (sampling < 1 || sampling > 8) Fail("sampling", std::to_string(sampling), "in 1..8");
  if (!(rim_pad_px >= 0 && rim_pad_px <= 100))
    Fail("rim_pad_px", FormatValue(rim_pad_px), "in [0, 100]");
  if (!(balance_tolerance > 0 && balance_tolerance <= 1))
    Fail("balance_tolerance", FormatValue(balance_tolerance), "in (0, 1]");
  if (restarts < 1 || restarts > 10) Fail("restarts", std::to_string(restarts), "in 1..10");
  if (max_iterations < 1 || max_iterations > 1000)
    Fail("max_iterations", std::to_string(max_iterations), "in 1..1000");
  if (!(ambiguity_tolerance >= 0 && ambiguity_tolerance <= 1))
    Fail("ambiguity_tolerance", FormatValue(ambiguity_tolerance), "in [0, 1]");
  if (!(noise_sigma >= 0 && noise_sigma < 1))
    Fail("noise_sigma", FormatValue(noise_sigma), "in [0, 1)");
  if (threads < 1 || threads > 256) Fail("threads", std::to_string(threads), "in 1..256");
  if (!(coarse_radius_px >= 0 && coarse_radius_px <= 1000))
    Fail("coarse_radius_px", FormatValue(coarse_radius_px), "in [0, 1000]");
  if (!(angle_bound_rad >= 0 && angle_bound_rad <= 0.3))
    Fail("angle_bound_rad", FormatValue(angle_bound_rad), "in [0, 0.3]");
  if (!(contact_half_width_px >= -1 && contact_half_width_px <= 1000))
    Fail("contact_half_width_px", FormatValue(contact_half_width_px), "in [-1, 1000]");
  if (!(camera_exponent > 0 && camera_exponent <= 10))
    Fail("camera_exponent", FormatValue(camera_exponent), "in (0, 10]");
}

std::string ToString(CameraResponse response) {
  switch (response) {
    case CameraResponse::kAuto:
      return "auto";
    case CameraResponse::kLinear:
      return "linear";
    case CameraResponse::kSrgb:
      return "srgb";
    case CameraResponse::kPower:
      return "power";
  }
  return "?";
}

CameraResponse CameraResponseFromString(const std::string& name) {
  return EnumFromName(name,
                      {CameraResponse::kAuto, CameraResponse::kLinear, CameraResponse::kSrgb,
                       CameraResponse::kPower},
                      "camera response");
}

std::string ToString(AngleSearch search) {
  switch (search) {
    case AngleSearch::kFull:
      return "full";
    case AngleSearch::kCoarse:
      return "coarse";
  }
  return "?";
}

AngleSearch AngleSearchFromString(const std::string& name) {
  return EnumFromName(name, {AngleSearch::kFull, AngleSearch::kCoarse}, "angle search");
}

cv::Mat ToLinearLight(const cv::Mat& unit, CameraResponse response, double exponent) {
  if (unit.depth() != CV_32F || unit.channels() != 1)
    throw std::invalid_argument("ToLinearLight: the image must be one float channel");
  switch (response) {
    case CameraResponse::kLinear:
      return unit;
    case CameraResponse::kAuto:
      throw std::invalid_argument("ToLinearLight: resolve the camera response first");
    case CameraResponse::kSrgb:
    case CameraResponse::kPower:
      break;
  }
  // A table over [0, 1] in 2^16 steps, interpolated: exact for 8- and 16-bit input.
  constexpr int kSteps = 65535;
  std::vector<float> table(kSteps + 1);
  for (int k = 0; k <= kSteps; ++k) {
    const double v = static_cast<double>(k) / kSteps;
    table[k] =
        static_cast<float>(response == CameraResponse::kSrgb
                               ? (v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4))
                               : std::pow(v, 1.0 / exponent));
  }
  cv::Mat out(unit.size(), CV_32F);
  for (int r = 0; r < unit.rows; ++r) {
    const float* in = unit.ptr<float>(r);
    float* o = out.ptr<float>(r);
    for (int c = 0; c < unit.cols; ++c) {
      const double x = std::clamp(static_cast<double>(in[c]), 0.0, 1.0) * kSteps;
      const int k = std::min(kSteps - 1, static_cast<int>(x));
      const double t = x - k;
      o[c] = static_cast<float>((1.0 - t) * table[k] + t * table[k + 1]);
    }
  }
  return out;
}

CameraResponse ResolveCameraResponse(CameraResponse response,
                                     const Scene& scene,
                                     double* exponent) {
  if (response != CameraResponse::kAuto) return response;
  for (const Effect& e : scene.effects) {
    if (e.type == EffectType::kGamma && e.AppliesTo(ImageKind::kPolarized) && e.gamma != 1.0) {
      *exponent = e.gamma;
      return CameraResponse::kPower;
    }
  }
  return CameraResponse::kLinear;
}

nlohmann::json ForceFitOptionsToJson(const ForceFitOptions& o) {
  return {{"tangential", o.tangential},
          {"sampling", o.sampling},
          {"rim_pad_px", o.rim_pad_px},
          {"balance_tolerance", o.balance_tolerance},
          {"restarts", o.restarts},
          {"max_iterations", o.max_iterations},
          {"fit_light", o.fit_light},
          {"ambiguity_tolerance", o.ambiguity_tolerance},
          {"noise_sigma", o.noise_sigma},
          {"threads", o.threads},
          {"network", o.network},
          {"coarse_radius_px", o.coarse_radius_px},
          {"warm_start", o.warm_start},
          {"angle_bound_rad", o.angle_bound_rad},
          {"angle_search", ToString(o.angle_search)},
          {"contact_half_width_px", o.contact_half_width_px},
          {"camera_response", ToString(o.camera_response)},
          {"camera_exponent", o.camera_exponent}};
}

ForceFitOptions ForceFitOptionsFromJson(const nlohmann::json& json, const std::string& source) {
  JsonObjectReader r(json, "", source);
  ForceFitOptions o;
  o.tangential = r.Bool("tangential", o.tangential);
  o.sampling = r.Integer("sampling", o.sampling, -1000, 1000);
  o.rim_pad_px = r.Number("rim_pad_px", o.rim_pad_px, Bounds::Any());
  o.balance_tolerance = r.Number("balance_tolerance", o.balance_tolerance, Bounds::Any());
  o.restarts = r.Integer("restarts", o.restarts, -1000, 1000);
  o.max_iterations = r.Integer("max_iterations", o.max_iterations, -100000, 100000);
  o.fit_light = r.Bool("fit_light", o.fit_light);
  o.ambiguity_tolerance = r.Number("ambiguity_tolerance", o.ambiguity_tolerance, Bounds::Any());
  o.noise_sigma = r.Number("noise_sigma", o.noise_sigma, Bounds::Any());
  o.threads = r.Integer("threads", o.threads, -1000, 1000);
  o.network = r.Bool("network", o.network);
  o.coarse_radius_px = r.Number("coarse_radius_px", o.coarse_radius_px, Bounds::Any());
  o.warm_start = r.Bool("warm_start", o.warm_start);
  o.angle_bound_rad = r.Number("angle_bound_rad", o.angle_bound_rad, Bounds::Any());
  o.angle_search =
      AngleSearchFromString(r.Choice("angle_search", ToString(o.angle_search), {"full", "coarse"}));
  o.contact_half_width_px =
      r.Number("contact_half_width_px", o.contact_half_width_px, Bounds::Any());
  o.camera_response = CameraResponseFromString(r.Choice(
      "camera_response", ToString(o.camera_response), {"auto", "linear", "srgb", "power"}));
  o.camera_exponent = r.Number("camera_exponent", o.camera_exponent, Bounds::Any());
  r.Finish();
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(source + ": " + e.what());
  }
  return o;
}

namespace {

// No load at all, the light solved linearly: exact for an unloaded grain. `jtj`: also the normal
// matrix (the covariance of a kept solution needs it; a comparison does not).
Solution ZeroLoad(const GrainModel& m, const Solver& solver, bool jtj) {
  Solution zero;
  zero.p.assign(m.params(), 0.0);
  solver.LinearLightCost(zero.p, m.inner(), &zero.gain, &zero.offset);
  zero.pixels = m.inner();
  Eigen::MatrixXd j;
  const Eigen::VectorXd r =
      solver.Residual(zero.p, zero.gain, zero.offset, zero.pixels, 1.0, jtj ? &j : nullptr);
  zero.cost = r.squaredNorm();
  if (jtj) zero.jtj = j.transpose() * j;
  return zero;
}

bool ByCost(const Solution& a, const Solution& b) { return a.cost < b.cost; }

// One grain's fit: the image in [0, 1], the grain, the options, the noise per full-resolution
// pixel and the binning the search runs at (1: full resolution).
struct GrainFitInput {
  const cv::Mat& unit;
  const Scene& scene;
  const Grain& grain;
  const ForceFitOptions& options;
  double noise = 0.0;
  int bin = 1;
};

// The model and solver every figure of the fit comes from: the search's, or one at full
// resolution when the search ran binned, replaced by the angle refinement's when it moves a
// contact. A solver refers to its model: each pair lives as long as the fit.
struct FineModel {
  const GrainModel* m = nullptr;
  const Solver* s = nullptr;
  std::unique_ptr<GrainModel> full_model, angle_model;
  std::unique_ptr<Solver> full_solver, angle_solver;
};

// The equal-normal-force grid: each force's cost on the pixels it resolves and its light, and
// the local minima of the cost, best first (at most `restarts`).
struct ForceGrid {
  std::vector<double> f, cost, gain, offset;
  std::vector<int> minima;
};

// The warm start: the scene's forces, light solved for them, refined at full resolution; none
// when the scene gives no force.
std::optional<Solution> WarmStart(const GrainFitInput& in, const GrainModel& fm, const Solver& fs) {
  std::optional<Solution> warm;
  std::vector<double> p(fm.params(), 0.0);
  bool any = false;
  for (int q = 0; q < fm.params(); ++q) {
    const Contact& c = in.grain.contacts[fm.ContactOf(q)];
    p[q] = fm.IsNormal(q) ? std::max(0.0, c.normal_N) : c.tangential_N;
    any = any || p[q] != 0.0;
  }
  if (any) {
    double gn = 1.0, of = 0.0;
    if (in.options.fit_light) fs.LinearLightCost(p, fm.inner(), &gn, &of);
    warm = fs.Run(p, gn, of);
  }
  return warm;
}

// Grid of equal normal forces, each on the pixels it resolves.
ForceGrid EqualForceGrid(const GrainFitInput& in, const GrainModel& m, const Solver& solver) {
  const double d_m = 2.0 * in.grain.radius_px / (in.scene.image.px_per_mm * 1e3);
  ForceGrid grid;
  for (int k = 0; k < kGridPoints; ++k) {
    const double order =
        kGridLowestOrder * std::pow(kGridHighestOrder / kGridLowestOrder, k / (kGridPoints - 1.0));
    const double f = order * kPi * d_m * m.f_sigma() / 8.0;
    std::vector<double> p(m.params(), 0.0);
    for (int q = 0; q < m.params(); ++q) {
      if (m.IsNormal(q)) p[q] = f;
    }
    double gn = 1, of = 0;
    const double c = solver.GridCost(f, m.inner(), &gn, &of);
    grid.f.push_back(f);
    grid.cost.push_back(c);
    grid.gain.push_back(gn);
    grid.offset.push_back(of);
  }
  std::vector<int>& minima = grid.minima;
  const std::vector<double>& grid_cost = grid.cost;
  for (int k = 0; k < kGridPoints; ++k) {
    const bool left = k == 0 || grid_cost[k] <= grid_cost[k - 1];
    const bool right = k + 1 == kGridPoints || grid_cost[k] <= grid_cost[k + 1];
    if (left && right) minima.push_back(k);
  }
  std::sort(minima.begin(), minima.end(),
            [&](int a, int b) { return grid_cost[a] < grid_cost[b]; });
  if (minima.size() > static_cast<size_t>(in.options.restarts)) {
    minima.resize(in.options.restarts);
  }
  return grid;
}

// Solutions from the grid: no load at all, each minimum with equal forces, and the best minimum
// reweighted per contact by the fringe energy near it.
void GridSolutions(const GrainFitInput& in,
                   const GrainModel& m,
                   const Solver& solver,
                   const ForceGrid& grid,
                   std::vector<Solution>* solutions) {
  const ForceFitOptions& options = in.options;
  auto start_from = [&](const std::vector<double>& weights, int k) {
    std::vector<double> p(m.params(), 0.0);
    for (int q = 0; q < m.params(); ++q) {
      if (m.IsNormal(q)) p[q] = grid.f[k] * weights[m.ContactOf(q)];
    }
    solutions->push_back(solver.Run(p, options.fit_light ? grid.gain[k] : 1.0,
                                    options.fit_light ? grid.offset[k] : 0.0));
  };
  // No load at all: exact for an unloaded grain, where every loaded start could end in forces so
  // large that no fringe is resolved, dimmed to the grain's level (a tie in the likelihood).
  solutions->push_back(ZeroLoad(m, solver, true));
  const std::vector<double> equal(m.contacts(), 1.0);
  for (int k : grid.minima) start_from(equal, k);
  if (!grid.minima.empty() && m.contacts() > 1) {
    // The best grid start reweighted per contact by the fringe energy near it (G^2 grows as the
    // square of the load there).
    const std::vector<double> g2 = m.ContactG2();
    double mean = 0.0;
    for (double v : g2) mean += std::sqrt(v);
    mean /= g2.size();
    if (mean > 0) {
      std::vector<double> w;
      for (double v : g2) w.push_back(std::sqrt(v) / mean);
      start_from(w, grid.minima.front());
    }
  }
}

// G^2 matching: each contact's normal force alone over the log grid so that the model's G^2
// near it (gain^2 x, plus the noise's own 0.375 sigma^2 of this Sobel) equals the image's.
// G^2 grows with the load where sin^2 repeats: a start that fringe matching alone cannot give
// a grain with many fringes.
// Only where the fits so far leave the grain poorly explained (chi^2 above kPoorChi2): a grain
// whose fit reaches the noise needs no other basin, and the scans cost as much as the rest.
void G2MatchingSolution(const GrainFitInput& in,
                        const GrainModel& m,
                        const Solver& solver,
                        const ForceGrid& grid,
                        std::vector<Solution>* solutions) {
  auto best_chi2 = [&] {
    double best = std::numeric_limits<double>::infinity();
    for (const Solution& x : *solutions)
      best = std::min(best, x.cost / std::max<size_t>(1, x.pixels.size()));
    return best;
  };
  if (!(!grid.minima.empty() && m.contacts() > 1 && best_chi2() > kPoorChi2)) return;
  const double noise = in.noise;
  const int bin = in.bin;
  const std::vector<double> observed_g2 = m.ContactG2();
  std::vector<double> p(m.params(), 0.0);
  const double f0 = grid.f[grid.minima.front()],
               gain = in.options.fit_light ? grid.gain[grid.minima.front()] : 1.0;
  for (int q = 0; q < m.params(); ++q) {
    if (m.IsNormal(q)) p[q] = f0;
  }
  const double noise_g2 = 0.375 * (noise / bin) * (noise / bin);
  p = ScanContacts(m, p, f0, false,
                   [&](const std::vector<double>& trial, int k, const std::vector<int>&,
                       const cv::Rect& window) {
                     const cv::Mat model = m.Render(trial, nullptr, &window);
                     const double g2 = gain * gain * m.ContactG2Of(model, k)[k] + noise_g2;
                     return std::abs(std::log(g2 + 1e-12) - std::log(observed_g2[k] + 1e-12));
                   });
  double gn = 1.0, of = 0.0;
  solver.LinearLightCost(p, m.inner(), &gn, &of);
  solutions->push_back(solver.Run(p, gn, of));
  std::sort(solutions->begin(), solutions->end(), ByCost);
}

// Contact by contact from the best solution: each contact's normal force alone over a log grid
// (0 and 1/30 to 30 x the grain's mean), the others held, scored on the pixels near that
// contact only (within 0.45 R of it: its own Flamant field dominates there), two sweeps; then
// Levenberg-Marquardt on the whole grain. Equal-force starts leave grains whose contacts
// differ by 20x, with many fringes, in a wrong basin.
void ContactScanSolution(const GrainModel& m,
                         const Solver& solver,
                         std::vector<Solution>* solutions) {
  if (m.contacts() <= 1) return;
  std::vector<double> p = solutions->front().p;
  double mean = 0.0;
  for (int q = 0; q < m.params(); ++q) {
    if (m.IsNormal(q))
      mean += p[q] / m.contacts();
    else
      p[q] = 0.0;  // scanned as normal loads; the tangential ones come back in the fit
  }
  if (!(mean > 0.0)) return;
  p = ScanContacts(m, p, mean, true,
                   [&](const std::vector<double>& trial, int, const std::vector<int>& near,
                       const cv::Rect& window) {
                     double g2 = 1, o2 = 0;
                     return solver.LinearLightCost(trial, near, &g2, &o2, &window);
                   });
  double gn = 1.0, of = 0.0;
  solver.LinearLightCost(p, m.inner(), &gn, &of);
  solutions->push_back(solver.Run(p, gn, of));
  std::sort(solutions->begin(), solutions->end(), ByCost);
}

// The search on model `m`: solutions from the equal-force grid, G^2 matching and the contact
// scan, best first. False when none has a finite cost.
bool SearchSolutions(const GrainFitInput& in,
                     const GrainModel& m,
                     const Solver& solver,
                     std::vector<Solution>* solutions) {
  const ForceGrid grid = EqualForceGrid(in, m, solver);
  GridSolutions(in, m, solver, grid, solutions);
  std::sort(solutions->begin(), solutions->end(), ByCost);
  if (solutions->empty() || !std::isfinite(solutions->front().cost)) return false;
  G2MatchingSolution(in, m, solver, grid, solutions);
  ContactScanSolution(m, solver, solutions);
  return true;
}

// The kept solution at full resolution: the warm one when it reaches the noise; otherwise the
// search's best, refined, unless the warm one is within the ambiguity tolerance of it (forces
// keep their identities from step to step).
Solution KeptSolution(const GrainFitInput& in,
                      const FineModel& fine,
                      std::optional<Solution> warm,
                      bool warm_fits,
                      std::vector<Solution>* solutions) {
  Solution best;
  if (warm_fits) {
    best = std::move(*warm);
    return best;
  }
  std::sort(solutions->begin(), solutions->end(), ByCost);
  const Solution& front = solutions->front();
  if (in.bin > 1) {
    best = fine.s->Run(front.p, front.gain, front.offset);
    best.iterations += front.iterations;
    // The zero load again at full resolution: binning can break its tie with forces so large
    // that no fringe is resolved (an unloaded grain) the wrong way.
    if (ZeroLoad(*fine.m, *fine.s, false).cost <= best.cost)
      best = ZeroLoad(*fine.m, *fine.s, true);
  } else {
    best = front;
  }
  if (warm && warm->cost <= best.cost * (1.0 + in.options.ambiguity_tolerance)) {
    best = std::move(*warm);
  }
  return best;
}

// Coordinate descent of the contact angles within options.angle_bound_rad of `g`'s, on `model`
// (moved in place: only the moved contact's basis is recomputed), with steps of a half, a quarter
// and an eighth of the bound: each trial angle refitted from the kept forces for a few
// iterations (kAngleTrialIterations: a moved angle needs few), kept when the cost drops and moved
// back otherwise. True when an angle moved; `best` and `fitted_grain` then hold the new ones.
bool DescendAngles(GrainModel* model,
                   const ForceFitOptions& options,
                   double noise,
                   const Grain& g,
                   Solution* best,
                   Grain* fitted_grain) {
  ForceFitOptions trial_options = options;
  trial_options.max_iterations = std::min(options.max_iterations, kAngleTrialIterations);
  const Solver trial_solver(*model, trial_options, noise, noise);
  bool moved = false;
  for (double step = 0.5 * options.angle_bound_rad; step > 0.1 * options.angle_bound_rad;
       step *= 0.5) {
    for (size_t k = 0; k < g.contacts.size(); ++k) {
      const double kept = fitted_grain->contacts[k].angle_rad;
      for (double sign : {-1.0, 1.0}) {
        const double a = kept + sign * step;
        if (std::abs(a - g.contacts[k].angle_rad) > options.angle_bound_rad + 1e-12) continue;
        model->SetContactAngle(static_cast<int>(k), a);
        Solution s2 = trial_solver.Run(best->p, best->gain, best->offset);
        if (s2.cost < best->cost) {
          s2.iterations += best->iterations;
          *best = std::move(s2);
          fitted_grain->contacts[k].angle_rad = a;
          moved = true;
          break;  // this contact moved: on to the next
        }
        model->SetContactAngle(static_cast<int>(k), kept);
      }
    }
  }
  return moved;
}

// The contact angles on the search's binned model, before the full-resolution refinement: a
// trial there costs a bin^2-th of one at full resolution, and the near field of a contact moved by
// a fraction of a binned pixel still changes the binned cost (the stress is evaluated at the
// full-resolution sub-samples). When an angle moves, the full-resolution model is rebuilt at the
// new angles. The search's other solutions keep the old angles, so the ambiguity test (FitFlags)
// then sets them against a best whose cost has fallen by the move: it flags fewer grains.
void CoarseAngles(const GrainFitInput& in,
                  const GrainModel& m,
                  FineModel* fine,
                  std::vector<Solution>* solutions,
                  Grain* fitted_grain) {
  const ForceFitOptions& options = in.options;
  if (!(options.angle_search == AngleSearch::kCoarse && in.bin > 1 && options.angle_bound_rad > 0 &&
        m.params() > 0) ||
      solutions->empty())
    return;
  std::sort(solutions->begin(), solutions->end(), ByCost);
  GrainModel model(m);
  if (!DescendAngles(&model, options, in.noise / in.bin, in.grain, &solutions->front(),
                     fitted_grain))
    return;
  fine->full_model = std::make_unique<GrainModel>(in.unit, in.scene, *fitted_grain, options, 1);
  fine->full_solver = std::make_unique<Solver>(*fine->full_model, options, in.noise, in.noise);
  fine->m = fine->full_model.get();
  fine->s = fine->full_solver.get();
}

// Contact angles within the bound at full resolution on one copy of the model (AngleSearch::kFull,
// or kCoarse on a grain too small to be binned): steps 0.5 to 0.125 x the bound; the kept model
// refined to convergence at the end.
void RefineAngles(const GrainFitInput& in, FineModel* fine, Solution* best, Grain* fitted_grain) {
  const ForceFitOptions& options = in.options;
  if (!(options.angle_bound_rad > 0 && fine->m->params() > 0)) return;
  if (options.angle_search == AngleSearch::kCoarse && in.bin > 1) return;  // done binned
  auto model = std::make_unique<GrainModel>(*fine->m);
  if (!DescendAngles(model.get(), options, in.noise, in.grain, best, fitted_grain)) return;
  fine->angle_model = std::move(model);
  fine->m = fine->angle_model.get();
  fine->angle_solver = std::make_unique<Solver>(*fine->m, options, in.noise, in.noise);
  fine->s = fine->angle_solver.get();
  Solution refined = fine->s->Run(best->p, best->gain, best->offset);
  refined.iterations += best->iterations;
  if (refined.cost <= best->cost) *best = std::move(refined);
}

// The fit's figures from the kept solution: pixels, light, chi^2 and RMS, the forces with their
// standard errors, the imbalance, and per contact its angle and the residual RMS near it.
// The residual's correlation area, px: the sum of its normalised autocorrelation over lags within
// +-kCorrelationLagPx on each axis (pairs of used pixels only), at least 1. Independent pixels give
// 1; a residual of texture, blurred noise or a smooth misfit shares each pixel's error with its
// neighbours, and the least-squares covariance (which counts every pixel as independent) is too
// small by about this factor.
double CorrelationArea(const Eigen::VectorXd& r, const std::vector<int>& pixels, int w, int count) {
  const int h = count / w;
  double mean = 0.0;
  for (size_t i = 0; i < pixels.size(); ++i) mean += r[static_cast<Eigen::Index>(i)];
  mean /= std::max<size_t>(1, pixels.size());
  // Residual and mask on a zero-padded grid: their autocorrelations (inverse FFT of the power
  // spectra) give per lag the sum of products and the number of pixel pairs.
  const int pw = cv::getOptimalDFTSize(w + kCorrelationLagPx);
  const int ph = cv::getOptimalDFTSize(h + kCorrelationLagPx);
  cv::Mat image(ph, pw, CV_64F, cv::Scalar(0.0)), mask(ph, pw, CV_64F, cv::Scalar(0.0));
  double var = 0.0;
  for (size_t i = 0; i < pixels.size(); ++i) {
    const double v = r[static_cast<Eigen::Index>(i)] - mean;
    image.at<double>(pixels[i] / w, pixels[i] % w) = v;
    mask.at<double>(pixels[i] / w, pixels[i] % w) = 1.0;
    var += v * v;
  }
  var /= std::max<size_t>(1, pixels.size());
  if (!(var > 0)) return 1.0;
  auto autocorrelation = [](const cv::Mat& m) {
    cv::Mat f, out;
    cv::dft(m, f, cv::DFT_COMPLEX_OUTPUT);
    cv::mulSpectrums(f, f, f, 0, true);
    cv::idft(f, out, cv::DFT_REAL_OUTPUT | cv::DFT_SCALE);
    return out;
  };
  const cv::Mat products = autocorrelation(image), pairs = autocorrelation(mask);
  double area = 0.0;
  for (int dy = -kCorrelationLagPx; dy <= kCorrelationLagPx; ++dy) {
    for (int dx = -kCorrelationLagPx; dx <= kCorrelationLagPx; ++dx) {
      const int y = (dy + ph) % ph, x = (dx + pw) % pw;  // circular lags: the padding keeps
      const double n = pairs.at<double>(y, x);           // them from wrapping onto pixels
      if (n >= 1.0) area += products.at<double>(y, x) / n / var;
    }
  }
  return std::max(1.0, area);
}

void FitFigures(const GrainFitInput& in,
                const FineModel& fine,
                const Solution& best,
                const cv::Mat& loaded,
                const Grain& fitted_grain,
                GrainForceFit* fit) {
  const GrainModel* fm = fine.m;
  const double noise = in.noise;
  fit->iterations = best.iterations;
  fit->pixels = static_cast<int>(best.pixels.size());
  fit->excluded = fm->UnresolvedInner(best.p);
  fit->gain = best.gain;
  fit->offset = best.offset;
  // The redrawn grain's fringe energy against the measured: fringes the image does not have show
  // as a ratio far above the frame's.
  const cv::Mat redrawn = loaded * best.gain + best.offset;
  fit->g2_measured = fm->InnerG2(fm->observed_patch());
  fit->g2_fitted = fm->InnerG2(redrawn);
  // Pixel residual alone (without the balance rows), and the covariance.
  double f_ref = 0.0;
  for (int q = 0; q < fm->params(); ++q) {
    if (fm->IsNormal(q)) f_ref += std::abs(best.p[q]);
  }
  const Eigen::VectorXd r =
      fine.s->Residual(best.p, best.gain, best.offset, best.pixels, std::max(f_ref, 1e-9), nullptr);
  const double pixel_cost = r.head(best.pixels.size()).squaredNorm();
  fit->chi2 = pixel_cost / std::max<size_t>(1, best.pixels.size());
  fit->rms = std::sqrt(fit->chi2) * noise;
  const int dof = std::max(1, static_cast<int>(best.pixels.size() - best.jtj.rows()));
  fit->correlation_area = CorrelationArea(r.head(best.pixels.size()), best.pixels,
                                          fm->patch_width(), fm->pixel_count());
  const double scale = std::max(1.0, pixel_cost / dof) * fit->correlation_area;
  std::vector<double> se(fm->params(), 0.0);
  {
    const Eigen::MatrixXd cov = best.jtj.completeOrthogonalDecomposition().pseudoInverse() * scale;
    for (int q = 0; q < fm->params(); ++q) se[q] = std::sqrt(std::max(0.0, cov(q, q)));
  }
  const std::vector<ContactForceFit> guessed = fit->contacts;  // angles and patch widths
  fit->contacts = ToContacts(*fm, best.p, se);
  for (size_t k = 0; k < fit->contacts.size() && k < guessed.size(); ++k)
    fit->contacts[k].half_width_px = guessed[k].half_width_px;
  fit->imbalance = Imbalance(fitted_grain, fit->contacts);
  // Per contact: the angle, and the residual RMS near it.
  std::vector<int> row(static_cast<size_t>(fm->pixel_count()), -1);
  for (size_t i = 0; i < best.pixels.size(); ++i) row[best.pixels[i]] = static_cast<int>(i);
  for (size_t k = 0; k < fit->contacts.size(); ++k) {
    fit->contacts[k].angle_rad = fitted_grain.contacts[k].angle_rad;
    double sum = 0.0;
    int n = 0;
    for (int pix : fm->NearContact(static_cast<int>(k), 0.45)) {
      if (row[pix] < 0) continue;
      sum += r[row[pix]] * r[row[pix]];
      ++n;
    }
    fit->contacts[k].residual_rms = n > 0 ? std::sqrt(sum / n) * noise : 0.0;
  }
}

// The flags: ambiguous (with the alternative), poor_fit, saturated, unloaded.
void FitFlags(const GrainFitInput& in,
              const GrainModel& fm,
              const Solution& best,
              const cv::Mat& loaded,
              const std::vector<Solution>& solutions,
              GrainForceFit* fit) {
  // Two solutions of the search (on one model: costs compare) that fit equally well.
  for (size_t k = 1; k < solutions.size(); ++k) {
    if (solutions[k].cost <= solutions.front().cost * (1.0 + in.options.ambiguity_tolerance) &&
        Distinct(solutions[k].p, solutions.front().p)) {
      fit->flags.push_back("ambiguous");
      fit->alternative = ToContacts(fm, solutions[k].p, {});
      break;
    }
  }
  if (fit->chi2 > kPoorChi2) fit->flags.push_back("poor_fit");
  if (fit->excluded > kSaturatedShare * fm.inner_pixels()) fit->flags.push_back("saturated");
  // Unloaded: the fitted forces draw no fringe that stands 2 noise levels above the unloaded
  // grain anywhere in it (they fit the noise, not a load).
  const cv::Mat unloaded = fm.Render(std::vector<double>(fm.params(), 0.0), nullptr);
  double signal = 0.0;
  for (int pix : fm.inner()) {
    signal = std::max(
        signal, std::abs(best.gain * (loaded.ptr<double>()[pix] - unloaded.ptr<double>()[pix])));
  }
  if (signal < kUnloadedSignal * in.noise) fit->flags.push_back("unloaded");
}

// The polarized image in [0, 1] and in linear light (options.camera_response for `scene`).
cv::Mat LinearUnitImage(const cv::Mat& polarized, const Scene& scene, const ForceFitOptions& o) {
  const cv::Mat unit = polarized.depth() == CV_32F ? polarized : ToUnitFloat(polarized);
  double exponent = o.camera_exponent;
  const CameraResponse response = ResolveCameraResponse(o.camera_response, scene, &exponent);
  return ToLinearLight(unit, response, exponent);
}

// fn(k) for k in [0, n) over `threads` threads; the first exception is rethrown after all stop.
template <typename Fn>
void InParallel(size_t n, int threads, Fn&& fn) {
  std::atomic<size_t> next{0};
  std::exception_ptr error;
  std::atomic<bool> failed{false};
  auto work = [&] {
    for (size_t k = next++; k < n && !failed; k = next++) {
      try {
        fn(k);
      } catch (...) {
        if (!failed.exchange(true)) error = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace

GrainForceFit FitGrainForces(const cv::Mat& polarized,
                             const Scene& scene,
                             size_t index,
                             const ForceFitOptions& options) {
  options.Check();
  if (!scene.polarized) throw std::runtime_error("forces: the scene describes no polarized image");
  if (index >= scene.grains.size())
    throw std::out_of_range("forces: no grain " + std::to_string(index));
  if (polarized.empty() || polarized.channels() != 1)
    throw std::runtime_error("forces: the polarized image must be one gray channel");
  const cv::Mat unit = LinearUnitImage(polarized, scene, options);
  const Grain& g = scene.grains[index];
  GrainForceFit fit;
  fit.grain_index = static_cast<int>(index);
  fit.id = g.id;
  fit.contacts.assign(g.contacts.size(), ContactForceFit{});
  for (size_t k = 0; k < g.contacts.size(); ++k) {
    fit.contacts[k].angle_rad = g.contacts[k].angle_rad;
    fit.contacts[k].half_width_px = FittedHalfWidth(g, k, options.contact_half_width_px);
  }
  if (g.contacts.empty()) return fit;
  if (g.contacts.size() == 1) fit.flags.push_back("one_contact");
  // The noise: given, or the scene's when it lists Gaussian noise (a render), or estimated from
  // the grains (GrainNoiseSigma, as FitForces does once for the frame).
  const double scene_noise = SceneNoise(scene);
  const double noise = options.noise_sigma > 0 ? options.noise_sigma
                       : scene_noise > 0       ? scene_noise
                                               : GrainNoiseSigma(unit, scene);
  // The search on a binned copy when the grain is large (each bin holding the pixels of a grain
  // of coarse_radius_px), then Levenberg-Marquardt at full resolution from its best solution.
  const int bin = options.coarse_radius_px > 0 && g.radius_px >= 1.5 * options.coarse_radius_px
                      ? static_cast<int>(g.radius_px / options.coarse_radius_px)
                      : 1;
  const GrainFitInput in{unit, scene, g, options, noise, bin};
  const GrainModel m(unit, scene, g, options, bin);
  // Clipping at 0 and 1 under that noise (a bin's mean has 1/bin of it).
  const Solver solver(m, options, noise / bin, noise / bin);
  if (m.inner_pixels() < m.params() + 5) {
    fit.flags.push_back("poor_fit");
    return fit;
  }
  // The full-resolution model: the search may run on the binned copy, every figure comes from here.
  FineModel fine;
  fine.m = &m;
  fine.s = &solver;
  if (bin > 1) {
    fine.full_model = std::make_unique<GrainModel>(unit, scene, g, options, 1);
    fine.full_solver = std::make_unique<Solver>(*fine.full_model, options, noise, noise);
    fine.m = fine.full_model.get();
    fine.s = fine.full_solver.get();
  }
  std::optional<Solution> warm;
  if (options.warm_start) warm = WarmStart(in, *fine.m, *fine.s);
  const bool warm_fits = warm && std::isfinite(warm->cost) &&
                         warm->cost / std::max<size_t>(1, warm->pixels.size()) <= kPoorChi2;
  std::vector<Solution> solutions;
  if (!warm_fits && !SearchSolutions(in, m, solver, &solutions)) {
    fit.flags.push_back("poor_fit");
    return fit;
  }
  Grain fitted_grain = g;
  if (!warm_fits) CoarseAngles(in, m, &fine, &solutions, &fitted_grain);
  Solution best = KeptSolution(in, fine, std::move(warm), warm_fits, &solutions);
  RefineAngles(in, &fine, &best, &fitted_grain);
  const cv::Mat loaded = fine.m->Render(best.p, nullptr);  // the kept forces, noise-free
  FitFigures(in, fine, best, loaded, fitted_grain, &fit);
  FitFlags(in, *fine.m, best, loaded, solutions, &fit);
  return fit;
}

std::vector<size_t> SecondSearchFits(const Scene& scene,
                                     const std::vector<GrainForceFit>& fits,
                                     const ForceFitOptions& options) {
  std::vector<size_t> out;
  if (options.coarse_radius_px <= 0 || fits.empty()) return out;
  std::vector<double> chi2;
  for (const GrainForceFit& f : fits) chi2.push_back(f.chi2);
  const double bar = std::max(kPoorChi2, 2.0 * detection::Median(chi2));
  for (size_t k = 0; k < fits.size(); ++k) {
    const double r = scene.grains.at(fits[k].grain_index).radius_px;
    if (fits[k].chi2 > bar && r >= 1.5 * options.coarse_radius_px &&
        static_cast<int>(r / options.coarse_radius_px) > 1)
      out.push_back(k);
  }
  return out;
}

ForceFitOptions SecondSearchOptions(const ForceFitOptions& options) {
  ForceFitOptions o = options;
  o.coarse_radius_px = 2.0 * options.coarse_radius_px;
  return o;
}

void KeepBetterFit(GrainForceFit* first, GrainForceFit second) {
  second.iterations += first->iterations;
  if (second.chi2 < first->chi2) *first = std::move(second);
}

double GrainNoiseSigma(const cv::Mat& unit, const Scene& scene) {
  std::vector<double> per_grain;
  for (const Grain& g : scene.grains) {
    if (g.contacts.empty()) continue;
    const int reach = static_cast<int>(std::ceil(g.radius_px)) + 2;
    const cv::Rect box =
        cv::Rect(static_cast<int>(std::floor(g.x_px)) - reach,
                 static_cast<int>(std::floor(g.y_px)) - reach, 2 * reach + 1, 2 * reach + 1) &
        cv::Rect(0, 0, unit.cols, unit.rows);
    if (box.width < 8 || box.height < 8) continue;
    cv::Mat patch, smooth, wider;
    unit(box).convertTo(patch, CV_32F);
    const double s = std::max(1.5, kTextureScale * g.radius_px);
    cv::GaussianBlur(patch, smooth, cv::Size(0, 0), s, s, cv::BORDER_REFLECT);
    cv::GaussianBlur(patch, wider, cv::Size(0, 0), std::sqrt(2.0) * s, std::sqrt(2.0) * s,
                     cv::BORDER_REFLECT);
    // Per pixel the residual about the smoothing, and the fringes' share of it: the smoothing
    // leaves -(s^2 / 2) Laplacian of the light, which smooth - wider estimates.
    std::vector<cv::Point2d> rim_points;  // the contacts, relative to the centre
    for (const Contact& c : g.contacts)
      rim_points.emplace_back(g.radius_px * std::cos(c.angle_rad),
                              g.radius_px * std::sin(c.angle_rad));
    std::vector<double> residual, fringe;
    for (int y = 0; y < box.height; ++y) {
      for (int x = 0; x < box.width; ++x) {
        const double px = box.x + x - g.x_px, py = box.y + y - g.y_px;
        if (std::hypot(px, py) > (1.0 - kTextureRimShare) * g.radius_px) continue;
        bool near_contact = false;
        for (const cv::Point2d& c : rim_points) {
          near_contact =
              near_contact || std::hypot(px - c.x, py - c.y) < kTextureContactShare * g.radius_px;
        }
        if (near_contact) continue;
        residual.push_back(patch.at<float>(y, x) - smooth.at<float>(y, x));
        fringe.push_back(std::abs(smooth.at<float>(y, x) - wider.at<float>(y, x)));
      }
    }
    // The spread over the pixels whose fringe term is well below it, found by iteration.
    double sigma = std::numeric_limits<double>::infinity();
    for (int pass = 0; pass < 4; ++pass) {
      std::vector<double> kept;
      for (size_t k = 0; k < residual.size(); ++k) {
        if (fringe[k] < kTextureFringeShare * sigma) kept.push_back(residual[k]);
      }
      if (kept.size() < kTextureMinPixels) break;
      const double median = detection::Median(kept);
      for (double& r : kept) r = std::abs(r - median);
      sigma = 1.4826 * detection::Median(kept);
    }
    if (std::isfinite(sigma)) per_grain.push_back(sigma);
  }
  if (per_grain.empty()) return std::max(1e-4, detection::PixelNoiseSigma(unit));
  return std::max(1e-4, detection::Median(per_grain));
}

void FlagInventedFringes(std::vector<GrainForceFit>* fits) {
  std::vector<double> ratios;
  for (const GrainForceFit& f : *fits) {
    if (f.g2_measured > 0 && f.g2_fitted > 0) ratios.push_back(f.g2_fitted / f.g2_measured);
  }
  if (ratios.size() < kInventedMinGrains) return;
  const double bar = kInventedRatio * detection::Median(ratios);
  for (GrainForceFit& f : *fits) {
    if (f.g2_measured > 0 && f.g2_fitted > bar * f.g2_measured)
      f.flags.push_back("invented_fringes");
  }
}

std::vector<GrainForceFit> FitForces(const cv::Mat& polarized,
                                     const Scene& scene,
                                     const ForceFitOptions& options) {
  options.Check();
  std::vector<size_t> todo;
  for (size_t i = 0; i < scene.grains.size(); ++i) {
    if (!scene.grains[i].contacts.empty()) todo.push_back(i);
  }
  std::vector<GrainForceFit> out(todo.size());
  const cv::Mat unit = LinearUnitImage(polarized, scene, options);
  ForceFitOptions o = options;
  o.camera_response = CameraResponse::kLinear;  // the frame is in linear light from here on
  // Estimated once for the frame, unless given or listed by the scene (FitGrainForces).
  if (o.noise_sigma <= 0 && SceneNoise(scene) <= 0) o.noise_sigma = GrainNoiseSigma(unit, scene);
  // Grains `which` (positions in todo) fitted with `opts` into `into`, over options.threads.
  auto fit_all = [&](const std::vector<size_t>& which, const ForceFitOptions& opts,
                     std::vector<GrainForceFit>* into) {
    InParallel(which.size(), options.threads,
               [&](size_t k) { (*into)[k] = FitGrainForces(unit, scene, todo[which[k]], opts); });
  };
  std::vector<size_t> every(todo.size());
  for (size_t k = 0; k < todo.size(); ++k) every[k] = k;
  fit_all(every, o, &out);
  // A grain searched on a binned copy can miss the basin of a grain with many fringes: on the
  // real PeGS frame, coarse 12 px without the second search left the sum of chi^2 at 3103
  // against 2075 at 20 px.
  const std::vector<size_t> again = SecondSearchFits(scene, out, o);
  if (!again.empty()) {
    std::vector<GrainForceFit> second(again.size());
    fit_all(again, SecondSearchOptions(o), &second);
    for (size_t k = 0; k < again.size(); ++k) KeepBetterFit(&out[again[k]], std::move(second[k]));
  }
  FlagInventedFringes(&out);
  return out;
}

Scene WithFittedForces(const Scene& scene, const std::vector<GrainForceFit>& fits) {
  Scene out = scene;
  out.allow_unbalanced = true;
  for (const GrainForceFit& f : fits) {
    Grain& g = out.grains.at(f.grain_index);
    for (size_t k = 0; k < g.contacts.size() && k < f.contacts.size(); ++k) {
      g.contacts[k].normal_N = f.contacts[k].normal_N;
      g.contacts[k].tangential_N = f.contacts[k].tangential_N;
      g.contacts[k].angle_rad = f.contacts[k].angle_rad;
      g.contacts[k].half_width_px = f.contacts[k].half_width_px;
    }
  }
  return out;
}

nlohmann::json GrainForceFitToJson(const GrainForceFit& f) {
  nlohmann::json contacts = nlohmann::json::array();
  for (const ContactForceFit& c : f.contacts) {
    contacts.push_back({{"normal_N", c.normal_N},
                        {"tangential_N", c.tangential_N},
                        {"normal_se_N", c.normal_se_N},
                        {"tangential_se_N", c.tangential_se_N},
                        {"angle_rad", c.angle_rad},
                        {"residual_rms", c.residual_rms}});
    if (c.half_width_px > 0) contacts.back()["half_width_px"] = c.half_width_px;
  }
  nlohmann::json j = {{"grain", f.grain_index},
                      {"id", f.id},
                      {"contacts", contacts},
                      {"pixels", f.pixels},
                      {"excluded", f.excluded},
                      {"iterations", f.iterations},
                      {"rms", f.rms},
                      {"chi2", f.chi2},
                      {"gain", f.gain},
                      {"offset", f.offset},
                      {"imbalance", f.imbalance},
                      {"g2_measured", f.g2_measured},
                      {"g2_fitted", f.g2_fitted},
                      {"correlation_area", f.correlation_area},
                      {"flags", f.flags}};
  if (!f.alternative.empty()) {
    nlohmann::json alt = nlohmann::json::array();
    for (const ContactForceFit& c : f.alternative)
      alt.push_back({{"normal_N", c.normal_N}, {"tangential_N", c.tangential_N}});
    j["alternative"] = alt;
  }
  return j;
}

namespace {

double AngleGap(double a, double b) {
  double d = std::fmod(std::abs(a - b), 2.0 * kPi);
  return std::min(d, 2.0 * kPi - d);
}

// One side of a physical contact: a fit and its contact.
struct Side {
  size_t fit;
  size_t contact;
};

// The physical contacts of the fitted grains: (fit, contact) sides, one or two each.
struct ContactNetwork {
  std::vector<std::vector<Side>> contacts;
  std::map<std::pair<size_t, size_t>, int> contact_of;  // side -> physical contact
};

// Each contact of a fit with its partner's side: the contact naming this grain nearest the
// opposite rim angle (within 0.5 rad).
ContactNetwork PairSides(const Scene& scene, const std::vector<GrainForceFit>& fits) {
  std::map<int, size_t> fit_of_id;  // grain id -> index into fits
  for (size_t i = 0; i < fits.size(); ++i) fit_of_id[scene.grains.at(fits[i].grain_index).id] = i;
  ContactNetwork net;
  std::vector<std::vector<Side>>& contacts = net.contacts;
  std::map<std::pair<size_t, size_t>, int>& contact_of = net.contact_of;
  for (size_t i = 0; i < fits.size(); ++i) {
    const Grain& g = scene.grains.at(fits[i].grain_index);
    for (size_t k = 0; k < g.contacts.size(); ++k) {
      if (contact_of.count({i, k})) continue;
      const int here = static_cast<int>(contacts.size());
      contacts.push_back({{i, k}});
      contact_of[{i, k}] = here;
      const auto partner = fit_of_id.find(g.contacts[k].partner_id);
      if (g.contacts[k].wall != Wall::kNone || partner == fit_of_id.end()) continue;
      const size_t j = partner->second;
      const Grain& h = scene.grains.at(fits[j].grain_index);
      // The partner's side: the contact naming this grain nearest the opposite rim angle.
      int best = -1;
      double gap = 0.5;  // rad
      for (size_t l = 0; l < h.contacts.size(); ++l) {
        if (h.contacts[l].partner_id != g.id || contact_of.count({j, l})) continue;
        const double d = AngleGap(h.contacts[l].angle_rad, g.contacts[k].angle_rad + kPi);
        if (d < gap) {
          gap = d;
          best = static_cast<int>(l);
        }
      }
      if (best < 0) continue;
      contacts.back().push_back({j, static_cast<size_t>(best)});
      contact_of[{j, static_cast<size_t>(best)}] = here;
    }
  }
  return net;
}

// Before the pass: pairs and one-sided contacts, the median disagreement of a pair's two normal
// forces and the median imbalance of the grains.
void BeforeThePass(const Scene& scene,
                   const std::vector<GrainForceFit>& fits,
                   const ContactNetwork& net,
                   NetworkReport* report) {
  std::vector<double> disagreement, imbalance_before;
  for (const auto& c : net.contacts) {
    if (c.size() == 2) {
      ++report->pairs;
      const double a = fits[c[0].fit].contacts[c[0].contact].normal_N;
      const double b = fits[c[1].fit].contacts[c[1].contact].normal_N;
      if (a + b > 0) disagreement.push_back(std::abs(a - b) / (0.5 * (a + b)));
    } else {
      ++report->one_sided;
    }
  }
  for (const GrainForceFit& f : fits) {
    if (!f.contacts.empty())
      imbalance_before.push_back(Imbalance(scene.grains.at(f.grain_index), f.contacts));
  }
  report->disagreement_before = detection::Median(disagreement);
  report->imbalance_before = detection::Median(imbalance_before);
}

// The weighted least-squares system of the pass, as triplets and a right-hand side.
struct NetworkSystem {
  std::vector<Eigen::Triplet<double>> t;
  std::vector<double> rhs;
  int rows = 0;
};

// Unknowns: (F_n, F_t) per physical contact. Rows: each side's two values over their standard
// errors (floored at 1e-3 of the grain's mean force, so an exact side cannot freeze the
// system), then each grain's three balance rows.
NetworkSystem BuildNetworkSystem(const Scene& scene,
                                 const ForceFitOptions& options,
                                 const std::vector<GrainForceFit>& fits,
                                 const ContactNetwork& net) {
  NetworkSystem sys;
  std::vector<Eigen::Triplet<double>>& t = sys.t;
  std::vector<double>& rhs = sys.rhs;
  int& row = sys.rows;
  for (size_t c = 0; c < net.contacts.size(); ++c) {
    for (const Side& s : net.contacts[c]) {
      const GrainForceFit& f = fits[s.fit];
      double mean = 0.0;
      for (const ContactForceFit& x : f.contacts) mean += x.normal_N / f.contacts.size();
      const double floor = std::max(1e-3 * mean, 1e-9);
      const ContactForceFit& x = f.contacts[s.contact];
      const double wn = 1.0 / std::max(x.normal_se_N, floor);
      const double wt = 1.0 / std::max(x.tangential_se_N, floor);
      t.emplace_back(row, 2 * static_cast<int>(c), wn);
      rhs.push_back(wn * x.normal_N);
      ++row;
      t.emplace_back(row, 2 * static_cast<int>(c) + 1, wt);
      rhs.push_back(wt * (options.tangential ? x.tangential_N : 0.0));
      ++row;
    }
  }
  for (size_t i = 0; i < fits.size(); ++i) {
    const GrainForceFit& f = fits[i];
    const Grain& g = scene.grains.at(f.grain_index);
    double sum_n = 0.0;
    for (const ContactForceFit& x : f.contacts) sum_n += x.normal_N;
    if (g.contacts.empty() || !(sum_n > 0)) continue;
    // As in the fit: an imbalance of balance_tolerance x sum F_n weighs as one standard error.
    const double w = 1.0 / (options.balance_tolerance * sum_n);
    for (size_t k = 0; k < g.contacts.size(); ++k) {
      const int c = net.contact_of.at({i, k});
      const double ca = std::cos(g.contacts[k].angle_rad), sa = std::sin(g.contacts[k].angle_rad);
      t.emplace_back(row, 2 * c, -w * ca);
      t.emplace_back(row, 2 * c + 1, -w * sa);
      t.emplace_back(row + 1, 2 * c, -w * sa);
      t.emplace_back(row + 1, 2 * c + 1, w * ca);
      t.emplace_back(row + 2, 2 * c + 1, w);
    }
    rhs.insert(rhs.end(), {0.0, 0.0, 0.0});
    row += 3;
  }
  return sys;
}

}  // namespace

NetworkReport ReconcileContacts(const Scene& scene,
                                const ForceFitOptions& options,
                                std::vector<GrainForceFit>* fits) {
  NetworkReport report;
  const ContactNetwork net = PairSides(scene, *fits);
  const std::vector<std::vector<Side>>& contacts = net.contacts;
  BeforeThePass(scene, *fits, net, &report);
  if (contacts.empty()) return report;
  const int n = 2 * static_cast<int>(contacts.size());
  NetworkSystem sys = BuildNetworkSystem(scene, options, *fits, net);
  const int row = sys.rows;
  Eigen::SparseMatrix<double> a(row, n);
  a.setFromTriplets(sys.t.begin(), sys.t.end());
  const Eigen::Map<const Eigen::VectorXd> b(sys.rhs.data(), row);
  const Eigen::SparseMatrix<double> ata = a.transpose() * a;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(ata);
  if (solver.info() != Eigen::Success)
    throw std::runtime_error("forces: the network pass is singular");
  const Eigen::VectorXd x = solver.solve(a.transpose() * b);
  // Every side takes its contact's solution; the shift in standard errors and the imbalance after.
  std::vector<double> shift;
  for (size_t c = 0; c < contacts.size(); ++c) {
    for (const Side& s : contacts[c]) {
      ContactForceFit& f = (*fits)[s.fit].contacts[s.contact];
      const double fn = std::max(0.0, x[2 * c]), ft = options.tangential ? x[2 * c + 1] : 0.0;
      if (f.normal_se_N > 0) shift.push_back(std::abs(fn - f.normal_N) / f.normal_se_N);
      f.normal_N = fn;
      f.tangential_N = ft;
    }
  }
  std::vector<double> imbalance_after;
  for (GrainForceFit& f : *fits) {
    if (f.contacts.empty()) continue;
    f.imbalance = Imbalance(scene.grains.at(f.grain_index), f.contacts);
    imbalance_after.push_back(f.imbalance);
  }
  report.imbalance_after = detection::Median(imbalance_after);
  report.median_shift_se = detection::Median(shift);
  return report;
}

nlohmann::json NetworkReportToJson(const NetworkReport& r) {
  return {{"pairs", r.pairs},
          {"one_sided", r.one_sided},
          {"disagreement_before", r.disagreement_before},
          {"imbalance_before", r.imbalance_before},
          {"imbalance_after", r.imbalance_after},
          {"median_shift_se", r.median_shift_se}};
}

}  // namespace fringe
