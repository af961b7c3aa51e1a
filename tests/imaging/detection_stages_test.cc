// Each stage of the detector alone (imaging/detection_stages.h), against closed forms and images
// whose answer is known by construction.
#include "imaging/detection_stages.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "imaging/circle_coverage.h"

namespace fringe {
namespace detection {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::vector<cv::Point2d> Arc(double cx, double cy, double r, double from, double to, int n) {
  std::vector<cv::Point2d> p;
  for (int i = 0; i < n; ++i) {
    const double a = from + (to - from) * i / (n - 1);
    p.emplace_back(cx + r * std::cos(a), cy + r * std::sin(a));
  }
  return p;
}

TEST(FitCircle, FullCircleRecoversCentreAndRadius) {
  const CircleFit f = FitCircle(Arc(10.3, -4.2, 37.5, 0, 2 * kPi, 64));
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.x, 10.3, 1e-9);
  EXPECT_NEAR(f.y, -4.2, 1e-9);
  EXPECT_NEAR(f.r, 37.5, 1e-9);
}

// A 40 % arc (144 degrees) with 0.1 px of noise on each point: with the radius fixed the centre
// is good to a few hundredths of a px; a free fit trades the centre against the radius and is
// more than twice as far off (seed 7: 0.032 against 0.076 px). This is why cut grains are fitted
// with their class radius.
TEST(FitCircle, FixedRadiusHoldsTheCentreOfAShortArc) {
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.1);
  double free_err = 0, fixed_err = 0;
  constexpr int kTrials = 40;
  for (int t = 0; t < kTrials; ++t) {
    std::vector<cv::Point2d> p = Arc(50, 60, 40, -0.4 * kPi, 0.4 * kPi, 26);
    for (auto& q : p) {
      const double e = noise(rng), a = std::atan2(q.y - 60, q.x - 50);
      q += cv::Point2d(e * std::cos(a), e * std::sin(a));
    }
    const CircleFit a = FitCircle(p), b = FitCircle(p, 40.0);
    ASSERT_TRUE(a.ok && b.ok);
    free_err += std::hypot(a.x - 50, a.y - 60) / kTrials;
    fixed_err += std::hypot(b.x - 50, b.y - 60) / kTrials;
    EXPECT_DOUBLE_EQ(b.r, 40.0);
  }
  EXPECT_LT(fixed_err, 0.05);
  EXPECT_GT(free_err, 2 * fixed_err);
}

TEST(FitCircle, RejectsOutliersAndTooFewPoints) {
  std::vector<cv::Point2d> p = Arc(0, 0, 20, 0, 2 * kPi, 40);
  p[3] = {40, 40};
  p[17] = {-1, 2};
  const CircleFit f = FitCircle(p);
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.x, 0, 1e-6);
  EXPECT_NEAR(f.r, 20, 1e-6);
  EXPECT_EQ(f.points, 38);
  EXPECT_FALSE(FitCircle(Arc(0, 0, 20, 0, 1, 5)).ok);
}

TEST(VisibleRimFraction, MatchesTheClosedFormForACutCircle) {
  const cv::Rect2d image(0, 0, 499, 399);
  for (double d : {-0.3, 0.0, 0.4, 0.9}) {
    const double r = 50, expected = 1.0 - std::acos(d) / kPi;  // centre d r inside the left edge
    EXPECT_NEAR(VisibleRimFraction(d * r - 0.5, 200, r, image), expected, 0.003) << d;
  }
  EXPECT_DOUBLE_EQ(VisibleRimFraction(250, 200, 50, image), 1.0);
}

cv::Mat DisksImage(cv::Size size, const std::vector<Circle>& circles, double fg, double bg) {
  cv::Mat m(size, CV_32F, cv::Scalar(bg));
  for (const Circle& c : circles) {
    cv::circle(m, cv::Point(cvRound(c.x * 16), cvRound(c.y * 16)), cvRound(c.r * 16),
               cv::Scalar(fg), cv::FILLED, cv::LINE_AA, 4);
  }
  return m;
}

