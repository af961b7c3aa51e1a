// Per-grain G^2 against closed forms (ramps, pure noise), against the noiseless render of the
// same scene (noise correction), and on the hard cases: grains cut by the image edge or outside
// it, saturated and all-saturated images, 8-bit versus float input, empty inputs.
#include "imaging/grain_g2.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "imaging/gradient_squared.h"
#include "imaging/image_io.h"
#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/renderer.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

constexpr GradientOperator kOperators[] = {GradientOperator::kFourDirection,
                                           GradientOperator::kCentral, GradientOperator::kSobel,
                                           GradientOperator::kScharr};

// 80 grains at the rig's 9.4 px/mm (radii 60 and 75 px) on 1400 x 1100 px, compressed to the
// default 100 N/m: centre fringe orders ~0.5, dense fringes near the contacts, dark rattlers.
// (At 6.5 px/mm, radii 41 and 52 px, the per-grain scatter that the noise itself causes is ~3x
// larger, 1.4 % rms: single images then miss 2 % on a few grains whatever the correction.)
const Scene& Packing() {
  static const Scene scene = [] {
    PackingOptions o;
    o.grains = 80;
    o.width_px = 1400;
    o.height_px = 1100;
    o.px_per_mm = 9.4;
    o.seed = 3;
    return MakePacking(o).scene;
  }();
  return scene;
}

std::vector<GrainCircle> Circles(const Scene& scene) {
  std::vector<GrainCircle> circles;
  for (const Grain& g : scene.grains) circles.push_back({g.x_px, g.y_px, g.radius_px});
  return circles;
}

// The scene's polarized image only, with a blur of `blur_px` (if > 0) then Gaussian noise of
// `noise_sigma` (if > 0, seed `seed`), at `bit_depth`.
cv::Mat RenderPolarized(
    Scene scene, double blur_px, double noise_sigma, int bit_depth, unsigned long long seed = 11) {
  scene.polarized->bit_depth = bit_depth;
  scene.effects.clear();
  if (blur_px > 0) {
    Effect blur;
    blur.type = EffectType::kBlur;
    blur.sigma_px = blur_px;
    scene.effects.push_back(blur);
  }
  if (noise_sigma > 0) {
    Effect noise;
    noise.type = EffectType::kGaussianNoise;
    noise.sigma = noise_sigma;
    noise.seed = seed;
    scene.effects.push_back(noise);
  }
  RenderOptions options;
  options.white = false;
  options.uv = false;
  return RenderScene(scene, options).polarized;
}

G2Options NoCorrection(GradientOperator op = GradientOperator::kFourDirection) {
  G2Options o;
  o.gradient_operator = op;
  o.noise_correction = false;
  return o;
}

// A dyadic ramp: values, differences and squares are exact in float arithmetic.
cv::Mat DyadicRamp(int rows, int cols, double a, double b) {
  cv::Mat image(rows, cols, CV_32F);
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) image.at<float>(y, x) = static_cast<float>(0.25 + a * x + b * y);
  }
  return image;
}

// ---------------------------------------------------------------------------------------------
// Options

