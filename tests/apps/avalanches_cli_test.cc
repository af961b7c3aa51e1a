// `fringe avalanches` and `fringe avalanches global` as a user meets them: the files written,
// the config round trip, exit codes, and no output at all when an input is bad.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "avalanche/models.h"
#include "avalanche/table.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

using testing::Slurp;
using testing::Spit;

using Result = testing::CommandResult;

Result Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

int Lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

// E falls by 4 over strain [1, 2] and by 6 over [5, 6]; a reversal at row 9.
const char* kEnergy =
    "strain,energy,reversal,z\n0,10,0,4\n1,10,0,4\n2,6,0,3.5\n3,6,0,3.5\n4,7,0,4\n5,7,0,4\n"
    "6,1,0,3\n7,1,0,3\n8,2,1,3\n9,2,0,3\n";

TEST(AvalanchesCli, GlobalSignalWritesTablesStatsAndPlots) {
  testing::TempDir tmp;
  Spit(tmp.File("energy.csv"), kEnergy);
  Spit(tmp.File("c.json"), R"({"plots": "svg", "statistics": {"bootstrap": 10}})");
  const std::string out = tmp.File("out");
  const Result r = Fringe("avalanches global --energy " + tmp.File("energy.csv") + " --out " + out +
                          " --config " + tmp.File("c.json") + " --reversal-exclusion 0");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string global = Slurp(out + "/global.csv");
  EXPECT_EQ(
      global.rfind("id,start_strain,end_strain,duration,size,peak_power,depinning_energy,z_start\n",
                   0),
      0u)
      << global;
  const Table t = ParseCsv(global, "global.csv");
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_DOUBLE_EQ(t.Column("size")[0], 4.0);
  EXPECT_DOUBLE_EQ(t.Column("size")[1], 6.0);
  EXPECT_DOUBLE_EQ(t.Column("depinning_energy")[0], 10.0);
  EXPECT_DOUBLE_EQ(t.Column("z_start")[1], 4.0);
  const nlohmann::json stats = nlohmann::json::parse(Slurp(out + "/stats.json"));
  for (const char* key : {"n", "n_tail", "xmin", "exponent", "exponent_se", "exponent_ci95",
                          "gof_p", "cutoff_E0", "flags"}) {
    EXPECT_TRUE(stats["global"]["size"].contains(key)) << key;
  }
  EXPECT_EQ(stats["global"]["size"]["n"], 2);
  EXPECT_TRUE(stats["global"]["size"]["exponent"].is_null());  // 2 values: flagged, no number
  EXPECT_EQ(stats["global"]["size"]["flags"][0], "too_few_points");
  EXPECT_DOUBLE_EQ(stats["global"]["size"]["cutoff_E0"].get<double>(), (16.0 + 36.0) / 2 / 10);
  for (const char* plot : {"energy_power.svg", "pdf_global.svg", "shapes.svg"}) {
    EXPECT_EQ(Slurp(out + "/" + plot).rfind("<?xml", 0), 0u) << plot;
  }
  // The threshold flag overrides the config; the reversal at row 9 is too far from both.
  const Result q = Fringe("avalanches global --energy " + tmp.File("energy.csv") + " --out " +
                          tmp.File("out2") + " --threshold 5");
  ASSERT_EQ(q.exit_code, 0) << q.err;
  EXPECT_EQ(ParseCsv(Slurp(tmp.File("out2") + "/global.csv"), "g").rows(), 1u);  // only P = 6
  EXPECT_TRUE(std::filesystem::exists(tmp.File("out2") + "/energy_power.png"));
}

