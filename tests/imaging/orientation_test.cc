// Grain orientation from the UV bar against the renderer's known θ: accuracy on noisy rendered
// grains at every bit depth, the hard cases (θ at 0 and π, thin bars, grains cut by the image
// edge, no bar, illumination gradients, crossed bars), bad inputs, and the options' JSON.
//
// Set FRINGE_TEST_OVERLAY_DIR to a folder to get an overlay PNG (truth green, measurement red)
// for every failing image.
#include "imaging/orientation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <ostream>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "imaging/image_io.h"
#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/scene.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// The brief's accuracy target on the rig's conditions (blur 1 px, noise 0.02, 8-px bar, R 60 and
// 75 px), over 40 grains.
constexpr double kRmsTolDeg = 0.5;
// What the noise allows, and a regression bound: noise σ = 0.02 on the band pixels tilts the
// principal axis of a bar of contrast c = 0.9, width w = 8 px and length L = 2(R − pad) = 114 px by
// δθ ≈ σ sqrt(Σ d² s²) / (c w Σ s²) (d across, s along the axis, band ±7 px) ≈ 1.3e-4 rad =
// 0.0075°; the test measures 0.008° RMS. Five times that.
constexpr double kNoiseRmsTolDeg = 0.05;
// Worst single grain of those 40, and any one fully visible noisy grain (measured ≤ 0.017°):
// over ten times the noise's δθ above, leaving room for blur and quantisation.
constexpr double kMaxTolDeg = 0.1;
constexpr double kSingleTolDeg = 0.1;
// Part of the bar outside the image: a shorter bar (down to ~35 px seen) whose end is cut
// obliquely by the border, which skews its second moments (measured 0.09°–0.43°).
constexpr double kClippedTolDeg = 1.0;
// Without refinement θ is the Hough line: half the 1° angle step, plus the spread of the run
// midpoints (±0.5 px across a 114 px bar, ~0.5°) (measured 0.3°).
constexpr double kHoughOnlyTolDeg = 1.0;
// A bar crossed by an unrelated stripe: the stripe's pixels inside the bar's band pull the axis,
// more the more obliquely it crosses (measured 0.08° at 60°, 0.15° for a scratch at 70°, 0.4° for
// a second bar at 40°).
constexpr double kStripeTolDeg = 1.0;
// Renders of θ and θ + π differ only by float round-off (renderer_test: < 1e-6 per pixel).
constexpr double kSameBarTolDeg = 1e-3;

// Distance between two bar directions in degrees, modulo π.
double ErrorDeg(double measured, double truth) {
  double d = std::fmod(std::abs(measured - truth), kPi);
  return std::min(d, kPi - d) / kDeg;
}

Effect Blur(double sigma_px) {
  Effect e;
  e.type = EffectType::kBlur;
  e.sigma_px = sigma_px;
  return e;
}

Effect Noise(double sigma, unsigned long long seed) {
  Effect e;
  e.type = EffectType::kGaussianNoise;
  e.sigma = sigma;
  e.seed = seed;
  return e;
}

Effect Gradient(double amplitude, double direction_rad) {
  Effect e;
  e.type = EffectType::kIlluminationGradient;
  e.amplitude = amplitude;
  e.direction_rad = direction_rad;
  return e;
}

// The rig's UV image: 8-px bar at full scale on grains at 0.1, black background.
UvImageSpec RigUv(int bit_depth, double bar_width_px = 8.0) {
  UvImageSpec u;
  u.bit_depth = bit_depth;
  u.bar_width_px = bar_width_px;
  u.bar_level = 1.0;
  u.grain_level = 0.1;
  u.background_level = 0.0;
  return u;
}

// A UV-only scene with the rig's effects: blur 1 px, Gaussian noise 0.02 (seed 11).
Scene UvScene(int width, int height, const std::vector<Grain>& grains, const UvImageSpec& uv) {
  Scene s;
  s.image = {width, height, 9.4};
  s.grains = grains;
  s.uv = uv;
  s.effects = {Blur(1.0), Noise(0.02, 11)};
  return s;
}

cv::Mat RenderUv(const Scene& scene) {
  RenderOptions o;
  o.white = o.polarized = false;
  return RenderScene(scene, o).uv;
}

std::vector<GrainCircle> Circles(const std::vector<Grain>& grains) {
  std::vector<GrainCircle> circles;
  for (const Grain& g : grains) circles.push_back({g.x_px, g.y_px, g.radius_px});
  return circles;
}

