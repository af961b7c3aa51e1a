// Criterion thresholds: the absolute, median and quantile modes resolved by hand on
// small value lists, the "auto" column, the presets' exact numbers, and the checks naming the
// field and the bound.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "avalanche/analysis.h"
#include "avalanche/local_avalanche.h"

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

LocalCriterion Make(double sign, double scale) {
  LocalCriterion c;
  c.criterion = Criterion::kEnergyDrop;
  c.column = "dg4";
  c.sign = sign;
  c.scale = scale;
  return c;
}

TEST(Thresholds, AbsoluteIsTheNumberGiven) {
  LocalCriterion c = Make(-1, 1);
  c.threshold = 60;
  const ResolvedThreshold r = ResolveThreshold({1, kNaN, -3}, c);
  EXPECT_EQ(r.threshold, 60.0);
  EXPECT_EQ(r.values, 2u);
}

TEST(Thresholds, MedianOfTheAbsoluteScaledChangeByHand) {
  // sign −1, scale 2: |−2 v| = 2, 8, 6, 4, 20 (the NaN is left out); median 6; k = 3 → 18.
  LocalCriterion c = Make(-1, 2);
  c.threshold_mode = ThresholdMode::kMedian;
  c.median_factor = 3;
  ResolvedThreshold r = ResolveThreshold({1, -4, kNaN, 3, -2, 10}, c);
  EXPECT_EQ(r.values, 5u);
  EXPECT_DOUBLE_EQ(r.threshold, 18.0);
  // An even count: |v| = 1, 2, 3, 4 → median 2.5; k = 2, scale 1 → 5.
  c = Make(1, 1);
  c.threshold_mode = ThresholdMode::kMedian;
  c.median_factor = 2;
  r = ResolveThreshold({-4, 1, 3, -2}, c);
  EXPECT_DOUBLE_EQ(r.threshold, 5.0);
}

TEST(Thresholds, QuantileOfTheSignedScaledChangeByHand) {
  // sign −1: −v = −1, 4, −3, 2, −10 → sorted −10, −3, −1, 2, 4; q = 0.75: h = 3 → 2;
  // q = 0.9: h = 3.6 → 2 + 0.6 · (4 − 2) = 3.2.
  LocalCriterion c = Make(-1, 1);
  c.threshold_mode = ThresholdMode::kQuantile;
  c.quantile = 0.75;
  const std::vector<double> v = {1, -4, 3, -2, 10, kNaN};
  EXPECT_DOUBLE_EQ(ResolveThreshold(v, c).threshold, 2.0);
  c.quantile = 0.9;
  EXPECT_DOUBLE_EQ(ResolveThreshold(v, c).threshold, 3.2);
  // q = 0.25: h = 1 → −3, below zero: a drop criterion must not count rises, so 0 and flagged.
  c.quantile = 0.25;
  const ResolvedThreshold low = ResolveThreshold(v, c);
  EXPECT_EQ(low.threshold, 0.0);
  EXPECT_TRUE(low.clamped);
}

TEST(Thresholds, RelativeWithoutValuesActivatesNothing) {
  LocalCriterion c = Make(1, 1);
  c.threshold_mode = ThresholdMode::kMedian;
  c.median_factor = 8;
  const ResolvedThreshold r = ResolveThreshold({kNaN, kNaN}, c);
  EXPECT_TRUE(r.no_values);
  EXPECT_FALSE(0.0 > r.threshold);
  EXPECT_FALSE(1e300 > r.threshold);
}

TEST(Thresholds, AutoColumnPrefersTheCalibratedOneWhenItHasValues) {
  LocalCriterion c = PresetCriterion(AvalanchePreset::kFringe, Criterion::kEnergyDrop);
  ASSERT_EQ(c.column, "auto");
  Table t("tracks.csv");
  t.AddColumn("dg4", {1, 2});
  t.AddColumn("denergy", {kNaN, kNaN});
  EXPECT_EQ(ResolveColumn(c, t), "dg4");
  Table calibrated("tracks.csv");
  calibrated.AddColumn("dg4", {1, 2});
  calibrated.AddColumn("denergy", {kNaN, 3});
  EXPECT_EQ(ResolveColumn(c, calibrated), "denergy");
  c = PresetCriterion(AvalanchePreset::kFringe, Criterion::kPressureRise);
  EXPECT_EQ(ResolveColumn(c, t), "dg2_sum");
  calibrated.AddColumn("dpressure", {0.5, kNaN});
  EXPECT_EQ(ResolveColumn(c, calibrated), "dpressure");
}

