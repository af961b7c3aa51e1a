// Global avalanches (docs/physics.md, "Avalanches"): from the stored energy E(γ) of the whole
// packing, the power P = −dE/dγ (positive part); every excursion of P above a threshold P_th is an
// avalanche.
//
// Sampling: P_i = max(0, −(E_i − E_{i−1}) / (γ_i − γ_{i−1})) is the release during step i, placed
// at γ_i; P_0 = 0 (nothing is released before the first record). P is piecewise linear between
// samples: crossings of P_th are interpolated linearly and the size is the trapezoid-rule area
// of P − P_th (or of P) between the two crossings, which is exact for that piecewise-linear P.
// A sample equal to P_th is not above it, so a plateau exactly at P_th is no avalanche.
#ifndef FRINGE_AVALANCHE_GLOBAL_AVALANCHE_H_
#define FRINGE_AVALANCHE_GLOBAL_AVALANCHE_H_

#include <string>
#include <vector>

namespace fringe {

enum class SizeMeasure {
  kAboveThreshold,  // area of P − P_th between the crossings (the paper's)
  kAboveZero,       // area of P between the crossings
};
std::string ToString(SizeMeasure measure);
SizeMeasure SizeMeasureFromString(const std::string& name);

struct GlobalAvalancheOptions {
  double threshold = 0.0;            // P_th, energy per unit strain, >= 0 (unless quantile set)
  double threshold_quantile = -1.0;  // in [0, 1): P_th = this quantile of the P samples > 0
                                     // (linear interpolation); < 0: use `threshold`
  SizeMeasure size_measure = SizeMeasure::kAboveThreshold;
  int reversal_exclusion_steps = 1;  // k >= 0: drop avalanches with a sample within k steps of
                                     // a reversal step (k = 0: containing it)

  void Check() const;  // throws std::invalid_argument naming the field, value and bound
};

// One sample per step. strain must increase strictly (P divides by Δγ).
struct GlobalSignal {
  std::vector<double> strain;     // the monotone strain coordinate (e.g. strain_accumulated)
  std::vector<double> energy;     // stored energy E, finite
  std::vector<int> reversal;      // empty, or per step: 1 on a step whose direction changed
  std::vector<double> z;          // empty, or per step: mean coordination Z (NaN = unknown)
  std::string source = "signal";  // names the data in error messages ("<source>: row 7: ...")
};

struct GlobalAvalanche {
  int id = 0;                     // 0, 1, ... in strain order
  double start_strain = 0.0;      // S_b, upward crossing of P_th
  double end_strain = 0.0;        // S_e, downward crossing
  double duration = 0.0;          // D = S_e − S_b
  double size = 0.0;              // area (SizeMeasure), energy units
  double peak_power = 0.0;        // max P over the avalanche
  double depinning_energy = 0.0;  // E at S_b (linear interpolation)
  double z_start = 0.0;           // Z at S_b (linear interpolation), NaN when unknown
  int first_sample = 0;           // first sample with P > P_th
  int last_sample = 0;            // last sample with P > P_th
};

struct GlobalAvalancheResult {
  std::vector<double> power;  // P per sample, >= 0
  double threshold = 0.0;     // P_th used
  std::vector<GlobalAvalanche> avalanches;
  int excluded_reversal = 0;  // excursions dropped for a nearby reversal
  int censored = 0;           // excursions still above P_th at the last sample, dropped
};

// Validates the signal (sizes, finite values, strictly increasing strain, reversal 0/1): bad
// input throws std::runtime_error naming `signal.source` and the row (1-based sample number).
GlobalAvalancheResult DetectGlobalAvalanches(const GlobalSignal& signal,
                                             const GlobalAvalancheOptions& options);

// The same detector on a given power signal P_i >= 0 (e.g. a model's velocity); energy and z
// may be empty (depinning_energy and z_start are then NaN), reversal may be empty.
GlobalAvalancheResult DetectPowerAvalanches(const std::vector<double>& strain,
                                            const std::vector<double>& power,
                                            const std::vector<double>& energy,
                                            const std::vector<double>& z,
                                            const std::vector<int>& reversal,
                                            const GlobalAvalancheOptions& options);

// P_i from E_i as above (P_0 = 0). No validation.
std::vector<double> PowerFromEnergy(const std::vector<double>& strain,
                                    const std::vector<double>& energy);

// The q-quantile (linear interpolation between order statistics, q in [0, 1]) of the values
// > 0; 0 when there are none.
double PositiveQuantile(const std::vector<double>& values, double q);

}  // namespace fringe

#endif  // FRINGE_AVALANCHE_GLOBAL_AVALANCHE_H_
