// Detection on frames unlike the old test renders: crowded frames whose grains run
// off all four edges (phi 0.5-0.85 in view, grains darker or brighter than the background,
// +-40 % illumination), rim-only dark-field polarized frames with and without fringes, and the
// self-check on frames that must not give a confident table. One default configuration
// throughout: DetectOptions{}.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <opencv2/core.hpp>
#include <random>
#include <string>

#include "imaging/disk_finder.h"
#include "imaging/synthetic/crowded_frame.h"
#include "imaging/synthetic/renderer.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

// Centres of uncut grains: the rig's bound with its optics, blur 1 px and noise 0.02.
constexpr double kCentreRmsTolPx = 0.1;
// Grains cut by the edge with >= 40 % of the rim in view: 0.1 px where the arc
// is free (CutGrainsAreFittedOnTheirVisibleArc); in a crowded frame contacts take part of the
// short visible arc as well, measured worst 0.14 px over these five frames.
constexpr double kCutCentreTolPx = 0.2;
// Rim-only frames: the rim is a faint 3 px band (level 0.15) under noise 0.02, about a seventh
// of the white-light edge contrast; the measured RMS is 0.03-0.06 px.
constexpr double kRimCentreRmsTolPx = 0.15;
constexpr double kMinVisibleRim = 0.4;

double VisibleRim(const Grain& g, int w, int h) {
  int in = 0;
  for (int k = 0; k < 720; ++k) {
    const double a = 2 * 3.14159265358979 * (k + 0.5) / 720;
    const double x = g.x_px + g.radius_px * std::cos(a), y = g.y_px + g.radius_px * std::sin(a);
    in += x >= -0.5 && y >= -0.5 && x <= w - 0.5 && y <= h - 0.5;
  }
  return in / 720.0;
}

struct FrameScore {
  int expected = 0, missed = 0, invented = 0, cut_over_tol = 0;
  double rms_uncut = 0.0, worst_cut = 0.0;
};

FrameScore Score(const DetectionResult& r, const Scene& scene, double cut_tol) {
  FrameScore f;
  std::vector<bool> used(r.grains.size(), false);
  double ss = 0;
  int n = 0;
  for (const Grain& g : scene.grains) {
    const double visible = VisibleRim(g, scene.image.width, scene.image.height);
    double d = 0;
    const int i = testing::NearestIndex(r.grains, g.x_px, g.y_px, 0.5 * g.radius_px, &d);
    if (i >= 0) used[i] = true;
    if (visible < kMinVisibleRim) continue;  // may or may not be found
    ++f.expected;
    if (i < 0) {
      ++f.missed;
      continue;
    }
    if (visible >= 0.999) {
      ss += d * d;
      ++n;
    } else {
      f.worst_cut = std::max(f.worst_cut, d);
      f.cut_over_tol += d > cut_tol;
    }
  }
  for (size_t i = 0; i < used.size(); ++i) {
    if (used[i]) continue;
    ++f.invented;
    const DetectedGrain& g = r.grains[i];
    std::printf("  invented: %.1f, %.1f r %.1f, %d edge points, rim %.2f in view, score %.3f\n",
                g.x_px, g.y_px, g.radius_px, g.edge_points, g.visible_rim, g.score);
  }
  f.rms_uncut = n ? std::sqrt(ss / n) : 0.0;
  return f;
}

struct CrowdedCase {
  const char* name;
  double phi;
  bool darker;
  double gradient;
  double vignette;
  bool colour;
};

class CrowdedFrames : public ::testing::TestWithParam<CrowdedCase> {};

