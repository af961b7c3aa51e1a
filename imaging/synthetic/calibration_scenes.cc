#include "imaging/synthetic/calibration_scenes.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "imaging/synthetic/effects.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {
constexpr double kPi = 3.14159265358979323846;
}  // namespace

Scene BrazilianDiskScene(
    double force_N, double radius_px, int size_px, double px_per_mm, double fringe_value_N_per_m) {
  Scene s;
  s.image.width = size_px;
  s.image.height = size_px;
  s.image.px_per_mm = px_per_mm;
  s.material.fringe_value_N_per_m = fringe_value_N_per_m;
  Grain g;
  g.id = 0;
  g.x_px = 0.5 * (size_px - 1);
  g.y_px = 0.5 * (size_px - 1);
  g.radius_px = radius_px;
  g.contacts.push_back({0.5 * kPi, force_N, 0.0, -1, Wall::kNone});
  g.contacts.push_back({-0.5 * kPi, force_N, 0.0, -1, Wall::kNone});
  s.grains.push_back(g);
  PolarizedImageSpec p;
  p.bit_depth = 32;
  s.polarized = p;
  return s;
}

void CalibrationOptics::Check() const {
  const char* t = "CalibrationOptics";
  if (!(px_per_mm >= 0.5 && px_per_mm <= 200.0)) {
    ThrowOptionError(t, "px_per_mm", FormatValue(px_per_mm), "in [0.5, 200]");
  }
  if (!(diameter_mm > 0.0 && std::isfinite(diameter_mm))) {
    ThrowOptionError(t, "diameter_mm", FormatValue(diameter_mm), "> 0");
  }
  if (!(fringe_value_N_per_m > 0.0 && std::isfinite(fringe_value_N_per_m))) {
    ThrowOptionError(t, "fringe_value_N_per_m", FormatValue(fringe_value_N_per_m), "> 0");
  }
  if (!(blur_sigma_px >= 0.0 && blur_sigma_px <= 50.0)) {
    ThrowOptionError(t, "blur_sigma_px", FormatValue(blur_sigma_px), "in [0, 50]");
  }
  if (!(noise_sigma >= 0.0 && noise_sigma <= 0.5)) {
    ThrowOptionError(t, "noise_sigma", FormatValue(noise_sigma), "in [0, 0.5]");
  }
  if (bit_depth != 8 && bit_depth != 16 && bit_depth != 32) {
    ThrowOptionError(t, "bit_depth", std::to_string(bit_depth), "8, 16 or 32");
  }
  if (!(light_level > 0.0 && light_level <= 1.0)) {
    ThrowOptionError(t, "light_level", FormatValue(light_level), "in (0, 1]");
  }
  if (!(force_min_N > 0.0 && std::isfinite(force_min_N))) {
    ThrowOptionError(t, "force_min_N", FormatValue(force_min_N), "> 0");
  }
  if (!(force_max_N == 0.0 || (force_max_N > force_min_N && std::isfinite(force_max_N)))) {
    ThrowOptionError(t, "force_max_N", FormatValue(force_max_N),
                     "0 (auto) or > force_min_N = " + FormatValue(force_min_N));
  }
  if (forces < 2 || forces > 10000) {
    ThrowOptionError(t, "forces", std::to_string(forces), "in [2, 10000]");
  }
  if (repeats < 1 || repeats > 1000) {
    ThrowOptionError(t, "repeats", std::to_string(repeats), "in [1, 1000]");
  }
  if (contacts < 2 || contacts > 8) {
    ThrowOptionError(t, "contacts", std::to_string(contacts), "in [2, 8]");
  }
  for (double d : diameters_mm) {
    if (!(d > 0.0 && std::isfinite(d))) {
      ThrowOptionError(t, "diameters_mm", FormatValue(d), "> 0 (every entry)");
    }
  }
  if (max_supersampling < 1 || max_supersampling > 64) {
    ThrowOptionError(t, "max_supersampling", std::to_string(max_supersampling), "in [1, 64]");
  }
  if (RadiusPx() < 3.0 || ImageSizePx() > 8192) {
    ThrowOptionError(t, "diameter_mm", FormatValue(diameter_mm),
                     "such that the disk is 3 to 4000 px in radius (it is " +
                         FormatValue(RadiusPx()) + " px at px_per_mm = " + FormatValue(px_per_mm) +
                         ")");
  }
  if (MaxForceN() <= force_min_N) {
    ThrowOptionError(t, "force_min_N", FormatValue(force_min_N),
                     "< the automatic force_max_N = " + FormatValue(MaxForceN()));
  }
}

