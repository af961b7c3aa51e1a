// Grain centres against the renderer's truth and against the real images in tests/data.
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

// The rig's accuracy bound for rendered scenes with blur 1 px and noise sigma 0.02.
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

// Cut disks of pepe's images, against the integer centre they were drawn at (DrawnCentre): that
// reference is itself good only to about a pixel under this noise (an independent trimmed fit
// of the same disks lands between it and the detector), so the bound is 1.5 px. The sub-0.1 px
// claim for cut grains is tested on renders with exact truth (CutGrainsAreFittedOnTheirVisibleArc).
constexpr double kPepeCutTolPx = 1.5;

// The integer centre at which a disk of radius 50 was drawn into a pepe image: the best match,
// over a fixed window around the CSV centre clipped to the image, of a +1 (disk) / -1 (outside)
// template with the intensity less the level half-way between the disks' 255 and the frame's
// mean. pepe draws disks at integer centres; its
// CSV gives the rounded centre of every uncut disk exactly (checked below), but for disks cut by
// the image edge it is 2-3 px off the disk that was drawn (the "1.7-2.9 px pulled
// outwards" were measured against it).
cv::Point DrawnCentre(const cv::Mat& gray, double x, double y) {
  const double level = 0.5 * (255.0 + cv::mean(gray)[0]);
  double best = -1e300;
  cv::Point at;
  for (int cy = static_cast<int>(std::lround(y)) - 6; cy <= std::lround(y) + 6; ++cy) {
    for (int cx = static_cast<int>(std::lround(x)) - 6; cx <= std::lround(x) + 6; ++cx) {
      double sum = 0.0;
      const int x0 = static_cast<int>(std::lround(x)), y0 = static_cast<int>(std::lround(y));
      for (int yy = std::max(0, y0 - 60); yy <= std::min(gray.rows - 1, y0 + 60); ++yy) {
        for (int xx = std::max(0, x0 - 60); xx <= std::min(gray.cols - 1, x0 + 60); ++xx) {
          const bool in = (xx - cx) * (xx - cx) + (yy - cy) * (yy - cy) <= 2500;
          sum += (in ? 1.0 : -1.0) * (gray.at<uchar>(yy, xx) - level);
        }
      }
      if (sum > best) {
        best = sum;
        at = {cx, cy};
      }
    }
  }
  return at;
}

// pepe's test images (J. Featherstone, MIT licence; tests/data/pepe): white disks of radius
// 50 px on strong noise, drawn at the rounded centres, some cut by the image edge.
TEST(DiskFinder, FindsEveryCentreOfPepesNoisyImages) {
  for (int k = 1; k <= 3; ++k) {
    const std::string base = testing::TestDataPath("pepe/test_circles_" + std::to_string(k));
    ASSERT_TRUE(std::ifstream(base + ".bmp")) << "no " << base << ".bmp";
    const cv::Mat image = ReadImage(base + ".bmp");
    ASSERT_EQ(image.type(), CV_8UC1);
    const DetectionResult r = FindGrains(image, DetectOptions{});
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
        EXPECT_EQ(DrawnCentre(image, t.x, t.y),
                  cv::Point(static_cast<int>(tx), static_cast<int>(ty)))
            << "pepe " << k << ": the drawn centre of an uncut disk is the rounded CSV centre";
      } else {
        const cv::Point drawn = DrawnCentre(image, t.x, t.y);
        best = std::hypot(g->x_px - drawn.x, g->y_px - drawn.y);
        std::printf(
            "pepe %d: cut disk drawn at %d, %d (CSV %.0f, %.0f; %.0f %% of its rim in view): %.3f "
            "px off (%d edge points%s)\n",
            k, drawn.x, drawn.y, tx, ty, 100 * g->visible_rim, best, g->edge_points,
            g->radius_fixed ? ", class radius" : "");
        EXPECT_LT(best, kPepeCutTolPx) << k;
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
// tests/data/pegs): 29 bidisperse disks, radii about 50 and 73 px, red channel.
TEST(DiskFinder, FindsThe29GrainsOfThePegsFrame) {
  const std::string path = testing::TestDataPath("pegs/pegs_step09-0001.jpg");
  ASSERT_TRUE(std::ifstream(path)) << "no " << path;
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

// Grains cut by the image edge at known offsets: the centre d r inside the left or
// right edge, d from -0.3 (40 % of the rim visible) to 0.8, among whole grains, rendered with
// the rig's optics (blur 1 px, noise 0.02). Each cut grain is fitted on its visible arc with
// the class radius: within kCutCentreTolPx, radius given or estimated from the uncut grains.
constexpr double kCutCentreTolPx = 0.1;  // the bound for cut grains

Scene CutGrainsScene(uint64_t seed) {
  Scene s;
  s.image = {560, 420, 9.4};
  const double r = 40;
  const std::vector<double> offsets = {-0.3, -0.15, 0.0, 0.2, 0.5, 0.8};
  int id = 0;
  for (size_t i = 0; i < offsets.size(); ++i) {
    const bool left = i % 2 == 0;
    const double y = 50 + 100 * static_cast<double>(i / 2) + (left ? 0 : 50);
    const double x = left ? -0.5 + offsets[i] * r : s.image.width - 0.5 - offsets[i] * r;
    s.grains.push_back({id++, x, y, r, 0, {}});
  }
  for (int k = 0; k < 6; ++k) {
    s.grains.push_back({id++, 150.0 + 130 * (k % 3), 90.0 + 120 * (k / 3), r, 0, {}});
  }
  s.white = WhiteImageSpec{};
  s.effects = BlurThenNoise(1.0, 0.02, seed);
  return s;
}

TEST(DiskFinder, CutGrainsAreFittedOnTheirVisibleArc) {
  for (bool given : {true, false}) {
    for (uint64_t seed : {21u, 22u}) {
      const Scene scene = CutGrainsScene(seed);
      DetectOptions o;
      if (given) o.radii_px = {40.0};
      const DetectionResult r = FindGrains(RenderScene(scene).white, o);
      EXPECT_EQ(r.grains.size(), scene.grains.size()) << given << " " << seed;
      for (const Grain& g : scene.grains) {
        double d = 0.0;
        const int i = testing::NearestIndex(r.grains, g.x_px, g.y_px, 0.5 * g.radius_px, &d);
        ASSERT_GE(i, 0) << "grain " << g.id << " at " << g.x_px << ", " << g.y_px;
        const DetectedGrain& f = r.grains[i];
        std::printf("radii %s seed %d: grain %d at x %.1f: error %.3f px, rim %.2f visible%s\n",
                    given ? "given" : "estimated", static_cast<int>(seed), g.id, g.x_px, d,
                    f.visible_rim, f.radius_fixed ? ", class radius" : "");
        EXPECT_LT(d, kCutCentreTolPx) << "grain " << g.id << " x " << g.x_px;
        const bool cut = g.x_px - g.radius_px < -0.5 || g.x_px + g.radius_px > 559.5;
        EXPECT_EQ(f.edge, cut) << g.id;
      }
    }
  }
}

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
    for (const DetectedGrain& g : r.grains) {
      double d = 0;
      if (testing::NearestIndex(scene.grains, g.x_px, g.y_px, 30.0, &d) < 0) {
        std::printf("  invented at %.1f, %.1f r %.1f score %.3f\n", g.x_px, g.y_px, g.radius_px,
                    g.score);
      }
    }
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
