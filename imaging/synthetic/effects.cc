#include "imaging/synthetic/effects.h"

#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>

#include "imaging/image_buffer.h"

namespace fringe {
namespace {

unsigned long long MixSeed(unsigned long long seed, ImageKind kind) {
  // splitmix64 of seed and image kind: independent, reproducible streams per image.
  unsigned long long z = seed + 0x9E3779B97F4A7C15ull * (static_cast<unsigned long long>(kind) + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

void Clamp01(cv::Mat* image) {
  cv::max(*image, 0.0, *image);
  cv::min(*image, 1.0, *image);
}

void PoissonNoise(double photons, unsigned long long seed, cv::Mat* image) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  float* p = image->ptr<float>();
  const size_t n = image->total() * image->channels();
  for (size_t i = 0; i < n; ++i) {
    const double mean = std::max(0.0, static_cast<double>(p[i])) * photons;
    double count;
    if (mean < 1000.0) {
      count = static_cast<double>(std::poisson_distribution<long long>(mean)(rng));
    } else {
      // Normal approximation: its error in the pmf is below 1/sqrt(mean) ~ 3 % of one count's
      // probability, invisible at these levels and ~20x faster.
      count = std::round(mean + std::sqrt(mean) * normal(rng));
    }
    p[i] = static_cast<float>(count / photons);
  }
}

void Illumination(const Effect& e, cv::Mat* image) {
  const int w = image->cols, h = image->rows, ch = image->channels();
  const double ux = std::cos(e.direction_rad), uy = std::sin(e.direction_rad);
  const double cx = 0.5 * (w - 1), cy = 0.5 * (h - 1);
  // u spans [-1, 1] between the image corners that are extreme along the direction.
  const double half_extent = std::abs(ux) * cx + std::abs(uy) * cy;
  const double corner2 = cx * cx + cy * cy;
  for (int y = 0; y < h; ++y) {
    float* row = image->ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      double gain;
      if (e.type == EffectType::kIlluminationGradient) {
        const double u = half_extent > 0 ? ((x - cx) * ux + (y - cy) * uy) / half_extent : 0.0;
        gain = 1.0 + e.amplitude * u;
      } else {
        const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / std::max(corner2, 1.0);
        gain = 1.0 - e.strength * r2;
      }
      for (int c = 0; c < ch; ++c) row[x * ch + c] = static_cast<float>(row[x * ch + c] * gain);
    }
  }
}

void JpegRoundTrip(int quality, cv::Mat* image) {
  cv::Mat bytes8;
  image->convertTo(bytes8, CV_8U, 255.0);
  std::vector<unsigned char> buffer;
  if (!cv::imencode(".jpg", bytes8, buffer, {cv::IMWRITE_JPEG_QUALITY, quality})) {
    throw std::runtime_error("JPEG encoding failed");
  }
  cv::Mat decoded =
      cv::imdecode(buffer, image->channels() == 1 ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR);
  decoded.convertTo(*image, image->type(), 1.0 / 255.0);
}

}  // namespace

void ApplyEffect(const Effect& effect, ImageKind kind, cv::Mat* image) {
  CV_Assert(image->depth() == CV_32F);
  switch (effect.type) {
    case EffectType::kBlur:
      if (effect.sigma_px > 0) {
        cv::GaussianBlur(*image, *image, cv::Size(0, 0), effect.sigma_px, effect.sigma_px,
                         cv::BORDER_REFLECT);
      }
      break;
    case EffectType::kGaussianNoise: {
      cv::Mat noise(image->size(), image->type());
      cv::RNG rng(MixSeed(effect.seed, kind));
      rng.fill(noise, cv::RNG::NORMAL, 0.0, effect.sigma);
      *image += noise;
      break;
    }
    case EffectType::kPoissonNoise:
      PoissonNoise(effect.photons, MixSeed(effect.seed, kind), image);
      break;
    case EffectType::kIlluminationGradient:
    case EffectType::kVignette:
      Illumination(effect, image);
      break;
    case EffectType::kGamma:
      Clamp01(image);
      cv::pow(*image, effect.gamma, *image);
      break;
    case EffectType::kJpeg:
      Clamp01(image);
      JpegRoundTrip(effect.quality, image);
      break;
    case EffectType::kWhiteLight:
    case EffectType::kRim:
      break;
  }
  Clamp01(image);
}

Spectrum WhiteLightSpectrum(const Effect& effect, double reference_wavelength_nm) {
  Spectrum s;
  if (!effect.wavelengths_nm.empty()) {
    s.wavelengths_nm = effect.wavelengths_nm;
    s.weights = effect.weights;
  } else {
    constexpr int kSamples = 21;
    constexpr double kSigmaNm = 50.0;
    for (int i = 0; i < kSamples; ++i) {
      const double lambda = 420.0 + 260.0 * i / (kSamples - 1);
      const double u = (lambda - reference_wavelength_nm) / kSigmaNm;
      s.wavelengths_nm.push_back(lambda);
      s.weights.push_back(std::exp(-0.5 * u * u));
    }
  }
  double total = 0.0;
  for (double w : s.weights) total += w;
  for (double& w : s.weights) w /= total;
  return s;
}

std::vector<Effect> BlurThenNoise(double blur_sigma_px,
                                  double noise_sigma,
                                  unsigned long long seed) {
  Effect blur, noise;
  blur.type = EffectType::kBlur;
  blur.sigma_px = blur_sigma_px;
  noise.type = EffectType::kGaussianNoise;
  noise.sigma = noise_sigma;
  noise.seed = seed;
  return {blur, noise};
}

cv::Mat QuantizeImage(const cv::Mat& unit_float, int bit_depth) {
  cv::Mat out;
  out.allocator = LargeImageAllocator();
  switch (bit_depth) {
    case 8:
      unit_float.convertTo(out, CV_8U, 255.0);
      break;  // saturate_cast rounds
    case 16:
      unit_float.convertTo(out, CV_16U, 65535.0);
      break;
    case 32:
      unit_float.copyTo(out);
      cv::max(out, 0.0, out);
      cv::min(out, 1.0, out);
      break;
    default:
      throw std::invalid_argument("bit depth " + std::to_string(bit_depth) +
                                  ": must be 8, 16 or 32");
  }
  return out;
}

}  // namespace fringe
