// ProcessExperiment called directly on the small rendered sequence (50 grains, 9 steps): the
// tracks against the sequence's truth, the report and the summary's files written, a bad option
// refused naming its field before anything is written, a resume that computes nothing twice,
// and a corrupt image that fails only its step.
#include "pipeline/process.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "tests/testing/test_util.h"
#include "util/csv_table.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Slurp;

// Positions: the detector's error at the sequence's noise (0.01) is ~0.02 px; 0.2 px leaves
// room for blur and grains cut by nothing else. Z: the contact rule against the truth's contacts
// (walls included, grains with at least 2: docs/tracking.md's rattler rule).
constexpr double kPositionTolPx = 0.2;
constexpr double kZTol = 0.5;
constexpr int kSteps = 9;
constexpr int kGrains = 50;

class ProcessExperimentTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    ASSERT_EQ(testing::RenderSmallSequence(FRINGE_BINARY, dir_->path()), "");
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Images() { return dir_->File("images"); }
  static std::string Manifest() { return Images() + "/experiment.json"; }
  static testing::TempDir* dir_;
};
testing::TempDir* ProcessExperimentTest::dir_ = nullptr;

json TruthOf(const std::string& images, int step) {
  char name[40];
  std::snprintf(name, sizeof name, "/step_%05d/truth.json", step);
  return json::parse(Slurp(images + name));
}

TEST_F(ProcessExperimentTest, TracksMatchTheTruthAndTheReportIsWritten) {
  testing::TempDir out;
  ProcessOptions options;
  options.out_dir = out.File("run");
  options.threads = 2;
  int started_with = -1, finished = 0, steps_reported = 0;
  ProcessCallbacks callbacks;
  callbacks.detection_started = [&](int total) { started_with = total; };
  callbacks.step_finished = [&](const StepRunProgress&) { ++steps_reported; };
  callbacks.detection_finished = [&] { ++finished; };
  const ProcessSummary s = ProcessExperiment(Manifest(), options, callbacks);
  EXPECT_TRUE(s.tracked());
  EXPECT_FALSE(s.partial());
  EXPECT_EQ(started_with, kSteps);
  EXPECT_EQ(steps_reported, kSteps);
  EXPECT_EQ(finished, 1);
  EXPECT_EQ(s.selected, kSteps);
  EXPECT_EQ(s.computed, kSteps);
  EXPECT_EQ(s.failed, 0);
  // Every grain of every step found, each keeping one id.
  EXPECT_EQ(s.track.tracks, kGrains);
  EXPECT_EQ(s.track.grain_rows, kSteps * kGrains);
  EXPECT_EQ(s.report_path, options.out_dir + "/report.html");
  for (const std::string& path : s.written) EXPECT_TRUE(fs::exists(path)) << path;
  for (const char* f : {"tracks.csv", "steps.csv", "process.json", "avalanches/stats.json"}) {
    EXPECT_TRUE(fs::exists(options.out_dir + "/" + f)) << f;
  }
  const json headline = json::parse(Slurp(options.out_dir + "/process.json"))["headline"];
  EXPECT_EQ(headline["tracks"], s.track.tracks);
  EXPECT_EQ(headline["computed"], s.computed);

  const CsvTable tracks = CsvTable::Load(options.out_dir + "/tracks.csv");
  const int step_col = tracks.RequiredColumn("step"), x_col = tracks.RequiredColumn("x"),
            y_col = tracks.RequiredColumn("y");
  double worst = 0.0, z_true_sum = 0.0;
  for (int step = 0; step < kSteps; ++step) {
    const json truth = TruthOf(Images(), step);
    for (size_t row = 0; row < tracks.rows(); ++row) {
      if (static_cast<int>(tracks.Number(row, step_col)) != step) continue;
      double best = 1e9;
      for (const json& g : truth["grains"]) {
        best = std::min(best, std::hypot(g["x"].get<double>() - tracks.Number(row, x_col),
                                         g["y"].get<double>() - tracks.Number(row, y_col)));
      }
      worst = std::max(worst, best);
    }
    double z_sum = 0.0;
    int bearing = 0;
    for (const json& g : truth["grains"]) {
      if (g["contacts"].size() < 2) continue;
      z_sum += g["contacts"].size();
      ++bearing;
    }
    ASSERT_GT(bearing, 0);
    z_true_sum += z_sum / bearing;
  }
  EXPECT_LT(worst, kPositionTolPx);
  EXPECT_NEAR(s.mean_z, z_true_sum / kSteps, kZTol);
}

