// Grain tables with known motion for the tracking tests: a jittered triangular lattice of
// bidisperse disks in walls, moved step by step by pure shear about the cell centre plus seeded
// non-affine jitter, rotations and a few near-neighbour swaps, each step's rows shuffled. The truth
// (which grain is which, and its non-affine displacement) is kept beside the tables.
#ifndef FRINGE_TESTS_TRACKING_MOTION_FIXTURE_H_
#define FRINGE_TESTS_TRACKING_MOTION_FIXTURE_H_

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <utility>
#include <vector>

#include "imaging/step_detector.h"
#include "tracking/experiment.h"

namespace fringe {
namespace testing {

constexpr double kMotionPi = 3.14159265358979323846;

struct MotionOptions {
  int columns = 24;
  int rows = 20;
  double spacing_px = 60.0;  // lattice spacing
  double small_radius_px = 24.0;
  double large_radius_px = 29.0;
  double strain_step = 0.0025;  // pure shear per step (x by e^s, y by e^-s)
  double jitter_px = 2.0;       // sigma of the non-affine jitter per step (truncated at 4 sigma)
  double rotation_sigma_rad = 0.2;  // sigma of the theta change per step
  int swaps_per_step = 3;           // neighbour pairs that exchange places each step
  std::uint64_t seed = 1;
};

// One step as the tracker sees it, and the truth behind it.
struct MotionStep {
  ExperimentStep step;
  std::vector<GrainRecord> grains;  // shuffled; grains[i].id is the true identity
  std::vector<double> na_x, na_y;   // per true id: non-affine displacement into this step
  std::vector<char> swapped;        // per true id: moved by a swap into this step
};

inline double MotionUniform(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}
inline double MotionNormal(std::mt19937_64& rng) {
  const double u1 = 1.0 - MotionUniform(rng), u2 = MotionUniform(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kMotionPi * u2);
}

inline std::vector<MotionStep> MakeMotion(const MotionOptions& o, int steps) {
  std::mt19937_64 rng(o.seed);
  std::vector<GrainRecord> g;
  for (int r = 0; r < o.rows; ++r) {
    for (int c = 0; c < o.columns; ++c) {
      GrainRecord rec;
      rec.id = static_cast<int>(g.size());
      rec.x_px = 100.0 + o.spacing_px * (c + 0.5 * (r % 2)) + 3.0 * (MotionUniform(rng) - 0.5);
      rec.y_px = 100.0 + o.spacing_px * 0.8660254037844386 * r + 3.0 * (MotionUniform(rng) - 0.5);
      rec.radius_px = MotionUniform(rng) < 0.75 ? o.small_radius_px : o.large_radius_px;
      rec.size_class = rec.radius_px == o.large_radius_px;
      rec.theta_rad = kMotionPi * MotionUniform(rng);
      rec.g2 = 0.01 * (1.0 + MotionUniform(rng));
      rec.pressure = 100.0 * MotionUniform(rng);
      rec.energy = *rec.pressure * *rec.pressure;
      g.push_back(rec);
    }
  }
  const int n = static_cast<int>(g.size());
  Walls walls{50.0, 100.0 + o.spacing_px * (o.columns + 0.5) + 50.0, 50.0,
              100.0 + o.spacing_px * 0.8660254037844386 * (o.rows - 1) + 100.0};
  const double cx = 0.5 * (walls.x_left + walls.x_right);
  const double cy = 0.5 * (walls.y_top + walls.y_bottom);
  std::vector<MotionStep> out;
  for (int k = 0; k < steps; ++k) {
    MotionStep s;
    s.na_x.assign(n, 0.0);
    s.na_y.assign(n, 0.0);
    s.swapped.assign(n, 0);
    if (k > 0) {
      const double fx = std::exp(o.strain_step), fy = std::exp(-o.strain_step);
      auto shear = [&](double* x, double* y) {
        *x = cx + (*x - cx) * fx;
        *y = cy + (*y - cy) * fy;
      };
      walls.x_left = cx + (walls.x_left - cx) * fx;
      walls.x_right = cx + (walls.x_right - cx) * fx;
      walls.y_top = cy + (walls.y_top - cy) * fy;
      walls.y_bottom = cy + (walls.y_bottom - cy) * fy;
      std::vector<double> ax(n), ay(n);
      for (int i = 0; i < n; ++i) {
        ax[i] = g[i].x_px;
        ay[i] = g[i].y_px;
        shear(&ax[i], &ay[i]);
      }
      for (int i = 0; i < n; ++i) {
        const double jx =
            std::clamp(o.jitter_px * MotionNormal(rng), -4 * o.jitter_px, 4 * o.jitter_px);
        const double jy =
            std::clamp(o.jitter_px * MotionNormal(rng), -4 * o.jitter_px, 4 * o.jitter_px);
        g[i].x_px = ax[i] + jx;
        g[i].y_px = ay[i] + jy;
        double t = *g[i].theta_rad + o.rotation_sigma_rad * MotionNormal(rng);
        t = std::fmod(t, kMotionPi);
        if (t < 0) t += kMotionPi;
        g[i].theta_rad = t;
      }
      // Near-neighbour swaps: a grain and its right-hand lattice neighbour of the same size trade
      // places (each moves a whole spacing).
      for (int w = 0; w < o.swaps_per_step; ++w) {
        const int i = static_cast<int>(MotionUniform(rng) * (n - 1));
        const int j = i + 1;
        if (i % o.columns == o.columns - 1 || s.swapped[i] || s.swapped[j] ||
            g[i].radius_px != g[j].radius_px) {
          continue;
        }
        std::swap(g[i].x_px, g[j].x_px);
        std::swap(g[i].y_px, g[j].y_px);
        s.swapped[i] = s.swapped[j] = 1;
      }
      for (int i = 0; i < n; ++i) {
        s.na_x[i] = g[i].x_px - ax[i];
        s.na_y[i] = g[i].y_px - ay[i];
      }
    }
    s.step.index = k;
    s.step.strain = k * o.strain_step;
    s.step.direction = 1;
    s.step.walls = walls;
    s.grains = g;
    for (int i = n - 1; i > 0; --i) {
      std::swap(s.grains[i], s.grains[static_cast<int>(MotionUniform(rng) * (i + 1))]);
    }
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace testing
}  // namespace fringe

#endif  // FRINGE_TESTS_TRACKING_MOTION_FIXTURE_H_
