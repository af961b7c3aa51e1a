#include "avalanche/global_avalanche.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Linear interpolation of `values` (per sample) at strain s in [strain[i], strain[i + 1]].
double InterpolateAt(const std::vector<double>& strain,
                     const std::vector<double>& values,
                     int i,
                     double s) {
  if (values.empty()) return kNaN;
  const double a = values[i];
  if (i + 1 >= static_cast<int>(values.size())) return a;
  const double b = values[i + 1];
  const double t = (s - strain[i]) / (strain[i + 1] - strain[i]);
  if (t <= 0.0) return a;
  if (t >= 1.0) return b;
  return a + t * (b - a);
}

[[noreturn]] void RowFail(const std::string& source,
                          size_t row,
                          const std::string& column,
                          const std::string& what) {
  throw std::runtime_error(source + ": row " + std::to_string(row + 1) + ", " + column + ": " +
                           what);
}

}  // namespace

std::string ToString(SizeMeasure measure) {
  return measure == SizeMeasure::kAboveZero ? "above_zero" : "above_threshold";
}

SizeMeasure SizeMeasureFromString(const std::string& name) {
  if (name == "above_threshold") return SizeMeasure::kAboveThreshold;
  if (name == "above_zero") return SizeMeasure::kAboveZero;
  throw std::invalid_argument("unknown size measure '" + name +
                              "' (known: above_threshold, above_zero)");
}

void GlobalAvalancheOptions::Check() const {
  const char* type = "GlobalAvalancheOptions";
  if (!(threshold >= 0.0) || !std::isfinite(threshold)) {
    ThrowOptionError(type, "threshold", FormatValue(threshold), "finite and >= 0");
  }
  if (!(threshold_quantile < 1.0) || std::isnan(threshold_quantile)) {
    ThrowOptionError(type, "threshold_quantile", FormatValue(threshold_quantile),
                     "in [0, 1), or < 0 for off");
  }
  if (reversal_exclusion_steps < 0 || reversal_exclusion_steps > 1000000) {
    ThrowOptionError(type, "reversal_exclusion_steps", FormatValue(reversal_exclusion_steps),
                     "in [0, 1e6]");
  }
}

std::vector<double> PowerFromEnergy(const std::vector<double>& strain,
                                    const std::vector<double>& energy) {
  std::vector<double> power(energy.size(), 0.0);
  for (size_t i = 1; i < energy.size(); ++i) {
    const double p = -(energy[i] - energy[i - 1]) / (strain[i] - strain[i - 1]);
    power[i] = p > 0.0 ? p : 0.0;
  }
  return power;
}

double PositiveQuantile(const std::vector<double>& values, double q) {
  std::vector<double> positive;
  for (double v : values) {
    if (v > 0.0) positive.push_back(v);
  }
  if (positive.empty()) return 0.0;
  std::sort(positive.begin(), positive.end());
  const double h = q * static_cast<double>(positive.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(h));
  const size_t hi = std::min(lo + 1, positive.size() - 1);
  return positive[lo] + (h - static_cast<double>(lo)) * (positive[hi] - positive[lo]);
}

