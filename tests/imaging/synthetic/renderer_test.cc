// The renderer against physics: the Brazilian disk's closed form, area-exact edges and bars,
// convergence of area averages with supersampling, numerical stability, and laziness.
#include "imaging/synthetic/renderer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <tuple>

#include "imaging/circle_coverage.h"
#include "imaging/gradient_squared.h"
#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/truth.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

using testing::BrazilianDiskScene;

constexpr double kPi = 3.14159265358979323846;

double CentreFringeOrder(double force_N, double radius_px, double px_per_mm, double f_sigma) {
  const double diameter_m = 2 * radius_px / px_per_mm * 1e-3;
  return 8 * force_N /
         (kPi * diameter_m * f_sigma);  // docs/physics.md, "Stress in a disk under point loads"
}

// Fits N0 of the profile I(y) = sin^2(pi N0 D^2 / (D^2 - 4 y^2)) along the loaded diameter to the
// rendered pixels by a fine scan: the image's own estimate of the centre fringe order.
double FitCentreFringeOrder(
    const cv::Mat& image, double cx, double cy, double radius, double max_u) {
  double best_n0 = 0, best_err = 1e300;
  for (double n0 = 0.2; n0 < 8.0; n0 += 2e-4) {
    double err = 0;
    for (int dy = -static_cast<int>(max_u * radius); dy <= max_u * radius; ++dy) {
      const double u = dy / radius;
      const double s = std::sin(kPi * n0 / (1 - u * u));
      const double r = image.at<float>(static_cast<int>(cy) + dy, static_cast<int>(cx)) - s * s;
      err += r * r;
    }
    if (err < best_err) {
      best_err = err;
      best_n0 = n0;
    }
  }
  return best_n0;
}

TEST(Renderer, BrazilianCentreFringeOrderWithinOnePercent) {
  const double radius = 200, ppm = 9.4, f_sigma = 700;
  for (double n_target : {0.8, 2.3, 3.7}) {
    const double diameter_m = 2 * radius / ppm * 1e-3;
    const double force = n_target * kPi * diameter_m * f_sigma / 8;
    const Scene scene = BrazilianDiskScene(force, radius, 2 * radius + 11, ppm, f_sigma);
    const RenderedScene r = RenderScene(scene);
    const double expected = CentreFringeOrder(force, radius, ppm, f_sigma);
    ASSERT_NEAR(r.grains[0].center_fringe_order, expected, 1e-9 * expected);
    const Grain& g = scene.grains[0];
    const double fitted = FitCentreFringeOrder(r.polarized, g.x_px, g.y_px, radius, 0.7);
    EXPECT_NEAR(fitted, expected, 0.01 * expected) << "target N0 " << n_target;
  }
}

// Dark fringes (I < 0.25, i.e. N within 0.16 of an integer) crossed along the loaded diameter.
int CountDarkFringes(const cv::Mat& image, int cx, int cy, int half_length) {
  int count = 0;
  bool in_dark = false;
  for (int dy = -half_length; dy <= half_length; ++dy) {
    const bool dark = image.at<float>(cy + dy, cx) < 0.25f;
    if (dark && !in_dark) ++count;
    in_dark = dark;
  }
  return count;
}

TEST(Renderer, BrazilianFringeCountAlongLoadedDiameterMatchesClosedForm) {
  const double radius = 200, ppm = 9.4, f_sigma = 700;
  for (double n0 : {1.3, 2.3, 3.45}) {
    const double diameter_m = 2 * radius / ppm * 1e-3;
    const double force = n0 * kPi * diameter_m * f_sigma / 8;
    const Scene scene = BrazilianDiskScene(force, radius, 2 * radius + 11, ppm, f_sigma);
    const RenderedScene r = RenderScene(scene);
    // Closed form N(u) = N0 / (1 - u^2): pick the end u where N is half-way between integers,
    // so that no fringe sits on the end of the counted segment.
    const double n_end = std::floor(n0 + 4) + 0.5;
    const double u_end = std::sqrt(1 - n0 / n_end);
    int expected = 0;
    for (int k = static_cast<int>(std::ceil(n0)); k <= n_end; ++k) expected += 2;  // both halves
    const Grain& g = scene.grains[0];
    EXPECT_EQ(CountDarkFringes(r.polarized, static_cast<int>(g.x_px), static_cast<int>(g.y_px),
                               static_cast<int>(u_end * radius)),
              expected)
        << "N0 = " << n0;
  }
}

