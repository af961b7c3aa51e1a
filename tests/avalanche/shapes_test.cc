// Average temporal shapes, the spatial shape, the density map and the cycle count, by hand.
#include "avalanche/shapes.h"

#include <gtest/gtest.h>

#include <cmath>

namespace fringe {
namespace {

TEST(Shapes, TemporalShapeOfTrianglesIsTheTriangle) {
  // Two triangles P = 0, 2, 4, 2, 0 (threshold 1: duration 3, size 4.5) and a spike
  // P = 0, 3, 0 (duration 4/3, size 4/3): P/max P is exact on the piecewise-linear signal.
  std::vector<double> p = {0, 2, 4, 2, 0, 0, 2, 4, 2, 0, 0, 0, 3, 0, 0};
  std::vector<double> g(p.size());
  for (size_t i = 0; i < g.size(); ++i) g[i] = static_cast<double>(i);
  GlobalAvalancheOptions o;
  o.threshold = 1.0;
  const GlobalAvalancheResult r = DetectPowerAvalanches(g, p, {}, {}, {}, o);
  ASSERT_EQ(r.avalanches.size(), 3u);
  const TemporalShapes s = AverageTemporalShapes(g, r, {0.5, 2.0, 4.0}, 0, 7, true);
  ASSERT_EQ(s.classes.size(), 2u);
  const TemporalShape& longer = s.classes[1];
  EXPECT_EQ(longer.count, 2);
  EXPECT_DOUBLE_EQ(longer.mean_duration, 3.0);
  // s = 0.5 + 3t: P = 1 + 6t up to t = 1/2, symmetric after; / 4.
  for (size_t k = 0; k < longer.t.size(); ++k) {
    const double t = longer.t[k];
    const double expected = (1 + 6 * std::min(t, 1 - t)) / 4;
    EXPECT_NEAR(longer.mean[k], expected, 1e-12) << t;
    EXPECT_NEAR(longer.sd[k], 0.0, 1e-7);
  }
  EXPECT_EQ(s.classes[0].count, 1);
  EXPECT_NEAR(s.classes[0].mean[3], 1.0, 1e-12);      // peak at t = 1/2
  EXPECT_NEAR(s.classes[0].mean[0], 1.0 / 3, 1e-12);  // P_th / max P at the crossings
  // Collapse: sizes 4.5 (D = 3, twice) and 4/3 (D = 4/3): 4.5 / (4/3) = 1.5³ and
  // 3 / (4/3) = 1.5², so γ = 3/2.
  EXPECT_NEAR(s.gamma, 1.5, 1e-12);
  EXPECT_FALSE(longer.collapsed.empty());
  // Automatic classes cover every avalanche.
  const TemporalShapes a = AverageTemporalShapes(g, r, {}, 3, 5, false);
  int total = 0;
  for (const auto& c : a.classes) total += c.count;
  EXPECT_EQ(total, 3);
  EXPECT_TRUE(a.classes[0].collapsed.empty());
}

TEST(Shapes, CollapseNeedsAvalanches) {
  GlobalAvalancheResult none;
  const TemporalShapes s = AverageTemporalShapes({0, 1}, none, {}, 4, 5, true);
  EXPECT_TRUE(s.classes.empty());
  EXPECT_TRUE(std::isnan(s.gamma));
  EXPECT_EQ(s.flags, std::vector<std::string>{"too_few_avalanches"});
}

TEST(Shapes, DensityMapCountsPerAreaPerCycle) {
  GrainTracks t;  // extent from the given box
  std::vector<LocalAvalanche> av(3);
  av[0].x_na_mm = 1;
  av[0].y_na_mm = 1;
  av[1].x_na_mm = 1.5;
  av[1].y_na_mm = 0.5;
  av[2].x_na_mm = 3.5;
  av[2].y_na_mm = 3.9;
  const DensityMap m = AvalancheDensityMap(t, av, 2, 2, 4.0, {0, 4, 0, 4});
  ASSERT_EQ(m.density.size(), 4u);
  EXPECT_EQ(m.counted, 3);
  // Cells 2 × 2 mm; 4 cycles: 2 avalanches → 2 / (4 · 4), 1 → 1 / 16.
  EXPECT_DOUBLE_EQ(m.density[0], 2.0 / 16);
  EXPECT_DOUBLE_EQ(m.density[3], 1.0 / 16);
  EXPECT_DOUBLE_EQ(m.density[1] + m.density[2], 0.0);
  const DensityMap unknown = AvalancheDensityMap(t, av, 2, 2, 0.0, {0, 4, 0, 4});
  EXPECT_EQ(unknown.flags, std::vector<std::string>{"cycles_unknown"});
  EXPECT_DOUBLE_EQ(unknown.density[0], 2.0 / 4);
}

TEST(Shapes, SpatialShapeAboutTheCentroid) {
  // One avalanche of 2 grains at x = ±1 mm about its centroid, each active at one step.
  GrainTracks t;
  t.steps = {0};
  t.step_begin = {0, 2};
  t.step_strain = {0};
  t.grain = {1, 2};
  const double x[] = {9.0, 11.0}, y[] = {5.0, 5.0};
  t.x_mm = t.x_na_mm = x;
  t.y_mm = t.y_na_mm = y;
  LocalAvalancheResult l;
  l.avalanches.resize(1);
  l.avalanches[0].n_grains = 2;
  l.avalanches[0].x_na_mm = 10.0;
  l.avalanches[0].y_na_mm = 5.0;
  l.active_rows = {0, 1};
  l.active_avalanche = {0, 0};
  const SpatialShape s = AverageSpatialShape(t, l, 2, 2, 2.0, 4);  // cells of 1 mm
  EXPECT_EQ(s.count, 1);
  // Row y ∈ [0, 1) (index 2), x cells [−1, 0) → index 1 and [1, 2) → index 3.
  EXPECT_DOUBLE_EQ(s.density[2 * 4 + 1], 1.0);
  EXPECT_DOUBLE_EQ(s.density[2 * 4 + 3], 1.0);
  double total = 0;
  for (double d : s.density) total += d;
  EXPECT_DOUBLE_EQ(total, 2.0);
  EXPECT_EQ(AverageSpatialShape(t, l, 3, 5, 2.0, 4).count, 0);
}

TEST(Shapes, CountCycles) {
  // 0 → 0.2 → 0 → 0.2 → 0 in steps of 0.05: two cycles.
  std::vector<double> g;
  for (int c = 0; c < 2; ++c) {
    for (int i = 0; i < 4; ++i) g.push_back(0.05 * i);
    for (int i = 4; i > 0; --i) g.push_back(0.05 * i);
  }
  g.push_back(0.0);
  EXPECT_NEAR(CountCycles(g), 2.0, 1e-12);
  EXPECT_EQ(CountCycles({1.0, 1.0}), 0.0);
}

}  // namespace
}  // namespace fringe
