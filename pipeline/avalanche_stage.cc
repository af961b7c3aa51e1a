#include "pipeline/avalanche_stage.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>

#include "avalanche/config_json.h"
#include "pipeline/html_report.h"
#include "pipeline/plot.h"
#include "util/atomic_file.h"
#include "util/json_reader.h"
#include "util/numeric_table.h"
#include "util/option_util.h"

namespace fringe {
namespace {

using nlohmann::json;

// ---------------------------------------------------------------------------------------------

json Number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json ConfigToJson(const AvalancheCommandConfig& c) {
  json j = AvalancheConfigToJson(c.analysis);
  j["plots"] = c.plots;
  j["max_table_rows"] = c.max_table_rows;
  return j;
}

// `preset_flag` (--preset) replaces the file's "preset"; the file's other keys override the
// preset's numbers either way.
AvalancheCommandConfig ConfigFromJson(
    const json& j,
    const std::string& source,
    const std::optional<std::string>& preset_flag = std::nullopt) {
  JsonObjectReader r(j, "", source);
  AvalancheCommandConfig c;
  c.analysis = ReadAvalancheConfig(r, preset_flag);
  AvalancheConfig& a = c.analysis;
  c.plots = r.Choice("plots", c.plots, {"png", "svg", "none"});
  c.max_table_rows =
      r.Integer("max_table_rows", c.max_table_rows, 1, std::numeric_limits<int>::max());
  r.Finish();
  try {
    a.Check();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(source + ": " + e.what());
  }
  return c;
}

// ---------------------------------------------------------------------------------------------
// Output tables and stats.json.

std::string Csv(double v) {
  if (!std::isfinite(v)) return "";
  char b[32];
  std::snprintf(b, sizeof(b), "%.10g", v);
  return b;
}

std::string GlobalCsv(const AvalancheAnalysis& a) {
  std::string out = "id,start_strain,end_strain,duration,size,peak_power,depinning_energy,z_start";
  for (const LocalAvalancheResult& l : a.local)
    out += ",n_local_" + ToString(l.criterion.criterion);
  out += "\n";
  for (size_t i = 0; i < a.global.avalanches.size(); ++i) {
    const GlobalAvalanche& g = a.global.avalanches[i];
    out += std::to_string(g.id) + "," + Csv(g.start_strain) + "," + Csv(g.end_strain) + "," +
           Csv(g.duration) + "," + Csv(g.size) + "," + Csv(g.peak_power) + "," +
           Csv(g.depinning_energy) + "," + Csv(g.z_start);
    for (const std::vector<int>& counts : a.local_in_global) out += "," + std::to_string(counts[i]);
    out += "\n";
  }
  return out;
}

std::string LocalCsv(const AvalancheAnalysis& a, const LocalAvalancheResult& l) {
  const bool rotation =
      l.criterion.criterion == Criterion::kRotation && !a.rotation_overlaps_displacement.empty();
  std::string out =
      "id,start_step,end_step,start_strain,end_strain,duration,n_steps,n_grains,n_active,"
      "total_change,x_mm,y_mm,x_na_mm,y_na_mm";
  if (rotation) out += ",overlaps_displacement,overlaps_energy_drop";
  out += "\n";
  for (size_t i = 0; i < l.avalanches.size(); ++i) {
    const LocalAvalanche& v = l.avalanches[i];
    out += std::to_string(v.id) + "," + std::to_string(v.start_step) + "," +
           std::to_string(v.end_step) + "," + Csv(v.start_strain) + "," + Csv(v.end_strain) + "," +
           Csv(v.duration) + "," + std::to_string(v.n_steps) + "," + std::to_string(v.n_grains) +
           "," + std::to_string(v.n_active) + "," + Csv(v.total_change) + "," + Csv(v.x_mm) + "," +
           Csv(v.y_mm) + "," + Csv(v.x_na_mm) + "," + Csv(v.y_na_mm);
    if (rotation) {
      out += std::string(",") + (a.rotation_overlaps_displacement[i] ? "1" : "0") + "," +
             (a.rotation_overlaps_energy_drop[i] ? "1" : "0");
    }
    out += "\n";
  }
  return out;
}

json QuantityJson(const QuantityStats& q) {
  const PowerLawFit& f = q.fit;
  json j = {{"n", f.n},
            {"unit", q.unit},
            {"discrete", q.discrete},
            {"n_dropped", f.n_dropped},
            {"n_tail", f.ok ? json(f.n_tail) : json(nullptr)},
            {"xmin", f.ok ? Number(f.xmin) : json(nullptr)},
            {"exponent", f.ok ? Number(f.exponent) : json(nullptr)},
            {"exponent_se", f.ok ? Number(f.exponent_se) : json(nullptr)},
            {"exponent_ci95",
             std::isfinite(f.ci95_lo) ? json::array({f.ci95_lo, f.ci95_hi}) : json(nullptr)},
            {"bootstrap_used", f.bootstrap_used},
            {"ks_distance", f.ok ? Number(f.ks_distance) : json(nullptr)},
            {"gof_p", Number(f.gof_p)},
            {"gof_used", f.gof_used},
            {"cutoff_E0", q.cutoff.ok ? json(q.cutoff.e0) : json(nullptr)}};
  json flags = f.flags;
  if (!q.cutoff.ok) flags.push_back("cutoff_" + q.cutoff.flag);
  j["flags"] = flags;
  json comparisons = json::object();
  for (const PowerLawComparison& c : f.comparisons) {
    json params = json::object();
    for (size_t i = 0; i < c.parameters.size(); ++i) {
      params[c.parameter_names[i]] = Number(c.parameters[i]);
    }
    json cj = {{"log_likelihood_ratio", Number(c.log_likelihood_ratio)},
               {"normalized_ratio", Number(c.normalized_ratio)},
               {"p", Number(c.p)},
               {"parameters", params},
               {"flags", c.flags}};
    if (c.nested) cj["p_nested"] = Number(c.p_nested);
    comparisons[c.alternative] = cj;
  }
  j["comparisons"] = comparisons;
  return j;
}

// How a criterion's threshold was given and what it resolved to on this run.
json CriterionJson(const LocalAvalancheResult& l) {
  const LocalCriterion& c = l.criterion;
  json j = {{"column", c.column},
            {"sign", c.sign},
            {"scale", c.scale},
            {"threshold_mode", ToString(c.threshold_mode)},
            {ThresholdKey(c.threshold_mode), ThresholdParameter(c)},
            {"threshold", Number(l.threshold.threshold)},
            {"values", l.threshold.values}};
  json flags = json::array();
  if (l.threshold.no_values) flags.push_back("no_values");
  if (l.threshold.clamped) flags.push_back("quantile_below_zero_clamped");
  j["flags"] = flags;
  return j;
}

// "1.82 (8 x median)" for the report.
std::string ThresholdRule(const LocalAvalancheResult& l) {
  const LocalCriterion& c = l.criterion;
  char b[96];
  switch (c.threshold_mode) {
    case ThresholdMode::kMedian:
      std::snprintf(b, sizeof(b), "%.4g (%g x median)", l.threshold.threshold, c.median_factor);
      break;
    case ThresholdMode::kQuantile:
      std::snprintf(b, sizeof(b), "%.4g (quantile %g)", l.threshold.threshold, c.quantile);
      break;
    case ThresholdMode::kAbsolute:
      std::snprintf(b, sizeof(b), "%.4g (absolute)", l.threshold.threshold);
      break;
  }
  return b;
}

const LocalAvalancheResult* LocalOf(const AvalancheAnalysis& a, const std::string& set) {
  for (const LocalAvalancheResult& l : a.local) {
    if ("local_" + ToString(l.criterion.criterion) == set) return &l;
  }
  return nullptr;
}

json StatsJson(const AvalancheAnalysis& a, const json& inputs) {
  json j = {{"schema", "fringe.avalanche_stats/1"}, {"inputs", inputs}};
  j["detection"] = {{"preset", ToString(a.preset)},
                    {"threshold", a.global.threshold},
                    {"energy_column", a.energy_column},
                    {"global_avalanches", a.global.avalanches.size()},
                    {"excluded_reversal", a.global.excluded_reversal},
                    {"censored", a.global.censored}};
  if (a.have_local) {
    j["detection"]["cycles"] = a.cycles;
    j["detection"]["position_unit"] = a.position_unit;
    j["detection"]["non_affine_corrected"] = a.non_affine_corrected;
  }
  for (const DataSetStats& d : a.stats) {
    json ds = {{"avalanches", d.avalanches}};
    if (const LocalAvalancheResult* l = LocalOf(a, d.name)) ds["criterion"] = CriterionJson(*l);
    for (const QuantityStats& q : d.quantities) ds[q.name] = QuantityJson(q);
    j[d.name] = ds;
  }
  // Local avalanches per global one.
  if (!a.local_in_global.empty()) {
    json per = json::object();
    for (size_t k = 0; k < a.local.size(); ++k) {
      const std::vector<int>& c = a.local_in_global[k];
      double mean = 0;
      for (int v : c) mean += v;
      per[ToString(a.local[k].criterion.criterion)] =
          c.empty() ? json(nullptr) : json(mean / static_cast<double>(c.size()));
    }
    j["local_per_global_mean"] = per;
  }
  if (!a.rotation_overlap.empty()) {
    json rows = json::array();
    for (const OverlapClass& c : a.rotation_overlap) {
      rows.push_back({{"n_grains", {c.n_lo, c.n_hi}},
                      {"count", c.count},
                      {"displacement", c.ratio[0]},
                      {"energy_drop", c.ratio[1]},
                      {"either", c.ratio[2]}});
    }
    j["rotation_overlap_by_size"] = rows;
  }
  json shapes = json::array();
  for (const TemporalShape& s : a.temporal_shapes.classes) {
    json sj = {{"duration", {s.d_lo, s.d_hi}},
               {"mean_duration", s.mean_duration},
               {"count", s.count},
               {"t", s.t},
               {"mean", s.mean},
               {"sd", s.sd}};
    if (!s.collapsed.empty()) sj["collapsed"] = s.collapsed;
    shapes.push_back(sj);
  }
  j["temporal_shapes"] = {{"classes", shapes},
                          {"collapse_gamma", Number(a.temporal_shapes.gamma)},
                          {"flags", a.temporal_shapes.flags}};
  if (a.have_local) {
    const SpatialShape& s = a.spatial_shape;
    j["spatial_shape"] = {{"n_grains", {s.n_min, s.n_max}},
                          {"avalanches", s.count},
                          {"bins", s.bins},
                          {"half_width_mm", s.half_width},
                          {"density_per_mm2", s.density}};
    const DensityMap& m = a.density;
    j["density_map"] = {{"nx", m.nx},
                        {"ny", m.ny},
                        {"extent", {m.x0, m.x1, m.y0, m.y1}},
                        {"cycles", m.cycles},
                        {"avalanches", m.counted},
                        {"per_area_per_cycle", m.density},
                        {"flags", m.flags}};
  }
  return j;
}

// ---------------------------------------------------------------------------------------------
// Plots.

void EnergyPowerPlot(const AvalancheAnalysis& a, plot::Figure* f) {
  f->title = "Global energy and power";
  f->width = 1400;
  f->height = 800;
  const GlobalSignal& s = a.signal;
  // Shade every other shear direction, from one reversal to the next.
  std::vector<plot::Span> spans;
  if (!s.reversal.empty()) {
    std::vector<double> edges = {s.strain.front()};
    for (size_t i = 0; i < s.reversal.size(); ++i) {
      if (s.reversal[i]) edges.push_back(s.strain[i > 0 ? i - 1 : 0]);
    }
    edges.push_back(s.strain.back());
    for (size_t i = 1; i + 1 < edges.size(); i += 2) spans.push_back({edges[i], edges[i + 1]});
  }
  plot::Panel& e = f->AddPanel();
  e.x_label = "strain (accumulated)";
  e.y_label = "E";
  e.spans = spans;
  e.AddLine(s.strain, s.energy, "stored energy E").line_width = 1.0;
  plot::Panel& p = f->AddPanel();
  p.x_label = "strain (accumulated)";
  p.y_label = "P = -dE/dstrain";
  p.spans = spans;
  p.AddLine(s.strain, a.global.power, "P").line_width = 1.0;
  plot::Series& th = p.AddLine({s.strain.front(), s.strain.back()},
                               {a.global.threshold, a.global.threshold}, "threshold");
  th.dashed = true;
  th.color = plot::Black();
  std::vector<double> px, py;
  for (const GlobalAvalanche& g : a.global.avalanches) {
    px.push_back(0.5 * (g.start_strain + g.end_strain));
    py.push_back(g.peak_power);
  }
  plot::Series& m = p.AddMarkers(px, py, "avalanches (peak)");
  m.marker = plot::Marker::kTriangle;
  m.marker_size = 3.5;
  m.color = plot::PaletteColor(3);
}

void PdfPanel(const QuantityStats& q, const std::string& title, plot::Panel* p) {
  p->title = title;
  p->x_label = q.name + " (" + q.unit + ")";
  p->y_label = "PDF";
  p->x_scale = p->y_scale = plot::Scale::kLog10;
  plot::Series& d = p->AddMarkers(q.pdf.x, q.pdf.density, "data (log bins)");
  d.y_error = q.pdf.error;
  d.marker_size = 3.5;
  if (q.fit.ok && !q.pdf.x.empty()) {
    std::vector<double> x, y;
    const double hi = q.pdf.x.back() * 1.5;
    for (int i = 0; i <= 60; ++i) {
      const double v = q.fit.xmin * std::pow(hi / q.fit.xmin, i / 60.0);
      x.push_back(v);
      y.push_back(PowerLawDensity(q.fit, v));
    }
    char label[96];
    std::snprintf(label, sizeof(label), "MLE alpha = %.3f +- %.3f", q.fit.exponent,
                  q.fit.exponent_se);
    plot::Series& l = p->AddLine(x, y, label);
    l.color = plot::PaletteColor(3);
    l.line_width = 2.0;
    p->vlines.push_back({q.fit.xmin});
  } else if (!q.fit.flags.empty()) {
    p->title += " [" + q.fit.flags[0] + "]";
  }
}

void PdfPlot(const std::vector<const DataSetStats*>& sets, plot::Figure* f) {
  size_t cols = 1;
  for (const DataSetStats* d : sets) cols = std::max(cols, d->quantities.size());
  f->columns = static_cast<int>(cols);
  f->width = 520 * static_cast<int>(cols);
  f->height = 380 * static_cast<int>(sets.size()) + 40;
  f->title = "Avalanche PDFs with power-law MLE fits (dashed: x_min)";
  for (const DataSetStats* d : sets) {
    for (size_t i = 0; i < cols; ++i) {
      plot::Panel& p = f->AddPanel();
      if (i < d->quantities.size()) PdfPanel(d->quantities[i], d->name, &p);
    }
  }
}

void ShapesPlot(const AvalancheAnalysis& a, plot::Figure* f) {
  f->title = "Average avalanche shapes";
  f->columns = a.have_local ? 3 : 2;
  f->width = 520 * f->columns;
  f->height = 480;
  plot::Panel& t = f->AddPanel();
  t.title = "global, by duration class";
  t.x_label = "(s - S_b) / D";
  t.y_label = "P / max P";
  t.y_range = std::make_pair(0.0, 1.05);
  plot::Panel& c = f->AddPanel();
  c.title = "scaling collapse";
  c.x_label = "(s - S_b) / D";
  c.y_label = "<P> / D^(gamma-1)";
  int i = 0;
  for (const TemporalShape& s : a.temporal_shapes.classes) {
    char label[96];
    std::snprintf(label, sizeof(label), "D in [%.3g, %.3g), n = %d", s.d_lo, s.d_hi, s.count);
    std::vector<double> lo(s.mean.size()), hi(s.mean.size());
    for (size_t k = 0; k < s.mean.size(); ++k) {
      lo[k] = s.mean[k] - s.sd[k];
      hi[k] = s.mean[k] + s.sd[k];
    }
    t.bands.push_back({s.t, lo, hi, plot::PaletteColor(i), 0.12, ""});
    plot::Series& line = t.AddLine(s.t, s.mean, label);
    line.color = plot::PaletteColor(i);
    line.line_width = 2.0;
    if (!s.collapsed.empty()) {
      plot::Series& cl = c.AddLine(s.t, s.collapsed, label);
      cl.color = plot::PaletteColor(i);
      cl.line_width = 2.0;
    }
    ++i;
  }
  if (std::isfinite(a.temporal_shapes.gamma)) {
    char title[64];
    std::snprintf(title, sizeof(title), "scaling collapse, gamma = %.3f", a.temporal_shapes.gamma);
    c.title = title;
  }
  if (a.have_local) {
    const SpatialShape& s = a.spatial_shape;
    plot::Panel& m = f->AddPanel();
    char title[96];
    std::snprintf(title, sizeof(title), "spatial shape, N in [%d, %d], %d avalanches", s.n_min,
                  s.n_max, s.count);
    m.title = title;
    m.x_label = "x - X (mm)";
    m.y_label = "y - Y (mm)";
    m.equal_aspect = true;
    m.heat_map =
        plot::HeatMap{s.bins,       s.bins,    -s.half_width,   s.half_width, -s.half_width,
                      s.half_width, s.density, "grains / mm^2", std::nullopt, std::nullopt};
  }
}

void DensityPlot(const AvalancheAnalysis& a, const std::string& criterion, plot::Figure* f) {
  const DensityMap& m = a.density;
  f->title = "Avalanche density (" + criterion + "), non-affine positions";
  f->width = 1000;
  f->height = 800;
  plot::Panel& p = f->AddPanel();
  p.x_label = "x_na (" + a.position_unit + ")";
  p.y_label = "y_na (" + a.position_unit + ")";
  p.equal_aspect = true;
  p.heat_map = plot::HeatMap{
      m.nx,
      m.ny,
      m.x0,
      m.x1,
      m.y0,
      m.y1,
      m.density,
      m.cycles > 0 ? "per " + a.position_unit + "^2 per cycle" : "per " + a.position_unit + "^2",
      std::nullopt,
      std::nullopt};
}

struct Output {
  std::string name;
  std::string bytes;                   // text files
  std::optional<plot::Figure> figure;  // plots
};

// Renders every figure first, then writes every file (each atomically): a failure before the
// writing starts leaves nothing behind.
void WriteAll(const std::string& dir, const std::vector<Output>& outputs, const std::string& ext) {
  std::vector<std::pair<std::string, std::string>> files;
  for (const Output& o : outputs) {
    const std::string path = dir + "/" + o.name + (o.figure ? "." + ext : "");
    files.emplace_back(path, o.figure ? plot::EncodeFigure(*o.figure, path) : o.bytes);
  }
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw std::runtime_error(dir + ": cannot create the folder: " + ec.message());
  for (const auto& [path, bytes] : files) WriteFileAtomic(path, bytes);
}

std::vector<Output> Outputs(const AvalancheAnalysis& a,
                            const AvalancheCommandConfig& config,
                            const json& inputs) {
  std::vector<Output> out;
  out.push_back({"global.csv", GlobalCsv(a), std::nullopt});
  for (const LocalAvalancheResult& l : a.local) {
    out.push_back(
        {"local_" + ToString(l.criterion.criterion) + ".csv", LocalCsv(a, l), std::nullopt});
  }
  out.push_back({"stats.json", StatsJson(a, inputs).dump(1) + "\n", std::nullopt});
  out.push_back({"config.json", ConfigToJson(config).dump(1) + "\n", std::nullopt});
  if (config.plots == "none") return out;
  plot::Figure energy;
  EnergyPowerPlot(a, &energy);
  out.push_back({"energy_power", "", energy});
  plot::Figure global_pdf;
  PdfPlot({&a.stats[0]}, &global_pdf);
  global_pdf.title = "Global avalanches: PDFs with power-law MLE fits (dashed: x_min)";
  out.push_back({"pdf_global", "", global_pdf});
  if (a.stats.size() > 1) {
    std::vector<const DataSetStats*> local;
    for (size_t i = 1; i < a.stats.size(); ++i) local.push_back(&a.stats[i]);
    plot::Figure local_pdf;
    PdfPlot(local, &local_pdf);
    local_pdf.title = "Local avalanches: PDFs with power-law MLE fits (dashed: x_min)";
    out.push_back({"pdf_local", "", local_pdf});
  }
  plot::Figure shapes;
  ShapesPlot(a, &shapes);
  out.push_back({"shapes", "", shapes});
  if (a.have_local) {
    plot::Figure density;
    DensityPlot(a, ToString(config.analysis.density_criterion), &density);
    out.push_back({"density_map", "", density});
  }
  return out;
}

}  // namespace

AvalancheCommandConfig LoadAvalancheConfig(const std::string& path,
                                           const std::optional<std::string>& preset) {
  return ConfigFromJson(path.empty() ? json::object() : LoadJsonFile(path),
                        path.empty() ? "--preset" : path, preset);
}

std::vector<std::string> WriteAvalancheOutputs(const std::string& dir,
                                               const AvalancheAnalysis& a,
                                               const AvalancheCommandConfig& config,
                                               const json& inputs) {
  const std::vector<Output> outputs = Outputs(a, config, inputs);
  WriteAll(dir, outputs, config.plots);
  std::vector<std::string> plots;
  for (const Output& o : outputs) {
    if (o.figure) plots.push_back(dir + "/" + o.name + "." + config.plots);
  }
  return plots;
}

void AddAvalancheSection(HtmlReport* report,
                         const AvalancheStageResult& aval,
                         const std::string& error) {
  report->Heading("Avalanches");
  if (!error.empty()) {
    report->Paragraph("The avalanche analysis failed: " + error);
    return;
  }
  auto fmt = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.3f", v);
    return std::string(buf);
  };
  std::vector<std::vector<std::string>> rows = {{"data set", "threshold (resolved on this run)",
                                                 "avalanches", "size exponent (MLE)",
                                                 "flags (or why not)"}};
  if (aval.headline.contains("sets")) {
    for (const auto& [name, q] : aval.headline["sets"].items()) {
      std::string flags;
      if (q.contains("flags")) {
        for (const auto& f : q["flags"]) flags += (flags.empty() ? "" : ", ") + f.dump();
      }
      rows.push_back(
          {name, q.value("threshold_rule", std::string("–")), q.value("avalanches", json(0)).dump(),
           q["size_exponent"].is_number() ? fmt(q["size_exponent"].get<double>()) + " ± " +
                                                fmt(q["size_exponent_se"].get<double>())
                                          : "–",
           flags});
    }
  }
  report->Table(rows);
  for (const std::string& p : aval.plots) {
    report->Image(p, std::filesystem::path(p).filename().string());
  }
}

