// The fringe binary as a user meets it: help, version, exit codes (0 ok, 1 runtime failure,
// 2 usage), one clear line on stderr, and no partial output when something fails.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "imaging/image_io.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

using testing::Slurp;

using Result = testing::CommandResult;

Result Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

int Lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

TEST(Cli, HelpAndVersion) {
  Result r = Fringe("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("synth render"), std::string::npos);
  EXPECT_NE(r.out.find("synth packing"), std::string::npos);
  r = Fringe("--version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.out.rfind("fringe ", 0), 0u);
  for (const char* sub : {"synth render --help", "synth packing --help"}) {
    r = Fringe(sub);
    EXPECT_EQ(r.exit_code, 0) << sub;
    EXPECT_NE(r.out.find("--out"), std::string::npos) << sub << ": " << r.out;
  }
  r = Fringe("synth --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("synth render"), std::string::npos) << r.out;
}

TEST(Cli, UsageErrorsExitTwoWithOneLine) {
  for (const char* args : {"", "frobnicate", "synth", "synth paint", "synth render",
                           "synth render scene.json", "synth render a.json --out d --bogus"}) {
    const Result r = Fringe(args);
    EXPECT_EQ(r.exit_code, 2) << args;
    if (std::string(args).empty()) continue;  // bare `fringe` prints the help to stderr
    EXPECT_EQ(Lines(r.err), 1) << args << ": " << r.err;
    EXPECT_NE(r.err.find("usage error"), std::string::npos) << args;
  }
}

TEST(Cli, RuntimeFailuresExitOneNamingTheFile) {
  testing::TempDir tmp;
  const std::string out_dir = tmp.File("out");
  Result r = Fringe("synth render " + tmp.File("missing.json") + " --out " + out_dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(Lines(r.err), 1);
  EXPECT_NE(r.err.find("missing.json: file does not exist"), std::string::npos) << r.err;

  std::ofstream(tmp.File("bad.json")) << "{\"schema\": \"fringe.scene/1\", \"image\": {\n";
  r = Fringe("synth render " + tmp.File("bad.json") + " --out " + out_dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.json:2:"), std::string::npos) << r.err;

  std::ofstream(tmp.File("unknown.json"))
      << R"({"schema": "fringe.scene/1", "image": {"width": 10, "height": 10, "px_per_mm": 1},
             "grains": [{"id": 0, "x": 5, "y": 5, "radius": 3, "colour": 1}]})";
  r = Fringe("synth render " + tmp.File("unknown.json") + " --out " + out_dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown.json: /grains/0/colour: unknown key"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out_dir)) << "a failed run left output behind";
}

TEST(Cli, RendersTheSampleSceneWithTruth) {
  testing::TempDir tmp;
  const std::string sample = std::string(FRINGE_SAMPLES_DIR) + "/scene_small.json";
  const Result r = Fringe("synth render " + sample + " --out " + tmp.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  for (const char* f : {"white.tiff", "polarized.tiff", "uv.tiff", "truth.json"}) {
    EXPECT_TRUE(std::filesystem::exists(tmp.File(f))) << f;
  }
  for (const auto& entry : std::filesystem::directory_iterator(tmp.path())) {
    EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << entry.path();
  }
  const nlohmann::json truth = nlohmann::json::parse(Slurp(tmp.File("truth.json")));
  EXPECT_EQ(truth["schema"], "fringe.truth/1");
  const nlohmann::json scene = nlohmann::json::parse(Slurp(sample));
  ASSERT_EQ(truth["grains"].size(), scene["grains"].size());
  for (const char* key : {"id", "x", "y", "radius", "theta", "pressure_N_per_m", "contacts"}) {
    EXPECT_TRUE(truth["grains"][0].contains(key)) << key;
  }
  const cv::Mat polarized = ReadImage(tmp.File("polarized.tiff"));
  EXPECT_EQ(polarized.cols, scene["image"]["width"].get<int>());
  EXPECT_EQ(polarized.depth(), CV_16U);
  EXPECT_EQ(truth["images"]["polarized"]["file"], "polarized.tiff");
}

TEST(Cli, OnlyRendersTheRequestedSubset) {
  testing::TempDir tmp;
  const std::string sample = std::string(FRINGE_SAMPLES_DIR) + "/scene_small.json";
  const Result r = Fringe("synth render " + sample + " --only uv --out " + tmp.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(tmp.File("uv.tiff")));
  EXPECT_FALSE(std::filesystem::exists(tmp.File("white.tiff")));
  EXPECT_FALSE(std::filesystem::exists(tmp.File("polarized.tiff")));
  EXPECT_EQ(Fringe("synth render " + sample + " --only infrared --out " + tmp.path()).exit_code, 1);
}

TEST(Cli, PackingThenRender) {
  testing::TempDir tmp;
  Result r = Fringe(
      "synth packing --grains 40 --phi 0.8 --seed 3 --width 600 --height 400 "
      "--px-per-mm 3 --out " +
      tmp.File("p.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Fringe("synth render " + tmp.File("p.json") + " --out " + tmp.File("render"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json truth = nlohmann::json::parse(Slurp(tmp.File("render/truth.json")));
  EXPECT_EQ(truth["grains"].size(), 40u);
  r = Fringe("synth packing --grains 40 --phi 1.5 --seed 3 --out " + tmp.File("q.json"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("phi"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.File("q.json")));
}

}  // namespace
}  // namespace fringe

namespace fringe {
namespace {

TEST(CliDetect, MeasuresTheRenderedSample) {
  testing::TempDir tmp;
  const std::string sample = std::string(FRINGE_SAMPLES_DIR) + "/scene_small.json";
  ASSERT_EQ(Fringe("synth render " + sample + " --out " + tmp.path()).exit_code, 0);
  const std::string images = " --white " + tmp.File("white.tiff") + " --polarized " +
                             tmp.File("polarized.tiff") + " --uv " + tmp.File("uv.tiff");
  Result r = Fringe("detect" + images + " --out " + tmp.File("grains.json") + " --csv " +
                    tmp.File("grains.csv") + " --overlay " + tmp.File("overlay.png"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json grains = nlohmann::json::parse(Slurp(tmp.File("grains.json")));
  const nlohmann::json truth = nlohmann::json::parse(Slurp(tmp.File("truth.json")));
  EXPECT_EQ(grains["schema"], "fringe.grains/1");
  EXPECT_EQ(grains["grains"].size(), truth["grains"].size());
  EXPECT_TRUE(grains["grains"][0].contains("g2"));
  EXPECT_TRUE(grains["grains"][0].contains("theta"));
  EXPECT_TRUE(grains.contains("options"));  // every run writes the options it used
  const cv::Mat overlay = ReadImage(tmp.File("overlay.png"));
  EXPECT_EQ(overlay.cols, 800);
  EXPECT_EQ(overlay.channels(), 3);

  // Positions from an earlier table: G2 and theta measured at the same circles.
  r = Fringe("detect --positions " + tmp.File("grains.json") + " --uv " + tmp.File("uv.tiff") +
             " --out " + tmp.File("again.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json again = nlohmann::json::parse(Slurp(tmp.File("again.json")));
  EXPECT_EQ(again["grains"][5]["theta"], grains["grains"][5]["theta"]);
  EXPECT_FALSE(again["grains"][5].contains("g2"));

  // The one-frame protocol: channels of one RGB frame.
  r = Fringe("detect --white " + tmp.File("white.tiff") + ":red --out " + tmp.File("red.json"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST(CliDetect, BadInputsFailCleanly) {
  testing::TempDir tmp;
  cv::Mat a(60, 80, CV_8UC1, cv::Scalar(10)), b(61, 80, CV_8UC1, cv::Scalar(10));
  WriteImage(tmp.File("a.png"), a);
  WriteImage(tmp.File("b.png"), b);
  Result r = Fringe("detect --white " + tmp.File("a.png") + " --polarized " + tmp.File("b.png") +
                    " --out " + tmp.File("g.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("a.png is 80 x 60 px"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("b.png is 80 x 61 px"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.File("g.json")));

  r = Fringe("detect --uv " + tmp.File("a.png") + " --out " + tmp.File("g.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("centres need --white, --polarized or --positions"), std::string::npos)
      << r.err;

  r = Fringe("detect --white " + tmp.File("a.png") + " --radii 60,x --out " + tmp.File("g.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("'x' is not a number"), std::string::npos) << r.err;

  std::ofstream(tmp.File("c.json")) << R"({"radii_px": [75, 60]})";
  r = Fringe("detect --white " + tmp.File("a.png") + " --config " + tmp.File("c.json") + " --out " +
             tmp.File("g.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("c.json: DetectOptions.radii_px = [75, 60]: must be ascending"),
            std::string::npos)
      << r.err;

  r = Fringe("detect --white " + tmp.File("missing.tiff") + " --out " + tmp.File("g.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("missing.tiff"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.File("g.json")));
}

}  // namespace
}  // namespace fringe