// Writes `uv` with the true (green) and measured (red) bars to $FRINGE_TEST_OVERLAY_DIR/name.png.
void WriteOverlayIfAsked(const std::string& name,
                         const cv::Mat& uv,
                         const std::vector<GrainCircle>& grains,
                         const std::vector<std::optional<double>>& truth,
                         const std::vector<GrainOrientation>& measured) {
  const char* dir = std::getenv("FRINGE_TEST_OVERLAY_DIR");
  if (dir == nullptr || uv.empty()) return;
  cv::Mat gray, bgr;
  ToUnitFloat(uv).convertTo(gray, CV_8U, 255.0);
  cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
  const auto draw = [&](const GrainCircle& g, double theta, const cv::Scalar& colour) {
    const double dx = g.radius_px * std::cos(theta), dy = g.radius_px * std::sin(theta);
    cv::line(bgr, cv::Point2d(g.x_px - dx, g.y_px - dy), cv::Point2d(g.x_px + dx, g.y_px + dy),
             colour, 1, cv::LINE_AA);
  };
  for (size_t i = 0; i < grains.size(); ++i) {
    if (i < truth.size() && truth[i]) draw(grains[i], *truth[i], {0, 255, 0});
    if (i < measured.size() && measured[i].theta_rad) {
      draw(grains[i], *measured[i].theta_rad, {0, 0, 255});
    }
  }
  std::string file = name;
  std::replace(file.begin(), file.end(), '/', '_');
  WriteImage(std::string(dir) + "/" + file + ".png", bgr);
}

// --- Accuracy on a grid of noisy rendered grains -------------------------------------------

struct AccuracyCase {
  int bit_depth;
  Binarization binarization;
};

void PrintTo(const AccuracyCase& c, std::ostream* os) {
  *os << c.bit_depth << "bit_" << ToString(c.binarization);
}

class OrientationAccuracy : public ::testing::TestWithParam<AccuracyCase> {};

// 40 grains (8 x 5 grid, pitch 170 px, radius 60 or 75 px, centres jittered by up to ±5 px) with
// random θ drawn from std::mt19937_64 seed 2024 (mapped to [0, π) by hand: portable).
TEST_P(OrientationAccuracy, RmsErrorOnNoisyRenderedGrainsBelowHalfADegree) {
  std::mt19937_64 rng(2024);
  const auto uniform = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  std::vector<Grain> grains;
  for (int row = 0; row < 5; ++row) {
    for (int col = 0; col < 8; ++col) {
      Grain g;
      g.id = static_cast<int>(grains.size());
      g.x_px = 85 + 170 * col + 10 * (uniform() - 0.5);
      g.y_px = 85 + 170 * row + 10 * (uniform() - 0.5);
      g.radius_px = uniform() < 0.5 ? 60.0 : 75.0;
      g.theta_rad = kPi * uniform();
      grains.push_back(g);
    }
  }
  const Scene scene = UvScene(8 * 170, 5 * 170, grains, RigUv(GetParam().bit_depth));
  const cv::Mat uv = RenderUv(scene);
  OrientationOptions options;
  options.binarization = GetParam().binarization;
  const std::vector<GrainCircle> circles = Circles(grains);
  const std::vector<GrainOrientation> result = MeasureOrientations(uv, circles, options);
  ASSERT_EQ(result.size(), grains.size());

  double sum2 = 0.0, worst = 0.0;
  int n = 0;
  std::vector<std::optional<double>> truth;
  for (size_t i = 0; i < grains.size(); ++i) {
    truth.push_back(grains[i].theta_rad);
    const GrainOrientation& r = result[i];
    EXPECT_FALSE(r.no_bar) << "grain " << i;
    EXPECT_FALSE(r.ambiguous_bar) << "grain " << i;
    EXPECT_FALSE(r.bar_clipped) << "grain " << i;
    EXPECT_GE(r.confidence, 0.5) << "grain " << i;
    EXPECT_LE(r.confidence, 1.0) << "grain " << i;
    if (!r.theta_rad || r.bar_clipped) continue;
    EXPECT_GE(*r.theta_rad, 0.0);
    EXPECT_LT(*r.theta_rad, kPi);
    const double e = ErrorDeg(*r.theta_rad, grains[i].theta_rad);
    EXPECT_LT(e, kMaxTolDeg) << "grain " << i << " theta " << grains[i].theta_rad;
    sum2 += e * e;
    worst = std::max(worst, e);
    ++n;
  }
  ASSERT_EQ(n, 40);
  const double rms = std::sqrt(sum2 / n);
  EXPECT_LE(rms, kRmsTolDeg);
  EXPECT_LE(rms, kNoiseRmsTolDeg);
  RecordProperty("rms_error_deg", std::to_string(rms));
  RecordProperty("max_error_deg", std::to_string(worst));
  std::printf("[ orientation ] %d-bit %s: RMS %.4f deg, max %.4f deg over %d grains\n",
              GetParam().bit_depth, ToString(GetParam().binarization).c_str(), rms, worst, n);
  if (HasFailure()) WriteOverlayIfAsked("accuracy", uv, circles, truth, result);
}

