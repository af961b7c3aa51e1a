// Crowded frames against what they claim: grains cut by all four edges, the requested phi in
// view (checked against the rendered coverage), the border share (checked by sampling), balanced
// forces, determinism, and Check() naming its bounds. Small frames (480 x 360 px, radii 16 and
// 20 px) with fixed seeds, each made in ~0.1 s.
#include "imaging/synthetic/crowded_frame.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <utility>
#include <vector>

#include "imaging/circle_coverage.h"
#include "imaging/synthetic/renderer.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

// The brief's accuracy of phi in view.
constexpr double kPhiTol = 0.02;
// Rendered coverage vs the exact area: the renderer clamps each pixel's summed coverage at 1,
// which differs from the union only in pixels crossed by the edge of a soft-disk overlap lens
// (lenses are below 1 px^2 here), and stores floats.
constexpr double kCoverageTol = 1e-3;
// Force balance: FIRE converges to ~1e-10 of the contact forces (packing_test.cc).
constexpr double kBalanceTol = 1e-6;

CrowdedFrameOptions Small(double phi, std::uint64_t seed) {
  CrowdedFrameOptions o;  // 480 x 360 px, radii 16 and 20 px
  o.phi_in_view = phi;
  o.seed = seed;
  return o;
}

// Grains crossing each edge segment of the image rectangle [-0.5, W - 0.5] x [-0.5, H - 0.5],
// counted directly: the disk's chord along the edge line overlaps the segment.
std::vector<int> CutsPerEdge(const Scene& s) {
  const double x0 = -0.5, y0 = -0.5, x1 = s.image.width - 0.5, y1 = s.image.height - 0.5;
  auto crosses = [](double across, double along, double r, double line, double lo, double hi) {
    const double d = std::abs(across - line);
    if (d >= r) return false;
    const double h = std::sqrt(r * r - d * d);
    return along + h > lo && along - h < hi;
  };
  std::vector<int> cuts(4, 0);
  for (const Grain& g : s.grains) {
    const double r = g.radius_px;
    cuts[0] += crosses(g.x_px, g.y_px, r, x0, y0, y1);
    cuts[1] += crosses(g.x_px, g.y_px, r, x1, y0, y1);
    cuts[2] += crosses(g.y_px, g.x_px, r, y0, x0, x1);
    cuts[3] += crosses(g.y_px, g.x_px, r, y1, x0, x1);
  }
  return cuts;
}

TEST(CrowdedFrame, GrainsRunOffAllFourEdges) {
  const CrowdedFrame f = MakeCrowdedFrame(Small(0.8, 3));
  const std::vector<int> cuts = CutsPerEdge(f.scene);
  EXPECT_EQ(cuts[0], f.report.grains_cut_left);
  EXPECT_EQ(cuts[1], f.report.grains_cut_right);
  EXPECT_EQ(cuts[2], f.report.grains_cut_top);
  EXPECT_EQ(cuts[3], f.report.grains_cut_bottom);
  // 360 px edges hold ~360 / (2 x 18) ~ 10 grain widths at phi 0.8.
  for (int e = 0; e < 4; ++e) EXPECT_GE(cuts[e], 5) << "edge " << e;
  EXPECT_FALSE(f.scene.cell.has_value());
  for (const Grain& g : f.scene.grains) {
    // Every grain kept meets the image.
    EXPECT_GT(DiskRectangleArea(g.x_px, g.y_px, g.radius_px, -0.5, -0.5, 479.5, 359.5), 0.0)
        << g.id;
  }
}

class CrowdedFramePhi : public ::testing::TestWithParam<std::pair<double, bool>> {};

TEST_P(CrowdedFramePhi, PhiInViewIsTheRequestAndTheRenderedCoverage) {
  const auto [phi, loaded] = GetParam();
  CrowdedFrameOptions o = Small(phi, 11);
  o.loaded = loaded;
  o.polarized = false;
  o.bit_depth = 32;
  o.background = {0.0};
  o.grain = {1.0};
  const CrowdedFrame f = MakeCrowdedFrame(o);
  EXPECT_NEAR(f.report.phi_in_view, phi, kPhiTol);
  EXPECT_DOUBLE_EQ(f.report.phi_in_view, GrainAreaFractionInView(f.scene));
  // The white image with grain 1 on background 0 is the grain coverage of each pixel.
  const cv::Mat white = RenderScene(f.scene).white;
  const double rendered = cv::sum(white)[0] / (white.rows * white.cols);
  EXPECT_NEAR(rendered, f.report.phi_in_view, kCoverageTol);
  EXPECT_EQ(f.report.loaded_grains > 0, loaded);
}

