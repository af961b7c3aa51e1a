#include "studies/g2_operator_sweep.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>

#include "imaging/grain_g2.h"
#include "imaging/synthetic/calibration_scenes.h"
#include "imaging/synthetic/renderer.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDiameterMm = 15.875;       // the rig's large grains
constexpr double kFringeValueNPerM = 700.0;  // CalibrationOptics' default material
constexpr double kLightLevel = 0.9;

// Mean ranks (1-based), ties sharing the mean of their positions.
std::vector<double> Ranks(const std::vector<double>& v) {
  std::vector<size_t> order(v.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return v[a] < v[b]; });
  std::vector<double> rank(v.size());
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j + 1 < order.size() && v[order[j + 1]] == v[order[i]]) ++j;
    const double mean = 0.5 * static_cast<double>(i + j) + 1.0;
    for (size_t k = i; k <= j; ++k) rank[order[k]] = mean;
    i = j + 1;
  }
  return rank;
}

double Pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const double n = static_cast<double>(a.size());
  const double ma = std::accumulate(a.begin(), a.end(), 0.0) / n;
  const double mb = std::accumulate(b.begin(), b.end(), 0.0) / n;
  double sab = 0.0, saa = 0.0, sbb = 0.0;
  for (size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return saa > 0.0 && sbb > 0.0 ? sab / std::sqrt(saa * sbb) : 0.0;
}

// Least-squares y = a x + b.
void FitLine(const std::vector<double>& x, const std::vector<double>& y, double* a, double* b) {
  const double n = static_cast<double>(x.size());
  const double mx = std::accumulate(x.begin(), x.end(), 0.0) / n;
  const double my = std::accumulate(y.begin(), y.end(), 0.0) / n;
  double sxy = 0.0, sxx = 0.0;
  for (size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
  }
  *a = sxx > 0.0 ? sxy / sxx : 0.0;
  *b = my - *a * mx;
}

struct Disk {
  double n0 = 0.0;
  double pressure = 0.0;
  std::vector<double> g2;  // per operator, AllGradientOperators() order
};

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

}  // namespace

const std::vector<G2Condition>& G2OperatorConditions() {
  static const std::vector<G2Condition> kConditions = [] {
    std::vector<G2Condition> c;
    G2Condition clean;
    clean.name = "clean";
    clean.description = "no blur, no noise, 16-bit";
    c.push_back(clean);
    G2Condition rig = clean;
    rig.name = "rig";
    rig.description = "blur 1 px, noise 0.02, 16-bit";
    rig.blur_px = 1.0;
    rig.noise_sigma = 0.02;
    c.push_back(rig);
    G2Condition noisy = rig;
    noisy.name = "noise_0.05";
    noisy.description = "blur 1 px, noise 0.05, 16-bit";
    noisy.noise_sigma = 0.05;
    c.push_back(noisy);
    for (int q : {90, 75}) {
      G2Condition jpeg = clean;
      jpeg.name = "jpeg_" + std::to_string(q);
      jpeg.description = "blur 1 px, 8-bit JPEG quality " + std::to_string(q);
      jpeg.blur_px = 1.0;
      jpeg.bit_depth = 8;
      jpeg.jpeg_quality = q;
      c.push_back(jpeg);
    }
    G2Condition aliased = clean;
    aliased.name = "aliased";
    aliased.description = "4 px/mm, 1 sample per pixel, no blur, noise 0.005, 16-bit";
    aliased.px_per_mm = 4.0;
    aliased.max_supersampling = 1;
    aliased.noise_sigma = 0.005;
    // The response peaks near N0 = 4 at 4 px/mm (README "Calibration": 20.7 N at 5 px/mm, N0 4.7;
    // 13.5 N at 3 px/mm, N0 3.1); its linear part ends earlier in proportion.
    aliased.n0_max = 4.0;
    aliased.n0_max_linear = 1.5;
    c.push_back(aliased);
    return c;
  }();
  return kConditions;
}

const std::vector<GradientOperator>& AllGradientOperators() {
  static const std::vector<GradientOperator> kOps = {
      GradientOperator::kFourDirection, GradientOperator::kCentral, GradientOperator::kSobel,
      GradientOperator::kScharr};
  return kOps;
}

