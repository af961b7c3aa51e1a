// The per-step stage of a run, called directly: steps detected from their images against the
// rendered truth, each written with the hash of what made it and resumed only while that hash
// holds; steps given as grains.json taken as they are; warm-start chains as units of work; and
// options refused naming the field.
#include "pipeline/step_runner.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/testing/test_util.h"
#include "util/json_reader.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Slurp;

// The detector's error at the sequence's noise (0.01) is ~0.02 px (tests/imaging); 0.2 px is the
// end-to-end bound the process tests use.
constexpr double kPositionTolPx = 0.2;
constexpr int kGrains = 50;

std::vector<GrainRecord> GrainsOf(const std::string& grains_json) {
  return GrainsFromJson(LoadJsonFile(grains_json), grains_json);
}

TEST(StepRunner, StepsFromImagesMatchTheTruthAndResumeWhileTheirHashHolds) {
  testing::TempDir dir;
  ASSERT_EQ(testing::RenderSmallSequence(FRINGE_BINARY, dir.path()), "");
  const Experiment experiment = LoadExperiment(dir.File("images/experiment.json"));
  StepRunOptions options;
  options.threads = 2;
  const std::string out = dir.File("run");
  const std::vector<size_t> which = {0, 4};
  const std::vector<StepOutcome> first = RunSteps(experiment, out, options, which);
  ASSERT_EQ(first.size(), which.size());
  for (size_t k = 0; k < which.size(); ++k) {
    const StepOutcome& o = first[k];
    ASSERT_EQ(o.status, StepStatus::kDone) << o.error;
    EXPECT_EQ(o.index, experiment.steps[which[k]].index);
    EXPECT_EQ(o.grains, kGrains);
    char name[40];
    std::snprintf(name, sizeof name, "images/step_%05d/truth.json", o.index);
    const json truth = json::parse(Slurp(dir.File(name)));
    double worst = 0.0;
    for (const GrainRecord& g : GrainsOf(o.grains_path)) {
      double best = 1e9;
      for (const json& t : truth["grains"]) {
        best = std::min(best,
                        std::hypot(t["x"].get<double>() - g.x_px, t["y"].get<double>() - g.y_px));
      }
      worst = std::max(worst, best);
    }
    EXPECT_LT(worst, kPositionTolPx) << "step " << o.index;
  }
  // A rerun with the same options and inputs resumes both steps without detecting.
  for (const StepOutcome& o : RunSteps(experiment, out, options, which)) {
    EXPECT_EQ(o.status, StepStatus::kResumed);
    EXPECT_EQ(o.seconds, 0.0);
  }
  const ExperimentStep& step = experiment.steps[which[0]];
  EXPECT_EQ(DoneStepGrains(experiment, step, out, options), kGrains);
  // Changed options change the hash: the step is no longer done.
  StepRunOptions changed = options;
  changed.detect.g2.rim_pad_px += 1;
  EXPECT_NE(StepInputHash(experiment, step, changed), StepInputHash(experiment, step, options));
  EXPECT_FALSE(DoneStepGrains(experiment, step, out, changed).has_value());
}

TEST(StepRunner, GrainsGivenAsTablesAreTakenAsTheyAre) {
  testing::TempDir out;
  const std::string manifest =
      std::string(FRINGE_SAMPLES_DIR) + "/experiment_small/experiment.json";
  const Experiment experiment = LoadExperiment(manifest);
  const std::vector<StepOutcome> outcomes = RunSteps(experiment, out.path(), StepRunOptions{});
  ASSERT_EQ(outcomes.size(), experiment.steps.size());
  for (size_t k = 0; k < outcomes.size(); ++k) {
    ASSERT_NE(outcomes[k].status, StepStatus::kFailed) << outcomes[k].error;
    const std::vector<GrainRecord> given =
        GrainsOf(ResolveExperimentPath(experiment, experiment.steps[k].grains));
    const std::vector<GrainRecord> taken = GrainsOf(outcomes[k].grains_path);
    ASSERT_EQ(taken.size(), given.size());
    EXPECT_EQ(outcomes[k].grains, static_cast<int>(given.size()));
    for (size_t i = 0; i < given.size(); ++i) {
      EXPECT_EQ(taken[i].id, given[i].id);
      EXPECT_EQ(taken[i].x_px, given[i].x_px);
      EXPECT_EQ(taken[i].y_px, given[i].y_px);
    }
  }
}

TEST(StepRunner, WorkUnitsAreSingleStepsOrRunsWithinAChain) {
  StepRunOptions single;
  EXPECT_EQ(WorkUnits({0, 1, 2, 5}, single),
            (std::vector<std::vector<size_t>>{{0}, {1}, {2}, {5}}));
  StepRunOptions chained;
  chained.forces = StepForcesOptions{};
  chained.forces->chain_steps = 4;
  // Chains are positions / 4: {0..3}, {4..7}, {8..11}; a gap splits a chain's run.
  EXPECT_EQ(WorkUnits({0, 1, 2, 3, 4, 5, 7, 8, 9}, chained),
            (std::vector<std::vector<size_t>>{{0, 1, 2, 3}, {4, 5}, {7}, {8, 9}}));
}

TEST(StepRunner, CheckNamesTheField) {
  using Case = testing::OptionsCheckCase<StepRunOptions>;
  const std::vector<Case> cases = {
      {"no worker", [](StepRunOptions& o) { o.threads = 0; }, "threads"},
      {"tiny overlay", [](StepRunOptions& o) { o.overlay_px = 10; }, "overlay_px"},
      {"empty chain",
       [](StepRunOptions& o) {
         o.forces = StepForcesOptions{};
         o.forces->chain_steps = 0;
       },
       "forces.chain_steps"},
  };
  for (const Case& c : cases) {
    StepRunOptions o;
    c.mutate(o);
    testing::ExpectCheckNamesField(o, "StepRunOptions", c);
  }
}

}  // namespace
}  // namespace fringe