INSTANTIATE_TEST_SUITE_P(Fractions,
                         CrowdedFramePhi,
                         ::testing::Values(std::make_pair(0.6, false),
                                           std::make_pair(0.7, false),
                                           std::make_pair(0.8, false),
                                           std::make_pair(0.85, true),
                                           std::make_pair(0.9, true)));

TEST(CrowdedFrame, BorderShareIsMostlyGrainAtPhi08) {
  const CrowdedFrame f = MakeCrowdedFrame(Small(0.8, 5));
  EXPECT_GT(f.report.border_grain_fraction, 0.5);
  EXPECT_LT(f.report.border_grain_fraction, 1.0);
  // Sampled independently: points along the four edges inside some grain.
  const Scene& s = f.scene;
  const double x0 = -0.5, y0 = -0.5, x1 = s.image.width - 0.5, y1 = s.image.height - 0.5;
  constexpr int kSamplesPerPx = 20;
  long long inside = 0, total = 0;
  auto sample = [&](double x, double y) {
    ++total;
    for (const Grain& g : s.grains) {
      if (std::hypot(x - g.x_px, y - g.y_px) < g.radius_px) {
        ++inside;
        return;
      }
    }
  };
  for (int i = 0; i < s.image.width * kSamplesPerPx; ++i) {
    const double x = x0 + (i + 0.5) / kSamplesPerPx;
    sample(x, y0);
    sample(x, y1);
  }
  for (int i = 0; i < s.image.height * kSamplesPerPx; ++i) {
    const double y = y0 + (i + 0.5) / kSamplesPerPx;
    sample(x0, y);
    sample(x1, y);
  }
  // Midpoint sampling at 1/20 px: each chord end is off by at most 1/40 px; ~100 chord ends over
  // a 1680 px border.
  EXPECT_NEAR(static_cast<double>(inside) / total, f.report.border_grain_fraction, 2e-3);
}

TEST(CrowdedFrame, LoadedFrameBalancesEveryGrainAndHasTheRequestedPressure) {
  CrowdedFrameOptions o = Small(0.86, 2);
  o.loaded = true;
  o.pressure_N_per_m = 150.0;
  o.rim_width_px = 2.0;
  const CrowdedFrame f = MakeCrowdedFrame(o);
  // The scene validates with allow_unbalanced false (ValidateScene runs in SceneFromJson).
  EXPECT_FALSE(f.scene.allow_unbalanced);
  EXPECT_NO_THROW(SceneFromJson(SceneToJson(f.scene), "crowded"));
  int bearing = 0, loaded = 0;
  double pressure_sum = 0;
  std::map<std::pair<int, int>, double> pair_force;
  for (const Grain& g : f.scene.grains) {
    if (!g.Loaded()) continue;
    ++loaded;
    double fx = 0, fy = 0, magnitude = 0;
    for (const Contact& c : g.contacts) {
      EXPECT_EQ(c.wall, Wall::kNone);
      fx -= c.normal_N * std::cos(c.angle_rad);
      fy -= c.normal_N * std::sin(c.angle_rad);
      magnitude += std::abs(c.normal_N);
      if (c.partner_id >= 0) pair_force[{g.id, c.partner_id}] = c.normal_N;
    }
    EXPECT_LT(std::hypot(fx, fy), kBalanceTol * magnitude) << "grain " << g.id;
    if (g.contacts.size() >= 2) {
      ++bearing;
      pressure_sum += GrainPressureNPerM(g, o.px_per_mm);
    }
  }
  // Jammed: nearly every grain in view carries load (rattlers are a few per cent).
  EXPECT_GT(loaded, 0.9 * f.report.grains);
  EXPECT_EQ(loaded, f.report.loaded_grains);
  EXPECT_NEAR(pressure_sum / bearing, 150.0, 1e-9 * 150.0);
  // Newton's third law between grains that are both in the scene.
  int pairs = 0;
  for (const auto& [key, force] : pair_force) {
    const auto mirror = pair_force.find({key.second, key.first});
    ASSERT_NE(mirror, pair_force.end()) << key.first << "-" << key.second;
    EXPECT_NEAR(mirror->second, force, 1e-12 * force);
    ++pairs;
  }
  EXPECT_GT(pairs, f.report.grains);  // Z ~ 4: ~2 pairs per grain
  // The rim-only polarized image: the renderer accepts it and flags nothing.
  const RenderedScene r = RenderScene(f.scene);
  EXPECT_FALSE(r.polarized.empty());
  EXPECT_TRUE(r.uv.empty());
}

