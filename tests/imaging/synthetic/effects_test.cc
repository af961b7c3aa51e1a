// Each effect does what its physics says, only when listed, in the listed order.
#include "imaging/synthetic/effects.h"

#include <gtest/gtest.h>

#include <cmath>

#include "imaging/synthetic/renderer.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

cv::Mat Flat(double level, int size = 200) {
  return cv::Mat(size, size, CV_32F, cv::Scalar(level));
}

Effect Make(EffectType type) {
  Effect e;
  e.type = type;
  return e;
}

TEST(Effects, GaussianNoiseHasItsSigmaAndIsSeeded) {
  Effect e = Make(EffectType::kGaussianNoise);
  e.sigma = 0.02;
  e.seed = 9;
  cv::Mat a = Flat(0.5), b = Flat(0.5), c = Flat(0.5), d = Flat(0.5);
  ApplyEffect(e, ImageKind::kPolarized, &a);
  ApplyEffect(e, ImageKind::kPolarized, &b);
  ApplyEffect(e, ImageKind::kUv, &c);
  e.seed = 10;
  ApplyEffect(e, ImageKind::kPolarized, &d);
  cv::Scalar mean, sd;
  cv::meanStdDev(a, mean, sd);
  // 40000 samples: the sample sd is within 2 % of sigma at > 5 standard errors.
  EXPECT_NEAR(sd[0], 0.02, 0.02 * 0.02);
  EXPECT_NEAR(mean[0], 0.5, 5 * 0.02 / 200);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);  // same seed, same image: same noise
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);  // another image: independent noise
  EXPECT_GT(cv::norm(a, d, cv::NORM_INF), 0.0);  // another seed
}

TEST(Effects, PoissonNoiseVarianceIsMeanOverPhotons) {
  for (double photons : {50.0, 2e4}) {  // exact Poisson and its normal approximation
    Effect e = Make(EffectType::kPoissonNoise);
    e.photons = photons;
    e.seed = 4;
    cv::Mat a = Flat(0.4);
    ApplyEffect(e, ImageKind::kWhite, &a);
    cv::Scalar mean, sd;
    cv::meanStdDev(a, mean, sd);
    const double expected_sd = std::sqrt(0.4 / photons);
    EXPECT_NEAR(sd[0], expected_sd, 0.03 * expected_sd) << photons;
    EXPECT_NEAR(mean[0], 0.4, 5 * expected_sd / 200) << photons;
  }
}

TEST(Effects, BlurKeepsTheMeanAndSmooths) {
  cv::Mat a = Flat(0.0, 101);
  a.at<float>(50, 50) = 1.0f;
  Effect e = Make(EffectType::kBlur);
  e.sigma_px = 2.0;
  ApplyEffect(e, ImageKind::kWhite, &a);
  EXPECT_NEAR(cv::sum(a)[0], 1.0, 1e-5);
  // Peak of a unit impulse blurred by a 2D Gaussian: 1 / (2 pi sigma^2), up to discretisation.
  EXPECT_NEAR(a.at<float>(50, 50), 1.0 / (2 * 3.14159265 * 4.0), 2e-3);
}

TEST(Effects, GammaVignetteAndGradient) {
  cv::Mat a = Flat(0.25);
  Effect gamma = Make(EffectType::kGamma);
  gamma.gamma = 0.5;
  ApplyEffect(gamma, ImageKind::kWhite, &a);
  EXPECT_NEAR(a.at<float>(7, 7), 0.5, 1e-6);

  cv::Mat v = Flat(0.8, 201);
  Effect vignette = Make(EffectType::kVignette);
  vignette.strength = 0.5;
  ApplyEffect(vignette, ImageKind::kWhite, &v);
  EXPECT_NEAR(v.at<float>(100, 100), 0.8, 1e-6);
  EXPECT_NEAR(v.at<float>(0, 0), 0.4, 1e-6);  // the corner: 1 - 0.5 * 1

  cv::Mat g = Flat(0.5, 201);
  Effect gradient = Make(EffectType::kIlluminationGradient);
  gradient.amplitude = 0.2;
  gradient.direction_rad = 0.0;
  ApplyEffect(gradient, ImageKind::kWhite, &g);
  EXPECT_NEAR(g.at<float>(50, 0), 0.4, 1e-6);
  EXPECT_NEAR(g.at<float>(50, 200), 0.6, 1e-6);
  EXPECT_NEAR(g.at<float>(50, 100), 0.5, 1e-6);
}

