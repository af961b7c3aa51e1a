// The avalanche presets end to end: a sample-like experiment small enough for CI (120 grains at φ
// 0.8, 1 shear cycle of 0.25 % steps to 5 %, 41 steps, rendered with the sample's blur and noise)
// through `fringe process` with the default (fringe) preset: all six local sets fire, each with
// the threshold it resolved to in stats.json; the paper's experimental thresholds on the same
// tables leave both energy sets empty (the problem the preset solves).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

using nlohmann::json;
using testing::Slurp;
using testing::Spit;

testing::CommandResult Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

// Fewest avalanches a set must have to count as firing; the run gives 21–80 per set at the 4 px/mm
// used here (21–83 at 5 px/mm, measured when the test was written, docs/avalanches.md).
constexpr int kMinAvalanches = 5;

TEST(AvalanchePresetsEndToEnd, AllSixLocalSetsFireWithTheDefaultPreset) {
  testing::TempDir dir;
  auto r = Fringe(
      "synth packing --grains 120 --phi 0.8 --seed 1 --width 880 --height 680 "
      "--px-per-mm 4 --out " +
      dir.File("packing.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Fringe("synth sequence --scene " + dir.File("packing.json") +
             " --cycles 1 --amplitude 0.05 --strain-step 0.0025 --quiet --out " + dir.File("seq"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Fringe("synth render-sequence " + dir.File("seq") +
             "/experiment.json --blur 0.7 --noise 0.01 --out " + dir.File("images"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  Spit(dir.File("config.json"),
       R"({"avalanche": {"statistics": {"bootstrap": 0, "gof_resamples": 0, "compare": false},
                        "plots": "none"}})");
  r = Fringe("process " + dir.File("images") + "/experiment.json --out " + dir.File("run") +
             " --config " + dir.File("config.json") + " --no-report");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json stats = json::parse(Slurp(dir.File("run") + "/avalanches/stats.json"));
  EXPECT_EQ(stats["detection"]["preset"], "fringe");
  for (const char* c : {"rotation", "displacement", "energy_drop", "energy_rise", "pressure_drop",
                        "pressure_rise"}) {
    const json& set = stats[std::string("local_") + c];
    EXPECT_GE(set["avalanches"].get<int>(), kMinAvalanches) << c;
    EXPECT_GT(set["criterion"]["threshold"].get<double>(), 0.0) << c;
    EXPECT_GT(set["criterion"]["values"].get<int>(), 1000) << c;  // 40 steps × ~120 grains
  }
  // No calibration: "auto" is the G² column.
  EXPECT_EQ(stats["local_energy_drop"]["criterion"]["column"], "dg4");
  EXPECT_EQ(stats["local_pressure_rise"]["criterion"]["column"], "dg2_sum");

  // The same tables with the paper's experimental numbers: the energy criteria never fire.
  const std::string run = dir.File("run");
  Spit(dir.File("fast.json"),
       R"({"statistics": {"bootstrap": 0, "gof_resamples": 0, "compare": false},
           "plots": "none"})");
  r = Fringe("avalanches --tracks " + run + "/tracks.csv --contacts " + run +
             "/contacts.csv --steps " + run + "/steps.csv --preset paper_experiment --config " +
             dir.File("fast.json") + " --out " + dir.File("paper"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json paper = json::parse(Slurp(dir.File("paper") + "/stats.json"));
  EXPECT_EQ(paper["local_energy_drop"]["avalanches"], 0);
  EXPECT_EQ(paper["local_energy_rise"]["avalanches"], 0);
}

}  // namespace
}  // namespace fringe
