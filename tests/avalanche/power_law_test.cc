// Power-law statistics against exact answers: Hurwitz zeta identities, Borel(μ = 1) sizes
// (τ = 3/2), the Borel(0.9) cut-off ⟨S²⟩/(2⟨S⟩) = 50, ABBM avalanches (τ = 3/2 − c/2), Pareto
// samples, the likelihood-ratio tests on data of known family, and the flags of degenerate data.
#include "avalanche/power_law.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "avalanche/global_avalanche.h"
#include "avalanche/models.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

PowerLawOptions Quick(int bootstrap, int gof) {
  PowerLawOptions o;
  o.bootstrap = bootstrap;
  o.gof_resamples = gof;
  o.compare = false;
  o.seed = 11;
  return o;
}

std::vector<double> Pareto(double alpha, double xmin, int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> v(n);
  for (double& x : v) x = xmin * std::pow(1.0 - u(rng), -1.0 / (alpha - 1.0));
  return v;
}

const PowerLawComparison& Find(const PowerLawFit& fit, const std::string& name) {
  for (const auto& c : fit.comparisons) {
    if (c.alternative == name) return c;
  }
  throw std::runtime_error("no comparison " + name);
}

TEST(HurwitzZeta, ClosedFormsAndRecurrence) {
  EXPECT_NEAR(HurwitzZeta(2.0, 1.0), kPi * kPi / 6, 1e-14);
  EXPECT_NEAR(HurwitzZeta(4.0, 1.0), std::pow(kPi, 4) / 90, 1e-14);
  EXPECT_NEAR(HurwitzZeta(2.0, 0.5), kPi * kPi / 2, 1e-13);  // (2^s − 1) ζ(s)
  EXPECT_NEAR(HurwitzZeta(1.5, 1.0), 2.612375348685488, 1e-13);
  for (double s : {1.01, 1.5, 2.5, 7.0}) {
    for (double q : {1.0, 3.0, 17.0, 1e6}) {
      const double z0 = HurwitzZeta(s, q);
      const double diff = z0 - HurwitzZeta(s, q + 1);
      // The difference cancels: its rounding is ~eps · ζ(s, q), relative to q^−s.
      EXPECT_NEAR(diff / std::pow(q, -s), 1.0, 1e-12 + 1e-14 * z0 / std::pow(q, -s))
          << s << " " << q;
      double z, d1, d2;
      HurwitzZetaDerivatives(s, q, &z, &d1, &d2);
      EXPECT_EQ(z, z0);
      // Central differences, steps scaled to the distance from the pole at s = 1 and to the
      // ln q by which each derivative multiplies.
      const double scale = (s - 1) / std::max(1.0, std::log(q));
      const double h1 = 1e-4 * scale, h2 = 1e-3 * scale;
      EXPECT_NEAR(d1, (HurwitzZeta(s + h1, q) - HurwitzZeta(s - h1, q)) / (2 * h1),
                  1e-6 * std::fabs(d1))
          << s << " " << q;
      EXPECT_NEAR(d2, (HurwitzZeta(s + h2, q) - 2 * z + HurwitzZeta(s - h2, q)) / (h2 * h2),
                  1e-4 * std::fabs(d2))
          << s << " " << q;
    }
  }
}

TEST(PowerLaw, ContinuousParetoRecovered) {
  // Seed 3: 5000 Pareto(α = 2.5, x_min = 1) values; standard error (α − 1)/√n = 0.021.
  const std::vector<double> v = Pareto(2.5, 1.0, 5000, 3);
  EXPECT_NEAR(ContinuousExponent(v, 1.0), 2.5, 3 * 0.021);
  const PowerLawFit fit = FitPowerLaw(v, false, Quick(100, 100));
  ASSERT_TRUE(fit.ok) << ::testing::PrintToString(fit.flags);
  EXPECT_NEAR(fit.exponent, 2.5, 0.08);
  EXPECT_GT(fit.n_tail, 1000u);
  EXPECT_NEAR(fit.exponent_se, (fit.exponent - 1) / std::sqrt(fit.n_tail), 1e-12);
  EXPECT_LT(fit.ci95_lo, fit.exponent);
  EXPECT_GT(fit.ci95_hi, fit.exponent);
  EXPECT_EQ(fit.bootstrap_used, 100);
  EXPECT_GT(fit.gof_p, 0.05);  // the data are a power law: not rejected
}