TEST(Presets, PaperExperimentIsThePapersNumbersExactly) {
  const AvalancheConfig p = AvalancheConfig::Preset(AvalanchePreset::kPaperExperiment);
  ASSERT_EQ(p.criteria.size(), 6u);
  const struct {
    const char* column;
    double sign, scale, threshold;
  } want[] = {{"dtheta", 1, 180 / kPi, 8}, {"dna_mm", 1, 1, 1.2}, {"dg4", -1, 1, 60},
              {"dg4", 1, 1, 60},           {"dg2_sum", -1, 1, 3}, {"dg2_sum", 1, 1, 3}};
  for (size_t i = 0; i < 6; ++i) {
    const LocalCriterion& c = p.criteria[i];
    EXPECT_EQ(c.criterion, AllCriteria()[i]);
    EXPECT_EQ(c.column, want[i].column);
    EXPECT_EQ(c.sign, want[i].sign);
    EXPECT_DOUBLE_EQ(c.scale, want[i].scale);
    EXPECT_EQ(c.threshold_mode, ThresholdMode::kAbsolute);
    EXPECT_EQ(c.threshold, want[i].threshold);
  }
  EXPECT_EQ(p.global.threshold, 0.0);
  EXPECT_LT(p.global.threshold_quantile, 0.0);
  EXPECT_EQ(p.global_min_tail, 0);
  EXPECT_EQ(p.statistics.min_tail, 50);
  // The library's default config is this preset.
  const AvalancheConfig d;
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(d.criteria[i].threshold, p.criteria[i].threshold);
}

TEST(Presets, PaperSimulationHasTheThreeCriteriaOfTheSimulations) {
  const AvalancheConfig p = AvalancheConfig::Preset(AvalanchePreset::kPaperSimulation);
  ASSERT_EQ(p.criteria.size(), 3u);
  EXPECT_EQ(p.criteria[0].criterion, Criterion::kRotation);
  EXPECT_EQ(p.criteria[0].threshold, 8.0);
  EXPECT_EQ(p.criteria[1].criterion, Criterion::kDisplacement);
  EXPECT_EQ(p.criteria[1].column, "dna_mm");
  EXPECT_EQ(p.criteria[1].threshold, 0.5);
  EXPECT_EQ(p.criteria[2].criterion, Criterion::kEnergyDrop);
  EXPECT_EQ(p.criteria[2].column, "denergy");
  EXPECT_EQ(p.criteria[2].sign, -1.0);
  EXPECT_EQ(p.criteria[2].threshold, 4e-5);
  for (const LocalCriterion& c : p.criteria) {
    EXPECT_EQ(c.threshold_mode, ThresholdMode::kAbsolute);
  }
  p.Check();  // spatial shape (energy_drop) and density map (displacement) are configured
}

TEST(Presets, FringeIsRelativeToTheRunsValues) {
  const AvalancheConfig p = AvalancheConfig::Preset(AvalanchePreset::kFringe);
  ASSERT_EQ(p.criteria.size(), 6u);
  for (size_t i = 0; i < 2; ++i) {  // rotation, displacement: 8 × the median
    EXPECT_EQ(p.criteria[i].threshold_mode, ThresholdMode::kMedian);
    EXPECT_EQ(p.criteria[i].median_factor, 8.0);
  }
  EXPECT_EQ(p.criteria[0].column, "dtheta");
  EXPECT_EQ(p.criteria[1].column, "dna_mm");
  for (size_t i = 2; i < 6; ++i) {  // energy, pressure: the 0.97-quantile of the auto column
    EXPECT_EQ(p.criteria[i].threshold_mode, ThresholdMode::kQuantile);
    EXPECT_EQ(p.criteria[i].quantile, 0.97);
    EXPECT_EQ(p.criteria[i].column, "auto");
  }
  EXPECT_EQ(p.global_min_tail, 10);
  EXPECT_EQ(p.statistics.min_tail, 50);  // the local sets keep Clauset's 50
}

TEST(Presets, NamesRoundTripAndAnUnknownOneIsNamed) {
  for (AvalanchePreset p : {AvalanchePreset::kFringe, AvalanchePreset::kPaperExperiment,
                            AvalanchePreset::kPaperSimulation}) {
    EXPECT_EQ(AvalanchePresetFromString(ToString(p)), p);
  }
  try {
    AvalanchePresetFromString("paper");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'paper' (known: fringe, paper_experiment"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(ThresholdModeFromString("quantile"), ThresholdMode::kQuantile);
  EXPECT_THROW(ThresholdModeFromString("relative"), std::invalid_argument);
}

// The check names the field, its value and the bound.
void ExpectCheckFails(const LocalCriterion& c, const std::string& message) {
  try {
    c.Check();
    FAIL() << message;
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), message);
  }
}

TEST(Thresholds, CheckNamesTheFieldAndTheBound) {
  LocalCriterion c = Make(1, 1);
  c.threshold_mode = ThresholdMode::kQuantile;
  c.quantile = 1.0;
  ExpectCheckFails(c, "LocalCriterion(energy_drop).quantile = 1: must be in [0, 1)");
  c.quantile = -0.1;
  ExpectCheckFails(c, "LocalCriterion(energy_drop).quantile = -0.1: must be in [0, 1)");
  c.threshold_mode = ThresholdMode::kMedian;
  c.median_factor = 0;
  ExpectCheckFails(c, "LocalCriterion(energy_drop).median_factor = 0: must be finite and > 0");
  c = PresetCriterion(AvalanchePreset::kFringe, Criterion::kRotation);
  c.column = "auto";
  EXPECT_THROW(c.Check(), std::invalid_argument);
  AvalancheConfig a;
  a.global_min_tail = 1;
  try {
    a.Check();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("AvalancheConfig.global_min_tail = 1: must be", 0), 0u);
  }
}

}  // namespace
}  // namespace fringe
