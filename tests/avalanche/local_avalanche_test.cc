// Local avalanches: the paper's clustering example by hand (Bares et al., Fig. 5C: 6 active grains
// in 2 clusters at step j, linked across j − 1 ... j + 1), wall contacts, missing values, the
// table checks, the non-affine position, and the local–global and rotation-overlap links.
#include "avalanche/local_avalanche.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Grains: 1 red, 2 pink, 3 blue, 4 black, 5 grey, 6 cyan, 7 brown, 8 and 9 never active.
enum { kRed = 1, kPink, kBlue, kBlack, kGrey, kCyan, kBrown, kOther8, kOther9 };

struct RunTables {
  Table tracks{"tracks.csv"};
  Table contacts{"contacts.csv"};
  Table steps{"steps.csv"};
};

// Steps 0..4 (the paper's j − 2 ... j + 2 with j = 2). Rotation of an active grain: 10°, of the
// others 1°; none at step 0 (the d* columns are empty at a grain's first step).
RunTables PaperExample() {
  const std::vector<std::vector<int>> active = {
      {},                                          // j − 2: nothing
      {kRed, kBrown},                              // j − 1: brown with red
      {kRed, kPink, kBlue, kBlack, kGrey, kCyan},  // j: 6 active grains, 2 clusters
      {kBlack, kGrey},                             // j + 1
      {kCyan},                                     // j + 2: cyan again, not consecutive with j
  };
  // Contacts at every step: a chain red–pink–blue–black–grey, brown–red, cyan–8, 8–9, plus a
  // wall contact of cyan and (step 3) cyan–grey while cyan is inactive.
  std::vector<double> step, id, x, y, dtheta;
  std::vector<double> cs, ca, cb;
  for (int s = 0; s < 5; ++s) {
    for (int g = 1; g <= 9; ++g) {
      step.push_back(s);
      id.push_back(g);
      x.push_back(10.0 * g);
      y.push_back(5.0);
      bool on = false;
      for (int a : active[s]) on = on || a == g;
      dtheta.push_back(s == 0 ? kNaN : (on ? 10.0 : 1.0) * kDeg);
    }
    for (auto [a, b] : std::vector<std::pair<int, int>>{{kRed, kPink},
                                                        {kPink, kBlue},
                                                        {kBlue, kBlack},
                                                        {kBlack, kGrey},
                                                        {kRed, kBrown},
                                                        {kCyan, kOther8},
                                                        {kOther8, kOther9},
                                                        {kCyan, -1}}) {
      cs.push_back(s);
      ca.push_back(a);
      cb.push_back(b);
    }
    if (s == 3) {
      cs.push_back(s);
      ca.push_back(kGrey);
      cb.push_back(kCyan);
    }
  }
  RunTables run;
  run.tracks.AddColumn("step", step);
  run.tracks.AddColumn("grain_id", id);
  run.tracks.AddColumn("x_mm", x);
  run.tracks.AddColumn("y_mm", y);
  run.tracks.AddColumn("dtheta", dtheta);
  run.contacts.AddColumn("step", cs);
  run.contacts.AddColumn("grain_a", ca);
  run.contacts.AddColumn("grain_b", cb);
  run.steps.AddColumn("step", {0, 1, 2, 3, 4});
  run.steps.AddColumn("strain_accumulated", {0.0, 0.1, 0.2, 0.3, 0.4});
  return run;
}

LocalAvalancheResult Detect(const RunTables& run, const LocalCriterion& c) {
  const GrainTracks t = LoadGrainTracks(run.tracks, run.steps);
  return DetectLocalAvalanches(t, LoadContacts(run.contacts, t), run.tracks.Column(c.column), c);
}

TEST(LocalAvalanche, PaperClusteringExample) {
  const RunTables run = PaperExample();
  const LocalAvalancheResult r = Detect(run, DefaultLocalCriterion(Criterion::kRotation));
  ASSERT_EQ(r.avalanches.size(), 3u);
  EXPECT_EQ(r.active_rows.size(), 2u + 6 + 2 + 1);
  // The paper's avalanche: red, pink, blue, black, grey and brown, created at j − 1, ending at
  // j + 1; N = 6.
  const LocalAvalanche& a = r.avalanches[0];
  EXPECT_EQ(a.start_step, 1);
  EXPECT_EQ(a.end_step, 3);
  EXPECT_EQ(a.n_steps, 3);
  EXPECT_EQ(a.n_grains, 6);
  EXPECT_EQ(a.n_active, 9);
  EXPECT_NEAR(a.total_change, 90.0, 1e-9);  // 9 active rows × 10°
  EXPECT_DOUBLE_EQ(a.start_strain, 0.0);    // γ of step j − 2: activity at j − 1 began there
  EXPECT_DOUBLE_EQ(a.end_strain, 0.3);
  EXPECT_DOUBLE_EQ(a.duration, 0.3);
  // Centroid weighted by active steps: rows 7, 1 | 1, 2, 3, 4, 5 | 4, 5 → Σ x = 320 mm over 9.
  EXPECT_NEAR(a.x_mm, 320.0 / 9.0, 1e-12);
  EXPECT_DOUBLE_EQ(a.y_mm, 5.0);
  // Cyan alone at j: its contacts are with an inactive grain and a wall.
  const LocalAvalanche& cyan = r.avalanches[1];
  EXPECT_EQ(cyan.start_step, 2);
  EXPECT_EQ(cyan.end_step, 2);
  EXPECT_EQ(cyan.n_grains, 1);
  EXPECT_DOUBLE_EQ(cyan.x_mm, 60.0);
  // Cyan again at j + 2: a step without activity in between starts a new avalanche, and its
  // contact with grey at j + 1 (cyan inactive then) links nothing.
  EXPECT_EQ(r.avalanches[2].start_step, 4);
  EXPECT_EQ(r.avalanches[2].n_grains, 1);
  // Every active row knows its avalanche.
  const GrainTracks t = LoadGrainTracks(run.tracks, run.steps);
  EXPECT_EQ(r.AvalancheOf(t.RowOf(2, kGrey)), 0);
  EXPECT_EQ(r.AvalancheOf(t.RowOf(2, kCyan)), 1);
  EXPECT_EQ(r.AvalancheOf(t.RowOf(2, kOther8)), -1);
}