TEST(Renderer, BrightFieldIsTheComplementOfDarkField) {
  Scene scene = BrazilianDiskScene(5.0, 40, 101);
  const cv::Mat dark = RenderScene(scene).polarized;
  scene.polarized->field = Field::kBright;
  scene.polarized->background_level = 0.0;  // same background, to compare the grain only
  const cv::Mat bright = RenderScene(scene).polarized;
  const Grain& g = scene.grains[0];
  double worst = 0;
  for (int y = 0; y < dark.rows; ++y) {
    for (int x = 0; x < dark.cols; ++x) {
      if (std::hypot(x - g.x_px, y - g.y_px) < g.radius_px - 1) {
        worst = std::max(worst, std::abs(dark.at<float>(y, x) + bright.at<float>(y, x) - 1.0));
      }
    }
  }
  EXPECT_LT(worst, 1e-5);  // float rounding of the stored values
}

// A grain with four balanced loads of a few newtons, as in a packing.
Scene ConvergenceScene(int max_supersampling) {
  Scene s = BrazilianDiskScene(2.0, 60, 141);
  Grain& g = s.grains[0];
  g.contacts = {{0.3, 2.0, 0, -1, Wall::kNone},
                {0.3 + kPi, 2.0, 0, -1, Wall::kNone},
                {1.9, 1.2, 0, -1, Wall::kNone},
                {1.9 + kPi, 1.2, 0, -1, Wall::kNone}};
  s.polarized->max_supersampling = max_supersampling;
  return s;
}

TEST(Renderer, GrainMeansConvergeAsSupersamplingRises) {
  double previous_i = -1, previous_g2 = -1;
  for (int level : {2, 4, 8, 16, 32, 64}) {
    const Scene scene = ConvergenceScene(level);
    const RenderedScene r = RenderScene(scene);
    const Grain& g = scene.grains[0];
    const double mean_i = testing::MeanInDisk(r.polarized, g.x_px, g.y_px, g.radius_px);
    const double mean_g2 = testing::MeanInDisk(FourDirectionGradientSquared(r.polarized), g.x_px,
                                               g.y_px, g.radius_px - 2);
    std::printf("max_supersampling %2d: mean I %.6f, mean G2 %.6g, unresolved px %lld\n", level,
                mean_i, mean_g2, static_cast<long long>(r.stats.unresolved_pixels));
    if (previous_i >= 0) {
      EXPECT_LT(std::abs(mean_i - previous_i), 1e-3) << "level " << level;
      // G2 weighs the fast fringes near the contacts most: it settles from 8 x 8 sub-samples on
      // (2 -> 4: 7 %, 4 -> 8: 0.3 %, then < 1e-4 here); the default cap, 16, is past that.
      if (level >= 16) {
        EXPECT_LT(std::abs(mean_g2 - previous_g2), 1e-3 * previous_g2) << "level " << level;
      }
    }
    previous_i = mean_i;
    previous_g2 = mean_g2;
  }
}

TEST(Renderer, WhiteEdgesAreExactAreas) {
  Scene s;
  s.image = {200, 150, 9.4};
  s.grains = {{0, 50.3, 60.7, 20.25, 0.0, {}}, {1, 140.1, 80.9, 33.3, 0.0, {}}};
  WhiteImageSpec w;
  w.bit_depth = 32;
  w.background = {0.0};
  w.grain = {1.0};
  s.white = w;
  const cv::Mat white = RenderScene(s).white;
  ASSERT_EQ(white.type(), CV_32FC1);
  const double expected = kPi * (20.25 * 20.25 + 33.3 * 33.3);
  EXPECT_NEAR(cv::sum(white)[0], expected, 1e-3);  // float storage of ~4000 pixels
}

