// `fringe calibrate` and `fringe detect --calibration` as a user runs them: the three ways in,
// the file they write, and clear failures that leave no output behind.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "imaging/image_io.h"
#include "imaging/synthetic/renderer.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

using testing::Slurp;
using testing::Spit;

testing::CommandResult Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

std::string LinearPairs() {
  std::string csv = "g2,pressure\n";
  for (int i = 1; i <= 12; ++i) {
    const double g = 0.002 * i;
    csv +=
        std::to_string(g) + "," + std::to_string(250.0 * g * (1.0 + 0.01 * ((i % 3) - 1))) + "\n";
  }
  return csv;
}

TEST(CalibrateCli, PairsToCalibrationJson) {
  testing::TempDir tmp;
  Spit(tmp.File("pairs.csv"), LinearPairs());
  const auto r = Fringe("calibrate --pairs " + tmp.File("pairs.csv") + " --model linear --out " +
                        tmp.File("cal.json") + " --points " + tmp.File("points.csv") +
                        " --report " + tmp.File("report.png"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const cv::Mat report = ReadImage(tmp.File("report.png"));
  EXPECT_EQ(report.cols, 1100);
  EXPECT_EQ(report.rows, 900);
  const auto svg = Fringe("calibrate --pairs " + tmp.File("pairs.csv") + " --out " +
                          tmp.File("cal2.json") + " --report " + tmp.File("report.svg"));
  ASSERT_EQ(svg.exit_code, 0) << svg.err;
  const std::string svg_text = Slurp(tmp.File("report.svg"));
  EXPECT_NE(svg_text.find("<svg"), std::string::npos);
  EXPECT_NE(svg_text.find("</svg>"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(Slurp(tmp.File("cal.json")));
  EXPECT_EQ(j["schema"], "fringe.calibration/1");
  EXPECT_EQ(j["model"], "linear");
  EXPECT_NEAR(j["parameters"][0]["value"].get<double>(), 250.0, 2.0);
  EXPECT_EQ(j["parameters"][0]["ci"].size(), 2u);
  EXPECT_EQ(j["parameters"][0]["bootstrap_ci"].size(), 2u);
  EXPECT_EQ(j["data"]["source"], "pairs");
  EXPECT_EQ(j["options"]["model"], "linear");
  EXPECT_TRUE(j.contains("valid_range"));
  EXPECT_NE(Slurp(tmp.File("points.csv")).find("g2,pressure,sigma,source"), std::string::npos);
}

TEST(CalibrateCli, BadInputFailsNamingTheRowAndWritesNothing) {
  testing::TempDir tmp;
  Spit(tmp.File("pairs.csv"), "g2,pressure\n0.1,10\n0.2,nan\n0.3,30\n");
  auto r = Fringe("calibrate --pairs " + tmp.File("pairs.csv") + " --out " + tmp.File("cal.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("pairs.csv: line 3, column 'pressure' = 'nan'"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.File("cal.json")));
  Spit(tmp.File("two.csv"), "g2,pressure\n0.1,10\n0.2,20\n");
  r = Fringe("calibrate --pairs " + tmp.File("two.csv") + " --out " + tmp.File("cal.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("at least 3"), std::string::npos) << r.err;
  r = Fringe("calibrate --pairs " + tmp.File("missing.csv") + " --out " + tmp.File("cal.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("missing.csv"), std::string::npos) << r.err;
  Spit(tmp.File("optics.json"), R"({"px_per_mm": 0.1})");
  r = Fringe("calibrate --synthetic " + tmp.File("optics.json") + " --out " + tmp.File("cal.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("px_per_mm = 0.1: must be in [0.5, 200]"), std::string::npos) << r.err;
  r = Fringe("calibrate --out " + tmp.File("cal.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("exactly one of --pairs, --images, --synthetic"), std::string::npos);
  Spit(tmp.File("good.csv"), "g2,pressure\n0.1,10\n0.2,20\n0.3,30\n");
  r = Fringe("calibrate --pairs " + tmp.File("good.csv") + " --out " + tmp.File("cal.json") +
             " --report " + tmp.File("report.pdf"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("report.pdf: must end in .png or .svg"), std::string::npos) << r.err;
  Spit(tmp.File("optics.json"), R"({"px_per_mm": 3, "contacts": 1})");
  r = Fringe("calibrate --synthetic " + tmp.File("optics.json") + " --out " + tmp.File("cal.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("contacts"), std::string::npos) << r.err;
  Spit(tmp.File("optics.json"), R"({"px_per_mm": 3, "diameters_mm": [12.7, -1]})");
  r = Fringe("calibrate --synthetic " + tmp.File("optics.json") + " --out " + tmp.File("cal.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("diameters_mm"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.File("cal.json")));
}

// optics.json with two diameters and 3-contact disks: one curve per diameter (classes, with their
// radii), one report per curve, each named by its diameter.
TEST(CalibrateCli, SyntheticOpticsOneCurvePerDiameter) {
  testing::TempDir tmp;
  Spit(tmp.File("optics.json"), R"({"px_per_mm": 3, "diameters_mm": [12.7, 15.875],
    "contacts": 3, "forces": 8, "force_min_N": 0.5, "force_max_N": 6})");
  const auto r = Fringe("calibrate --synthetic " + tmp.File("optics.json") + " --bootstrap 0 " +
                        "--out " + tmp.File("cal.json") + " --report " + tmp.File("r.png"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("class      12.7 mm: radius 19.05 px"), std::string::npos) << r.out;
  const nlohmann::json j = nlohmann::json::parse(Slurp(tmp.File("cal.json")));
  ASSERT_EQ(j["classes"].size(), 2u);
  EXPECT_NEAR(j["classes"][0]["radius_px"].get<double>(), 19.05, 1e-9);
  EXPECT_NEAR(j["classes"][1]["radius_px"].get<double>(), 23.8125, 1e-9);
  EXPECT_EQ(j["classes"][1]["data"]["optics"]["contacts"], 3);
  EXPECT_TRUE(std::filesystem::exists(tmp.File("r_d12.7.png")));
  EXPECT_TRUE(std::filesystem::exists(tmp.File("r_d15.875.png")));
  EXPECT_FALSE(std::filesystem::exists(tmp.File("r.png")));
}

TEST(CalibrateCli, SyntheticOpticsFindSaturation) {
  testing::TempDir tmp;
  // 3 px/mm: G2 peaks near 10 N; loads up to the automatic maximum go far past it.
  Spit(tmp.File("optics.json"), R"({"px_per_mm": 3, "forces": 14, "force_min_N": 0.5})");
  const auto r = Fringe("calibrate --synthetic " + tmp.File("optics.json") +
                        " --bootstrap 50 --out " + tmp.File("cal.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(Slurp(tmp.File("cal.json")));
  EXPECT_TRUE(j["saturation_detected"].get<bool>());
  EXPECT_GT(j["fit"]["points_excluded"].get<int>(), 0);
  EXPECT_EQ(j["data"]["source"], "synthetic");
  EXPECT_EQ(j["data"]["optics"]["px_per_mm"], 3.0);
  EXPECT_EQ(j["model_scores"].size(), 4u);
}

// Images with known loads: the disks are rendered here, the loads written into calib.json, and
// the calibration then gives `fringe detect --calibration` the pressures of other disks.
TEST(CalibrateCli, ImagesThenDetectWithCalibration) {
  testing::TempDir tmp;
  constexpr double kPxPerMm = 3.0;
  constexpr double kRadiusPx = 23.8;
  nlohmann::json set = {{"schema", "fringe.calibration_images/1"},
                        {"px_per_mm", kPxPerMm},
                        {"images", nlohmann::json::array()}};
  RenderOptions ro;
  ro.white = ro.uv = false;
  int k = 0;
  for (double force : {1.0, 1.5, 2.2, 3.3, 5.0, 7.0}) {
    Scene s = BrazilianDiskScene(force, kRadiusPx, 64, kPxPerMm);
    s.polarized->bit_depth = 16;
    const std::string name = "disk" + std::to_string(k++) + ".tiff";
    WriteImage(tmp.File(name), RenderScene(s, ro).polarized);
    set["images"].push_back(
        {{"polarized", name},
         {"grains", {{{"x", 31.5}, {"y", 31.5}, {"radius", kRadiusPx}, {"force_N", force}}}}});
  }
  Spit(tmp.File("calib.json"), set.dump());
  auto r = Fringe("calibrate --images " + tmp.File("calib.json") + " --model power --out " +
                  tmp.File("cal.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // A disk at 4 N that the calibration never saw, measured by fringe detect at given positions.
  Scene s = BrazilianDiskScene(4.0, kRadiusPx, 64, kPxPerMm);
  s.polarized->bit_depth = 16;
  WriteImage(tmp.File("test.tiff"), RenderScene(s, ro).polarized);
  Spit(tmp.File("positions.json"),
       nlohmann::json({{"schema", "fringe.grains/1"},
                       {"grains", {{{"id", 0}, {"x", 31.5}, {"y", 31.5}, {"radius", kRadiusPx}}}}})
           .dump());
  r = Fringe("detect --polarized " + tmp.File("test.tiff") + " --positions " +
             tmp.File("positions.json") + " --calibration " + tmp.File("cal.json") + " --out " +
             tmp.File("grains.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json g = nlohmann::json::parse(Slurp(tmp.File("grains.json")))["grains"][0];
  const double truth = 4.0 / (3.14159265358979 * kRadiusPx / kPxPerMm * 1e-3);
  ASSERT_TRUE(g.contains("pressure")) << g.dump();
  EXPECT_NEAR(g["pressure"].get<double>(), truth, 0.05 * truth);
  EXPECT_GT(g["pressure_sigma"].get<double>(), 0.0);
  EXPECT_NEAR(g["energy"].get<double>(), std::pow(g["pressure"].get<double>(), 2), 1e-6);
  EXPECT_TRUE(g.contains("g4"));
  // A calibration file that is not one: a clear error, no grains.json.
  Spit(tmp.File("bad.json"), R"({"schema": "fringe.calibration/1", "model": "linear"})");
  r = Fringe("detect --polarized " + tmp.File("test.tiff") + " --positions " +
             tmp.File("positions.json") + " --calibration " + tmp.File("bad.json") + " --out " +
             tmp.File("g2.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.json"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(tmp.File("g2.json")));
}

}  // namespace
}  // namespace fringe
