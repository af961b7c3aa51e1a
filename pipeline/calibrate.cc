#include "pipeline/calibrate.h"

#include <sstream>
#include <stdexcept>

#include "calibration/calibration_data.h"
#include "pipeline/calibration_report.h"
#include "util/atomic_file.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

std::string PointsCsv(const std::vector<CalibrationPoint>& points) {
  std::ostringstream s;
  s.precision(10);
  s << "g2,pressure,sigma,source\n";
  for (const CalibrationPoint& p : points) {
    s << p.g2 << "," << p.pressure << ",";
    if (p.sigma) s << *p.sigma;
    std::string row = p.row;
    for (char& c : row) {
      if (c == ',') c = ';';
    }
    s << "," << row << "\n";
  }
  return s.str();
}

CalibrationCurveData ImagesCurve(const CalibrateOptions& options) {
  const CalibrationImageSet set = LoadCalibrationImageSet(options.input);
  int saturated = 0;
  CalibrationCurveData c;
  c.points = MeasureCalibrationImages(set, options.detect, &saturated);
  c.data = {{"source", "images"},
            {"file", options.input},
            {"images", set.images.size()},
            {"grains_with_saturated_pixels", saturated},
            {"g2_options", G2OptionsToJson(options.detect.g2)}};
  if (!options.detect_config.empty()) c.data["detect_config"] = options.detect_config;
  return c;
}

// One curve per diameter of the optics (diameters_mm), else one.
std::vector<CalibrationCurveData> SyntheticCurves(const CalibrateOptions& options,
                                                  const SyntheticPointsRenderer& render) {
  if (!render) {
    throw std::invalid_argument(
        "CalibrateFromFiles: rendered disks need a SyntheticPointsRenderer");
  }
  const std::string& path = options.input;
  const CalibrationOptics optics = CalibrationOpticsFromJson(LoadJsonFile(path), path);
  const std::vector<double> diameters =
      optics.diameters_mm.empty() ? std::vector<double>{optics.diameter_mm} : optics.diameters_mm;
  std::vector<CalibrationCurveData> curves;
  for (double d : diameters) {
    CalibrationOptics o = optics;
    o.diameter_mm = d;
    o.diameters_mm.clear();
    try {
      o.Check();
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(path + ": diameters_mm " + FormatValue(d) + ": " + e.what());
    }
    CalibrationCurveData c;
    int saturated = 0;
    c.points = render(o, options.detect.g2, &saturated);
    c.data = {{"source", "synthetic"},
              {"file", path},
              {"optics", CalibrationOpticsToJson(o)},
              {"grains_with_saturated_pixels", saturated},
              {"g2_options", G2OptionsToJson(options.detect.g2)}};
    c.radius_px = o.RadiusPx();
    if (diameters.size() > 1) c.label = "d" + FormatValue(d);
    curves.push_back(c);
  }
  return curves;
}

// The curve's fit, its data summary joined with the fit's figures, and the operator of its G2.
Calibration FitCurve(const CalibrationCurveData& curve, const CalibrateOptions& options) {
  Calibration cal = FitCalibration(curve.points, options.fit);
  nlohmann::json data = curve.data;
  data["points"] = curve.points.size();
  data["g2_range"] = cal.data_summary["g2_range"];
  data["pressure_range"] = cal.data_summary["pressure_range"];
  data["weighted"] = cal.data_summary["weighted"];
  cal.data_summary = data;
  cal.radius_px = curve.radius_px;
  if (options.source == CalibrationSource::kPairs) {
    if (options.pairs_g2_operator) {
      cal.g2_operator = *options.pairs_g2_operator;
    } else {
      cal.warnings.push_back(
          "the G2 operator of the pairs is not known (no --g2-operator): the calibration "
          "accepts G2 of any operator");
    }
  } else {
    cal.g2_operator = options.detect.g2.gradient_operator;
  }
  return cal;
}

}  // namespace

std::string ToString(CalibrationSource source) {
  switch (source) {
    case CalibrationSource::kPairs:
      return "pairs";
    case CalibrationSource::kImages:
      return "images";
    case CalibrationSource::kSynthetic:
      return "synthetic";
  }
  return "?";
}

CalibrationSource CalibrationSourceFromString(const std::string& name) {
  return EnumFromName(
      name, {CalibrationSource::kPairs, CalibrationSource::kImages, CalibrationSource::kSynthetic},
      "calibration source");
}

void CalibrateOptions::Check() const {
  if (input.empty()) ThrowOptionError("CalibrateOptions", "input", "\"\"", "a file name");
  if (out.empty()) ThrowOptionError("CalibrateOptions", "out", "\"\"", "a file name");
  if (!report.empty()) {
    const size_t dot = report.rfind('.');
    const std::string ext = dot == std::string::npos ? "" : report.substr(dot);
    if (ext != ".png" && ext != ".svg") {
      ThrowOptionError("CalibrateOptions", "report", report, "a name ending in .png or .svg");
    }
  }
  if (pairs_g2_operator && source != CalibrationSource::kPairs) {
    ThrowOptionError("CalibrateOptions", "pairs_g2_operator", ToString(*pairs_g2_operator),
                     "unset unless the source is pairs (else detect.g2's operator measures)");
  }
  fit.Check();
}

std::vector<CalibrationCurveData> MeasureCalibrationCurves(const CalibrateOptions& options,
                                                           const SyntheticPointsRenderer& render) {
  switch (options.source) {
    case CalibrationSource::kPairs:
      return {{LoadCalibrationPairs(options.input),
               {{"source", "pairs"}, {"file", options.input}},
               {},
               ""}};
    case CalibrationSource::kImages:
      return {ImagesCurve(options)};
    case CalibrationSource::kSynthetic:
      return SyntheticCurves(options, render);
  }
  return {};
}

CalibrateSummary CalibrateFromFiles(const CalibrateOptions& options,
                                    const SyntheticPointsRenderer& render,
                                    const CurveFitted& fitted) {
  options.Check();
  const std::vector<CalibrationCurveData> curves = MeasureCalibrationCurves(options, render);
  CalibrateSummary summary;
  std::vector<CalibrationPoint> all_points;
  for (const CalibrationCurveData& curve : curves) {
    const Calibration cal = FitCurve(curve, options);
    all_points.insert(all_points.end(), curve.points.begin(), curve.points.end());
    if (fitted) fitted(curve, cal);
    summary.curves.push_back(cal);
  }
  summary.result =
      summary.curves.size() == 1
          ? summary.curves.front()
          : CalibrationClasses(summary.curves, {{"source", "synthetic"}, {"file", options.input}});
  WriteFileAtomic(options.out, CalibrationToJson(summary.result).dump(1) + "\n");
  summary.written.push_back(options.out);
  if (!options.points.empty()) {
    WriteFileAtomic(options.points, PointsCsv(all_points));
    summary.written.push_back(options.points);
  }
  if (!options.report.empty()) {
    const size_t dot = options.report.rfind('.');
    for (size_t k = 0; k < summary.curves.size(); ++k) {
      std::string path = options.report;
      if (summary.curves.size() > 1) {
        path = options.report.substr(0, dot) + "_" + curves[k].label + options.report.substr(dot);
      }
      WriteCalibrationReport(summary.curves[k], curves[k].points, path);
      summary.reports.push_back(path);
      summary.written.push_back(path);
    }
  }
  return summary;
}

}  // namespace fringe