TEST(AvalanchesCli, RunWritesEveryCriterionAndTheConfigRoundTrips) {
  // A small synthetic run (seed 3): 10 × 10 grains, 300 steps.
  SyntheticRunOptions o;
  o.steps = 300;
  o.grains_x = o.grains_y = 10;
  o.events_per_step = 1.0;
  o.half_cycle_steps = 40;
  o.seed = 3;
  const SyntheticRun run = MakeSyntheticRun(o);
  testing::TempDir tmp;
  Spit(tmp.File("tracks.csv"), TableToCsv(run.tracks));
  Spit(tmp.File("contacts.csv"), TableToCsv(run.contacts));
  Spit(tmp.File("steps.csv"), TableToCsv(run.steps));
  Spit(tmp.File("c.json"),
       R"({"statistics": {"bootstrap": 20, "gof_resamples": 20, "seed": 4}, "plots": "none"})");
  const std::string inputs = " --tracks " + tmp.File("tracks.csv") + " --contacts " +
                             tmp.File("contacts.csv") + " --steps " + tmp.File("steps.csv");
  const Result r =
      Fringe("avalanches" + inputs + " --out " + tmp.File("a") + " --config " + tmp.File("c.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json stats = nlohmann::json::parse(Slurp(tmp.File("a") + "/stats.json"));
  for (const char* c : {"rotation", "displacement", "energy_drop", "energy_rise", "pressure_drop",
                        "pressure_rise"}) {
    const std::string name = std::string("local_") + c;
    EXPECT_TRUE(std::filesystem::exists(tmp.File("a") + "/" + name + ".csv")) << name;
    for (const char* q : {"size", "duration", "n_grains"}) {
      ASSERT_TRUE(stats[name].contains(q)) << name << " " << q;
      EXPECT_TRUE(stats[name][q].contains("flags"));
    }
  }
  EXPECT_GT(stats["local_rotation"]["avalanches"].get<int>(), 50);
  const Table g = ParseCsv(Slurp(tmp.File("a") + "/global.csv"), "global.csv");
  EXPECT_TRUE(g.Has("n_local_energy_drop"));
  const Table rot = ParseCsv(Slurp(tmp.File("a") + "/local_rotation.csv"), "rot.csv");
  EXPECT_TRUE(rot.Has("overlaps_displacement"));
  // The config written beside the results reproduces them exactly.
  const Result again = Fringe("avalanches" + inputs + " --out " + tmp.File("b") + " --config " +
                              tmp.File("a") + "/config.json");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(Slurp(tmp.File("a") + "/config.json"), Slurp(tmp.File("b") + "/config.json"));
  nlohmann::json b = nlohmann::json::parse(Slurp(tmp.File("b") + "/stats.json"));
  nlohmann::json a = stats;
  a.erase("inputs");
  b.erase("inputs");
  EXPECT_EQ(a, b);
}

TEST(AvalanchesCli, BadInputsFailWithOneLineAndWriteNothing) {
  testing::TempDir tmp;
  const std::string out = tmp.File("out");
  auto expect_failure = [&](const std::string& args, const std::string& needle) {
    const Result r = Fringe(args);
    EXPECT_EQ(r.exit_code, 1) << args << ": " << r.err;
    EXPECT_EQ(Lines(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << args;
  };
  Spit(tmp.File("nan.csv"), "strain,energy\n0,1\n1,nan\n2,1\n");
  expect_failure("avalanches global --energy " + tmp.File("nan.csv") + " --out " + out,
                 "nan.csv: line 3 (data row 2), column 'energy'");
  Spit(tmp.File("back.csv"), "strain,energy\n0,1\n1,1\n0.5,1\n");
  expect_failure("avalanches global --energy " + tmp.File("back.csv") + " --out " + out,
                 "back.csv: line 4 (data row 3), column 'strain'");
  Spit(tmp.File("energy.csv"), kEnergy);
  Spit(tmp.File("typo.json"), R"({"statistics": {"bootstraps": 10}})");
  expect_failure("avalanches global --energy " + tmp.File("energy.csv") + " --out " + out +
                     " --config " + tmp.File("typo.json"),
                 "bootstraps");
  Spit(tmp.File("bound.json"), R"({"spatial_shape": {"n_min": 5, "n_max": 2}})");
  expect_failure("avalanches global --energy " + tmp.File("energy.csv") + " --out " + out +
                     " --config " + tmp.File("bound.json"),
                 "spatial_shape_n_max = 2");
  expect_failure("avalanches global --energy " + tmp.File("missing.csv") + " --out " + out,
                 "missing.csv: file does not exist");
  // Usage errors exit 2.
  for (const std::string& args :
       {std::string("avalanches global --out x"), std::string("avalanches --tracks t.csv"),
        std::string(
            "avalanches global --energy e.csv --out x --threshold 1 --threshold-quantile 0.5")}) {
    EXPECT_EQ(Fringe(args).exit_code, 2) << args;
  }
  const Result help = Fringe("avalanches --help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("--contacts"), std::string::npos);
  EXPECT_NE(Fringe("avalanches global --help").out.find("--threshold-quantile"), std::string::npos);
}

}  // namespace
}  // namespace fringe
