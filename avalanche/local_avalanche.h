// Local avalanches (docs/physics.md, "Avalanches"; the paper's section "Measurement of the local
// avalanches"): a grain is active at a step when its change since its previous step passes a
// criterion's threshold; active grains in mutual contact at a step form clusters (connected
// components of the contact graph restricted to active grains); clusters at consecutive steps that
// share a grain join one avalanche. Both joins are one union-find over the active (step, grain)
// rows.
//
// Time: the d* columns of step j are changes from step j−1 to j, so activity at step j happened
// over the strain interval [γ_{j−1}, γ_j]; an avalanche active from step a to step b starts at
// γ_{a−1} and ends at γ_b (duration = γ_b − γ_{a−1}; γ_a at the first step of the table).
#ifndef FRINGE_AVALANCHE_LOCAL_AVALANCHE_H_
#define FRINGE_AVALANCHE_LOCAL_AVALANCHE_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "avalanche/global_avalanche.h"
#include "util/numeric_table.h"

namespace fringe {

enum class Criterion {
  kRotation,      // |Δθ| (column dtheta, rad; threshold in degrees, 8)
  kDisplacement,  // |non-affine displacement| (dna_mm, mm; 1.2)
  kEnergyDrop,    // −ΔG⁴ (dg4; 60)
  kEnergyRise,    // +ΔG⁴ (dg4; 60)
  kPressureDrop,  // −ΔG² of the per-grain sum (dg2_sum; 3)
  kPressureRise,  // +ΔG² (dg2_sum; 3)
};
std::string ToString(Criterion criterion);  // "rotation", "displacement", "energy_drop", ...
Criterion CriterionFromString(const std::string& name);
const std::vector<Criterion>& AllCriteria();  // the six, in the order above

// How a criterion's threshold is given (docs/avalanches.md, "Thresholds"): as a number in the
// scaled units (absolute: degrees, mm, G⁴, P², ...), or relative to the run's own values, so
// that it means the same on any run whatever the unit of G² or pressure.
enum class ThresholdMode {
  kAbsolute,  // threshold = LocalCriterion::threshold
  kMedian,    // threshold = median_factor × median of |sign · scale · value| over rows with one
  kQuantile,  // threshold = the `quantile`-quantile of sign · scale · value over rows with one
};
std::string ToString(ThresholdMode mode);  // "absolute", "median", "quantile"
ThresholdMode ThresholdModeFromString(const std::string& name);

// A grain is active when sign · scale · value > threshold, value = the row's `column` (a
// missing value is never active). The avalanche's total change sums sign · scale · value.
struct LocalCriterion {
  Criterion criterion = Criterion::kRotation;
  // tracks.csv column tested; "auto" (energy and pressure criteria only): the calibrated
  // column (denergy, dpressure) when the table has a value in it, else the G² one (dg4, dg2_sum).
  std::string column = "dtheta";
  double sign = 1.0;   // +1 (rise, or an absolute value) or −1 (drop)
  double scale = 1.0;  // multiplies the column (rotation: 180/π, degrees), > 0
  ThresholdMode threshold_mode = ThresholdMode::kAbsolute;
  double threshold = 8.0;      // kAbsolute: in scaled units, finite and >= 0
  double median_factor = 0.0;  // kMedian: k, finite and > 0
  double quantile = 0.0;       // kQuantile: q in [0, 1)

  void Check() const;  // throws std::invalid_argument naming the field, value and bound
};
// The paper's experimental thresholds on the columns of the table contract (docs/avalanches.md).
LocalCriterion DefaultLocalCriterion(Criterion criterion);

// The threshold a criterion resolves to on a run's values (one per tracks row, NaN = none).
struct ResolvedThreshold {
  double threshold = 0.0;  // in scaled units; the one DetectLocalAvalanches applies
  size_t values = 0;       // rows with a value, what a relative threshold was computed over
  bool clamped = false;    // a quantile below 0 was raised to 0 (a drop is never a rise)
  bool no_values = false;  // relative mode with no value at all: nothing can be active
};
ResolvedThreshold ResolveThreshold(const std::vector<double>& values,
                                   const LocalCriterion& criterion);

// The column "auto" stands for in `table` ("denergy"/"dg4" for the energy criteria,
// "dpressure"/"dg2_sum" for the pressure ones); any other column is returned as it is.
std::string ResolveColumn(const LocalCriterion& criterion, const Table& table);
// The candidates of "auto" for a criterion, calibrated first (empty for rotation/displacement).
std::vector<std::string> AutoColumns(Criterion criterion);

// The long per-grain table, indexed by step. Rows are in step order, then grain-id order.
// Positions are views (pointers to one value per row) into the tracks Table's columns, or into
// the struct's own storage: valid while that Table lives. Movable, not copyable.
struct GrainTracks {
  GrainTracks() = default;
  GrainTracks(GrainTracks&&) = default;
  GrainTracks& operator=(GrainTracks&&) = default;
  GrainTracks(const GrainTracks&) = delete;
  GrainTracks& operator=(const GrainTracks&) = delete;