TEST(Renderer, WhiteIsRgbInBgrOrder) {
  Scene s;
  s.image = {64, 64, 9.4};
  s.grains = {{0, 32, 32, 20, 0.0, {}}};
  s.white = WhiteImageSpec{};  // background (0.78, 0.75, 0.47), grain (0.35, 0.24, 0.24), 8-bit
  const cv::Mat white = RenderScene(s).white;
  ASSERT_EQ(white.type(), CV_8UC3);
  const cv::Vec3b bg = white.at<cv::Vec3b>(0, 0), grain = white.at<cv::Vec3b>(32, 32);
  EXPECT_EQ(bg[2], 199);    // red   0.78 * 255 = 198.9
  EXPECT_EQ(bg[0], 120);    // blue  0.47 * 255 = 119.85
  EXPECT_EQ(grain[2], 89);  // 0.35 * 255 = 89.25
}

Scene UvScene(double theta) {
  Scene s;
  s.image = {161, 161, 9.4};
  s.grains = {{0, 80.2, 79.7, 60, theta, {}}};
  UvImageSpec u;
  u.bit_depth = 32;
  u.bar_width_px = 10;
  u.grain_level = 0.1;
  u.bar_level = 0.9;
  s.uv = u;
  return s;
}

TEST(Renderer, UvBarHasTheExactAreaAndOrientation) {
  for (double theta : {0.0, 0.4, 1.5707963, 2.9}) {
    const cv::Mat uv = RenderScene(UvScene(theta)).uv;
    // Bar pixels, weighted by their bar fraction; second moments give the bar direction.
    double area = 0, sxx = 0, syy = 0, sxy = 0;
    for (int y = 0; y < uv.rows; ++y) {
      for (int x = 0; x < uv.cols; ++x) {
        // value = cov (0.1 + 0.8 f) with background 0: cov f is the bar's area in the pixel.
        const double cov = PixelCoverage(80.2, 79.7, 60, x, y);
        const double w = (uv.at<float>(y, x) - 0.1 * cov) / 0.8;
        area += w;
        const double dx = x - 80.2, dy = y - 79.7;
        sxx += w * dx * dx;
        syy += w * dy * dy;
        sxy += w * dx * dy;
      }
    }
    // Disk of radius R cut by a strip of half-width h through the centre:
    // 2 [h sqrt(R^2 - h^2) + R^2 asin(h / R)]. Interior pixels are exact; the few rim pixels the
    // bar reaches are sampled 8 x 8 (error ~1/64 px^2 each); float storage adds ~1e-7 a pixel.
    const double r = 60, h = 5;
    const double expected = 2 * (h * std::sqrt(r * r - h * h) + r * r * std::asin(h / r));
    EXPECT_NEAR(area, expected, 0.1) << theta;
    const double measured = std::fmod(0.5 * std::atan2(2 * sxy, sxx - syy) + kPi, kPi);
    double error = std::abs(measured - theta);
    error = std::min(error, kPi - error);
    EXPECT_LT(error, 0.2 * kPi / 180) << theta;
  }
}

TEST(Renderer, UvThetaAndThetaPlusPiAreTheSameBar) {
  const cv::Mat a = RenderScene(UvScene(0.7)).uv, b = RenderScene(UvScene(0.7 + kPi)).uv;
  EXPECT_LT(cv::norm(a, b, cv::NORM_INF), 1e-6);
}

TEST(Renderer, UnloadedGrainsCostNoStressEvaluation) {
  Scene s = BrazilianDiskScene(1.0, 30, 400);
  s.grains.clear();
  for (int i = 0; i < 25; ++i) {
    s.grains.push_back({i, 40.0 + 80 * (i % 5), 40.0 + 80 * (i / 5), 30, 0.0, {}});
  }
  EXPECT_EQ(RenderScene(s).stats.stress_evaluations, 0);
  s.grains[3].contacts = {{0, 1.0, 0, -1, Wall::kNone}, {kPi, 1.0, 0, -1, Wall::kNone}};
  const RenderedScene loaded = RenderScene(s);
  EXPECT_GT(loaded.stats.stress_evaluations, 2000);   // ~ pi 30^2 centres plus sub-samples
  EXPECT_LT(loaded.stats.stress_evaluations, 20000);  // and only inside that one grain
}

