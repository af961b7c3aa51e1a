// The affine map: from walls (the formula of docs/physics.md, "Shear, strain and displacements"),
// and the least-squares fit with its degeneracy check.
#include "tracking/affine.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

namespace fringe {
namespace {

TEST(Affine, FromWallsIsPureShearAboutTheCentre) {
  const Walls a{100, 5000, 80, 3300};
  const double f = std::exp(0.0025);
  const double cx = 2550, cy = 1690;
  const Walls b{cx - 2450 * f, cx + 2450 * f, cy - 1610 / f, cy + 1610 / f};
  const Affine m = AffineFromWalls(a, b);
  for (double x : {100.0, 1234.5, 5000.0}) {
    for (double y : {80.0, 999.0, 3300.0}) {
      EXPECT_NEAR(m.X(x, y), cx + (x - cx) * f, 1e-9);
      EXPECT_NEAR(m.Y(x, y), cy + (y - cy) / f, 1e-9);
    }
  }
  // Same walls: the identity.
  const Affine id = AffineFromWalls(a, a);
  EXPECT_EQ(id.X(123.0, 456.0), 123.0);
  EXPECT_EQ(id.Y(123.0, 456.0), 456.0);
}

TEST(Affine, ThenComposes) {
  Affine a, b;
  a.a_xx = 1.1, a.a_xy = 0.2, a.a_yx = -0.1, a.a_yy = 0.9, a.b_x = 3, a.b_y = -4;
  b.a_xx = 0.7, b.a_xy = -0.3, b.a_yx = 0.4, b.a_yy = 1.2, b.b_x = -2, b.b_y = 5;
  const Affine c = a.Then(b);
  const double x = 17, y = -3;
  EXPECT_NEAR(c.X(x, y), b.X(a.X(x, y), a.Y(x, y)), 1e-12);
  EXPECT_NEAR(c.Y(x, y), b.Y(a.X(x, y), a.Y(x, y)), 1e-12);
}

TEST(Affine, FitRecoversAnExactMap) {
  Affine truth;
  truth.a_xx = 1.0025, truth.a_xy = 0.001, truth.a_yx = -0.002, truth.a_yy = 0.9975;
  truth.b_x = 4.5, truth.b_y = -1.25;
  std::mt19937_64 rng(9);  // seed 9
  std::vector<PointPair> pairs;
  for (int i = 0; i < 50; ++i) {
    const double x = static_cast<double>(rng() % 5000), y = static_cast<double>(rng() % 3000);
    pairs.push_back({x, y, truth.X(x, y), truth.Y(x, y)});
  }
  const Affine m = FitAffine(pairs, 1.0, "test");
  EXPECT_NEAR(m.a_xx, truth.a_xx, 1e-12);
  EXPECT_NEAR(m.a_xy, truth.a_xy, 1e-12);
  EXPECT_NEAR(m.a_yx, truth.a_yx, 1e-12);
  EXPECT_NEAR(m.a_yy, truth.a_yy, 1e-12);
  EXPECT_NEAR(m.b_x, truth.b_x, 1e-8);
  EXPECT_NEAR(m.b_y, truth.b_y, 1e-8);
}

TEST(Affine, FitOnALineOrTooFewPointsIsAClearError) {
  std::vector<PointPair> line;
  for (int i = 0; i < 20; ++i) line.push_back({10.0 * i, 5.0 * i, 10.0 * i + 1, 5.0 * i});
  try {
    FitAffine(line, 1.0, "step 4");
    FAIL();
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_EQ(
        what.rfind("step 4: the affine fit is degenerate: the 20 matched grains lie on a line", 0),
        0u)
        << what;
  }
  // A thin band: spread 0.5 px across, below the 1 px bound.
  std::vector<PointPair> band = line;
  band[3].y0 += 2.0;
  EXPECT_THROW(FitAffine(band, 1.0, "s"), std::runtime_error);
  EXPECT_NO_THROW(FitAffine(band, 0.1, "s"));
  const std::vector<PointPair> two(line.begin(), line.begin() + 2);
  try {
    FitAffine(two, 1.0, "step 4");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("at least 3 matched grains, found 2"), std::string::npos);
  }
}

}  // namespace
}  // namespace fringe
