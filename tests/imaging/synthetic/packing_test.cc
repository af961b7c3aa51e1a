#include "imaging/synthetic/packing.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <ostream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "imaging/synthetic/scene.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
// The brief's force-balance target; FIRE converges to ~1e-10 (round-off of the coordinates).
constexpr double kBalanceTol = 1e-6;
// The compress protocol stops within PackingOptions::pressure_tolerance (default 1%).
constexpr double kPressureTol = 0.01;
// Overlaps at the default target (100 N/m at 2.5e4 N/m) are ~0.5% of a radius on average.
constexpr double kMaxOverlapFraction = 0.05;
// Angles and positions are computed from the same doubles: only round-off separates them.
constexpr double kAngleTol = 1e-12;

// A small image (800 x 600 px at 4 px/mm: radii 25.4 and 31.75 px) that fits 120 grains for
// phi >= 0.63 and relaxes in milliseconds. Seed fixed: every test here is deterministic.
PackingOptions SmallOptions() {
  PackingOptions o;
  o.grains = 120;
  o.phi = 0.75;
  o.seed = 7;
  o.width_px = 800;
  o.height_px = 600;
  o.px_per_mm = 4.0;
  return o;
}

PackingOptions FixedOptions(double phi) {
  PackingOptions o = SmallOptions();
  o.protocol = PackingProtocol::kFixed;
  o.phi = phi;
  return o;
}

const PackingResult& Compressed() {
  static const PackingResult result = MakePacking(SmallOptions());
  return result;
}
const PackingResult& FixedLoose() {
  static const PackingResult result = MakePacking(FixedOptions(0.70));
  return result;
}
const PackingResult& FixedJammed() {
  static const PackingResult result = MakePacking(FixedOptions(0.88));
  return result;
}

// docs/physics.md, "Grain pressure, energy and G²": P = sum F_n / (2 pi R), R in m.
double PressureNPerM(const Grain& grain, double px_per_mm) {
  double sum = 0.0;
  for (const Contact& c : grain.contacts) sum += c.normal_N;
  return sum / (2.0 * kPi * grain.radius_px / px_per_mm * 1e-3);
}

// Mean over force-bearing grains (>= 2 contacts).
double MeanPressureNPerM(const Scene& scene) {
  double sum = 0.0;
  int n = 0;
  for (const Grain& g : scene.grains) {
    if (g.contacts.size() < 2) continue;
    sum += PressureNPerM(g, scene.image.px_per_mm);
    ++n;
  }
  return n > 0 ? sum / n : 0.0;
}

// |sum f| / sum |f| of one grain's contact forces (normal only: the packing is frictionless).
double RelativeImbalance(const Grain& grain) {
  double fx = 0.0, fy = 0.0, magnitude = 0.0;
  for (const Contact& c : grain.contacts) {
    fx -= c.normal_N * std::cos(c.angle_rad);
    fy -= c.normal_N * std::sin(c.angle_rad);
    magnitude += std::abs(c.normal_N);
  }
  return magnitude > 0.0 ? std::hypot(fx, fy) / magnitude : 0.0;
}

double GrainArea(const Scene& scene) {
  double area = 0.0;
  for (const Grain& g : scene.grains) area += kPi * g.radius_px * g.radius_px;
  return area;
}

double CellArea(const Cell& c) { return (c.x_right - c.x_left) * (c.y_bottom - c.y_top); }

double Wrap(double angle) { return std::remainder(angle, 2.0 * kPi); }

// Contact force from an overlap in px at stiffness k (N/m): F = k overlap_m.
double ForceN(double overlap_px, double stiffness_N_per_m, double px_per_mm) {
  return stiffness_N_per_m * overlap_px / px_per_mm * 1e-3;
}

double MeanContactForceN(const Scene& scene) {
  double sum = 0.0;
  int n = 0;
  for (const Grain& g : scene.grains) {
    for (const Contact& c : g.contacts) {
      sum += c.normal_N;
      ++n;
    }
  }
  return n > 0 ? sum / n : 0.0;
}