TEST(PowerLaw, BorelAtCriticalityGivesThreeHalves) {
  // Seed 1: 10^5 Borel(μ = 1) sizes (Galton–Watson, Poisson offspring); P(S = n) ~ n^−3/2.
  // The bootstrap keeps the fitted x_min here (200 resamples; re-searching it in each one is
  // the default and is exercised by the Pareto test, at 40× the cost on 10^5 discrete values).
  const std::vector<double> sizes = BorelSizes(1.0, 100000, 1);
  PowerLawOptions o = Quick(200, 0);
  o.bootstrap_xmin = false;
  const PowerLawFit fit = FitPowerLaw(sizes, true, o);
  ASSERT_TRUE(fit.ok) << ::testing::PrintToString(fit.flags);
  EXPECT_NEAR(fit.exponent, 1.5, 0.02);
  EXPECT_LE(fit.ci95_lo, 1.5);
  EXPECT_GE(fit.ci95_hi, 1.5);
  EXPECT_GT(fit.n_tail, 1000u);
  // The same x_min, by the direct discrete estimator.
  EXPECT_NEAR(DiscreteExponent(sizes, fit.xmin), fit.exponent, 1e-9);
}

TEST(PowerLaw, BorelSubcriticalCutoff) {
  // Seed 2: 10^6 Borel(0.9) sizes: ⟨S²⟩/(2⟨S⟩) = 1/(2(1 − μ)²) = 50. The estimator's relative
  // standard deviation at this n is about 1 % (⟨S⁴⟩ ≈ 1.2·10^8), so 3 % is a 3σ bound.
  const Cutoff c = CutoffE0(BorelSizes(0.9, 1000000, 2));
  ASSERT_TRUE(c.ok);
  EXPECT_NEAR(c.e0, 50.0, 0.03 * 50.0);
}

TEST(PowerLaw, AbbmSizeExponent) {
  // ABBM at c = 0.5 (seed 5): τ = 3/2 − c/2 = 1.25, duration exponent 2 − c = 1.5. Velocity
  // sampled every dt = 10^-3 by the exact transition, 4·10^6 steps; avalanches are excursions
  // above v_th = 10^-2 through the global detector, sized by the area above v_th. ABBM's sizes
  // carry an exponential cut-off (here at S ≈ 10); with τ this close to 1 a tenth of the tail
  // lies near it, which pulls the pure power law's MLE up (to 1.31). The likelihood-ratio test
  // says so, and the power law with cut-off, fitted by maximum likelihood on the same tail,
  // recovers τ.
  const double dt = 1e-3;
  const std::vector<double> v = AbbmVelocity(0.5, dt, 4000000, 0.0, 5);
  std::vector<double> t(v.size());
  for (size_t i = 0; i < t.size(); ++i) t[i] = dt * static_cast<double>(i);
  GlobalAvalancheOptions g;
  g.threshold = 1e-2;
  const GlobalAvalancheResult r = DetectPowerAvalanches(t, v, {}, {}, {}, g);
  std::vector<double> sizes, durations;
  for (const auto& a : r.avalanches) {
    sizes.push_back(a.size);
    durations.push_back(a.duration);
  }
  ASSERT_GT(sizes.size(), 30000u);
  PowerLawOptions o = Quick(0, 0);
  o.compare = true;
  const PowerLawFit fit = FitPowerLaw(sizes, false, o);
  ASSERT_TRUE(fit.ok);
  EXPECT_GT(fit.exponent, 1.25);  // biased by the cut-off, as said
  const PowerLawComparison& tpl = Find(fit, "truncated_power_law");
  EXPECT_LT(tpl.log_likelihood_ratio, 0);  // the cut-off is real...
  EXPECT_LT(tpl.p_nested, 1e-6);           // ...and significant
  EXPECT_NEAR(tpl.parameters[0], 1.25, 0.05) << "xmin " << fit.xmin << " n_tail " << fit.n_tail;
  const PowerLawFit duration = FitPowerLaw(durations, false, Quick(0, 0));
  ASSERT_TRUE(duration.ok);
  EXPECT_NEAR(duration.exponent, 1.5, 0.05);
}

