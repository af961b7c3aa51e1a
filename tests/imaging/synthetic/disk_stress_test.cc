// The disk stress field against closed forms (Brazilian disk) and invariants (traction-free rim,
// the residual predicted for an unbalanced torque): docs/physics.md, "Stress in a disk under point
// loads".
#include "imaging/synthetic/disk_stress.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kPxPerMm = 9.4;
// Double-precision sums of a handful of terms: agreement to ~1e-12 relative is expected;
// 1e-9 leaves room for the 1/r^4 cancellation near the rim.
constexpr double kRelTol = 1e-9;

Grain BrazilianGrain(double force_N, double radius_px) {
  Grain g;
  g.x_px = 100.0;
  g.y_px = 80.0;
  g.radius_px = radius_px;
  g.contacts = {{0.5 * kPi, force_N, 0.0, -1, Wall::kNone},
                {-0.5 * kPi, force_N, 0.0, -1, Wall::kNone}};
  return g;
}

TEST(DiskStress, BrazilianCentreMatchesClosedForm) {
  const double force = 2.5, radius = 60.0;
  const Grain g = BrazilianGrain(force, radius);
  const DiskStress stress(g, kPxPerMm);
  const double diameter_m = 2 * radius / kPxPerMm * 1e-3;
  // Centre of a Brazilian disk: sigma_x = 2F/(pi D) (tension), sigma_y = -6F/(pi D).
  const Stress2 s = stress.At(g.x_px, g.y_px);
  EXPECT_NEAR(s.xx, 2 * force / (kPi * diameter_m), kRelTol * 6 * force / (kPi * diameter_m));
  EXPECT_NEAR(s.yy, -6 * force / (kPi * diameter_m), kRelTol * 6 * force / (kPi * diameter_m));
  EXPECT_NEAR(s.xy, 0.0, kRelTol * force / diameter_m);
  EXPECT_NEAR(stress.PrincipalDifference(g.x_px, g.y_px), 8 * force / (kPi * diameter_m),
              kRelTol * 8 * force / (kPi * diameter_m));
}

TEST(DiskStress, BrazilianLoadedDiameterMatchesClosedForm) {
  const double force = 1.3, radius = 75.0;
  const Grain g = BrazilianGrain(force, radius);
  const DiskStress stress(g, kPxPerMm);
  const double d = 2 * radius / kPxPerMm * 1e-3;
  for (double y_px = -0.95 * radius; y_px <= 0.95 * radius; y_px += 0.05 * radius) {
    const double y = y_px / kPxPerMm * 1e-3;
    // s1 - s2 on the loaded diameter: (2F/pi) [2/(D - 2y) + 2/(D + 2y)].
    const double expected = 2 * force / kPi * (2 / (d - 2 * y) + 2 / (d + 2 * y));
    EXPECT_NEAR(stress.PrincipalDifference(g.x_px, g.y_px + y_px), expected, kRelTol * expected)
        << "y = " << y_px << " px";
  }
}