TEST(PackingProtocol, RoundTripsThroughStrings) {
  for (PackingProtocol p : {PackingProtocol::kCompress, PackingProtocol::kFixed}) {
    EXPECT_EQ(PackingProtocolFromString(ToString(p)), p);
  }
  EXPECT_EQ(ToString(PackingProtocol::kCompress), "compress");
  EXPECT_EQ(ToString(PackingProtocol::kFixed), "fixed");
  EXPECT_THROW(PackingProtocolFromString("squeeze"), std::invalid_argument);
}

TEST(PackingOptions, DefaultsPassCheck) {
  EXPECT_NO_THROW(PackingOptions().Check());
  EXPECT_NO_THROW(SmallOptions().Check());
}

using CheckCase = testing::OptionsCheckCase<PackingOptions>;

class PackingOptionsCheck : public ::testing::TestWithParam<CheckCase> {};

TEST_P(PackingOptionsCheck, NamesTheField) {
  PackingOptions o = SmallOptions();
  GetParam().mutate(o);
  testing::ExpectCheckNamesField(o, "PackingOptions", GetParam());
  // MakePacking checks too.
  EXPECT_THROW(MakePacking(o), std::invalid_argument);
}

INSTANTIATE_TEST_SUITE_P(
    Bounds,
    PackingOptionsCheck,
    ::testing::Values(
        CheckCase{"NoGrains", [](PackingOptions& o) { o.grains = 0; }, "grains"},
        CheckCase{"NegativeGrains", [](PackingOptions& o) { o.grains = -3; }, "grains"},
        CheckCase{"ZeroPhi", [](PackingOptions& o) { o.phi = 0.0; }, "phi"},
        CheckCase{"PhiAboveOne", [](PackingOptions& o) { o.phi = 1.2; }, "phi"},
        CheckCase{"NanPhi", [](PackingOptions& o) { o.phi = std::nan(""); }, "phi"},
        CheckCase{"PhiTooLowForImage", [](PackingOptions& o) { o.phi = 0.5; }, "phi"},
        CheckCase{"ZeroWidth", [](PackingOptions& o) { o.width_px = 0; }, "width_px"},
        CheckCase{"HugeHeight", [](PackingOptions& o) { o.height_px = 70000; }, "height_px"},
        CheckCase{"ZeroScale", [](PackingOptions& o) { o.px_per_mm = 0.0; }, "px_per_mm"},
        CheckCase{"InfiniteScale",
                  [](PackingOptions& o) { o.px_per_mm = std::numeric_limits<double>::infinity(); },
                  "px_per_mm"},
        CheckCase{"ZeroDiameter", [](PackingOptions& o) { o.small_diameter_mm = 0.0; },
                  "small_diameter_mm"},
        CheckCase{"SubPixelDiameter", [](PackingOptions& o) { o.small_diameter_mm = 0.1; },
                  "small_diameter_mm"},
        CheckCase{"RatioBelowOne", [](PackingOptions& o) { o.diameter_ratio = 0.9; },
                  "diameter_ratio"},
        CheckCase{"NegativeNumberRatio", [](PackingOptions& o) { o.small_per_large = -1.0; },
                  "small_per_large"},
        CheckCase{"NegativePressure", [](PackingOptions& o) { o.pressure_N_per_m = -1.0; },
                  "pressure_N_per_m"},
        CheckCase{"UnresolvablePressure", [](PackingOptions& o) { o.pressure_N_per_m = 1e-3; },
                  "pressure_N_per_m"},
        CheckCase{"CrushingPressure", [](PackingOptions& o) { o.pressure_N_per_m = 1e4; },
                  "pressure_N_per_m"},
        CheckCase{"ZeroPressureTolerance", [](PackingOptions& o) { o.pressure_tolerance = 0.0; },
                  "pressure_tolerance"},
        CheckCase{"ZeroStiffness", [](PackingOptions& o) { o.stiffness_N_per_m = 0.0; },
                  "stiffness_N_per_m"},
        CheckCase{"ZeroForceTolerance", [](PackingOptions& o) { o.force_tolerance = 0.0; },
                  "force_tolerance"},
        CheckCase{"LooseForceTolerance", [](PackingOptions& o) { o.force_tolerance = 0.5; },
                  "force_tolerance"},
        CheckCase{"NoIterations", [](PackingOptions& o) { o.max_iterations = 0; },
                  "max_iterations"},
        CheckCase{"NoStages", [](PackingOptions& o) { o.max_compression_stages = 0; },
                  "max_compression_stages"},
        CheckCase{"CellNarrowerThanAGrain",
                  [](PackingOptions& o) {
                    o.grains = 1;
                    o.phi = 0.7;
                  },
                  "phi"}),
    [](const ::testing::TestParamInfo<CheckCase>& info) { return info.param.name; });