TEST(PowerLaw, LikelihoodRatiosPickTheTrueFamily) {
  PowerLawOptions o = Quick(0, 0);
  o.compare = true;
  o.fixed_xmin = 1.0;
  // Power law: favoured over the exponential, significantly (R > 0, p small).
  PowerLawFit fit = FitPowerLaw(Pareto(2.2, 1.0, 4000, 7), false, o);
  ASSERT_EQ(fit.comparisons.size(), 3u);
  EXPECT_GT(Find(fit, "exponential").log_likelihood_ratio, 0);
  EXPECT_LT(Find(fit, "exponential").p, 1e-3);
  // The nested truncated power law cannot do much better than its pure limit.
  const auto& tpl = Find(fit, "truncated_power_law");
  EXPECT_LE(tpl.log_likelihood_ratio, 1e-6);
  EXPECT_GT(tpl.p_nested, 0.01);
  // Exponential data (x − 1 ~ Exp(1)): the exponential wins.
  std::mt19937_64 rng(8);
  std::exponential_distribution<double> ex(1.0);
  std::vector<double> e(4000);
  for (double& x : e) x = 1.0 + ex(rng);
  fit = FitPowerLaw(e, false, o);
  EXPECT_LT(Find(fit, "exponential").log_likelihood_ratio, 0);
  EXPECT_LT(Find(fit, "exponential").p, 1e-3);
  EXPECT_NEAR(Find(fit, "exponential").parameters[0], 1.0, 0.05);
  // Lognormal data above 1: the lognormal wins, its parameters recovered.
  std::lognormal_distribution<double> ln(1.0, 0.5);
  std::vector<double> l;
  while (l.size() < 4000) {
    const double x = ln(rng);
    if (x >= 1.0) l.push_back(x);
  }
  fit = FitPowerLaw(l, false, o);
  const auto& lc = Find(fit, "lognormal");
  EXPECT_LT(lc.log_likelihood_ratio, 0);
  EXPECT_LT(lc.p, 1e-3);
  EXPECT_NEAR(lc.parameters[0], 1.0, 0.1);
  EXPECT_NEAR(lc.parameters[1], 0.5, 0.05);
  // Discrete data: the comparisons run and a discrete power law beats the exponential.
  o.fixed_xmin = 2;
  fit = FitPowerLaw(BorelSizes(1.0, 5000, 9), true, o);
  EXPECT_GT(Find(fit, "exponential").log_likelihood_ratio, 0);
  for (const auto& c : fit.comparisons) EXPECT_TRUE(std::isfinite(c.log_likelihood_ratio));
}

