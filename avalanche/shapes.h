// Average avalanche shapes and the density map (docs/physics.md, "Avalanches", "Statistics", the
// paper's Figs. 7 and 11).
#ifndef FRINGE_AVALANCHE_SHAPES_H_
#define FRINGE_AVALANCHE_SHAPES_H_

#include <string>
#include <vector>

#include "avalanche/global_avalanche.h"
#include "avalanche/local_avalanche.h"

namespace fringe {

// Average temporal shape of the global avalanches whose duration lies in [d_lo, d_hi): the mean
// of P(s)/max P against t = (s − S_b)/D, P read from its piecewise-linear interpolation at
// `points` evenly spaced t in [0, 1].
struct TemporalShape {
  double d_lo = 0, d_hi = 0;  // duration class, strain
  double mean_duration = 0;
  int count = 0;
  std::vector<double> t;
  std::vector<double> mean;       // ⟨P/max P⟩
  std::vector<double> sd;         // standard deviation across avalanches
  std::vector<double> collapsed;  // ⟨P⟩ / D̄^(γ−1) (scaling collapse; empty when not computed)
};

struct TemporalShapes {
  std::vector<TemporalShape> classes;
  // Scaling collapse: γ of ⟨S⟩ ∝ D^γ, by least squares of ln S on ln D over the avalanches
  // (a regression of one measured quantity on another, not a histogram fit). NaN with a flag
  // ("too_few_avalanches", "durations_equal") when it cannot be estimated.
  double gamma = 0;
  std::vector<std::string> flags;
};

// Duration classes: `classes` log-spaced bins from the shortest to the longest duration when
// `edges` is empty, else the given ascending edges. Avalanches outside every class are skipped.
// collapse: also fill TemporalShape::collapsed.
TemporalShapes AverageTemporalShapes(const std::vector<double>& strain,
                                     const GlobalAvalancheResult& global,
                                     const std::vector<double>& edges,
                                     int classes,
                                     int points,
                                     bool collapse);

// Average spatial shape (the paper's "3D shape") of the local avalanches with N grains in
// [n_min, n_max]: each involved grain's non-affine position (the mean over its active steps)
// about the avalanche's non-affine centroid, binned on a square grid of `bins` × `bins` over
// [−half_width, half_width]² mm, as grains per mm² per avalanche.
struct SpatialShape {
  int n_min = 0, n_max = 0;
  int count = 0;  // avalanches averaged
  int bins = 0;
  double half_width = 0;
  std::vector<double> density;  // row-major, y rows (ascending y) of x bins
};
SpatialShape AverageSpatialShape(const GrainTracks& tracks,
                                 const LocalAvalancheResult& local,
                                 int n_min,
                                 int n_max,
                                 double half_width,
                                 int bins);

// Avalanches per unit area per shear cycle at their non-affine centroids, on an nx × ny grid
// over the bounding box of every non-affine position of the tracks table (or `extent`
// {x0, x1, y0, y1} when given). cycles <= 0 gives counts per unit area and a flag.
struct DensityMap {
  int nx = 0, ny = 0;
  double x0 = 0, x1 = 0, y0 = 0, y1 = 0;
  double cycles = 0;
  int counted = 0;              // avalanches inside the grid
  std::vector<double> density;  // row-major, y rows of x bins; per unit² per cycle
  std::vector<std::string> flags;
};
DensityMap AvalancheDensityMap(const GrainTracks& tracks,
                               const std::vector<LocalAvalanche>& avalanches,
                               int nx,
                               int ny,
                               double cycles,
                               const std::vector<double>& extent = {});

// Shear cycles in a signed strain record: Σ|Δγ| / (2 (max γ − min γ)); 0 when γ never varies.
double CountCycles(const std::vector<double>& strain);

}  // namespace fringe

#endif  // FRINGE_AVALANCHE_SHAPES_H_
