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

struct Result {
  int exit_code = -1;
  std::string out;
  std::string err;
};

Result Fringe(const std::string& args) {
  testing::TempDir tmp;
  const std::string out = tmp.File("out.txt"), err = tmp.File("err.txt");
  const std::string command =
      std::string(FRINGE_BINARY) + " " + args + " >" + out + " 2>" + err + " </dev/null";
  const int status = std::system(command.c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = Slurp(out);
  r.err = Slurp(err);
  return r;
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