TEST(G2Options, DefaultsPassAndBadFieldsAreNamed) {
  EXPECT_NO_THROW(G2Options().Check());
  auto message = [](G2Options o) {
    try {
      o.Check();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  G2Options o;
  o.rim_pad_px = -1;
  EXPECT_EQ(message(o), "G2Options.rim_pad_px = -1: must be in [0, 1e5]");
  o = G2Options();
  o.noise_sigma = 1.5;
  EXPECT_EQ(message(o),
            "G2Options.noise_sigma = 1.5: must be < 0 (estimate from the image) or "
            "in [0, 1]");
  o = G2Options();
  o.noise_sigma = std::nan("");
  EXPECT_NE(message(o).find("G2Options.noise_sigma = nan"), std::string::npos);
  o = G2Options();
  o.saturation_level = 0;
  EXPECT_EQ(message(o), "G2Options.saturation_level = 0: must be in (0, 1]");
  o = G2Options();
  o.noise_max_samples = 10;
  EXPECT_EQ(message(o), "G2Options.noise_max_samples = 10: must be in [10000, 1000000000]");
  o = G2Options();
  o.gradient_operator = static_cast<GradientOperator>(9);
  EXPECT_NE(message(o).find("G2Options.gradient_operator = 9"), std::string::npos);
}

TEST(G2Options, JsonRoundTripAndStrictReading) {
  G2Options o;
  o.gradient_operator = GradientOperator::kScharr;
  o.rim_pad_px = 3.5;
  o.noise_correction = false;
  o.noise_sigma = 0.01;
  o.clipped_noise_model = false;
  o.saturation_level = 0.98;
  o.noise_max_samples = 50000;
  const G2Options back = G2OptionsFromJson(G2OptionsToJson(o), "g2.json");
  EXPECT_EQ(back.gradient_operator, o.gradient_operator);
  EXPECT_EQ(back.rim_pad_px, o.rim_pad_px);
  EXPECT_EQ(back.noise_correction, o.noise_correction);
  EXPECT_EQ(back.noise_sigma, o.noise_sigma);
  EXPECT_EQ(back.clipped_noise_model, o.clipped_noise_model);
  EXPECT_EQ(back.saturation_level, o.saturation_level);
  EXPECT_EQ(back.noise_max_samples, o.noise_max_samples);
  EXPECT_EQ(G2OptionsToJson(back), G2OptionsToJson(o));

  const G2Options defaults = G2OptionsFromJson(nlohmann::json::object(), "g2.json");
  EXPECT_EQ(G2OptionsToJson(defaults), G2OptionsToJson(G2Options()));
  EXPECT_THROW(G2OptionsFromJson({{"rim_pad", 2}}, "g2.json"), std::runtime_error);
  EXPECT_THROW(G2OptionsFromJson({{"rim_pad_px", "2"}}, "g2.json"), std::runtime_error);
  EXPECT_THROW(G2OptionsFromJson({{"gradient_operator", "prewitt"}}, "g2.json"),
               std::runtime_error);
  EXPECT_EQ(G2OptionsFromJson({{"gradient_operator", "sobel"}}, "g2.json").gradient_operator,
            GradientOperator::kSobel);
}

// ---------------------------------------------------------------------------------------------
// Closed forms

// On I = a x + b y every operator returns a^2 + b^2 at every pixel, so the grain mean is exactly
// that; the pixel count is the lattice-point count of the disk of radius R - pad.
TEST(MeasureG2, EveryOperatorExactOnARamp) {
  const double a = 1.0 / 256, b = -1.0 / 512;
  const cv::Mat image = DyadicRamp(120, 140, a, b);
  const std::vector<GrainCircle> grains = {{60.3, 55.7, 30.0}, {100.0, 60.0, 12.5}};
  for (GradientOperator op : kOperators) {
    const std::vector<GrainG2> g = MeasureG2(image, grains, NoCorrection(op), nullptr);
    ASSERT_EQ(g.size(), 2u);
    for (size_t i = 0; i < g.size(); ++i) {
      ASSERT_TRUE(g[i].mean.has_value());
      EXPECT_EQ(*g[i].mean, a * a + b * b) << ToString(op);
      EXPECT_EQ(*g[i].mean_raw, a * a + b * b);
      EXPECT_DOUBLE_EQ(*g[i].sum, (a * a + b * b) * g[i].pixels);
      int64_t count = 0;
      const double r = grains[i].radius_px - 2.0;
      for (int y = 0; y < image.rows; ++y) {
        for (int x = 0; x < image.cols; ++x) {
          const double dx = x - grains[i].x_px, dy = y - grains[i].y_px;
          count += dx * dx + dy * dy <= r * r;
        }
      }
      EXPECT_EQ(g[i].pixels, count);
      EXPECT_EQ(g[i].mask_pixels, count);
      EXPECT_FALSE(g[i].cut_by_edge);
      EXPECT_FALSE(g[i].saturated);
    }
  }
}

// The grain mean equals the mean of the G^2 map over the same mask (a brute-force reference),
// here on a rendered Brazilian disk, for every operator and 16-bit input.
TEST(MeasureG2, MatchesTheG2MapOverTheMask) {
  const Scene scene = testing::BrazilianDiskScene(3.0, 50.0, 121);
  Scene s16 = scene;
  s16.polarized->bit_depth = 16;
  const cv::Mat image16 = RenderScene(s16).polarized;
  const cv::Mat unit = ToUnitFloat(image16);
  const GrainCircle grain{scene.grains[0].x_px + 0.3, scene.grains[0].y_px - 0.2, 50.0};
  for (GradientOperator op : kOperators) {
    const cv::Mat map = GradientSquared(unit, op);
    const double expected = testing::MeanInDisk(map, grain.x_px, grain.y_px, 48.0);
    const GrainG2 g = MeasureG2(image16, {grain}, NoCorrection(op), nullptr)[0];
    // The same float per-pixel values summed in another order: round-off only.
    EXPECT_NEAR(*g.mean, expected, 1e-6 * expected) << ToString(op);
    EXPECT_GT(expected, 1e-4);
  }
}

// ---------------------------------------------------------------------------------------------
// Noise bias: the factor of each operator on pure white noise (no clipping: values may be
// negative in a float image).

TEST(MeasureG2, NoiseBiasFactorOfEveryOperatorOnPureNoise) {
  cv::Mat noise(600, 600, CV_32F);
  cv::RNG rng(12345);  // fixed seed
  const double sigma = 0.05;
  rng.fill(noise, cv::RNG::NORMAL, 0.5, sigma);
  const GrainCircle grain{299.5, 299.5, 290.0};  // ~2.6e5 pixels
  for (GradientOperator op : kOperators) {
    const GrainG2 g = MeasureG2(noise, {grain}, NoCorrection(op), nullptr)[0];
    // Each pixel's G^2 is a sum of a few squared Gaussians (relative std ~1), correlated over
    // the 3 x 3 stencil: the mean of 2.6e5 is good to ~0.5 %; 2 % is four sigma.
    constexpr double kFactorTol = 0.02;
    EXPECT_NEAR(*g.mean_raw / (sigma * sigma), NoiseBiasFactor(op),
                kFactorTol * NoiseBiasFactor(op))
        << ToString(op);

    // With the correction and the true sigma the mean is ~0 (the signal is flat).
    G2Options o;
    o.gradient_operator = op;
    o.noise_sigma = sigma;
    const GrainG2 c = MeasureG2(noise, {grain}, o, nullptr)[0];
    EXPECT_LT(*c.mean, kFactorTol * NoiseBiasFactor(op) * sigma * sigma);
    EXPECT_NEAR(c.noise_bias, NoiseBiasFactor(op) * sigma * sigma, 1e-12);
  }
}

// ---------------------------------------------------------------------------------------------
// Noise estimate against the known sigma on rendered packings (blur 1 px before the noise,
// 16-bit), and the correction at sigma = 0.

class NoiseEstimateOnPacking : public ::testing::TestWithParam<double> {};

TEST_P(NoiseEstimateOnPacking, RecoversSigma) {
  const double sigma = GetParam();
  const cv::Mat image = RenderPolarized(Packing(), 1.0, sigma, 16);
  const NoiseEstimate e = EstimateNoiseSigma(image, 1.0, 1000000);
  std::printf("sigma %.4f: estimate %.6f (%lld samples, %d iterations)\n", sigma, e.sigma,
              static_cast<long long>(e.samples), e.iterations);
  if (sigma == 0) {
    // 16-bit quantisation alone is 4.4e-6; the estimate stays below 2e-5 (fringe structure).
    EXPECT_LT(e.sigma, 2e-5);
  } else {
    // ~3e5 samples give the MAD to ~0.3 %; the fringe residual adds a little: 2 %.
    constexpr double kSigmaTol = 0.02;
    EXPECT_NEAR(e.sigma, sigma, kSigmaTol * sigma);
    EXPECT_GT(e.samples, 10000);
  }
}

INSTANTIATE_TEST_SUITE_P(G2, NoiseEstimateOnPacking, ::testing::Values(0.0, 0.01, 0.02, 0.05));

TEST(MeasureG2, CorrectionIsNegligibleOnANoiselessImage) {
  const Scene& scene = Packing();
  const cv::Mat image = RenderPolarized(scene, 1.0, 0.0, 16);
  G2Summary summary;
  const std::vector<GrainG2> g = MeasureG2(image, Circles(scene), G2Options(), &summary);
  EXPECT_TRUE(summary.noise_sigma_estimated);
  EXPECT_LT(summary.bias_per_pixel, 1e-9);
  for (const GrainG2& r : g) {
    ASSERT_TRUE(r.mean.has_value());
    EXPECT_LE(*r.mean_raw - *r.mean, 1e-9);
  }
}

// ---------------------------------------------------------------------------------------------
// Accuracy: blur 1 px then noise 0.02 at 16 bits, against the blur-only image.

struct Errors {
  double worst_relative = 0;  // max |G2 - truth| / truth over grains with truth > kAbsTol
  int failures = 0;           // grains outside max(kRelTol truth, kAbsTol)
};

// From the task: 2 % of G^2 or 2e-5 /px^2 absolute, whichever is larger. The absolute floor
// covers dark (unloaded or weakly loaded) grains, where the noise's own statistical scatter of
// ~1e-5 dominates.
constexpr double kRelTol = 0.02;
constexpr double kAbsTol = 2e-5;

Errors Compare(const std::vector<GrainG2>& measured,
               const std::vector<GrainG2>& truth,
               bool corrected) {
  Errors e;
  for (size_t i = 0; i < truth.size(); ++i) {
    const double t = *truth[i].mean_raw;
    const double m = corrected ? *measured[i].mean : *measured[i].mean_raw;
    if (std::abs(m - t) > std::max(kRelTol * t, kAbsTol)) ++e.failures;
    if (t > kAbsTol) e.worst_relative = std::max(e.worst_relative, std::abs(m - t) / t);
  }
  return e;
}

TEST(MeasureG2, NoiseCorrectedG2MatchesTheNoiselessImage) {
  const Scene& scene = Packing();
  const std::vector<GrainCircle> circles = Circles(scene);
  const cv::Mat clean = RenderPolarized(scene, 1.0, 0.0, 16);
  const cv::Mat noisy = RenderPolarized(scene, 1.0, 0.02, 16);
  for (GradientOperator op : kOperators) {
    const std::vector<GrainG2> truth = MeasureG2(clean, circles, NoCorrection(op), nullptr);
    G2Options options;
    options.gradient_operator = op;
    G2Summary summary;
    const std::vector<GrainG2> measured = MeasureG2(noisy, circles, options, &summary);
    ASSERT_EQ(measured.size(), truth.size());
    for (size_t i = 0; i < truth.size(); ++i) ASSERT_EQ(measured[i].pixels, truth[i].pixels);

    const Errors corrected = Compare(measured, truth, true);
    const Errors raw = Compare(measured, truth, false);
    options.clipped_noise_model = false;
    const Errors unclipped = Compare(MeasureG2(noisy, circles, options, nullptr), truth, true);
    double mean_truth = 0;
    for (const GrainG2& t : truth) mean_truth += *t.mean_raw / truth.size();
    std::printf(
        "%s: sigma %.5f, bias %.3g /px^2, mean G2 %.3g; worst relative error: corrected %.4f "
        "(%d grains outside), uncorrected %.4f (%d), constant bias %.4f (%d)\n",
        ToString(op).c_str(), summary.noise_sigma, summary.bias_per_pixel, mean_truth,
        corrected.worst_relative, corrected.failures, raw.worst_relative, raw.failures,
        unclipped.worst_relative, unclipped.failures);
    EXPECT_EQ(corrected.failures, 0) << ToString(op);
    EXPECT_GT(raw.failures, static_cast<int>(truth.size()) / 2) << ToString(op);  // bias matters
  }
}

// ---------------------------------------------------------------------------------------------
// 8-bit versus float input of the same image.

TEST(MeasureG2, EightBitInputMatchesFloatInput) {
  const Scene& scene = Packing();
  const std::vector<GrainCircle> circles = Circles(scene);
  const cv::Mat float_image = RenderPolarized(scene, 1.0, 0.02, 32);
  const cv::Mat eight_bit = QuantizeImage(float_image, 8);
  const cv::Mat eight_bit_as_float = ToUnitFloat(eight_bit);
  G2Summary s8, sf;
  const std::vector<GrainG2> g8 = MeasureG2(eight_bit, circles, G2Options(), &s8);
  const std::vector<GrainG2> gf = MeasureG2(float_image, circles, G2Options(), &sf);
  // The same 8-bit values as float input: the same raw G^2 (float round-off), and with the same
  // sigma the same corrected G^2. (Estimated from the float copy, sigma would lack the 8-bit
  // median interpolation: the grey levels look continuous.)
  G2Options same_sigma;
  same_sigma.noise_sigma = s8.noise_sigma;
  const std::vector<GrainG2> g8f = MeasureG2(eight_bit_as_float, circles, same_sigma, nullptr);
  // sigma^2 adds the quantisation variance (1/255)^2/12 to the float image's sigma^2.
  const double q2 = 1.0 / (255.0 * 255.0 * 12.0);
  std::printf("sigma: float %.5f, 8-bit %.5f (expected %.5f)\n", sf.noise_sigma, s8.noise_sigma,
              std::sqrt(sf.noise_sigma * sf.noise_sigma + q2));
  EXPECT_NEAR(s8.noise_sigma, std::sqrt(sf.noise_sigma * sf.noise_sigma + q2),
              0.01 * s8.noise_sigma);
  double worst = 0;
  for (size_t i = 0; i < circles.size(); ++i) {
    EXPECT_NEAR(*g8[i].mean_raw, *g8f[i].mean_raw, 1e-6 * *g8f[i].mean_raw);
    EXPECT_NEAR(*g8[i].mean, *g8f[i].mean, 1e-6 * *g8f[i].mean + 1e-12);
    // Quantisation (1/255, 5 levels per noise sigma) adds white noise of 1.1e-3, which the
    // estimate absorbs; what remains is its scatter: 1e-5 /px^2 or 2 %.
    EXPECT_NEAR(*g8[i].mean, *gf[i].mean, std::max(0.02 * *gf[i].mean, 1e-5)) << "grain " << i;
    if (*gf[i].mean > kAbsTol) worst = std::max(worst, std::abs(*g8[i].mean / *gf[i].mean - 1));
  }
  std::printf("8-bit vs float: worst relative difference %.4f\n", worst);
}

// ---------------------------------------------------------------------------------------------
// Hard cases

TEST(MeasureG2, GrainCutByTheImageEdgeUsesThePixelsInside) {
  const double a = 1.0 / 128, b = 1.0 / 1024;
  const cv::Mat image = DyadicRamp(100, 100, a, b);
  // Centre 10 px from the left edge, radius 30: the mask's left part is outside the image, and
  // column 0 (no left neighbour) is unusable too.
  const std::vector<GrainCircle> grains = {{10.0, 50.0, 30.0}, {-40.0, 50.0, 30.0}};
  const std::vector<GrainG2> g = MeasureG2(image, grains, NoCorrection(), nullptr);
  int64_t usable = 0, mask = 0;
  for (int y = -100; y < 200; ++y) {
    for (int x = -100; x < 200; ++x) {
      const double dx = x - 10.0, dy = y - 50.0;
      if (dx * dx + dy * dy > 28.0 * 28.0) continue;
      ++mask;
      usable += x >= 1 && x <= 98 && y >= 1 && y <= 98;
    }
  }
  EXPECT_EQ(g[0].mask_pixels, mask);
  EXPECT_EQ(g[0].pixels, usable);
  EXPECT_TRUE(g[0].cut_by_edge);
  EXPECT_EQ(*g[0].mean, a * a + b * b);
  // Entirely outside: nothing measured, the fields are absent.
  EXPECT_EQ(g[1].pixels, 0);
  EXPECT_GT(g[1].mask_pixels, 0);
  EXPECT_TRUE(g[1].cut_by_edge);
  EXPECT_FALSE(g[1].mean.has_value());
  EXPECT_FALSE(g[1].sum.has_value());
  EXPECT_FALSE(g[1].mean_raw.has_value());
}

TEST(MeasureG2, SaturatedPixelsInTheMaskAreFlagged) {
  // Hand-made 16-bit image: a ramp with a full-scale patch inside grain 0 only.
  cv::Mat image(100, 200, CV_16U);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) image.at<uint16_t>(y, x) = 20000 + 100 * x;
  }
  image(cv::Rect(45, 45, 4, 3)).setTo(65535);
  const std::vector<GrainCircle> grains = {{50, 50, 30}, {150, 50, 30}};
  G2Summary summary;
  const std::vector<GrainG2> g = MeasureG2(image, grains, NoCorrection(), &summary);
  EXPECT_TRUE(g[0].saturated);
  EXPECT_EQ(g[0].saturated_pixels, 12);
  EXPECT_FALSE(g[1].saturated);
  EXPECT_EQ(summary.grains_saturated, 1);
  // A lower saturation level (fraction of full scale) catches the bright end of the ramp.
  G2Options low = NoCorrection();
  low.saturation_level = (20000 + 100 * 170) / 65535.0;
  EXPECT_TRUE(MeasureG2(image, grains, low, nullptr)[1].saturated);
}

