#include "imaging/circle_coverage.h"

#include <algorithm>
#include <cmath>

namespace fringe {
namespace {

// Integral of sqrt(r^2 - x^2) from 0 to x, for |x| <= r.
double HalfChordIntegral(double x, double r) {
  x = std::clamp(x, -r, r);
  return 0.5 * (x * std::sqrt(std::max(0.0, r * r - x * x)) + r * r * std::asin(x / r));
}

}  // namespace

double DiskRectangleArea(
    double cx, double cy, double r, double x0, double y0, double x1, double y1) {
  if (!(r > 0.0) || !(x1 > x0) || !(y1 > y0)) return 0.0;
  // Disk at the origin.
  x0 -= cx;
  x1 -= cx;
  y0 -= cy;
  y1 -= cy;
  const double xa = std::max(x0, -r), xb = std::min(x1, r);
  if (!(xb > xa)) return 0.0;
  // The integrand max(0, min(y1, h) - max(y0, -h)), h = sqrt(r^2 - x^2), keeps one form between
  // the x where h equals |y0| or |y1|.
  double breaks[6];
  int n = 0;
  breaks[n++] = xa;
  for (double y : {y0, y1}) {
    if (std::abs(y) < r) {
      const double x = std::sqrt(r * r - y * y);
      if (x > xa && x < xb) breaks[n++] = x;
      if (-x > xa && -x < xb) breaks[n++] = -x;
    }
  }
  breaks[n++] = xb;
  for (int i = 1; i < n; ++i) {  // insertion sort of at most 6 values
    for (int j = i; j > 0 && breaks[j - 1] > breaks[j]; --j) std::swap(breaks[j - 1], breaks[j]);
  }
  double area = 0.0;
  for (int i = 0; i + 1 < n; ++i) {
    const double a = breaks[i], b = breaks[i + 1];
    if (!(b > a)) continue;
    const double m = 0.5 * (a + b);
    const double hm = std::sqrt(std::max(0.0, r * r - m * m));
    const bool upper_flat = y1 < hm;   // upper limit is y1, else the circle
    const bool lower_flat = y0 > -hm;  // lower limit is y0, else the circle
    const double upper_m = upper_flat ? y1 : hm;
    const double lower_m = lower_flat ? y0 : -hm;
    if (!(upper_m > lower_m)) continue;
    const double chord = HalfChordIntegral(b, r) - HalfChordIntegral(a, r);
    const double upper = upper_flat ? y1 * (b - a) : chord;
    const double lower = lower_flat ? y0 * (b - a) : -chord;
    area += upper - lower;
  }
  return std::max(0.0, area);
}

double PixelCoverage(double cx, double cy, double r, int col, int row) {
  const double dx = std::abs(col - cx), dy = std::abs(row - cy);
  // Nearest and farthest points of the pixel square from the centre.
  const double nx = std::max(0.0, dx - 0.5), ny = std::max(0.0, dy - 0.5);
  if (nx * nx + ny * ny >= r * r) return 0.0;
  const double fx = dx + 0.5, fy = dy + 0.5;
  if (fx * fx + fy * fy <= r * r) return 1.0;
  return std::clamp(DiskRectangleArea(cx, cy, r, col - 0.5, row - 0.5, col + 0.5, row + 0.5), 0.0,
                    1.0);
}

}  // namespace fringe