INSTANTIATE_TEST_SUITE_P(BitDepths,
                         OrientationAccuracy,
                         ::testing::Values(AccuracyCase{8, Binarization::kOtsu},
                                           AccuracyCase{16, Binarization::kOtsu},
                                           AccuracyCase{32, Binarization::kOtsu},
                                           AccuracyCase{8, Binarization::kAdaptive}),
                         [](const ::testing::TestParamInfo<AccuracyCase>& info) {
                           return std::to_string(info.param.bit_depth) + "bit_" +
                                  ToString(info.param.binarization);
                         });

// --- Hard cases ------------------------------------------------------------------------------

// One grain to measure, in its image, with its true θ (absent: no bar).
struct GrainImage {
  cv::Mat uv;
  GrainCircle grain;
  std::optional<double> theta;
};

// One rendered grain of the rig in a 171 x 171 image (or `width` x `height`), centre (x, y).
GrainImage RenderedGrain(double x,
                         double y,
                         double radius,
                         double theta,
                         UvImageSpec uv = RigUv(8),
                         std::vector<Effect> extra_effects = {},
                         int width = 171,
                         int height = 171) {
  Grain g;
  g.x_px = x;
  g.y_px = y;
  g.radius_px = radius;
  g.theta_rad = theta;
  Scene s = UvScene(width, height, {g}, uv);
  s.effects.insert(s.effects.begin(), extra_effects.begin(), extra_effects.end());
  const bool has_bar = uv.bar_level != uv.grain_level;
  return {RenderUv(s), {x, y, radius}, has_bar ? std::optional<double>(theta) : std::nullopt};
}

// A stripe drawn with cv::line: through the point at `offset_px` from the centre along the
// stripe's normal, at angle `angle`, `width_px` wide, `half_length_px` either side (clipped by the
// disk).
struct Stripe {
  double angle;
  double offset_px;
  int width_px;
  double half_length_px = 1000.0;
};

// A bright round spot (dust, a reflection) centred (dx, dy) from the grain centre.
struct Spot {
  double dx;
  double dy;
  double radius_px;
};

// An 8-bit 171 x 171 image of one grain (R 60 at (85.4, 84.7) + `shift`, level 0.1) carrying the
// stripes and spots at level 1.0, blurred (σ 1 px) and with Gaussian noise σ 0.02 (cv::RNG seed
// 5): the renderer draws one bar only, so crossed bars and stray stripes are drawn here.
GrainImage DrawnGrain(const std::vector<Stripe>& stripes,
                      double theta,
                      const std::vector<Spot>& spots = {},
                      cv::Point2d shift = {0.0, 0.0}) {
  const double cx = 85.4 + shift.x, cy = 84.7 + shift.y, radius = 60.0;
  cv::Mat disk = cv::Mat::zeros(171, 171, CV_32F), layer = cv::Mat::zeros(171, 171, CV_32F);
  constexpr int kShift = 8;  // sub-pixel end points for cv::line
  const auto fixed = [](double x, double y) {
    return cv::Point(static_cast<int>(std::lround(x * (1 << kShift))),
                     static_cast<int>(std::lround(y * (1 << kShift))));
  };
  for (const Stripe& s : stripes) {
    const double ux = std::cos(s.angle), uy = std::sin(s.angle);
    const double px = cx - s.offset_px * uy, py = cy + s.offset_px * ux;
    cv::line(layer, fixed(px - s.half_length_px * ux, py - s.half_length_px * uy),
             fixed(px + s.half_length_px * ux, py + s.half_length_px * uy), cv::Scalar(1.0),
             s.width_px, cv::LINE_AA, kShift);
  }
  for (const Spot& s : spots) {
    cv::circle(layer, fixed(cx + s.dx, cy + s.dy),
               static_cast<int>(std::lround(s.radius_px * (1 << kShift))), cv::Scalar(1.0),
               cv::FILLED, cv::LINE_AA, kShift);
  }
  for (int y = 0; y < disk.rows; ++y) {
    for (int x = 0; x < disk.cols; ++x) {
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= radius * radius) {
        disk.at<float>(y, x) = std::max(0.1f, layer.at<float>(y, x));
      }
    }
  }
  cv::GaussianBlur(disk, disk, cv::Size(0, 0), 1.0);
  cv::Mat noise(disk.size(), CV_32F);
  cv::RNG rng(5);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 0.02);
  disk += noise;
  cv::Mat uv;
  disk.convertTo(uv, CV_8U, 255.0);  // saturates to [0, 255]
  return {uv, {cx, cy, radius}, theta};
}

struct HardCase {
  std::string name;
  std::function<GrainImage()> make;
  std::function<void(OrientationOptions&)> configure = [](OrientationOptions&) {};
  bool no_bar = false;
  bool ambiguous = false;
  bool clipped = false;
  double tol_deg = kSingleTolDeg;  // for θ when there is a bar
  // Another acceptable θ (crossed bars: either may win); NaN: none.
  double other_theta = std::nan("");
};

void PrintTo(const HardCase& c, std::ostream* os) { *os << c.name; }

class OrientationHardCase : public ::testing::TestWithParam<HardCase> {};

