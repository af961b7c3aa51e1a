// fringe synth sequence and fringe track as a user meets them: a sequence made from the sample
// scene, tracked from its grains.json files and from rendered images, tables pandas can read,
// and failures that exit non-zero with one line naming the file and leave no output.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

using testing::Slurp;

using Result = testing::CommandResult;

Result Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

std::vector<std::vector<std::string>> ReadCsv(const std::string& text) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> fields;
    size_t start = 0;
    while (true) {
      const size_t comma = line.find(',', start);
      fields.push_back(
          line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    rows.push_back(fields);
  }
  return rows;
}

int Column(const std::vector<std::string>& header, const std::string& name) {
  return static_cast<int>(std::find(header.begin(), header.end(), name) - header.begin());
}

const std::string kSample = std::string(FRINGE_SAMPLES_DIR) + "/scene_small.json";

TEST(CliTrack, SequenceThenTrackFromGrainTables) {
  testing::TempDir tmp;
  Result r = Fringe("synth sequence --scene " + kSample +
                    " --cycles 1 --amplitude 0.005 --strain-step 0.0025 --out " + tmp.File("seq"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("steps      5"), std::string::npos) << r.out;
  for (const char* f : {"experiment.json", "sequence.csv", "step_00000/scene.json",
                        "step_00004/truth.json", "step_00004/grains.json"}) {
    EXPECT_TRUE(std::filesystem::exists(tmp.File("seq/") + f)) << f;
  }
  const nlohmann::json manifest = nlohmann::json::parse(Slurp(tmp.File("seq/experiment.json")));
  EXPECT_EQ(manifest["schema"], "fringe.experiment/1");
  ASSERT_EQ(manifest["steps"].size(), 5u);
  EXPECT_EQ(manifest["steps"][3]["direction"], -1);
  EXPECT_TRUE(manifest["steps"][2].contains("walls"));

  r = Fringe("track " + tmp.File("seq/experiment.json") + " --out " + tmp.File("trk"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("steps      5, 250 grain rows, 50 tracks"), std::string::npos) << r.out;
  const auto tracks = ReadCsv(Slurp(tmp.File("trk/tracks.csv")));
  const auto steps = ReadCsv(Slurp(tmp.File("trk/steps.csv")));
  const auto contacts = ReadCsv(Slurp(tmp.File("trk/contacts.csv")));
  ASSERT_EQ(tracks.size(), 251u);
  ASSERT_EQ(steps.size(), 6u);
  for (const auto& row : tracks) EXPECT_EQ(row.size(), tracks[0].size());
  for (const auto& row : contacts) EXPECT_EQ(row.size(), contacts[0].size());
  // The sequence's grains keep their ids: each track is one true grain.
  const int id = Column(tracks[0], "grain_id"), source = Column(tracks[0], "source_id");
  for (size_t i = 1; i < tracks.size(); ++i) EXPECT_EQ(tracks[i][id], tracks[i][source]);
  // A reversal at step 3, accumulated strain 4 x 0.0025 at the end, walls for the affine map.
  const auto& h = steps[0];
  EXPECT_EQ(steps[4][Column(h, "reversal")], "1");
  EXPECT_EQ(steps[5][Column(h, "strain_accumulated")], "0.01");
  EXPECT_EQ(steps[5][Column(h, "affine_source")], "walls");
  EXPECT_EQ(steps[5][Column(h, "matched")], "50");
  // From grains.json there is no image to confirm contacts on: confirmed is empty.
  EXPECT_EQ(contacts[1][Column(contacts[0], "confirmed")], "");
  const nlohmann::json summary = nlohmann::json::parse(Slurp(tmp.File("trk/summary.json")));
  EXPECT_EQ(summary["totals"]["steps"], 5);
  EXPECT_EQ(summary["affine_sources"]["walls"], 4);
  EXPECT_EQ(summary["options"]["contacts"]["gap_px"], 1.0);
}

TEST(CliTrack, TracksTheCommittedSample) {
  // samples/experiment_small: 5 steps of the 50-grain sample scene (docs/tracking.md).
  testing::TempDir tmp;
  const Result r = Fringe("track " + std::string(FRINGE_SAMPLES_DIR) +
                          "/experiment_small/experiment.json --out " + tmp.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("steps      5, 250 grain rows, 50 tracks"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("200 matched (0 bridged), 50 new, 0 lost"), std::string::npos) << r.out;
  const auto tracks = ReadCsv(Slurp(tmp.File("tracks.csv")));
  const int id = Column(tracks[0], "grain_id"), source = Column(tracks[0], "source_id");
  for (size_t i = 1; i < tracks.size(); ++i) EXPECT_EQ(tracks[i][id], tracks[i][source]);
}

TEST(CliTrack, TracksRenderedImagesAndConfirmsContacts) {
  testing::TempDir tmp;
  ASSERT_EQ(Fringe("synth sequence --scene " + kSample +
                   " --cycles 1 --amplitude 0.0025 --strain-step 0.0025 --out " + tmp.File("seq"))
                .exit_code,
            0);
  nlohmann::json manifest = nlohmann::json::parse(Slurp(tmp.File("seq/experiment.json")));
  for (int k = 0; k < 2; ++k) {
    const std::string step = "step_0000" + std::to_string(k);
    ASSERT_EQ(Fringe("synth render " + tmp.File("seq/" + step + "/scene.json") + " --out " +
                     tmp.File("seq/" + step + "/img"))
                  .exit_code,
              0);
    nlohmann::json& s = manifest["steps"][k];
    s.erase("grains");
    s["images"] = {{"white", step + "/img/white.tiff"},
                   {"polarized", step + "/img/polarized.tiff"},
                   {"uv", step + "/img/uv.tiff"}};
  }
  manifest["steps"].erase(2);
  testing::Spit(tmp.File("seq/images.json"), manifest.dump(1));
  const Result r = Fringe("track " + tmp.File("seq/images.json") + " --out " + tmp.File("trk"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("steps      2, 100 grain rows, 50 tracks"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("confirmed on G2 over 2 steps"), std::string::npos) << r.out;
  const auto contacts = ReadCsv(Slurp(tmp.File("trk/contacts.csv")));
  const int confirmed = Column(contacts[0], "confirmed");
  int ones = 0;
  for (size_t i = 1; i < contacts.size(); ++i) {
    ASSERT_TRUE(contacts[i][confirmed] == "0" || contacts[i][confirmed] == "1");
    ones += contacts[i][confirmed] == "1";
  }
  // 111 true contacts a step (the sample's packing report); nearly all found and confirmed.
  EXPECT_GT(ones, 2 * 100);
  const auto steps = ReadCsv(Slurp(tmp.File("trk/steps.csv")));
  EXPECT_NE(steps[2][Column(steps[0], "z_confirmed")], "");
}

TEST(CliTrack, FailuresExitNonZeroWithOneLineAndNoOutput) {
  testing::TempDir tmp;
  Result r = Fringe("track " + tmp.File("missing.json") + " --out " + tmp.File("o1"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("missing.json"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.File("o1")));

  testing::Spit(tmp.File("bad.json"),
                R"({"schema": "fringe.experiment/1", "px_per_mm": 9.4, "steps": [
                    {"index": 0, "strain": 0, "direction": 0, "grains": "g.json"}]})");
  r = Fringe("track " + tmp.File("bad.json") + " --out " + tmp.File("o2"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("/steps/0/direction = 0: must be +1 or -1"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.File("o2")));

  // A step whose grains.json is missing, after a good one: nothing is written.
  ASSERT_EQ(Fringe("synth sequence --scene " + kSample +
                   " --cycles 1 --amplitude 0.0025 --strain-step 0.0025 --out " + tmp.File("seq"))
                .exit_code,
            0);
  std::filesystem::remove(tmp.File("seq/step_00002/grains.json"));
  std::filesystem::create_directories(tmp.File("o3"));
  r = Fringe("track " + tmp.File("seq/experiment.json") + " --out " + tmp.File("o3"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("/steps/2"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("step_00002/grains.json"), std::string::npos) << r.err;
  EXPECT_TRUE(std::filesystem::is_empty(tmp.File("o3")));

  // Usage errors exit 2.
  EXPECT_EQ(Fringe("track").exit_code, 2);
  EXPECT_EQ(Fringe("track " + tmp.File("seq/experiment.json")).exit_code, 2);
  EXPECT_EQ(Fringe("track x.json --out o --affine magic").exit_code, 2);
  EXPECT_EQ(Fringe("synth sequence --scene " + kSample + " --out o --cycles 0").exit_code, 2);
  // An impossible parameter is a runtime failure naming the option.
  r = Fringe("synth sequence --scene " + kSample + " --strain-step 0.003 --out " + tmp.File("o4"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("SequenceOptions.strain_step = 0.003"), std::string::npos) << r.err;
  EXPECT_EQ(Fringe("track --help").exit_code, 0);
}

}  // namespace
}  // namespace fringe
