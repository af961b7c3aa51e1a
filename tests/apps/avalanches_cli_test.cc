// `fringe avalanches` and `fringe avalanches global` as a user meets them: the files written,
// the config round trip, exit codes, and no output at all when an input is bad.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "avalanche/models.h"
#include "tests/testing/test_util.h"
#include "util/numeric_table.h"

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

// A small synthetic run (seed 3, 10 × 10 grains, 120 steps) written as the three tables.
std::string WriteSmallRun(const testing::TempDir& tmp, SyntheticRun* out = nullptr) {
  SyntheticRunOptions o;
  o.steps = 120;
  o.grains_x = o.grains_y = 10;
  o.events_per_step = 1.0;
  o.half_cycle_steps = 40;
  o.seed = 3;
  SyntheticRun run = MakeSyntheticRun(o);
  Spit(tmp.File("tracks.csv"), TableToCsv(run.tracks));
  Spit(tmp.File("contacts.csv"), TableToCsv(run.contacts));
  Spit(tmp.File("steps.csv"), TableToCsv(run.steps));
  if (out) *out = std::move(run);
  return " --tracks " + tmp.File("tracks.csv") + " --contacts " + tmp.File("contacts.csv") +
         " --steps " + tmp.File("steps.csv");
}

constexpr const char* kFastStats =
    R"("statistics": {"bootstrap": 0, "gof_resamples": 0, "compare": false}, "plots": "none")";

