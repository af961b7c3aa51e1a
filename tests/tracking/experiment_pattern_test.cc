// The manifest of a folder of images named by a pattern, with walls per step from a CSV.
#include "tracking/experiment_pattern.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using testing::Spit;

// Expects `f` to throw E with every one of `parts` in its message.
template <typename E, typename F>
void ExpectError(F f, std::initializer_list<std::string> parts) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one mentioning " << *parts.begin();
  } catch (const E& e) {
    for (const std::string& p : parts) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what() << " lacks " << p;
    }
  }
}

TEST(ImagePattern, ParsesAndFormatsTheRigsNames) {
  const ImagePattern p = ParseImagePattern("step_%05d_{white,polarized,uv}.tiff");
  EXPECT_EQ(p.words, (std::vector<std::string>{"white", "polarized", "uv"}));
  EXPECT_EQ(p.Format(42, 0), "step_00042_white.tiff");
  EXPECT_EQ(p.Format(123456, 2), "step_123456_uv.tiff");
  // The word may come before the index, the index may be unpadded, '%%' is a percent sign.
  const ImagePattern q = ParseImagePattern("{pos,pol}/100%%_%d.png");
  EXPECT_EQ(q.Format(7, 1), "pol/100%_7.png");
  std::string digits;
  int role = -1;
  EXPECT_TRUE(q.Match("pol/100%_0123.png", &digits, &role));
  EXPECT_EQ(digits, "0123");
  EXPECT_EQ(role, 1);
  EXPECT_FALSE(q.Match("pol/100%_.png", &digits, &role));
  EXPECT_FALSE(q.Match("xyz/100%_1.png", &digits, &role));
  // Backtracking: the words may share a prefix, the index may be followed by digits literally.
  const ImagePattern r = ParseImagePattern("s%d7_{a,ab}.tif");
  EXPECT_TRUE(r.Match("s1237_ab.tif", &digits, &role));
  EXPECT_EQ(digits, "123");
  EXPECT_EQ(role, 1);
  // No braces: one RGB frame per step.
  EXPECT_TRUE(ParseImagePattern("frame_%04d.png").words.empty());
}

TEST(ImagePattern, RejectsMalformedPatternsNamingTheProblem) {
  const std::pair<const char*, const char*> cases[] = {
      {"", "empty"},
      {"/abs/%d.tiff", "relative"},
      {"step.tiff", "exactly once"},
      {"%d_%d.tiff", "exactly once"},
      {"step_%x.tiff", "%0Nd"},
      {"step_%05d_{white}.tiff", "2 or 3 words"},
      {"step_%05d_{a,b,c,d}.tiff", "2 or 3 words"},
      {"step_%05d_{a,a}.tiff", "repeats 'a'"},
      {"step_%05d_{a,}.tiff", "empty word"},
      {"step_%05d_{a,b.tiff", "without '}'"},
      {"step_%05d_a}.tiff", "without '{'"},
      {"{a,b}_%d_{c,d}.tiff", "at most one"},
      {"step_%012d.tiff", "at most 9"},
  };
  for (const auto& [pattern, what] : cases) {
    ExpectError<std::invalid_argument>([&] { ParseImagePattern(pattern); }, {what});
  }
}

class PatternScanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    images_ = dir_.File("rig");
    fs::create_directories(images_);
    fs::create_directories(dir_.File("out"));
  }
  void Touch(const std::string& name) {
    fs::create_directories(fs::path(images_ + "/" + name).parent_path());
    Spit(images_ + "/" + name, "x");
  }
  PatternScanOptions Options(const std::string& pattern, const std::string& csv) {
    Spit(dir_.File("walls.csv"), csv);
    PatternScanOptions o;
    o.folder = images_;
    o.pattern = pattern;
    o.steps_csv = dir_.File("walls.csv");
    o.px_per_mm = 6.5;
    o.manifest_dir = dir_.File("out");
    return o;
  }
  testing::TempDir dir_;
  std::string images_;
};

TEST_F(PatternScanTest, BuildsTheManifestWithStrainsFromTheWalls) {
  for (int step : {0, 1, 2, 3}) {
    for (const char* role : {"white", "polarized", "uv"}) {
      if (step == 2 && std::string(role) == "uv") continue;  // one missing image
      char name[64];
      std::snprintf(name, sizeof name, "step_%05d_%s.tiff", step, role);
      Touch(name);
    }
  }
  Touch("step_3_white.tiff");  // matches but for the index's format: left out, with a warning
  Touch("notes.txt");
  // Walls of a pure shear: x extends by e^0.01 per step for two steps, then back.
  const double lx0 = 700, ly0 = 500;
  std::string csv = "step,x_left,x_right,y_top,y_bottom\n";
  const double gammas[] = {0.0, 0.01, 0.02, 0.01};
  for (int k = 0; k < 4; ++k) {
    const double lx = lx0 * std::exp(gammas[k]), ly = ly0 * std::exp(-gammas[k]);
    csv += std::to_string(k) + "," + std::to_string(400 - lx / 2) + "," +
           std::to_string(400 + lx / 2) + "," + std::to_string(300 - ly / 2) + "," +
           std::to_string(300 + ly / 2) + "\n";
  }
  const PatternScan scan =
      ExperimentFromPattern(Options("step_%05d_{white,polarized,uv}.tiff", csv));
  EXPECT_EQ(scan.files_matched, 11);
  const Experiment& e = scan.experiment;
  ASSERT_EQ(e.steps.size(), 4u);
  EXPECT_EQ(e.px_per_mm, 6.5);
  const int directions[] = {1, 1, 1, -1};
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(e.steps[k].index, k);
    EXPECT_NEAR(e.steps[k].strain, gammas[k], 1e-8) << k;
    EXPECT_EQ(e.steps[k].direction, directions[k]) << k;
    EXPECT_EQ(e.steps[k].reversal, k == 3) << k;
    ASSERT_TRUE(e.steps[k].walls);
    ASSERT_TRUE(e.steps[k].images);
  }
  // Paths relative to the manifest's folder; the missing image is listed (process fails it).
  EXPECT_EQ(e.steps[1].images->white, "../rig/step_00001_white.tiff");
  EXPECT_EQ(e.steps[2].images->uv, "../rig/step_00002_uv.tiff");
  EXPECT_TRUE(fs::exists(ResolveExperimentPath(e, e.steps[1].images->white)));
  EXPECT_FALSE(fs::exists(ResolveExperimentPath(e, e.steps[2].images->uv)));
  std::string all;
  for (const std::string& w : scan.warnings) all += w + "\n";
  EXPECT_NE(all.find("step 2: no uv image"), std::string::npos) << all;
  EXPECT_NE(all.find("step_3_white.tiff"), std::string::npos) << all;
  // The manifest round-trips through the strict reader.
  const Experiment back = ExperimentFromJson(ExperimentToJson(e), "scan", e.base_dir);
  EXPECT_EQ(ExperimentToJson(back), ExperimentToJson(e));
}