// The message for a cell that does not fit names the smallest phi that does, and that phi is
// right: it passes, and a slightly smaller one does not.
TEST(PackingOptions, CellTooLargeNamesTheMinimumPhi) {
  PackingOptions o;  // 1000 grains on 5184 x 3456 at 9.4 px/mm
  o.phi = 0.30;
  std::string message;
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    message = e.what();
  }
  ASSERT_FALSE(message.empty());
  EXPECT_EQ(message.rfind("PackingOptions.phi = 0.3: ", 0), 0u) << message;
  EXPECT_NE(message.find("1000 grains"), std::string::npos) << message;
  EXPECT_NE(message.find("5184 x 3456"), std::string::npos) << message;
  const size_t at = message.find("at least ");
  ASSERT_NE(at, std::string::npos) << message;
  const double phi_min = std::stod(message.substr(at + 9));
  EXPECT_GT(phi_min, 0.30);
  EXPECT_LT(phi_min, 0.95);
  o.phi = phi_min;
  EXPECT_NO_THROW(o.Check());
  o.phi = phi_min - 0.002;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

TEST(PackingOptions, JsonRoundTrips) {
  PackingOptions o = SmallOptions();
  o.seed = 123456789012345ULL;
  o.protocol = PackingProtocol::kFixed;
  o.pressure_N_per_m = 42.0;
  o.max_iterations = 777;
  const nlohmann::json json = PackingOptionsToJson(o);
  EXPECT_EQ(PackingOptionsToJson(PackingOptionsFromJson(json, "test")), json);
  EXPECT_EQ(PackingOptionsFromJson(json, "test").seed, o.seed);

  nlohmann::json unknown = json;
  unknown["grain"] = 3;
  try {
    PackingOptionsFromJson(unknown, "opts.json");
    FAIL() << "unknown key accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "opts.json: /grain: unknown key");
  }
  nlohmann::json wrong_type = json;
  wrong_type["phi"] = "dense";
  EXPECT_THROW(PackingOptionsFromJson(wrong_type, "test"), std::runtime_error);
}

class PackingCounts : public ::testing::TestWithParam<int> {};

// large = round(N / 4.3), the rest small; radii from 12.7 mm x 1.25 at 4 px/mm.
TEST_P(PackingCounts, NumberRatioAndRadiiAreExact) {
  PackingOptions o = FixedOptions(0.5);
  o.width_px = 1600;  // room for 147 grains at phi = 0.5
  o.height_px = 1200;
  o.grains = GetParam();
  o.pressure_N_per_m = 0.0;
  const PackingResult result = MakePacking(o);
  const int expected_large = static_cast<int>(std::lround(o.grains / 4.3));
  const double r_small = 12.7 * 4.0 / 2.0;    // 25.4 px
  const double r_large = 15.875 * 4.0 / 2.0;  // 31.75 px
  ASSERT_EQ(static_cast<int>(result.scene.grains.size()), o.grains);
  int small = 0, large = 0;
  for (size_t i = 0; i < result.scene.grains.size(); ++i) {
    const Grain& g = result.scene.grains[i];
    EXPECT_EQ(g.id, static_cast<int>(i));
    if (std::abs(g.radius_px - r_small) < 1e-12) {
      ++small;
    } else if (std::abs(g.radius_px - r_large) < 1e-12) {
      ++large;
    } else {
      ADD_FAILURE() << "grain " << i << " radius " << g.radius_px;
    }
    EXPECT_GE(g.theta_rad, 0.0);
    EXPECT_LT(g.theta_rad, kPi);
  }
  EXPECT_EQ(large, expected_large);
  EXPECT_EQ(small, o.grains - expected_large);
  EXPECT_EQ(result.report.large_grains, expected_large);
  EXPECT_EQ(result.report.small_grains, o.grains - expected_large);
}