int CalibrationOptics::ImageSizePx() const {
  return static_cast<int>(std::ceil(2.0 * RadiusPx() + 2.0 * (4.0 * blur_sigma_px + 6.0)));
}

double CalibrationOptics::MaxForceN() const {
  if (force_max_N > 0.0) return force_max_N;
  // Centre fringe order of the Brazilian disk: N0 = 8 F / (pi D f_sigma).
  const double n0 = 0.5 * RadiusPx();
  return n0 * kPi * diameter_mm * 1e-3 * fringe_value_N_per_m / 8.0;
}

std::vector<double> CalibrationOptics::Forces() const {
  std::vector<double> f(forces);
  const double lo = force_min_N, hi = MaxForceN();
  for (int i = 0; i < forces; ++i)
    f[i] = lo * std::pow(hi / lo, static_cast<double>(i) / (forces - 1));
  f.back() = hi;
  return f;
}

nlohmann::json CalibrationOpticsToJson(const CalibrationOptics& o) {
  return {{"px_per_mm", o.px_per_mm},
          {"diameter_mm", o.diameter_mm},
          {"fringe_value_N_per_m", o.fringe_value_N_per_m},
          {"blur_sigma_px", o.blur_sigma_px},
          {"noise_sigma", o.noise_sigma},
          {"bit_depth", o.bit_depth},
          {"light_level", o.light_level},
          {"force_min_N", o.force_min_N},
          {"force_max_N", o.force_max_N},
          {"forces", o.forces},
          {"repeats", o.repeats},
          {"seed", o.seed},
          {"max_supersampling", o.max_supersampling},
          {"contacts", o.contacts},
          {"diameters_mm", o.diameters_mm}};
}

CalibrationOptics CalibrationOpticsFromJson(const nlohmann::json& json, const std::string& source) {
  JsonObjectReader r(json, "", source);
  CalibrationOptics o;
  o.px_per_mm = r.Number("px_per_mm", o.px_per_mm, Bounds::Closed(0.5, 200.0));
  o.diameter_mm = r.Number("diameter_mm", o.diameter_mm, Bounds::Positive());
  o.fringe_value_N_per_m =
      r.Number("fringe_value_N_per_m", o.fringe_value_N_per_m, Bounds::Positive());
  o.blur_sigma_px = r.Number("blur_sigma_px", o.blur_sigma_px, Bounds::Closed(0.0, 50.0));
  o.noise_sigma = r.Number("noise_sigma", o.noise_sigma, Bounds::Closed(0.0, 0.5));
  o.bit_depth = r.Integer("bit_depth", o.bit_depth, 8, 32);
  o.light_level = r.Number("light_level", o.light_level, Bounds::LeftOpen(0.0, 1.0));
  o.force_min_N = r.Number("force_min_N", o.force_min_N, Bounds::Positive());
  o.force_max_N = r.Number("force_max_N", o.force_max_N, Bounds::AtLeast(0.0));
  o.forces = r.Integer("forces", o.forces, 2, 10000);
  o.repeats = r.Integer("repeats", o.repeats, 1, 1000);
  o.seed = r.Unsigned("seed", o.seed);
  o.max_supersampling = r.Integer("max_supersampling", o.max_supersampling, 1, 64);
  o.contacts = r.Integer("contacts", o.contacts, 2, 8);
  if (const nlohmann::json* d = r.Get("diameters_mm")) {
    if (!d->is_array() || d->empty()) {
      r.Fail("diameters_mm", "must be a non-empty array of diameters (mm)");
    }
    for (const nlohmann::json& v : *d) {
      if (!v.is_number()) r.Fail("diameters_mm", "must hold numbers only");
      o.diameters_mm.push_back(v.get<double>());
    }
  }
  r.Finish();
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(source + ": " + e.what());
  }
  return o;
}