TEST(PowerLaw, DegenerateInputsAreFlaggedNotComputed) {
  const PowerLawOptions o = Quick(10, 10);
  auto flags_of = [&](const std::vector<double>& v, bool discrete, const PowerLawOptions& opt) {
    const PowerLawFit f = FitPowerLaw(v, discrete, opt);
    EXPECT_FALSE(f.ok);
    EXPECT_TRUE(std::isnan(f.exponent));
    EXPECT_TRUE(std::isnan(f.gof_p));
    return f.flags;
  };
  EXPECT_EQ(flags_of({}, false, o), std::vector<std::string>{"no_data"});
  EXPECT_EQ(flags_of({0.0, -1.0}, false, o), std::vector<std::string>{"no_data"});
  EXPECT_EQ(flags_of(std::vector<double>(500, 3.0), false, o),
            std::vector<std::string>{"all_equal"});
  EXPECT_EQ(flags_of(std::vector<double>(500, 3.0), true, o),
            std::vector<std::string>{"all_equal"});
  EXPECT_EQ(flags_of(Pareto(2, 1, 49, 1), false, o), std::vector<std::string>{"too_few_points"});
  // x_min at the maximum: a fixed x_min whose tail is all one value.
  std::vector<double> v = Pareto(2, 1, 200, 1);
  for (int i = 0; i < 100; ++i) v.push_back(1000.0);
  PowerLawOptions at_max = o;
  at_max.fixed_xmin = 1000.0;
  EXPECT_EQ(flags_of(v, false, at_max), std::vector<std::string>{"xmin_at_max"});
  at_max.fixed_xmin = 1e6;
  EXPECT_EQ(flags_of(v, false, at_max), std::vector<std::string>{"too_few_tail_points"});
  // Cut-off.
  EXPECT_FALSE(CutoffE0({}).ok);
  EXPECT_EQ(CutoffE0({}).flag, "no_data");
  EXPECT_EQ(CutoffE0({0.0, 0.0}).flag, "nonpositive_mean");
  EXPECT_DOUBLE_EQ(CutoffE0({1, 2, 3}).e0, (14.0 / 3) / 4);
}

TEST(PowerLaw, ResultsDoNotDependOnThreads) {
  const std::vector<double> v = Pareto(2.0, 1.0, 2000, 4);
  PowerLawOptions o = Quick(40, 40);
  o.threads = 1;
  const PowerLawFit a = FitPowerLaw(v, false, o);
  o.threads = 3;
  const PowerLawFit b = FitPowerLaw(v, false, o);
  EXPECT_EQ(a.ci95_lo, b.ci95_lo);
  EXPECT_EQ(a.ci95_hi, b.ci95_hi);
  EXPECT_EQ(a.gof_p, b.gof_p);
}

TEST(PowerLaw, LogBinnedPdfIsNormalised) {
  // Every integer 1..1000 once: a flat discrete density 1/1000 in every bin.
  std::vector<double> v;
  for (int i = 1; i <= 1000; ++i) v.push_back(i);
  const BinnedPdf pdf = LogBinnedPdf(v, true, 5);
  ASSERT_GT(pdf.x.size(), 10u);
  // (The last bin reaches past 1000, where the density is 0: it holds the average.)
  for (size_t i = 0; i + 1 < pdf.x.size(); ++i) EXPECT_NEAR(pdf.density[i], 1e-3, 1e-15);
  // Continuous: ∫ density = 1 over the bins (widths from consecutive centres' edges).
  const BinnedPdf c = LogBinnedPdf(Pareto(2.0, 1.0, 10000, 2), false, 4);
  double integral = 0;
  const double ratio = std::pow(10.0, 0.25);
  for (size_t i = 0; i < c.x.size(); ++i) {
    // Bins are [lo, lo·ratio) with centre √(lo · lo·ratio): width = centre (√r − 1/√r).
    integral += c.density[i] * c.x[i] * (std::sqrt(ratio) - 1 / std::sqrt(ratio));
  }
  EXPECT_NEAR(integral, 1.0, 1e-9);
  EXPECT_TRUE(LogBinnedPdf({}, false, 5).x.empty());
}

TEST(PowerLaw, OptionsCheck) {
  PowerLawOptions o;
  o.min_tail = 1;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = PowerLawOptions();
  o.bootstrap = -1;
  try {
    o.Check();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("PowerLawOptions.bootstrap = -1: must be", 0), 0u);
  }
}

}  // namespace
}  // namespace fringe