TEST(CrowdedFrame, RimOnlyDarkFieldShowsUnloadedGrainsByTheirRimAlone) {
  CrowdedFrameOptions o = Small(0.75, 4);
  o.white = false;
  o.bit_depth = 32;
  o.rim_width_px = 3.0;
  o.rim_level = 0.12;
  const CrowdedFrame f = MakeCrowdedFrame(o);
  ASSERT_FALSE(f.scene.white.has_value());
  const cv::Mat p = RenderScene(f.scene).polarized;
  // Dark field, unloaded: background and grain interiors 0, the band at its level.
  int band = 0, interior = 0;
  for (const Grain& g : f.scene.grains) {
    const int x = static_cast<int>(std::lround(g.x_px)), y = static_cast<int>(std::lround(g.y_px));
    if (x < 0 || y < 0 || x >= p.cols || y >= p.rows) continue;
    EXPECT_EQ(p.at<float>(y, x), 0.0f) << g.id;
    ++interior;
    const int xr = static_cast<int>(std::lround(g.x_px + g.radius_px - 1.5));
    if (xr < p.cols && PixelCoverage(g.x_px, g.y_px, g.radius_px, xr, y) == 1.0 &&
        PixelCoverage(g.x_px, g.y_px, g.radius_px - 3.0, xr, y) == 0.0) {
      EXPECT_EQ(p.at<float>(y, xr), 0.12f) << g.id;
      ++band;
    }
  }
  EXPECT_GT(interior, 100);
  EXPECT_GT(band, 20);
}

TEST(CrowdedFrame, DeterministicForASeed) {
  CrowdedFrameOptions o = Small(0.86, 9);
  o.loaded = true;
  const nlohmann::json a = SceneToJson(CrowdedFrameScene(o));
  EXPECT_EQ(SceneToJson(CrowdedFrameScene(o)), a);
  o.seed = 10;
  EXPECT_NE(SceneToJson(CrowdedFrameScene(o)), a);
}

TEST(CrowdedFrame, EffectsFollowTheOptions) {
  CrowdedFrameOptions o = Small(0.7, 1);
  o.illumination_amplitude = 0.4;
  o.vignette_strength = 0.3;
  o.blur_sigma_px = 1.0;
  o.noise_sigma = 0.01;
  o.rim_width_px = 2.0;
  const Scene s = CrowdedFrameScene(o);
  std::vector<EffectType> types;
  for (const Effect& e : s.effects) types.push_back(e.type);
  EXPECT_EQ(types, (std::vector<EffectType>{EffectType::kRim, EffectType::kIlluminationGradient,
                                            EffectType::kVignette, EffectType::kBlur,
                                            EffectType::kGaussianNoise}));
  EXPECT_EQ(s.effects[0].images, std::vector<ImageKind>{ImageKind::kPolarized});
  EXPECT_TRUE(CrowdedFrameScene(Small(0.7, 1)).effects.empty());
}

TEST(CrowdedFrame, OptionsRoundTripThroughJson) {
  CrowdedFrameOptions o = Small(0.83, 4);
  o.field = Field::kBright;
  o.grain = {0.9};
  const nlohmann::json j = CrowdedFrameOptionsToJson(o);
  EXPECT_EQ(CrowdedFrameOptionsToJson(CrowdedFrameOptionsFromJson(j, "o.json")), j);
  nlohmann::json bad = j;
  bad["phi"] = 0.8;
  EXPECT_THROW(CrowdedFrameOptionsFromJson(bad, "o.json"), std::runtime_error);
}