// A square lattice of touching disks that runs off every edge: the grains cover most of the
// frame and all of its border.
std::vector<Circle> Lattice(cv::Size size, double r, double spacing) {
  std::vector<Circle> c;
  for (double y = -0.3 * r; y < size.height + r; y += spacing) {
    for (double x = -0.3 * r; x < size.width + r; x += spacing) c.push_back({x, y, r});
  }
  return c;
}

TEST(ExplainedAndPurity, OneForTheExactDisksLessForShiftedOnes) {
  const cv::Size size(400, 300);
  const std::vector<Circle> disks = Lattice(size, 20, 44);
  const cv::Mat binary = DisksImage(size, disks, 1, 0) > 0.5f;
  double explained = 0, purity = 0;
  ExplainedAndPurity(binary, cv::Mat(), disks, &explained, &purity);
  EXPECT_GT(explained, 0.98);
  EXPECT_GT(purity, 0.98);
  std::vector<Circle> shifted;  // each disk moved by its radius: a lone pair shares 0.39
  const std::vector<Circle> apart = Lattice(size, 20, 100);
  const cv::Mat sparse = DisksImage(size, apart, 1, 0) > 0.5f;
  shifted = apart;
  for (Circle& c : shifted) c.x += 20;
  ExplainedAndPurity(sparse, cv::Mat(), shifted, &explained, &purity);
  EXPECT_LT(explained, 0.6);
  EXPECT_LT(purity, 0.6);
}

TEST(SplitColourClasses, FindsTheTwoColoursWhateverTheirShares) {
  for (double r : {20.0, 23.0}) {  // grain share about 0.65 and 0.86 of the frame
    const cv::Size size(300, 240);
    const std::vector<Circle> disks = Lattice(size, r, 44);
    cv::Mat bgr(size, CV_8UC3, cv::Scalar(120, 190, 200));  // background, BGR
    for (const Circle& c : disks) {
      cv::circle(bgr, cv::Point(cvRound(c.x), cvRound(c.y)), cvRound(c.r), cv::Scalar(60, 60, 90),
                 cv::FILLED);
    }
    const ColourClasses k = SplitColourClasses(bgr);
    ASSERT_EQ(k.low.size(), 3u);
    EXPECT_NEAR(k.low[0] * 255, 60, 1) << r;  // the darker class is the grain colour
    EXPECT_NEAR(k.low[2] * 255, 90, 1) << r;
    EXPECT_NEAR(k.high[1] * 255, 190, 1) << r;
    EXPECT_GT(k.separation, 0.3);
  }
}

// The grain class is the one disks explain, even where the grains cover most of the frame and
// its whole border (where a border median would take the grain colour for the background). A
// square lattice's gaps are the most disk-like gaps there are (squares with an inscribed circle
// of 0.55 r): measured 0.93 / 0.88 against 0.64.
TEST(DiskEvidence, TheGrainClassScoresAboveItsComplement) {
  const cv::Size size(480, 360);
  for (double r : {18.0, 21.0}) {
    const cv::Mat grains = DisksImage(size, Lattice(size, r, 44), 1, 0) > 0.5f;
    const DiskEvidence right = MeasureDiskEvidence(grains, {});
    const DiskEvidence wrong = MeasureDiskEvidence(~grains, {});
    std::printf("r %.0f: grain class %.3f (%d disks, r %.1f), complement %.3f (%d disks)\n", r,
                right.Score(), right.disks, right.radii_px.empty() ? 0.0 : right.radii_px[0],
                wrong.Score(), wrong.disks);
    EXPECT_GT(right.Score(), 0.85) << r;
    EXPECT_LT(wrong.Score(), right.Score() - 0.15) << r;
    ASSERT_EQ(right.radii_px.size(), 1u);
    EXPECT_NEAR(right.radii_px[0], r, 1.5);
  }
}

