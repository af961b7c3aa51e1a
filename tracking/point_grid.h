// A uniform grid of bins over a set of points (a cell list) for fixed-radius neighbour queries in
// O(1) per point: the gating of the linker and the contact search, never O(N^2) per step.
#ifndef FRINGE_TRACKING_POINT_GRID_H_
#define FRINGE_TRACKING_POINT_GRID_H_

#include <algorithm>
#include <cmath>
#include <vector>

namespace fringe {

class PointGrid {
 public:
  // Bins `bin_px` wide (> 0) over the bounding box of the points. Points are kept by index.
  void Build(const std::vector<double>& x, const std::vector<double>& y, double bin_px);

  // Calls visit(index, squared distance) for every point within `radius` (< radius) of (qx, qy),
  // in bin order (deterministic).
  template <typename Visit>
  void ForEachWithin(double qx, double qy, double radius, Visit&& visit) const {
    if (count_ == 0 || !(radius > 0.0)) return;
    const int bx0 = std::max(0, BinX(qx - radius));
    const int bx1 = std::min(nx_ - 1, BinX(qx + radius));
    const int by0 = std::max(0, BinY(qy - radius));
    const int by1 = std::min(ny_ - 1, BinY(qy + radius));
    const double r2 = radius * radius;
    for (int by = by0; by <= by1; ++by) {
      for (int bx = bx0; bx <= bx1; ++bx) {
        const int b = by * nx_ + bx;
        for (int k = start_[b]; k < start_[b + 1]; ++k) {
          const int i = index_[k];
          const double dx = (*x_)[i] - qx, dy = (*y_)[i] - qy;
          const double d2 = dx * dx + dy * dy;
          if (d2 < r2) visit(i, d2);
        }
      }
    }
  }

 private:
  int BinX(double x) const { return Clamp((x - x0_) / bin_); }
  int BinY(double y) const { return Clamp((y - y0_) / bin_); }
  // Floors without overflow for far-away queries; the callers clamp to the grid.
  static int Clamp(double v) {
    if (!(v > -1e9)) return -1;
    if (v > 1e9) return 1000000000;
    return static_cast<int>(std::floor(v));
  }

  const std::vector<double>* x_ = nullptr;
  const std::vector<double>* y_ = nullptr;
  double x0_ = 0.0, y0_ = 0.0, bin_ = 1.0;
  int nx_ = 0, ny_ = 0, count_ = 0;
  std::vector<int> start_;  // bin b holds index_[start_[b] .. start_[b + 1])
  std::vector<int> index_;
};

}  // namespace fringe

#endif  // FRINGE_TRACKING_POINT_GRID_H_
