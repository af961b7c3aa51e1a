// `fringe bench accuracy` as a user runs it, on the small scene with the quick knob set: the
// files it writes, their rows, the fronts they mark (recomputed here with studies/pareto.h from the
// times the run recorded), a row for every preset, and errors that the truth bounds. Also
// `fringe detect --config <preset>`. Every scene is seeded (packing seed 1, noise seed 1), so the
// errors are exact repeatable numbers; only the times vary, and no assertion here depends on
// them: whether a preset is on a time/error front depends on the machine's load while ctest runs
// tests side by side, so that claim is left to `fringe bench accuracy` and the README (the front
// rule itself is tested on given points in pareto_test.cc).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "studies/pareto.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

using testing::Slurp;

using Result = testing::CommandResult;

Result Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

const std::vector<std::string> kStages = {
    "detection", "g2", "orientation", "renderer_polarized", "renderer_uv", "step", "forces"};
constexpr int kRuns = 3;
// The test checks the bookkeeping, not the machine: the fronts are recomputed from the times the
// run recorded with this tolerance, so any value would do; 0.5 exercises a non-default one.
constexpr double kTimingTolerance = 0.5;
constexpr double kErrorTolerance = 0.02;  // the command's default

class BenchAccuracy : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    run_ = new Result(Fringe("bench accuracy --size small --quick --runs " + std::to_string(kRuns) +
                             " --timing-tolerance " + std::to_string(kTimingTolerance) + " --out " +
                             Out()));
    json_ = new nlohmann::json(nlohmann::json::parse(Slurp(Out() + "/accuracy.json"), nullptr,
                                                     /*allow_exceptions=*/false));
  }
  static void TearDownTestSuite() {
    delete json_;
    delete run_;
    delete dir_;
  }
  static std::string Out() { return dir_->File("out"); }
  static std::vector<nlohmann::json> Rows(const std::string& stage) {
    std::vector<nlohmann::json> rows;
    for (const auto& r : (*json_)["rows"]) {
      if (r["stage"] == stage) rows.push_back(r);
    }
    return rows;
  }
  static const nlohmann::json* Preset(const std::string& stage, const std::string& name) {
    static std::vector<nlohmann::json> keep;
    for (const auto& r : (*json_)["rows"]) {
      if (r["stage"] != stage) continue;
      for (const auto& p : r["presets"]) {
        if (p == name) {
          keep.push_back(r);
          return &keep.back();
        }
      }
    }
    return nullptr;
  }

  // The checks of one sweep, in one test: under CTest each test is a process of its own, and the
  // sweep in the suite's set-up is the cost (about 36 s under the sanitizers).
  static void WritesEveryTableAndTheJson();
  static void JsonRowsAreWellFormed();
  static void FrontsAreTheParetoFrontsOfTheRows();
  static void EveryPresetHasAnEligibleRow();
  static void ErrorsAgainstTruth();
  static testing::TempDir* dir_;
  static Result* run_;
  static nlohmann::json* json_;
};
testing::TempDir* BenchAccuracy::dir_ = nullptr;
Result* BenchAccuracy::run_ = nullptr;
nlohmann::json* BenchAccuracy::json_ = nullptr;

void BenchAccuracy::WritesEveryTableAndTheJson() {
  ASSERT_EQ(run_->exit_code, 0) << run_->err;
  ASSERT_TRUE(json_->is_object()) << "accuracy.json is not JSON";
  const std::string all = Slurp(Out() + "/accuracy.md");
  for (const std::string& stage : kStages) {
    const std::string md = Slurp(Out() + "/accuracy_" + stage + ".md");
    ASSERT_FALSE(md.empty()) << stage;
    // One table row per JSON row, under a header (the separator line starts "|-").
    int rows = 0;
    for (size_t pos = md.find("\n| "); pos != std::string::npos; pos = md.find("\n| ", pos + 1))
      ++rows;
    EXPECT_EQ(rows, static_cast<int>(Rows(stage).size()) + 1) << stage << ":\n" << md;
    EXPECT_NE(all.find(md), std::string::npos) << stage << " table missing from accuracy.md";
  }
  EXPECT_NE(run_->out.find("wrote"), std::string::npos) << run_->out;
}

