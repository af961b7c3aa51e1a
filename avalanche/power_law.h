// Power-law statistics that survive review (Clauset, Shalizi & Newman, SIAM Rev. 51, 661 (2009);
// docs/physics.md ("Statistics")): maximum-likelihood exponents above x_min, continuous or discrete
// (Hurwitz zeta), x_min by the smallest Kolmogorov–Smirnov distance, the standard error, a seeded
// bootstrap interval, the semi-parametric goodness-of-fit p-value, and likelihood-ratio tests
// against an exponential, a lognormal and a power law with exponential cut-off (truncated power
// law), each fitted by maximum likelihood on the same tail. No least-squares fit to a log-log
// histogram anywhere; log-binned PDFs are for plots only.
//
// What cannot be estimated is said, never computed: a fit returns ok = false and a flag —
// "no_data", "all_equal", "too_few_points" (fewer than min_tail values), "xmin_at_max" (no x_min
// below the largest value leaves min_tail points that are not all equal), "too_few_tail_points"
// (fixed x_min) — and its numbers are NaN.
#ifndef FRINGE_AVALANCHE_POWER_LAW_H_
#define FRINGE_AVALANCHE_POWER_LAW_H_

#include <cstdint>
#include <string>
#include <vector>

namespace fringe {

struct PowerLawOptions {
  int min_tail = 50;           // fewest values at or above x_min for a fit, in [2, 1e9]
  int xmin_candidates = 30;    // x_min values the KS search tries (log-spaced over the admissible
                               // distinct values); 0: every distinct value
  double fixed_xmin = 0.0;     // > 0: use this x_min, no search; 0: search
  int bootstrap = 1000;        // nonparametric resamples for exponent_ci95, >= 0 (0: none)
  bool bootstrap_xmin = true;  // re-search x_min in each resample (false: keep the fitted x_min)
  int gof_resamples = 1000;    // synthetic data sets for the gof p-value, >= 0 (0: none)
  uint64_t seed = 1;           // seeds the bootstrap and the gof data sets
  bool compare = true;         // the likelihood-ratio tests
  int threads = 0;             // threads for the resampling loops; 0: all cores. Results do not
                               // depend on it (each resample has its own seeded generator)

  void Check() const;  // throws std::invalid_argument naming the field, value and bound
};

// A likelihood-ratio test of the power law against an alternative on the same tail.
struct PowerLawComparison {
  std::string alternative;  // "exponential", "lognormal", "truncated_power_law"
  bool ok = false;
  double log_likelihood_ratio = 0.0;  // R = Σ ln p_pl − Σ ln p_alt; > 0 favours the power law
  double normalized_ratio = 0.0;      // Vuong's R / (σ √n)
  double p = 0.0;                     // two-sided Vuong p-value (is the sign of R significant?)
  bool nested = false;                // the truncated power law contains the power law
  double p_nested = 0.0;              // nested: χ²(1) p-value of 2|R|, erfc(√|R|)
  std::vector<std::string> parameter_names;  // e.g. {"lambda"}, {"mu", "sigma"}
  std::vector<double> parameters;
  std::vector<std::string> flags;  // e.g. "zero_variance"
};

struct PowerLawFit {
  bool discrete = false;
  bool ok = false;
  size_t n = 0;          // values used (finite and > 0)
  size_t n_dropped = 0;  // values left out: <= 0 or not finite
  size_t n_tail = 0;     // values >= xmin
  double xmin = 0.0;
  double exponent = 0.0;  // α of p(x) ∝ x^−α
  double exponent_se = 0.0;  // continuous (α − 1)/√n_tail; discrete 1/√(n_tail · d²ln ζ/dα²)
  double ci95_lo = 0.0, ci95_hi = 0.0;  // bootstrap percentiles 2.5 % and 97.5 %
  double ks_distance = 0.0;
  double gof_p = 0.0;      // fraction of synthetic sets fitting worse (larger KS) than the data
  int bootstrap_used = 0;  // resamples that gave a fit
  int gof_used = 0;        // synthetic sets that gave a fit
  std::vector<PowerLawComparison> comparisons;
  std::vector<std::string> flags;
};

// Fits values (discrete: integers >= 1). NaN fields where ok is false or a step was not done.
PowerLawFit FitPowerLaw(const std::vector<double>& values,
                        bool discrete,
                        const PowerLawOptions& options);

// E0 = ⟨E²⟩ / (2⟨E⟩) over all values; ok = false with a flag ("no_data", "nonpositive_mean")
// when it is undefined.
struct Cutoff {
  bool ok = false;
  double e0 = 0.0;
  std::string flag;
};
Cutoff CutoffE0(const std::vector<double>& values);

// Hurwitz zeta ζ(s, q) = Σ_{k>=0} (q + k)^−s for s > 1, q > 0 (Euler–Maclaurin), with its first
// two derivatives in s.
double HurwitzZeta(double s, double q);
void HurwitzZetaDerivatives(double s, double q, double* zeta, double* d1, double* d2);

// Discrete MLE at a given x_min: the α solving d/dα [−n ln ζ(α, x_min) − α Σ ln x] = 0 for the
// values >= x_min. NaN when undefined (fewer than 2 values or all equal to x_min).
double DiscreteExponent(const std::vector<double>& values, double xmin);
// Continuous MLE at a given x_min: 1 + n / Σ ln(x / x_min).
double ContinuousExponent(const std::vector<double>& values, double xmin);

// The fitted density, normalised over all n values: (n_tail / n) p(x) for x >= xmin, else NaN.
double PowerLawDensity(const PowerLawFit& fit, double x);

// A log-binned PDF for plots: bins of equal width in log10 x (discrete: edges on integers, each
// bin's width its count of integers), density = count / (n · width). Empty bins are left out.
struct BinnedPdf {
  std::vector<double> x;        // bin centre (geometric mean of its edges)
  std::vector<double> density;  // per unit x
  std::vector<double> error;    // Poisson: density / √count
};
BinnedPdf LogBinnedPdf(const std::vector<double>& values, bool discrete, int bins_per_decade);

}  // namespace fringe

#endif  // FRINGE_AVALANCHE_POWER_LAW_H_