TEST_P(CrowdedFrames, EveryGrainFoundWithDefaults) {
  const CrowdedCase& c = GetParam();
  CrowdedFrameOptions o;
  o.width_px = 640;
  o.height_px = 480;
  o.small_radius_px = 20;
  o.large_radius_px = 25;
  o.small_per_large = 3.3;
  o.phi_in_view = c.phi;
  o.seed = 11;
  o.polarized = false;
  if (c.colour) {
    o.background =
        c.darker ? std::vector<double>{0.78, 0.75, 0.47} : std::vector<double>{0.30, 0.22, 0.20};
    o.grain =
        c.darker ? std::vector<double>{0.35, 0.24, 0.24} : std::vector<double>{0.85, 0.62, 0.55};
  } else {
    o.background = {c.darker ? 0.75 : 0.25};
    o.grain = {c.darker ? 0.35 : 0.7};
  }
  o.illumination_amplitude = c.gradient;
  o.vignette_strength = c.vignette;
  o.blur_sigma_px = 1.0;
  o.noise_sigma = 0.02;
  const CrowdedFrame frame = MakeCrowdedFrame(o);
  const DetectionResult r = FindGrains(RenderScene(frame.scene).white, DetectOptions{});
  const FrameScore f = Score(r, frame.scene, kCutCentreTolPx);
  std::printf(
      "%s: phi %.3f, border %.0f %% grain: %zu found, %d expected, missed %d, invented %d, "
      "uncut rms %.4f px, cut worst %.3f px (%d over %.2f), mode %s, %s grains, quality %.3f / "
      "%.3f%s\n",
      c.name, frame.report.phi_in_view, 100 * frame.report.border_grain_fraction, r.grains.size(),
      f.expected, f.missed, f.invented, f.rms_uncut, f.worst_cut, f.cut_over_tol, kCutCentreTolPx,
      ToString(r.mode).c_str(), r.polarity.c_str(), r.quality.explained, r.quality.purity,
      r.quality.Poor() ? " POOR" : "");
  for (const std::string& w : r.warnings) std::printf("  warning: %s\n", w.c_str());
  EXPECT_GT(frame.report.grains_cut_left * frame.report.grains_cut_right *
                frame.report.grains_cut_top * frame.report.grains_cut_bottom,
            0);
  EXPECT_EQ(r.mode, DetectionMode::kFill);
  EXPECT_EQ(r.polarity, c.darker ? "dark" : "bright");
  EXPECT_EQ(f.missed, 0);
  EXPECT_EQ(f.invented, 0);
  EXPECT_LE(f.rms_uncut, kCentreRmsTolPx);
  EXPECT_EQ(f.cut_over_tol, 0);
  EXPECT_FALSE(r.quality.Poor()) << r.warnings.back();
}

INSTANTIATE_TEST_SUITE_P(
    CrowdedBorders,
    CrowdedFrames,
    ::testing::Values(CrowdedCase{"phi 0.5 dark gray", 0.5, true, 0.0, 0.0, false},
                      CrowdedCase{"phi 0.6 bright gray +-40 %", 0.6, false, 0.4, 0.0, false},
                      CrowdedCase{"phi 0.7 dark RGB vignette", 0.7, true, 0.0, 0.4, true},
                      CrowdedCase{"phi 0.8 bright RGB +-40 %", 0.8, false, 0.4, 0.0, true},
                      CrowdedCase{"phi 0.85 dark gray +-40 %", 0.85, true, 0.4, 0.0, false}),
    [](const ::testing::TestParamInfo<CrowdedCase>& i) {
      std::string s = i.param.name;
      for (char& ch : s) {
        if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
      }
      return s;
    });

// Rim-only dark-field frames (no white image): 640 x 480, 16-bit, radii 30 and 37.5 px (3.3:1),
// a faint bright rim (3 px at level 0.15), blur 1 px, noise 0.02. Unloaded grains are as dark as
// the background; loaded ones (phi 0.86, 60 N/m) carry fringes up to full brightness.
CrowdedFrameOptions RimFrame(std::uint64_t seed, double phi, bool loaded, double large_radius) {
  CrowdedFrameOptions o;
  o.width_px = 640;
  o.height_px = 480;
  o.small_radius_px = 30;
  o.large_radius_px = large_radius;
  o.small_per_large = 3.3;
  o.phi_in_view = phi;
  o.loaded = loaded;
  o.pressure_N_per_m = 60;
  o.seed = seed;
  o.white = false;
  o.polarized = true;
  o.bit_depth = 16;
  o.rim_width_px = 3;
  o.rim_level = 0.15;
  o.blur_sigma_px = 1.0;
  o.noise_sigma = 0.02;
  return o;
}