TEST_P(OrientationHardCase, FlagsAndTheta) {
  const HardCase& c = GetParam();
  const GrainImage setup = c.make();
  OrientationOptions options;
  c.configure(options);
  const std::vector<GrainOrientation> result =
      MeasureOrientations(setup.uv, {setup.grain}, options);
  ASSERT_EQ(result.size(), 1u);
  const GrainOrientation& r = result[0];
  EXPECT_EQ(r.no_bar, c.no_bar);
  EXPECT_EQ(r.ambiguous_bar, c.ambiguous);
  EXPECT_EQ(r.bar_clipped, c.clipped);
  EXPECT_GE(r.confidence, 0.0);
  EXPECT_LE(r.confidence, 1.0);
  if (c.no_bar) {
    EXPECT_FALSE(r.theta_rad.has_value());
    EXPECT_EQ(r.confidence, 0.0);
  } else {
    ASSERT_TRUE(r.theta_rad.has_value());
    EXPECT_GE(*r.theta_rad, 0.0);
    EXPECT_LT(*r.theta_rad, kPi);
    ASSERT_TRUE(setup.theta.has_value());
    double error = ErrorDeg(*r.theta_rad, *setup.theta);
    if (!std::isnan(c.other_theta)) error = std::min(error, ErrorDeg(*r.theta_rad, c.other_theta));
    EXPECT_LT(error, c.tol_deg) << "measured " << *r.theta_rad << ", true " << *setup.theta;
    EXPECT_GT(r.confidence, 0.0);
    // Crossed bars leave a small vote margin; a lone bar a large one.
    if (c.ambiguous) {
      EXPECT_LT(r.confidence, 0.5);
    } else {
      EXPECT_GT(r.confidence, 0.3);
    }
  }
  if (HasFailure()) {
    WriteOverlayIfAsked("hard_" + c.name, setup.uv, {setup.grain}, {setup.theta}, result);
  }
}