TEST(Renderer, RendersOnlyTheRequestedImages) {
  Scene s = UvScene(0.3);
  RenderedScene r = RenderScene(s);
  EXPECT_TRUE(r.white.empty());
  EXPECT_TRUE(r.polarized.empty());
  EXPECT_FALSE(r.uv.empty());
  s.white = WhiteImageSpec{};
  s.polarized = PolarizedImageSpec{};
  RenderOptions only_white;
  only_white.polarized = only_white.uv = false;
  r = RenderScene(s, only_white);
  EXPECT_FALSE(r.white.empty());
  EXPECT_TRUE(r.polarized.empty());
  EXPECT_TRUE(r.uv.empty());
  EXPECT_EQ(r.stats.stress_evaluations, 0);
}

TEST(Renderer, PressureIsSumOfNormalsOverTwoPiR) {
  const Scene s = BrazilianDiskScene(3.0, 60, 130, 9.4);
  const RenderedScene r = RenderScene(s);
  EXPECT_NEAR(r.grains[0].pressure_N_per_m, 6.0 / (2 * kPi * 60 / 9.4e3), 1e-9);
}

// Hard cases: every pixel finite and within full scale, whatever the scene.
struct HardCase {
  const char* name;
  Scene scene;
};

Scene HugeForce() { return BrazilianDiskScene(1e4, 60, 141); }
Scene TinyGrain() { return BrazilianDiskScene(0.5, 2.0, 9); }
Scene HugeGrain() { return BrazilianDiskScene(50.0, 1000.0, 2005); }
Scene CloseContacts() {
  Scene s = BrazilianDiskScene(1.0, 60, 141);
  const double delta = 0.1 / 60;  // contacts 0.1 px apart on the rim
  const double f = 3.0 / (2 * std::cos(0.5 * delta));
  s.grains[0].contacts = {{0.5 * kPi - 0.5 * delta, f, 0, -1, Wall::kNone},
                          {0.5 * kPi + 0.5 * delta, f, 0, -1, Wall::kNone},
                          {-0.5 * kPi, 3.0, 0, -1, Wall::kNone}};
  return s;
}
Scene EdgeCutGrains() {
  Scene s = BrazilianDiskScene(2.0, 60, 100);
  s.grains[0].x_px = -10;
  s.grains[0].y_px = 95;
  s.white = WhiteImageSpec{};
  s.uv = UvImageSpec{};
  return s;
}
Scene AllEffects() {
  Scene s = BrazilianDiskScene(3e3, 50, 121);
  s.white = WhiteImageSpec{};
  s.uv = UvImageSpec{};
  Effect e;
  for (EffectType t : {EffectType::kWhiteLight, EffectType::kBlur, EffectType::kGaussianNoise,
                       EffectType::kPoissonNoise, EffectType::kIlluminationGradient,
                       EffectType::kVignette, EffectType::kGamma, EffectType::kJpeg}) {
    e.type = t;
    e.sigma_px = 2;
    e.sigma = 0.5;
    e.photons = 3;
    e.amplitude = 1;
    e.strength = 1;
    e.gamma = 0.2;
    e.quality = 1;
    s.effects.push_back(e);
  }
  return s;
}

class RendererStability : public ::testing::TestWithParam<int> {};

TEST_P(RendererStability, FiniteAndWithinFullScale) {
  const std::vector<std::pair<const char*, Scene (*)()>> cases = {
      {"force 1e4 N", HugeForce},
      {"radius 2 px", TinyGrain},
      {"radius 1000 px", HugeGrain},
      {"contacts 0.1 px apart", CloseContacts},
      {"grain cut by the edge", EdgeCutGrains},
      {"every effect at its extreme", AllEffects}};
  const auto& [name, make] = cases[GetParam()];
  const Scene scene = make();
  const RenderedScene r = RenderScene(scene);
  for (const cv::Mat* m : {&r.white, &r.polarized, &r.uv}) {
    if (m->empty()) continue;
    cv::Mat f;
    m->convertTo(f, CV_64F);
    EXPECT_TRUE(cv::checkRange(f, true, nullptr, 0.0, m->depth() == CV_32F ? 1.0 + 1e-7 : 65536.0))
        << name;
  }
  for (const GrainRenderInfo& g : r.grains) {
    EXPECT_TRUE(std::isfinite(g.center_fringe_order)) << name;
    EXPECT_TRUE(std::isfinite(g.rim_traction_residual_N_per_m)) << name;
  }
}

