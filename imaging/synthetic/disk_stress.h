// The exact plane stress in a disk loaded by point forces on its rim (docs/physics.md, "Stress in a
// disk under point loads"): the sum of the Flamant fields of the contact force vectors, plus the
// isotropic stress (sum F_n / (pi D)) I that makes the rim traction-free. With forces and torques
// in balance this is exact for normal and tangential loads alike: the Flamant field of a force f at
// rim point A leaves on the rim the traction -(1/(2 pi R)) [F_n m + F_t tau + f_P], where f_P
// depends on the rim point only through f; summed over contacts, the f_P parts cancel when sum f =
// 0, the tau parts when sum F_t = 0 (torque balance), and the isotropic term cancels the rest.
// Unbalanced scenes (allowed by the scene) keep a residual, which MaxRimTraction measures.
#ifndef FRINGE_IMAGING_SYNTHETIC_DISK_STRESS_H_
#define FRINGE_IMAGING_SYNTHETIC_DISK_STRESS_H_

#include <cmath>
#include <vector>

#include "imaging/synthetic/scene.h"

namespace fringe {

// Plane stress per unit thickness, N/m (stress x thickness).
struct Stress2 {
  double xx = 0.0;
  double yy = 0.0;
  double xy = 0.0;
};

class DiskStress {
 public:
  DiskStress(const Grain& grain, double px_per_mm);

  bool loaded() const { return !loads_.empty(); }
  // The isotropic term sum F_n / (pi D), N/m.
  double isotropic_N_per_m() const { return isotropic_; }

  // Full stress (Flamant sum + isotropic term) at image point (x, y), px.
  Stress2 At(double x, double y) const;

  // s1 - s2 (N/m) at (x, y), px: from the Flamant sum only, since the isotropic term does not
  // change it. Finite everywhere (the singular point itself is clamped to a tiny distance).
  double PrincipalDifference(double x, double y) const {
    double sxx = 0.0, syy = 0.0, sxy = 0.0;
    for (const Load& l : loads_) {
      const double dx = x - l.ax, dy = y - l.ay;
      const double r2 = std::max(dx * dx + dy * dy, kMinDistanceSquaredPx);
      const double c = (l.fx * dx + l.fy * dy) / (r2 * r2);
      sxx += c * dx * dx;
      syy += c * dy * dy;
      sxy += c * dx * dy;
    }
    const double d = sxx - syy;
    return scale_ * std::sqrt(d * d + 4.0 * sxy * sxy);
  }

  // PrincipalDifference at (x0 + i, y) for i in [0, count), into out[i]; `scratch` must hold
  // 3 * count doubles. Loops over pixels innermost, so the compiler vectorises it.
  void PrincipalDifferenceRow(double x0, double y, int count, double* out, double* scratch) const;

  // Largest |traction| (N/m) on the rim over `samples` evenly spaced rim points, skipping those
  // within `exclusion_rad` of a contact (where the point loads are).
  double MaxRimTraction(int samples, double exclusion_rad) const;

 private:
  struct Load {
    double ax, ay;  // application point, px
    double fx, fy;  // force on the grain, N
  };
  // Distance^2 below which the singular 1/r field is clamped: 1e-6 px, far below any sample.
  static constexpr double kMinDistanceSquaredPx = 1e-12;

  double cx_ = 0.0, cy_ = 0.0, radius_ = 0.0;  // px
  std::vector<double> contact_angles_;         // every contact's rim angle, loaded or not
  std::vector<Load> loads_;
  double scale_ = 0.0;  // (2 / pi) * px per metre, turns (f . d) d d / r^4 into N/m
  double isotropic_ = 0.0;
};

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_DISK_STRESS_H_
