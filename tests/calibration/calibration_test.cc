#include "calibration/calibration.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "calibration/calibration_data.h"
#include "imaging/grain_g2.h"
#include "imaging/synthetic/calibration_scenes.h"
#include "imaging/synthetic/renderer.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

// Pairs P = f(g) + Gaussian noise of `noise` (absolute), g evenly spread over [g_lo, g_hi].
std::vector<CalibrationPoint> NoisyPairs(const std::function<double(double)>& f,
                                         int n,
                                         double g_lo,
                                         double g_hi,
                                         double noise,
                                         std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, noise);
  std::vector<CalibrationPoint> pts;
  for (int i = 0; i < n; ++i) {
    CalibrationPoint p;
    p.g2 = g_lo + (g_hi - g_lo) * i / (n - 1);
    p.pressure = std::max(0.0, f(p.g2) + gauss(rng));
    p.row = "point " + std::to_string(i);
    pts.push_back(p);
  }
  return pts;
}

CalibrationOptions Options(CalibrationModel model, int bootstrap = 0) {
  CalibrationOptions o;
  o.model = model;
  o.bootstrap = bootstrap;
  o.detect_saturation = false;
  return o;
}

bool Covers(const CalibrationParameter& p, double truth) {
  return p.ci_low && *p.ci_low <= truth && truth <= *p.ci_high;
}

// 100 seeded trials of 20 noisy points each: the 95 % intervals must cover the true parameters
// at least 90 times (binomial(100, 0.95) is below 90 with probability 0.3 %).
TEST(Calibration, IntervalsCoverTrueParametersLinearAffinePower) {
  constexpr int kTrials = 100;
  constexpr int kMinCovered = 90;
  int linear = 0, affine_a = 0, affine_b = 0, power_a = 0, power_b = 0, boot = 0;
  for (int t = 0; t < kTrials; ++t) {
    const auto lin = NoisyPairs([](double g) { return 400.0 * g; }, 20, 0.01, 0.1, 1.0, 100 + t);
    const Calibration c1 = FitCalibration(lin, Options(CalibrationModel::kLinear));
    linear += Covers(c1.parameters[0], 400.0);
    const auto aff =
        NoisyPairs([](double g) { return 300.0 * g + 5.0; }, 20, 0.01, 0.1, 1.0, 300 + t);
    const Calibration c2 = FitCalibration(aff, Options(CalibrationModel::kAffine));
    affine_a += Covers(c2.parameters[0], 300.0);
    affine_b += Covers(c2.parameters[1], 5.0);
    const auto pw =
        NoisyPairs([](double g) { return 200.0 * std::sqrt(g); }, 20, 0.01, 0.1, 1.0, 500 + t);
    const Calibration c3 = FitCalibration(pw, Options(CalibrationModel::kPower));
    power_a += Covers(c3.parameters[0], 200.0);
    power_b += Covers(c3.parameters[1], 0.5);
    if (t < 50) {  // bootstrap percentile intervals, 200 resamples
      const Calibration cb = FitCalibration(lin, Options(CalibrationModel::kLinear, 200));
      const auto& p = cb.parameters[0];
      boot += *p.bootstrap_low <= 400.0 && 400.0 <= *p.bootstrap_high;
    }
  }
  std::printf(
      "coverage of %d trials: linear a %d, affine a %d b %d, power a %d b %d; "
      "bootstrap (50 trials) %d\n",
      kTrials, linear, affine_a, affine_b, power_a, power_b, boot);
  EXPECT_GE(linear, kMinCovered);
  EXPECT_GE(affine_a, kMinCovered);
  EXPECT_GE(affine_b, kMinCovered);
  EXPECT_GE(power_a, kMinCovered);
  EXPECT_GE(power_b, kMinCovered);
  // Percentile bootstrap undercovers a little at n = 20 (its width uses (n-1)/n of the
  // variance and no t quantile): at least 43 of 50 (86 %).
  EXPECT_GE(boot, 43);
}