TEST(LocalAvalanche, ThresholdIsStrictAndSignSelectsDropOrRise) {
  RunTables run = PaperExample();
  // dna_mm exactly at the 1.2 mm threshold is not above it; 1.2000001 is.
  const GrainTracks t = LoadGrainTracks(run.tracks, run.steps);
  std::vector<double> dna(run.tracks.rows(), 0.0);
  dna[t.RowOf(1, kRed)] = 1.2;
  dna[t.RowOf(1, kPink)] = 1.2000001;
  run.tracks.AddColumn("dna_mm", dna);
  const LocalAvalancheResult r = Detect(run, DefaultLocalCriterion(Criterion::kDisplacement));
  ASSERT_EQ(r.avalanches.size(), 1u);
  EXPECT_EQ(r.AvalancheOf(t.RowOf(1, kPink)), 0);
  EXPECT_EQ(r.AvalancheOf(t.RowOf(1, kRed)), -1);
  LocalCriterion c = DefaultLocalCriterion(Criterion::kRotation);
  c.sign = -1.0;  // a "drop" of a quantity that only rose: nothing
  EXPECT_TRUE(Detect(run, c).avalanches.empty());
}

TEST(LocalAvalanche, OverlapsAndLocalInGlobal) {
  RunTables run = PaperExample();
  // A displacement criterion active only for blue at step j.
  std::vector<double> dna(run.tracks.rows(), 0.0);
  const GrainTracks t = LoadGrainTracks(run.tracks, run.steps);
  dna[t.RowOf(2, kBlue)] = 2.0;
  run.tracks.AddColumn("dna_mm", dna);
  const LocalAvalancheResult rot = Detect(run, DefaultLocalCriterion(Criterion::kRotation));
  const LocalAvalancheResult disp = Detect(run, DefaultLocalCriterion(Criterion::kDisplacement));
  ASSERT_EQ(disp.avalanches.size(), 1u);
  const std::vector<bool> flags = Overlaps(rot, disp);
  EXPECT_EQ(flags, (std::vector<bool>{true, false, false}));
  // By size: N = 1 (two, none overlapping), N = 5–8 (one, overlapping).
  const std::vector<OverlapClass> classes = OverlapRatioBySize(rot.avalanches, {flags});
  ASSERT_EQ(classes.size(), 2u);
  EXPECT_EQ(classes[0].n_lo, 1);
  EXPECT_EQ(classes[0].count, 2);
  EXPECT_EQ(classes[0].ratio[0], 0.0);
  EXPECT_EQ(classes[1].n_lo, 5);
  EXPECT_EQ(classes[1].n_hi, 8);
  EXPECT_EQ(classes[1].ratio[0], 1.0);
  // Global avalanches over (0.05, 0.25) and (0.35, 0.5): the first overlaps the 6-grain
  // avalanche [0, 0.3] and cyan [0.1, 0.2]; the second cyan's [0.3, 0.4].
  GlobalAvalanche g1, g2;
  g1.start_strain = 0.05;
  g1.end_strain = 0.25;
  g2.start_strain = 0.35;
  g2.end_strain = 0.5;
  EXPECT_EQ(CountLocalInGlobal({g1, g2}, rot.avalanches), (std::vector<int>{2, 1}));
}