// An exactly area-averaged image: `level` inside the circle, added to what is there.
void AddDisk(cv::Mat* img, double cx, double cy, double r, double level) {
  for (int y = std::max(0, static_cast<int>(cy - r) - 1);
       y <= std::min(img->rows - 1, static_cast<int>(cy + r) + 1); ++y) {
    for (int x = std::max(0, static_cast<int>(cx - r) - 1);
         x <= std::min(img->cols - 1, static_cast<int>(cx + r) + 1); ++x) {
      img->at<float>(y, x) += static_cast<float>(level * PixelCoverage(cx, cy, r, x, y));
    }
  }
}

// Rim evidence: a thin bright ring scores at its centre; a field of bright blobs of random size
// and place (isotropic texture, like fringes) of far higher contrast scores about nothing.
TEST(RimScores, RingsScoreIsotropicTextureDoesNot) {
  const cv::Size size(360, 240);
  cv::Mat img(size, CV_32F, cv::Scalar(0.05));
  AddDisk(&img, 100, 120, 40, 0.2);
  AddDisk(&img, 100, 120, 37, -0.2);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ux(180, 360), uy(0, 240), rad(2, 7);
  for (int i = 0; i < 150; ++i) AddDisk(&img, ux(rng), uy(rng), rad(rng), 0.8);
  cv::min(img, 1.0, img);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
  const std::vector<ScoreMap> s = RimScores(img, cv::Mat(), {40.0}, 2);
  ASSERT_EQ(s.size(), 1u);
  auto at = [&](double x, double y) {
    // The coarse cell of full-resolution (x, y).
    const int cx = cvRound((x - 0.5 * (s[0].scale - 1)) / s[0].scale) + s[0].pad;
    const int cy = cvRound((y - 0.5 * (s[0].scale - 1)) / s[0].scale) + s[0].pad;
    return s[0].score.at<float>(cy, cx);
  };
  const double ring = at(100, 120);
  double texture = 0.0;
  for (double x = 240; x <= 300; x += 10) {
    for (double y = 80; y <= 160; y += 10)
      texture = std::max(texture, std::abs(static_cast<double>(at(x, y))));
  }
  std::printf("rim score: ring %.3f, textured field at most %.3f\n", ring, texture);
  EXPECT_GT(ring, 0.2);
  EXPECT_LT(texture, 0.25 * ring);
  const std::vector<Candidate> peaks = PickPeaks(s, {40.0}, 0.5 * ring, 0.15);
  ASSERT_GE(peaks.size(), 1u);
  EXPECT_NEAR(peaks[0].x, 100, 2.0);
  EXPECT_NEAR(peaks[0].y, 120, 2.0);
}

// A disk of radius 50 with a 4 px bright rim, dark inside and out, blurred by 1 px: from a
// start 2.7 px off, two rounds of rim points and a circle fit (as the rim mode does) find the
// centre and the outer boundary.
TEST(RimPoints, FindTheOuterBoundaryOfABrightRim) {
  cv::Mat img(200, 200, CV_32F, cv::Scalar(0.0));
  AddDisk(&img, 100.3, 99.6, 50, 0.3);
  AddDisk(&img, 100.3, 99.6, 46, -0.3);
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
  bool cut = false;
  const cv::Rect2d region(0, 0, 199, 199);
  CircleFit f = FitCircle(RimPoints(img, region, 98, 101, 50, 64, 0.0, RimModel{}, &cut));
  ASSERT_TRUE(f.ok);
  f = FitCircle(RimPoints(img, region, f.x, f.y, f.r, 64, 0.0, RimModel{}, &cut));
  ASSERT_TRUE(f.ok);
  EXPECT_FALSE(cut);
  EXPECT_NEAR(f.x, 100.3, 0.02);
  EXPECT_NEAR(f.y, 99.6, 0.02);
  EXPECT_NEAR(f.r, 50, 0.3);
}