TEST(Calibration, GivenSigmasSetTheCovariance) {
  // With sigma on every row the covariance is absolute: the standard error of a through-origin
  // slope is 1 / sqrt(sum g^2 / sigma^2), independent of the residuals.
  auto pts = NoisyPairs([](double g) { return 100.0 * g; }, 10, 1.0, 10.0, 0.5, 7);
  double sum = 0;
  for (auto& p : pts) {
    p.sigma = 0.5;
    sum += p.g2 * p.g2 / 0.25;
  }
  const Calibration c = FitCalibration(pts, Options(CalibrationModel::kLinear));
  EXPECT_NEAR(*c.parameters[0].standard_error, 1.0 / std::sqrt(sum), 1e-12);
}

TEST(Calibration, PredictionsDoNotChangeWhenUnitsAreRescaled) {
  const auto base =
      NoisyPairs([](double g) { return 50.0 * std::pow(g, 0.7) + 2.0; }, 30, 0.5, 40.0, 0.5, 11);
  for (CalibrationModel m :
       {CalibrationModel::kLinear, CalibrationModel::kAffine, CalibrationModel::kPower,
        CalibrationModel::kMonotone, CalibrationModel::kAuto}) {
    CalibrationOptions o = Options(m, 100);
    o.detect_saturation = true;
    const Calibration ref = FitCalibration(base, o);
    for (double gs : {1e-6, 1.0, 1e6}) {
      for (double ps : {1e-6, 1e6}) {
        auto scaled = base;
        for (auto& p : scaled) {
          p.g2 *= gs;
          p.pressure *= ps;
        }
        const Calibration c = FitCalibration(scaled, o);
        ASSERT_EQ(c.model, ref.model) << ToString(m) << " gs " << gs << " ps " << ps;
        EXPECT_NEAR(c.g2_max, ref.g2_max * gs, 1e-12 * ref.g2_max * gs);
        for (double g : {0.6, 3.0, 17.0, 39.0}) {
          const Prediction a = ref.Predict(g), b = c.Predict(g * gs);
          ASSERT_TRUE(a.pressure && b.pressure);
          EXPECT_NEAR(*b.pressure / ps, *a.pressure, 1e-9 * std::fabs(*a.pressure))
              << ToString(m) << " gs " << gs << " ps " << ps << " g " << g;
          EXPECT_NEAR(*b.sigma / ps, *a.sigma, 1e-7 * *a.sigma) << ToString(m);
        }
      }
    }
  }
}