TEST_F(ProcessExperimentTest, AResumeComputesNothingTwice) {
  testing::TempDir out;
  ProcessOptions options;
  options.out_dir = out.path();
  options.threads = 2;
  options.report = false;
  options.steps = "3:6";
  const ProcessSummary first = ProcessExperiment(Manifest(), options);
  EXPECT_EQ(first.selected, 4);
  EXPECT_EQ(first.computed, 4);
  EXPECT_TRUE(first.report_path.empty());
  EXPECT_FALSE(fs::exists(out.File("report.html")));
  const std::string tables = Slurp(out.File("tracks.csv")) + Slurp(out.File("contacts.csv"));
  int reported = 0;
  ProcessCallbacks callbacks;
  callbacks.step_finished = [&](const StepRunProgress& p) {
    ++reported;
    EXPECT_EQ(p.resumed, p.done);
  };
  const ProcessSummary again = ProcessExperiment(Manifest(), options, callbacks);
  EXPECT_EQ(again.computed, 0);
  EXPECT_EQ(again.resumed, 4);
  EXPECT_EQ(reported, 4);
  EXPECT_EQ(Slurp(out.File("tracks.csv")) + Slurp(out.File("contacts.csv")), tables);
}

TEST_F(ProcessExperimentTest, ACorruptImageFailsOnlyItsStep) {
  testing::TempDir copy;
  fs::copy(Images(), copy.File("images"), fs::copy_options::recursive);
  const std::string bad = copy.File("images/step_00003/polarized.tiff");
  fs::resize_file(bad, 100);
  ProcessOptions options;
  options.out_dir = copy.File("run");
  options.threads = 2;
  options.report = false;
  options.steps = "2:4";
  const ProcessSummary s = ProcessExperiment(copy.File("images/experiment.json"), options);
  EXPECT_TRUE(s.partial());
  EXPECT_TRUE(s.tracked());
  EXPECT_EQ(s.computed, 2);
  ASSERT_EQ(s.failed_steps.size(), 1u);
  EXPECT_EQ(s.failed_steps[0].step, 3);
  EXPECT_NE(s.failed_steps[0].error.find(bad), std::string::npos) << s.failed_steps[0].error;
  EXPECT_EQ(s.track.grain_rows, 2 * kGrains);
  const json failed = json::parse(Slurp(options.out_dir + "/failed_steps.json"));
  EXPECT_EQ(failed["count"], 1);
  EXPECT_EQ(failed["failed"][0]["step"], 3);
}

TEST(ProcessOptions, CheckNamesTheFieldAndTheRunWritesNothing) {
  testing::TempDir tmp;
  ProcessOptions good;
  good.out_dir = tmp.File("out");
  EXPECT_NO_THROW(good.Check());
  using Case = testing::OptionsCheckCase<ProcessOptions>;
  const std::vector<Case> cases = {
      {"no folder", [](ProcessOptions& o) { o.out_dir.clear(); }, "out_dir"},
      {"no worker", [](ProcessOptions& o) { o.threads = 0; }, "threads"},
      {"too many workers", [](ProcessOptions& o) { o.threads = 257; }, "threads"},
      {"shard past the count",
       [](ProcessOptions& o) {
         o.shard = ShardSpec{2, 2};
       },
       "shard"},
      {"no shard count",
       [](ProcessOptions& o) {
         o.shard = ShardSpec{0, 0};
       },
       "shard"},
  };
  for (const Case& c : cases) {
    ProcessOptions o = good;
    c.mutate(o);
    testing::ExpectCheckNamesField(o, "ProcessOptions", c);
    EXPECT_THROW(
        ProcessExperiment(std::string(FRINGE_SAMPLES_DIR) + "/experiment_small/experiment.json", o),
        std::invalid_argument)
        << c.name;
    EXPECT_FALSE(fs::exists(good.out_dir)) << c.name;
  }
}

TEST(ProcessSteps, ARangeSelectsItsStepsAndABadOneIsRefused) {
  Experiment e;
  for (int index : {0, 2, 4, 6, 8}) {
    ExperimentStep s;
    s.index = index;
    e.steps.push_back(s);
  }
  EXPECT_EQ(SelectSteps(e, ""), (std::vector<size_t>{0, 1, 2, 3, 4}));
  EXPECT_EQ(SelectSteps(e, "2:6"), (std::vector<size_t>{1, 2, 3}));
  EXPECT_EQ(SelectSteps(e, ":3"), (std::vector<size_t>{0, 1}));
  EXPECT_EQ(SelectSteps(e, "5:"), (std::vector<size_t>{3, 4}));
  for (const auto& [range, message] : std::vector<std::pair<std::string, std::string>>{
           {"5:2", "--steps 5:2: A must be <= B"},
           {"3", "--steps 3: expected A:B"},
           {"a:b", "must be step indices"},
           {"9:12", "--steps 9:12: selects no step"}}) {
    try {
      SelectSteps(e, range);
      ADD_FAILURE() << range;
    } catch (const std::runtime_error& error) {
      EXPECT_NE(std::string(error.what()).find(message), std::string::npos) << error.what();
    }
  }
}

}  // namespace
}  // namespace fringe
