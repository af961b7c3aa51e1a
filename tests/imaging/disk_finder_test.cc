// Grain centres against the renderer's truth and against the real images in ../shared/data.
#include "imaging/disk_finder.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>

#include "imaging/image_io.h"
#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/renderer.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

// Issue 3's accuracy bound for rendered scenes with blur 1 px and noise sigma 0.02.
constexpr double kCentreRmsTolPx = 0.1;

struct Match {
  int missed = 0;
  int invented = 0;
  int wrong_class = 0;
  double rms_px = 0.0;
  double worst_px = 0.0;
};

// Matches detections to true grains (nearest within half the true radius).
Match Compare(const DetectionResult& found,
              const Scene& scene,
              bool skip_edge_truth,
              const std::vector<double>& class_radii) {
  Match m;
  std::vector<bool> used(found.grains.size(), false);
  double ss = 0;
  int n = 0;
  for (const Grain& g : scene.grains) {
    const bool cut = g.x_px - g.radius_px < 0 || g.y_px - g.radius_px < 0 ||
                     g.x_px + g.radius_px > scene.image.width - 1 ||
                     g.y_px + g.radius_px > scene.image.height - 1;
    double best_d = 0.0;
    const int best =
        testing::NearestIndex(found.grains, g.x_px, g.y_px, 0.5 * g.radius_px, &best_d);
    if (best < 0) {
      if (!(cut && skip_edge_truth)) ++m.missed;
      continue;
    }
    used[best] = true;
    const int true_class = g.radius_px > 0.5 * (class_radii.front() + class_radii.back()) ? 1 : 0;
    if (found.grains[best].size_class != true_class) ++m.wrong_class;
    if (!found.grains[best].edge) {
      ss += best_d * best_d;
      ++n;
      m.worst_px = std::max(m.worst_px, best_d);
    }
  }
  for (bool u : used) m.invented += !u;
  m.rms_px = n > 0 ? std::sqrt(ss / n) : 0.0;
  return m;
}

Scene NoisyPacking(int grains, int width, int height, uint64_t seed) {
  PackingOptions p;
  p.grains = grains;
  p.width_px = width;
  p.height_px = height;
  p.seed = seed;
  Scene s = MakePacking(p).scene;
  s.polarized.reset();
  s.uv.reset();
  s.effects = BlurThenNoise(1.0, 0.02, seed);
  return s;
}

TEST(DiskFinder, FindsEveryGrainOfARenderedPackingWithTheRightSize) {
  const Scene scene = NoisyPacking(60, 1300, 900, 4);
  const cv::Mat white = RenderScene(scene).white;
  // Both thresholds, with the radii given and estimated: the adaptive one needs a radius for its
  // window, so with estimated radii it runs after the estimate (it was once silently skipped).
  for (ThresholdMethod method : {ThresholdMethod::kOtsu, ThresholdMethod::kAdaptive}) {
    for (bool given : {false, true}) {
      DetectOptions o;
      o.threshold = method;
      if (given) o.radii_px = {59.69, 74.61};
      const DetectionResult r = FindGrains(white, o);
      ASSERT_EQ(r.class_radii_px.size(), 2u);
      EXPECT_EQ(r.threshold_method, method) << ToString(method);
      EXPECT_EQ(r.radii_estimated, !given);
      const Match m = Compare(r, scene, false, r.class_radii_px);
      std::printf(
          "%s, radii %s: found %zu of %zu, classes %.3f / %.3f px, missed %d, invented %d, "
          "wrong class %d, centre rms %.4f px (worst %.4f)\n",
          ToString(method).c_str(), given ? "given" : "estimated", r.grains.size(),
          scene.grains.size(), r.class_radii_px[0], r.class_radii_px[1], m.missed, m.invented,
          m.wrong_class, m.rms_px, m.worst_px);
      EXPECT_EQ(m.missed, 0);
      EXPECT_EQ(m.invented, 0);
      EXPECT_EQ(m.wrong_class, 0);
      EXPECT_LE(m.rms_px, kCentreRmsTolPx);
    }
  }
}

std::vector<cv::Point3d> ReadCentres(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // x,y,r
  std::vector<cv::Point3d> out;
  while (std::getline(in, line)) {
    double x, y, r;
    char c;
    std::istringstream ss(line);
    if (ss >> x >> c >> y >> c >> r) out.emplace_back(x, y, r);
  }
  return out;
}

