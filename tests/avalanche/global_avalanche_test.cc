// Global avalanches against exact answers: the branching-process signal at threshold 0, hand-
// computed trapezoids and crossings, and degenerate inputs (empty, constant, all above threshold,
// NaN).
#include "avalanche/global_avalanche.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "avalanche/models.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

GlobalSignal FromPower(const std::vector<double>& power, double step = 1.0) {
  // E from P by −ΔE = P Δγ, E_0 = 100: PowerFromEnergy gives `power` back exactly for the
  // small integers used here.
  GlobalSignal s;
  double e = 100.0;
  for (size_t i = 0; i < power.size(); ++i) {
    if (i > 0) e -= power[i] * step;
    s.strain.push_back(static_cast<double>(i) * step);
    s.energy.push_back(e);
  }
  return s;
}

TEST(GlobalAvalanche, BranchingSignalSizesAreExactAtThresholdZero) {
  // Seed 6: 2000 Galton–Watson trees, Poisson(1) offspring, trees of more than 10^5 grains
  // skipped to keep the signal short. Strain steps of 0.25 keep every value a dyadic rational,
  // so the trapezoid areas are exact in floating point: size == 0.25 Σ Z_t, not approximately.
  const BranchingSignal b = MakeBranchingSignal(1.0, 2000, 3, 0.25, 6, 100000);
  GlobalSignal s;
  s.strain = b.strain;
  s.energy = b.energy;
  GlobalAvalancheOptions o;
  o.threshold = 0.0;
  const GlobalAvalancheResult r = DetectGlobalAvalanches(s, o);
  ASSERT_EQ(r.avalanches.size(), b.sizes.size());
  EXPECT_EQ(r.censored, 0);
  int64_t largest = 0;
  for (size_t i = 0; i < b.sizes.size(); ++i) {
    ASSERT_EQ(r.avalanches[i].size, 0.25 * static_cast<double>(b.sizes[i])) << "tree " << i;
    largest = std::max(largest, b.sizes[i]);
  }
  EXPECT_GT(largest, 1000);  // the test covers big trees, not only single grains
  // The power signal is the one generated.
  for (size_t i = 0; i < b.power.size(); ++i) ASSERT_EQ(r.power[i], b.power[i]);
}

TEST(GlobalAvalanche, TriangleCrossingsAndAreaByHand) {
  // P = 0, 2, 4, 2, 0 at unit steps; threshold 1: crossings at 0.5 and 3.5, area above the
  // threshold = 3 × 3 / 2 = 4.5 (a triangle of base 3, height 3); above zero: 4.5 + 1 × 3.
  GlobalSignal s = FromPower({0, 2, 4, 2, 0});
  s.z = {3.0, 4.0, 5.0, 6.0, 7.0};
  GlobalAvalancheOptions o;
  o.threshold = 1.0;
  GlobalAvalancheResult r = DetectGlobalAvalanches(s, o);
  ASSERT_EQ(r.avalanches.size(), 1u);
  const GlobalAvalanche& a = r.avalanches[0];
  EXPECT_DOUBLE_EQ(a.start_strain, 0.5);
  EXPECT_DOUBLE_EQ(a.end_strain, 3.5);
  EXPECT_DOUBLE_EQ(a.duration, 3.0);
  EXPECT_DOUBLE_EQ(a.size, 4.5);
  EXPECT_DOUBLE_EQ(a.peak_power, 4.0);
  EXPECT_DOUBLE_EQ(a.depinning_energy, 99.0);  // E: 100 → 98 over [0, 1], at 0.5
  EXPECT_DOUBLE_EQ(a.z_start, 3.5);
  EXPECT_EQ(a.first_sample, 1);
  EXPECT_EQ(a.last_sample, 3);
  o.size_measure = SizeMeasure::kAboveZero;
  r = DetectGlobalAvalanches(s, o);
  EXPECT_DOUBLE_EQ(r.avalanches[0].size, 7.5);
}

TEST(GlobalAvalanche, NoAvalancheWhenEnergyOnlyRisesOrSitsAtThreshold) {
  GlobalSignal rising;
  for (int i = 0; i < 10; ++i) {
    rising.strain.push_back(i);
    rising.energy.push_back(i * i);
  }
  GlobalAvalancheResult r = DetectGlobalAvalanches(rising, {});
  EXPECT_TRUE(r.avalanches.empty());
  for (double p : r.power) EXPECT_EQ(p, 0.0);
  // A plateau exactly at the threshold is not above it.
  GlobalAvalancheOptions o;
  o.threshold = 2.0;
  r = DetectGlobalAvalanches(FromPower({0, 2, 2, 2, 2, 0}), o);
  EXPECT_TRUE(r.avalanches.empty());
  // A plateau at the threshold, then a peak: the crossing is exactly where the plateau ends.
  r = DetectGlobalAvalanches(FromPower({0, 2, 2, 5, 2, 2, 0}), o);
  ASSERT_EQ(r.avalanches.size(), 1u);
  EXPECT_DOUBLE_EQ(r.avalanches[0].start_strain, 2.0);
  EXPECT_DOUBLE_EQ(r.avalanches[0].end_strain, 4.0);
  EXPECT_DOUBLE_EQ(r.avalanches[0].size, 3.0);
}

