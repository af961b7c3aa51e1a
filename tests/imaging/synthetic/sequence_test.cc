// The shear sequence generator: exact strain schedule and walls, relaxed balanced steps, the
// orientation rule, and the truth and grain tables written per step. Every packing here is made
// with a fixed seed (stated), so every test is deterministic.
#include "imaging/synthetic/sequence.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <vector>

#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/scene.h"
#include "tests/testing/test_util.h"
#include "util/json_reader.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Walls come from exp(strain) directly: only round-off separates them from the closed form.
constexpr double kWallTolPx = 1e-9;
// FIRE converges to ~1e-10 of the mean contact force; ValidateScene's default tolerance is 1e-3.
constexpr double kBalanceRelative = 1e-6;

// 60 grains at 4 px/mm in 800 x 600 px, compressed to 100 N/m; seed 11.
const Scene& SmallPacking() {
  static const Scene scene = [] {
    PackingOptions o;
    o.grains = 60;
    o.phi = 0.78;
    o.seed = 11;
    o.width_px = 800;
    o.height_px = 600;
    o.px_per_mm = 4.0;
    return MakePacking(o).scene;
  }();
  return scene;
}

SequenceOptions ShortOptions() {
  SequenceOptions o;
  o.cycles = 1;
  o.amplitude = 0.01;
  o.strain_step = 0.0025;
  return o;
}

std::vector<SequenceStep> Shear(const Scene& scene, const SequenceOptions& options) {
  std::vector<SequenceStep> steps;
  MakeSequence(scene, options, [&](const SequenceStep& s) { steps.push_back(s); });
  return steps;
}

TEST(Sequence, StrainScheduleWallsAndDirections) {
  const SequenceOptions o = ShortOptions();
  const std::vector<SequenceStep> steps = Shear(SmallPacking(), o);
  ASSERT_EQ(static_cast<int>(steps.size()), o.StepCount());
  ASSERT_EQ(steps.size(), 9u);  // 0, 4 steps up to 0.01, 4 back to 0
  const Cell c0 = *SmallPacking().cell;
  const double cx = 0.5 * (c0.x_left + c0.x_right), cy = 0.5 * (c0.y_top + c0.y_bottom);
  const double hx = 0.5 * (c0.x_right - c0.x_left), hy = 0.5 * (c0.y_bottom - c0.y_top);
  const int expected_steps[] = {0, 1, 2, 3, 4, 3, 2, 1, 0};
  const int expected_direction[] = {1, 1, 1, 1, 1, -1, -1, -1, -1};
  for (size_t k = 0; k < steps.size(); ++k) {
    const SequenceStep& s = steps[k];
    EXPECT_EQ(s.index, static_cast<int>(k));
    EXPECT_EQ(s.strain, expected_steps[k] * o.strain_step) << k;
    EXPECT_EQ(s.direction, expected_direction[k]) << k;
    ASSERT_TRUE(s.scene.cell);
    const Cell& c = *s.scene.cell;
    EXPECT_NEAR(c.x_left, cx - hx * std::exp(s.strain), kWallTolPx);
    EXPECT_NEAR(c.x_right, cx + hx * std::exp(s.strain), kWallTolPx);
    EXPECT_NEAR(c.y_top, cy - hy * std::exp(-s.strain), kWallTolPx);
    EXPECT_NEAR(c.y_bottom, cy + hy * std::exp(-s.strain), kWallTolPx);
    // Pure shear keeps the area.
    EXPECT_NEAR((c.x_right - c.x_left) * (c.y_bottom - c.y_top), 4.0 * hx * hy, 1e-6);
  }
  // Back at zero strain the walls are where they started.
  EXPECT_NEAR(steps.back().scene.cell->x_left, c0.x_left, kWallTolPx);
}

TEST(Sequence, EveryStepIsRelaxedAndBalanced) {
  const std::vector<SequenceStep> steps = Shear(SmallPacking(), ShortOptions());
  for (const SequenceStep& s : steps) {
    EXPECT_TRUE(s.relax.converged) << s.index;
    EXPECT_LT(s.relax.max_imbalance_relative, kBalanceRelative) << s.index;
    EXPECT_NO_THROW(ValidateScene(s.scene, "step"));
    // Loaded (jammed) at every step, and sum P^2 is what the contacts say.
    EXPECT_GT(s.relax.contacts, 0);
    double sum = 0.0;
    for (const Grain& g : s.scene.grains) {
      const double p = GrainPressureNPerM(g, s.scene.image.px_per_mm);
      sum += p * p;
    }
    EXPECT_DOUBLE_EQ(s.sum_p2, sum);
    // The grains stay inside the (soft) walls to within the overlap.
    for (const Grain& g : s.scene.grains) {
      EXPECT_GT(g.x_px, s.scene.cell->x_left);
      EXPECT_LT(g.x_px, s.scene.cell->x_right);
    }
  }
}