INSTANTIATE_TEST_SUITE_P(Sizes, PackingCounts, ::testing::Values(2, 43, 60, 120, 147));

TEST(Packing, SceneCarriesGeometryCellAndDefaultImages) {
  const PackingOptions o = SmallOptions();
  const Scene& scene = Compressed().scene;
  EXPECT_EQ(scene.image.width, o.width_px);
  EXPECT_EQ(scene.image.height, o.height_px);
  EXPECT_EQ(scene.image.px_per_mm, o.px_per_mm);
  ASSERT_TRUE(scene.cell.has_value());
  EXPECT_TRUE(scene.white.has_value());
  EXPECT_TRUE(scene.polarized.has_value());
  EXPECT_TRUE(scene.uv.has_value());
  EXPECT_TRUE(scene.effects.empty());
  EXPECT_FALSE(scene.allow_unbalanced);
  EXPECT_EQ(scene.material.fringe_value_N_per_m, Material().fringe_value_N_per_m);
}

// The cell at the requested phi: centred on the image centre ((W - 1) / 2, (H - 1) / 2 with pixel
// centres on integers), the image's aspect ratio, grain area / cell area = phi, within a 2%
// margin of the image.
TEST(Packing, FixedCellIsCentredWithImageAspectAndRequestedPhi) {
  const PackingOptions o = FixedOptions(0.70);
  const PackingResult& result = FixedLoose();
  const Cell& c = *result.scene.cell;
  EXPECT_NEAR(0.5 * (c.x_left + c.x_right), 0.5 * (o.width_px - 1), 1e-9);
  EXPECT_NEAR(0.5 * (c.y_top + c.y_bottom), 0.5 * (o.height_px - 1), 1e-9);
  EXPECT_NEAR((c.x_right - c.x_left) / (c.y_bottom - c.y_top),
              static_cast<double>(o.width_px) / o.height_px, 1e-12);
  EXPECT_NEAR(GrainArea(result.scene) / CellArea(c), 0.70, 1e-12);
  EXPECT_EQ(result.report.phi_final, 0.70);
  EXPECT_EQ(result.report.phi_requested, 0.70);
  EXPECT_GE(c.x_left, 0.02 * o.width_px - 0.5);
  EXPECT_LE(c.x_right, 0.98 * o.width_px - 0.5);
  EXPECT_GE(c.y_top, 0.02 * o.height_px - 0.5);
  EXPECT_LE(c.y_bottom, 0.98 * o.height_px - 0.5);
}

// Every grain inside the walls, up to its (small) wall overlap at the target pressure; and any
// grain that crosses a wall lists a contact with it (at 0.88 overlaps are larger, ~10%).
TEST(Packing, GrainsStayInsideTheCell) {
  for (const PackingResult* result : {&Compressed(), &FixedJammed()}) {
    const Cell& c = *result->scene.cell;
    const bool at_target = result == &Compressed();
    for (const Grain& g : result->scene.grains) {
      const double protrusion[4] = {
          c.x_left - (g.x_px - g.radius_px), g.x_px + g.radius_px - c.x_right,
          c.y_top - (g.y_px - g.radius_px), g.y_px + g.radius_px - c.y_bottom};
      const Wall walls[4] = {Wall::kLeft, Wall::kRight, Wall::kTop, Wall::kBottom};
      for (int w = 0; w < 4; ++w) {
        if (at_target) {
          EXPECT_LT(protrusion[w], kMaxOverlapFraction * g.radius_px) << "grain " << g.id;
        }
        if (protrusion[w] <= 1e-6 * g.radius_px) continue;
        bool listed = false;
        for (const Contact& contact : g.contacts) listed = listed || contact.wall == walls[w];
        EXPECT_TRUE(listed) << "grain " << g.id << " crosses the " << ToString(walls[w])
                            << " wall by " << protrusion[w] << " px without a contact";
      }
    }
  }
}