GlobalAvalancheResult DetectPowerAvalanches(const std::vector<double>& strain,
                                            const std::vector<double>& power,
                                            const std::vector<double>& energy,
                                            const std::vector<double>& z,
                                            const std::vector<int>& reversal,
                                            const GlobalAvalancheOptions& options) {
  options.Check();
  const int n = static_cast<int>(power.size());
  if (strain.size() != power.size() || (!energy.empty() && energy.size() != power.size()) ||
      (!z.empty() && z.size() != power.size()) ||
      (!reversal.empty() && reversal.size() != power.size())) {
    throw std::invalid_argument("DetectPowerAvalanches: strain, power, energy, z and reversal " +
                                std::string("differ in length"));
  }
  GlobalAvalancheResult result;
  result.power = power;
  result.threshold = options.threshold_quantile >= 0.0
                         ? PositiveQuantile(power, options.threshold_quantile)
                         : options.threshold;
  const double th = result.threshold;
  const int k = options.reversal_exclusion_steps;
  // Reversal samples, ascending, for the exclusion test.
  std::vector<int> reversals;
  for (int i = 0; i < static_cast<int>(reversal.size()); ++i) {
    if (reversal[i] != 0) reversals.push_back(i);
  }
  auto near_reversal = [&](int first, int last) {
    // Any reversal r with first - k <= r <= last + k.
    auto it = std::lower_bound(reversals.begin(), reversals.end(), first - k);
    return it != reversals.end() && *it <= last + k;
  };

  int i = 0;
  while (i < n) {
    if (!(power[i] > th)) {
      ++i;
      continue;
    }
    const int first = i;
    while (i < n && power[i] > th) ++i;
    const int last = i - 1;
    if (last == n - 1) {
      ++result.censored;
      break;
    }
    if (near_reversal(first, last)) {
      ++result.excluded_reversal;
      continue;
    }
    GlobalAvalanche a;
    a.first_sample = first;
    a.last_sample = last;
    // Upward crossing between first - 1 and first (P_0 = 0 <= th guarantees first >= 1 when P
    // came from energy; a given power signal may start above: the crossing is then at strain[0]).
    double area = 0.0;
    double peak = power[first];
    if (first == 0) {
      a.start_strain = strain[0];
    } else {
      const double p0 = power[first - 1], p1 = power[first];
      const double t = (th - p0) / (p1 - p0);  // p1 > th >= p0, so p1 - p0 > 0
      const double g0 = strain[first - 1], g1 = strain[first];
      a.start_strain = g0 + t * (g1 - g0);
      area += 0.5 * (p1 - th) * (g1 - a.start_strain);
    }
    for (int j = first; j < last; ++j) {
      area += 0.5 * ((power[j] - th) + (power[j + 1] - th)) * (strain[j + 1] - strain[j]);
      peak = std::max(peak, power[j + 1]);
    }
    {
      const double p0 = power[last], p1 = power[last + 1];
      const double t = (p0 - th) / (p0 - p1);  // p0 > th >= p1
      const double g0 = strain[last], g1 = strain[last + 1];
      a.end_strain = g0 + t * (g1 - g0);
      area += 0.5 * (p0 - th) * (a.end_strain - g0);
    }
    a.duration = a.end_strain - a.start_strain;
    a.size = options.size_measure == SizeMeasure::kAboveZero ? area + th * a.duration : area;
    a.peak_power = peak;
    const int before = std::max(first - 1, 0);
    a.depinning_energy = InterpolateAt(strain, energy, before, a.start_strain);
    a.z_start = InterpolateAt(strain, z, before, a.start_strain);
    a.id = static_cast<int>(result.avalanches.size());
    result.avalanches.push_back(a);
  }
  return result;
}

GlobalAvalancheResult DetectGlobalAvalanches(const GlobalSignal& signal,
                                             const GlobalAvalancheOptions& options) {
  options.Check();
  const size_t n = signal.strain.size();
  const std::string& src = signal.source;
  if (signal.energy.size() != n) {
    throw std::runtime_error(src + ": " + std::to_string(n) + " strains but " +
                             std::to_string(signal.energy.size()) + " energies");
  }
  if (!signal.reversal.empty() && signal.reversal.size() != n) {
    throw std::runtime_error(src + ": reversal has " + std::to_string(signal.reversal.size()) +
                             " rows, strain " + std::to_string(n));
  }
  if (!signal.z.empty() && signal.z.size() != n) {
    throw std::runtime_error(src + ": z has " + std::to_string(signal.z.size()) + " rows, strain " +
                             std::to_string(n));
  }
  for (size_t r = 0; r < n; ++r) {
    if (!std::isfinite(signal.strain[r])) RowFail(src, r, "strain", "missing or not finite");
    if (!std::isfinite(signal.energy[r])) RowFail(src, r, "energy", "missing or not finite");
    if (r > 0 && !(signal.strain[r] > signal.strain[r - 1])) {
      RowFail(src, r, "strain",
              FormatValue(signal.strain[r]) + " does not exceed the previous row's " +
                  FormatValue(signal.strain[r - 1]) +
                  ": the strain coordinate must increase (use the accumulated strain)");
    }
    if (!signal.reversal.empty() && signal.reversal[r] != 0 && signal.reversal[r] != 1) {
      RowFail(src, r, "reversal", std::to_string(signal.reversal[r]) + ": must be 0 or 1");
    }
    if (!signal.z.empty() && std::isinf(signal.z[r])) RowFail(src, r, "z", "not finite");
  }
  const std::vector<double> power = PowerFromEnergy(signal.strain, signal.energy);
  return DetectPowerAvalanches(signal.strain, power, signal.energy, signal.z, signal.reversal,
                               options);
}

}  // namespace fringe