void G2OperatorSweepOptions::Check() const {
  if (disks < 8 || disks > 10000) {
    ThrowOptionError("G2OperatorSweepOptions", "disks", FormatValue(disks), "in [8, 10000]");
  }
  if (contacts < 2 || contacts > 8) {
    ThrowOptionError("G2OperatorSweepOptions", "contacts", FormatValue(contacts), "in [2, 8]");
  }
  for (const std::string& name : conditions) {
    std::string known;
    bool found = false;
    for (const G2Condition& c : G2OperatorConditions()) {
      known += (known.empty() ? "" : ", ") + c.name;
      found = found || c.name == name;
    }
    if (!found) ThrowOptionError("G2OperatorSweepOptions", "conditions", name, "one of " + known);
  }
}

double SpearmanCorrelation(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size() || a.size() < 2) {
    throw std::invalid_argument("SpearmanCorrelation: need two samples of the same length >= 2 (" +
                                std::to_string(a.size()) + ", " + std::to_string(b.size()) + ")");
  }
  return Pearson(Ranks(a), Ranks(b));
}

namespace {

// The optics of a condition's disks.
CalibrationOptics ConditionOptics(const G2Condition& cond, const G2OperatorSweepOptions& options) {
  CalibrationOptics optics;
  optics.px_per_mm = cond.px_per_mm;
  optics.diameter_mm = kDiameterMm;
  optics.fringe_value_N_per_m = kFringeValueNPerM;
  optics.blur_sigma_px = cond.blur_px;
  optics.noise_sigma = cond.noise_sigma;
  optics.bit_depth = cond.bit_depth;
  optics.light_level = kLightLevel;
  optics.max_supersampling = cond.max_supersampling;
  optics.contacts = options.contacts;
  optics.Check();
  return optics;
}

// The condition's disks, rendered at loads log-spaced in N0, each measured by every operator.
std::vector<Disk> MeasureDisks(const G2Condition& cond, const G2OperatorSweepOptions& options) {
  const CalibrationOptics optics = ConditionOptics(cond, options);
  RenderOptions render;
  render.white = render.uv = false;
  // N0 = 8 F / (pi D f_sigma), D in m.
  const double force_per_n0 = kPi * kDiameterMm * 1e-3 * kFringeValueNPerM / 8.0;
  std::vector<Disk> disks;
  for (int k = 0; k < options.disks; ++k) {
    Disk d;
    d.n0 = cond.n0_min *
           std::pow(cond.n0_max / cond.n0_min, static_cast<double>(k) / (options.disks - 1));
    Scene scene = CalibrationDiskScene(optics, d.n0 * force_per_n0, options.seed + k);
    if (cond.jpeg_quality > 0) {
      Effect jpeg;
      jpeg.type = EffectType::kJpeg;
      jpeg.quality = cond.jpeg_quality;
      scene.effects.push_back(jpeg);
    }
    const RenderedScene r = RenderScene(scene, render);
    const Grain& g = scene.grains[0];
    d.pressure = GrainPressureNPerM(g, cond.px_per_mm);
    for (GradientOperator op : AllGradientOperators()) {
      G2Options o;
      o.gradient_operator = op;
      o.noise_sigma = cond.noise_sigma;
      const std::vector<GrainG2> m =
          MeasureG2(r.polarized, {{g.x_px, g.y_px, g.radius_px}}, o, nullptr);
      d.g2.push_back(m[0].mean.value_or(0.0));
    }
    disks.push_back(d);
  }
  return disks;
}

// The metrics of operator `oi` (AllGradientOperators() order) over the condition's disks; ranks
// are left to RankWithinCondition.
G2OperatorRow OperatorRow(const G2Condition& cond, const std::vector<Disk>& disks, size_t oi) {
  G2OperatorRow row;
  row.condition = cond.name;
  row.op = AllGradientOperators()[oi];
  row.disks = static_cast<int>(disks.size());
  std::vector<double> p, g2, lp, lg, lin_p, lin_g;
  for (const Disk& d : disks) {
    p.push_back(d.pressure);
    g2.push_back(d.g2[oi]);
    if (d.g2[oi] > 0.0) {
      lp.push_back(std::log(d.pressure));
      lg.push_back(std::log(d.g2[oi]));
    }
    if (d.n0 >= cond.n0_min_linear * (1 - 1e-9) && d.n0 <= cond.n0_max_linear * (1 + 1e-9)) {
      lin_p.push_back(d.pressure);
      lin_g.push_back(d.g2[oi]);
    }
  }
  row.spearman = SpearmanCorrelation(g2, p);
  row.linear_disks = static_cast<int>(lin_p.size());
  if (lin_p.size() >= 2) {
    FitLine(lin_p, lin_g, &row.slope, &row.intercept);
    double sum2 = 0.0;
    for (size_t i = 0; i < lin_p.size(); ++i) {
      const double fit = row.slope * lin_p[i] + row.intercept;
      const double rel = fit > 0.0 ? (lin_g[i] - fit) / fit : 1.0;
      sum2 += rel * rel;
    }
    row.linear_rel_rms = std::sqrt(sum2 / lin_p.size());
  }
  if (lp.size() >= 2) {
    double a = 0.0, b = 0.0, sum2 = 0.0;
    FitLine(lp, lg, &b, &a);
    for (size_t i = 0; i < lp.size(); ++i) sum2 += std::pow(lg[i] - (a + b * lp[i]), 2);
    row.loglog_rms = std::sqrt(sum2 / lp.size());
  }
  return row;
}

// Ranks within the condition (rows from `first`): 1 + the number of operators strictly better
// (ties share).
void RankWithinCondition(size_t first, std::vector<G2OperatorRow>* rows) {
  for (size_t i = first; i < rows->size(); ++i) {
    G2OperatorRow& r = (*rows)[i];
    r.spearman_rank = r.scatter_rank = 1;
    for (size_t j = first; j < rows->size(); ++j) {
      const G2OperatorRow& o = (*rows)[j];
      r.spearman_rank += o.spearman > r.spearman;
      r.scatter_rank += o.linear_rel_rms < r.linear_rel_rms;
    }
  }
}

}  // namespace