using CheckCase = testing::OptionsCheckCase<CrowdedFrameOptions>;
class CrowdedFrameCheck : public ::testing::TestWithParam<CheckCase> {};

TEST_P(CrowdedFrameCheck, NamesFieldAndBound) {
  CrowdedFrameOptions o;
  GetParam().mutate(o);
  testing::ExpectCheckNamesField(o, "CrowdedFrameOptions", GetParam());
}

INSTANTIATE_TEST_SUITE_P(
    Bounds,
    CrowdedFrameCheck,
    ::testing::Values(
        CheckCase{"width", [](CrowdedFrameOptions& o) { o.width_px = 8; }, "width_px"},
        CheckCase{"height", [](CrowdedFrameOptions& o) { o.height_px = 70000; }, "height_px"},
        CheckCase{"scale", [](CrowdedFrameOptions& o) { o.px_per_mm = 0; }, "px_per_mm"},
        CheckCase{"small", [](CrowdedFrameOptions& o) { o.small_radius_px = 1; },
                  "small_radius_px"},
        CheckCase{"large", [](CrowdedFrameOptions& o) { o.large_radius_px = 10; },
                  "large_radius_px"},
        CheckCase{"ratio", [](CrowdedFrameOptions& o) { o.small_per_large = -1; },
                  "small_per_large"},
        CheckCase{"phi low", [](CrowdedFrameOptions& o) { o.phi_in_view = 0.4; }, "phi_in_view"},
        CheckCase{"phi high", [](CrowdedFrameOptions& o) { o.phi_in_view = 0.95; }, "phi_in_view"},
        CheckCase{"loaded unjammed",
                  [](CrowdedFrameOptions& o) {
                    o.loaded = true;
                    o.phi_in_view = 0.8;
                  },
                  "phi_in_view"},
        CheckCase{"tolerance", [](CrowdedFrameOptions& o) { o.phi_tolerance = 0.1; },
                  "phi_tolerance"},
        CheckCase{"attempts", [](CrowdedFrameOptions& o) { o.max_attempts = 0; }, "max_attempts"},
        CheckCase{"pressure", [](CrowdedFrameOptions& o) { o.pressure_N_per_m = 0; },
                  "pressure_N_per_m"},
        CheckCase{"no image", [](CrowdedFrameOptions& o) { o.white = o.polarized = o.uv = false; },
                  "white"},
        CheckCase{"bit depth", [](CrowdedFrameOptions& o) { o.bit_depth = 12; }, "bit_depth"},
        CheckCase{"background",
                  [](CrowdedFrameOptions& o) {
                    o.background = {0.5, 0.5};
                  },
                  "background"},
        CheckCase{"grain value", [](CrowdedFrameOptions& o) { o.grain = {1.5}; }, "grain"},
        CheckCase{"grain size",
                  [](CrowdedFrameOptions& o) {
                    o.grain = {0.1, 0.2, 0.3};
                  },
                  "grain"},
        CheckCase{"rim width", [](CrowdedFrameOptions& o) { o.rim_width_px = 17; }, "rim_width_px"},
        CheckCase{"rim level", [](CrowdedFrameOptions& o) { o.rim_level = -0.1; }, "rim_level"},
        CheckCase{"gradient", [](CrowdedFrameOptions& o) { o.illumination_amplitude = 1.5; },
                  "illumination_amplitude"},
        CheckCase{"vignette", [](CrowdedFrameOptions& o) { o.vignette_strength = 2; },
                  "vignette_strength"},
        CheckCase{"blur", [](CrowdedFrameOptions& o) { o.blur_sigma_px = -1; }, "blur_sigma_px"},
        CheckCase{"noise", [](CrowdedFrameOptions& o) { o.noise_sigma = 2; }, "noise_sigma"},
        CheckCase{"virtual cell too wide",
                  [](CrowdedFrameOptions& o) {
                    o.width_px = 60000;  // 8 x 500 px a side: 68000 / 0.95 > 65535
                    o.small_radius_px = 100;
                    o.large_radius_px = 500;
                  },
                  "width_px"},
        CheckCase{"too many grains",
                  [](CrowdedFrameOptions& o) {
                    o.width_px = o.height_px = 20000;
                    o.small_radius_px = o.large_radius_px = 8;
                  },
                  "small_radius_px"}));

}  // namespace
}  // namespace fringe
