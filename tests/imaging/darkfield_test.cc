// Dark-field frames (one frame between crossed polarizers, no white-light image: PeGS2's
// protocol). The real frame is read from FRINGE_EXTRA_DATA (its licence keeps it out of the
// repository); the rendered ones vary what that frame showed the detector must survive: rims
// faint against fringes, light falling across the cell, a bright cell wall beside a dark
// surround, and grains of 120 px.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "imaging/disk_finder.h"
#include "imaging/synthetic/crowded_frame.h"
#include "imaging/synthetic/renderer.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Truth {
  double x_px = 0.0, y_px = 0.0, radius_px = 0.0;
  double in_view = 1.0;  // share of the disk's area inside the scored part of the frame
};

// Share of a disk's area with x <= x_max and inside the image rows (a 64 x 64 grid of samples).
double AreaInView(double x, double y, double r, double x_max, double height) {
  int in = 0, all = 0;
  for (int i = 0; i < 64; ++i) {
    for (int j = 0; j < 64; ++j) {
      const double px = x - r + (i + 0.5) * 2 * r / 64, py = y - r + (j + 0.5) * 2 * r / 64;
      if ((px - x) * (px - x) + (py - y) * (py - y) > r * r) continue;
      ++all;
      in += px >= -0.5 && px <= x_max && py >= -0.5 && py <= height - 0.5;
    }
  }
  return all ? static_cast<double>(in) / all : 0.0;
}

struct Tally {
  int expected = 0, found = 0, extras = 0;
  double median_offset = 0.0;
};

// A truth centre with at least `min_in_view` of its disk in view is expected; it is found when
// a detection lies within `tol` px. A detection within `tol` of no truth centre (expected or
// not) is an extra.
Tally Score(const std::vector<DetectedGrain>& found,
            const std::vector<Truth>& truth,
            double min_in_view,
            double tol) {
  Tally t;
  std::vector<double> offsets;
  std::vector<bool> used(found.size(), false);
  for (const Truth& g : truth) {
    double d = 0.0;
    const int i = testing::NearestIndex(found, g.x_px, g.y_px, tol, &d);
    if (i >= 0) used[i] = true;
    if (g.in_view < min_in_view) continue;
    ++t.expected;
    if (i < 0) continue;
    ++t.found;
    offsets.push_back(d);
  }
  for (size_t i = 0; i < found.size(); ++i) {
    if (used[i]) continue;
    double d = 0.0;
    if (testing::NearestIndex(truth, found[i].x_px, found[i].y_px, tol, &d) < 0) ++t.extras;
  }
  if (!offsets.empty()) {
    std::sort(offsets.begin(), offsets.end());
    t.median_offset = offsets[offsets.size() / 2];
  }
  return t;
}

// ---- The real frame ----------------------------------------------------------------------
// PeGS2's test frame (photoelasticity/PeGS2, testdata/images/test.jpg, red channel, left half;
// CC BY-NC-SA 4.0, tests/data/README.md) and PeGS2's own Hough centres of it, which carry a
// few px of error of their own. Scored: the 95 disks with at least half their area left of
// column 2807.5 (the cut), within 8 px.
std::vector<Truth> ReadPegs2Centres(const std::string& path, double x_max, double height) {
  std::vector<Truth> truth;
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // x,y,r
  while (std::getline(in, line)) {
    for (char& c : line) c = c == ',' ? ' ' : c;
    std::istringstream row(line);
    Truth t;
    if (!(row >> t.x_px >> t.y_px >> t.radius_px)) continue;
    t.in_view = AreaInView(t.x_px, t.y_px, t.radius_px, x_max, height);
    truth.push_back(t);
  }
  return truth;
}