TEST(Packing, ForcesBalanceOnEveryGrain) {
  for (const PackingResult* result : {&Compressed(), &FixedJammed()}) {
    double worst = 0.0;
    for (const Grain& g : result->scene.grains) {
      const double imbalance = RelativeImbalance(g);
      EXPECT_LT(imbalance, kBalanceTol) << "grain " << g.id;
      worst = std::max(worst, imbalance);
    }
    EXPECT_NEAR(result->report.max_imbalance_relative, worst, 1e-3 * worst + 1e-300);
    EXPECT_LT(result->report.max_imbalance_relative, kBalanceTol);
    EXPECT_TRUE(result->report.converged);
    // The scene validator agrees, even at a tolerance 1000x tighter than its default.
    Scene strict = result->scene;
    strict.force_balance_tolerance = kBalanceTol;
    EXPECT_NO_THROW(ValidateScene(strict, "packing"));
  }
}

// i lists j iff j lists i, with the same force and opposite angles.
TEST(Packing, ContactsAreSymmetric) {
  for (const PackingResult* result : {&Compressed(), &FixedJammed()}) {
    const Scene& scene = result->scene;
    std::map<std::pair<int, int>, const Contact*> by_pair;
    int grain_contacts = 0;
    for (const Grain& g : scene.grains) {
      for (const Contact& c : g.contacts) {
        EXPECT_GT(c.angle_rad, -kPi);
        EXPECT_LE(c.angle_rad, kPi);
        EXPECT_EQ(c.tangential_N, 0.0);
        EXPECT_GT(c.normal_N, 0.0);
        if (c.wall != Wall::kNone) {
          EXPECT_EQ(c.partner_id, -1);
          continue;
        }
        ASSERT_GE(c.partner_id, 0);
        ASSERT_LT(c.partner_id, static_cast<int>(scene.grains.size()));
        EXPECT_NE(c.partner_id, g.id);
        EXPECT_TRUE(by_pair.emplace(std::make_pair(g.id, c.partner_id), &c).second)
            << "grain " << g.id << " lists " << c.partner_id << " twice";
        ++grain_contacts;
      }
    }
    EXPECT_GT(grain_contacts, 0);
    for (const auto& [ids, c] : by_pair) {
      const auto mirror = by_pair.find({ids.second, ids.first});
      ASSERT_NE(mirror, by_pair.end()) << ids.first << " lists " << ids.second << " but not back";
      EXPECT_EQ(mirror->second->normal_N, c->normal_N);
      EXPECT_NEAR(Wrap(mirror->second->angle_rad - c->angle_rad - kPi), 0.0, kAngleTol);
    }
  }
}