TEST(MeasureG2, RenderedOverexposedGrainIsFlagged) {
  // A loaded grain whose bright fringes an illumination gradient pushes past full scale, and an
  // unloaded (dark) one.
  Scene scene = testing::BrazilianDiskScene(4.0, 60.0, 300);
  scene.image.width = 300;
  scene.image.height = 150;
  scene.grains[0].x_px = 75;
  scene.grains[0].y_px = 75;
  Grain dark = scene.grains[0];
  dark.id = 1;
  dark.x_px = 225;
  dark.contacts.clear();
  scene.grains.push_back(dark);
  scene.polarized->bit_depth = 16;
  Effect gain;
  gain.type = EffectType::kIlluminationGradient;
  gain.amplitude = 0.5;
  gain.direction_rad = 3.14159265358979;  // brighter on the left, where the loaded grain is
  scene.effects = {gain};
  const cv::Mat image = RenderScene(scene).polarized;
  const std::vector<GrainG2> g = MeasureG2(image, Circles(scene), G2Options(), nullptr);
  EXPECT_TRUE(g[0].saturated);
  EXPECT_GT(g[0].saturated_pixels, 50);
  EXPECT_FALSE(g[1].saturated);
  EXPECT_EQ(g[1].black_pixels, g[1].pixels);  // dark field, unloaded: exactly 0, not saturated
  EXPECT_EQ(*g[1].mean, 0.0);
}