G2OperatorSweepResult RunG2OperatorSweep(const G2OperatorSweepOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  G2OperatorSweepResult result;
  result.disks = options.disks;
  result.contacts = options.contacts;
  result.seed = options.seed;
  for (const G2Condition& cond : G2OperatorConditions()) {
    if (!options.conditions.empty() &&
        std::find(options.conditions.begin(), options.conditions.end(), cond.name) ==
            options.conditions.end()) {
      continue;
    }
    result.conditions.push_back(cond);
    if (options.progress) {
      options.progress(cond.name + ": " + std::to_string(options.disks) + " disks (" +
                       cond.description + ")");
    }
    const std::vector<Disk> disks = MeasureDisks(cond, options);
    const size_t first_row = result.rows.size();
    for (size_t oi = 0; oi < AllGradientOperators().size(); ++oi) {
      result.rows.push_back(OperatorRow(cond, disks, oi));
    }
    RankWithinCondition(first_row, &result.rows);
  }
  result.total_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

std::string G2OperatorMarkdown(const G2OperatorSweepResult& result) {
  const std::vector<GradientOperator>& ops = AllGradientOperators();
  // The text still names this header by its path before studies/ existed: the tables stay
  // byte-identical to those already published until the text is changed on purpose.
  std::string md = "# fringe bench g2-operators\n\n" + std::to_string(result.disks) +
                   " disks per condition (15.875 mm, f_sigma 700 N/m, " +
                   std::to_string(result.contacts) + " contacts at random rim angles, seeds " +
                   std::to_string(result.seed) + "–" +
                   std::to_string(result.seed + result.disks - 1) +
                   "), loads log-spaced in the centre fringe order N0; every operator measures "
                   "the same images (apps/g2_operator_sweep.h). Best per condition in bold.\n\n";
  struct Metric {
    const char* title;
    double G2OperatorRow::*field;
    bool higher_is_better;
    const char* format;
  };
  const Metric metrics[] = {
      {"Spearman rank correlation of G² with P (all disks)", &G2OperatorRow::spearman, true,
       "%.4f"},
      {"RMS relative residual of G² = a P + b (linear range)", &G2OperatorRow::linear_rel_rms,
       false, "%.4f"},
      {"RMS of ln G² about a power law (all disks)", &G2OperatorRow::loglog_rms, false, "%.4f"},
  };
  for (const Metric& m : metrics) {
    md += "### " + std::string(m.title) + "\n\n| condition | N0 range (linear) |";
    for (GradientOperator op : ops) md += " " + ToString(op) + " |";
    md += "\n|---|---|";
    for (size_t i = 0; i < ops.size(); ++i) md += "---|";
    md += "\n";
    for (const G2Condition& c : result.conditions) {
      std::vector<const G2OperatorRow*> rows;
      for (const G2OperatorRow& r : result.rows) {
        if (r.condition == c.name) rows.push_back(&r);
      }
      double best = rows.empty() ? 0.0 : rows[0]->*m.field;
      for (const G2OperatorRow* r : rows) {
        best = m.higher_is_better ? std::max(best, r->*m.field) : std::min(best, r->*m.field);
      }
      md += "| " + c.name + ": " + c.description + " | " + FormatValue(c.n0_min) + "–" +
            FormatValue(c.n0_max) + " (" + FormatValue(c.n0_min_linear) + "–" +
            FormatValue(c.n0_max_linear) + ") |";
      for (const G2OperatorRow* r : rows) {
        const std::string v = Fmt(m.format, r->*m.field);
        md += " " + (r->*m.field == best ? "**" + v + "**" : v) + " |";
      }
      md += "\n";
    }
    md += "\n";
  }
  md += "### Mean rank over the conditions (1 = best)\n\n| metric |";
  for (GradientOperator op : ops) md += " " + ToString(op) + " |";
  md += "\n|---|";
  for (size_t i = 0; i < ops.size(); ++i) md += "---|";
  md += "\n";
  for (int which = 0; which < 2; ++which) {
    md += which == 0 ? "| Spearman |" : "| linear residual |";
    for (GradientOperator op : ops) {
      double sum = 0.0;
      int n = 0;
      for (const G2OperatorRow& r : result.rows) {
        if (r.op != op) continue;
        sum += which == 0 ? r.spearman_rank : r.scatter_rank;
        ++n;
      }
      md += " " + Fmt("%.2f", n > 0 ? sum / n : 0.0) + " |";
    }
    md += "\n";
  }
  return md + "\nWhole sweep: " + Fmt("%.0f", result.total_s) + " s.\n";
}

nlohmann::json G2OperatorToJson(const G2OperatorSweepResult& result) {
  nlohmann::json conditions = nlohmann::json::array();
  for (const G2Condition& c : result.conditions) {
    conditions.push_back({{"name", c.name},
                          {"description", c.description},
                          {"px_per_mm", c.px_per_mm},
                          {"blur_px", c.blur_px},
                          {"noise_sigma", c.noise_sigma},
                          {"bit_depth", c.bit_depth},
                          {"jpeg_quality", c.jpeg_quality},
                          {"max_supersampling", c.max_supersampling},
                          {"n0_range", {c.n0_min, c.n0_max}},
                          {"n0_linear_range", {c.n0_min_linear, c.n0_max_linear}}});
  }
  nlohmann::json rows = nlohmann::json::array();
  for (const G2OperatorRow& r : result.rows) {
    rows.push_back({{"condition", r.condition},
                    {"operator", ToString(r.op)},
                    {"disks", r.disks},
                    {"spearman", r.spearman},
                    {"linear_rel_rms", r.linear_rel_rms},
                    {"linear_disks", r.linear_disks},
                    {"slope", r.slope},
                    {"intercept", r.intercept},
                    {"loglog_rms", r.loglog_rms},
                    {"spearman_rank", r.spearman_rank},
                    {"scatter_rank", r.scatter_rank}});
  }
  return {{"schema", "fringe.bench_g2_operators/1"},
          {"disks", result.disks},
          {"contacts", result.contacts},
          {"seed", result.seed},
          {"total_s", result.total_s},
          {"conditions", conditions},
          {"rows", rows}};
}

}  // namespace fringe