// Random contacts whose forces and torques balance: random normal and tangential components
// projected onto the null space of the three balance equations.
Grain RandomBalancedGrain(std::mt19937_64& rng, int contacts, bool tangential) {
  std::uniform_real_distribution<double> angle(-kPi, kPi), load(0.2, 3.0), shear(-1.0, 1.0);
  Grain g;
  g.x_px = 200;
  g.y_px = 150;
  g.radius_px = 70;
  const int unknowns = 2 * contacts;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(3, unknowns);
  Eigen::VectorXd f(unknowns);
  std::vector<double> angles;
  for (int c = 0; c < contacts; ++c) {
    const double al = angle(rng);
    angles.push_back(al);
    a(0, 2 * c) = -std::cos(al);
    a(1, 2 * c) = -std::sin(al);
    a(0, 2 * c + 1) = -std::sin(al);
    a(1, 2 * c + 1) = std::cos(al);
    a(2, 2 * c + 1) = 1.0;
    f(2 * c) = load(rng);
    f(2 * c + 1) = tangential ? shear(rng) : 0.0;
  }
  if (!tangential) {
    // Only normal unknowns: drop the tangential columns.
    Eigen::MatrixXd an(2, contacts);
    Eigen::VectorXd fn(contacts);
    for (int c = 0; c < contacts; ++c) {
      an.col(c) = a.block(0, 2 * c, 2, 1);
      fn(c) = f(2 * c);
    }
    fn -= an.transpose() * (an * an.transpose()).ldlt().solve(an * fn);
    for (int c = 0; c < contacts; ++c)
      g.contacts.push_back({angles[c], fn(c), 0.0, -1, Wall::kNone});
  } else {
    f -= a.transpose() * (a * a.transpose()).ldlt().solve(a * f);
    for (int c = 0; c < contacts; ++c) {
      g.contacts.push_back({angles[c], f(2 * c), f(2 * c + 1), -1, Wall::kNone});
    }
  }
  return g;
}

class RimTraction : public ::testing::TestWithParam<bool> {};

TEST_P(RimTraction, VanishesWhenForcesAndTorquesBalance) {
  const bool tangential = GetParam();
  std::mt19937_64 rng(7);  // seed 7: 20 random load sets
  for (int trial = 0; trial < 20; ++trial) {
    const Grain g = RandomBalancedGrain(rng, 3 + trial % 4, tangential);
    const DiskStress stress(g, kPxPerMm);
    double scale = 0.0;
    for (const Contact& c : g.contacts) scale += std::hypot(c.normal_N, c.tangential_N);
    scale /= kPi * 2 * g.radius_px / kPxPerMm * 1e-3;  // sum |f| / (pi D), N/m
    const double residual = stress.MaxRimTraction(720, 0.02);
    EXPECT_LT(residual, kRelTol * scale) << "trial " << trial;
  }
}

INSTANTIATE_TEST_SUITE_P(NormalAndTangential, RimTraction, ::testing::Values(false, true));

TEST(DiskStress, UnbalancedTorqueLeavesUniformShearTraction) {
  // Equal tangential loads at opposite rim points: forces balance, torque 2 F_t R does not.
  // Sum of Flamant fields + isotropic term then leaves the uniform rim shear traction
  // sum F_t / (2 pi R), which no static disk solution can remove.
  Grain g = BrazilianGrain(1.0, 60.0);
  const double ft = 0.4;
  for (Contact& c : g.contacts) c.tangential_N = ft;
  const DiskStress stress(g, kPxPerMm);
  const double radius_m = g.radius_px / kPxPerMm * 1e-3;
  const double expected = 2 * ft / (2 * kPi * radius_m);
  EXPECT_NEAR(stress.MaxRimTraction(720, 0.02), expected, 1e-6 * expected);
}

TEST(DiskStress, FiniteAtTheContactPoint) {
  const Grain g = BrazilianGrain(1e4, 60.0);
  const DiskStress stress(g, kPxPerMm);
  const double at_contact = stress.PrincipalDifference(g.x_px, g.y_px + g.radius_px);
  EXPECT_TRUE(std::isfinite(at_contact));
  const Stress2 s = stress.At(g.x_px, g.y_px - g.radius_px);
  EXPECT_TRUE(std::isfinite(s.xx) && std::isfinite(s.yy) && std::isfinite(s.xy));
}

TEST(DiskStress, IsotropicTermIsSumOfNormalsOverPiD) {
  const Grain g = BrazilianGrain(2.0, 50.0);
  const DiskStress stress(g, kPxPerMm);
  EXPECT_NEAR(stress.isotropic_N_per_m(), 4.0 / (kPi * 100 / kPxPerMm * 1e-3), 1e-9);
}

// Contacts of finite width (Contact::half_width_px: a Hertz pressure over the patch).