// Contact forces follow from the geometry: F = k overlap, at the angle of the partner's centre;
// and no overlapping pair is missing (brute force over all pairs, against the neighbour grid).
TEST(Packing, ContactForcesFollowFromOverlaps) {
  const PackingOptions o = SmallOptions();
  const Scene& scene = Compressed().scene;
  const double mean_force = MeanContactForceN(scene);
  ASSERT_GT(mean_force, 0.0);
  // Positions are stored in image coordinates (cell centre + offset): ~1e-13 px of round-off.
  const double force_tol = ForceN(1e-10, o.stiffness_N_per_m, o.px_per_mm);
  for (const Grain& g : scene.grains) {
    std::map<int, const Contact*> listed;
    for (const Contact& c : g.contacts) {
      if (c.wall == Wall::kNone) listed[c.partner_id] = &c;
    }
    for (const Grain& h : scene.grains) {
      if (h.id == g.id) continue;
      const double dx = h.x_px - g.x_px, dy = h.y_px - g.y_px;
      const double overlap = g.radius_px + h.radius_px - std::hypot(dx, dy);
      const double force = ForceN(overlap, o.stiffness_N_per_m, o.px_per_mm);
      const auto it = listed.find(h.id);
      if (it == listed.end()) {
        // Unlisted: apart, or carrying a negligible force (dropped below 1e-9 x the mean).
        EXPECT_LT(force, 1e-9 * mean_force + force_tol) << g.id << "-" << h.id;
        continue;
      }
      EXPECT_NEAR(it->second->normal_N, force, 1e-9 * force + force_tol) << g.id << "-" << h.id;
      EXPECT_NEAR(Wrap(it->second->angle_rad - std::atan2(dy, dx)), 0.0, 1e-9);
    }
  }
}

// A wall contact sits at the rim point facing its wall and carries k x the wall overlap.
TEST(Packing, WallContactsPointAtTheirWall) {
  const PackingOptions o = SmallOptions();
  const Scene& scene = Compressed().scene;
  const Cell& cell = *scene.cell;
  int walls = 0;
  for (const Grain& g : scene.grains) {
    for (const Contact& c : g.contacts) {
      if (c.wall == Wall::kNone) continue;
      ++walls;
      double angle = 0.0, overlap = 0.0;
      switch (c.wall) {
        case Wall::kLeft:
          angle = kPi;
          overlap = cell.x_left - (g.x_px - g.radius_px);
          break;
        case Wall::kRight:
          angle = 0.0;
          overlap = g.x_px + g.radius_px - cell.x_right;
          break;
        case Wall::kTop:
          angle = -0.5 * kPi;
          overlap = cell.y_top - (g.y_px - g.radius_px);
          break;
        case Wall::kBottom:
          angle = 0.5 * kPi;
          overlap = g.y_px + g.radius_px - cell.y_bottom;
          break;
        case Wall::kNone:
          break;
      }
      EXPECT_NEAR(c.angle_rad, angle, kAngleTol) << "grain " << g.id;
      EXPECT_GT(overlap, 0.0) << "grain " << g.id;
      EXPECT_NEAR(c.normal_N, ForceN(overlap, o.stiffness_N_per_m, o.px_per_mm),
                  1e-9 * c.normal_N + ForceN(1e-10, o.stiffness_N_per_m, o.px_per_mm));
    }
  }
  EXPECT_GT(walls, 0);  // a confined packing under pressure pushes on its walls
}

TEST(Packing, OverlapsAreSmallAtTargetPressure) {
  const Scene& scene = Compressed().scene;
  double worst = 0.0;
  for (const Grain& g : scene.grains) {
    for (const Grain& h : scene.grains) {
      if (h.id <= g.id) continue;
      const double overlap =
          g.radius_px + h.radius_px - std::hypot(h.x_px - g.x_px, h.y_px - g.y_px);
      worst = std::max(worst, overlap / std::min(g.radius_px, h.radius_px));
    }
  }
  EXPECT_GT(worst, 0.0);
  EXPECT_LT(worst, kMaxOverlapFraction);
  EXPECT_NEAR(Compressed().report.max_overlap_fraction, worst, 1e-9);
}

struct PressureCase {
  double pressure_N_per_m;
  std::uint64_t seed;
};

void PrintTo(const PressureCase& c, std::ostream* os) {
  *os << c.pressure_N_per_m << " N/m, seed " << c.seed;
}

class PackingCompress : public ::testing::TestWithParam<PressureCase> {};