// pepe's test images (J. Featherstone, MIT licence; ../shared/data/pepe): white disks of radius
// 50 px on strong noise, drawn at the rounded centres, some cut by the image edge.
TEST(DiskFinder, FindsEveryCentreOfPepesNoisyImages) {
  for (int k = 1; k <= 3; ++k) {
    const std::string base = testing::SharedDataPath("pepe/test_circles_" + std::to_string(k));
    if (!std::ifstream(base + ".bmp")) GTEST_SKIP() << "no " << base << ".bmp";
    const DetectionResult r = FindGrains(ReadImage(base + ".bmp"), DetectOptions{});
    const auto truth = ReadCentres(base + "_centers.csv");
    double ss = 0, worst = 0;
    int n = 0, missed = 0;
    for (const auto& t : truth) {
      const double tx = std::round(t.x), ty = std::round(t.y);
      double best = 0.0;
      const int i = testing::NearestIndex(r.grains, tx, ty, 25.0, &best);
      if (i < 0) {
        ++missed;
        continue;
      }
      const DetectedGrain* g = &r.grains[i];
      if (!g->edge) {
        ss += best * best;
        worst = std::max(worst, best);
        ++n;
      }
    }
    std::printf(
        "pepe %d: %zu found, %zu true, missed %d, centre rms %.3f px (worst %.3f) over %d "
        "uncut disks, radius %.2f px\n",
        k, r.grains.size(), truth.size(), missed, n ? std::sqrt(ss / n) : 0.0, worst, n,
        r.class_radii_px.empty() ? 0.0 : r.class_radii_px[0]);
    EXPECT_EQ(missed, 0) << k;
    EXPECT_EQ(r.grains.size(), truth.size()) << k;
  }
}

// PeGS frame (K. E. Daniels, J. E. Kollmer, J. G. Puckett, Rev. Sci. Instrum. 88, 051808 (2017);
// ../shared/data/real): 29 bidisperse disks, radii about 50 and 73 px, red channel.
TEST(DiskFinder, FindsThe29GrainsOfThePegsFrame) {
  const std::string path = testing::SharedDataPath("real/pegs_step09-0001.jpg");
  if (!std::ifstream(path)) GTEST_SKIP() << "no " << path;
  const DetectionResult r = FindGrains(ReadImage(path + ":red"), DetectOptions{});
  int small = 0, large = 0;
  for (const auto& g : r.grains) (g.size_class == 0 ? small : large)++;
  std::printf("pegs: %zu grains (%d small, %d large), radii", r.grains.size(), small, large);
  for (double rr : r.class_radii_px) std::printf(" %.2f", rr);
  std::printf("\n");
  EXPECT_EQ(r.grains.size(), 29u);
  ASSERT_EQ(r.class_radii_px.size(), 2u);
  EXPECT_NEAR(r.class_radii_px[0], 50, 4);
  EXPECT_NEAR(r.class_radii_px[1], 73, 4);
}

// Hard cases for the centres: each scene's grains must all be found, of the right class, within
// kCentreRmsTolPx (edge-cut grains by their flag).
Scene PlusOfFiveTouchingGrains() {
  Scene s;
  s.image = {500, 500, 9.4};
  const double r = 60;
  s.grains = {{0, 250, 250, r, 0, {}},
              {1, 250 + 2 * r, 250, r, 0, {}},
              {2, 250 - 2 * r, 250, r, 0, {}},
              {3, 250, 250 + 2 * r, r, 0, {}},
              {4, 250, 250 - 2 * r, r, 0, {}}};
  s.white = WhiteImageSpec{};
  return s;
}

struct HardCase {
  const char* name;
  std::function<Scene()> make;
  int expected_edge;
};

class DiskFinderHard : public ::testing::TestWithParam<int> {};

TEST_P(DiskFinderHard, FindsEveryGrain) {
  const std::vector<HardCase> cases = {
      {"a grain touching four neighbours", PlusOfFiveTouchingGrains, 0},
      {"strong illumination gradient",
       [] {
         Scene s = NoisyPacking(40, 1100, 800, 5);
         Effect g;
         g.type = EffectType::kIlluminationGradient;
         g.amplitude = 0.4;
         g.direction_rad = 0.7;
         s.effects.insert(s.effects.begin(), g);
         return s;
       },
       0},
      {"vignette",
       [] {
         Scene s = NoisyPacking(40, 1100, 800, 6);
         Effect v;
         v.type = EffectType::kVignette;
         v.strength = 0.4;
         s.effects.insert(s.effects.begin(), v);
         return s;
       },
       0},
      {"grains cut by the image edge",
       [] {
         Scene s = NoisyPacking(40, 1100, 800, 7);
         for (Grain& g : s.grains) g.x_px -= 90;  // shift the packing off the left edge
         std::vector<Grain> kept;
         for (const Grain& g : s.grains) {
           if (g.x_px > 5) kept.push_back(g);
         }
         s.grains = kept;
         return s;
       },
       -1},
      {"16-bit gray white image",
       [] {
         Scene s = NoisyPacking(30, 900, 700, 8);
         s.white->bit_depth = 16;
         s.white->background = {0.8};
         s.white->grain = {0.3};
         return s;
       },
       0},
  };
  const HardCase& c = cases[GetParam()];
  const Scene scene = c.make();
  const DetectionResult r = FindGrains(RenderScene(scene).white, DetectOptions{});
  ASSERT_FALSE(r.class_radii_px.empty()) << c.name;
  const Match m =
      Compare(r, scene, false,
              r.class_radii_px.size() == 2 ? r.class_radii_px : std::vector<double>{60, 60});
  int edge = 0;
  for (const auto& g : r.grains) edge += g.edge;
  std::printf("%s: %zu found of %zu, %d edge, missed %d, invented %d, wrong class %d, rms %.4f\n",
              c.name, r.grains.size(), scene.grains.size(), edge, m.missed, m.invented,
              m.wrong_class, m.rms_px);
  EXPECT_EQ(m.missed, 0) << c.name;
  EXPECT_EQ(m.invented, 0) << c.name;
  if (r.class_radii_px.size() == 2) {
    EXPECT_EQ(m.wrong_class, 0) << c.name;
  }
  EXPECT_LE(m.rms_px, kCentreRmsTolPx) << c.name;
  if (c.expected_edge >= 0) {
    EXPECT_EQ(edge, c.expected_edge) << c.name;
  } else {
    EXPECT_GT(edge, 0) << c.name;
    DetectOptions drop;
    drop.drop_edge = true;
    EXPECT_EQ(FindGrains(RenderScene(scene).white, drop).grains.size(), r.grains.size() - edge);
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, DiskFinderHard, ::testing::Range(0, 5));

TEST(DiskFinder, OptionsAreCheckedWithTheirBounds) {
  DetectOptions o;
  o.min_score = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = DetectOptions{};
  o.diameters_mm = {12.7, 15.9};
  try {
    o.Check();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "DetectOptions.px_per_mm = 0: must be > 0 when diameters_mm is given");
  }
  o.px_per_mm = 9.4;
  EXPECT_NO_THROW(o.Check());
  EXPECT_NEAR(GivenRadii(o)[1], 0.5 * 15.9 * 9.4, 1e-12);
  EXPECT_EQ(DetectOptionsToJson(DetectOptionsFromJson(DetectOptionsToJson(o), "x")),
            DetectOptionsToJson(o));
}