// --preset paper_experiment is the configuration every run had before the presets:
// the paper's six absolute thresholds and the statistics' min_tail for the global set too.
TEST(AvalanchesCli, PaperExperimentPresetIsTheOldDefaultConfig) {
  testing::TempDir tmp;
  const std::string inputs = WriteSmallRun(tmp);
  Spit(tmp.File("fast.json"), std::string("{") + kFastStats + "}");
  Spit(tmp.File("old.json"), std::string(R"({
    "global": {"threshold": 0, "threshold_quantile": null, "min_tail": null},
    "energy_column": "",
    "criteria": {
      "rotation": {"column": "dtheta", "sign": 1, "scale": 57.29577951308232, "threshold": 8},
      "displacement": {"column": "dna_mm", "sign": 1, "scale": 1, "threshold": 1.2},
      "energy_drop": {"column": "dg4", "sign": -1, "scale": 1, "threshold": 60},
      "energy_rise": {"column": "dg4", "sign": 1, "scale": 1, "threshold": 60},
      "pressure_drop": {"column": "dg2_sum", "sign": -1, "scale": 1, "threshold": 3},
      "pressure_rise": {"column": "dg2_sum", "sign": 1, "scale": 1, "threshold": 3}},)") +
                                 kFastStats + "}");
  Result r = Fringe("avalanches" + inputs + " --out " + tmp.File("p") + " --preset " +
                    "paper_experiment --config " + tmp.File("fast.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Fringe("avalanches" + inputs + " --out " + tmp.File("o") + " --config " +
             tmp.File("old.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f :
       {"global.csv", "local_rotation.csv", "local_displacement.csv", "local_energy_drop.csv",
        "local_energy_rise.csv", "local_pressure_drop.csv", "local_pressure_rise.csv"}) {
    EXPECT_EQ(Slurp(tmp.File("p") + "/" + f), Slurp(tmp.File("o") + "/" + f)) << f;
  }
  nlohmann::json p = nlohmann::json::parse(Slurp(tmp.File("p") + "/stats.json"));
  nlohmann::json o = nlohmann::json::parse(Slurp(tmp.File("o") + "/stats.json"));
  EXPECT_EQ(p["detection"]["preset"], "paper_experiment");
  EXPECT_EQ(o["detection"]["preset"], "fringe");
  p.erase("inputs");
  o.erase("inputs");
  p["detection"].erase("preset");
  o["detection"].erase("preset");
  EXPECT_EQ(p, o);
  EXPECT_EQ(p["local_energy_drop"]["criterion"]["threshold"], 60.0);
  EXPECT_EQ(p["local_energy_drop"]["criterion"]["threshold_mode"], "absolute");
  // The run fires on the paper's numbers (its values are in the paper's units), so the test
  // compares avalanches, not empty files.
  EXPECT_GT(p["local_rotation"]["avalanches"].get<int>(), 10);
}

// Explicit keys beat the preset; the threshold resolved on the run is the hand-computed one.
TEST(AvalanchesCli, ExplicitThresholdOverridesThePresetAndIsReported) {
  testing::TempDir tmp;
  SyntheticRun run;
  const std::string inputs = WriteSmallRun(tmp, &run);
  Spit(tmp.File("c.json"), std::string(R"({"preset": "paper_experiment",
        "criteria": {"rotation": {"threshold_quantile": 0.9},
                     "displacement": {"threshold_median": 2.5},
                     "energy_rise": {"enabled": false}},)") +
                               kFastStats + "}");
  const Result r =
      Fringe("avalanches" + inputs + " --out " + tmp.File("a") + " --config " + tmp.File("c.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json s = nlohmann::json::parse(Slurp(tmp.File("a") + "/stats.json"));
  // By hand: the 0.9-quantile of dtheta · 180/π, and 2.5 × the median |dna_mm|.
  std::vector<double> rot, dna;
  const std::vector<double>& dtheta = run.tracks.Column("dtheta");
  const std::vector<double>& dna_mm = run.tracks.Column("dna_mm");
  for (size_t i = 0; i < dtheta.size(); ++i) {
    if (!std::isnan(dtheta[i])) rot.push_back(dtheta[i] * 57.29577951308232);
    if (!std::isnan(dna_mm[i])) dna.push_back(std::fabs(dna_mm[i]));
  }
  std::sort(rot.begin(), rot.end());
  std::sort(dna.begin(), dna.end());
  const double h = 0.9 * static_cast<double>(rot.size() - 1);
  const size_t lo = static_cast<size_t>(h);
  const double q90 = rot[lo] + (h - static_cast<double>(lo)) * (rot[lo + 1] - rot[lo]);
  const size_t m = dna.size() / 2;
  const double median = dna.size() % 2 ? dna[m] : 0.5 * (dna[m - 1] + dna[m]);
  constexpr double kCsvRel = 1e-9;  // the tables went through %.10g text
  const nlohmann::json& rc = s["local_rotation"]["criterion"];
  EXPECT_EQ(rc["threshold_mode"], "quantile");
  EXPECT_EQ(rc["threshold_quantile"], 0.9);
  EXPECT_NEAR(rc["threshold"].get<double>(), q90, kCsvRel * q90);
  const nlohmann::json& dc = s["local_displacement"]["criterion"];
  EXPECT_EQ(dc["threshold_mode"], "median");
  EXPECT_NEAR(dc["threshold"].get<double>(), 2.5 * median, kCsvRel * median);
  // Untouched criteria keep the preset's numbers; the disabled one is gone.
  EXPECT_EQ(s["local_energy_drop"]["criterion"]["threshold"], 60.0);
  EXPECT_FALSE(s.contains("local_energy_rise"));
  // The rotation set flags exactly the rows above its threshold: ~10 % of them are active.
  EXPECT_GT(s["local_rotation"]["avalanches"].get<int>(), 0);
  // config.json keeps the override and the preset, and reproduces the run.
  const nlohmann::json c = nlohmann::json::parse(Slurp(tmp.File("a") + "/config.json"));
  EXPECT_EQ(c["preset"], "paper_experiment");
  EXPECT_EQ(c["criteria"]["rotation"]["threshold_quantile"], 0.9);
  EXPECT_FALSE(c["criteria"]["rotation"].contains("threshold"));
  EXPECT_EQ(c["criteria"]["energy_rise"]["enabled"], false);
}

TEST(AvalanchesCli, BadThresholdsAndPresetsNameTheKeyAndTheBound) {
  testing::TempDir tmp;
  const std::string inputs = WriteSmallRun(tmp);
  const std::string out = tmp.File("out");
  auto expect_failure = [&](const std::string& config, const std::string& needle) {
    Spit(tmp.File("c.json"), config);
    const Result r =
        Fringe("avalanches" + inputs + " --out " + out + " --config " + tmp.File("c.json"));
    EXPECT_EQ(r.exit_code, 1) << config << ": " << r.err;
    EXPECT_EQ(Lines(r.err), 1) << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << config;
  };
  expect_failure(R"({"preset": "paper"})", "preset");
  expect_failure(R"({"preset": "paper"})", "paper_simulation");  // the known names
  expect_failure(R"({"criteria": {"rotation": {"threshold_quantile": 1}}})",
                 "/criteria/rotation/threshold_quantile");
  expect_failure(R"({"criteria": {"rotation": {"threshold_quantile": 1}}})", "[0, 1)");
  expect_failure(R"({"criteria": {"rotation": {"threshold_quantile": -0.5}}})", "[0, 1)");
  expect_failure(R"({"criteria": {"rotation": {"threshold_median": 0}}})",
                 "/criteria/rotation/threshold_median");
  expect_failure(R"({"criteria": {"rotation": {"threshold_median": 0}}})", "> 0");
  expect_failure(R"({"criteria": {"rotation": {"threshold": 8, "threshold_median": 3}}})",
                 "one threshold");
  expect_failure(R"({"criteria": {"rotation": {"threshold_mode": "median"}}})", "threshold_mode");
  expect_failure(R"({"criteria": {"rotation": {"column": "auto"}}})", "auto");
  expect_failure(R"({"global": {"min_tail": 1}})", "/global/min_tail");
  // --preset with an unknown name is a usage error.
  EXPECT_EQ(Fringe("avalanches" + inputs + " --out " + out + " --preset paper").exit_code, 2);
  EXPECT_FALSE(std::filesystem::exists(out));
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