// Under a Hertz line contact on a half-plane the largest principal difference lies on the axis,
// at depth 0.786 a, and is 0.601 p0 (twice the maximal shear 0.300 p0; K. L. Johnson, Contact
// Mechanics, 1985, ch. 4), p0 = 2F / (pi a). On a disk far larger than the patch the half-plane
// holds to O(a / D) (here 1 %), and the principal difference ignores the isotropic term.
TEST(DiskStress, HertzPatchHasTheLineContactsSubsurfaceMaximum) {
  const double force = 2.0, radius = 300.0, a_px = 6.0;
  Grain g = BrazilianGrain(force, radius);
  for (Contact& c : g.contacts) c.half_width_px = a_px;
  const DiskStress stress(g, kPxPerMm);
  const double a_m = a_px / kPxPerMm * 1e-3;
  const double p0 = 2 * force / (kPi * a_m);
  double best = 0.0, best_depth = 0.0;
  for (double z = 0.2 * a_px; z <= 2.0 * a_px; z += 0.005 * a_px) {
    const double d = stress.PrincipalDifference(g.x_px, g.y_px + radius - z);
    if (d > best) {
      best = d;
      best_depth = z;
    }
  }
  EXPECT_NEAR(best / p0, 0.601, 0.02) << "at depth " << best_depth / a_px << " a";
  EXPECT_NEAR(best_depth / a_px, 0.786, 0.03);
  // A point load's difference grows without bound towards the contact.
  Grain point = BrazilianGrain(force, radius);
  const DiskStress point_stress(point, kPxPerMm);
  EXPECT_GT(point_stress.PrincipalDifference(g.x_px, g.y_px + radius - 0.2 * a_px), 5 * best);
}

// Far from the patch its field is the point load's: the patch's resultant is the contact's
// force, so the difference falls as (a / d)^2.
TEST(DiskStress, HertzPatchFarFieldIsThePointLoads) {
  const double force = 1.0, radius = 60.0, a_px = 4.0;
  Grain patch = BrazilianGrain(force, radius);
  for (Contact& c : patch.contacts) c.half_width_px = a_px;
  const DiskStress with_patch(patch, kPxPerMm);
  const DiskStress point(BrazilianGrain(force, radius), kPxPerMm);
  EXPECT_NEAR(with_patch.isotropic_N_per_m(), point.isotropic_N_per_m(),
              1e-3 * point.isotropic_N_per_m());
  for (double d : {10.0 * a_px, 15.0 * a_px}) {
    for (double off : {-0.5, 0.0, 0.5}) {
      const double x = patch.x_px + off * d, y = patch.y_px + radius - d;
      const double p = point.PrincipalDifference(x, y), q = with_patch.PrincipalDifference(x, y);
      EXPECT_LT(std::abs(q - p) / p, 2.0 * (a_px / d) * (a_px / d)) << "d " << d << " off " << off;
    }
  }
}

// Radial pressure over each patch, the patches' resultants in balance: the rim is free of
// traction outside the patches.
TEST(DiskStress, HertzPatchesLeaveTheRimFreeOutsideThem) {
  std::mt19937_64 rng(11);  // seed 11: 10 random load sets
  for (int trial = 0; trial < 10; ++trial) {
    Grain g = RandomBalancedGrain(rng, 3 + trial % 3, false);
    const double a_px = 2.0 + trial % 4;
    for (Contact& c : g.contacts) c.half_width_px = a_px;
    const DiskStress stress(g, kPxPerMm);
    double scale = 0.0;
    for (const Contact& c : g.contacts) scale += std::abs(c.normal_N);
    scale /= kPi * 2 * g.radius_px / kPxPerMm * 1e-3;
    EXPECT_LT(stress.MaxRimTraction(720, 1.2 * a_px / g.radius_px), 1e-6 * scale)
        << "trial " << trial;
  }
}

}  // namespace
}  // namespace fringe
