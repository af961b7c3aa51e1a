#include "avalanche/analysis.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "util/option_util.h"

namespace fringe {
namespace {

QuantityStats Quantity(const std::string& name,
                       const std::string& unit,
                       bool discrete,
                       std::vector<double> values,
                       const PowerLawOptions& statistics,
                       const AvalancheConfig& config) {
  QuantityStats q;
  q.name = name;
  q.unit = unit;
  q.discrete = discrete;
  q.values = std::move(values);
  q.fit = FitPowerLaw(q.values, discrete, statistics);
  if (q.fit.ok && q.fit.n_tail < static_cast<size_t>(kRecommendedTail)) {
    q.fit.flags.push_back("small_tail");  // a number, but from fewer points than advised
  }
  q.cutoff = CutoffE0(q.values);
  q.pdf = LogBinnedPdf(q.values, discrete, config.pdf_bins_per_decade);
  return q;
}

DataSetStats GlobalStats(const GlobalAvalancheResult& global, const AvalancheConfig& config) {
  DataSetStats d;
  d.name = "global";
  d.avalanches = global.avalanches.size();
  std::vector<double> size, duration;
  for (const GlobalAvalanche& a : global.avalanches) {
    size.push_back(a.size);
    duration.push_back(a.duration);
  }
  PowerLawOptions statistics = config.statistics;
  if (config.global_min_tail > 0) statistics.min_tail = config.global_min_tail;
  d.quantities.push_back(Quantity("size", "energy", false, size, statistics, config));
  d.quantities.push_back(Quantity("duration", "strain", false, duration, statistics, config));
  return d;
}

int Step(const Table& table, const std::vector<double>& column, size_t r, const char* name) {
  const double v = column[r];
  if (std::isnan(v) || v != std::floor(v)) {
    throw std::runtime_error(table.Where(r, name) + ": " +
                             (std::isnan(v) ? std::string("the value is missing")
                                            : FormatValue(v) + " is not an integer"));
  }
  return static_cast<int>(v);
}

}  // namespace

std::string ToString(AvalanchePreset preset) {
  switch (preset) {
    case AvalanchePreset::kFringe:
      return "fringe";
    case AvalanchePreset::kPaperExperiment:
      return "paper_experiment";
    case AvalanchePreset::kPaperSimulation:
      return "paper_simulation";
  }
  return "?";
}

AvalanchePreset AvalanchePresetFromString(const std::string& name) {
  for (AvalanchePreset p : {AvalanchePreset::kFringe, AvalanchePreset::kPaperExperiment,
                            AvalanchePreset::kPaperSimulation}) {
    if (ToString(p) == name) return p;
  }
  throw std::invalid_argument("unknown preset '" + name +
                              "' (known: fringe, paper_experiment, paper_simulation)");
}

namespace {

// Fringe's relative thresholds (docs/avalanches.md, "The fringe preset", measured on the
// README's sample and on a 120-grain run): rotation and displacement k × the run's median
// |change| with k = 8 (1.4 % and 2.1 % of the sample's rows active; the tail over the median is
// alike on both runs); energy and pressure, whose tail over the median differs 20× between the
// two runs (it depends on how many grains are unloaded), the 0.97-quantile (3 % of the rows).
constexpr double kFringeMedianFactor = 8.0;
constexpr double kFringeQuantile = 0.97;
// The fewest global avalanches the fringe preset fits (docs/avalanches.md, "The global set"):
// the sample's 81 steps give 10 after the reversal and censoring cuts; such a fit is flagged
// "small_tail".
constexpr int kFringeGlobalMinTail = 10;
constexpr double kSimulationEnergyDrop = 4e-5;
constexpr double kSimulationDisplacementMm = 0.5;

LocalCriterion FringeCriterion(Criterion criterion) {
  LocalCriterion c = DefaultLocalCriterion(criterion);  // column, sign, scale
  if (AutoColumns(criterion).empty()) {                 // rotation, displacement
    c.threshold_mode = ThresholdMode::kMedian;
    c.median_factor = kFringeMedianFactor;
  } else {
    c.column = "auto";
    c.threshold_mode = ThresholdMode::kQuantile;
    c.quantile = kFringeQuantile;
  }
  return c;
}

bool PresetEnables(AvalanchePreset preset, Criterion criterion) {
  if (preset != AvalanchePreset::kPaperSimulation) return true;
  return criterion == Criterion::kRotation || criterion == Criterion::kDisplacement ||
         criterion == Criterion::kEnergyDrop;
}

}  // namespace

LocalCriterion PresetCriterion(AvalanchePreset preset, Criterion criterion) {
  switch (preset) {
    case AvalanchePreset::kPaperExperiment:
      return DefaultLocalCriterion(criterion);
    case AvalanchePreset::kFringe:
      return FringeCriterion(criterion);
    case AvalanchePreset::kPaperSimulation:
      break;
  }
  LocalCriterion c = DefaultLocalCriterion(criterion);
  switch (criterion) {
    case Criterion::kRotation:
      return c;  // 8°, as in the experiments
    case Criterion::kDisplacement:
      c.threshold = kSimulationDisplacementMm;
      return c;
    case Criterion::kEnergyDrop:
      c.column = "denergy";
      c.threshold = kSimulationEnergyDrop;
      return c;
    default:
      return FringeCriterion(criterion);  // off in the preset; these numbers if enabled
  }
}

AvalancheConfig AvalancheConfig::Preset(AvalanchePreset preset) {
  AvalancheConfig c;
  c.preset = preset;
  c.criteria.clear();
  for (Criterion k : AllCriteria()) {
    if (PresetEnables(preset, k)) c.criteria.push_back(PresetCriterion(preset, k));
  }
  if (preset == AvalanchePreset::kFringe) c.global_min_tail = kFringeGlobalMinTail;
  return c;
}

std::vector<LocalCriterion> AvalancheConfig::DefaultCriteria() {
  std::vector<LocalCriterion> all;
  for (Criterion c : AllCriteria()) all.push_back(DefaultLocalCriterion(c));
  return all;
}

void AvalancheConfig::Check() const {
  const char* type = "AvalancheConfig";
  global.Check();
  statistics.Check();
  std::set<Criterion> seen;
  for (const LocalCriterion& c : criteria) {
    c.Check();
    if (!seen.insert(c.criterion).second) {
      ThrowOptionError(type, "criteria", ToString(c.criterion), "each criterion at most once");
    }
  }
  if (global_min_tail != 0 && (global_min_tail < 2 || global_min_tail > 1000000000)) {
    ThrowOptionError(type, "global_min_tail", FormatValue(global_min_tail),
                     "0 (statistics.min_tail) or in [2, 1e9]");
  }
  if (pdf_bins_per_decade < 1 || pdf_bins_per_decade > 100) {
    ThrowOptionError(type, "pdf_bins_per_decade", FormatValue(pdf_bins_per_decade), "in [1, 100]");
  }
  if (shape_duration_classes < 1 || shape_duration_classes > 100) {
    ThrowOptionError(type, "shape_duration_classes", FormatValue(shape_duration_classes),
                     "in [1, 100]");
  }
  for (size_t i = 0; i < shape_duration_edges.size(); ++i) {
    if (!(shape_duration_edges[i] >= 0) ||
        (i > 0 && !(shape_duration_edges[i] > shape_duration_edges[i - 1]))) {
      ThrowOptionError(type, "shape_duration_edges", FormatValue(shape_duration_edges[i]),
                       ">= 0 and ascending");
    }
  }
  if (shape_duration_edges.size() == 1) {
    ThrowOptionError(type, "shape_duration_edges", "1 value", "empty or at least 2 edges");
  }
  if (shape_points < 2 || shape_points > 10000) {
    ThrowOptionError(type, "shape_points", FormatValue(shape_points), "in [2, 10000]");
  }
  if (spatial_shape_n_min < 1) {
    ThrowOptionError(type, "spatial_shape_n_min", FormatValue(spatial_shape_n_min), ">= 1");
  }
  if (spatial_shape_n_max < spatial_shape_n_min) {
    ThrowOptionError(type, "spatial_shape_n_max", FormatValue(spatial_shape_n_max),
                     ">= spatial_shape_n_min (" + FormatValue(spatial_shape_n_min) + ")");
  }
  if (!(spatial_shape_half_width_mm > 0) || !std::isfinite(spatial_shape_half_width_mm)) {
    ThrowOptionError(type, "spatial_shape_half_width_mm", FormatValue(spatial_shape_half_width_mm),
                     "> 0");
  }
  if (spatial_shape_bins < 1 || spatial_shape_bins > 1000) {
    ThrowOptionError(type, "spatial_shape_bins", FormatValue(spatial_shape_bins), "in [1, 1000]");
  }
  if (density_nx < 1 || density_nx > 10000) {
    ThrowOptionError(type, "density_nx", FormatValue(density_nx), "in [1, 10000]");
  }
  if (density_ny < 1 || density_ny > 10000) {
    ThrowOptionError(type, "density_ny", FormatValue(density_ny), "in [1, 10000]");
  }
  if (!density_extent.empty() &&
      (density_extent.size() != 4 || !(density_extent[1] > density_extent[0]) ||
       !(density_extent[3] > density_extent[2]))) {
    ThrowOptionError(type, "density_extent", std::to_string(density_extent.size()) + " values",
                     "[x0, x1, y0, y1] with x0 < x1 and y0 < y1, or empty");
  }
}

GlobalSignal GlobalSignalFromTable(const Table& energy) {
  GlobalSignal s;
  s.source = energy.source();
  s.strain = energy.Column("strain");
  s.energy = energy.Column("energy");
  if (energy.Has("reversal")) {
    const std::vector<double>& rev = energy.Column("reversal");
    s.reversal.resize(rev.size());
    for (size_t r = 0; r < rev.size(); ++r) {
      if (std::isnan(rev[r])) {
        s.reversal[r] = 0;
      } else if (rev[r] == 0.0 || rev[r] == 1.0) {
        s.reversal[r] = static_cast<int>(rev[r]);
      } else {
        throw std::runtime_error(energy.Where(r, "reversal") + ": " + FormatValue(rev[r]) +
                                 " must be 0 or 1");
      }
    }
  }
  if (energy.Has("z")) s.z = energy.Column("z");
  for (size_t r = 0; r < energy.rows(); ++r) {
    if (std::isnan(s.strain[r])) {
      throw std::runtime_error(energy.Where(r, "strain") + ": the value is missing");
    }
    if (std::isnan(s.energy[r])) {
      throw std::runtime_error(energy.Where(r, "energy") + ": the value is missing");
    }
    if (r > 0 && !(s.strain[r] > s.strain[r - 1])) {
      throw std::runtime_error(energy.Where(r, "strain") + ": " + FormatValue(s.strain[r]) +
                               " does not exceed the previous row's " +
                               FormatValue(s.strain[r - 1]) +
                               ": the strain must be the monotone (accumulated) coordinate");
    }
  }
  return s;
}

AvalancheAnalysis AnalyzeSignal(const GlobalSignal& signal, const AvalancheConfig& config) {
  config.Check();
  AvalancheAnalysis a;
  a.preset = config.preset;
  a.signal = signal;
  a.global = DetectGlobalAvalanches(signal, config.global);
  a.stats.push_back(GlobalStats(a.global, config));
  a.temporal_shapes = AverageTemporalShapes(signal.strain, a.global, config.shape_duration_edges,
                                            config.shape_duration_classes, config.shape_points,
                                            config.shape_collapse);
  return a;
}

std::vector<std::string> TrackColumnsNeeded(const AvalancheConfig& config) {
  std::vector<std::string> cols = {"step", "grain_id",  "x",         "y",      "x_mm",
                                   "y_mm", "dx_affine", "dy_affine", "energy", "g4"};
  if (!config.energy_column.empty()) cols.push_back(config.energy_column);
  for (const LocalCriterion& c : config.criteria) {
    if (c.column == "auto") {
      for (const std::string& a : AutoColumns(c.criterion)) cols.push_back(a);
    } else {
      cols.push_back(c.column);
    }
  }
  return cols;
}

AvalancheAnalysis AnalyzeRun(const Table& tracks,
                             const Table& contacts,
                             const Table& steps,
                             const AvalancheConfig& config) {
  config.Check();
  if (tracks.rows() == 0) throw std::runtime_error(tracks.source() + ": no data rows");
  AvalancheAnalysis a;
  a.preset = config.preset;
  a.have_local = true;
  const GrainTracks grains = LoadGrainTracks(tracks, steps);
  a.position_unit = grains.position_unit;
  a.non_affine_corrected = grains.non_affine_corrected;
  const ContactGraph graph = LoadContacts(contacts, grains);

  // E per step.
  std::string column = config.energy_column;
  if (column.empty()) column = tracks.HasValues("energy") ? "energy" : "g4";
  a.energy_column = column;
  const std::vector<double>& e = tracks.Column(column);
  GlobalSignal& s = a.signal;
  s.source = tracks.source() + " + " + steps.source();
  s.strain = grains.step_strain;
  s.energy.assign(grains.steps.size(), 0.0);
  for (size_t k = 0; k < grains.steps.size(); ++k) {
    int values = 0;
    for (size_t r = grains.step_begin[k]; r < grains.step_begin[k + 1]; ++r) {
      if (std::isnan(e[r])) continue;
      s.energy[k] += e[r];
      ++values;
    }
    if (values == 0) {
      throw std::runtime_error(tracks.source() + ": step " + std::to_string(grains.steps[k]) +
                               " has no value in column '" + column +
                               "' (the global energy needs one per step)");
    }
  }
  // Reversal and Z per step from steps.csv.
  {
    const std::vector<double>& step = steps.Column("step");
    std::vector<std::pair<int64_t, size_t>> row_of;
    for (size_t r = 0; r < steps.rows(); ++r) row_of.emplace_back(Step(steps, step, r, "step"), r);
    std::sort(row_of.begin(), row_of.end());
    const bool have_rev = steps.Has("reversal"), have_z = steps.Has("z");
    const std::vector<double>* rev = have_rev ? &steps.Column("reversal") : nullptr;
    const std::vector<double>* z = have_z ? &steps.Column("z") : nullptr;
    if (have_rev) s.reversal.assign(grains.steps.size(), 0);
    if (have_z) s.z.assign(grains.steps.size(), 0.0);
    for (size_t k = 0; k < grains.steps.size(); ++k) {
      const auto it = std::lower_bound(row_of.begin(), row_of.end(),
                                       std::make_pair(grains.steps[k], size_t{0}));
      const size_t r = it->second;  // LoadGrainTracks checked the step exists
      if (have_rev) {
        const double v = (*rev)[r];
        if (!std::isnan(v) && v != 0.0 && v != 1.0) {
          throw std::runtime_error(steps.Where(r, "reversal") + ": " + FormatValue(v) +
                                   " must be 0 or 1");
        }
        s.reversal[k] = v == 1.0 ? 1 : 0;
      }
      if (have_z) s.z[k] = (*z)[r];
    }
    if (steps.Has("strain")) {  // the signed strain, for the number of shear cycles
      std::vector<double> signed_strain;
      const std::vector<double>& st = steps.Column("strain");
      for (const auto& [step_number, r] : row_of) {
        if (!std::isnan(st[r])) signed_strain.push_back(st[r]);
      }
      a.cycles = CountCycles(signed_strain);
    }
  }
  a.global = DetectGlobalAvalanches(s, config.global);
  a.stats.push_back(GlobalStats(a.global, config));
  a.temporal_shapes = AverageTemporalShapes(s.strain, a.global, config.shape_duration_edges,
                                            config.shape_duration_classes, config.shape_points,
                                            config.shape_collapse);

  // Local avalanches.
  const LocalAvalancheResult* rotation = nullptr;
  const LocalAvalancheResult* displacement = nullptr;
  const LocalAvalancheResult* energy_drop = nullptr;
  a.local.reserve(config.criteria.size());
  for (const LocalCriterion& c : config.criteria) {
    LocalCriterion resolved = c;
    resolved.column = ResolveColumn(c, tracks);
    a.local.push_back(
        DetectLocalAvalanches(grains, graph, tracks.Column(resolved.column), resolved));
  }
  for (const LocalAvalancheResult& l : a.local) {
    if (l.criterion.criterion == Criterion::kRotation) rotation = &l;
    if (l.criterion.criterion == Criterion::kDisplacement) displacement = &l;
    if (l.criterion.criterion == Criterion::kEnergyDrop) energy_drop = &l;
    a.local_in_global.push_back(CountLocalInGlobal(a.global.avalanches, l.avalanches));
    DataSetStats d;
    d.name = "local_" + ToString(l.criterion.criterion);
    d.avalanches = l.avalanches.size();
    std::vector<double> size, duration, n_grains;
    for (const LocalAvalanche& la : l.avalanches) {
      size.push_back(la.total_change);
      duration.push_back(la.n_steps);
      n_grains.push_back(la.n_grains);
    }
    const std::string unit =
        l.criterion.criterion == Criterion::kRotation ? "degrees" : l.criterion.column;
    d.quantities.push_back(Quantity("size", unit, false, size, config.statistics, config));
    d.quantities.push_back(
        Quantity("duration", "steps", true, duration, config.statistics, config));
    d.quantities.push_back(
        Quantity("n_grains", "grains", true, n_grains, config.statistics, config));
    a.stats.push_back(std::move(d));
  }
  if (rotation && displacement && energy_drop) {
    a.rotation_overlaps_displacement = Overlaps(*rotation, *displacement);
    a.rotation_overlaps_energy_drop = Overlaps(*rotation, *energy_drop);
    std::vector<bool> either(a.rotation_overlaps_displacement.size());
    for (size_t i = 0; i < either.size(); ++i) {
      either[i] = a.rotation_overlaps_displacement[i] || a.rotation_overlaps_energy_drop[i];
    }
    a.rotation_overlap = OverlapRatioBySize(
        rotation->avalanches,
        {a.rotation_overlaps_displacement, a.rotation_overlaps_energy_drop, either});
  }
  for (const LocalAvalancheResult& l : a.local) {
    if (l.criterion.criterion == config.spatial_shape_criterion) {
      a.spatial_shape =
          AverageSpatialShape(grains, l, config.spatial_shape_n_min, config.spatial_shape_n_max,
                              config.spatial_shape_half_width_mm, config.spatial_shape_bins);
    }
    if (l.criterion.criterion == config.density_criterion) {
      a.density = AvalancheDensityMap(grains, l.avalanches, config.density_nx, config.density_ny,
                                      a.cycles, config.density_extent);
    }
  }
  return a;
}

}  // namespace fringe
