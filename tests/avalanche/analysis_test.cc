// The whole analysis on small in-memory tables: every data set and quantity present, the
// energy column chosen as documented, the links between local and global avalanches, and the
// flags of data sets too small to fit.
#include "avalanche/analysis.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct RunTables {
  Table tracks{"tracks.csv"};
  Table contacts{"contacts.csv"};
  Table steps{"steps.csv"};
};

// 3 grains in a row (contacts 0–1, 1–2), 8 steps. g4 per grain falls by 100 at step 3 for grains
// 0 and 1 (an energy-drop avalanche of 2 grains and a global energy release), else rises by 10.
RunTables SmallRun(bool with_energy) {
  RunTables run;
  std::vector<double> step, id, x, y, g4, dg4, energy, dtheta, dna, dg2;
  std::vector<double> cs, ca, cb;
  std::vector<double> level(3, 500.0);
  for (int s = 0; s < 8; ++s) {
    for (int g = 0; g < 3; ++g) {
      const double before = level[g];
      level[g] += (s == 3 && g < 2) ? -100.0 : (s == 0 ? 0.0 : 10.0);
      step.push_back(s);
      id.push_back(g);
      x.push_back(15.0 * g);
      y.push_back(0.0);
      g4.push_back(level[g]);
      energy.push_back(with_energy ? level[g] / 2 : kNaN);
      dg4.push_back(s == 0 ? kNaN : level[g] - before);
      dtheta.push_back(s == 0 ? kNaN : 0.0);
      dna.push_back(s == 0 ? kNaN : 0.0);
      dg2.push_back(s == 0 ? kNaN : 0.0);
    }
    for (auto [a, b] : std::vector<std::pair<int, int>>{{0, 1}, {1, 2}, {2, -1}}) {
      cs.push_back(s);
      ca.push_back(a);
      cb.push_back(b);
    }
  }
  run.tracks.AddColumn("step", step);
  run.tracks.AddColumn("grain_id", id);
  run.tracks.AddColumn("x_mm", x);
  run.tracks.AddColumn("y_mm", y);
  run.tracks.AddColumn("g4", g4);
  run.tracks.AddColumn("energy", energy);
  run.tracks.AddColumn("dg4", dg4);
  run.tracks.AddColumn("dtheta", dtheta);
  run.tracks.AddColumn("dna_mm", dna);
  run.tracks.AddColumn("dg2_sum", dg2);
  run.contacts.AddColumn("step", cs);
  run.contacts.AddColumn("grain_a", ca);
  run.contacts.AddColumn("grain_b", cb);
  run.steps.AddColumn("step", {0, 1, 2, 3, 4, 5, 6, 7});
  run.steps.AddColumn("strain", {0, 1, 2, 3, 2, 1, 0, 1});
  run.steps.AddColumn("strain_accumulated", {0, 1, 2, 3, 4, 5, 6, 7});
  run.steps.AddColumn("reversal", {0, 0, 0, 0, 1, 0, 0, 1});
  run.steps.AddColumn("z", {4, 4, 4, 3.5, 3, 3, 3, 3});
  return run;
}

AvalancheConfig Small() {
  AvalancheConfig c;
  c.statistics.bootstrap = 5;
  c.statistics.gof_resamples = 5;
  c.global.reversal_exclusion_steps = 0;
  return c;
}