AvalancheStageResult RunAvalancheStage(const std::string& tracks_csv,
                                       const std::string& contacts_csv,
                                       const std::string& steps_csv,
                                       const json& config_json,
                                       const std::string& source,
                                       const std::string& out_dir) {
  const AvalancheCommandConfig config =
      ConfigFromJson(config_json.is_null() ? json::object() : config_json, source);
  const size_t rows = static_cast<size_t>(config.max_table_rows);
  const Table t = ReadCsv(tracks_csv, TrackColumnsNeeded(config.analysis), rows);
  const Table c = ReadCsv(contacts_csv, {"step", "grain_a", "grain_b"}, rows);
  const Table s =
      ReadCsv(steps_csv, {"step", "strain", "strain_accumulated", "reversal", "z"}, rows);
  const AvalancheAnalysis a = AnalyzeRun(t, c, s, config.analysis);
  const json inputs = {{"tracks", tracks_csv}, {"contacts", contacts_csv}, {"steps", steps_csv}};
  AvalancheStageResult result;
  result.plots = WriteAvalancheOutputs(out_dir, a, config, inputs);
  result.headline["global"] = a.global.avalanches.size();
  result.headline["threshold"] = Number(a.global.threshold);
  for (const DataSetStats& d : a.stats) {
    json q = json::object();
    for (const QuantityStats& qs : d.quantities) {
      if (qs.name != "size") continue;
      q["size_exponent"] = qs.fit.ok ? Number(qs.fit.exponent) : json(nullptr);
      q["size_exponent_se"] = qs.fit.ok ? Number(qs.fit.exponent_se) : json(nullptr);
      if (!qs.fit.flags.empty()) q["flags"] = qs.fit.flags;
    }
    q["avalanches"] = d.avalanches;
    if (const LocalAvalancheResult* l = LocalOf(a, d.name)) {
      q["threshold"] = Number(l->threshold.threshold);
      q["threshold_rule"] = ThresholdRule(*l) + " on " + l->criterion.column;
    } else {
      char b[64];
      std::snprintf(b, sizeof(b), "%.4g", a.global.threshold);
      q["threshold"] = Number(a.global.threshold);
      q["threshold_rule"] = std::string(b) + " (P_th) on " + a.energy_column;
    }
    result.headline["sets"][d.name] = q;
  }
  return result;
}

}  // namespace fringe