TEST(Sequence, RelaxingARelaxedPackingChangesNothing) {
  Scene scene = SmallPacking();
  const PackingReport report = RelaxScene(RelaxOptions{}, &scene);
  EXPECT_TRUE(report.converged);
  ASSERT_EQ(scene.grains.size(), SmallPacking().grains.size());
  for (size_t i = 0; i < scene.grains.size(); ++i) {
    EXPECT_NEAR(scene.grains[i].x_px, SmallPacking().grains[i].x_px, 1e-6);
    EXPECT_NEAR(scene.grains[i].y_px, SmallPacking().grains[i].y_px, 1e-6);
    EXPECT_EQ(scene.grains[i].contacts.size(), SmallPacking().grains[i].contacts.size()) << i;
  }
}

TEST(Sequence, RelaxSceneRejectsASceneWithoutCell) {
  Scene scene = SmallPacking();
  scene.cell.reset();
  EXPECT_THROW(RelaxScene(RelaxOptions{}, &scene), std::invalid_argument);
  RelaxOptions bad;
  bad.force_tolerance = 0.0;
  Scene ok = SmallPacking();
  EXPECT_THROW(RelaxScene(bad, &ok), std::invalid_argument);
}

TEST(Sequence, ThetaRuleWithoutRotationOrNoiseKeepsTheta) {
  SequenceOptions o = ShortOptions();
  o.rotation_factor = 0.0;
  o.theta_noise_rad = 0.0;
  const std::vector<SequenceStep> steps = Shear(SmallPacking(), o);
  for (const SequenceStep& s : steps) {
    for (size_t i = 0; i < s.scene.grains.size(); ++i) {
      EXPECT_EQ(s.scene.grains[i].theta_rad, SmallPacking().grains[i].theta_rad);
    }
  }
}

TEST(Sequence, ThetaNoiseIsSeededAndInRange) {
  SequenceOptions o = ShortOptions();
  o.rotation_factor = 0.0;
  o.theta_noise_rad = 0.05;
  const std::vector<SequenceStep> a = Shear(SmallPacking(), o);
  const std::vector<SequenceStep> b = Shear(SmallPacking(), o);
  o.seed = 2;
  const std::vector<SequenceStep> c = Shear(SmallPacking(), o);
  int differ = 0;
  double sum2 = 0.0;
  int n = 0;
  for (size_t i = 0; i < a[1].scene.grains.size(); ++i) {
    EXPECT_EQ(a[1].scene.grains[i].theta_rad, b[1].scene.grains[i].theta_rad);
    differ += a[1].scene.grains[i].theta_rad != c[1].scene.grains[i].theta_rad;
    double d = a[1].scene.grains[i].theta_rad - SmallPacking().grains[i].theta_rad;
    d -= kPi * std::round(d / kPi);
    sum2 += d * d;
    ++n;
    EXPECT_GE(a[1].scene.grains[i].theta_rad, 0.0);
    EXPECT_LT(a[1].scene.grains[i].theta_rad, kPi);
  }
  EXPECT_EQ(differ, n);
  // The sample sigma of 60 N(0, 0.05) draws is within 30% of 0.05 (4 sigma of its spread).
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.05, 0.015);
}

TEST(Sequence, LocalRotationOfARigidRotationAndOfPureShear) {
  const Scene& before = SmallPacking();
  const Cell c = *before.cell;
  const double cx = 0.5 * (c.x_left + c.x_right), cy = 0.5 * (c.y_top + c.y_bottom);
  const double angle = 0.01;
  Scene rotated = before, sheared = before;
  for (size_t i = 0; i < before.grains.size(); ++i) {
    const double dx = before.grains[i].x_px - cx, dy = before.grains[i].y_px - cy;
    rotated.grains[i].x_px = cx + std::cos(angle) * dx - std::sin(angle) * dy;
    rotated.grains[i].y_px = cy + std::sin(angle) * dx + std::cos(angle) * dy;
    sheared.grains[i].x_px = cx + 1.01 * dx;
    sheared.grains[i].y_px = cy + dy / 1.01;
  }
  const std::vector<double> omega = LocalRotation(before, rotated, 1.2);
  const std::vector<double> zero = LocalRotation(before, sheared, 1.2);
  int with_neighbours = 0;
  for (size_t i = 0; i < omega.size(); ++i) {
    if (omega[i] == 0.0) continue;  // fewer than two neighbours
    ++with_neighbours;
    // A rigid rotation by a has gradient [cos a - 1, -sin a; sin a, cos a - 1]: omega = sin a.
    EXPECT_NEAR(omega[i], std::sin(angle), 1e-12) << i;
    EXPECT_NEAR(zero[i], 0.0, 1e-12) << i;
  }
  EXPECT_GT(with_neighbours, 50);
}

