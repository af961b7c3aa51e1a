// Contacts and coordination: the gap rule at its boundary, walls, Z and rattlers on a constructed
// network, agreement with the relaxed packing's true contacts, and the G^2 confirmation on a
// rendered packing (seeds stated).
#include "tracking/contacts.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <tuple>

#include "imaging/image_io.h"
#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/sequence.h"
#include "tests/testing/test_util.h"
#include "tracking/coordination.h"

namespace fringe {
namespace {

GrainRecord Disk(int id, double x, double y, double r) {
  GrainRecord g;
  g.id = id;
  g.x_px = x;
  g.y_px = y;
  g.radius_px = r;
  return g;
}

TEST(Contacts, GapRuleAtItsBoundary) {
  ContactOptions o;
  o.gap_px = 1.0;
  o.gap_auto = false;
  // Centre distances 20 + 30 + {0.999, 1.001}, and an overlapping pair.
  const std::vector<GrainRecord> g = {Disk(0, 0, 0, 20),   Disk(1, 50.999, 0, 30),
                                      Disk(2, 0, 200, 20), Disk(3, 51.001, 200, 30),
                                      Disk(4, 0, 400, 20), Disk(5, 45, 400, 30)};
  const std::vector<GrainContact> c = FindContacts(g, std::nullopt, o);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(std::make_pair(c[0].a, c[0].b), std::make_pair(0, 1));
  EXPECT_NEAR(c[0].gap_px, 0.999, 1e-9);
  EXPECT_EQ(std::make_pair(c[1].a, c[1].b), std::make_pair(4, 5));
  EXPECT_NEAR(c[1].gap_px, -5.0, 1e-9);
  EXPECT_FALSE(c[0].confirmed.has_value());
  o.gap_px = 0.0;
  EXPECT_EQ(FindContacts(g, std::nullopt, o).size(), 1u);
}

// The frame's own tolerance: a chain of grains whose visible edges sit inside the physical ones.
TEST(Contacts, ToleranceFollowsTheFramesContactOffset) {
  // A row of touching grains (r 45) seen smaller, gaps 3..5 px: nearest-neighbour gaps 3, 3, 4,
  // 4, 4, 4, 5 and 7.5, median (offset) 4, tolerance 8 (cap 0.2 x 45 = 9 px); a grain above the
  // second 7.5 px away is a candidate, one below the first 9 px away is not.
  std::vector<GrainRecord> g;
  const double gaps[] = {3.0, 4.0, 5.0, 4.0, 4.0, 5.0};
  double x = 100;
  for (int i = 0; i < 7; ++i) {
    g.push_back(Disk(i, x, 200, 45));
    if (i < 6) x += 90 + gaps[i];
  }
  g.push_back(Disk(7, 100, 200 + 90 + 9.0, 45));
  g.push_back(Disk(8, 100 + 90 + 3.0, 200 - 90 - 7.5, 45));
  ContactOptions o;
  ContactRule rule;
  const std::vector<GrainContact> c = FindContacts(g, std::nullopt, o, &rule);
  EXPECT_NEAR(rule.offset_px, 4.0, 1e-9);
  EXPECT_NEAR(rule.tolerance_px, 8.0, 1e-9);
  std::set<std::pair<int, int>> pairs;
  for (const GrainContact& k : c) pairs.insert({k.a, k.b});
  for (int i = 0; i < 6; ++i) EXPECT_EQ(pairs.count({i, i + 1}), 1u) << i;
  EXPECT_EQ(pairs.count({1, 8}), 1u);
  EXPECT_EQ(pairs.count({0, 7}), 0u);
  // Touching grains (renders): offset 0, the tolerance gap_px.
  std::vector<GrainRecord> touching = {Disk(0, 0, 0, 20), Disk(1, 40, 0, 20), Disk(2, 80.2, 0, 20)};
  FindContacts(touching, std::nullopt, o, &rule);
  EXPECT_NEAR(rule.offset_px, 0.0, 1e-9);
  EXPECT_NEAR(rule.tolerance_px, 1.0, 1e-9);
  // Grains far apart: no offset from them, and the cap bounds the tolerance.
  std::vector<GrainRecord> loose = {Disk(0, 0, 0, 20), Disk(1, 47, 0, 20), Disk(2, 94, 0, 20)};
  FindContacts(loose, std::nullopt, o, &rule);
  EXPECT_NEAR(rule.offset_px, 0.0, 1e-9);  // 7 px gaps exceed the cap (0.2 x 20 = 4 px)
  EXPECT_NEAR(rule.tolerance_px, 1.0, 1e-9);
  o.max_gap_radius_factor = 0.5;
  FindContacts(loose, std::nullopt, o, &rule);
  EXPECT_NEAR(rule.offset_px, 7.0, 1e-9);
  EXPECT_NEAR(rule.tolerance_px, 10.0, 1e-9);  // offset + offset = 14, capped at 0.5 x 20
}

TEST(Contacts, WallsCountForGrainsTouchingThem) {
  ContactOptions o;
  o.gap_px = 1.0;
  const Walls w{0, 200, 0, 100};
  const std::vector<GrainRecord> g = {Disk(0, 20.5, 50, 20), Disk(1, 100, 50, 20),
                                      Disk(2, 179.5, 79.5, 20)};
  std::vector<GrainContact> c = FindContacts(g, w, o);
  std::set<std::pair<int, WallSide>> walls;
  for (const GrainContact& k : c) {
    EXPECT_EQ(k.b, -1);
    walls.insert({k.a, k.wall});
  }
  EXPECT_EQ(walls, (std::set<std::pair<int, WallSide>>{
                       {0, WallSide::kXLeft}, {2, WallSide::kXRight}, {2, WallSide::kYBottom}}));
  o.walls = false;
  EXPECT_TRUE(FindContacts(g, w, o).empty());
  EXPECT_TRUE(FindContacts(g, std::nullopt, ContactOptions{}).empty());
  EXPECT_EQ(ToString(WallSide::kYTop), "y_top");
}

TEST(Contacts, CoordinationExcludesRattlers) {
  // Grain 0 touches 1, 2 and a wall; 1 touches 0 and 2; 2 touches 0 and 1; 3 touches nothing;
  // 4 only a wall. Bearing: 0 (3), 1 (2), 2 (2): Z = 7/3; rattlers 3 and 4.
  auto contact = [](int a, int b, WallSide wall) {
    GrainContact k;
    k.a = a;
    k.b = b;
    k.wall = wall;
    return k;
  };
  const std::vector<GrainContact> c = {
      contact(0, 1, WallSide::kNone), contact(0, 2, WallSide::kNone),
      contact(1, 2, WallSide::kNone), contact(0, -1, WallSide::kXLeft),
      contact(4, -1, WallSide::kYTop)};
  const Coordination z = ComputeCoordination(5, c);
  EXPECT_EQ(z.contacts, (std::vector<int>{3, 2, 2, 0, 1}));
  EXPECT_EQ(z.bearing, 3);
  EXPECT_EQ(z.rattlers, 2);
  ASSERT_TRUE(z.z);
  EXPECT_DOUBLE_EQ(*z.z, 7.0 / 3.0);
  // Only confirmed contacts: none confirmed -> no bearing grains, no Z.
  const Coordination none = ComputeCoordination(5, c, true);
  EXPECT_EQ(none.bearing, 0);
  EXPECT_FALSE(none.z);
  EXPECT_FALSE(ComputeCoordination(0, {}).z);
}

// 80 grains at 4 px/mm in 800 x 600 px (seed 5), compressed to 300 N/m.
const Scene& Packed() {
  static const Scene scene = [] {
    PackingOptions o;
    o.grains = 80;
    o.phi = 0.8;
    o.seed = 5;
    o.width_px = 800;
    o.height_px = 600;
    o.px_per_mm = 4.0;
    o.pressure_N_per_m = 300.0;
    return MakePacking(o).scene;
  }();
  return scene;
}

TEST(Contacts, GapZeroOnTrueCentresGivesTheTrueNetworkAndZ) {
  const Scene& s = Packed();
  const std::vector<GrainRecord> g = TrueGrainRecords(s);
  const Walls w{s.cell->x_left, s.cell->x_right, s.cell->y_top, s.cell->y_bottom};
  ContactOptions o;
  o.gap_px = 0.0;
  std::set<std::tuple<int, int, int>> found, truth;
  for (const GrainContact& c : FindContacts(g, w, o)) {
    found.insert({g[c.a].id, c.b >= 0 ? g[c.b].id : -1, static_cast<int>(c.wall)});
  }
  for (const Grain& grain : s.grains) {
    for (const Contact& c : grain.contacts) {
      if (c.partner_id >= 0 && grain.id < c.partner_id) truth.insert({grain.id, c.partner_id, 0});
      if (c.wall != Wall::kNone) {
        const WallSide side = c.wall == Wall::kLeft    ? WallSide::kXLeft
                              : c.wall == Wall::kRight ? WallSide::kXRight
                              : c.wall == Wall::kTop   ? WallSide::kYTop
                                                       : WallSide::kYBottom;
        truth.insert({grain.id, -1, static_cast<int>(side)});
      }
    }
  }
  EXPECT_EQ(found, truth);
  // Z by the same rule as the packing report.
  const Coordination z = ComputeCoordination(static_cast<int>(g.size()), FindContacts(g, w, o));
  PackingReport report;
  Scene copy = s;
  report = RelaxScene(RelaxOptions{}, &copy);
  ASSERT_TRUE(z.z);
  EXPECT_NEAR(*z.z, report.mean_coordination, 1e-12);
  EXPECT_EQ(z.rattlers, report.rattlers);
}

TEST(Contacts, ConfirmationOnTheRenderedPolarizedImage) {
  // Candidates with a generous gap (10 px) include neighbours that do not touch; on the rendered
  // image (no noise) the G^2 check keeps nearly every true contact and rejects most false ones.
  // At the sample's scale, 6.5 px/mm (radii 41 and 52 px; 60 grains, seed 5, 300 N/m). At
  // 4 px/mm (radii 25 px) the probes are too small to tell: most false candidates pass.
  PackingOptions po;
  po.grains = 60;
  po.phi = 0.8;
  po.seed = 5;
  po.width_px = 900;
  po.height_px = 700;
  po.px_per_mm = 6.5;
  po.pressure_N_per_m = 300.0;
  const Scene s = MakePacking(po).scene;
  RenderOptions ro;
  ro.white = false;
  ro.uv = false;
  const RenderedScene rendered = RenderScene(s, ro);
  const cv::Mat map = ContactG2Map(rendered.polarized);
  const std::vector<GrainRecord> g = TrueGrainRecords(s);
  const Walls w{s.cell->x_left, s.cell->x_right, s.cell->y_top, s.cell->y_bottom};
  ContactOptions o;
  o.gap_px = 10.0;
  o.gap_auto = false;
  std::vector<GrainContact> c = FindContacts(g, w, o);
  ContactRule rule;
  ConfirmContacts(g, map, o, &c, &rule);
  EXPECT_GT(rule.baseline_g2, 0.0);
  EXPECT_DOUBLE_EQ(rule.threshold_g2, o.confirm_relative * rule.baseline_g2);
  int true_total = 0, true_confirmed = 0, false_total = 0, false_confirmed = 0;
  for (const GrainContact& k : c) {
    ASSERT_TRUE(k.confirmed.has_value());
    const bool real = k.gap_px < 0.0;  // relaxed contacts overlap; non-contacts do not
    (real ? true_total : false_total)++;
    if (*k.confirmed) (real ? true_confirmed : false_confirmed)++;
  }
  ASSERT_GT(true_total, 100);
  ASSERT_GT(false_total, 5);
  EXPECT_GE(true_confirmed, 0.9 * true_total);
  EXPECT_LE(false_confirmed, 0.5 * false_total);
  // A map of the wrong type is refused.
  EXPECT_THROW(ConfirmContacts(g, rendered.polarized, o, &c), std::invalid_argument);
}

// The PeGS frame (K. E. Daniels, J. E. Kollmer, J. G. Puckett, Rev. Sci. Instrum. 88, 051808
// (2017); tests/data/pegs/pegs_step09-0001.jpg): 29 disks in a box, red channel the
// particles, green the fringes. Before the frame's own tolerance the rule found 0 contacts (the
// visible edges lie 1-3 px inside the physical ones). Checked by eye on an overlay of the
// candidates: four grains carry no fringes (their contacts must not be confirmed); the force
// chains' contacts (bright spots on both sides) must be. A fifth grain that looked unloaded at
// full view (272, 339) has one weak contact, to (137, 408): a faint spot on each side, seen only
// zoomed in, and confirmed.
TEST(Contacts, ContactsOnRealFrame) {
  const std::string path = testing::TestDataPath("pegs/pegs_step09-0001.jpg");
  ASSERT_TRUE(std::ifstream(path)) << "no " << path;
  StepImages images;
  images.white = ReadImage(path + ":red");
  images.polarized = ReadImage(path + ":green");
  const StepResult step = DetectStep(images, StepOptions{});
  const std::vector<GrainRecord>& g = step.grains;
  ASSERT_EQ(g.size(), 29u);
  auto at = [&](double x, double y) {  // the grain whose centre lies within 10 px of (x, y)
    for (size_t i = 0; i < g.size(); ++i) {
      if (std::hypot(g[i].x_px - x, g[i].y_px - y) < 10.0) return static_cast<int>(i);
    }
    ADD_FAILURE() << "no grain at " << x << ", " << y;
    return -1;
  };
  ContactOptions o;
  ContactRule rule;
  std::vector<GrainContact> c = FindContacts(g, WallsFromPacking(g), o, &rule);
  ConfirmContacts(g, ContactG2Map(images.polarized), o, &c, &rule);
  std::printf("pegs: offset %.2f px, tolerance %.2f px, baseline %.2e, %zu candidates\n",
              rule.offset_px, rule.tolerance_px, rule.baseline_g2, c.size());
  // Touching grains' gaps reach 6.3 px; the nearest non-touching neighbours are 8.2 px apart.
  EXPECT_GT(rule.offset_px, 3.0);
  EXPECT_LT(rule.offset_px, 4.5);
  EXPECT_GT(rule.tolerance_px, 6.3);
  EXPECT_LT(rule.tolerance_px, 8.2);
  std::set<std::pair<int, int>> confirmed;
  int pairs_confirmed = 0, walls_confirmed = 0;
  for (const GrainContact& k : c) {
    if (!*k.confirmed) continue;
    confirmed.insert({std::min(k.a, k.b), std::max(k.a, k.b)});
    (k.b >= 0 ? pairs_confirmed : walls_confirmed)++;
  }
  std::printf("pegs: %d pair and %d wall contacts confirmed\n", pairs_confirmed, walls_confirmed);
  EXPECT_GE(pairs_confirmed, 25);
  EXPECT_LE(pairs_confirmed, 33);
  EXPECT_GE(walls_confirmed, 5);
  const int unloaded[] = {at(114, 176), at(728, 205), at(134, 538), at(552, 715)};
  for (const auto& [a, b] : confirmed) {
    for (int u : unloaded) {
      EXPECT_TRUE(a != u && b != u) << a << "-" << b << ": grain " << u << " has no fringes";
    }
  }
  const std::pair<int, int> chains[] = {{at(395, 188), at(547, 188)}, {at(626, 317), at(752, 347)},
                                        {at(391, 528), at(465, 606)}, {at(589, 568), at(732, 619)},
                                        {at(401, 318), at(374, 422)}, {at(139, 719), at(269, 708)},
                                        {at(272, 339), at(137, 408)}};
  for (const auto& [a, b] : chains) {
    EXPECT_EQ(confirmed.count({std::min(a, b), std::max(a, b)}), 1u) << a << "-" << b;
  }
  EXPECT_EQ(confirmed.count({-1, at(547, 188)}), 1u);  // the top wall on the top right grain
}

TEST(Contacts, ProbeSitsInsideTheGrainAtTheContact) {
  const GrainRecord g = Disk(0, 100, 100, 40);
  ContactOptions o;
  o.confirm_radius_factor = 0.25;
  const ProbeDisk p = ContactProbe(g, 0.0, 1.0, o);
  EXPECT_DOUBLE_EQ(p.radius, 10.0);
  EXPECT_DOUBLE_EQ(p.x, 100.0);
  EXPECT_DOUBLE_EQ(p.y, 129.0);  // 40 - 10 - 1 px in from the centre
  cv::Mat ones(200, 200, CV_32FC1, cv::Scalar(2.0));
  EXPECT_DOUBLE_EQ(*MeanInProbe(ones, p), 2.0);
  EXPECT_FALSE(MeanInProbe(ones, ProbeDisk{-50, -50, 5}).has_value());
}

using ContactCheckCase = testing::OptionsCheckCase<ContactOptions>;
class ContactCheck : public ::testing::TestWithParam<ContactCheckCase> {};
TEST_P(ContactCheck, NamesTheField) {
  ContactOptions o;
  GetParam().mutate(o);
  testing::ExpectCheckNamesField(o, "ContactOptions", GetParam());
}
INSTANTIATE_TEST_SUITE_P(
    Contacts,
    ContactCheck,
    ::testing::Values(
        ContactCheckCase{"gap", [](ContactOptions& o) { o.gap_px = -1; }, "gap_px"},
        ContactCheckCase{"radius", [](ContactOptions& o) { o.confirm_radius_factor = 0.9; },
                         "confirm_radius_factor"},
        ContactCheckCase{"g2", [](ContactOptions& o) { o.confirm_g2 = -1; }, "confirm_g2"},
        ContactCheckCase{"relative", [](ContactOptions& o) { o.confirm_relative = -1; },
                         "confirm_relative"},
        ContactCheckCase{"cap", [](ContactOptions& o) { o.max_gap_radius_factor = 0; },
                         "max_gap_radius_factor"}),
    [](const auto& info) { return info.param.name; });

}  // namespace
}  // namespace fringe