void PrintRim(const char* name, const DetectionResult& r, const FrameScore& f) {
  std::printf(
      "rim-only %s: %zu found, %d expected, missed %d, invented %d, uncut rms %.4f px, cut "
      "worst %.3f px, mode %s, %zu classes, rim support %.2f, coverage %.2f%s\n",
      name, r.grains.size(), f.expected, f.missed, f.invented, f.rms_uncut, f.worst_cut,
      ToString(r.mode).c_str(), r.class_radii_px.size(), r.quality.rim_support, r.quality.coverage,
      r.quality.Poor() ? " POOR" : "");
  for (const std::string& w : r.warnings) std::printf("  warning: %s\n", w.c_str());
}

// Unloaded, the default configuration falls back to the rim mode by itself and finds every grain.
TEST(RimOnlyFrames, FoundByTheirRims) {
  const CrowdedFrame frame = MakeCrowdedFrame(RimFrame(5, 0.75, false, 37.5));
  const DetectionResult r = FindGrains(RenderScene(frame.scene).polarized, DetectOptions{});
  const FrameScore f = Score(r, frame.scene, 0.3);
  PrintRim("unloaded", r, f);
  EXPECT_EQ(r.mode, DetectionMode::kRim);
  EXPECT_EQ(r.class_radii_px.size(), 2u);
  EXPECT_EQ(f.missed, 0);
  EXPECT_EQ(f.invented, 0);
  EXPECT_LE(f.rms_uncut, kRimCentreRmsTolPx);
  EXPECT_FALSE(r.quality.Poor());
}

// One size of grain: the dark interiors and the dark gaps between the rims are both "grains" to
// the fill mode, and the gaps are not circles. The self-check must say so (noncircular), and the
// default configuration then takes the rim result.
TEST(RimOnlyFrames, GapsBetweenRimsAreNotTakenForGrains) {
  const CrowdedFrame frame = MakeCrowdedFrame(RimFrame(5, 0.75, false, 30.0));
  const cv::Mat image = RenderScene(frame.scene).polarized;
  DetectOptions fill;
  fill.mode = DetectionMode::kFill;
  const DetectionResult forced = FindGrains(image, fill);
  std::printf("one size, fill forced: %zu grains, noncircular %.3f%s\n", forced.grains.size(),
              forced.quality.noncircular, forced.quality.Poor() ? " POOR" : "");
  EXPECT_TRUE(forced.quality.Poor());
  EXPECT_GT(forced.quality.noncircular, 0.1);
  const DetectionResult r = FindGrains(image, DetectOptions{});
  const FrameScore f = Score(r, frame.scene, 0.3);
  PrintRim("one size", r, f);
  EXPECT_EQ(r.mode, DetectionMode::kRim);
  EXPECT_EQ(r.class_radii_px.size(), 1u);
  EXPECT_EQ(f.missed, 0);
  EXPECT_EQ(f.invented, 0);
  EXPECT_LE(f.rms_uncut, kRimCentreRmsTolPx);
  EXPECT_FALSE(r.quality.Poor());
}