std::vector<HardCase> HardCases() {
  std::vector<HardCase> cases;
  const auto add = [&cases](HardCase c) { cases.push_back(std::move(c)); };
  add({"ThetaZero", [] { return RenderedGrain(85.3, 84.6, 60, 0.0); }});
  add({"ThetaHalfPi", [] { return RenderedGrain(85.3, 84.6, 60, 0.5 * kPi); }});
  add({"ThetaJustBelowPi", [] { return RenderedGrain(85.3, 84.6, 60, kPi - 0.001); }});
  add({"ThetaJustBelowPiLargeGrain", [] { return RenderedGrain(85.3, 84.6, 75, kPi - 0.001); }});
  add({"ThetaJustAboveZero", [] { return RenderedGrain(85.3, 84.6, 75, 0.001); }});
  add({"BarTwoPixelsWide", [] { return RenderedGrain(85.3, 84.6, 60, 1.1, RigUv(8, 2.0)); }});
  add({"BarTwoPixelsWideNearPi",
       [] { return RenderedGrain(85.3, 84.6, 75, kPi - 0.002, RigUv(8, 2.0)); }});
  add({"FloatImage", [] { return RenderedGrain(85.3, 84.6, 60, 2.5, RigUv(32)); }});
  add({"SixteenBitImage", [] { return RenderedGrain(85.3, 84.6, 60, 0.7, RigUv(16)); }});
  // Cut by the left edge: the bar at 20° runs out of the image on the left.
  {
    HardCase c{"CutByLeftEdgeBarClipped", [] { return RenderedGrain(25.2, 84.6, 60, 0.35); }};
    c.clipped = true;
    c.tol_deg = kClippedTolDeg;
    add(c);
  }
  // Cut by the top edge, but the horizontal bar lies wholly inside: not clipped.
  add({"CutByTopEdgeBarInside", [] { return RenderedGrain(85.3, 30.4, 60, 0.0); }});
  // Cut by the bottom-right corner.
  {
    HardCase c{"CutByCornerBarClipped", [] { return RenderedGrain(150.3, 148.6, 60, 0.8); }};
    c.clipped = true;
    c.tol_deg = kClippedTolDeg;
    add(c);
  }
  // Centre 20 px left of the image: ~35 px of the bar are seen.
  {
    HardCase c{"CentreOutsideImageBarPartlySeen",
               [] { return RenderedGrain(-20.0, 84.6, 60, 0.3); }};
    c.clipped = true;
    c.tol_deg = kClippedTolDeg;
    add(c);
  }
  // The whole disk outside the image.
  {
    HardCase c{"DiskOutsideImage", [] {
                 GrainImage s = RenderedGrain(85.3, 84.6, 60, 0.3);
                 s.grain = {-100.0, 84.6, 60.0};
                 return s;
               }};
    c.no_bar = true;
    c.clipped = true;
    add(c);
  }
  {
    HardCase c{"NoBar", [] {
                 UvImageSpec uv = RigUv(8);
                 uv.bar_level = uv.grain_level;
                 return RenderedGrain(85.3, 84.6, 60, 0.3, uv);
               }};
    c.no_bar = true;
    add(c);
  }
  {
    HardCase c{"NoBarLargeGrainSixteenBit", [] {
                 UvImageSpec uv = RigUv(16);
                 uv.bar_level = uv.grain_level;
                 return RenderedGrain(85.3, 84.6, 75, 0.3, uv);
               }};
    c.no_bar = true;
    add(c);
  }
  {
    HardCase c{"NoBarUnderIlluminationGradient", [] {
                 UvImageSpec uv = RigUv(8);
                 uv.bar_level = uv.grain_level;
                 return RenderedGrain(85.3, 84.6, 60, 0.3, uv, {Gradient(0.5, 0.7)});
               }};
    c.no_bar = true;
    add(c);
  }
  {
    HardCase c{"NoBarNoNoise", [] {
                 UvImageSpec uv = RigUv(8);
                 uv.bar_level = uv.grain_level;
                 Grain g;
                 g.x_px = 85.3;
                 g.y_px = 84.6;
                 g.radius_px = 60;
                 Scene scene = UvScene(171, 171, {g}, uv);
                 scene.effects.clear();
                 return GrainImage{RenderUv(scene), {g.x_px, g.y_px, g.radius_px}, std::nullopt};
               }};
    c.no_bar = true;
    add(c);
  }
  // Illumination falls from 1.5 to 0.5 of full across the image (u from -1 to 1 along 0.7 rad).
  add({"IlluminationGradient",
       [] { return RenderedGrain(85.3, 84.6, 60, 2.0, RigUv(8), {Gradient(0.5, 0.7)}); }});
  add({"IlluminationGradientAlongBar",
       [] { return RenderedGrain(85.3, 84.6, 75, 0.4, RigUv(8), {Gradient(0.5, 0.4)}); }});
  {
    HardCase c{"IlluminationGradientAdaptive",
               [] { return RenderedGrain(85.3, 84.6, 60, 2.0, RigUv(8), {Gradient(0.5, 0.7)}); }};
    c.configure = [](OrientationOptions& o) { o.binarization = Binarization::kAdaptive; };
    add(c);
  }
  {
    HardCase c{"HoughOnlyWithoutRefinement", [] { return RenderedGrain(85.3, 84.6, 60, 1.234); }};
    c.configure = [](OrientationOptions& o) { o.refine = false; };
    c.tol_deg = kHoughOnlyTolDeg;
    add(c);
  }
  // A neighbour touching on the right whose bar points at the contact: masked out by the pad.
  add({"TouchingNeighbourBarPointsAtContact", [] {
         Grain a, b;
         a.x_px = 85.3;
         a.y_px = 84.6;
         a.radius_px = 60;
         a.theta_rad = 1.3;
         b.id = 1;
         b.x_px = 85.3 + 60 + 75;
         b.y_px = 84.6;
         b.radius_px = 75;
         b.theta_rad = 0.0;
         const Scene s = UvScene(300, 171, {a, b}, RigUv(8));
         return GrainImage{RenderUv(s), {a.x_px, a.y_px, a.radius_px}, a.theta_rad};
       }});
  // Drawn with cv::line: the control (one bar), then the cases the renderer cannot draw.
  add({"DrawnSingleBar", [] { return DrawnGrain({{0.6, 0.0, 8}}, 0.6); }});
  {
    HardCase c{"CrossedBars", [] {
                 return DrawnGrain({{0.6, 0.0, 8}, {0.6 + 0.5 * kPi, 0.0, 8}}, 0.6);
               }};
    c.ambiguous = true;
    c.other_theta = 0.6 + 0.5 * kPi;
    c.tol_deg = kStripeTolDeg;
    add(c);
  }
  {
    HardCase c{"BarsCrossingAt40Degrees", [] {
                 return DrawnGrain({{2.0, 0.0, 8}, {2.0 + 40 * kDeg, 0.0, 8}}, 2.0);
               }};
    c.ambiguous = true;
    c.other_theta = 2.0 + 40 * kDeg;
    c.tol_deg = kStripeTolDeg;
    add(c);
  }
  {
    // A second, narrower stripe 25 px off centre at 60° to the bar, crossing the disk.
    HardCase c{"BarPlusSecondStripe", [] {
                 return DrawnGrain({{0.6, 0.0, 8}, {0.6 + 60 * kDeg, 25.0, 3}}, 0.6);
               }};
    c.ambiguous = true;
    c.tol_deg = kStripeTolDeg;
    add(c);
  }
  {
    // A short scratch (30 px, a quarter of the bar's votes) 30 px off centre: not a rival.
    HardCase c{"BarPlusShortScratch", [] {
                 return DrawnGrain({{0.6, 0.0, 8}, {0.6 + 70 * kDeg, 30.0, 3, 15.0}}, 0.6);
               }};
    c.tol_deg = kStripeTolDeg;
    add(c);
  }
  {
    // A round spot of radius 6 px at the centre and no bar: bright and contrasted enough, but
    // every line through it is short.
    HardCase c{"CentralSpotIsNoBar", [] {
                 GrainImage g = DrawnGrain({}, 0.0, {{0.0, 0.0, 6.0}});
                 g.theta.reset();
                 return g;
               }};
    c.no_bar = true;
    add(c);
  }
  {
    // A 30 px stub through the centre: a quarter of the chord.
    HardCase c{"ShortStubIsNoBar", [] {
                 GrainImage g = DrawnGrain({{0.9, 0.0, 8, 15.0}}, 0.9);
                 g.theta.reset();
                 return g;
               }};
    c.no_bar = true;
    add(c);
  }
  // A bar with a bright spot on it, off centre: the spot's pixels sit in the band symmetrically
  // about the axis only to first order.
  {
    HardCase c{
        "BarWithSpotOnIt", [] {
          return DrawnGrain({{2.4, 0.0, 8}}, 2.4, {{25 * std::cos(2.4), 25 * std::sin(2.4), 5.0}});
        }};
    c.tol_deg = kStripeTolDeg;
    add(c);
  }
  return cases;
}