TEST(GlobalAvalanche, SeveralAvalanchesInStrainOrderAndCensoring) {
  GlobalAvalancheOptions o;
  const GlobalAvalancheResult r = DetectGlobalAvalanches(FromPower({0, 1, 0, 3, 3, 0, 0, 2}), o);
  ASSERT_EQ(r.avalanches.size(), 2u);  // the last excursion reaches the end: censored
  EXPECT_EQ(r.censored, 1);
  EXPECT_EQ(r.avalanches[0].id, 0);
  EXPECT_DOUBLE_EQ(r.avalanches[0].size, 1.0);
  EXPECT_DOUBLE_EQ(r.avalanches[1].size, 6.0);
  EXPECT_LE(r.avalanches[0].end_strain, r.avalanches[1].start_strain);  // touching at P = 0
}

TEST(GlobalAvalanche, ReversalExclusionWithinKSteps) {
  // Avalanches at samples 2 and 7; a reversal at sample 4.
  GlobalSignal s = FromPower({0, 0, 5, 0, 0, 0, 0, 5, 0, 0});
  s.reversal = {0, 0, 0, 0, 1, 0, 0, 0, 0, 0};
  GlobalAvalancheOptions o;
  for (int k : {0, 1, 2, 3}) {
    o.reversal_exclusion_steps = k;
    const GlobalAvalancheResult r = DetectGlobalAvalanches(s, o);
    const size_t expected = k < 2 ? 2u : (k < 3 ? 1u : 0u);  // |2 − 4| = 2, |7 − 4| = 3
    EXPECT_EQ(r.avalanches.size(), expected) << "k = " << k;
    EXPECT_EQ(r.excluded_reversal, 2 - static_cast<int>(expected)) << "k = " << k;
  }
}

TEST(GlobalAvalanche, QuantileThreshold) {
  // Positive P samples 1..9: the 0.5 quantile is 5.
  std::vector<double> p = {0};
  for (int i = 1; i <= 9; ++i) {
    p.push_back(i);
    p.push_back(0);
  }
  GlobalAvalancheOptions o;
  o.threshold_quantile = 0.5;
  const GlobalAvalancheResult r = DetectGlobalAvalanches(FromPower(p), o);
  EXPECT_DOUBLE_EQ(r.threshold, 5.0);
  EXPECT_EQ(r.avalanches.size(), 4u);  // 6, 7, 8, 9
  EXPECT_DOUBLE_EQ(PositiveQuantile({0, 0, 1, 3}, 0.25), 1.5);
  EXPECT_EQ(PositiveQuantile({0, 0}, 0.5), 0.0);
}

TEST(GlobalAvalanche, BadRowsAreNamed) {
  GlobalSignal s = FromPower({0, 1, 0});
  s.source = "energy.csv";
  s.energy[1] = std::nan("");
  try {
    DetectGlobalAvalanches(s, {});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("energy.csv: row 2, energy"), std::string::npos)
        << e.what();
  }
  s = FromPower({0, 1, 0});
  s.source = "energy.csv";
  s.strain[2] = s.strain[1];
  try {
    DetectGlobalAvalanches(s, {});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("energy.csv: row 3, strain"), std::string::npos)
        << e.what();
  }
}

using GlobalCase = testing::OptionsCheckCase<GlobalAvalancheOptions>;
class GlobalOptionsCheck : public ::testing::TestWithParam<GlobalCase> {};
TEST_P(GlobalOptionsCheck, NamesTheField) {
  GlobalAvalancheOptions o;
  GetParam().mutate(o);
  testing::ExpectCheckNamesField(o, "GlobalAvalancheOptions", GetParam());
}
INSTANTIATE_TEST_SUITE_P(
    Fields,
    GlobalOptionsCheck,
    ::testing::Values(
        GlobalCase{"negative_threshold", [](auto& o) { o.threshold = -1; }, "threshold"},
        GlobalCase{"nan_threshold", [](auto& o) { o.threshold = std::nan(""); }, "threshold"},
        GlobalCase{"quantile_one", [](auto& o) { o.threshold_quantile = 1.0; },
                   "threshold_quantile"},
        GlobalCase{"negative_k", [](auto& o) { o.reversal_exclusion_steps = -1; },
                   "reversal_exclusion_steps"}),
    [](const auto& info) { return info.param.name; });

}  // namespace
}  // namespace fringe
