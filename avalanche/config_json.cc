#include "avalanche/config_json.h"

#include <limits>
#include <stdexcept>

#include "util/option_util.h"

namespace fringe {
namespace {

using nlohmann::json;

std::vector<std::string> CriterionNames() {
  std::vector<std::string> names;
  for (Criterion c : AllCriteria()) names.push_back(ToString(c));
  return names;
}

}  // namespace

// A criterion's threshold is one of three keys; the key given is the mode.
const char* ThresholdKey(ThresholdMode mode) {
  switch (mode) {
    case ThresholdMode::kMedian:
      return "threshold_median";
    case ThresholdMode::kQuantile:
      return "threshold_quantile";
    case ThresholdMode::kAbsolute:
      break;
  }
  return "threshold";
}

double ThresholdParameter(const LocalCriterion& c) {
  switch (c.threshold_mode) {
    case ThresholdMode::kMedian:
      return c.median_factor;
    case ThresholdMode::kQuantile:
      return c.quantile;
    case ThresholdMode::kAbsolute:
      break;
  }
  return c.threshold;
}

json AvalancheConfigToJson(const AvalancheConfig& a) {
  json criteria = json::object();
  for (Criterion k : AllCriteria()) {
    const LocalCriterion* found = nullptr;
    for (const LocalCriterion& l : a.criteria) {
      if (l.criterion == k) found = &l;
    }
    if (!found) {
      criteria[ToString(k)] = {{"enabled", false}};
      continue;
    }
    json o = {{"enabled", true},
              {"column", found->column},
              {"sign", found->sign},
              {"scale", found->scale}};
    o[ThresholdKey(found->threshold_mode)] = ThresholdParameter(*found);
    criteria[ToString(k)] = o;
  }
  const PowerLawOptions& s = a.statistics;
  return {
      {"preset", ToString(a.preset)},
      {"global",
       {{"threshold", a.global.threshold},
        {"threshold_quantile",
         a.global.threshold_quantile >= 0 ? json(a.global.threshold_quantile) : json(nullptr)},
        {"size_measure", ToString(a.global.size_measure)},
        {"reversal_exclusion_steps", a.global.reversal_exclusion_steps},
        {"min_tail", a.global_min_tail > 0 ? json(a.global_min_tail) : json(nullptr)}}},
      {"energy_column", a.energy_column},
      {"criteria", criteria},
      {"statistics",
       {{"min_tail", s.min_tail},
        {"xmin_candidates", s.xmin_candidates},
        {"fixed_xmin", s.fixed_xmin},
        {"bootstrap", s.bootstrap},
        {"bootstrap_xmin", s.bootstrap_xmin},
        {"gof_resamples", s.gof_resamples},
        {"seed", s.seed},
        {"compare", s.compare},
        {"threads", s.threads},
        {"pdf_bins_per_decade", a.pdf_bins_per_decade}}},
      {"temporal_shapes",
       {{"duration_classes", a.shape_duration_classes},
        {"duration_edges", a.shape_duration_edges},
        {"points", a.shape_points},
        {"collapse", a.shape_collapse}}},
      {"spatial_shape",
       {{"criterion", ToString(a.spatial_shape_criterion)},
        {"n_min", a.spatial_shape_n_min},
        {"n_max", a.spatial_shape_n_max},
        {"half_width_mm", a.spatial_shape_half_width_mm},
        {"bins", a.spatial_shape_bins}}},
      {"density_map",
       {{"criterion", ToString(a.density_criterion)},
        {"nx", a.density_nx},
        {"ny", a.density_ny},
        {"extent", a.density_extent}}},
  };
}

AvalancheConfig ReadAvalancheConfig(JsonObjectReader& r,
                                    const std::optional<std::string>& preset_flag) {
  std::vector<std::string> preset_names;
  for (AvalanchePreset p : {AvalanchePreset::kFringe, AvalanchePreset::kPaperExperiment,
                            AvalanchePreset::kPaperSimulation}) {
    preset_names.push_back(ToString(p));
  }
  AvalanchePreset preset = AvalanchePresetFromString(r.Choice("preset", "fringe", preset_names));
  if (preset_flag) preset = AvalanchePresetFromString(*preset_flag);
  AvalancheConfig a = AvalancheConfig::Preset(preset);
  constexpr int kBig = 1000000000;
  if (auto g = r.Object("global")) {
    a.global.threshold = g->Number("threshold", a.global.threshold, Bounds::AtLeast(0));
    if (g->Has("threshold_quantile")) {
      const auto q = g->OptionalNumber("threshold_quantile", {0.0, 1.0, false, true});
      a.global.threshold_quantile = q ? *q : -1.0;
    }
    a.global.size_measure = SizeMeasureFromString(g->Choice(
        "size_measure", ToString(a.global.size_measure), {"above_threshold", "above_zero"}));
    a.global.reversal_exclusion_steps =
        g->Integer("reversal_exclusion_steps", a.global.reversal_exclusion_steps, 0, 1000000);
    if (g->Has("min_tail")) {
      const json* m = g->Get("min_tail");
      a.global_min_tail = m->is_null() ? 0 : g->Integer("min_tail", 0, 2, kBig);
    }
    g->Finish();
  }
  a.energy_column = r.String("energy_column", a.energy_column);
  if (auto cr = r.Object("criteria")) {
    std::vector<LocalCriterion> chosen;
    for (Criterion k : AllCriteria()) {
      LocalCriterion l = PresetCriterion(preset, k);
      bool enabled = false;
      for (const LocalCriterion& p : a.criteria) {
        if (p.criterion == k) {
          l = p;
          enabled = true;
        }
      }
      if (auto o = cr->Object(ToString(k))) {
        enabled = o->Bool("enabled", true);
        l.column = o->String("column", l.column);
        l.sign = o->Number("sign", l.sign, Bounds::Closed(-1, 1));
        if (l.sign != 1.0 && l.sign != -1.0) {
          o->Fail("sign", "= " + FormatValue(l.sign) + ": must be +1 or -1");
        }
        l.scale = o->Number("scale", l.scale, Bounds::Positive());
        // At most one threshold key; the one given sets the mode (and replaces the preset's).
        std::vector<std::string> given;
        for (const char* key : {"threshold", "threshold_median", "threshold_quantile"}) {
          if (o->Has(key)) given.push_back(key);
        }
        if (given.size() > 1) {
          o->Fail(given[1], "and \"" + given[0] +
                                "\" are both given: a criterion has one threshold (threshold, "
                                "threshold_median or threshold_quantile)");
        }
        if (o->Has("threshold")) {
          l.threshold_mode = ThresholdMode::kAbsolute;
          l.threshold = o->Number("threshold", l.threshold, Bounds::AtLeast(0));
        } else if (o->Has("threshold_median")) {
          l.threshold_mode = ThresholdMode::kMedian;
          l.median_factor = o->Number("threshold_median", 1.0, Bounds::Positive());
        } else if (o->Has("threshold_quantile")) {
          l.threshold_mode = ThresholdMode::kQuantile;
          l.quantile = o->Number("threshold_quantile", 0.0, {0.0, 1.0, false, true});
        }
        if (l.column.empty()) o->Fail("column", "must name a tracks.csv column");
        if (l.column == "auto" && AutoColumns(k).empty()) {
          o->Fail("column",
                  "= \"auto\": only the energy and pressure criteria have an automatic "
                  "column; name a tracks.csv column");
        }
        o->Finish();
      }
      if (enabled) chosen.push_back(l);
    }
    cr->Finish();
    a.criteria = chosen;
  }
  if (auto s = r.Object("statistics")) {
    PowerLawOptions& p = a.statistics;
    p.min_tail = s->Integer("min_tail", p.min_tail, 2, kBig);
    p.xmin_candidates = s->Integer("xmin_candidates", p.xmin_candidates, 0, kBig);
    p.fixed_xmin = s->Number("fixed_xmin", p.fixed_xmin, Bounds::AtLeast(0));
    p.bootstrap = s->Integer("bootstrap", p.bootstrap, 0, 1000000);
    p.bootstrap_xmin = s->Bool("bootstrap_xmin", p.bootstrap_xmin);
    p.gof_resamples = s->Integer("gof_resamples", p.gof_resamples, 0, 1000000);
    p.seed = s->Unsigned("seed", p.seed);
    p.compare = s->Bool("compare", p.compare);
    p.threads = s->Integer("threads", p.threads, 0, 1024);
    a.pdf_bins_per_decade = s->Integer("pdf_bins_per_decade", a.pdf_bins_per_decade, 1, 100);
    s->Finish();
  }
  if (auto t = r.Object("temporal_shapes")) {
    a.shape_duration_classes = t->Integer("duration_classes", a.shape_duration_classes, 1, 100);
    a.shape_duration_edges =
        t->Numbers("duration_edges", a.shape_duration_edges, Bounds::AtLeast(0), 0, 101);
    a.shape_points = t->Integer("points", a.shape_points, 2, 10000);
    a.shape_collapse = t->Bool("collapse", a.shape_collapse);
    t->Finish();
  }
  if (auto s = r.Object("spatial_shape")) {
    a.spatial_shape_criterion = CriterionFromString(
        s->Choice("criterion", ToString(a.spatial_shape_criterion), CriterionNames()));
    a.spatial_shape_n_min = s->Integer("n_min", a.spatial_shape_n_min, 1, kBig);
    a.spatial_shape_n_max = s->Integer("n_max", a.spatial_shape_n_max, 1, kBig);
    a.spatial_shape_half_width_mm =
        s->Number("half_width_mm", a.spatial_shape_half_width_mm, Bounds::Positive());
    a.spatial_shape_bins = s->Integer("bins", a.spatial_shape_bins, 1, 1000);
    s->Finish();
  }
  if (auto d = r.Object("density_map")) {
    a.density_criterion = CriterionFromString(
        d->Choice("criterion", ToString(a.density_criterion), CriterionNames()));
    a.density_nx = d->Integer("nx", a.density_nx, 1, 10000);
    a.density_ny = d->Integer("ny", a.density_ny, 1, 10000);
    a.density_extent = d->Numbers("extent", a.density_extent, Bounds::Any(), 0, 4);
    if (a.density_extent.size() != 0 && a.density_extent.size() != 4) {
      d->Fail("extent", "must be [x0, x1, y0, y1] or empty");
    }
    d->Finish();
  }
  return a;
}

}  // namespace fringe