INSTANTIATE_TEST_SUITE_P(Cases,
                         OrientationHardCase,
                         ::testing::ValuesIn(HardCases()),
                         [](const ::testing::TestParamInfo<HardCase>& info) {
                           return info.param.name;
                         });

// --- Invariants and inputs -------------------------------------------------------------------

// Hough votes must not depend on where a bar's axis falls between accumulator bins: crossed bars
// at many angles and sub-pixel positions are all ambiguous, and each single bar is not.
TEST(Orientation, AmbiguityDoesNotDependOnSubPixelPosition) {
  const OrientationOptions o;
  int n = 0;
  for (double angle : {0.05, 0.3, 0.61, 0.95, 1.37}) {
    for (double shift : {0.0, 0.25, 0.5, 0.75}) {
      const cv::Point2d d(shift, 0.37 * shift);
      const GrainImage one = DrawnGrain({{angle, 0.0, 8}}, angle, {}, d);
      const GrainImage two =
          DrawnGrain({{angle, 0.0, 8}, {angle + 0.5 * kPi, 0.0, 8}}, angle, {}, d);
      const GrainOrientation r1 = MeasureOrientations(one.uv, {one.grain}, o)[0];
      const GrainOrientation r2 = MeasureOrientations(two.uv, {two.grain}, o)[0];
      EXPECT_FALSE(r1.ambiguous_bar) << angle << " " << shift;
      EXPECT_TRUE(r2.ambiguous_bar) << angle << " " << shift;
      ASSERT_TRUE(r1.theta_rad.has_value());
      EXPECT_LT(ErrorDeg(*r1.theta_rad, angle), kSingleTolDeg) << angle << " " << shift;
      ++n;
    }
  }
  EXPECT_EQ(n, 20);
}

TEST(Orientation, ThetaAndThetaPlusPiGiveTheSameResult) {
  for (double theta : {0.7, 0.0005, 3.0}) {
    const GrainImage a = RenderedGrain(85.3, 84.6, 60, theta);
    const GrainImage b = RenderedGrain(85.3, 84.6, 60, theta + kPi);
    const OrientationOptions o;
    const GrainOrientation ra = MeasureOrientations(a.uv, {a.grain}, o)[0];
    const GrainOrientation rb = MeasureOrientations(b.uv, {b.grain}, o)[0];
    ASSERT_TRUE(ra.theta_rad && rb.theta_rad);
    EXPECT_LT(ErrorDeg(*ra.theta_rad, *rb.theta_rad), kSameBarTolDeg) << theta;
    EXPECT_LT(ErrorDeg(*ra.theta_rad, theta), kSingleTolDeg) << theta;
    EXPECT_EQ(ra.no_bar, rb.no_bar);
    EXPECT_EQ(ra.ambiguous_bar, rb.ambiguous_bar);
    EXPECT_EQ(ra.bar_clipped, rb.bar_clipped);
  }
}

TEST(Orientation, ResultsFollowTheGrainOrderAndDoNotDependOnOtherGrains) {
  const GrainImage a = RenderedGrain(85.3, 84.6, 60, 0.9);
  const OrientationOptions o;
  const GrainOrientation alone = MeasureOrientations(a.uv, {a.grain}, o)[0];
  const std::vector<GrainOrientation> three =
      MeasureOrientations(a.uv, {{-500, -500, 60}, a.grain, a.grain}, o);
  ASSERT_EQ(three.size(), 3u);
  EXPECT_TRUE(three[0].no_bar);
  ASSERT_TRUE(three[1].theta_rad && three[2].theta_rad && alone.theta_rad);
  EXPECT_EQ(*three[1].theta_rad, *alone.theta_rad);
  EXPECT_EQ(*three[2].theta_rad, *alone.theta_rad);
  EXPECT_EQ(three[1].confidence, alone.confidence);
}

