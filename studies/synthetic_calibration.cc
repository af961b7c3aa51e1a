#include "studies/synthetic_calibration.h"

#include <cstdio>

#include "calibration/calibration_data.h"
#include "imaging/synthetic/renderer.h"

namespace fringe {

std::vector<CalibrationPoint> RenderCalibrationPoints(
    const CalibrationOptics& optics,
    const G2Options& g2,
    std::vector<SyntheticDisk>* disks,
    const std::function<void(int, int)>& progress) {
  optics.Check();
  G2Options options = g2;
  if (options.noise_sigma < 0.0) options.noise_sigma = optics.noise_sigma;
  const std::vector<double> forces = optics.Forces();
  const int total = static_cast<int>(forces.size()) * optics.repeats;
  std::vector<CalibrationPoint> points;
  RenderOptions render;
  render.white = false;
  render.uv = false;
  int done = 0;
  for (size_t i = 0; i < forces.size(); ++i) {
    for (int k = 0; k < optics.repeats; ++k) {
      const std::uint64_t seed = optics.seed + i * optics.repeats + k;
      const Scene scene = CalibrationDiskScene(optics, forces[i], seed);
      const RenderedScene r = RenderScene(scene, render);
      const Grain& g = scene.grains[0];
      const std::vector<GrainG2> m =
          MeasureG2(r.polarized, {{g.x_px, g.y_px, g.radius_px}}, options, nullptr);
      CalibrationPoint p;
      p.g2 = m[0].mean.value_or(0.0);
      p.pressure = DiametralPressureNPerM(forces[i], g.radius_px, optics.px_per_mm);
      char row[96];
      std::snprintf(row, sizeof row, "synthetic disk F = %.6g N, %d contacts, seed %llu", forces[i],
                    optics.contacts, static_cast<unsigned long long>(seed));
      p.row = row;
      points.push_back(p);
      if (disks != nullptr) {
        SyntheticDisk d;
        d.force_N = forces[i];
        d.pressure_N_per_m = p.pressure;
        d.center_fringe_order = r.grains[0].center_fringe_order;
        d.g2 = p.g2;
        d.saturated = m[0].saturated;
        d.unresolved_pixels = r.grains[0].unresolved_pixels;
        disks->push_back(d);
      }
      if (progress) progress(++done, total);
    }
  }
  return points;
}

}  // namespace fringe