TEST(Sequence, EnergyBuildsUpAndDropsInBursts) {
  // 200 grains (seed 3) sheared one leg of 16 steps: the stored energy proxy sum P^2 rises with
  // strain and falls back in a few large drops (rearrangements), not smoothly.
  PackingOptions p;
  p.grains = 200;
  p.phi = 0.78;
  p.seed = 3;
  p.width_px = 1200;
  p.height_px = 900;
  p.px_per_mm = 4.0;
  SequenceOptions o;
  o.cycles = 1;
  o.amplitude = 0.04;
  o.strain_step = 0.0025;
  std::vector<double> energy;
  MakeSequence(MakePacking(p).scene, o, [&](const SequenceStep& s) {
    if (s.direction > 0) energy.push_back(s.sum_p2);
  });
  ASSERT_EQ(energy.size(), 17u);
  double mean = 0.0;
  for (double e : energy) mean += e;
  mean /= energy.size();
  int rises = 0;
  double largest_drop = 0.0;
  for (size_t k = 1; k < energy.size(); ++k) {
    rises += energy[k] > energy[k - 1];
    largest_drop = std::max(largest_drop, energy[k - 1] - energy[k]);
  }
  EXPECT_GE(rises, 8);                  // loading most of the time
  EXPECT_GT(largest_drop, 0.1 * mean);  // and at least one burst of > 10% of the energy
}

TEST(Sequence, TruthAndGrainTablesCarryTheTruePressures) {
  const Scene& scene = SmallPacking();
  const std::vector<GrainRecord> records = TrueGrainRecords(scene);
  const nlohmann::json truth = UnrenderedTruth(scene);
  ASSERT_EQ(records.size(), scene.grains.size());
  ASSERT_EQ(truth["grains"].size(), scene.grains.size());
  EXPECT_TRUE(truth["images"].empty());
  for (size_t i = 0; i < records.size(); ++i) {
    const double p = GrainPressureNPerM(scene.grains[i], scene.image.px_per_mm);
    EXPECT_EQ(records[i].id, scene.grains[i].id);
    EXPECT_EQ(records[i].x_px, scene.grains[i].x_px);
    EXPECT_DOUBLE_EQ(*records[i].pressure, p);
    EXPECT_DOUBLE_EQ(*records[i].energy, p * p);
    EXPECT_EQ(*records[i].theta_rad, scene.grains[i].theta_rad);
    EXPECT_FALSE(records[i].g2.has_value());
    EXPECT_EQ(records[i].size_class, scene.grains[i].radius_px > 26.0 ? 1 : 0);
    EXPECT_DOUBLE_EQ(truth["grains"][i]["pressure_N_per_m"].get<double>(), p);
  }
  // The grains.json reads back through the detector's strict reader.
  const std::vector<GrainRecord> back =
      GrainsFromJson(TrueGrainsJson(scene, "truth.json"), "grains.json");
  ASSERT_EQ(back.size(), records.size());
  EXPECT_DOUBLE_EQ(*back[7].pressure, *records[7].pressure);
}

TEST(Sequence, WritesTheStepFiles) {
  testing::TempDir tmp;
  SequenceStep step;
  step.scene = SmallPacking();
  const std::string dir = tmp.File(SequenceStepName(3));
  WriteSequenceStep(step, dir);
  EXPECT_EQ(SequenceStepName(3), "step_00003");
  EXPECT_NO_THROW(LoadScene(dir + "/scene.json"));
  EXPECT_EQ(LoadJsonFile(dir + "/truth.json")["schema"], "fringe.truth/1");
  EXPECT_EQ(GrainsFromJson(LoadJsonFile(dir + "/grains.json"), "g").size(), 60u);
}

using SequenceCheckCase = testing::OptionsCheckCase<SequenceOptions>;
class SequenceCheck : public ::testing::TestWithParam<SequenceCheckCase> {};

TEST_P(SequenceCheck, NamesTheField) {
  SequenceOptions o;
  GetParam().mutate(o);
  testing::ExpectCheckNamesField(o, "SequenceOptions", GetParam());
}

INSTANTIATE_TEST_SUITE_P(
    Sequence,
    SequenceCheck,
    ::testing::Values(
        SequenceCheckCase{"cycles", [](SequenceOptions& o) { o.cycles = 0; }, "cycles"},
        SequenceCheckCase{"amplitude", [](SequenceOptions& o) { o.amplitude = -1; }, "amplitude"},
        SequenceCheckCase{"step_too_big", [](SequenceOptions& o) { o.strain_step = 1; },
                          "strain_step"},
        SequenceCheckCase{"step_not_divisor", [](SequenceOptions& o) { o.strain_step = 0.003; },
                          "strain_step"},
        SequenceCheckCase{"noise", [](SequenceOptions& o) { o.theta_noise_rad = -1; },
                          "theta_noise_rad"},
        SequenceCheckCase{"neighbours", [](SequenceOptions& o) { o.neighbour_factor = 0.5; },
                          "neighbour_factor"}),
    [](const auto& info) { return info.param.name; });

}  // namespace
}  // namespace fringe