TEST(Calibration, DegenerateInputsAreClearErrors) {
  auto expect_error = [](const std::vector<CalibrationPoint>& pts, const std::string& part) {
    try {
      FitCalibration(pts, CalibrationOptions{});
      ADD_FAILURE() << "no error for " << part;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  auto pts = NoisyPairs([](double g) { return g; }, 5, 1, 5, 0.0, 1);
  expect_error({pts[0], pts[1]}, "at least 3");
  auto equal = pts;
  for (auto& p : equal) p.g2 = 2.0;
  expect_error(equal, "G2 must vary");
  auto bad = pts;
  bad[2].g2 = std::nan("");
  expect_error(bad, "point 2: g2 = nan: must be finite");
  bad = pts;
  bad[3].pressure = INFINITY;
  expect_error(bad, "point 3: pressure = inf");
  bad = pts;
  bad[1].g2 = -1.0;
  expect_error(bad, "point 1: g2 = -1: must be >= 0");
  bad = pts;
  bad[0].sigma = 1.0;
  expect_error(bad, "point 1: sigma missing");
  bad = pts;
  for (auto& p : bad) p.pressure = 0.0;
  expect_error(bad, "every pressure is 0");
}

TEST(Calibration, NearCollinearPointsOverSixDecades) {
  // P = 3 G^2 exactly, G^2 from 1e-6 to 1: a well-conditioned solve recovers the slope and a
  // zero intercept; the exact fit is reported with a warning, not a NaN.
  std::vector<CalibrationPoint> pts;
  for (int i = 0; i <= 24; ++i) {
    const double g = std::pow(10.0, -6.0 + 0.25 * i);
    pts.push_back({g, 3.0 * g, std::nullopt, ""});
  }
  const Calibration lin = FitCalibration(pts, Options(CalibrationModel::kLinear));
  EXPECT_NEAR(lin.parameters[0].value, 3.0, 1e-12);
  const Calibration aff = FitCalibration(pts, Options(CalibrationModel::kAffine));
  EXPECT_NEAR(aff.parameters[0].value, 3.0, 1e-12);
  EXPECT_NEAR(aff.parameters[1].value, 0.0, 1e-12);
  const Calibration pw = FitCalibration(pts, Options(CalibrationModel::kPower));
  EXPECT_NEAR(pw.parameters[1].value, 1.0, 1e-9);
  EXPECT_NEAR(pw.parameters[0].value, 3.0, 1e-8);
  for (const Calibration* c : {&lin, &aff, &pw}) {
    EXPECT_TRUE(std::isfinite(*c->parameters[0].standard_error));
    EXPECT_NEAR(*c->Predict(1e-6).pressure, 3e-6, 1e-12);
    bool warned = false;
    for (const auto& w : c->warnings) warned |= w.find("exactly on the curve") != std::string::npos;
    EXPECT_TRUE(warned);
  }
}

// G^2 rises linearly, saturates at P = 100, then falls: the valid range must end before the
// saturation, and grains past it are flagged, not extrapolated.
TEST(Calibration, SaturationEndsTheValidRange) {
  std::vector<CalibrationPoint> pts;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 0.01);
  for (int i = 0; i < 20; ++i) {
    const double p = std::pow(10.0, 0.15 * i);  // 1 .. 708
    const double g = p < 100 ? 0.01 * p : (p < 200 ? 1.0 : 1.0 * 200 / p);
    for (int r = 0; r < 3; ++r) pts.push_back({g * (1 + noise(rng)), p, std::nullopt, ""});
  }
  CalibrationOptions o;
  o.model = CalibrationModel::kLinear;
  o.bootstrap = 0;
  const Calibration c = FitCalibration(pts, o);
  EXPECT_TRUE(c.saturation_detected);
  EXPECT_NEAR(c.parameters[0].value, 100.0, 1.0);
  EXPECT_LE(c.g2_max, 1.0 * 1.05);
  EXPECT_GE(c.g2_max, 0.7);
  // Every kept bin lies below the saturation; the last kept one is within a step of it.
  double last_kept_p = 0;
  for (const BinSummary& b : c.bins) {
    if (b.kept) last_kept_p = b.pressure;
  }
  EXPECT_LT(last_kept_p, 100.0);
  EXPECT_GT(last_kept_p, 60.0);
  std::vector<GrainRecord> grains(3);
  grains[0].g2 = 0.5;
  grains[1].g2 = 1.5;  // beyond the valid range
  const int out = ApplyCalibration(c, std::nullopt, &grains);
  EXPECT_EQ(out, 1);
  EXPECT_NEAR(*grains[0].pressure, 50.0, 1.0);
  EXPECT_NEAR(*grains[0].energy, *grains[0].pressure * *grains[0].pressure, 1e-9);
  EXPECT_GT(*grains[0].pressure_sigma, 0.0);
  EXPECT_TRUE(grains[1].out_of_range);
  EXPECT_FALSE(grains[1].pressure.has_value());
  EXPECT_FALSE(grains[1].energy.has_value());
  EXPECT_FALSE(grains[2].pressure.has_value());  // no G^2, left alone
  EXPECT_FALSE(grains[2].out_of_range);
  // Without the detection the saturated points bend the fit and the range covers them.
  o.detect_saturation = false;
  const Calibration blind = FitCalibration(pts, o);
  EXPECT_FALSE(blind.saturation_detected);
  EXPECT_GT(blind.parameters[0].value, 150.0);
}

TEST(Calibration, MonotoneModelFollowsACurveAndStaysMonotone) {
  const auto f = [](double g) { return 10.0 * g + 3.0 * g * g; };
  const auto pts = NoisyPairs(f, 80, 0.0, 10.0, 0.5, 21);
  const Calibration c = FitCalibration(pts, Options(CalibrationModel::kMonotone, 200));
  EXPECT_LE(c.knot_g2.size(), 12u);
  double prev = -1e300;
  for (int i = 0; i <= 1000; ++i) {
    const double g = c.g2_min + (c.g2_max - c.g2_min) * i / 1000.0;
    const double p = *c.Predict(g).pressure;
    EXPECT_GE(p, prev - 1e-12) << "g " << g;
    prev = p;
  }
  for (double g : {2.0, 5.0, 8.0}) {
    EXPECT_NEAR(*c.Predict(g).pressure, f(g), 0.03 * f(g)) << g;
    EXPECT_GT(*c.Predict(g).curve_sigma, 0.0);
  }
}

TEST(Calibration, AutoPicksTheModelThatPredictsBest) {
  CalibrationOptions o;
  o.bootstrap = 0;
  o.detect_saturation = false;
  const Calibration lin =
      FitCalibration(NoisyPairs([](double g) { return 7.0 * g; }, 30, 1, 10, 0.2, 5), o);
  EXPECT_EQ(lin.model, CalibrationModel::kLinear);
  const Calibration pw = FitCalibration(
      NoisyPairs([](double g) { return 20.0 * std::sqrt(g); }, 40, 0.1, 100, 0.2, 6), o);
  EXPECT_EQ(pw.model, CalibrationModel::kPower);
  EXPECT_NEAR(pw.parameters[1].value, 0.5, 0.02);
  EXPECT_EQ(pw.scores.size(), 4u);
}

TEST(Calibration, JsonRoundTripPredictsTheSame) {
  const auto pts = NoisyPairs([](double g) { return 5.0 * std::pow(g, 0.8); }, 25, 1, 20, 0.3, 9);
  for (CalibrationModel m : {CalibrationModel::kLinear, CalibrationModel::kAffine,
                             CalibrationModel::kPower, CalibrationModel::kMonotone}) {
    const Calibration c = FitCalibration(pts, Options(m, 50));
    const nlohmann::json j = CalibrationToJson(c);
    EXPECT_EQ(j["schema"], "fringe.calibration/1");
    const Calibration back = CalibrationFromJson(nlohmann::json::parse(j.dump()), "cal.json");
    for (double g : {c.g2_min, 3.3, 12.0, c.g2_max}) {
      const Prediction a = c.Predict(g), b = back.Predict(g);
      ASSERT_TRUE(b.pressure.has_value()) << ToString(m) << " " << g;
      EXPECT_DOUBLE_EQ(*a.pressure, *b.pressure);
      EXPECT_DOUBLE_EQ(*a.sigma, *b.sigma);
    }
    EXPECT_TRUE(back.Predict(c.g2_max * 1.01).out_of_range);
    EXPECT_TRUE(back.Predict(std::nan("")).out_of_range);
  }
  nlohmann::json j = CalibrationToJson(FitCalibration(pts, Options(CalibrationModel::kLinear)));
  j["sloppe"] = 1;
  EXPECT_THROW(CalibrationFromJson(j, "cal.json"), std::runtime_error);
  j.erase("sloppe");
  j["schema"] = "fringe.calibration/0";
  EXPECT_THROW(CalibrationFromJson(j, "cal.json"), std::runtime_error);
  j["schema"] = "fringe.calibration/1";
  j["parameters"].push_back(j["parameters"][0]);
  try {
    CalibrationFromJson(j, "cal.json");
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cal.json: /parameters"), std::string::npos) << e.what();
  }
}

// A calibration belongs to its operator (docs/physics.md, "Grain pressure, energy and G²"): one
// fitted to Sobel G^2 refuses G^2 of the four-direction stencil, naming both, before touching any
// grain; the operator survives the JSON round trip, and a file from before "g2_operator" takes it
// from its recorded G2Options.
TEST(Calibration, RefusesG2OfAnotherOperator) {
  const auto pts = NoisyPairs([](double g) { return 3.0 * g; }, 20, 1, 20, 0.01, 3);
  Calibration c = FitCalibration(pts, Options(CalibrationModel::kLinear));
  c.g2_operator = GradientOperator::kSobel;
  const Calibration back = CalibrationFromJson(CalibrationToJson(c), "cal.json");
  ASSERT_TRUE(back.g2_operator.has_value());
  EXPECT_EQ(*back.g2_operator, GradientOperator::kSobel);
  EXPECT_EQ(CalibrationToJson(c)["g2_operator"], "sobel");
  std::vector<GrainRecord> grains(1);
  grains[0].radius_px = 30;
  grains[0].g2 = 5.0;
  try {
    ApplyCalibration(back, GradientOperator::kFourDirection, &grains);
    ADD_FAILURE() << "applied a sobel calibration to four_direction G2";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("sobel"), std::string::npos) << m;
    EXPECT_NE(m.find("four_direction"), std::string::npos) << m;
  }
  EXPECT_FALSE(grains[0].pressure.has_value());  // nothing changed
  EXPECT_EQ(G2OperatorMismatch(back, GradientOperator::kSobel), "");
  EXPECT_EQ(ApplyCalibration(back, GradientOperator::kSobel, &grains), 0);
  EXPECT_NEAR(*grains[0].pressure, 15.0, 0.05);  // P = 3 G2; the pairs carry noise 0.01 in P
  // Unknown on either side: nothing to compare, accepted.
  EXPECT_EQ(G2OperatorMismatch(back, std::nullopt), "");
  Calibration unknown = c;
  unknown.g2_operator.reset();
  EXPECT_EQ(G2OperatorMismatch(unknown, GradientOperator::kScharr), "");
  EXPECT_FALSE(CalibrationToJson(unknown).contains("g2_operator"));
  // A file without "g2_operator" but with the G2Options it was measured with.
  nlohmann::json old = CalibrationToJson(unknown);
  old["data"] = {{"source", "images"}, {"g2_options", {{"gradient_operator", "four_direction"}}}};
  const Calibration from_old = CalibrationFromJson(old, "old.json");
  ASSERT_TRUE(from_old.g2_operator.has_value());
  EXPECT_EQ(*from_old.g2_operator, GradientOperator::kFourDirection);
  EXPECT_NE(G2OperatorMismatch(from_old, GradientOperator::kSobel), "");
  old["g2_operator"] = "prewitt";
  EXPECT_THROW(CalibrationFromJson(old, "old.json"), std::runtime_error);
  // Classes: every curve keeps its operator; curves of different operators do not combine.
  Calibration small = c, large = c;
  small.radius_px = 30;
  large.radius_px = 40;
  const Calibration set = CalibrationClasses({small, large}, {});
  const Calibration set_back = CalibrationFromJson(CalibrationToJson(set), "set.json");
  EXPECT_NE(G2OperatorMismatch(set_back, GradientOperator::kCentral), "");
  EXPECT_EQ(G2OperatorMismatch(set_back, GradientOperator::kSobel), "");
  large.g2_operator = GradientOperator::kScharr;
  EXPECT_THROW(CalibrationClasses({small, large}, {}), std::invalid_argument);
}