// The mean grain pressure, recomputed from the contacts (docs/physics.md, "Grain pressure, energy
// and G²"), is within 1% of the target; the walls closed (phi rose) and the report's phi is the
// cell's.
TEST_P(PackingCompress, ReachesTargetPressure) {
  PackingOptions o = SmallOptions();
  o.pressure_N_per_m = GetParam().pressure_N_per_m;
  o.seed = GetParam().seed;
  const PackingResult result = MakePacking(o);
  const double pressure = MeanPressureNPerM(result.scene);
  EXPECT_NEAR(pressure, o.pressure_N_per_m, kPressureTol * o.pressure_N_per_m);
  EXPECT_NEAR(result.report.mean_pressure_N_per_m, pressure, 1e-9 * pressure);
  EXPECT_TRUE(result.report.target_pressure_reached);
  EXPECT_TRUE(result.report.converged);
  EXPECT_GT(result.report.phi_final, o.phi);
  EXPECT_NEAR(result.report.phi_final, GrainArea(result.scene) / CellArea(*result.scene.cell),
              1e-12);
  for (const Grain& g : result.scene.grains) {
    EXPECT_LT(RelativeImbalance(g), kBalanceTol) << "grain " << g.id;
  }
}

INSTANTIATE_TEST_SUITE_P(Targets,
                         PackingCompress,
                         ::testing::Values(PressureCase{100.0, 7},
                                           PressureCase{100.0, 8},
                                           PressureCase{100.0, 14},
                                           PressureCase{20.0, 7},
                                           PressureCase{500.0, 7}),
                         [](const ::testing::TestParamInfo<PressureCase>& info) {
                           return "P" +
                                  std::to_string(static_cast<int>(info.param.pressure_N_per_m)) +
                                  "Seed" + std::to_string(info.param.seed);
                         });

TEST(Packing, CompressWithZeroPressureKeepsPhi) {
  PackingOptions o = SmallOptions();
  o.pressure_N_per_m = 0.0;
  const PackingResult result = MakePacking(o);
  EXPECT_EQ(result.report.phi_final, o.phi);
  EXPECT_EQ(result.report.stages, 1);
  EXPECT_TRUE(result.report.target_pressure_reached);
}

// Below jamming a fixed cell relaxes to no overlaps at all: no forces.
TEST(Packing, FixedBelowJammingCarriesNoForce) {
  const PackingResult& result = FixedLoose();
  const Scene& scene = result.scene;
  for (const Grain& g : scene.grains) {
    EXPECT_TRUE(g.contacts.empty()) << "grain " << g.id;
    for (const Grain& h : scene.grains) {
      if (h.id <= g.id) continue;
      const double overlap =
          g.radius_px + h.radius_px - std::hypot(h.x_px - g.x_px, h.y_px - g.y_px);
      EXPECT_LT(overlap, 1e-9 * g.radius_px) << g.id << "-" << h.id;
    }
  }
  EXPECT_EQ(result.report.mean_pressure_N_per_m, 0.0);
  EXPECT_EQ(result.report.rattlers, static_cast<int>(scene.grains.size()));
  EXPECT_TRUE(result.report.converged);
}

// Above jamming the same protocol gives a jammed, force-bearing packing: load on nearly every
// grain and about the isostatic coordination (Z = 4 for frictionless disks, a little more when
// compressed past jamming and with walls).
TEST(Packing, FixedAboveJammingIsJammed) {
  const PackingResult& result = FixedJammed();
  EXPECT_EQ(result.report.phi_final, 0.88);
  EXPECT_GT(MeanPressureNPerM(result.scene), 100.0);
  EXPECT_GE(result.report.mean_coordination, 4.0);
  EXPECT_LE(result.report.mean_coordination, 6.0);
  EXPECT_LT(result.report.rattlers, static_cast<int>(0.1 * result.scene.grains.size()));
  int loaded = 0;
  for (const Grain& g : result.scene.grains) loaded += g.Loaded() ? 1 : 0;
  EXPECT_GT(loaded, static_cast<int>(0.9 * result.scene.grains.size()));
}

