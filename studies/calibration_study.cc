#include "studies/calibration_study.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "calibration/calibration.h"
#include "imaging/grain_g2.h"
#include "imaging/synthetic/calibration_scenes.h"
#include "studies/synthetic_calibration.h"
#include "util/option_util.h"

namespace fringe {
namespace {

// Every configuration fits these, in table order (CalibrationStudyRow::ranges).
constexpr CalibrationModel kModels[] = {CalibrationModel::kLinear, CalibrationModel::kAffine,
                                        CalibrationModel::kPower, CalibrationModel::kMonotone};

// The renders of one configuration: the training set at the optics' loads, and the test set at
// loads halfway (in log) between them, with other noise.
struct RenderedSets {
  CalibrationOptics optics;
  std::vector<double> forces;  // the training loads, N
  std::vector<CalibrationPoint> train, test;
  std::vector<SyntheticDisk> disks;  // the training disks
};

RenderedSets RenderSets(const CalibrationStudyOptions& options,
                        double scale,
                        double blur,
                        double noise) {
  RenderedSets sets;
  CalibrationOptics& optics = sets.optics;
  optics.px_per_mm = scale;
  optics.diameter_mm = options.diameter_mm;
  optics.blur_sigma_px = blur;
  optics.noise_sigma = noise;
  optics.force_min_N = options.force_min_N;
  optics.forces = options.forces;
  optics.repeats = options.repeats;
  optics.seed = 1;
  optics.Check();
  sets.train = RenderCalibrationPoints(optics, G2Options{}, &sets.disks);
  CalibrationOptics test_optics = optics;
  test_optics.seed = 1000003;
  {
    const std::vector<double> fl = optics.Forces();
    const double half = std::sqrt(fl[1] / fl[0]);
    test_optics.force_min_N = fl.front() * half;
    test_optics.force_max_N = fl.back() / half;
    test_optics.forces = options.forces - 1;
  }
  sets.test = RenderCalibrationPoints(test_optics, G2Options{});
  sets.forces = optics.Forces();
  return sets;
}

// The mean G2 of the training renders of load i.
double MeanG2(const std::vector<CalibrationPoint>& train, size_t i, int repeats) {
  double mean = 0;
  for (int k = 0; k < repeats; ++k) mean += train[i * repeats + k].g2 / repeats;
  return mean;
}

// The load of the largest mean G2 (the first if several), its mean G2 to *peak_g2.
size_t PeakLoad(const RenderedSets& sets, int repeats, double* peak_g2) {
  size_t peak = 0;
  double peak_g = -1;
  for (size_t i = 0; i < sets.forces.size(); ++i) {
    const double mean = MeanG2(sets.train, i, repeats);
    if (mean > peak_g) {
      peak_g = mean;
      peak = i;
    }
  }
  *peak_g2 = peak_g;
  return peak;
}

// The auto model fitted to the training set: its name and the last load it keeps into *row,
// what it found (or its error) into *json.
void FitAuto(const RenderedSets& sets, CalibrationStudyRow* row, nlohmann::json* json) {
  const std::vector<double>& f = sets.forces;
  CalibrationOptions auto_opts;
  auto_opts.bootstrap = 0;
  try {
    const Calibration c = FitCalibration(sets.train, auto_opts);
    row->auto_model = ToString(c.model);
    for (size_t i = 0; i < c.bins.size(); ++i) {
      if (c.bins[i].kept) row->valid_end_force_N = f[std::min(i, f.size() - 1)];
    }
    (*json)["auto_model"] = row->auto_model;
    (*json)["valid_g2_max"] = c.g2_max;
  } catch (const std::invalid_argument& e) {
    (*json)["auto_error"] = e.what();
  }
  (*json)["valid_end_force_N"] = row->valid_end_force_N;
}

// `model` fitted to the training set and tested on the test points inside its calibrated load
// range: the model's entry of study.json.
nlohmann::json TestModel(CalibrationModel model, const RenderedSets& sets) {
  CalibrationOptions o;
  o.model = model;
  o.bootstrap = 0;
  bool fitted = false;
  std::string reason;
  double median_error = 0.0, max_error = 0.0;  // |P_pred - P| / P over the test points in range
  int tested = 0, out_of_range = 0;
  try {
    const Calibration c = FitCalibration(sets.train, o);
    fitted = true;
    std::vector<double> errors;
    // Only loads inside the calibrated load range are a fair test.
    double kept_hi = 0;
    for (const BinSummary& bin : c.bins) {
      if (bin.kept) kept_hi = bin.pressure;
    }
    for (const CalibrationPoint& p : sets.test) {
      const Prediction pr = c.Predict(p.g2);
      if (!pr.pressure || p.pressure > kept_hi * 1.0001) {
        ++out_of_range;
        continue;
      }
      errors.push_back(std::fabs(*pr.pressure - p.pressure) / p.pressure);
    }
    tested = static_cast<int>(errors.size());
    if (!errors.empty()) {
      std::sort(errors.begin(), errors.end());
      median_error = errors[errors.size() / 2];
      max_error = errors.back();
    }
  } catch (const std::invalid_argument& e) {
    reason = e.what();
  }
  if (!fitted) return {{"fitted", false}, {"reason", reason}};
  return {{"fitted", true},
          {"median_relative_error", median_error},
          {"max_relative_error", max_error},
          {"tested", tested},
          {"out_of_range", out_of_range}};
}

// The widest accurate range of `model` (AccurateRange). Test load i lies halfway (in log)
// between training loads i and i + 1, with other noise.
AccurateRange FindAccurateRange(CalibrationModel model,
                                const RenderedSets& sets,
                                int repeats,
                                double tolerance) {
  const std::vector<double>& forces = sets.forces;
  const std::vector<CalibrationPoint>& train = sets.train;
  const std::vector<CalibrationPoint>& test = sets.test;
  AccurateRange best;
  const int n = static_cast<int>(forces.size());
  CalibrationOptions o;
  o.model = model;
  o.bootstrap = 0;
  o.detect_saturation = false;
  for (int lo = 0; lo < n; ++lo) {
    for (int hi = lo + 2; hi < n; ++hi) {
      if (best.found && forces[hi] / forces[lo] <= best.force_hi_N / best.force_lo_N) continue;
      std::vector<CalibrationPoint> run(train.begin() + lo * repeats,
                                        train.begin() + (hi + 1) * repeats);
      double worst = 0;
      try {
        const Calibration c = FitCalibration(run, o);
        for (int i = lo * repeats; i < hi * repeats; ++i) {
          const double p = c.Curve(test[i].g2);
          worst = std::max(worst, std::fabs(p - test[i].pressure) / test[i].pressure);
        }
      } catch (const std::invalid_argument&) {
        continue;
      }
      if (worst <= tolerance) {
        best = {true,
                forces[lo],
                forces[hi],
                train[lo * repeats].pressure,
                train[hi * repeats].pressure,
                worst};
      }
    }
  }
  return best;
}

// The configuration's mean G2 against the load on the figure, circles on its linear range: one
// colour per camera scale, solid for the first blur and dashed for the others, the first noise
// level only.
void PlotRow(const CalibrationStudyOptions& options,
             const RenderedSets& sets,
             const CalibrationStudyRow& row,
             plot::Panel* panel) {
  const std::vector<double>& s = options.px_per_mm;
  if (row.noise_sigma != options.noise_sigma.front()) return;
  const std::vector<double>& f = sets.forces;
  const AccurateRange& lin = row.ranges[0];
  std::vector<double> fx, gy, lx, ly;
  for (size_t i = 0; i < f.size(); ++i) {
    const double mean = MeanG2(sets.train, i, options.repeats);
    fx.push_back(f[i]);
    gy.push_back(mean);
    if (lin.found && f[i] >= lin.force_lo_N * (1 - 1e-9) && f[i] <= lin.force_hi_N * (1 + 1e-9)) {
      lx.push_back(f[i]);
      ly.push_back(mean);
    }
  }
  const plot::Color c = plot::PaletteColor(
      static_cast<int>(std::find(s.begin(), s.end(), row.px_per_mm) - s.begin()));
  char label[96];
  std::snprintf(label, sizeof label, "%.3g px/mm, blur %.2g px", row.px_per_mm, row.blur_sigma_px);
  plot::Series& line = panel->AddLine(fx, gy, label);
  line.color = c;
  line.dashed = row.blur_sigma_px != options.blur_sigma_px.front();
  plot::Series& m = panel->AddMarkers(lx, ly);
  m.color = c;
  m.marker = plot::Marker::kCircle;
  m.marker_size = 3.0;
}

// The training renders, one entry each, for study.json.
nlohmann::json PointsJson(const RenderedSets& sets) {
  nlohmann::json points = nlohmann::json::array();
  for (size_t i = 0; i < sets.train.size(); ++i) {
    points.push_back({{"force_N", sets.disks[i].force_N},
                      {"pressure", sets.train[i].pressure},
                      {"g2", sets.train[i].g2},
                      {"center_fringe_order", sets.disks[i].center_fringe_order},
                      {"unresolved_pixels", sets.disks[i].unresolved_pixels}});
  }
  return points;
}

// One configuration: rendered, fitted, tested and plotted. Its study.json row to *json.
CalibrationStudyRow StudyConfiguration(const CalibrationStudyOptions& options,
                                       double scale,
                                       double blur,
                                       double noise,
                                       nlohmann::json* json,
                                       plot::Panel* panel) {
  const RenderedSets sets = RenderSets(options, scale, blur, noise);
  CalibrationStudyRow row;
  row.px_per_mm = scale;
  row.radius_px = sets.optics.RadiusPx();
  row.blur_sigma_px = blur;
  row.noise_sigma = noise;
  double peak_g = 0;
  row.g2_peak_force_N = sets.forces[PeakLoad(sets, options.repeats, &peak_g)];
  *json = {{"px_per_mm", scale},
           {"radius_px", row.radius_px},
           {"blur_sigma_px", blur},
           {"noise_sigma", noise},
           {"force_max_N", sets.optics.MaxForceN()},
           {"g2_peak_force_N", row.g2_peak_force_N},
           {"g2_peak", peak_g}};
  FitAuto(sets, &row, json);
  for (CalibrationModel m : kModels) (*json)["models"][ToString(m)] = TestModel(m, sets);
  for (CalibrationModel m : kModels) {
    row.ranges.push_back(FindAccurateRange(m, sets, options.repeats, options.tolerance));
    const AccurateRange& r = row.ranges.back();
    if (r.found) {
      (*json)["models"][ToString(m)]["accurate_range"] = {{"force_lo_N", r.force_lo_N},
                                                          {"force_hi_N", r.force_hi_N},
                                                          {"pressure_lo", r.pressure_lo},
                                                          {"pressure_hi", r.pressure_hi},
                                                          {"max_relative_error", r.max_error}};
    }
  }
  PlotRow(options, sets, row, panel);
  (*json)["points"] = PointsJson(sets);
  return row;
}

// study.md's row of a configuration.
std::string MarkdownRow(const CalibrationStudyRow& row) {
  std::ostringstream md;
  char buf[512];
  std::snprintf(buf, sizeof buf, "| %.3g | %.1f | %.2g | %.3g | %.3g | %.3g | %s | ", row.px_per_mm,
                row.radius_px, row.blur_sigma_px, row.noise_sigma, row.g2_peak_force_N,
                row.valid_end_force_N, row.auto_model.c_str());
  md << buf;
  for (const AccurateRange& r : row.ranges) md << FormatRange(r) << " | ";
  const AccurateRange& lin = row.ranges[0];
  if (lin.found) {
    std::snprintf(buf, sizeof buf, "%.3g – %.3g |", lin.pressure_lo, lin.pressure_hi);
    md << buf;
  } else {
    md << "– |";
  }
  md << "\n";
  return md.str();
}

}  // namespace

std::string FormatRange(const AccurateRange& r) {
  if (!r.found) return "none";
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.3g – %.3g (×%.3g)", r.force_lo_N, r.force_hi_N,
                r.force_hi_N / r.force_lo_N);
  return buf;
}