TEST(Calibration, OptionsCheckNamesTheField) {
  using Case = testing::OptionsCheckCase<CalibrationOptions>;
  for (const Case& c : std::vector<Case>{
           {"confidence", [](CalibrationOptions& o) { o.confidence = 1.0; }, "confidence"},
           {"bootstrap", [](CalibrationOptions& o) { o.bootstrap = 5; }, "bootstrap"},
           {"folds", [](CalibrationOptions& o) { o.folds = 1; }, "folds"},
           {"elasticity", [](CalibrationOptions& o) { o.min_elasticity = 0; }, "min_elasticity"},
           {"knots", [](CalibrationOptions& o) { o.monotone_knots = 1; }, "monotone_knots"},
       }) {
    CalibrationOptions o;
    c.mutate(o);
    testing::ExpectCheckNamesField(o, "CalibrationOptions", c);
  }
  EXPECT_THROW(CalibrationOptionsFromJson({{"model", "cubic"}}, "fit.json"), std::runtime_error);
}

TEST(Calibration, StudentTQuantileMatchesTables) {
  EXPECT_NEAR(StudentTQuantile(0.975, 1), 12.7062047, 1e-6);
  EXPECT_NEAR(StudentTQuantile(0.975, 10), 2.2281389, 1e-6);
  EXPECT_NEAR(StudentTQuantile(0.95, 3), 2.3533634, 1e-6);
  EXPECT_NEAR(StudentTQuantile(0.975, 1e7), 1.9599640, 1e-6);
  EXPECT_NEAR(StudentTQuantile(0.025, 10), -2.2281389, 1e-6);
}

