// A whole step against the renderer's truth: a rendered packing with blur
// 1 px and Gaussian noise 0.02 on every image.
#include "imaging/step_detector.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/renderer.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
// The rig's accuracy bounds.
constexpr double kCentreRmsTolPx = 0.1;
constexpr double kThetaRmsTolDeg = 0.5;
constexpr double kG2RelTol = 0.02;
constexpr double kG2AbsTol = 2e-5;

struct Rendered {
  Scene scene;
  StepImages noisy;
  cv::Mat clean_polarized;  // blur only: the reference for G2
};

Rendered RenderPacking(int grains, int width, int height, uint64_t seed) {
  PackingOptions p;
  p.grains = grains;
  p.width_px = width;
  p.height_px = height;
  p.seed = seed;
  Rendered r;
  r.scene = MakePacking(p).scene;
  r.scene.effects = {BlurThenNoise(1.0, 0.02, seed)[0]};  // the blur alone
  r.clean_polarized = RenderScene(r.scene).polarized;
  r.scene.effects = BlurThenNoise(1.0, 0.02, seed);
  const RenderedScene noisy = RenderScene(r.scene);
  r.noisy = {noisy.white, noisy.polarized, noisy.uv};
  return r;
}

double AngleErrorDeg(double a, double b) {
  double d = std::fmod(std::abs(a - b), kPi);
  return std::min(d, kPi - d) * 180.0 / kPi;
}

TEST(DetectStep, MeetsTheAccuracyBoundsOnARenderedPacking) {
  const Rendered r = RenderPacking(80, 1500, 1000, 11);
  const StepResult step = DetectStep(r.noisy, StepOptions{});
  ASSERT_EQ(step.class_radii_px.size(), 2u);
  // The noiseless G2 with the same circles and mask, without noise correction.
  StepOptions clean_options;
  clean_options.g2.noise_correction = false;
  const StepResult clean =
      DetectStep({cv::Mat(), r.clean_polarized, cv::Mat()}, clean_options, &step.grains);

  int missed = 0, wrong_class = 0, g2_bad = 0, theta_n = 0;
  double centre_ss = 0, theta_ss = 0, worst_g2 = 0;
  std::vector<bool> used(step.grains.size(), false);
  const double split = 0.5 * (step.class_radii_px[0] + step.class_radii_px[1]);
  for (const Grain& g : r.scene.grains) {
    double best_d = 0.0;
    const int best = testing::NearestIndex(step.grains, g.x_px, g.y_px, 0.5 * g.radius_px, &best_d);
    if (best < 0) {
      ++missed;
      continue;
    }
    used[best] = true;
    const GrainRecord& f = step.grains[best];
    wrong_class += f.size_class != (g.radius_px > split ? 1 : 0);
    centre_ss += best_d * best_d;
    if (f.theta_rad && !f.bar_clipped) {
      theta_ss += std::pow(AngleErrorDeg(*f.theta_rad, g.theta_rad), 2);
      ++theta_n;
    }
    ASSERT_TRUE(f.g2 && clean.grains[best].g2);
    const double ref = *clean.grains[best].g2, err = std::abs(*f.g2 - ref);
    worst_g2 = std::max(worst_g2, err / std::max(ref, kG2AbsTol / kG2RelTol));
    g2_bad += err > std::max(kG2RelTol * ref, kG2AbsTol);
  }
  int invented = 0;
  for (bool u : used) invented += !u;
  const double centre_rms = std::sqrt(centre_ss / r.scene.grains.size());
  const double theta_rms = std::sqrt(theta_ss / std::max(1, theta_n));
  std::printf(
      "%zu grains: missed %d, invented %d, wrong class %d, centre rms %.4f px, theta rms "
      "%.3f deg over %d, G2 worst %.4f of max(ref, 1e-3), %d out of bounds; noise sigma "
      "%.4f\n",
      r.scene.grains.size(), missed, invented, wrong_class, centre_rms, theta_rms, theta_n,
      worst_g2, g2_bad, step.g2_summary ? step.g2_summary->noise_sigma : -1.0);
  EXPECT_EQ(missed, 0);
  EXPECT_EQ(invented, 0);
  EXPECT_EQ(wrong_class, 0);
  EXPECT_LE(centre_rms, kCentreRmsTolPx);
  EXPECT_GE(theta_n, static_cast<int>(r.scene.grains.size()) - 5);
  EXPECT_LE(theta_rms, kThetaRmsTolDeg);
  EXPECT_EQ(g2_bad, 0);
}