TEST_F(PatternScanTest, StrainAndDirectionColumnsAndSubfolders) {
  for (int step : {5, 6, 7}) {
    Touch("run/" + std::to_string(step) + "/pos.png");
    Touch("run/" + std::to_string(step) + "/pol.png");
  }
  // Given strains; direction given on the zero-change step only.
  const PatternScan scan = ExperimentFromPattern(
      Options("run/%d/{pos,pol}.png", "step,strain,direction\n5,0,\n6,-0.002,\n7,-0.002,1\n"));
  const Experiment& e = scan.experiment;
  ASSERT_EQ(e.steps.size(), 3u);
  EXPECT_EQ(e.steps[0].direction, -1);  // the sign of the first change
  EXPECT_EQ(e.steps[1].direction, -1);
  EXPECT_EQ(e.steps[2].direction, 1);
  EXPECT_TRUE(e.steps[2].reversal);
  EXPECT_FALSE(e.steps[0].walls);
  EXPECT_EQ(e.steps[1].images->polarized, "../rig/run/6/pol.png");
  EXPECT_TRUE(e.steps[1].images->uv.empty());
}

TEST_F(PatternScanTest, OneRgbFramePerStep) {
  Touch("frame_0000.png");
  Touch("frame_0001.png");
  const PatternScan scan =
      ExperimentFromPattern(Options("frame_%04d.png", "step,strain\n0,0\n1,0.001\n"));
  const Experiment& e = scan.experiment;
  ASSERT_EQ(e.steps.size(), 2u);
  EXPECT_EQ(e.steps[1].images->white, "../rig/frame_0001.png:red");
  EXPECT_EQ(e.steps[1].images->polarized, "../rig/frame_0001.png:green");
}

TEST_F(PatternScanTest, ErrorsNameTheFileTheLineAndTheColumn) {
  Touch("s_0_w.tif");
  Touch("s_1_w.tif");
  Touch("s_9_w.tif");
  const std::string pattern = "s_%d_{w,p}.tif";
  // An image whose step the CSV lacks.
  ExpectError<std::runtime_error>(
      [&] { ExperimentFromPattern(Options(pattern, "step,strain\n0,0\n1,0.001\n")); },
      {"s_9_w.tif", "walls.csv", "no row for step 9"});
  Touch("s_2_w.tif");
  fs::remove(images_ + "/s_9_w.tif");
  const std::pair<std::string, std::vector<std::string>> cases[] = {
      {"step,strain\n0,0\n1,0.001\n1,0.002\n", {"line 4", "'step'", "greater than"}},
      {"step,strain\n0,0\n1,x\n2,0\n", {"line 3", "'strain'", "'x'"}},
      {"step,strain,direction\n0,0,1\n1,0.001,2\n2,0,\n", {"line 3", "'direction'", "+1 or -1"}},
      {"step,x_left,x_right,y_top,y_bottom\n0,10,5,0,9\n1,0,9,0,9\n2,0,9,0,9\n",
       {"line 2", "'x_right'", "greater than x_left"}},
      {"step,x_left,x_right\n0,0,9\n", {"2 of the four", "x_left, x_right, y_top, y_bottom"}},
      {"step,z\n0,1\n", {"'strain' column or the wall columns"}},
      {"step,strain\n", {"no steps"}},
      {"step,strain,direction\n0,0,1\n1,0.001,-1\n2,0,-1\n", {"walls.csv", "direction"}},
  };
  for (const auto& [csv, parts] : cases) {
    SCOPED_TRACE(csv);
    try {
      ExperimentFromPattern(Options(pattern, csv));
      ADD_FAILURE() << "accepted";
    } catch (const std::runtime_error& e) {
      for (const std::string& p : parts) {
        EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what() << " lacks " << p;
      }
    }
  }
  // Nothing matches, a folder that is not there, a bad scale.
  ExpectError<std::runtime_error>(
      [&] { ExperimentFromPattern(Options("x_%d_{w,p}.tif", "step,strain\n0,0\n")); },
      {"no file in", "x_0_w.tif"});
  PatternScanOptions o = Options(pattern, "step,strain\n0,0\n");
  o.folder = dir_.File("nowhere");
  ExpectError<std::runtime_error>([&] { ExperimentFromPattern(o); }, {"nowhere", "not a folder"});
  o = Options(pattern, "step,strain\n0,0\n");
  o.px_per_mm = 0;
  ExpectError<std::invalid_argument>([&] { ExperimentFromPattern(o); }, {"px_per_mm", "> 0"});
}

}  // namespace
}  // namespace fringe