TEST(DarkFieldFrames, Pegs2WedgeFrameWithAndWithoutRadii) {
  const std::string image_path = testing::ExtraDataPath("pegs2_wedge_left_red.png");
  const std::string centres_path = testing::ExtraDataPath("pegs2_wedge_left_centers.csv");
  if (image_path.empty() || centres_path.empty()) {
    GTEST_SKIP() << "the real dark-field frame is not here: set FRINGE_EXTRA_DATA to a folder "
                    "holding pegs2_wedge_left_red.png and pegs2_wedge_left_centers.csv "
                    "(tests/data/README.md)";
  }
  const cv::Mat image = cv::imread(image_path, cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(image.empty()) << image_path;
  const std::vector<Truth> truth =
      ReadPegs2Centres(centres_path, image.cols - 0.5, static_cast<double>(image.rows));
  ASSERT_EQ(truth.size(), 102u);
  for (const std::vector<double>& radii : {std::vector<double>{}, std::vector<double>{120.0}}) {
    DetectOptions o;
    o.radii_px = radii;
    const DetectionResult r = FindGrains(image, o);
    const Tally t = Score(r.grains, truth, 0.5, 8.0);
    std::printf(
        "PeGS2 wedge, radii %s: %zu grains, mode %s, %d of %d within 8 px, %d extras, "
        "median offset %.2f px, coverage %.2f%s\n",
        radii.empty() ? "estimated" : "120", r.grains.size(), ToString(r.mode).c_str(), t.found,
        t.expected, t.extras, t.median_offset, r.quality.coverage, r.quality.Poor() ? " POOR" : "");
    EXPECT_EQ(t.expected, 95);
    EXPECT_GE(t.found, 0.95 * t.expected);
    EXPECT_LE(t.extras, 5);
    EXPECT_EQ(r.mode, DetectionMode::kRim);
    EXPECT_FALSE(r.quality.Poor());
  }
}

// ---- Rendered dark-field frames ------------------------------------------------------------
struct DarkCase {
  const char* name;
  double small_radius, large_radius;
  int width, height;
  double rim_level;
  double glow;     // grain interiors above the gaps (the light a real disk scatters)
  bool loaded;     // fringes up to full brightness (phi 0.86)
  double falloff;  // light at the left edge / light at the right edge
  bool wall;       // a bright diagonal wall band, nothing but dark beyond it
  bool radii_given;
};

// The renderer's dark-field frame (rims and fringes, as dark as the gaps inside), with what a
// real one adds composed here: a glow of the grains' interiors (the white image's grain mask),
// the light falling off towards one side, and a bright wall band with only dark beyond it.
cv::Mat DarkFrame(const DarkCase& c, const Scene& scene) {
  const RenderedScene rendered = RenderScene(scene);
  cv::Mat pol, mask;
  rendered.polarized.convertTo(pol, CV_32F, 1.0 / 65535);
  rendered.white.convertTo(mask, CV_32F, 1.0 / 65535);
  cv::Mat frame = pol + c.glow * mask;
  for (int x = 0; x < frame.cols; ++x) {
    const double light = c.falloff + (1.0 - c.falloff) * x / (frame.cols - 1.0);
    frame.col(x) *= light;
  }
  if (c.wall) {
    // The line from (0, 0.55 h) to (0.45 w, h): beyond it dark, on it a bright 6 px band.
    const cv::Point a(0, static_cast<int>(0.55 * frame.rows)),
        b(static_cast<int>(0.45 * frame.cols), frame.rows);
    const std::vector<cv::Point> beyond{a, b, cv::Point(0, frame.rows)};
    cv::fillConvexPoly(frame, beyond, cv::Scalar(0.01));
    cv::line(frame, a, b, cv::Scalar(0.8), 6, cv::LINE_AA);
  }
  cv::Mat out;
  frame.convertTo(out, CV_16U, 65535);
  return out;
}

// Grains behind the wall are gone; those it cuts may or may not be found.
bool BeyondWall(const Grain& g, const DarkCase& c, double* in_view) {
  if (!c.wall) return false;
  const double ax = 0.0, ay = 0.55 * c.height, bx = 0.45 * c.width, by = c.height;
  const double nx = by - ay, ny = ax - bx, len = std::hypot(nx, ny);
  const double side = -((g.x_px - ax) * nx + (g.y_px - ay) * ny) / len;  // > 0: beyond
  if (side > g.radius_px) return true;
  if (side > -g.radius_px - 3) *in_view = 0.0;
  return false;
}

class RenderedDarkField : public ::testing::TestWithParam<DarkCase> {};

TEST_P(RenderedDarkField, GrainsFoundAtTheirCentres) {
  const DarkCase& c = GetParam();
  CrowdedFrameOptions o;
  o.width_px = c.width;
  o.height_px = c.height;
  o.small_radius_px = c.small_radius;
  o.large_radius_px = c.large_radius;
  o.small_per_large = c.large_radius > c.small_radius ? 1.0 : 0.0;
  o.phi_in_view = c.loaded ? 0.86 : 0.75;
  o.loaded = c.loaded;
  o.pressure_N_per_m = 60;
  o.seed = 5;
  o.white = true;
  o.background = {0.0};
  o.grain = {1.0};
  o.polarized = true;
  o.bit_depth = 16;
  o.rim_width_px = std::max(3.0, 0.06 * c.small_radius);
  o.rim_level = c.rim_level;
  o.blur_sigma_px = 1.0;
  o.noise_sigma = 0.01;
  const CrowdedFrame frame = MakeCrowdedFrame(o);
  const cv::Mat image = DarkFrame(c, frame.scene);
  std::vector<Truth> truth;
  for (const Grain& g : frame.scene.grains) {
    Truth t{g.x_px, g.y_px, g.radius_px, 1.0};
    t.in_view = AreaInView(g.x_px, g.y_px, g.radius_px, c.width - 0.5, c.height);
    if (BeyondWall(g, c, &t.in_view)) continue;
    truth.push_back(t);
  }
  DetectOptions d;
  if (c.radii_given) d.radii_px = {c.small_radius};
  if (c.radii_given && c.large_radius > c.small_radius) d.radii_px.push_back(c.large_radius);
  const DetectionResult r = FindGrains(image, d);
  // Found within a tenth of the radius; centres of the uncut grains to 0.3 px.
  const Tally t = Score(r.grains, truth, 0.999, 0.1 * c.small_radius);
  const Tally halves = Score(r.grains, truth, 0.5, 0.1 * c.small_radius);
  std::printf(
      "%s: %zu grains, mode %s, uncut %d of %d, at least half in view %d of %d, %d extras, "
      "median offset %.3f px%s\n",
      c.name, r.grains.size(), ToString(r.mode).c_str(), t.found, t.expected, halves.found,
      halves.expected, t.extras, t.median_offset, r.quality.Poor() ? " POOR" : "");
  for (const std::string& w : r.warnings) std::printf("  warning: %s\n", w.c_str());
  ASSERT_GE(halves.expected, 4);
  EXPECT_GE(t.found, 0.95 * t.expected);
  EXPECT_GE(halves.found, 0.9 * halves.expected);
  EXPECT_LE(t.extras, 1);
  EXPECT_LE(t.median_offset, 0.3);
  EXPECT_FALSE(r.quality.Poor());
}

INSTANTIATE_TEST_SUITE_P(
    Variations,
    RenderedDarkField,
    //              name, radii, size, rim, glow, loaded, falloff, wall, radii given
    ::testing::Values(DarkCase{"bright wall and dark surround", 30, 30, 480, 360, 0.15, 0.1, false,
                               0.5, true, false},
                      DarkCase{"radius 120 px, given, wall", 120, 120, 720, 540, 0.15, 0.1, false,
                               0.4, true, true},
                      // Light falling four-fold: the dim side's interiors lie below
                      // the fill threshold, and the fill's disks explain the rest of its
                      // foreground; the self-check must see the dim grains left over.
                      DarkCase{"glow 0.1, light falling four-fold", 30, 30, 480, 360, 0.15, 0.1,
                               false, 0.25, false, false},
                      DarkCase{"glow 0.1, light falling four-fold, radii given", 30, 30, 480, 360,
                               0.15, 0.1, false, 0.25, false, true}),
    [](const ::testing::TestParamInfo<DarkCase>& i) {
      std::string s = i.param.name;
      for (char& ch : s) {
        if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
      }
      return s;
    });

}  // namespace
}  // namespace fringe