TEST(Analysis, RunOfThreeGrains) {
  const RunTables run = SmallRun(false);
  const AvalancheAnalysis a = AnalyzeRun(run.tracks, run.contacts, run.steps, Small());
  EXPECT_EQ(a.energy_column, "g4");  // energy has no values: Σ g4
  // Global: E = 1500, 1530, 1560, 1370, 1400, ...: one release of 190 at step 3 (strain 3).
  ASSERT_EQ(a.global.avalanches.size(), 1u);
  const GlobalAvalanche& g = a.global.avalanches[0];
  EXPECT_DOUBLE_EQ(g.size, 190.0);
  EXPECT_DOUBLE_EQ(g.start_strain, 2.0);
  EXPECT_DOUBLE_EQ(g.end_strain, 4.0);
  EXPECT_DOUBLE_EQ(g.depinning_energy, 1560.0);
  EXPECT_DOUBLE_EQ(g.z_start, 4.0);
  // Local: one energy-drop avalanche of grains 0 and 1 at step 3; an energy rise never
  // exceeds 60; the others never fire.
  ASSERT_EQ(a.local.size(), 6u);
  for (const LocalAvalancheResult& l : a.local) {
    const bool drop = l.criterion.criterion == Criterion::kEnergyDrop;
    ASSERT_EQ(l.avalanches.size(), drop ? 1u : 0u) << ToString(l.criterion.criterion);
    if (!drop) continue;
    EXPECT_EQ(l.avalanches[0].n_grains, 2);
    EXPECT_DOUBLE_EQ(l.avalanches[0].total_change, 200.0);
    EXPECT_DOUBLE_EQ(l.avalanches[0].x_mm, 7.5);
  }
  // Local avalanches in the global one: one energy drop, none of the others.
  ASSERT_EQ(a.local_in_global.size(), 6u);
  EXPECT_EQ(a.local_in_global[2], std::vector<int>{1});
  EXPECT_EQ(a.local_in_global[0], std::vector<int>{0});
  // Statistics: every data set and quantity, flagged (far too few to fit).
  ASSERT_EQ(a.stats.size(), 7u);
  EXPECT_EQ(a.stats[0].name, "global");
  EXPECT_EQ(a.stats[1].name, "local_rotation");
  EXPECT_EQ(a.stats[3].name, "local_energy_drop");
  ASSERT_EQ(a.stats[3].quantities.size(), 3u);
  EXPECT_EQ(a.stats[3].quantities[2].name, "n_grains");
  EXPECT_EQ(a.stats[3].quantities[2].fit.flags,
            (std::vector<std::string>{"all_equal", "too_few_points"}));
  EXPECT_EQ(a.stats[1].quantities[0].fit.flags, std::vector<std::string>{"no_data"});
  EXPECT_TRUE(a.stats[0].quantities[0].cutoff.ok);
  EXPECT_DOUBLE_EQ(a.stats[0].quantities[0].cutoff.e0, 95.0);  // 190² / (2 · 190)
  // The signed strain goes 0 → 3 → 0 → 1: Σ|Δγ| = 7 over 2 × 3: 7/6 cycles.
  EXPECT_NEAR(a.cycles, 7.0 / 6.0, 1e-12);
}

TEST(Analysis, EnergyColumnAndReversalExclusion) {
  const RunTables run = SmallRun(true);
  AvalancheConfig c = Small();
  AvalancheAnalysis a = AnalyzeRun(run.tracks, run.contacts, run.steps, c);
  EXPECT_EQ(a.energy_column, "energy");
  ASSERT_EQ(a.global.avalanches.size(), 1u);
  EXPECT_DOUBLE_EQ(a.global.avalanches[0].size, 95.0);  // energy = g4 / 2
  c.energy_column = "g4";
  a = AnalyzeRun(run.tracks, run.contacts, run.steps, c);
  EXPECT_DOUBLE_EQ(a.global.avalanches[0].size, 190.0);
  // The reversal at step 4 is one sample after the avalanche's sample 3.
  c.global.reversal_exclusion_steps = 1;
  a = AnalyzeRun(run.tracks, run.contacts, run.steps, c);
  EXPECT_TRUE(a.global.avalanches.empty());
  EXPECT_EQ(a.global.excluded_reversal, 1);
  c.energy_column = "pressure";
  EXPECT_THROW(AnalyzeRun(run.tracks, run.contacts, run.steps, c), std::runtime_error);
}

TEST(Analysis, EnergyTableSignal) {
  Table e("energy.csv");
  e.AddColumn("strain", {0, 1, 2, 3, 4});
  e.AddColumn("energy", {10, 10, 6, 6, 6});
  const AvalancheAnalysis a = AnalyzeSignal(GlobalSignalFromTable(e), Small());
  ASSERT_EQ(a.global.avalanches.size(), 1u);
  EXPECT_DOUBLE_EQ(a.global.avalanches[0].size, 4.0);
  ASSERT_EQ(a.stats.size(), 1u);
  EXPECT_EQ(a.stats[0].quantities.size(), 2u);
  Table bad("energy.csv");
  bad.AddColumn("strain", {0, 1, 0.5});
  bad.AddColumn("energy", {1, 1, 1});
  try {
    GlobalSignalFromTable(bad);
    FAIL();
  } catch (const std::runtime_error& err) {
    EXPECT_NE(std::string(err.what()).find("energy.csv: line 4 (data row 3), column 'strain'"),
              std::string::npos)
        << err.what();
  }
}

TEST(Analysis, ConfigCheck) {
  AvalancheConfig c;
  c.criteria.push_back(DefaultLocalCriterion(Criterion::kRotation));
  EXPECT_THROW(c.Check(), std::invalid_argument);
  c = AvalancheConfig();
  c.spatial_shape_n_max = 2;
  try {
    c.Check();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("AvalancheConfig.spatial_shape_n_max = 2: must be", 0),
              0u);
  }
}

}  // namespace
}  // namespace fringe