TEST(CalibrationData, PairsCsvErrorsNameLineAndColumn) {
  const auto ok = CalibrationPointsFromCsv("g2,pressure,sigma\n0.1,10,1\n0.2,20,1\n", "p.csv");
  ASSERT_EQ(ok.size(), 2u);
  EXPECT_EQ(*ok[1].sigma, 1.0);
  EXPECT_EQ(ok[1].row, "p.csv: line 3");
  auto expect = [](const std::string& text, const std::string& part) {
    try {
      CalibrationPointsFromCsv(text, "p.csv");
      ADD_FAILURE() << part;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  expect("g2,pressure\n0.1,10\nnan,3\n", "p.csv: line 3, column 'g2' = 'nan': must be finite");
  expect("g2,pressure\n0.1,x\n", "line 2, column 'pressure' = 'x': not a number");
  expect("g2,pressure\n0.1\n", "line 2: 1 fields, the header has 2");
  expect("g2,force\n0.1,3\n", "no column 'pressure'");
  expect("g2,pressure\n-0.1,3\n", "must be >= 0");
  expect("g2,pressure,sigma\n0.1,3,0\n", "column 'sigma' = '0': must be > 0");
  expect("g2,pressure\n", "no data rows");
}

// Render -> measure -> fit -> predict: rendered disks in diametral compression calibrate G^2,
// and the calibration then recovers the pressure of disks it never saw (other loads, other
// noise) within 5 %, the target inside the valid range.
TEST(CalibrationData, RenderedDisksCalibrateAndPredictUnseenLoads) {
  CalibrationOptics optics;
  optics.px_per_mm = 3.0;    // R = 23.8 px: small images, fast
  optics.force_min_N = 1.0;  // G^2 peaks near 10 N at this scale: stay below
  optics.force_max_N = 8.0;
  optics.forces = 12;
  optics.noise_sigma = 0.005;
  optics.blur_sigma_px = 0.7;
  G2Options g2;
  g2.noise_sigma = optics.noise_sigma;
  RenderOptions ro;
  ro.white = ro.uv = false;
  auto measure = [&](double force, std::uint64_t seed) {
    const Scene s = DiametralDiskScene(optics, force, seed);
    const RenderedScene r = RenderScene(s, ro);
    const Grain& g = s.grains[0];
    return MeasureG2(r.polarized, {{g.x_px, g.y_px, g.radius_px}}, g2, nullptr)[0].mean.value();
  };
  std::vector<CalibrationPoint> pts;
  for (double f : optics.Forces()) {
    pts.push_back({measure(f, 1), DiametralPressureNPerM(f, optics.RadiusPx(), 3.0), {}, ""});
  }
  CalibrationOptions o;
  o.bootstrap = 0;
  const Calibration c = FitCalibration(pts, o);
  EXPECT_FALSE(c.saturation_detected);
  for (double f : {1.7, 3.1, 6.3}) {
    const double truth = DiametralPressureNPerM(f, optics.RadiusPx(), 3.0);
    const Prediction p = c.Predict(measure(f, 99));
    ASSERT_TRUE(p.pressure.has_value()) << f;
    EXPECT_NEAR(*p.pressure, truth, 0.05 * truth)
        << "F = " << f << " N, model " << ToString(c.model);
  }
}

// K-contact calibration disks: balanced (the scene validator accepts them), the pressure of the
// diametral disk at the same force, contacts spread, one configuration per seed.
TEST(CalibrationData, MultiContactDisksAreBalancedAtTheDiametralPressure) {
  CalibrationOptics optics;
  optics.px_per_mm = 3.0;
  for (int k : {3, 4, 6, 8}) {
    optics.contacts = k;
    for (std::uint64_t seed : {1, 2, 3}) {
      const Scene s = CalibrationDiskScene(optics, 5.0, seed);
      EXPECT_NO_THROW(ValidateScene(s, "disk")) << k << " contacts, seed " << seed;
      const Grain& g = s.grains[0];
      ASSERT_EQ(g.contacts.size(), static_cast<size_t>(k));
      double sum = 0, fx = 0, fy = 0;
      std::vector<double> angles;
      for (const Contact& c : g.contacts) {
        EXPECT_GT(c.normal_N, 0.0);
        sum += c.normal_N;
        fx += c.normal_N * std::cos(c.angle_rad);
        fy += c.normal_N * std::sin(c.angle_rad);
        angles.push_back(std::remainder(c.angle_rad, 2 * M_PI) + M_PI);
      }
      EXPECT_NEAR(sum, 10.0, 1e-9);  // P = sum f / (2 pi R) = F / (pi R)
      EXPECT_NEAR(std::hypot(fx, fy), 0.0, 1e-9 * sum);
      std::sort(angles.begin(), angles.end());
      for (size_t i = 0; i < angles.size(); ++i) {
        const double next = i + 1 < angles.size() ? angles[i + 1] : angles[0] + 2 * M_PI;
        EXPECT_GE(next - angles[i], 25.0 * M_PI / 180 - 1e-9);
      }
    }
    EXPECT_NE(CalibrationDiskScene(optics, 5.0, 1).grains[0].contacts[0].angle_rad,
              CalibrationDiskScene(optics, 5.0, 2).grains[0].contacts[0].angle_rad);
    EXPECT_EQ(CalibrationDiskScene(optics, 5.0, 7).grains[0].contacts[1].normal_N,
              CalibrationDiskScene(optics, 5.0, 7).grains[0].contacts[1].normal_N);
  }
  optics.contacts = 2;
  const Scene d = CalibrationDiskScene(optics, 5.0, 1);
  EXPECT_EQ(d.grains[0].contacts.size(), 2u);
  EXPECT_EQ(d.grains[0].contacts[0].normal_N, 5.0);
  optics.contacts = 9;
  EXPECT_THROW(optics.Check(), std::invalid_argument);
}

// One curve per radius: each grain is predicted with the curve nearest its radius, the set
// round-trips through JSON, and a set cannot predict without a radius.
TEST(Calibration, ClassesPickTheCurveOfTheGrainsRadius) {
  CalibrationOptions o = Options(CalibrationModel::kLinear);
  Calibration small =
      FitCalibration(NoisyPairs([](double g) { return 2 * g; }, 10, 1, 10, 0, 1), o);
  Calibration large =
      FitCalibration(NoisyPairs([](double g) { return 5 * g; }, 10, 1, 10, 0, 1), o);
  small.radius_px = 30;
  large.radius_px = 40;
  const Calibration set = CalibrationClasses({large, small}, {{"source", "test"}});
  ASSERT_EQ(set.classes.size(), 2u);
  EXPECT_EQ(*set.classes[0].radius_px, 30);  // sorted by radius
  const Calibration back = CalibrationFromJson(CalibrationToJson(set), "set.json");
  for (const Calibration* c : {&set, &back}) {
    EXPECT_NEAR(*c->Predict(4.0, 29.0).pressure, 8.0, 1e-9);
    EXPECT_NEAR(*c->Predict(4.0, 34.0).pressure, 8.0, 1e-9);  // nearer 30 than 40 in ratio
    EXPECT_NEAR(*c->Predict(4.0, 35.0).pressure, 20.0, 1e-9);
    EXPECT_NEAR(*c->Predict(4.0, 80.0).pressure, 20.0, 1e-9);
    EXPECT_THROW(c->Predict(4.0), std::invalid_argument);
  }
  std::vector<GrainRecord> grains(2);
  grains[0].radius_px = 31;
  grains[0].g2 = 3.0;
  grains[1].radius_px = 41;
  grains[1].g2 = 3.0;
  EXPECT_EQ(ApplyCalibration(back, std::nullopt, &grains), 0);
  EXPECT_NEAR(*grains[0].pressure, 6.0, 1e-9);
  EXPECT_NEAR(*grains[1].pressure, 15.0, 1e-9);
  EXPECT_NEAR(*grains[1].energy, 225.0, 1e-6);
  // Errors: a class without a radius, two classes of one radius, an empty list.
  Calibration bare = small;
  bare.radius_px.reset();
  EXPECT_THROW(CalibrationClasses({bare, large}, {}), std::invalid_argument);
  EXPECT_THROW(CalibrationClasses({small, small}, {}), std::invalid_argument);
  nlohmann::json j = CalibrationToJson(set);
  j["classes"][1].erase("radius_px");
  try {
    CalibrationFromJson(j, "set.json");
    ADD_FAILURE() << "accepted a class without radius_px";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("set.json (/classes/1)"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("radius_px"), std::string::npos) << e.what();
  }
  j = CalibrationToJson(set);
  j["classes"] = nlohmann::json::array();
  EXPECT_THROW(CalibrationFromJson(j, "set.json"), std::runtime_error);
}

}  // namespace
}  // namespace fringe