void BenchAccuracy::JsonRowsAreWellFormed() {
  ASSERT_TRUE(json_->is_object());
  EXPECT_EQ((*json_)["schema"], "fringe.bench_accuracy/1");
  EXPECT_EQ((*json_)["size"], "small");
  EXPECT_EQ((*json_)["runs"], kRuns);
  EXPECT_EQ((*json_)["scene"]["width_px"], 1296);
  EXPECT_EQ((*json_)["scene"]["grains"], 50);
  for (const auto& r : (*json_)["rows"]) {
    const std::string where = r["stage"].get<std::string>() + ": " + r["config"].get<std::string>();
    EXPECT_NE(std::find(kStages.begin(), kStages.end(), r["stage"]), kStages.end()) << where;
    // The forces stage has one time a row: its scored fits, one a grain (studies/accuracy_sweep.h).
    const size_t runs = r["stage"] == "forces" ? 1 : kRuns;
    ASSERT_EQ(r["times_s"].size(), runs) << where;
    std::vector<double> t = r["times_s"].get<std::vector<double>>();
    std::sort(t.begin(), t.end());
    EXPECT_DOUBLE_EQ(r["time_s"].get<double>(), t[runs / 2]) << where;  // the median
    EXPECT_GT(t.front(), 0.0) << where;
    const double error = r["error"];
    EXPECT_TRUE(std::isfinite(error) && error >= 0.0) << where;
    EXPECT_DOUBLE_EQ(r["metrics"][r["error_name"].get<std::string>()].get<double>(), error)
        << where;
  }
  EXPECT_TRUE((*json_)["hough_tuning"].contains("best")) << json_->dump(1);
}

void BenchAccuracy::FrontsAreTheParetoFrontsOfTheRows() {
  ASSERT_TRUE(json_->is_object());
  for (const std::string& stage : kStages) {
    const std::vector<nlohmann::json> rows = Rows(stage);
    ASSERT_FALSE(rows.empty()) << stage;
    std::vector<ParetoPoint> points;
    std::vector<const nlohmann::json*> eligible;
    for (const auto& r : rows) {
      if (!r["eligible"].get<bool>()) {
        EXPECT_FALSE(r["on_front"].get<bool>()) << stage;
        continue;
      }
      eligible.push_back(&r);
      points.push_back({r["time_s"].get<double>(), r["error"].get<double>()});
    }
    if (stage == "step") {
      EXPECT_TRUE(eligible.empty());
      continue;
    }
    ASSERT_FALSE(eligible.empty()) << stage;
    const std::vector<bool> strict = ParetoFront(points);
    const std::vector<bool> lenient = ParetoFront(points, kTimingTolerance, kErrorTolerance);
    for (size_t i = 0; i < eligible.size(); ++i) {
      EXPECT_EQ((*eligible[i])["on_front"].get<bool>(), strict[i]) << stage;
      EXPECT_EQ((*eligible[i])["on_front_within_noise"].get<bool>(), lenient[i]) << stage;
    }
    EXPECT_NE(std::count(strict.begin(), strict.end(), true), 0) << stage;
  }
}

// Of the quick knob set (each stage's presets, plus one cheap variant of centres and G2): every
// preset has its row in every stage, and may be on the front (it loses no grain, finds every bar).
// Not asserted: that it IS on the front, which depends on the timings (see the file comment).
void BenchAccuracy::EveryPresetHasAnEligibleRow() {
  ASSERT_TRUE(json_->is_object());
  for (const char* stage : {"detection", "g2", "orientation"}) {
    for (const char* preset : {"default", "fast"}) {
      const nlohmann::json* row = Preset(stage, preset);
      ASSERT_NE(row, nullptr) << stage << " has no " << preset << " row";
      EXPECT_TRUE((*row)["eligible"].get<bool>()) << stage << " " << preset << ": " << row->dump();
    }
  }
  ASSERT_NE(Preset("step", "default"), nullptr);
  ASSERT_NE(Preset("step", "fast"), nullptr);
}