Scene DiametralDiskScene(const CalibrationOptics& optics, double force_N, std::uint64_t seed) {
  Scene s = BrazilianDiskScene(force_N, optics.RadiusPx(), optics.ImageSizePx(), optics.px_per_mm,
                               optics.fringe_value_N_per_m);
  s.polarized->bit_depth = optics.bit_depth;
  s.polarized->light_level = optics.light_level;
  s.polarized->max_supersampling = optics.max_supersampling;
  if (optics.blur_sigma_px > 0.0 || optics.noise_sigma > 0.0) {
    for (const Effect& e : BlurThenNoise(optics.blur_sigma_px, optics.noise_sigma, seed)) {
      if (e.type == EffectType::kBlur && optics.blur_sigma_px <= 0.0) continue;
      if (e.type == EffectType::kGaussianNoise && optics.noise_sigma <= 0.0) continue;
      s.effects.push_back(e);
    }
  }
  return s;
}

Scene CalibrationDiskScene(const CalibrationOptics& optics, double force_N, std::uint64_t seed) {
  Scene s = DiametralDiskScene(optics, force_N, seed);
  if (optics.contacts == 2) return s;
  // K normal loads at random angles, at least 25 degrees apart; K - 2 magnitudes drawn, the last
  // two solved for force balance (normal loads carry no torque) and kept if both are positive
  // and within a factor 4 of the mean drawn one.
  const int k_contacts = optics.contacts;
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + 0x5851F42D4C957F2Dull);
  std::uniform_real_distribution<double> angle(0.0, 2.0 * kPi), weight(0.5, 1.5);
  const double min_gap = 25.0 * kPi / 180.0;
  std::vector<double> a(k_contacts), f(k_contacts);
  for (int attempt = 0;; ++attempt) {
    if (attempt == 100000) {
      throw std::runtime_error("CalibrationDiskScene: no balanced configuration of " +
                               std::to_string(k_contacts) + " contacts found");
    }
    for (double& v : a) v = angle(rng);
    std::sort(a.begin(), a.end());
    bool spread = true;
    for (int i = 0; i < k_contacts; ++i) {
      const double next = i + 1 < k_contacts ? a[i + 1] : a[0] + 2.0 * kPi;
      spread = spread && next - a[i] >= min_gap;
    }
    if (!spread) continue;
    std::shuffle(a.begin(), a.end(), rng);  // which two are solved for: not always the last
    double fx = 0.0, fy = 0.0, mean = 0.0;
    for (int i = 0; i + 2 < k_contacts; ++i) {
      f[i] = weight(rng);
      fx += f[i] * std::cos(a[i]);
      fy += f[i] * std::sin(a[i]);
      mean += f[i] / (k_contacts - 2);
    }
    // f_p u_p + f_q u_q = -(fx, fy), u = (cos a, sin a).
    const int p = k_contacts - 2, q = k_contacts - 1;
    const double det = std::cos(a[p]) * std::sin(a[q]) - std::sin(a[p]) * std::cos(a[q]);
    if (std::abs(det) < 1e-3) continue;
    f[p] = (-fx * std::sin(a[q]) + fy * std::cos(a[q])) / det;
    f[q] = (-fy * std::cos(a[p]) + fx * std::sin(a[p])) / det;
    if (f[p] < 0.25 * mean || f[q] < 0.25 * mean || f[p] > 4 * mean || f[q] > 4 * mean) continue;
    break;
  }
  double total = 0.0;
  for (double v : f) total += v;
  Grain& g = s.grains[0];
  g.contacts.clear();
  for (int i = 0; i < k_contacts; ++i) {
    g.contacts.push_back({a[i], 2.0 * force_N * f[i] / total, 0.0, -1, Wall::kNone});
  }
  return s;
}

}  // namespace fringe