TEST(DiskFinder, WallsBoundTheCellAndFlagTheGrainsTheyCut) {
  const Scene scene = NoisyPacking(40, 1100, 800, 12);
  const cv::Mat white = RenderScene(scene).white;
  // Walls 30 px inside the cell on the left and top: the grains there are cut by them.
  const Cell& cell = *scene.cell;
  DetectOptions o;
  o.walls = {cell.x_left + 30, cell.x_right + 50, cell.y_top + 30, cell.y_bottom + 50};
  const DetectionResult r = FindGrains(white, o);
  int expected = 0, expected_cut = 0, found_cut = 0;
  for (const Grain& g : scene.grains) {
    if (g.x_px < o.walls[0] || g.y_px < o.walls[2]) continue;  // centre beyond a wall
    ++expected;
    expected_cut += g.x_px - g.radius_px < o.walls[0] || g.y_px - g.radius_px < o.walls[2];
  }
  double ss = 0;
  int n = 0;
  for (const DetectedGrain& d : r.grains) {
    EXPECT_GE(d.x_px, o.walls[0]);
    EXPECT_GE(d.y_px, o.walls[2]);
    found_cut += d.edge;
    double best = 1e9;
    for (const Grain& g : scene.grains)
      best = std::min(best, std::hypot(d.x_px - g.x_px, d.y_px - g.y_px));
    EXPECT_LT(best, 2.0);  // a real grain, not a fragment
    if (!d.edge) {
      ss += best * best;
      ++n;
    }
  }
  std::printf("walls: %zu found of %d inside, %d cut by a wall (expected %d), rms %.4f px\n",
              r.grains.size(), expected, found_cut, expected_cut, std::sqrt(ss / n));
  EXPECT_EQ(static_cast<int>(r.grains.size()), expected);
  EXPECT_EQ(found_cut, expected_cut);
  EXPECT_LE(std::sqrt(ss / n), kCentreRmsTolPx);
  o.walls = {500, 400, 0, 10};
  EXPECT_THROW(FindGrains(white, o), std::invalid_argument);
}

TEST(DiskFinder, SubpixelMethodsAllFindTheGrains) {
  const Scene scene = NoisyPacking(30, 900, 700, 9);
  const cv::Mat white = RenderScene(scene).white;
  for (SubpixelMethod m : {SubpixelMethod::kNone, SubpixelMethod::kParabolic,
                           SubpixelMethod::kCentroid, SubpixelMethod::kEdgeFit}) {
    DetectOptions o;
    o.subpixel = m;
    o.radii_px = {59.69, 74.61};
    const DetectionResult r = FindGrains(white, o);
    const Match match = Compare(r, scene, false, o.radii_px);
    std::printf("%s: missed %d, invented %d, rms %.3f px\n", ToString(m).c_str(), match.missed,
                match.invented, match.rms_px);
    // The coarse maximum alone (none, parabolic) is good to about a coarse pixel (4 px here), and
    // without the edge fit's radius nothing corrects a size class lost in the suppression: one
    // grain of 30 may go (seen: none misses 1). The refining methods find all.
    const bool refined = m == SubpixelMethod::kEdgeFit || m == SubpixelMethod::kCentroid;
    EXPECT_LE(match.missed, refined ? 0 : 1) << ToString(m);
    EXPECT_EQ(match.invented, 0) << ToString(m);
    EXPECT_LE(match.rms_px, m == SubpixelMethod::kEdgeFit ? kCentreRmsTolPx
                            : refined                     ? 0.5
                                                          : 4.0)
        << ToString(m);
  }
}

}  // namespace
}  // namespace fringe
