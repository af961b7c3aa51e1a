#include "tracking/point_grid.h"

#include <limits>
#include <stdexcept>

namespace fringe {

void PointGrid::Build(const std::vector<double>& x, const std::vector<double>& y, double bin_px) {
  if (x.size() != y.size()) throw std::invalid_argument("PointGrid: x and y differ in size");
  if (!(bin_px > 0.0) || !std::isfinite(bin_px)) {
    throw std::invalid_argument("PointGrid: the bin size must be > 0 and finite");
  }
  x_ = &x;
  y_ = &y;
  count_ = static_cast<int>(x.size());
  double x_min = std::numeric_limits<double>::infinity(), y_min = x_min;
  double x_max = -x_min, y_max = -x_min;
  for (int i = 0; i < count_; ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) {
      throw std::invalid_argument("PointGrid: point " + std::to_string(i) + " is not finite");
    }
    x_min = std::min(x_min, x[i]);
    x_max = std::max(x_max, x[i]);
    y_min = std::min(y_min, y[i]);
    y_max = std::max(y_max, y[i]);
  }
  if (count_ == 0) {
    x_min = x_max = y_min = y_max = 0.0;
  }
  // At most ~4 bins per point: a bin far smaller than the spacing only costs memory.
  const double area = std::max(1.0, (x_max - x_min) * (y_max - y_min));
  bin_ = std::max(bin_px, std::sqrt(area / (4.0 * std::max(1, count_))));
  x0_ = x_min;
  y0_ = y_min;
  nx_ = static_cast<int>((x_max - x_min) / bin_) + 1;
  ny_ = static_cast<int>((y_max - y_min) / bin_) + 1;
  const int bins = nx_ * ny_;
  start_.assign(static_cast<size_t>(bins) + 1, 0);
  std::vector<int> bin_of(count_);
  for (int i = 0; i < count_; ++i) {
    const int bx = std::min(nx_ - 1, static_cast<int>((x[i] - x0_) / bin_));
    const int by = std::min(ny_ - 1, static_cast<int>((y[i] - y0_) / bin_));
    bin_of[i] = by * nx_ + bx;
    ++start_[bin_of[i] + 1];
  }
  for (int b = 0; b < bins; ++b) start_[b + 1] += start_[b];
  index_.assign(count_, 0);
  std::vector<int> fill(start_.begin(), start_.end() - 1);
  for (int i = 0; i < count_; ++i) index_[fill[bin_of[i]]++] = i;
}

}  // namespace fringe
