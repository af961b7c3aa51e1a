#include "tracking/contacts.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "imaging/detection_stages.h"
#include "imaging/gradient_squared.h"
#include "imaging/image_io.h"
#include "tracking/point_grid.h"
#include "util/option_util.h"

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
  if (!(max_gap_radius_factor > 0.0 && max_gap_radius_factor <= 1.0)) {
    Fail("max_gap_radius_factor", FormatValue(max_gap_radius_factor), "in (0, 1]");
  }
  if (!(confirm_relative >= 0.0) || !std::isfinite(confirm_relative)) {
    Fail("confirm_relative", FormatValue(confirm_relative), ">= 0");
  }
  if (!(confirm_radius_factor > 0.0 && confirm_radius_factor <= 0.5)) {
    Fail("confirm_radius_factor", FormatValue(confirm_radius_factor), "in (0, 0.5]");
  }
  if (!(confirm_g2 >= 0.0) || !std::isfinite(confirm_g2)) {
    Fail("confirm_g2", FormatValue(confirm_g2), ">= 0");
  }
}

namespace {

// The grains' centres and a cell list over them (the grid points into x and y: not copyable).
struct GrainGrid {
  GrainGrid(const std::vector<GrainRecord>& grains, double reach)
      : x(grains.size()), y(grains.size()) {
    for (size_t i = 0; i < grains.size(); ++i) {
      x[i] = grains[i].x_px;
      y[i] = grains[i].y_px;
    }
    grid.Build(x, y, reach);
  }
  GrainGrid(const GrainGrid&) = delete;
  GrainGrid& operator=(const GrainGrid&) = delete;
  std::vector<double> x, y;
  PointGrid grid;
};

double MaxRadius(const std::vector<GrainRecord>& grains) {
  double r_max = 0.0;
  for (const GrainRecord& g : grains) r_max = std::max(r_max, g.radius_px);
  return r_max;
}

}  // namespace

Walls WallsFromPacking(const std::vector<GrainRecord>& grains) {
  if (grains.empty()) throw std::invalid_argument("WallsFromPacking: no grains");
  Walls w{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
          std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (const GrainRecord& g : grains) {
    w.x_left = std::min(w.x_left, g.x_px - g.radius_px);
    w.x_right = std::max(w.x_right, g.x_px + g.radius_px);
    w.y_top = std::min(w.y_top, g.y_px - g.radius_px);
    w.y_bottom = std::max(w.y_bottom, g.y_px + g.radius_px);
  }
  return w;
}

ContactRule ContactGapRule(const std::vector<GrainRecord>& grains, const ContactOptions& options) {
  ContactRule rule;
  rule.tolerance_px = options.gap_px;
  if (!options.gap_auto || grains.size() < 2) return rule;
  std::vector<double> radii;
  radii.reserve(grains.size());
  for (const GrainRecord& g : grains) radii.push_back(g.radius_px);
  const double cap = options.max_gap_radius_factor * detection::Median(radii);
  // Nearest-neighbour gaps within the cap: a grain whose nearest neighbour lies farther (a
  // rattler, a grain alone) says nothing about the offset.
  const double r_max = MaxRadius(grains);
  const GrainGrid centres(grains, 2.0 * r_max + cap);
  std::vector<double> nearest;
  nearest.reserve(grains.size());
  for (size_t i = 0; i < grains.size(); ++i) {
    const GrainRecord& gi = grains[i];
    double best = std::numeric_limits<double>::infinity();
    centres.grid.ForEachWithin(gi.x_px, gi.y_px, gi.radius_px + r_max + cap, [&](int j, double d2) {
      if (j == static_cast<int>(i)) return;
      best = std::min(best, std::sqrt(d2) - gi.radius_px - grains[j].radius_px);
    });
    if (best < cap) nearest.push_back(best);
  }
  rule.offset_px = std::max(0.0, detection::Median(nearest));
  rule.tolerance_px = std::max(
      options.gap_px, std::min(cap, rule.offset_px + std::max(options.gap_px, rule.offset_px)));
  return rule;
}

std::vector<GrainContact> FindContacts(const std::vector<GrainRecord>& grains,
                                       const std::optional<Walls>& walls,
                                       const ContactOptions& options,
                                       ContactRule* rule) {
  std::vector<GrainContact> out;
  const ContactRule chosen = ContactGapRule(grains, options);
  if (rule) *rule = chosen;
  const double tolerance = chosen.tolerance_px;
  const int n = static_cast<int>(grains.size());
  if (n == 0) return out;
  const double r_max = MaxRadius(grains);
  const GrainGrid centres(grains, 2.0 * r_max + tolerance);
  out.reserve(static_cast<size_t>(3) * n);
  for (int i = 0; i < n; ++i) {
    const GrainRecord& gi = grains[i];
    const size_t first = out.size();
    centres.grid.ForEachWithin(
        gi.x_px, gi.y_px, gi.radius_px + r_max + tolerance, [&](int j, double d2) {
          if (j <= i) return;
          const double gap = std::sqrt(d2) - gi.radius_px - grains[j].radius_px;
          if (gap < tolerance) {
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
        if (gaps[w] < tolerance) {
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

double RimBaselineG2(const std::vector<GrainRecord>& grains,
                     const cv::Mat& g2_map,
                     const ContactOptions& options) {
  constexpr int kAngles = 16;
  std::vector<double> means;
  means.reserve(grains.size() * kAngles);
  for (const GrainRecord& g : grains) {
    for (int k = 0; k < kAngles; ++k) {
      const double a = 2.0 * M_PI * k / kAngles;
      const std::optional<double> mean =
          MeanInProbe(g2_map, ContactProbe(g, std::cos(a), std::sin(a), options));
      if (mean) means.push_back(*mean);
    }
  }
  if (means.empty()) return 0.0;
  const size_t q = means.size() / 10;
  std::nth_element(means.begin(), means.begin() + q, means.end());
  return means[q];
}

void ConfirmContacts(const std::vector<GrainRecord>& grains,
                     const cv::Mat& g2_map,
                     const ContactOptions& options,
                     std::vector<GrainContact>* contacts,
                     ContactRule* rule) {
  if (g2_map.empty() || g2_map.type() != CV_32FC1) {
    throw std::invalid_argument("ConfirmContacts: the G^2 map must be a non-empty CV_32FC1 image");
  }
  const double baseline = options.confirm_relative > 0.0 && !contacts->empty()
                              ? RimBaselineG2(grains, g2_map, options)
                              : 0.0;
  const double threshold = std::max(options.confirm_g2, options.confirm_relative * baseline);
  if (rule) {
    rule->baseline_g2 = baseline;
    rule->threshold_g2 = threshold;
  }
  auto strong = [&](const GrainRecord& g, double ux, double uy) {
    const std::optional<double> mean = MeanInProbe(g2_map, ContactProbe(g, ux, uy, options));
    return mean && *mean >= threshold;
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
