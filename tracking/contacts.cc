#include "tracking/contacts.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "imaging/gradient_squared.h"
#include "imaging/image_io.h"
#include "imaging/option_util.h"
#include "tracking/point_grid.h"

namespace fringe {
namespace {

[[noreturn]] void Fail(const std::string& field,
                       const std::string& value,
                       const std::string& bound) {
  ThrowOptionError("ContactOptions", field, value, bound);
}

void WallDirection(WallSide wall, double* ux, double* uy) {
  *ux = wall == WallSide::kXLeft ? -1.0 : wall == WallSide::kXRight ? 1.0 : 0.0;
  *uy = wall == WallSide::kYTop ? -1.0 : wall == WallSide::kYBottom ? 1.0 : 0.0;
}

}  // namespace

std::string ToString(WallSide wall) {
  switch (wall) {
    case WallSide::kNone:
      return "";
    case WallSide::kXLeft:
      return "x_left";
    case WallSide::kXRight:
      return "x_right";
    case WallSide::kYTop:
      return "y_top";
    case WallSide::kYBottom:
      return "y_bottom";
  }
  throw std::logic_error("unknown WallSide");
}

void ContactOptions::Check() const {
  if (!(gap_px >= 0.0 && gap_px <= 1000.0)) Fail("gap_px", FormatValue(gap_px), "in [0, 1000]");
  if (!(confirm_radius_factor > 0.0 && confirm_radius_factor <= 0.5)) {
    Fail("confirm_radius_factor", FormatValue(confirm_radius_factor), "in (0, 0.5]");
  }
  if (!(confirm_g2 >= 0.0) || !std::isfinite(confirm_g2)) {
    Fail("confirm_g2", FormatValue(confirm_g2), ">= 0");
  }
}

std::vector<GrainContact> FindContacts(const std::vector<GrainRecord>& grains,
                                       const std::optional<Walls>& walls,
                                       const ContactOptions& options) {
  std::vector<GrainContact> out;
  const int n = static_cast<int>(grains.size());
  if (n == 0) return out;
  std::vector<double> x(n), y(n);
  double r_max = 0.0;
  for (int i = 0; i < n; ++i) {
    x[i] = grains[i].x_px;
    y[i] = grains[i].y_px;
    r_max = std::max(r_max, grains[i].radius_px);
  }
  const double reach = 2.0 * r_max + options.gap_px;
  PointGrid grid;
  grid.Build(x, y, reach);
  out.reserve(static_cast<size_t>(3) * n);
  for (int i = 0; i < n; ++i) {
    const GrainRecord& gi = grains[i];
    const size_t first = out.size();
    grid.ForEachWithin(gi.x_px, gi.y_px, gi.radius_px + r_max + options.gap_px,
                       [&](int j, double d2) {
                         if (j <= i) return;
                         const double gap = std::sqrt(d2) - gi.radius_px - grains[j].radius_px;
                         if (gap < options.gap_px) {
                           GrainContact c;
                           c.a = i;
                           c.b = j;
                           c.gap_px = gap;
                           out.push_back(c);
                         }
                       });
    std::sort(out.begin() + first, out.end(),
              [](const GrainContact& p, const GrainContact& q) { return p.b < q.b; });
  }
  if (walls && options.walls) {
    for (int i = 0; i < n; ++i) {
      const GrainRecord& g = grains[i];
      const double gaps[4] = {
          g.x_px - g.radius_px - walls->x_left, walls->x_right - g.x_px - g.radius_px,
          g.y_px - g.radius_px - walls->y_top, walls->y_bottom - g.y_px - g.radius_px};
      const WallSide sides[4] = {WallSide::kXLeft, WallSide::kXRight, WallSide::kYTop,
                                 WallSide::kYBottom};
      for (int w = 0; w < 4; ++w) {
        if (gaps[w] < options.gap_px) {
          GrainContact c;
          c.a = i;
          c.b = -1;
          c.wall = sides[w];
          c.gap_px = gaps[w];
          out.push_back(c);
        }
      }
    }
  }
  return out;
}

ProbeDisk ContactProbe(const GrainRecord& g, double ux, double uy, const ContactOptions& options) {
  ProbeDisk d;
  d.radius = options.confirm_radius_factor * g.radius_px;
  const double inset = std::max(0.0, g.radius_px - d.radius - 1.0);
  d.x = g.x_px + inset * ux;
  d.y = g.y_px + inset * uy;
  return d;
}

std::optional<double> MeanInProbe(const cv::Mat& map, const ProbeDisk& disk) {
  const int x0 = std::max(0, static_cast<int>(std::ceil(disk.x - disk.radius)));
  const int x1 = std::min(map.cols - 1, static_cast<int>(std::floor(disk.x + disk.radius)));
  const int y0 = std::max(0, static_cast<int>(std::ceil(disk.y - disk.radius)));
  const int y1 = std::min(map.rows - 1, static_cast<int>(std::floor(disk.y + disk.radius)));
  const double r2 = disk.radius * disk.radius;
  double sum = 0.0;
  long long count = 0;
  for (int y = y0; y <= y1; ++y) {
    const float* row = map.ptr<float>(y);
    const double dy = y - disk.y;
    for (int x = x0; x <= x1; ++x) {
      const double dx = x - disk.x;
      if (dx * dx + dy * dy > r2) continue;
      sum += row[x];
      ++count;
    }
  }
  if (count == 0) return std::nullopt;
  return sum / count;
}

void ConfirmContacts(const std::vector<GrainRecord>& grains,
                     const cv::Mat& g2_map,
                     const ContactOptions& options,
                     std::vector<GrainContact>* contacts) {
  if (g2_map.empty() || g2_map.type() != CV_32FC1) {
    throw std::invalid_argument("ConfirmContacts: the G^2 map must be a non-empty CV_32FC1 image");
  }
  auto strong = [&](const GrainRecord& g, double ux, double uy) {
    const std::optional<double> mean = MeanInProbe(g2_map, ContactProbe(g, ux, uy, options));
    return mean && *mean >= options.confirm_g2;
  };
  for (GrainContact& c : *contacts) {
    const GrainRecord& a = grains[c.a];
    if (c.b >= 0) {
      const GrainRecord& b = grains[c.b];
      const double dx = b.x_px - a.x_px, dy = b.y_px - a.y_px;
      const double d = std::hypot(dx, dy);
      const double ux = d > 0.0 ? dx / d : 1.0, uy = d > 0.0 ? dy / d : 0.0;
      c.confirmed = strong(a, ux, uy) && strong(b, -ux, -uy);
    } else {
      double ux = 0.0, uy = 0.0;
      WallDirection(c.wall, &ux, &uy);
      c.confirmed = strong(a, ux, uy);
    }
  }
}

cv::Mat ContactG2Map(const cv::Mat& polarized) {
  if (polarized.empty()) throw std::invalid_argument("ContactG2Map: empty polarized image");
  cv::Mat unit = ToUnitFloat(polarized);
  if (unit.channels() == 3) {
    cv::Mat gray;
    cv::cvtColor(unit, gray, cv::COLOR_BGR2GRAY);
    unit = gray;
  } else if (unit.channels() != 1) {
    throw std::invalid_argument("ContactG2Map: the polarized image must have 1 or 3 channels");
  }
  return FourDirectionGradientSquared(unit);
}

}  // namespace fringe
