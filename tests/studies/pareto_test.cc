// The Pareto front of (time, error) points (studies/pareto.h) on hand-made points with a known
// front, its invariants on seeded random points, and MarkParetoFronts' per-stage bookkeeping.
#include "studies/pareto.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "studies/accuracy_sweep.h"

namespace fringe {
namespace {

TEST(Pareto, HandMadePoints) {
  // (cost, error): A fast and rough, B balanced, C slow and exact, D dominated by B, E dominated
  // by A (slower and worse), F equal to B.
  const std::vector<ParetoPoint> points = {{1.0, 5.0}, {2.0, 2.0}, {4.0, 0.5},
                                           {3.0, 2.5}, {1.5, 6.0}, {2.0, 2.0}};
  const std::vector<bool> front = ParetoFront(points);
  EXPECT_EQ(front, (std::vector<bool>{true, true, true, false, false, true}));
}

TEST(Pareto, OneAxisTiesDominate) {
  // Same cost, lower error dominates; same error, lower cost dominates.
  EXPECT_EQ(ParetoFront({{1.0, 2.0}, {1.0, 1.0}}), (std::vector<bool>{false, true}));
  EXPECT_EQ(ParetoFront({{2.0, 1.0}, {1.0, 1.0}}), (std::vector<bool>{false, true}));
  EXPECT_TRUE(ParetoFront({}).empty());
  EXPECT_EQ(ParetoFront({{0.0, 0.0}}), (std::vector<bool>{true}));
}

TEST(Pareto, TolerancesDemandAClearMargin) {
  const ParetoPoint a{1.0, 1.0}, b{1.05, 1.0}, c{1.2, 1.0}, d{1.0, 1.04};
  EXPECT_TRUE(Dominates(a, b));
  EXPECT_FALSE(Dominates(a, b, 0.1, 0.0));  // 5 % slower is within 10 % jitter
  EXPECT_TRUE(Dominates(a, c, 0.1, 0.0));   // 20 % is not
  EXPECT_TRUE(Dominates(a, d));
  EXPECT_FALSE(Dominates(a, d, 0.0, 0.05));
  EXPECT_FALSE(Dominates(a, a));
  EXPECT_EQ(ParetoFront({a, b, c}, 0.1, 0.0), (std::vector<bool>{true, true, false}));
}

// The "within noise" front on given (time, error) pairs, as `fringe bench accuracy` marks it with
// its default tolerances (15 % time, 2 % error): a point is off it only if another is no worse on
// both axes and better on one by more than the tolerance.
TEST(Pareto, WithinNoiseFrontOfGivenTimesAndErrors) {
  constexpr double kTime = 0.15, kError = 0.02;
  const std::vector<ParetoPoint> points = {
      {0.100, 0.010},   // 0: fastest and most accurate: dominates all the others strictly
      {0.110, 0.010},   // 1: 10 % slower, same error: inside the timing noise
      {0.120, 0.0101},  // 2: 20 % slower: a clear margin, off both fronts
      {0.105, 0.0101},  // 3: 5 % slower, 1 % worse error: inside both tolerances
      {0.105, 0.0105},  // 4: 5 % worse error: off both fronts
      {0.050, 0.100},   // 5: twice as fast, ten times the error: on both fronts
      {0.056, 0.100},   // 6: 12 % slower than 5, same error: inside the noise
      {0.040, 0.101},   // 7: faster than 5, 1 % worse error: strict front, and 5 stays on it
  };
  EXPECT_EQ(ParetoFront(points),
            (std::vector<bool>{true, false, false, false, false, true, false, true}));
  EXPECT_EQ(ParetoFront(points, kTime, kError),
            (std::vector<bool>{true, true, false, true, false, true, true, true}));
  // Only the axis that is better needs the margin: equal errors and 16 % faster dominates.
  EXPECT_TRUE(Dominates({1.0, 1.0}, {1.16, 1.0}, kTime, kError));
  EXPECT_FALSE(Dominates({1.0, 1.0}, {1.14, 1.0}, kTime, kError));
  // A point that is worse on one axis never dominates, however much better on the other.
  EXPECT_FALSE(Dominates({0.01, 1.001}, {1.0, 1.0}, kTime, kError));
}

TEST(Pareto, RejectsBadCoordinates) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const ParetoPoint& bad : {ParetoPoint{-1.0, 1.0}, ParetoPoint{1.0, nan},
                                 ParetoPoint{std::numeric_limits<double>::infinity(), 1.0}}) {
    try {
      ParetoFront({{1.0, 1.0}, bad});
      ADD_FAILURE() << "accepted " << bad.cost << ", " << bad.error;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("point 1"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(ParetoFront({{1.0, 1.0}}, -0.1, 0.0), std::invalid_argument);
}

// Seed 7: 200 random points. Front points dominate each other nowhere; every other point is
// dominated by a point of the front (dominance is transitive, so the front covers the rest); and
// the front sorted by cost has strictly falling error.
TEST(Pareto, RandomPointsInvariants) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<ParetoPoint> points;
  for (int i = 0; i < 200; ++i) points.push_back({u(rng), u(rng) * u(rng)});
  const std::vector<bool> front = ParetoFront(points);
  std::vector<ParetoPoint> on;
  for (size_t i = 0; i < points.size(); ++i) {
    if (front[i]) on.push_back(points[i]);
  }
  ASSERT_GE(on.size(), 2u);
  for (size_t i = 0; i < points.size(); ++i) {
    bool covered = front[i];
    for (const ParetoPoint& f : on) {
      if (front[i]) {
        EXPECT_FALSE(Dominates(f, points[i]));
      } else {
        covered = covered || Dominates(f, points[i]);
      }
    }
    EXPECT_TRUE(covered) << i;
  }
  std::sort(on.begin(), on.end(),
            [](const ParetoPoint& a, const ParetoPoint& b) { return a.cost < b.cost; });
  for (size_t i = 1; i < on.size(); ++i) EXPECT_LT(on[i].error, on[i - 1].error);
  // Tolerances only shrink dominance: the front within noise holds the strict one, and the
  // front at a larger tolerance holds it.
  const std::vector<bool> within = ParetoFront(points, 0.15, 0.02);
  const std::vector<bool> wider = ParetoFront(points, 0.5, 0.1);
  for (size_t i = 0; i < points.size(); ++i) {
    if (front[i]) {
      EXPECT_TRUE(within[i]) << i;
    }
    if (within[i]) {
      EXPECT_TRUE(wider[i]) << i;
    }
  }
}

SweepRow Row(const std::string& stage, double time_s, double error, bool eligible = true) {
  SweepRow r;
  r.stage = stage;
  r.time_s = time_s;
  r.error = error;
  r.eligible = eligible;
  return r;
}

TEST(Pareto, MarkParetoFrontsPerStageAmongEligibleRows) {
  std::vector<SweepRow> rows = {
      Row("detection", 1.0, 1.0),         // front
      Row("detection", 0.5, 0.1, false),  // would dominate everything, but loses grains
      Row("detection", 2.0, 2.0),         // dominated by the first
      Row("detection", 1.05, 0.99),       // front (better error)
      Row("g2", 10.0, 10.0),              // another stage: alone, so on its front
      Row("step", 1.0, 1.0),              // no front for the whole step
      Row("detection", 1.08, 1.0),        // 8 % slower than row 0, 1 % worse than row 3: noise
      Row("g2", 10.5, 10.0),              // 5 % slower than row 4: within the noise
      Row("g2", 12.0, 10.0),              // 20 % slower: off both
  };
  MarkParetoFronts(0.1, 0.02, &rows);
  EXPECT_TRUE(rows[0].on_front);
  EXPECT_TRUE(rows[0].on_front_within_noise);
  EXPECT_FALSE(rows[1].on_front);
  EXPECT_FALSE(rows[1].on_front_within_noise);
  EXPECT_FALSE(rows[2].on_front);
  EXPECT_FALSE(rows[2].on_front_within_noise);
  EXPECT_TRUE(rows[3].on_front);
  EXPECT_TRUE(rows[4].on_front);
  EXPECT_FALSE(rows[5].on_front);
  EXPECT_FALSE(rows[5].on_front_within_noise);
  EXPECT_FALSE(rows[6].on_front);
  EXPECT_TRUE(rows[6].on_front_within_noise);
  EXPECT_FALSE(rows[7].on_front);
  EXPECT_TRUE(rows[7].on_front_within_noise);
  EXPECT_FALSE(rows[8].on_front);
  EXPECT_FALSE(rows[8].on_front_within_noise);
}

}  // namespace
}  // namespace fringe