TEST(DetectStep, ZeroContrastImageWarnsAndFindsNothing) {
  const cv::Mat flat(300, 400, CV_8UC3, cv::Scalar(120, 130, 140));
  const StepResult r = DetectStep({flat, cv::Mat(), cv::Mat()}, StepOptions{});
  EXPECT_TRUE(r.grains.empty());
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings[0].find("no contrast"), std::string::npos) << r.warnings[0];
}

TEST(DetectStep, TinyAndEmptyImages) {
  const cv::Mat one(1, 1, CV_8UC1, cv::Scalar(7));
  EXPECT_TRUE(DetectStep({one, cv::Mat(), cv::Mat()}, StepOptions{}).grains.empty());
  EXPECT_THROW(DetectStep({cv::Mat(), cv::Mat(), cv::Mat()}, StepOptions{}), std::invalid_argument);
  EXPECT_THROW(FindGrains(cv::Mat(), DetectOptions{}), std::invalid_argument);
}

TEST(DetectStep, ImagesOfDifferentSizesAreAnError) {
  const cv::Mat a(100, 120, CV_8UC1, cv::Scalar(0)), b(100, 121, CV_8UC1, cv::Scalar(0));
  try {
    DetectStep({a, b, cv::Mat()}, StepOptions{});
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("120 x 100 px and 121 x 100 px"), std::string::npos)
        << e.what();
  }
}

TEST(DetectStep, GrainTableRoundTripsThroughJsonAndCsv) {
  const Rendered r = RenderPacking(20, 800, 600, 3);
  StepResult step = DetectStep(r.noisy, StepOptions{});
  ASSERT_GT(step.grains.size(), 3u);
  step.grains[3].pressure = 12.5;  // as a calibration would add
  step.grains[3].pressure_sigma = 0.5;
  step.grains[3].energy = 156.25;
  step.grains[2].out_of_range = true;
  const nlohmann::json j = GrainsToJson(step, StepOptions{}, {{"white", "w.tiff"}});
  EXPECT_EQ(j["schema"], "fringe.grains/1");
  const std::vector<GrainRecord> back = GrainsFromJson(j, "grains.json");
  ASSERT_EQ(back.size(), step.grains.size());
  for (size_t i = 0; i < back.size(); ++i) {
    EXPECT_DOUBLE_EQ(back[i].x_px, step.grains[i].x_px);
    EXPECT_EQ(back[i].g2, step.grains[i].g2);
    EXPECT_EQ(back[i].theta_rad, step.grains[i].theta_rad);
    EXPECT_EQ(back[i].Flags(), step.grains[i].Flags());
  }
  EXPECT_EQ(back[3].pressure, 12.5);
  EXPECT_EQ(back[3].energy, 156.25);
  EXPECT_TRUE(back[2].out_of_range);
  EXPECT_DOUBLE_EQ(j["grains"][3]["g4"].get<double>(), *step.grains[3].g2 * *step.grains[3].g2);
  // Given positions keep their geometry only: measurements are made afresh.
  const StepResult again = DetectStep({cv::Mat(), cv::Mat(), cv::Mat()}, StepOptions{}, &back);
  EXPECT_FALSE(again.grains[3].g2.has_value());
  EXPECT_FALSE(again.grains[3].pressure.has_value());
  EXPECT_FALSE(again.grains[2].out_of_range);
  nlohmann::json bad_flag = j;
  bad_flag["grains"][1]["flags"] = {"edge", "sparkly"};
  EXPECT_THROW(GrainsFromJson(bad_flag, "grains.json"), std::runtime_error);
  const std::string csv = GrainsToCsv(step.grains);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "id,x,y,radius,size_class,g2,g2_sum,g2_pixels,g4,theta,theta_confidence,pressure,"
            "pressure_sigma,energy,flags");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), static_cast<long>(step.grains.size()) + 1);
  // Unmeasured fields are absent, never 0.
  const StepResult only_centres = DetectStep({r.noisy.white, cv::Mat(), cv::Mat()}, StepOptions{});
  const nlohmann::json g = GrainsToJson(only_centres, StepOptions{}, {})["grains"][0];
  EXPECT_FALSE(g.contains("g2"));
  EXPECT_FALSE(g.contains("theta"));
}