void CalibrationStudyOptions::Check() const {
  const char* type = "CalibrationStudyOptions";
  if (px_per_mm.empty()) ThrowOptionError(type, "px_per_mm", "[]", "a non-empty list");
  if (blur_sigma_px.empty()) ThrowOptionError(type, "blur_sigma_px", "[]", "a non-empty list");
  if (noise_sigma.empty()) ThrowOptionError(type, "noise_sigma", "[]", "a non-empty list");
  if (forces < 4 || forces > 1000) {
    ThrowOptionError(type, "forces", FormatValue(forces), "in [4, 1000]");
  }
  if (repeats < 1 || repeats > 100) {
    ThrowOptionError(type, "repeats", FormatValue(repeats), "in [1, 100]");
  }
  if (!(force_min_N > 0.0)) ThrowOptionError(type, "force_min_N", FormatValue(force_min_N), "> 0");
  if (!(diameter_mm > 0.0)) ThrowOptionError(type, "diameter_mm", FormatValue(diameter_mm), "> 0");
  if (!(tolerance >= 1e-4 && tolerance <= 1.0)) {
    ThrowOptionError(type, "tolerance", FormatValue(tolerance), "in [1e-4, 1]");
  }
}

CalibrationStudyResult RunCalibrationStudy(const CalibrationStudyOptions& options) {
  options.Check();
  CalibrationStudyResult result;
  plot::Figure& fig = result.figure;
  fig.title = "G2 of a disk in diametral compression (D = " +
              std::to_string(options.diameter_mm).substr(0, 6) +
              " mm): circles mark where a line through 0 holds within the tolerance";
  fig.width = 1200;
  fig.height = 750;
  plot::Panel& panel = fig.AddPanel();
  panel.x_label = "load F (N)";
  panel.y_label = "G2 (1/px^2)";
  panel.x_scale = panel.y_scale = plot::Scale::kLog10;
  std::ostringstream md;
  md << "| px/mm | R (px) | blur (px) | noise | G² peak at F (N) | valid range ends at F (N) | "
        "auto model | loads (N) predicted within "
     << options.tolerance * 100
     << " % by: linear | affine | power | monotone | linear law: P (N/m) |\n"
     << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  nlohmann::json rows = nlohmann::json::array();
  for (double scale : options.px_per_mm) {
    for (double blur : options.blur_sigma_px) {
      for (double noise : options.noise_sigma) {
        nlohmann::json json;
        result.rows.push_back(StudyConfiguration(options, scale, blur, noise, &json, &panel));
        rows.push_back(std::move(json));
        md << MarkdownRow(result.rows.back());
        if (options.row_done) options.row_done(result.rows.back());
      }
    }
  }
  result.study = {{"schema", "fringe.calibration_study/1"},
                  {"tolerance", options.tolerance},
                  {"forces", options.forces},
                  {"repeats", options.repeats},
                  {"force_min_N", options.force_min_N},
                  {"diameter_mm", options.diameter_mm},
                  {"rows", rows}};
  result.markdown = md.str();
  return result;
}

}  // namespace fringe