TEST(LocalAvalanche, TableErrorsNameTheRow) {
  RunTables run = PaperExample();
  // A contact with a grain the tracks do not have at that step.
  Table contacts("contacts.csv");
  contacts.AddColumn("step", {2});
  contacts.AddColumn("grain_a", {1});
  contacts.AddColumn("grain_b", {42});
  const GrainTracks t = LoadGrainTracks(run.tracks, run.steps);
  try {
    LoadContacts(contacts, t);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("contacts.csv: line 2 (data row 1), column 'grain_b'"),
              std::string::npos)
        << e.what();
  }
  // Rows out of grain order.
  Table tracks("tracks.csv");
  tracks.AddColumn("step", {0, 0, 1});
  tracks.AddColumn("grain_id", {2, 1, 1});
  tracks.AddColumn("x_mm", {0, 0, 0});
  tracks.AddColumn("y_mm", {0, 0, 0});
  try {
    LoadGrainTracks(tracks, run.steps);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("tracks.csv: line 3 (data row 2), column 'grain_id'"),
              std::string::npos)
        << e.what();
  }
  // A step that steps.csv lacks.
  Table steps("steps.csv");
  steps.AddColumn("step", {0});
  steps.AddColumn("strain_accumulated", {0});
  try {
    LoadGrainTracks(run.tracks, steps);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("step 1 is not in steps.csv"), std::string::npos)
        << e.what();
  }
  // A fractional grain id.
  Table frac("tracks.csv");
  frac.AddColumn("step", {0});
  frac.AddColumn("grain_id", {1.5});
  EXPECT_THROW(LoadGrainTracks(frac, run.steps), std::runtime_error);
}

TEST(LocalAvalanche, NonAffinePositionRemovesTheAccumulatedAffineDisplacement) {
  // Two grains moving purely affinely by (+2, −1) px per step; x_mm = 5 + x / 10,
  // y_mm = 100 − y / 10 (a flipped axis). Their non-affine positions stay where they started.
  Table tracks("tracks.csv");
  std::vector<double> step, id, x, y, xm, ym, dx, dy;
  for (int s = 0; s < 4; ++s) {
    for (int g = 0; g < 2; ++g) {
      const double px = 100.0 * (g + 1) + 2.0 * s, py = 50.0 - 1.0 * s;
      step.push_back(s);
      id.push_back(g);
      x.push_back(px);
      y.push_back(py);
      xm.push_back(5.0 + px / 10.0);
      ym.push_back(100.0 - py / 10.0);
      dx.push_back(s == 0 ? kNaN : 2.0);
      dy.push_back(s == 0 ? kNaN : -1.0);
    }
  }
  for (auto [name, v] :
       std::vector<std::pair<const char*, std::vector<double>*>>{{"step", &step},
                                                                 {"grain_id", &id},
                                                                 {"x", &x},
                                                                 {"y", &y},
                                                                 {"x_mm", &xm},
                                                                 {"y_mm", &ym},
                                                                 {"dx_affine", &dx},
                                                                 {"dy_affine", &dy}}) {
    tracks.AddColumn(name, *v);
  }
  Table steps("steps.csv");
  steps.AddColumn("step", {0, 1, 2, 3});
  steps.AddColumn("strain_accumulated", {0, 1, 2, 3});
  const GrainTracks t = LoadGrainTracks(tracks, steps);
  EXPECT_TRUE(t.non_affine_corrected);
  for (size_t r = 0; r < t.rows(); ++r) {
    const int g = static_cast<int>(t.grain[r]);
    EXPECT_NEAR(t.x_na_mm[r], 5.0 + 10.0 * (g + 1), 1e-9) << r;
    EXPECT_NEAR(t.y_na_mm[r], 95.0, 1e-9) << r;
  }
}

using CriterionCase = testing::OptionsCheckCase<LocalCriterion>;
class LocalCriterionCheck : public ::testing::TestWithParam<CriterionCase> {};
TEST_P(LocalCriterionCheck, NamesTheField) {
  LocalCriterion c = DefaultLocalCriterion(Criterion::kRotation);
  GetParam().mutate(c);
  testing::ExpectCheckNamesField(c, "LocalCriterion(rotation)", GetParam());
}
INSTANTIATE_TEST_SUITE_P(
    Fields,
    LocalCriterionCheck,
    ::testing::Values(CriterionCase{"empty_column", [](auto& c) { c.column = ""; }, "column"},
                      CriterionCase{"sign", [](auto& c) { c.sign = 0.5; }, "sign"},
                      CriterionCase{"scale", [](auto& c) { c.scale = 0; }, "scale"},
                      CriterionCase{"threshold", [](auto& c) { c.threshold = -1; }, "threshold"}),
    [](const auto& info) { return info.param.name; });

TEST(LocalAvalanche, CriterionNames) {
  for (Criterion c : AllCriteria()) EXPECT_EQ(CriterionFromString(ToString(c)), c);
  EXPECT_THROW(CriterionFromString("spin"), std::invalid_argument);
  EXPECT_EQ(DefaultLocalCriterion(Criterion::kEnergyDrop).column, "dg4");
  EXPECT_EQ(DefaultLocalCriterion(Criterion::kEnergyDrop).sign, -1.0);
  EXPECT_EQ(DefaultLocalCriterion(Criterion::kPressureRise).column, "dg2_sum");
  EXPECT_EQ(DefaultLocalCriterion(Criterion::kPressureRise).threshold, 3.0);
  EXPECT_EQ(DefaultLocalCriterion(Criterion::kDisplacement).threshold, 1.2);
}

}  // namespace
}  // namespace fringe