// Errors against truth, for the bounds README's accuracy tables hold the presets to: nothing
// missed or invented, centres < 0.1 px, theta < 0.5 deg, G2 < 2 %; the renderer's reference row
// has zero error and a higher cap a smaller one.
void BenchAccuracy::ErrorsAgainstTruth() {
  ASSERT_TRUE(json_->is_object());
  for (const char* preset : {"default", "fast"}) {
    const nlohmann::json* det = Preset("detection", preset);
    ASSERT_NE(det, nullptr) << preset;
    EXPECT_EQ((*det)["metrics"]["missed"], 0) << preset;
    EXPECT_EQ((*det)["metrics"]["false"], 0) << preset;
    EXPECT_LT((*det)["metrics"]["centre_rms_px"].get<double>(), 0.1) << preset;
    const nlohmann::json* g2 = Preset("g2", preset);
    ASSERT_NE(g2, nullptr) << preset;
    EXPECT_LT((*g2)["metrics"]["g2_rel_rms"].get<double>(), 0.02) << preset;
    EXPECT_GT((*g2)["metrics"]["grains_compared"].get<int>(), 40) << preset;  // of 48 loaded
    const nlohmann::json* theta = Preset("orientation", preset);
    ASSERT_NE(theta, nullptr) << preset;
    EXPECT_LT((*theta)["metrics"]["theta_rms_deg"].get<double>(), 0.5) << preset;
    EXPECT_EQ((*theta)["metrics"]["measured"], 50) << preset;
  }
  std::map<int, double> by_cap;
  for (const auto& r : Rows("renderer_polarized")) {
    by_cap[r["knobs"]["max_supersampling"].get<int>()] = r["error"].get<double>();
  }
  ASSERT_TRUE(by_cap.count(4) && by_cap.count(16)) << json_->dump(1);
  EXPECT_GT(by_cap[4], by_cap[16]);
  EXPECT_GT(by_cap[16], 0.0);
  bool baseline = false;
  for (const auto& r : Rows("detection")) baseline = baseline || r["kind"] == "baseline";
  EXPECT_TRUE(baseline);
}

TEST_F(BenchAccuracy, TablesJsonFrontsPresetsAndErrorsAgainstTruth) {
  WritesEveryTableAndTheJson();
  if (HasFatalFailure()) return;  // no sweep to check
  JsonRowsAreWellFormed();
  FrontsAreTheParetoFrontsOfTheRows();
  EveryPresetHasAnEligibleRow();
  ErrorsAgainstTruth();
}

TEST(BenchAccuracyCli, BadArgumentsFailWithoutOutput) {
  testing::TempDir tmp;
  const std::string out = tmp.File("never");
  struct Case {
    std::string args;
    int exit_code;
    std::string message;
  };
  for (const Case& c : {Case{"--size huge", 2, "--size"}, Case{"--runs 0", 2, "--runs"},
                        Case{"--stages detection,bogus", 1, "stages = bogus"}}) {
    const Result r = Fringe("bench accuracy " + c.args + " --out " + out);
    EXPECT_EQ(r.exit_code, c.exit_code) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.args << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << c.args;
  }
  const Result help = Fringe("bench --help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("bench accuracy"), std::string::npos) << help.out;
}

TEST(DetectCli, ConfigNamesAPresetOrAFile) {
  testing::TempDir tmp;
  Result r = Fringe("synth render " + std::string(FRINGE_SAMPLES_DIR) +
                    "/scene_small.json --only white --out " + tmp.File("img"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string white = tmp.File("img/white.tiff");
  for (const std::string preset : {"fast", "default"}) {
    const std::string out = tmp.File(preset + ".json");
    r = Fringe("detect --white " + white + " --config " + preset + " --out " + out);
    ASSERT_EQ(r.exit_code, 0) << preset << ": " << r.err;
    const nlohmann::json grains = nlohmann::json::parse(Slurp(out));
    EXPECT_EQ(grains["options"]["edge_rays"], 64) << preset;
    EXPECT_EQ(grains["options"]["orientation"]["refine_iterations"], preset == "fast" ? 1 : 3)
        << preset;
  }
  r = Fringe("detect --white " + white + " --config " + tmp.File("fast") + " --out " +
             tmp.File("x.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find(tmp.File("fast")), std::string::npos) << r.err;
}

}  // namespace
}  // namespace fringe