TEST(MeasureG2, AllSaturatedImage) {
  const cv::Mat image(200, 300, CV_16U, cv::Scalar(65535));
  G2Summary summary;
  const std::vector<GrainG2> g =
      MeasureG2(image, {{100, 100, 60}, {250, 60, 70}}, G2Options(), &summary);
  EXPECT_EQ(summary.noise_sigma, 0.0);  // no unclipped pixel to estimate from
  EXPECT_EQ(summary.noise_samples, 0);
  EXPECT_EQ(summary.grains_saturated, 2);
  for (const GrainG2& r : g) {
    EXPECT_TRUE(r.saturated);
    EXPECT_EQ(r.saturated_pixels, r.pixels);
    EXPECT_EQ(*r.mean, 0.0);
  }
}

TEST(MeasureG2, EmptyGrainListAndZeroUsableMask) {
  const cv::Mat image = DyadicRamp(50, 50, 1.0 / 64, 0);
  G2Summary summary;
  summary.grains_measured = 7;
  EXPECT_TRUE(MeasureG2(image, {}, G2Options(), &summary).empty());
  EXPECT_EQ(summary.grains_measured, 0);
  EXPECT_FALSE(summary.noise_sigma_estimated);
  // A radius below the rim pad leaves no mask.
  const GrainG2 g = MeasureG2(image, {{25, 25, 1.5}}, G2Options(), nullptr)[0];
  EXPECT_EQ(g.pixels, 0);
  EXPECT_FALSE(g.mean.has_value());
}

