// Linking across steps: known affine shear + non-affine jitter + rotations + swaps
// with shuffled rows; theta wrap-around; a zero-strain step; a step with 10% of the grains
// missing; a degenerate affine fit; the same data in mm and px. Every data set is seeded (seeds
// stated in the fixture calls).
#include "tracking/tracker.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "tests/testing/test_util.h"
#include "tests/tracking/motion_fixture.h"

namespace fringe {
namespace {

using testing::MakeMotion;
using testing::MotionOptions;
using testing::MotionStep;

constexpr double kPi = 3.14159265358979323846;
// The bound on the non-affine displacement error (RMS over grains and steps).
constexpr double kNonAffineRmsTolPx = 0.05;

struct RunResult {
  std::vector<StepTables> steps;
  int wrong_links = 0;        // links joining two different true grains, among unswapped grains
  int missing_links = 0;      // unswapped grains (displacement < half spacing) not linked
  double na_error_rms = 0.0;  // recovered minus true non-affine displacement, px
  int na_count = 0;
};

// Runs the tracker and scores it against the fixture's truth.
RunResult Track(const std::vector<MotionStep>& motion,
                const TrackOptions& options,
                bool give_walls,
                double px_per_mm = 9.4) {
  Tracker tracker(px_per_mm, options);
  RunResult result;
  std::map<int, int> source_of_track;
  double sum2 = 0.0;
  for (const MotionStep& m : motion) {
    ExperimentStep step = m.step;
    if (!give_walls) step.walls.reset();
    StepTables t = tracker.Add(step, m.grains);
    for (const TrackRow& row : t.tracks) {
      const int truth = row.grain.id;
      auto it = source_of_track.find(row.grain_id);
      if (it != source_of_track.end() && !m.swapped[truth]) {
        if (it->second != truth) ++result.wrong_links;
      }
      if (step.index > 0 && !m.swapped[truth] && !row.has_previous) ++result.missing_links;
      source_of_track[row.grain_id] = truth;
      if (row.has_previous && !row.bridged && !m.swapped[truth] && it != source_of_track.end() &&
          it->second == truth) {
        const double ex = (row.dx_px - row.dx_affine_px) - m.na_x[truth];
        const double ey = (row.dy_px - row.dy_affine_px) - m.na_y[truth];
        sum2 += ex * ex + ey * ey;
        ++result.na_count;
      }
    }
    result.steps.push_back(std::move(t));
  }
  result.na_error_rms = result.na_count > 0 ? std::sqrt(sum2 / result.na_count) : 0.0;
  return result;
}

TEST(Tracker, KnownMotionWithWallsKeepsIdsAndRecoversNonAffineMotion) {
  MotionOptions o;  // seed 1: 480 grains, jitter 2 px, rotations, 3 swaps a step, rows shuffled
  const std::vector<MotionStep> motion = MakeMotion(o, 6);
  const RunResult r = Track(motion, TrackOptions{}, true);
  RecordProperty("na_error_rms_px", std::to_string(r.na_error_rms));
  EXPECT_EQ(r.wrong_links, 0);
  EXPECT_EQ(r.missing_links, 0);
  EXPECT_GT(r.na_count, 5 * 470);
  EXPECT_LT(r.na_error_rms, kNonAffineRmsTolPx);
  for (size_t k = 1; k < r.steps.size(); ++k) {
    EXPECT_EQ(r.steps[k].step.affine_source, AffineSource::kWalls);
    EXPECT_EQ(r.steps[k].step.matched + r.steps[k].step.new_tracks, 480);
  }
}

TEST(Tracker, KnownMotionWithoutWallsFitsTheAffineMap) {
  // The fit absorbs part of the jitter: with 6 parameters and N points its error at a point is
  // about sigma sqrt(6 / N) (0.03 px for sigma 0.3 px, N = 480): within the 0.05 px.
  MotionOptions o;
  o.seed = 2;
  o.jitter_px = 0.3;
  const RunResult r = Track(MakeMotion(o, 6), TrackOptions{}, false);
  RecordProperty("na_error_rms_px_fit_small_jitter", std::to_string(r.na_error_rms));
  EXPECT_EQ(r.wrong_links, 0);
  EXPECT_EQ(r.missing_links, 0);
  EXPECT_LT(r.na_error_rms, kNonAffineRmsTolPx);
  EXPECT_EQ(r.steps[3].step.affine_source, AffineSource::kFit);
  // And with the larger jitter the ids hold and the error stays at the statistical bound.
  o.jitter_px = 2.0;
  const RunResult large = Track(MakeMotion(o, 6), TrackOptions{}, false);
  RecordProperty("na_error_rms_px_fit_large_jitter", std::to_string(large.na_error_rms));
  EXPECT_EQ(large.wrong_links, 0);
  EXPECT_LT(large.na_error_rms, 2.0 * o.jitter_px * std::sqrt(6.0 / 480.0));
}

TEST(Tracker, ThetaChangesAreComputedWithTheirSigns) {
  MotionOptions o;
  o.seed = 3;
  o.swaps_per_step = 0;
  const std::vector<MotionStep> motion = MakeMotion(o, 3);
  const RunResult r = Track(motion, TrackOptions{}, true);
  std::map<int, double> theta_before;
  for (const GrainRecord& g : motion[1].grains) theta_before[g.id] = *g.theta_rad;
  int checked = 0;
  for (const TrackRow& row : r.steps[2].tracks) {
    double d = *row.grain.theta_rad - theta_before[row.grain.id];
    while (d > kPi / 2) d -= kPi;
    while (d <= -kPi / 2) d += kPi;
    ASSERT_TRUE(row.dtheta_signed);
    EXPECT_NEAR(*row.dtheta_signed, d, 1e-12);
    EXPECT_NEAR(*row.dtheta, std::abs(d), 1e-12);
    ++checked;
  }
  EXPECT_EQ(checked, 480);
}

// Three grains that do not move but whose bars turn: theta1 -> theta2, expected signed change.
struct ThetaCase {
  double from_deg, to_deg, signed_deg;
};

TEST(Tracker, ThetaWrapsAroundPi) {
  const ThetaCase cases[] = {{179, 1, 2}, {1, 179, -2},  {0, 90, 90},
                             {90, 0, 90}, {10, 100, 90}, {45, 135, 90},
                             {0, 0, 0},   {170, 10, 20}, {10, 170, -20}};
  for (const ThetaCase& c : cases) {
    std::vector<GrainRecord> a(3), b(3);
    for (int i = 0; i < 3; ++i) {
      a[i].id = i;
      a[i].x_px = 100.0 * (i + 1);
      a[i].y_px = 100.0 + 37.0 * i * i;
      a[i].radius_px = 20.0;
      a[i].theta_rad = c.from_deg * kPi / 180.0;
      b[i] = a[i];
      b[i].theta_rad = c.to_deg * kPi / 180.0;
    }
    ExperimentStep s0, s1;
    s1.index = 1;
    TrackOptions options;
    options.link.affine = AffineSource::kNone;
    Tracker tracker(1.0, options);
    tracker.Add(s0, a);
    const StepTables t = tracker.Add(s1, b);
    for (const TrackRow& row : t.tracks) {
      EXPECT_NEAR(*row.dtheta, std::abs(c.signed_deg) * kPi / 180.0, 1e-12) << c.from_deg;
      EXPECT_NEAR(*row.dtheta_signed, c.signed_deg * kPi / 180.0, 1e-12)
          << c.from_deg << " -> " << c.to_deg;
    }
  }
}

TEST(Tracker, ZeroStrainStepHasNoAffineMotion) {
  // Step 1 repeats step 0's walls and strain; grains jitter only (seed 4).
  MotionOptions still;
  still.seed = 4;
  still.swaps_per_step = 0;
  still.strain_step = 0.0;
  const std::vector<MotionStep> motion = MakeMotion(still, 2);
  const RunResult r = Track(motion, TrackOptions{}, true);
  const StepTables& t = r.steps[1];
  EXPECT_EQ(t.step.strain_accumulated, 0.0);
  EXPECT_EQ(t.step.matched, 480);
  for (const TrackRow& row : t.tracks) {
    EXPECT_EQ(row.dx_affine_px, 0.0);
    EXPECT_EQ(row.dy_affine_px, 0.0);
  }
  EXPECT_EQ(r.wrong_links, 0);
}

TEST(Tracker, TenPercentMissingAreBridgedWithTheirIds) {
  MotionOptions o;
  o.seed = 5;
  o.swaps_per_step = 0;
  std::vector<MotionStep> motion = MakeMotion(o, 4);
  // Drop every tenth true grain from step 2 (48 grains).
  std::vector<GrainRecord> kept;
  for (const GrainRecord& g : motion[2].grains) {
    if (g.id % 10 != 0) kept.push_back(g);
  }
  motion[2].grains = kept;
  const RunResult r = Track(motion, TrackOptions{}, true);
  EXPECT_EQ(r.steps[2].step.grains, 432);
  EXPECT_EQ(r.steps[2].step.lost, 48);
  EXPECT_EQ(r.steps[2].step.matched, 432);
  EXPECT_EQ(r.steps[2].step.new_tracks, 0);
  EXPECT_EQ(r.steps[3].step.bridged, 48);
  EXPECT_EQ(r.steps[3].step.matched, 480);
  EXPECT_EQ(r.steps[3].step.new_tracks, 0);
  EXPECT_EQ(r.wrong_links, 0);
  int bridged_rows = 0;
  for (const TrackRow& row : r.steps[3].tracks) {
    if (!row.bridged) continue;
    ++bridged_rows;
    EXPECT_EQ(row.grain.id % 10, 0);
    EXPECT_EQ(row.grain_id, row.grain.id);  // ids issued in true-id order at step 0
  }
  EXPECT_EQ(bridged_rows, 48);
  EXPECT_LT(r.na_error_rms, kNonAffineRmsTolPx);
  // Bridged non-affine displacement: step 2's jitter carried by step 3's shear, plus step 3's.
  const double fx = std::exp(o.strain_step), fy = std::exp(-o.strain_step);
  for (const TrackRow& row : r.steps[3].tracks) {
    if (!row.bridged) continue;
    const int id = row.grain.id;
    EXPECT_NEAR(row.dx_px - row.dx_affine_px, fx * motion[2].na_x[id] + motion[3].na_x[id], 1e-9);
    EXPECT_NEAR(row.dy_px - row.dy_affine_px, fy * motion[2].na_y[id] + motion[3].na_y[id], 1e-9);
  }

  // Without bridging they start new tracks instead.
  TrackOptions no_bridge;
  no_bridge.link.bridge = false;
  const RunResult nb = Track(motion, no_bridge, true);
  EXPECT_EQ(nb.steps[3].step.bridged, 0);
  EXPECT_EQ(nb.steps[3].step.new_tracks, 48);
  EXPECT_EQ(nb.steps[2].step.ended, 48);
}

TEST(Tracker, DegenerateAffineFitIsAClearError) {
  std::vector<GrainRecord> line(12);
  for (int i = 0; i < 12; ++i) {
    line[i].id = i;
    line[i].x_px = 100.0 + 50.0 * i;
    line[i].y_px = 300.0;
    line[i].radius_px = 20.0;
  }
  ExperimentStep s0, s1;
  s1.index = 1;
  s1.strain = 0.0025;
  Tracker tracker(9.4, TrackOptions{});
  tracker.Add(s0, line);
  for (GrainRecord& g : line) g.x_px *= 1.0025;
  try {
    tracker.Add(s1, line);
    FAIL() << "a fit to grains on a line was accepted";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("step 1"), std::string::npos) << what;
    EXPECT_NE(what.find("degenerate"), std::string::npos) << what;
    EXPECT_NE(what.find("lie on a line"), std::string::npos) << what;
    EXPECT_NE(what.find("walls"), std::string::npos) << what;
  }
  // With walls the same data links fine.
  ExperimentStep w0 = s0, w1 = s1;
  w0.walls = Walls{0, 1000, 0, 600};
  w1.walls = Walls{0, 1002.5, 0, 600};
  Tracker walled(9.4, TrackOptions{});
  walled.Add(w0, line);
  EXPECT_NO_THROW(walled.Add(w1, line));
}

TEST(Tracker, MillimetresAndPixelsGiveTheSameTracks) {
  MotionOptions o;
  o.seed = 6;
  const std::vector<MotionStep> px = MakeMotion(o, 4);
  // The same grains in mm at 9.4 px/mm, given to a tracker at 1 "px" per mm.
  const double k = 9.4;
  std::vector<MotionStep> mm = px;
  for (MotionStep& m : mm) {
    for (GrainRecord& g : m.grains) {
      g.x_px /= k;
      g.y_px /= k;
      g.radius_px /= k;
    }
    m.step.walls->x_left /= k;
    m.step.walls->x_right /= k;
    m.step.walls->y_top /= k;
    m.step.walls->y_bottom /= k;
  }
  TrackOptions in_px, in_mm;
  in_px.contacts.gap_px = 2.0;
  in_mm.contacts.gap_px = 2.0 / k;
  in_mm.link.fit_min_spread_px = in_px.link.fit_min_spread_px / k;
  for (bool walls : {true, false}) {
    const RunResult a = Track(px, in_px, walls, k);
    const RunResult b = Track(mm, in_mm, walls, 1.0);
    ASSERT_EQ(a.steps.size(), b.steps.size());
    for (size_t s = 0; s < a.steps.size(); ++s) {
      ASSERT_EQ(a.steps[s].tracks.size(), b.steps[s].tracks.size());
      for (size_t i = 0; i < a.steps[s].tracks.size(); ++i) {
        const TrackRow& ra = a.steps[s].tracks[i];
        const TrackRow& rb = b.steps[s].tracks[i];
        EXPECT_EQ(ra.grain_id, rb.grain_id);
        EXPECT_EQ(ra.grain.id, rb.grain.id);
        EXPECT_NEAR(ra.grain.x_px / k, rb.grain.x_px, 1e-9);
        EXPECT_NEAR(ra.dx_px / k, rb.dx_px, 1e-9);
        EXPECT_NEAR(ra.dx_affine_px / k, rb.dx_affine_px, 1e-9);
        EXPECT_EQ(ra.contacts, rb.contacts);
      }
      ASSERT_EQ(a.steps[s].contacts.size(), b.steps[s].contacts.size());
      EXPECT_EQ(a.steps[s].step.z, b.steps[s].step.z);
    }
  }
}

TEST(Tracker, StepRowsCountAndAccumulate) {
  MotionOptions o;
  o.seed = 7;
  o.swaps_per_step = 0;
  std::vector<MotionStep> motion = MakeMotion(o, 5);
  // A reversal at step 3: strain goes back down.
  motion[3].step.direction = -1;
  motion[3].step.reversal = true;
  motion[3].step.strain = motion[2].step.strain - 0.0025;
  motion[4].step.direction = -1;
  motion[4].step.strain = motion[3].step.strain - 0.0025;
  const RunResult r = Track(motion, TrackOptions{}, true);
  EXPECT_NEAR(r.steps[4].step.strain_accumulated, 4 * 0.0025, 1e-15);
  EXPECT_TRUE(r.steps[3].step.reversal);
  EXPECT_FALSE(r.steps[4].step.reversal);
  EXPECT_EQ(r.steps[0].step.new_tracks, 480);
  EXPECT_EQ(r.steps[0].step.affine_source, AffineSource::kNone);
  // Rows come in id order; contacts once per pair with a < b.
  for (const StepTables& t : r.steps) {
    for (size_t i = 1; i < t.tracks.size(); ++i) {
      EXPECT_LT(t.tracks[i - 1].grain_id, t.tracks[i].grain_id);
    }
    for (const ContactRow& c : t.contacts) {
      if (c.grain_b >= 0) {
        EXPECT_LT(c.grain_a, c.grain_b);
      }
    }
  }
}

TEST(Tracker, OptionsRoundTripAndStrictReading) {
  TrackOptions o;
  o.link.gate_px = 12.5;
  o.link.affine = AffineSource::kFit;
  o.contacts.gap_px = 3.0;
  o.contacts.confirm = false;
  const TrackOptions back = TrackOptionsFromJson(TrackOptionsToJson(o), "c.json");
  EXPECT_EQ(back.link.gate_px, 12.5);
  EXPECT_EQ(back.link.affine, AffineSource::kFit);
  EXPECT_EQ(back.contacts.gap_px, 3.0);
  EXPECT_FALSE(back.contacts.confirm);
  try {
    TrackOptionsFromJson({{"link", {{"gate", 3}}}}, "c.json");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("c.json: /link/gate"), std::string::npos) << e.what();
  }
  try {
    TrackOptionsFromJson({{"contacts", {{"gap_px", -1}}}}, "c.json");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("ContactOptions.gap_px = -1"), std::string::npos)
        << e.what();
  }
}

