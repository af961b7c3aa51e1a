// The affine map between two shear steps (docs/physics.md, "Shear, strain and displacements"): from
// the walls when both steps give them, otherwise a least-squares fit to matched grain centres.
// Non-affine displacement is the measured displacement less the displacement this map predicts.
#ifndef FRINGE_TRACKING_AFFINE_H_
#define FRINGE_TRACKING_AFFINE_H_

#include <string>
#include <vector>

#include "tracking/experiment.h"

namespace fringe {

// x' = a_xx x + a_xy y + b_x, y' = a_yx x + a_yy y + b_y (px).
struct Affine {
  double a_xx = 1.0, a_xy = 0.0, a_yx = 0.0, a_yy = 1.0;
  double b_x = 0.0, b_y = 0.0;

  static Affine Identity() { return {}; }
  double X(double x, double y) const { return a_xx * x + a_xy * y + b_x; }
  double Y(double x, double y) const { return a_yx * x + a_yy * y + b_y; }
  // The map `next` after this one: next(this(p)).
  Affine Then(const Affine& next) const;
};

// Maps the cell `from` onto the cell `to`: each axis linearly, wall onto wall. For pure shear
// about a fixed centre c this is x' = c_x + (x - c_x) Lx'/Lx.
Affine AffineFromWalls(const Walls& from, const Walls& to);

struct PointPair {
  double x0 = 0.0, y0 = 0.0;  // before
  double x1 = 0.0, y1 = 0.0;  // after
};

// Least-squares affine map taking every (x0, y0) to its (x1, y1). Throws std::runtime_error
// beginning with `what` when it is undetermined: fewer than 3 pairs, or the points before lie on
// a line (their spread across the principal axis, the root of the smaller eigenvalue of their
// covariance, is below min_spread_px). The message says how many points and how thin they are.
Affine FitAffine(const std::vector<PointPair>& pairs,
                 double min_spread_px,
                 const std::string& what);

}  // namespace fringe

#endif  // FRINGE_TRACKING_AFFINE_H_
