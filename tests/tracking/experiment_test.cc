// The experiment manifest: round trip, reversal derivation, path resolution, and strict errors that
// name the file and the JSON pointer.
#include "tracking/experiment.h"

#include <gtest/gtest.h>

#include <string>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

nlohmann::json Manifest() {
  return nlohmann::json::parse(R"({
    "schema": "fringe.experiment/1",
    "px_per_mm": 9.4,
    "steps": [
      {"index": 0, "strain": 0.0, "direction": 1,
       "walls": {"x_left": 100.0, "x_right": 5000.0, "y_top": 80.0, "y_bottom": 3300.0},
       "images": {"white": "step_00000_white.tiff", "polarized": "step_00000_polarized.tiff",
                  "uv": "step_00000_uv.tiff:green"}},
      {"index": 1, "strain": 0.0025, "direction": 1, "grains": "step_00001/grains.json"},
      {"index": 2, "strain": 0.0, "direction": -1, "grains": "step_00002/grains.json"},
      {"index": 3, "strain": 0.0, "direction": -1, "grains": "step_00003/grains.json"},
      {"index": 5, "strain": 0.0025, "direction": 1, "grains": "/abs/grains.json"}
    ]})");
}

TEST(Experiment, ReadsTheIssueExample) {
  const Experiment e = ExperimentFromJson(Manifest(), "exp.json", "data/run1");
  EXPECT_EQ(e.px_per_mm, 9.4);
  ASSERT_EQ(e.steps.size(), 5u);
  ASSERT_TRUE(e.steps[0].walls);
  EXPECT_EQ(e.steps[0].walls->x_right, 5000.0);
  ASSERT_TRUE(e.steps[0].images);
  EXPECT_EQ(e.steps[0].images->uv, "step_00000_uv.tiff:green");
  EXPECT_FALSE(e.steps[1].walls);
  EXPECT_EQ(e.steps[1].grains, "step_00001/grains.json");
  // Reversals: where the direction changes.
  EXPECT_FALSE(e.steps[0].reversal);
  EXPECT_FALSE(e.steps[1].reversal);
  EXPECT_TRUE(e.steps[2].reversal);
  EXPECT_FALSE(e.steps[3].reversal);  // zero-strain step, same direction
  EXPECT_TRUE(e.steps[4].reversal);
  EXPECT_EQ(ResolveExperimentPath(e, e.steps[1].grains), "data/run1/step_00001/grains.json");
  EXPECT_EQ(ResolveExperimentPath(e, e.steps[0].images->uv), "data/run1/step_00000_uv.tiff:green");
  EXPECT_EQ(ResolveExperimentPath(e, e.steps[4].grains), "/abs/grains.json");
}

TEST(Experiment, RoundTripsThroughAFile) {
  testing::TempDir tmp;
  Experiment e = ExperimentFromJson(Manifest(), "exp.json", "");
  e.metadata = {{"generator", "test"}};
  SaveExperiment(e, tmp.File("experiment.json"));
  const Experiment back = LoadExperiment(tmp.File("experiment.json"));
  EXPECT_EQ(back.base_dir, tmp.path());
  EXPECT_EQ(ExperimentToJson(back), ExperimentToJson(e));
  EXPECT_EQ(back.metadata["generator"], "test");
  EXPECT_TRUE(back.steps[2].reversal);
}

struct BadCase {
  std::string name;
  std::function<void(nlohmann::json&)> mutate;
  std::string expect;  // must appear in the message
};
void PrintTo(const BadCase& c, std::ostream* os) { *os << c.name; }

class ExperimentErrors : public ::testing::TestWithParam<BadCase> {};

TEST_P(ExperimentErrors, NameTheFileAndPointer) {
  nlohmann::json j = Manifest();
  GetParam().mutate(j);
  try {
    ExperimentFromJson(j, "exp.json", "");
    FAIL() << "accepted " << GetParam().name;
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("exp.json: ", 0), 0u) << what;
    EXPECT_NE(what.find(GetParam().expect), std::string::npos) << what;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Experiment,
    ExperimentErrors,
    ::testing::Values(
        BadCase{"schema", [](auto& j) { j["schema"] = "fringe.scene/1"; }, "/schema"},
        BadCase{"px_per_mm", [](auto& j) { j["px_per_mm"] = 0; }, "/px_per_mm = 0: must be > 0"},
        BadCase{"no_steps", [](auto& j) { j["steps"] = nlohmann::json::array(); }, "/steps"},
        BadCase{"direction_zero", [](auto& j) { j["steps"][1]["direction"] = 0; },
                "/steps/1/direction = 0: must be +1 or -1"},
        BadCase{"direction_two", [](auto& j) { j["steps"][1]["direction"] = 2; },
                "/steps/1/direction = 2"},
        BadCase{"index_order", [](auto& j) { j["steps"][2]["index"] = 1; },
                "/steps/2/index = 1: must be greater"},
        BadCase{"against_direction", [](auto& j) { j["steps"][1]["direction"] = -1; },
                "/steps/1/direction = -1: the strain changes by 0.0025"},
        BadCase{"both",
                [](auto& j) {
                  j["steps"][1]["images"] = {{"white", "w.tiff"}};
                },
                "/steps/1: gives both"},
        BadCase{"neither", [](auto& j) { j["steps"][1].erase("grains"); }, "/steps/1: needs"},
        BadCase{"walls", [](auto& j) { j["steps"][0]["walls"]["x_right"] = 50.0; },
                "/steps/0/walls/x_right = 50: must be > x_left = 100"},
        BadCase{"missing_wall", [](auto& j) { j["steps"][0]["walls"].erase("y_top"); },
                "/steps/0/walls"},
        BadCase{"no_white", [](auto& j) { j["steps"][0]["images"].erase("white"); },
                "/steps/0/images"},
        BadCase{"unknown_key", [](auto& j) { j["steps"][3]["strian"] = 1; }, "strian"},
        BadCase{"strain_nan", [](auto& j) { j["steps"][3]["strain"] = "x"; }, "/steps/3/strain"}),
    [](const auto& info) { return info.param.name; });

TEST(Experiment, WriterRefusesWhatTheReaderRefuses) {
  Experiment e;
  e.px_per_mm = 9.4;
  ExperimentStep s;
  s.grains = "g.json";
  e.steps = {s, s};  // two steps with index 0
  EXPECT_THROW(ExperimentToJson(e), std::invalid_argument);
}

}  // namespace
}  // namespace fringe
