// The avalanche stage called directly: its config read from JSON, written back as the run's
// config.json and read again gives the same config; a branching process with a known answer
// (avalanche/models.h) through the stage's writer gives global.csv the trees' exact sizes.
#include "pipeline/avalanche_stage.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "avalanche/config_json.h"
#include "avalanche/models.h"
#include "tests/testing/test_util.h"
#include "util/csv_table.h"

namespace fringe {
namespace {

using nlohmann::json;
using testing::Slurp;
using testing::Spit;

TEST(AvalancheStage, ConfigRoundTripsThroughTheRunsConfigJson) {
  testing::TempDir tmp;
  // Numbers away from every preset's, so that a key dropped on the way shows.
  const json given = {{"preset", "paper_experiment"},
                      {"global", {{"threshold", 0.125}, {"reversal_exclusion_steps", 3}}},
                      {"statistics", {{"pdf_bins_per_decade", 7}, {"min_tail", 9}}},
                      {"temporal_shapes", {{"points", 33}}},
                      {"density_map", {{"nx", 11}}},
                      {"plots", "none"},
                      {"max_table_rows", 12345}};
  Spit(tmp.File("config.json"), given.dump());
  const AvalancheCommandConfig read = LoadAvalancheConfig(tmp.File("config.json"), std::nullopt);
  EXPECT_EQ(read.analysis.global.threshold, 0.125);
  EXPECT_EQ(read.analysis.global.reversal_exclusion_steps, 3);
  EXPECT_EQ(read.analysis.pdf_bins_per_decade, 7);
  EXPECT_EQ(read.analysis.statistics.min_tail, 9);
  EXPECT_EQ(read.analysis.shape_points, 33);
  EXPECT_EQ(read.analysis.density_nx, 11);
  EXPECT_EQ(read.plots, "none");
  EXPECT_EQ(read.max_table_rows, 12345);
  // The stage writes the config it used beside its results; read back, it is the same config.
  const BranchingSignal b = MakeBranchingSignal(1.0, 50, 3, 0.25, 6, 1000);
  GlobalSignal signal;
  signal.strain = b.strain;
  signal.energy = b.energy;
  WriteAvalancheOutputs(tmp.File("out"), AnalyzeSignal(signal, read.analysis), read,
                        json::object());
  const AvalancheCommandConfig again =
      LoadAvalancheConfig(tmp.File("out/config.json"), std::nullopt);
  EXPECT_EQ(AvalancheConfigToJson(again.analysis), AvalancheConfigToJson(read.analysis));
  EXPECT_EQ(again.plots, read.plots);
  EXPECT_EQ(again.max_table_rows, read.max_table_rows);
  // An unknown key is refused, naming it and the file.
  Spit(tmp.File("bad.json"), R"({"plot": "png"})");
  try {
    LoadAvalancheConfig(tmp.File("bad.json"), std::nullopt);
    ADD_FAILURE() << "an unknown key was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("plot"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(tmp.File("bad.json")), std::string::npos) << e.what();
  }
}

TEST(AvalancheStage, BranchingTreesAreTheGlobalAvalanchesOfGlobalCsv) {
  // Seed 6: 300 Galton-Watson trees, Poisson(1) offspring, trees above 10^4 skipped. Strain steps
  // of 0.25 keep every value dyadic, so each trapezoid area is exact: size == 0.25 sum Z_t, and
  // global.csv's %.10g prints it exactly (sizes below 2500).
  const BranchingSignal b = MakeBranchingSignal(1.0, 300, 3, 0.25, 6, 10000);
  GlobalSignal signal;
  signal.strain = b.strain;
  signal.energy = b.energy;
  testing::TempDir tmp;
  Spit(tmp.File("config.json"),
       R"({"preset": "paper_experiment", "global": {"threshold": 0}, "plots": "none"})");
  const AvalancheCommandConfig config = LoadAvalancheConfig(tmp.File("config.json"), std::nullopt);
  const std::vector<std::string> plots = WriteAvalancheOutputs(
      tmp.File("out"), AnalyzeSignal(signal, config.analysis), config, json::object());
  EXPECT_TRUE(plots.empty());
  const CsvTable global = CsvTable::Load(tmp.File("out/global.csv"));
  ASSERT_EQ(global.rows(), b.sizes.size());
  const int size = global.RequiredColumn("size");
  for (size_t i = 0; i < b.sizes.size(); ++i) {
    ASSERT_EQ(global.Number(i, size), 0.25 * static_cast<double>(b.sizes[i])) << "tree " << i;
  }
  const json stats = json::parse(Slurp(tmp.File("out/stats.json")));
  EXPECT_FALSE(stats.is_null());
}

}  // namespace
}  // namespace fringe