INSTANTIATE_TEST_SUITE_P(HardCases, RendererStability, ::testing::Range(0, 6));

TEST(Renderer, FlagsGrainsWhoseFringesAreTooFineToResolve) {
  const Scene scene = HugeForce();
  const RenderedScene huge = RenderScene(scene);
  EXPECT_GT(huge.grains[0].unresolved_pixels, 100);
  // At the cap the oscillation average I0/2 stands in: the grain's mean tends to 1/2.
  const Grain& g = scene.grains[0];
  EXPECT_NEAR(testing::MeanInDisk(huge.polarized, g.x_px, g.y_px, g.radius_px), 0.5, 0.05);
  const RenderedScene light = RenderScene(BrazilianDiskScene(0.05, 60, 141));
  EXPECT_EQ(light.grains[0].unresolved_pixels, 0);
}

// Rim bands (docs/scene.md): a loaded grain and an unloaded one, all three images in float.
Scene RimScene(double width_px, double level) {
  Scene s = BrazilianDiskScene(1.5, 30, 160);
  s.grains[0].x_px = 40.3;
  s.grains[0].y_px = 41.6;
  s.grains.push_back({1, 110.7, 100.2, 24.6, 0.4, {}});
  WhiteImageSpec w;
  w.bit_depth = 32;
  w.background = {0.0};
  w.grain = {1.0};
  s.white = w;
  UvImageSpec u;
  u.bit_depth = 32;
  s.uv = u;
  if (width_px > 0) {
    Effect rim;
    rim.type = EffectType::kRim;
    rim.width_px = width_px;
    rim.level = level;
    s.effects.push_back(rim);
  }
  return s;
}

TEST(Renderer, RimBandHasItsLevelAndLeavesTheInteriorUnchanged) {
  constexpr double kWidth = 3.0, kLevel = 0.2;
  const RenderedScene plain = RenderScene(RimScene(0, 0));
  const RenderedScene rim = RenderScene(RimScene(kWidth, kLevel));
  const Scene scene = RimScene(kWidth, kLevel);
  for (const auto& [name, with, without] :
       {std::make_tuple("white", &rim.white, &plain.white),
        std::make_tuple("polarized", &rim.polarized, &plain.polarized),
        std::make_tuple("uv", &rim.uv, &plain.uv)}) {
    int band_pixels = 0, interior_pixels = 0;
    double band_sum = 0;
    for (const Grain& g : scene.grains) {
      for (int y = 0; y < with->rows; ++y) {
        for (int x = 0; x < with->cols; ++x) {
          const double outer = PixelCoverage(g.x_px, g.y_px, g.radius_px, x, y);
          const double inner = PixelCoverage(g.x_px, g.y_px, g.radius_px - kWidth, x, y);
          if (outer == 1.0 && inner == 0.0) {  // wholly inside the annulus
            ++band_pixels;
            band_sum += with->at<float>(y, x);
            EXPECT_EQ(with->at<float>(y, x), static_cast<float>(kLevel)) << name << x << "," << y;
          } else if (inner == 1.0) {  // wholly inside the inner disk: untouched
            ++interior_pixels;
            EXPECT_EQ(with->at<float>(y, x), without->at<float>(y, x)) << name << x << "," << y;
          }
        }
      }
    }
    EXPECT_GT(band_pixels, 150) << name;  // ~2 pi R (w - 1.4) px per grain
    EXPECT_GT(interior_pixels, 2500) << name;
    EXPECT_DOUBLE_EQ(band_sum / band_pixels, static_cast<float>(kLevel)) << name;
  }
}