  std::vector<int64_t> steps;       // distinct step numbers, ascending
  std::vector<size_t> step_begin;   // rows of steps[k]: [step_begin[k], step_begin[k+1])
  std::vector<double> step_strain;  // per distinct step: the strain coordinate
  std::vector<int32_t> grain;       // per row: grain id, ascending within a step
  const double* x_mm = nullptr;     // per row: position (NaN = unknown)
  const double* y_mm = nullptr;
  const double* x_na_mm = nullptr;  // per row: non-affine position
  const double* y_na_mm = nullptr;
  bool non_affine_corrected = false;  // false: x_na = x (the table had no affine columns)
  std::string position_unit = "mm";   // "px" when the table has no x_mm, y_mm
  std::vector<double> own_x_na, own_y_na, own_nan;  // storage behind the views when computed

  size_t rows() const { return grain.size(); }
  // Row of `grain_id` at distinct step index k, or -1.
  long RowOf(size_t k, int64_t grain_id) const;
};

// Reads tracks.csv (step, grain_id; x_mm, y_mm; x, y, dx_affine, dy_affine when present) and
// the strain of each step from steps.csv (step, strain_accumulated). Non-affine position:
// x_na_mm = x_mm − b_x · Σ dx_affine over the grain's steps so far (b_x = d x_mm / d x from a
// least-squares line over all rows; same for y). Without x_mm, positions stay in px; without
// the affine columns x_na = x. Throws naming the file, row and column for a missing step or
// grain id, rows out of order, a step of tracks.csv absent from steps.csv.
GrainTracks LoadGrainTracks(const Table& tracks, const Table& steps);

// Contacts per distinct step as pairs of rows of the same step. Wall contacts (grain_b = −1)
// are dropped: they join no cluster.
struct ContactGraph {
  std::vector<size_t> step_begin;  // pairs of step k: [step_begin[k], step_begin[k+1])
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
};
// contacts.csv: step, grain_a, grain_b. Throws naming the row for a grain or step that
// tracks.csv does not have at that step.
ContactGraph LoadContacts(const Table& contacts, const GrainTracks& tracks);

struct LocalAvalanche {
  int id = 0;                       // 0, 1, ... in order of start step (then of first row)
  int64_t start_step = 0;           // first step with an active grain
  int64_t end_step = 0;             // last step with an active grain
  double start_strain = 0;          // γ of the step before start_step
  double end_strain = 0;            // γ of end_step
  double duration = 0;              // end_strain − start_strain
  int n_steps = 0;                  // distinct steps spanned, end − start + 1
  int n_grains = 0;                 // distinct grains involved (N)
  int n_active = 0;                 // active (step, grain) rows
  double total_change = 0;          // Σ sign · scale · value over the active rows (E_i)
  double x_mm = 0, y_mm = 0;        // centroid of the active rows' positions
  double x_na_mm = 0, y_na_mm = 0;  // centroid of their non-affine positions
};

struct LocalAvalancheResult {
  LocalCriterion criterion;     // as configured, with the column resolved ("auto" replaced)
  ResolvedThreshold threshold;  // what was applied
  std::vector<LocalAvalanche> avalanches;
  std::vector<uint32_t> active_rows;      // tracks rows that were active, ascending
  std::vector<int32_t> active_avalanche;  // the avalanche of each of them

  // The avalanche of a tracks row, −1 when the row was not active.
  int AvalancheOf(size_t row) const;
};

// `values` is the criterion's column, one per tracks row; a relative threshold is resolved on
// them (ResolveThreshold).
LocalAvalancheResult DetectLocalAvalanches(const GrainTracks& tracks,
                                           const ContactGraph& contacts,
                                           const std::vector<double>& values,
                                           const LocalCriterion& criterion);

// For each global avalanche, the number of local avalanches whose strain interval overlaps
// (start_strain, end_strain) of the global one with positive length.
std::vector<int> CountLocalInGlobal(const std::vector<GlobalAvalanche>& global,
                                    const std::vector<LocalAvalanche>& local);

// For each avalanche of `a`, whether one of its active rows (a grain at a step) is also active
// in an avalanche of `b` (results of the same tracks table).
std::vector<bool> Overlaps(const LocalAvalancheResult& a, const LocalAvalancheResult& b);

// Of the avalanches of each size class (N grains in [lo, hi]; classes 1, 2, 3–4, 5–8, ...),
// the fraction that overlap each of the given flags.
struct OverlapClass {
  int n_lo = 0, n_hi = 0;
  int count = 0;
  std::vector<double> ratio;  // per flag set, in the order given
};
std::vector<OverlapClass> OverlapRatioBySize(const std::vector<LocalAvalanche>& avalanches,
                                             const std::vector<std::vector<bool>>& flags);

}  // namespace fringe

#endif  // FRINGE_AVALANCHE_LOCAL_AVALANCHE_H_