using LinkCheckCase = testing::OptionsCheckCase<LinkOptions>;
class LinkCheck : public ::testing::TestWithParam<LinkCheckCase> {};
TEST_P(LinkCheck, NamesTheField) {
  LinkOptions o;
  GetParam().mutate(o);
  testing::ExpectCheckNamesField(o, "LinkOptions", GetParam());
}
INSTANTIATE_TEST_SUITE_P(
    Tracker,
    LinkCheck,
    ::testing::Values(LinkCheckCase{"gate", [](LinkOptions& o) { o.gate_px = -1; }, "gate_px"},
                      LinkCheckCase{"factor", [](LinkOptions& o) { o.gate_radius_factor = 0; },
                                    "gate_radius_factor"},
                      LinkCheckCase{"ratio", [](LinkOptions& o) { o.fit_ratio = 2; }, "fit_ratio"},
                      LinkCheckCase{"spread", [](LinkOptions& o) { o.fit_min_spread_px = 0; },
                                    "fit_min_spread_px"},
                      LinkCheckCase{"trim", [](LinkOptions& o) { o.fit_trim = 0.5; }, "fit_trim"},
                      LinkCheckCase{"radius", [](LinkOptions& o) { o.radius_tolerance = 0; },
                                    "radius_tolerance"}),
    [](const auto& info) { return info.param.name; });

}  // namespace
}  // namespace fringe

namespace fringe {
namespace {

// steps.csv's poor_detection: a step whose links disagree with the step before is blamed only
// when the next step's links disagree with it too (the good step after an odd frame is not);
// the last step has only its own links; a failed self-check always counts.
TEST(PoorDetectionGate, BlamesTheStepThatDisagreesWithBothNeighbours) {
  const bool links[] = {false, false, true, true, false, false, true};
  const bool detection[] = {false, false, false, false, false, true, false};
  PoorDetectionGate gate;
  std::vector<bool> poor;
  for (int k = 0; k < 7; ++k) {
    StepTables t;
    t.step.step = k;
    t.step.poor_detection = links[k];
    if (auto done = gate.Push(t, detection[k])) poor.push_back(done->step.poor_detection);
  }
  if (auto last = gate.Flush()) poor.push_back(last->step.poor_detection);
  EXPECT_EQ(poor, (std::vector<bool>{false, false, true, false, false, true, true}));
  EXPECT_FALSE(gate.Flush().has_value());
}

}  // namespace
}  // namespace fringe