// The energy minimum of harmonic contacts does not depend on the stiffness: doubling k leaves the
// positions alone and doubles every force.
TEST(Packing, ForcesScaleWithStiffness) {
  PackingOptions o = FixedOptions(0.88);
  o.stiffness_N_per_m *= 2.0;
  const PackingResult stiff = MakePacking(o);
  const Scene& soft = FixedJammed().scene;
  ASSERT_EQ(stiff.scene.grains.size(), soft.grains.size());
  for (size_t i = 0; i < soft.grains.size(); ++i) {
    EXPECT_EQ(stiff.scene.grains[i].x_px, soft.grains[i].x_px);
    EXPECT_EQ(stiff.scene.grains[i].y_px, soft.grains[i].y_px);
    ASSERT_EQ(stiff.scene.grains[i].contacts.size(), soft.grains[i].contacts.size());
    for (size_t c = 0; c < soft.grains[i].contacts.size(); ++c) {
      EXPECT_NEAR(stiff.scene.grains[i].contacts[c].normal_N,
                  2.0 * soft.grains[i].contacts[c].normal_N,
                  1e-12 * stiff.scene.grains[i].contacts[c].normal_N);
    }
  }
  EXPECT_NEAR(stiff.report.mean_pressure_N_per_m, 2.0 * FixedJammed().report.mean_pressure_N_per_m,
              1e-9 * stiff.report.mean_pressure_N_per_m);
}

TEST(Packing, IsDeterministic) {
  const PackingResult again = MakePacking(SmallOptions());
  EXPECT_EQ(SceneToJson(again.scene), SceneToJson(Compressed().scene));
  EXPECT_EQ(PackingReportToJson(again.report), PackingReportToJson(Compressed().report));

  PackingOptions other = SmallOptions();
  other.seed = 8;
  const PackingResult different = MakePacking(other);
  int moved = 0;
  for (size_t i = 0; i < different.scene.grains.size(); ++i) {
    const Grain& a = different.scene.grains[i];
    const Grain& b = Compressed().scene.grains[i];
    if (std::hypot(a.x_px - b.x_px, a.y_px - b.y_px) > 1.0 || a.theta_rad != b.theta_rad) ++moved;
  }
  EXPECT_GT(moved, static_cast<int>(0.9 * different.scene.grains.size()));
}

TEST(Packing, ReportsProgressAfterEveryStage) {
  PackingOptions o = SmallOptions();
  std::vector<PackingProgress> stages;
  o.progress = [&](const PackingProgress& p) { stages.push_back(p); };
  const PackingResult result = MakePacking(o);
  ASSERT_EQ(static_cast<int>(stages.size()), result.report.stages);
  ASSERT_GE(stages.size(), 2u);  // 0.75 is unjammed: at least one compression
  EXPECT_EQ(stages.front().stage, 0);
  EXPECT_EQ(stages.front().phi, o.phi);
  long long iterations = 0;
  for (size_t i = 0; i < stages.size(); ++i) {
    EXPECT_EQ(stages[i].stage, static_cast<int>(i));
    iterations += stages[i].fire_iterations;
  }
  EXPECT_EQ(iterations, result.report.fire_iterations);
  EXPECT_EQ(stages.back().phi, result.report.phi_final);
  EXPECT_NEAR(stages.back().mean_pressure_N_per_m, result.report.mean_pressure_N_per_m, 1e-9);
}

TEST(Packing, SavedSceneLoadsBackAndValidates) {
  testing::TempDir dir;
  const std::string path = dir.File("packing.json");
  SaveScene(Compressed().scene, path);
  const Scene loaded = LoadScene(path);  // validates the force balance
  ASSERT_EQ(loaded.grains.size(), Compressed().scene.grains.size());
  for (size_t i = 0; i < loaded.grains.size(); ++i) {
    EXPECT_EQ(loaded.grains[i].contacts.size(), Compressed().scene.grains[i].contacts.size());
  }
  ASSERT_TRUE(loaded.cell.has_value());
  EXPECT_DOUBLE_EQ(loaded.cell->x_left, Compressed().scene.cell->x_left);
}

}  // namespace
}  // namespace fringe