TEST(Effects, JpegRoundTripIsLossyButClose) {
  cv::Mat a(64, 64, CV_32F);
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) a.at<float>(y, x) = static_cast<float>((x ^ y) % 7 / 7.0);
  }
  const cv::Mat original = a.clone();
  Effect e = Make(EffectType::kJpeg);
  e.quality = 50;
  ApplyEffect(e, ImageKind::kWhite, &a);
  const double rms = cv::norm(a, original, cv::NORM_L2) / 64;
  EXPECT_GT(rms, 1e-3);
  EXPECT_LT(rms, 0.2);
}

TEST(Effects, ResultsStayWithinFullScale) {
  cv::Mat a = Flat(0.99);
  Effect e = Make(EffectType::kGaussianNoise);
  e.sigma = 0.5;
  ApplyEffect(e, ImageKind::kWhite, &a);
  double lo, hi;
  cv::minMaxLoc(a, &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
}

TEST(Effects, RunInTheListedOrder) {
  Scene s = testing::BrazilianDiskScene(3.0, 30, 81);
  Effect blur = Make(EffectType::kBlur), noise = Make(EffectType::kGaussianNoise);
  blur.sigma_px = 1.5;
  noise.sigma = 0.05;
  noise.seed = 1;
  s.effects = {blur, noise};
  const cv::Mat blur_then_noise = RenderScene(s).polarized;
  s.effects = {noise, blur};
  const cv::Mat noise_then_blur = RenderScene(s).polarized;
  // Noise added last keeps its full sigma; blurred noise is much weaker: the two differ.
  EXPECT_GT(cv::norm(blur_then_noise, noise_then_blur, cv::NORM_L2) / 81, 0.02);
}

TEST(Effects, OnlyListedImagesAreTouched) {
  Scene s = testing::BrazilianDiskScene(3.0, 30, 81);
  s.uv = UvImageSpec{};
  s.uv->bit_depth = 32;
  Effect noise = Make(EffectType::kGaussianNoise);
  noise.sigma = 0.1;
  noise.images = {ImageKind::kUv};
  const RenderedScene clean = RenderScene(s);
  s.effects = {noise};
  const RenderedScene noisy = RenderScene(s);
  EXPECT_EQ(cv::norm(clean.polarized, noisy.polarized, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(clean.uv, noisy.uv, cv::NORM_INF), 0.0);
}

TEST(Effects, WhiteLightWashesOutHighOrderFringes) {
  // Under a broad spectrum the phase pi N lambda0 / lambda of a high order N spreads over more
  // than a period and the fringes blur towards I0/2; low orders keep their contrast. Along the
  // loaded diameter N(u) = N0 / (1 - u^2), so |u| < 0.3 spans N0 .. 1.1 N0.
  constexpr double kPi = 3.14159265358979323846;
  const double radius = 150, diameter_m = 2 * radius / 9.4e3;
  auto contrast = [&](double n0, bool white_light, double u_max) {
    Scene s = testing::BrazilianDiskScene(n0 * kPi * diameter_m * 700 / 8, radius, 311);
    if (white_light) s.effects = {Make(EffectType::kWhiteLight)};
    const cv::Mat m = RenderScene(s).polarized;
    const Grain& g = s.grains[0];
    double lo = 1, hi = 0;
    for (int dy = -static_cast<int>(u_max * radius); dy <= u_max * radius; ++dy) {
      const double v = m.at<float>(static_cast<int>(g.y_px) + dy, static_cast<int>(g.x_px));
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    return hi - lo;
  };
  // N from 10 to 11: a full fringe in monochromatic light, nearly none in white light.
  EXPECT_GT(contrast(10.0, false, 0.3), 0.95);
  EXPECT_LT(contrast(10.0, true, 0.3), 0.2 * contrast(10.0, false, 0.3));
  // N from 0.5 to 0.78: sin^2 falls from 1 to 0.4 in both.
  EXPECT_GT(contrast(0.5, true, 0.6), 0.8 * contrast(0.5, false, 0.6));
}

TEST(Effects, QuantizeRoundsToTheBitDepth) {
  cv::Mat a = Flat(0.5, 4);
  EXPECT_EQ(QuantizeImage(a, 8).at<uint8_t>(0, 0), 128);
  EXPECT_EQ(QuantizeImage(a, 16).at<uint16_t>(0, 0), 32768);
  EXPECT_EQ(QuantizeImage(a, 32).type(), CV_32F);
  EXPECT_THROW(QuantizeImage(a, 12), std::invalid_argument);
}

}  // namespace
}  // namespace fringe