// grains.json names the operator that made its G^2 (a calibration belongs to its operator);
// a file from before "g2_operator" names it through its options; without G^2 measured there is
// no "g2_operator".
// Found by running hand-made inputs through fuzz_grains (fuzz/regressions.md): a g2_pixels of
// 1e300 was cast to int64_t (undefined: UBSan float-cast-overflow), and a schema that is not a
// string escaped as nlohmann's type_error, naming no file.
TEST(DetectStep, GrainsJsonHugePixelCountAndNonStringSchemaAreClearErrors) {
  const auto message = [](const std::string& text) {
    try {
      GrainsFromJson(nlohmann::json::parse(text), "grains.json");
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(message("{\"schema\": \"fringe.grains/1\", \"grains\": [{\"id\": 0, \"x\": 0, "
                    "\"y\": 0, \"radius\": 1, \"g2_pixels\": 1e300}]}"),
            "grains.json: /grains/0/g2_pixels = 1e+300: must be in [0, 9.007199255e+15]");
  EXPECT_EQ(message("{\"schema\": 5, \"grains\": []}"),
            "grains.json: /schema = 5: expected \"fringe.grains/1\"");
}

TEST(DetectStep, GrainsJsonNamesTheG2Operator) {
  StepResult step;
  step.g2_summary = G2Summary{};
  StepOptions options;
  options.g2.gradient_operator = GradientOperator::kScharr;
  nlohmann::json j = GrainsToJson(step, options, {});
  EXPECT_EQ(j["g2_operator"], "scharr");
  EXPECT_EQ(G2OperatorFromGrainsJson(j, "grains.json"), GradientOperator::kScharr);
  j.erase("g2_operator");
  EXPECT_EQ(G2OperatorFromGrainsJson(j, "grains.json"), GradientOperator::kScharr);
  j.erase("options");
  EXPECT_EQ(G2OperatorFromGrainsJson(j, "grains.json"), std::nullopt);
  j["g2_operator"] = "prewitt";
  try {
    G2OperatorFromGrainsJson(j, "grains.json");
    ADD_FAILURE() << "accepted prewitt";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("grains.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/g2_operator"), std::string::npos) << e.what();
  }
  step.g2_summary.reset();
  EXPECT_FALSE(GrainsToJson(step, options, {}).contains("g2_operator"));
}

TEST(DetectStep, OptionsRoundTripAndRejectUnknownKeys) {
  StepOptions o;
  o.centres.radii_px = {40, 50};
  o.g2.rim_pad_px = 3;
  const nlohmann::json j = StepOptionsToJson(o);
  EXPECT_EQ(StepOptionsToJson(StepOptionsFromJson(j, "c.json")), j);
  nlohmann::json bad = j;
  bad["radius_px"] = 3;
  EXPECT_THROW(StepOptionsFromJson(bad, "c.json"), std::runtime_error);
  bad = j;
  bad["radii_px"] = {50, 40};
  try {
    StepOptionsFromJson(bad, "c.json");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("DetectOptions.radii_px = [50, 40]: must be ascending"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace fringe
