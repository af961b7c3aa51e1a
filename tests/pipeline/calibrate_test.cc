// The calibration run through the library: pairs on a known line give its slope back, with the
// files and the report written; rendered disks of two diameters (a stand-in renderer with a
// known P(G2) per diameter) give one class per diameter at the disks' radius, each report
// labelled; bad options refused naming the field.
#include "pipeline/calibrate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using testing::Spit;

// Exact points on a line: the least-squares slope is exact to rounding.
constexpr double kSlopeRelTol = 1e-9;

TEST(Calibrate, PairsOnALineGiveItsSlope) {
  testing::TempDir tmp;
  constexpr double kSlope = 250.0;  // P = 250 G2 (N/m per G2 unit)
  std::string pairs = "g2,pressure\n";
  for (int i = 1; i <= 12; ++i) {
    pairs += std::to_string(0.002 * i) + "," + std::to_string(kSlope * 0.002 * i) + "\n";
  }
  Spit(tmp.File("pairs.csv"), pairs);
  CalibrateOptions o;
  o.source = CalibrationSource::kPairs;
  o.input = tmp.File("pairs.csv");
  o.pairs_g2_operator = GradientOperator::kSobel;
  o.fit.model = CalibrationModel::kLinear;
  o.out = tmp.File("cal.json");
  o.points = tmp.File("points.csv");
  o.report = tmp.File("report.svg");
  int curves = 0;
  const CalibrateSummary s =
      CalibrateFromFiles(o, {}, [&](const CalibrationCurveData& curve, const Calibration& cal) {
        ++curves;
        EXPECT_EQ(curve.points.size(), 12u);
        EXPECT_TRUE(curve.label.empty());
        EXPECT_EQ(cal.g2_operator, GradientOperator::kSobel);
      });
  EXPECT_EQ(curves, 1);
  ASSERT_EQ(s.curves.size(), 1u);
  ASSERT_GE(s.result.parameters.size(), 1u);
  const double slope = s.result.parameters[0].value;
  EXPECT_NEAR(slope, kSlope, kSlopeRelTol * kSlope);
  EXPECT_NEAR(*s.result.Predict(0.01).pressure, kSlope * 0.01, 1e-6);
  EXPECT_EQ(s.reports, std::vector<std::string>{o.report});
  for (const std::string& path : {o.out, o.points, o.report}) {
    EXPECT_TRUE(fs::exists(path)) << path;
  }
  // The written calibration is the one returned.
  const Calibration read = CalibrationFromJson(nlohmann::json::parse(testing::Slurp(o.out)), o.out);
  EXPECT_EQ(read.parameters[0].value, slope);
}

TEST(Calibrate, RenderedDisksOfTwoDiametersGiveAClassEach) {
  testing::TempDir tmp;
  Spit(tmp.File("optics.json"), R"({"px_per_mm": 10, "diameters_mm": [8, 12.5]})");
  // A stand-in for the renderer: P = k G2 with k = 100 D (D in mm), exact.
  const SyntheticPointsRenderer render = [](const CalibrationOptics& optics, const G2Options&,
                                            int* saturated) {
    *saturated = 0;
    std::vector<CalibrationPoint> points;
    for (int i = 1; i <= 10; ++i) {
      CalibrationPoint p;
      p.g2 = 0.001 * i;
      p.pressure = 100.0 * optics.diameter_mm * p.g2;
      points.push_back(p);
    }
    return points;
  };
  CalibrateOptions o;
  o.source = CalibrationSource::kSynthetic;
  o.input = tmp.File("optics.json");
  o.fit.model = CalibrationModel::kLinear;
  o.out = tmp.File("cal.json");
  o.report = tmp.File("report.png");
  std::vector<std::string> labels;
  const CalibrateSummary s =
      CalibrateFromFiles(o, render, [&](const CalibrationCurveData& curve, const Calibration&) {
        labels.push_back(curve.label);
      });
  EXPECT_EQ(labels, (std::vector<std::string>{"d8", "d12.5"}));
  ASSERT_EQ(s.curves.size(), 2u);
  ASSERT_EQ(s.result.classes.size(), 2u);
  const double diameters[] = {8.0, 12.5};
  for (size_t k = 0; k < 2; ++k) {
    const Calibration& c = s.curves[k];
    EXPECT_DOUBLE_EQ(*c.radius_px, 0.5 * diameters[k] * 10.0);  // half the diameter at 10 px/mm
    EXPECT_NEAR(c.parameters[0].value, 100.0 * diameters[k], kSlopeRelTol * 100.0 * diameters[k]);
    EXPECT_EQ(c.g2_operator, o.detect.g2.gradient_operator);
  }
  EXPECT_EQ(s.reports,
            (std::vector<std::string>{tmp.File("report_d8.png"), tmp.File("report_d12.5.png")}));
  for (const std::string& path : s.reports) EXPECT_TRUE(fs::exists(path)) << path;
  // Without a renderer the rendered source is refused.
  EXPECT_THROW(CalibrateFromFiles(o, {}), std::invalid_argument);
}

TEST(Calibrate, CheckNamesTheField) {
  CalibrateOptions good;
  good.input = "pairs.csv";
  good.out = "cal.json";
  EXPECT_NO_THROW(good.Check());
  using Case = testing::OptionsCheckCase<CalibrateOptions>;
  for (const Case& c : std::vector<Case>{
           {"no input", [](CalibrateOptions& o) { o.input.clear(); }, "input"},
           {"no output", [](CalibrateOptions& o) { o.out.clear(); }, "out"},
           {"report as jpeg", [](CalibrateOptions& o) { o.report = "r.jpg"; }, "report"},
           {"operator of images",
            [](CalibrateOptions& o) {
              o.source = CalibrationSource::kImages;
              o.pairs_g2_operator = GradientOperator::kSobel;
            },
            "pairs_g2_operator"},
       }) {
    CalibrateOptions o = good;
    c.mutate(o);
    testing::ExpectCheckNamesField(o, "CalibrateOptions", c);
  }
  EXPECT_EQ(CalibrationSourceFromString(ToString(CalibrationSource::kImages)),
            CalibrationSource::kImages);
  EXPECT_THROW(CalibrationSourceFromString("photos"), std::invalid_argument);
}

}  // namespace
}  // namespace fringe