// Rims of r 30 on a 3 x 3 grid, 3 px wide at 0.15 over dark interiors and gaps, one grain with a
// bright fringe (level 0.8) against the inner side of its rim, blurred by 1 px.
cv::Mat RimGrid(std::vector<Circle>* circles) {
  cv::Mat img(260, 260, CV_32F, cv::Scalar(0.0));
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 3; ++i) {
      const Circle c{50.3 + 80 * i, 49.6 + 80 * j, 30};
      AddDisk(&img, c.x, c.y, 30, 0.15);
      AddDisk(&img, c.x, c.y, 27, -0.15);
      circles->push_back(c);
    }
  }
  AddDisk(&img, 130.3 + 17, 129.6, 10, 0.8);  // reaches r = 27 of the middle grain
  cv::GaussianBlur(img, img, cv::Size(0, 0), 1.0);
  return img;
}

TEST(MeasureRimModel, SignLevelsAndEdgeOfBrightAndDarkRims) {
  std::vector<Circle> circles;
  const cv::Mat img = RimGrid(&circles);
  const cv::Rect2d region(-0.5, -0.5, 260, 260);
  const RimModel bright = MeasureRimModel(img, region, circles, circles, 32);
  EXPECT_EQ(bright.sign, -1);  // bright rims, dark gaps: the outer boundary falls
  EXPECT_GT(bright.rim_level, 0.08);
  EXPECT_LT(bright.gap_level, 0.01);
  EXPECT_GT(bright.edge_strength, 0.02);
  cv::Mat inverted = 1.0 - img;
  const RimModel dark = MeasureRimModel(inverted, region, circles, circles, 32);
  EXPECT_EQ(dark.sign, 1);
  EXPECT_NEAR(dark.edge_strength, bright.edge_strength, 1e-4);
  // Too few circles: unknown, and the rim points then fall back to each grain's own profile.
  const std::vector<Circle> few(circles.begin(), circles.begin() + 4);
  EXPECT_EQ(MeasureRimModel(img, region, few, circles, 32).sign, 0);
}

// A bright fringe against the inside of a rim is a stronger edge of the same sign 3 px inside
// the outer boundary. Read with the frame's model it is not taken for the rim, so the centre
// stays; the strongest edge near the expected radius (what the rim fit did before) moves it.
TEST(RimPoints, ABrightFringeInsideDoesNotMoveTheCentre) {
  std::vector<Circle> circles;
  const cv::Mat img = RimGrid(&circles);
  const cv::Rect2d region(-0.5, -0.5, 260, 260);
  const RimModel model = MeasureRimModel(img, region, circles, circles, 32);
  bool cut = false;
  CircleFit f = FitCircle(RimPoints(img, region, 131.0, 129.0, 30, 64, 0.0, model, &cut));
  ASSERT_TRUE(f.ok);
  f = FitCircle(RimPoints(img, region, f.x, f.y, f.r, 64, 0.0, model, &cut));
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.x, 130.3, 0.03);
  EXPECT_NEAR(f.y, 129.6, 0.03);
  EXPECT_NEAR(f.r, 30, 0.3);
  EXPECT_GE(f.points, 56);  // only the rays into the fringe are lost
}

TEST(Binarize, AdaptiveFollowsALocalLevelAndRegionsMask) {
  cv::Mat map(100, 200, CV_32F);
  for (int y = 0; y < map.rows; ++y) {
    for (int x = 0; x < map.cols; ++x) map.at<float>(y, x) = (x / 10) % 2 ? 0.9f : 0.1f;
  }
  EXPECT_EQ(cv::countNonZero(Binarize(map, 0.5, false, 0, cv::Mat())), 100 * 100);
  cv::Mat region = cv::Mat::zeros(map.size(), CV_8U);
  region(cv::Rect(0, 0, 100, 100)).setTo(255);
  EXPECT_EQ(cv::countNonZero(Binarize(map, 0.5, false, 0, region)), 50 * 100);
  EXPECT_EQ(cv::countNonZero(Binarize(map, 0.5, true, 5, cv::Mat())), 100 * 100);
}

}  // namespace
}  // namespace detection
}  // namespace fringe