TEST(MeasureG2, RejectsBadImagesAndGrains) {
  const std::vector<GrainCircle> one = {{10, 10, 5}};
  EXPECT_THROW(MeasureG2(cv::Mat(), one, G2Options(), nullptr), std::invalid_argument);
  EXPECT_THROW(MeasureG2(cv::Mat(20, 20, CV_8UC3, cv::Scalar(0)), one, G2Options(), nullptr),
               std::invalid_argument);
  EXPECT_THROW(MeasureG2(cv::Mat(20, 20, CV_64F, cv::Scalar(0)), one, G2Options(), nullptr),
               std::invalid_argument);
  const cv::Mat image(20, 20, CV_8U, cv::Scalar(10));
  EXPECT_THROW(MeasureG2(image, {{10, 10, -1}}, G2Options(), nullptr), std::invalid_argument);
  EXPECT_THROW(MeasureG2(image, {{std::nan(""), 10, 5}}, G2Options(), nullptr),
               std::invalid_argument);
  G2Options bad;
  bad.rim_pad_px = -3;
  EXPECT_THROW(MeasureG2(image, one, bad, nullptr), std::invalid_argument);
  cv::Mat with_nan(20, 20, CV_32F, cv::Scalar(0.5));
  with_nan.at<float>(10, 10) = std::nanf("");
  EXPECT_THROW(MeasureG2(with_nan, one, NoCorrection(), nullptr), std::invalid_argument);
  try {
    MeasureG2(cv::Mat(20, 20, CV_8UC3, cv::Scalar(0)), one, G2Options(), nullptr);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("3 channels"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace fringe
