#include "tracking/affine.h"

#include <cmath>
#include <stdexcept>

#include "util/option_util.h"

namespace fringe {

Affine Affine::Then(const Affine& next) const {
  Affine m;
  m.a_xx = next.a_xx * a_xx + next.a_xy * a_yx;
  m.a_xy = next.a_xx * a_xy + next.a_xy * a_yy;
  m.a_yx = next.a_yx * a_xx + next.a_yy * a_yx;
  m.a_yy = next.a_yx * a_xy + next.a_yy * a_yy;
  m.b_x = next.a_xx * b_x + next.a_xy * b_y + next.b_x;
  m.b_y = next.a_yx * b_x + next.a_yy * b_y + next.b_y;
  return m;
}

Affine AffineFromWalls(const Walls& from, const Walls& to) {
  Affine m;
  m.a_xx = (to.x_right - to.x_left) / (from.x_right - from.x_left);
  m.a_yy = (to.y_bottom - to.y_top) / (from.y_bottom - from.y_top);
  m.b_x = to.x_left - m.a_xx * from.x_left;
  m.b_y = to.y_top - m.a_yy * from.y_top;
  return m;
}

Affine FitAffine(const std::vector<PointPair>& pairs,
                 double min_spread_px,
                 const std::string& what) {
  const size_t n = pairs.size();
  if (n < 3) {
    throw std::runtime_error(what + ": an affine fit needs at least 3 matched grains, found " +
                             std::to_string(n) + "; give the walls in the manifest");
  }
  double mx0 = 0, my0 = 0, mx1 = 0, my1 = 0;
  for (const PointPair& p : pairs) {
    mx0 += p.x0;
    my0 += p.y0;
    mx1 += p.x1;
    my1 += p.y1;
  }
  mx0 /= n;
  my0 /= n;
  mx1 /= n;
  my1 /= n;
  double sxx = 0, sxy = 0, syy = 0;           // covariance of the points before
  double uxx = 0, uxy = 0, uyx = 0, uyy = 0;  // cross terms after x before
  for (const PointPair& p : pairs) {
    const double dx = p.x0 - mx0, dy = p.y0 - my0;
    const double ex = p.x1 - mx1, ey = p.y1 - my1;
    sxx += dx * dx;
    sxy += dx * dy;
    syy += dy * dy;
    uxx += ex * dx;
    uxy += ex * dy;
    uyx += ey * dx;
    uyy += ey * dy;
  }
  // Smaller eigenvalue of the covariance [sxx sxy; sxy syy] / n.
  const double half_trace = 0.5 * (sxx + syy) / n;
  const double half_gap = std::hypot(0.5 * (sxx - syy), sxy) / n;
  const double thin = std::sqrt(std::max(0.0, half_trace - half_gap));
  const double det = sxx * syy - sxy * sxy;
  if (!(thin >= min_spread_px) || !(det > 0.0)) {
    throw std::runtime_error(what + ": the affine fit is degenerate: the " + std::to_string(n) +
                             " matched grains lie on a line (spread across it " +
                             FormatValue(thin) + " px, must be >= " + FormatValue(min_spread_px) +
                             " px); give the walls in the manifest");
  }
  // Rows of A solve [sxx sxy; sxy syy] a = u.
  Affine m;
  m.a_xx = (uxx * syy - uxy * sxy) / det;
  m.a_xy = (uxy * sxx - uxx * sxy) / det;
  m.a_yx = (uyx * syy - uyy * sxy) / det;
  m.a_yy = (uyy * sxx - uyx * sxy) / det;
  m.b_x = mx1 - m.a_xx * mx0 - m.a_xy * my0;
  m.b_y = my1 - m.a_yx * mx0 - m.a_yy * my0;
  return m;
}

}  // namespace fringe