// Loaded frames with the radii known (PeGS-style: the particle sizes are part of the set-up).
// Bright fringes inside a grain must not move its centre: the rim points are read with the
// frame's rim model (an edge with the rim's level inside it), so a fringe's edge is not a rim.
// Contacts and fringes hide the rim on half the rays or more of the most loaded grains; the
// measured recall is 0.89-0.92 (the rest mostly cut by the image edge), 0.10-0.12 px RMS.
TEST(RimOnlyFrames, LoadedGrainsFoundByTheirRimsWithKnownRadii) {
  for (std::uint64_t seed : {5u, 7u, 9u}) {
    const CrowdedFrame frame = MakeCrowdedFrame(RimFrame(seed, 0.86, true, 37.5));
    ASSERT_GT(frame.report.loaded_grains, 0);
    DetectOptions o;
    o.mode = DetectionMode::kRim;
    o.radii_px = {30, 37.5};
    const DetectionResult r = FindGrains(RenderScene(frame.scene).polarized, o);
    const FrameScore f = Score(r, frame.scene, 0.3);
    PrintRim(("loaded, radii given, seed " + std::to_string(seed)).c_str(), r, f);
    EXPECT_LE(f.missed, 0.12 * f.expected) << seed;
    EXPECT_EQ(f.invented, 0) << seed;
    EXPECT_LE(f.rms_uncut, kRimCentreRmsTolPx) << seed;
    EXPECT_FALSE(r.quality.Poor()) << seed;
  }
}

// Loaded frames with the defaults: the radii are estimated from the rims. On seed 5 that works
// and the rim mode is chosen by itself; where the estimate misses a size class (seeds 7 and 9:
// fringes make circles of other sizes), the result must be flagged, never a confident table.
TEST(RimOnlyFrames, LoadedFramesWithDefaultsAreFoundOrFlagged) {
  for (std::uint64_t seed : {5u, 7u, 9u}) {
    const CrowdedFrame frame = MakeCrowdedFrame(RimFrame(seed, 0.86, true, 37.5));
    const DetectionResult r = FindGrains(RenderScene(frame.scene).polarized, DetectOptions{});
    const FrameScore f = Score(r, frame.scene, 0.3);
    PrintRim(("loaded, defaults, seed " + std::to_string(seed)).c_str(), r, f);
    const bool good =
        f.missed <= 0.12 * f.expected && f.invented == 0 && f.rms_uncut <= kRimCentreRmsTolPx;
    EXPECT_TRUE(good || r.quality.Poor()) << "seed " << seed << ": a confident wrong table";
    if (seed == 5) {
      EXPECT_EQ(r.mode, DetectionMode::kRim);
      EXPECT_TRUE(good);
      EXPECT_FALSE(r.quality.Poor());
    }
  }
}

// Frames that must never give a confident table: pure noise, a blank frame, a forced wrong
// background (the grain colour), and a good frame for contrast.
TEST(SelfCheck, PoorFramesAreFlaggedGoodOnesNot) {
  CrowdedFrameOptions o;
  o.width_px = 480;
  o.height_px = 360;
  o.phi_in_view = 0.7;
  o.polarized = false;
  o.blur_sigma_px = 1.0;
  o.noise_sigma = 0.02;
  const cv::Mat good = RenderScene(CrowdedFrameScene(o)).white;
  const DetectionResult ok = FindGrains(good, DetectOptions{});
  EXPECT_FALSE(ok.quality.Poor());
  EXPECT_GT(ok.quality.explained, 0.9);
  EXPECT_GT(ok.quality.purity, 0.9);

  cv::Mat noise(360, 480, CV_8U);
  cv::randu(noise, 0, 256);  // OpenCV's default RNG state: deterministic
  cv::Mat blank(360, 480, CV_8U, cv::Scalar(128));
  DetectOptions wrong;
  wrong.background = {o.grain[0]};
  struct Case {
    const char* name;
    cv::Mat image;
    DetectOptions options;
  };
  for (const Case& c :
       {Case{"pure noise", noise, DetectOptions{}}, Case{"blank", blank, DetectOptions{}},
        Case{"background forced to the grain colour", good, wrong}}) {
    const DetectionResult r = FindGrains(c.image, c.options);
    std::printf("%s: %zu grains, explained %.3f, purity %.3f, flags %s\n", c.name, r.grains.size(),
                r.quality.explained, r.quality.purity,
                r.quality.flags.empty() ? "-" : r.quality.flags[0].c_str());
    EXPECT_TRUE(r.quality.Poor()) << c.name;
    EXPECT_FALSE(r.warnings.empty()) << c.name;
  }
}

}  // namespace
}  // namespace fringe