TEST(Orientation, CrossedBarsHaveLowerConfidenceThanOne) {
  const GrainImage one = DrawnGrain({{0.6, 0.0, 8}}, 0.6);
  const GrainImage two = DrawnGrain({{0.6, 0.0, 8}, {0.6 + 0.5 * kPi, 0.0, 8}}, 0.6);
  const OrientationOptions o;
  const GrainOrientation r1 = MeasureOrientations(one.uv, {one.grain}, o)[0];
  const GrainOrientation r2 = MeasureOrientations(two.uv, {two.grain}, o)[0];
  EXPECT_GT(r1.confidence, 2 * r2.confidence);
}

TEST(Orientation, EmptyGrainListGivesEmptyResult) {
  const GrainImage a = RenderedGrain(85.3, 84.6, 60, 0.9);
  EXPECT_TRUE(MeasureOrientations(a.uv, {}, OrientationOptions()).empty());
}

TEST(Orientation, DegenerateGrainsGetNoBar) {
  const GrainImage a = RenderedGrain(85.3, 84.6, 60, 0.9);
  const double nan = std::nan("");
  const std::vector<GrainOrientation> r = MeasureOrientations(
      a.uv, {{85.3, 84.6, 0.0}, {85.3, 84.6, 2.0}, {nan, 84.6, 60}, {85.3, 84.6, -5}},
      OrientationOptions());
  ASSERT_EQ(r.size(), 4u);
  for (const GrainOrientation& g : r) {
    EXPECT_TRUE(g.no_bar);
    EXPECT_FALSE(g.theta_rad.has_value());
  }
}

TEST(Orientation, RejectsBadImages) {
  const std::vector<GrainCircle> grains = {{50, 50, 30}};
  const OrientationOptions o;
  EXPECT_THROW(MeasureOrientations(cv::Mat(), grains, o), std::invalid_argument);
  EXPECT_THROW(MeasureOrientations(cv::Mat(), {}, o), std::invalid_argument);
  EXPECT_THROW(MeasureOrientations(cv::Mat(100, 100, CV_8UC3, cv::Scalar::all(0)), grains, o),
               std::invalid_argument);
  EXPECT_THROW(MeasureOrientations(cv::Mat(100, 100, CV_64F, cv::Scalar::all(0)), grains, o),
               std::invalid_argument);
  try {
    MeasureOrientations(cv::Mat(100, 100, CV_16UC3, cv::Scalar::all(0)), grains, o);
    FAIL() << "accepted a 3-channel image";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("CV_16UC3"), std::string::npos) << e.what();
  }
}

TEST(Orientation, RejectsBadOptions) {
  const GrainImage a = RenderedGrain(85.3, 84.6, 60, 0.9);
  OrientationOptions o;
  o.ambiguity_ratio = 0.0;
  EXPECT_THROW(MeasureOrientations(a.uv, {a.grain}, o), std::invalid_argument);
}

// --- Options ---------------------------------------------------------------------------------

TEST(OrientationOptions, DefaultsPassCheck) { EXPECT_NO_THROW(OrientationOptions().Check()); }

using CheckCase = testing::OptionsCheckCase<OrientationOptions>;

class OrientationOptionsCheck : public ::testing::TestWithParam<CheckCase> {};

TEST_P(OrientationOptionsCheck, NamesTheField) {
  OrientationOptions o;
  GetParam().mutate(o);
  testing::ExpectCheckNamesField(o, "OrientationOptions", GetParam());
}

