// The whole avalanche analysis of one run: the global detector on Σ energy per step, the local
// detector for each criterion, the statistics of every data set and quantity, shapes, the
// density map and the local–global links. What `fringe avalanches` computes; the command only
// reads the files, calls this and writes the results.
#ifndef FRINGE_AVALANCHE_ANALYSIS_H_
#define FRINGE_AVALANCHE_ANALYSIS_H_

#include <string>
#include <vector>

#include "avalanche/global_avalanche.h"
#include "avalanche/local_avalanche.h"
#include "avalanche/power_law.h"
#include "avalanche/shapes.h"
#include "util/numeric_table.h"

namespace fringe {

// Named sets of thresholds (docs/avalanches.md, "Presets"): the paper's experimental ones (the
// library's defaults, on G² columns), the paper's simulation ones (rotation, displacement and
// energy drop on the calibrated/DEM column denergy, the other three off) and Fringe's own,
// relative to each run's values (median change, quantile; the commands' default).
enum class AvalanchePreset { kFringe, kPaperExperiment, kPaperSimulation };
std::string ToString(AvalanchePreset preset);  // "fringe", "paper_experiment", "paper_simulation"
AvalanchePreset AvalanchePresetFromString(const std::string& name);  // throws naming the known
// A preset's definition of one criterion, also for one the preset leaves off (paper_simulation:
// fringe's definition), so that enabling it has numbers.
LocalCriterion PresetCriterion(AvalanchePreset preset, Criterion criterion);

// Global fits with fewer tail points than this are flagged "small_tail" (Clauset, Shalizi &
// Newman's advice for a usable exponent); see AvalancheConfig::global_min_tail.
constexpr int kRecommendedTail = 50;

struct AvalancheConfig {
  AvalanchePreset preset = AvalanchePreset::kPaperExperiment;  // what the numbers started from
  GlobalAvalancheOptions global;
  std::string energy_column;  // tracks column summed per step into E; "": energy, else g4
  std::vector<LocalCriterion> criteria = DefaultCriteria();  // each distinct criterion once
  PowerLawOptions statistics;
  // Fewest global avalanches for a fit (statistics.min_tail for the global set only), in
  // [2, 1e9]; 0: statistics.min_tail. Below kRecommendedTail the fit is flagged "small_tail".
  int global_min_tail = 0;
  int pdf_bins_per_decade = 5;  // log-binned PDFs (plots only), in [1, 100]
  // Temporal shapes of global avalanches.
  int shape_duration_classes = 4;            // log-spaced duration classes, in [1, 100]
  std::vector<double> shape_duration_edges;  // or explicit ascending edges (strain); empty: auto
  int shape_points = 21;       // samples of t = (s − S_b)/D in [0, 1], in [2, 10000]
  bool shape_collapse = true;  // also the scaling collapse ⟨P⟩/D̄^(γ−1)
  // Average spatial shape of local avalanches.
  Criterion spatial_shape_criterion = Criterion::kEnergyDrop;
  int spatial_shape_n_min = 8;              // size class, grains, >= 1
  int spatial_shape_n_max = 10;             // >= spatial_shape_n_min
  double spatial_shape_half_width_mm = 60;  // > 0
  int spatial_shape_bins = 24;              // per axis, in [1, 1000]
  // Density map of local avalanches.
  Criterion density_criterion = Criterion::kDisplacement;
  int density_nx = 24;                 // bins along x, in [1, 10000]
  int density_ny = 24;                 // bins along y, in [1, 10000]
  std::vector<double> density_extent;  // {x0, x1, y0, y1} mm; empty: bounding box of the tracks

  static std::vector<LocalCriterion> DefaultCriteria();  // the paper's experimental six
  // The whole config of a preset (everything but the criteria and global_min_tail as defaults).
  static AvalancheConfig Preset(AvalanchePreset preset);
  void Check() const;  // throws std::invalid_argument naming the field, value and bound
};

// Statistics of one quantity of one data set.
struct QuantityStats {
  std::string name;  // "size", "duration", "n_grains"
  std::string unit;  // e.g. "energy", "strain", "steps", "grains"
  bool discrete = false;
  std::vector<double> values;
  PowerLawFit fit;
  Cutoff cutoff;
  BinnedPdf pdf;
};
struct DataSetStats {
  std::string name;  // "global", "local_rotation", ...
  size_t avalanches = 0;
  std::vector<QuantityStats> quantities;
};

struct AvalancheAnalysis {
  AvalanchePreset preset = AvalanchePreset::kPaperExperiment;  // the config's
  GlobalSignal signal;
  std::string energy_column;  // what E summed ("" for an energy table)
  GlobalAvalancheResult global;
  std::vector<LocalAvalancheResult> local;        // per config criterion, in config order
  std::vector<std::vector<int>> local_in_global;  // per criterion, per global avalanche
  std::vector<DataSetStats> stats;                // "global", then "local_<criterion>"
  TemporalShapes temporal_shapes;
  bool have_local = false;
  SpatialShape spatial_shape;
  DensityMap density;
  double cycles = 0;
  std::string position_unit = "mm";
  bool non_affine_corrected = false;
  // Rotation avalanches that share a grain at a step with a displacement / energy-drop one
  // (empty when either criterion is not configured).
  std::vector<bool> rotation_overlaps_displacement, rotation_overlaps_energy_drop;
  std::vector<OverlapClass> rotation_overlap;  // ratios: displacement, energy_drop, either
};

// An energy table: strain (already the monotone coordinate; must increase), energy, optional
// reversal (0/1) and z columns. Errors name the file, row and column.
GlobalSignal GlobalSignalFromTable(const Table& energy);

// `fringe avalanches global`: detection and statistics of a signal.
AvalancheAnalysis AnalyzeSignal(const GlobalSignal& signal, const AvalancheConfig& config);

// `fringe avalanches --tracks ...`: everything.
AvalancheAnalysis AnalyzeRun(const Table& tracks,
                             const Table& contacts,
                             const Table& steps,
                             const AvalancheConfig& config);

// The columns AnalyzeRun reads from each table (so callers can read only those).
std::vector<std::string> TrackColumnsNeeded(const AvalancheConfig& config);

}  // namespace fringe

#endif  // FRINGE_AVALANCHE_ANALYSIS_H_