TEST(Renderer, RimBandHasTheExactAnnulusArea) {
  // White: background 0, grain 1, band 0.5. The image sums the grains' areas with the annulus
  // pi (R^2 - (R - w)^2) at half weight: coverage(R) - coverage(R - w) is exact per pixel.
  constexpr double kWidth = 2.5, kLevel = 0.5;
  const Scene scene = RimScene(kWidth, kLevel);
  const RenderedScene r = RenderScene(scene);
  double expected = 0, annulus = 0;
  for (const Grain& g : scene.grains) {
    const double inner = g.radius_px - kWidth;
    expected += kPi * inner * inner + kLevel * kPi * (g.radius_px * g.radius_px - inner * inner);
    annulus += kPi * (g.radius_px * g.radius_px - inner * inner);
  }
  EXPECT_NEAR(cv::sum(r.white)[0], expected, 1e-3);  // float storage of ~5000 pixels
  // Dark field, unloaded grain 1 on a black background: the image is the band alone.
  const Grain& g = scene.grains[1];
  double sum = 0;
  for (int y = 70; y < 131; ++y) {
    for (int x = 80; x < 142; ++x) sum += r.polarized.at<float>(y, x);
  }
  const double inner = g.radius_px - kWidth;
  EXPECT_NEAR(sum, kLevel * kPi * (g.radius_px * g.radius_px - inner * inner), 1e-4);
  EXPECT_GT(annulus, 0);
}

TEST(Renderer, RimCostsNothingWhenAbsentAndTouchesOnlyItsImages) {
  const Scene plain = RimScene(0, 0);
  Scene other = RimScene(3.0, 0.7);
  other.effects[0].images = {ImageKind::kUv};
  const RenderedScene a = RenderScene(plain), b = RenderScene(other);
  // Images without a rim are bit-identical, with the same stress evaluations.
  EXPECT_EQ(cv::norm(a.white, b.white, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a.polarized, b.polarized, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a.uv, b.uv, cv::NORM_INF), 0.1);
  EXPECT_EQ(a.stats.stress_evaluations, b.stats.stress_evaluations);
  // At 8 and 16 bits too (the direct path that skips the float image).
  Scene a16 = plain, b16 = other;
  a16.white->bit_depth = b16.white->bit_depth = 8;
  a16.polarized->bit_depth = b16.polarized->bit_depth = 16;
  const RenderedScene c = RenderScene(a16), d = RenderScene(b16);
  EXPECT_EQ(cv::norm(c.white, d.white, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(c.polarized, d.polarized, cv::NORM_INF), 0.0);
}

TEST(Renderer, RimIsDrawnBeforeEveryPostProcessWhateverItsPlace) {
  Scene scene = RimScene(2.0, 0.3);
  Effect blur;
  blur.type = EffectType::kBlur;
  blur.sigma_px = 1.5;
  const Effect rim = scene.effects[0];
  scene.effects = {blur, rim};
  const RenderedScene listed_after = RenderScene(scene);
  scene.effects = {rim, blur};
  const RenderedScene listed_before = RenderScene(scene);
  // The exact image with its rim, then the blur by hand.
  RenderOptions exact;
  exact.apply_effects = false;
  cv::Mat by_hand = RenderScene(scene, exact).polarized.clone();
  ApplyEffect(blur, ImageKind::kPolarized, &by_hand);
  EXPECT_EQ(cv::norm(listed_after.polarized, listed_before.polarized, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(listed_before.polarized, by_hand, cv::NORM_INF), 0.0);
  scene.effects = {blur};
  EXPECT_GT(cv::norm(RenderScene(scene).polarized, by_hand, cv::NORM_INF), 0.05);
}

// A dark-field frame with no white and no UV image: only the polarized image is made.
TEST(Renderer, PolarizedOnlySceneRendersOnlyThePolarizedImage) {
  Scene scene = RimScene(2.0, 0.15);
  scene.white.reset();
  scene.uv.reset();
  const Scene parsed = SceneFromJson(SceneToJson(scene), "polarized_only");
  EXPECT_FALSE(parsed.white || parsed.uv);
  const RenderedScene r = RenderScene(parsed);
  EXPECT_TRUE(r.white.empty());
  EXPECT_TRUE(r.uv.empty());
  ASSERT_FALSE(r.polarized.empty());
  EXPECT_EQ(r.polarized.size(), cv::Size(160, 160));
  const nlohmann::json truth = MakeTruth(parsed, r, {{"polarized", "polarized.tiff"}});
  EXPECT_EQ(truth["images"].size(), 1u);
  EXPECT_EQ(truth["images"]["polarized"]["file"], "polarized.tiff");
  EXPECT_EQ(truth["images"]["polarized"]["effects"][0]["type"], "rim");
  EXPECT_TRUE(truth["grains"][0].contains("center_fringe_order"));
}

}  // namespace
}  // namespace fringe