INSTANTIATE_TEST_SUITE_P(
    Bounds,
    OrientationOptionsCheck,
    ::testing::Values(
        CheckCase{"NegativePad", [](OrientationOptions& o) { o.rim_pad_px = -1; }, "rim_pad_px"},
        CheckCase{"NanPad", [](OrientationOptions& o) { o.rim_pad_px = std::nan(""); },
                  "rim_pad_px"},
        CheckCase{"EvenBlock", [](OrientationOptions& o) { o.adaptive_block_px = 30; },
                  "adaptive_block_px"},
        CheckCase{"TinyBlock", [](OrientationOptions& o) { o.adaptive_block_px = 1; },
                  "adaptive_block_px"},
        CheckCase{"OffsetOne", [](OrientationOptions& o) { o.adaptive_offset = 1.0; },
                  "adaptive_offset"},
        CheckCase{"ZeroAngleStep", [](OrientationOptions& o) { o.hough_angle_resolution_deg = 0; },
                  "hough_angle_resolution_deg"},
        CheckCase{"HugeAngleStep", [](OrientationOptions& o) { o.hough_angle_resolution_deg = 11; },
                  "hough_angle_resolution_deg"},
        CheckCase{"ZeroRhoStep", [](OrientationOptions& o) { o.hough_distance_resolution_px = 0; },
                  "hough_distance_resolution_px"},
        CheckCase{"NegativeCentreBand",
                  [](OrientationOptions& o) { o.hough_centre_band_px = -0.1; },
                  "hough_centre_band_px"},
        CheckCase{"ZeroRefineBand", [](OrientationOptions& o) { o.refine_band_px = 0; },
                  "refine_band_px"},
        CheckCase{"NegativeMargin", [](OrientationOptions& o) { o.refine_margin_px = -1; },
                  "refine_margin_px"},
        CheckCase{"NoIterations", [](OrientationOptions& o) { o.refine_iterations = 0; },
                  "refine_iterations"},
        CheckCase{"ZeroRatio", [](OrientationOptions& o) { o.ambiguity_ratio = 0; },
                  "ambiguity_ratio"},
        CheckCase{"RatioAboveOne", [](OrientationOptions& o) { o.ambiguity_ratio = 1.5; },
                  "ambiguity_ratio"},
        CheckCase{"RightAngle", [](OrientationOptions& o) { o.ambiguity_min_angle_deg = 90; },
                  "ambiguity_min_angle_deg"},
        CheckCase{"NoPixels", [](OrientationOptions& o) { o.min_bar_pixels = 0; },
                  "min_bar_pixels"},
        CheckCase{"LengthFractionAboveOne",
                  [](OrientationOptions& o) { o.min_bar_length_fraction = 1.1; },
                  "min_bar_length_fraction"},
        CheckCase{"ContrastAboveOne", [](OrientationOptions& o) { o.min_contrast = 1.5; },
                  "min_contrast"},
        CheckCase{"NegativeCnr", [](OrientationOptions& o) { o.min_contrast_to_noise = -1; },
                  "min_contrast_to_noise"},
        CheckCase{"BadEnum",
                  [](OrientationOptions& o) { o.binarization = static_cast<Binarization>(7); },
                  "binarization"}),
    [](const ::testing::TestParamInfo<CheckCase>& info) { return info.param.name; });

TEST(OrientationOptions, JsonRoundTrip) {
  OrientationOptions o;
  o.binarization = Binarization::kAdaptive;
  o.rim_pad_px = 4.5;
  o.adaptive_block_px = 21;
  o.adaptive_offset = 0.2;
  o.hough_angle_resolution_deg = 0.25;
  o.hough_distance_resolution_px = 2.0;
  o.hough_centre_band_px = 5.0;
  o.refine = false;
  o.refine_band_px = 12.0;
  o.refine_margin_px = 2.0;
  o.refine_iterations = 5;
  o.ambiguity_ratio = 0.7;
  o.ambiguity_min_angle_deg = 15.0;
  o.min_bar_pixels = 50;
  o.min_bar_length_fraction = 0.7;
  o.min_contrast = 0.1;
  o.min_contrast_to_noise = 6.0;
  const nlohmann::json j = OrientationOptionsToJson(o);
  const OrientationOptions back = OrientationOptionsFromJson(j, "options.json");
  EXPECT_EQ(OrientationOptionsToJson(back), j);
  EXPECT_EQ(j.at("binarization"), "adaptive");
  EXPECT_EQ(back.binarization, Binarization::kAdaptive);
  EXPECT_EQ(back.refine, false);
  EXPECT_EQ(back.min_bar_pixels, 50);
  EXPECT_EQ(back.hough_angle_resolution_deg, 0.25);
  // Missing keys keep their defaults.
  const OrientationOptions defaults = OrientationOptionsFromJson(nlohmann::json::object(), "x");
  EXPECT_EQ(OrientationOptionsToJson(defaults), OrientationOptionsToJson(OrientationOptions()));
}

TEST(OrientationOptions, JsonIsStrict) {
  const auto message = [](const nlohmann::json& j) -> std::string {
    try {
      OrientationOptionsFromJson(j, "options.json");
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "";
  };
  const std::string unknown = message({{"rim_pad_px", 2.0}, {"hough_resolution", 1.0}});
  EXPECT_NE(unknown.find("options.json"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("/hough_resolution"), std::string::npos) << unknown;
  const std::string type = message({{"refine", "yes"}});
  EXPECT_NE(type.find("/refine"), std::string::npos) << type;
  const std::string choice = message({{"binarization", "sauvola"}});
  EXPECT_NE(choice.find("/binarization"), std::string::npos) << choice;
  EXPECT_NE(message(nlohmann::json::array()), "");
}

TEST(OrientationOptions, BinarizationNames) {
  for (Binarization b : {Binarization::kOtsu, Binarization::kAdaptive}) {
    EXPECT_EQ(BinarizationFromString(ToString(b)), b);
  }
  EXPECT_EQ(ToString(Binarization::kOtsu), "otsu");
  EXPECT_THROW(BinarizationFromString("Otsu"), std::invalid_argument);
}

}  // namespace
}  // namespace fringe
