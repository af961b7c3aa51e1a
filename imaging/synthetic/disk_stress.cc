#include "imaging/synthetic/disk_stress.h"

#include <algorithm>

namespace fringe {
namespace {
constexpr double kPi = 3.14159265358979323846;

double AngleDistance(double a, double b) {
  double d = std::fmod(std::abs(a - b), 2.0 * kPi);
  return std::min(d, 2.0 * kPi - d);
}
}  // namespace

DiskStress::DiskStress(const Grain& grain, double px_per_mm)
    : cx_(grain.x_px), cy_(grain.y_px), radius_(grain.radius_px) {
  const double px_per_m = px_per_mm * 1e3;
  // Flamant: s = -(2 / (pi r)) (f . e) e (x) e with r in metres; with d = P - A in px this is
  // -(2 / pi) px_per_m (f . d) d (x) d / |d|^4.
  scale_ = 2.0 / kPi * px_per_m;
  double sum_normal = 0.0;
  for (const Contact& c : grain.contacts) {
    contact_angles_.push_back(c.angle_rad);
    if (c.normal_N == 0.0 && c.tangential_N == 0.0) continue;
    // A point load, or the Hertz patch as point loads at the nodes of Gauss-Chebyshev quadrature
    // of the second kind (weight sqrt(1 - s^2)): s_i = a cos(i pi / (K + 1)), w_i ~ sin^2 of
    // the same, each along the rim's own normal and tangent there, so the rim stays free of
    // traction outside the patch. K puts the nodes about 1 px apart at the patch's centre, so
    // the field is smooth beyond a pixel inside the rim. The weights are scaled so that the
    // patch's resultant is the contact's force exactly.
    const double a = c.half_width_px;
    const int nodes = a > 0 ? std::clamp(static_cast<int>(std::ceil(kPi * a)), 3, 96) : 1;
    std::vector<double> offset(nodes, 0.0), weight(nodes, 1.0);
    double resultant = 1.0;
    if (nodes > 1) {
      resultant = 0.0;
      for (int i = 0; i < nodes; ++i) {
        const double t = kPi * (i + 1) / (nodes + 1);
        offset[i] = a * std::cos(t) / grain.radius_px;  // rim angle offset, rad
        weight[i] = std::sin(t) * std::sin(t);
        resultant += weight[i] * std::cos(offset[i]);
      }
    }
    for (int i = 0; i < nodes; ++i) {
      const double angle = c.angle_rad + offset[i];
      const double ca = std::cos(angle), sa = std::sin(angle);
      const double share = weight[i] / resultant;
      Load l;
      l.ax = grain.x_px + grain.radius_px * ca;
      l.ay = grain.y_px + grain.radius_px * sa;
      l.fx = share * (-c.normal_N * ca - c.tangential_N * sa);
      l.fy = share * (-c.normal_N * sa + c.tangential_N * ca);
      loads_.push_back(l);
      sum_normal += share * c.normal_N;
    }
  }
  const double diameter_m = 2.0 * grain.radius_px / px_per_m;
  isotropic_ = sum_normal / (kPi * diameter_m);
}

Stress2 DiskStress::At(double x, double y) const {
  Stress2 s;
  for (const Load& l : loads_) {
    const double dx = x - l.ax, dy = y - l.ay;
    const double r2 = std::max(dx * dx + dy * dy, kMinDistanceSquaredPx);
    const double c = -scale_ * (l.fx * dx + l.fy * dy) / (r2 * r2);
    s.xx += c * dx * dx;
    s.yy += c * dy * dy;
    s.xy += c * dx * dy;
  }
  s.xx += isotropic_;
  s.yy += isotropic_;
  return s;
}

void DiskStress::PrincipalDifferenceRow(
    double x0, double y, int count, double* out, double* scratch) const {
  double* sxx = scratch;
  double* syy = scratch + count;
  double* sxy = scratch + 2 * count;
  for (int i = 0; i < count; ++i) sxx[i] = syy[i] = sxy[i] = 0.0;
  for (const Load& l : loads_) {
    const double dy = y - l.ay, dy2 = dy * dy, fdy = l.fy * dy;
    const double dx0 = x0 - l.ax;
    for (int i = 0; i < count; ++i) {
      const double dx = dx0 + i;
      const double r2 = std::max(dx * dx + dy2, kMinDistanceSquaredPx);
      const double c = (l.fx * dx + fdy) / (r2 * r2);
      sxx[i] += c * dx * dx;
      syy[i] += c * dy2;
      sxy[i] += c * dx * dy;
    }
  }
  for (int i = 0; i < count; ++i) {
    const double d = sxx[i] - syy[i];
    out[i] = scale_ * std::sqrt(d * d + 4.0 * sxy[i] * sxy[i]);
  }
}

double DiskStress::MaxRimTraction(int samples, double exclusion_rad) const {
  double worst = 0.0;
  for (int k = 0; k < samples; ++k) {
    const double phi = 2.0 * kPi * (k + 0.5) / samples;
    bool near_contact = false;
    for (double angle : contact_angles_) {
      if (AngleDistance(phi, angle) < exclusion_rad) near_contact = true;
    }
    if (near_contact) continue;
    const double mx = std::cos(phi), my = std::sin(phi);
    const Stress2 s = At(cx_ + radius_ * mx, cy_ + radius_ * my);
    const double tx = s.xx * mx + s.xy * my, ty = s.xy * mx + s.yy * my;
    worst = std::max(worst, std::hypot(tx, ty));
  }
  return worst;
}

}  // namespace fringe
