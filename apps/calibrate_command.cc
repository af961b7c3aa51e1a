// fringe calibrate: G^2 -> pressure from pairs, images of loaded grains, or rendered disks.
#include <cstdio>
#include <filesystem>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "apps/calibration_report.h"
#include "apps/command_util.h"
#include "apps/commands.h"
#include "apps/synthetic_calibration.h"
#include "calibration/calibration.h"
#include "calibration/calibration_data.h"
#include "imaging/step_detector.h"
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

// The fit's summary lines on stdout.
void PrintCalibration(const Calibration& cal, size_t points, const CalibrationOptions& options) {
  std::printf("points     %zu (%d used, %d beyond the valid range)\n", points, cal.points_used,
              cal.points_excluded);
  std::printf("operator   %s\n", cal.g2_operator ? ToString(*cal.g2_operator).c_str() : "unknown");
  std::printf("model      %s", ToString(cal.model).c_str());
  for (const CalibrationParameter& p : cal.parameters) {
    std::printf("  %s = %.6g", p.name.c_str(), p.value);
    if (p.ci_low) std::printf(" [%.6g, %.6g]", *p.ci_low, *p.ci_high);
  }
  std::printf("\n");
  std::printf("fit        R^2 = %.5f, RMSE = %.4g %s, scatter sigma = %.4g %s\n", cal.r_squared,
              cal.rmse, options.pressure_unit.c_str(), cal.scatter_sigma,
              options.pressure_unit.c_str());
  for (const ModelScore& s : cal.scores) {
    if (s.usable) {
      if (options.cv_relative) {
        std::printf("cv         %-9s RMS relative error %.2f %%\n", ToString(s.model).c_str(),
                    100.0 * s.cv_rmse);
      } else {
        std::printf("cv         %-9s RMSE %.4g %s\n", ToString(s.model).c_str(), s.cv_rmse,
                    options.pressure_unit.c_str());
      }
    } else {
      std::printf("cv         %-9s unusable: %s\n", ToString(s.model).c_str(), s.reason.c_str());
    }
  }
  std::printf("valid G2   [%.6g, %.6g] %s%s\n", cal.g2_min, cal.g2_max, options.g2_unit.c_str(),
              cal.saturation_detected ? " (saturation detected)" : "");
  for (const std::string& w : cal.warnings) std::printf("warning    %s\n", w.c_str());
}

}  // namespace

int RunCalibrate(int argc, char** argv) {
  CLI::App app(
      "Fit G2 against pressure (docs/calibration.md). Give exactly one of --pairs, --images, "
      "--synthetic.",
      argv[0]);
  std::string pairs, images, synthetic, config, fit_config, out, report, points_out, model,
      g2_operator;
  int bootstrap = -1;
  long long seed = -1;
  app.add_option("--pairs", pairs, "CSV with columns g2,pressure[,sigma]");
  app.add_option("--g2-operator", g2_operator,
                 "with --pairs: the operator that measured their G2 (four_direction, central, "
                 "sobel, scharr), recorded so the calibration refuses G2 of another")
      ->check(CLI::IsMember({"four_direction", "central", "sobel", "scharr"}));
  app.add_option("--images", images,
                 "calibration images with known loads (fringe.calibration_images/1)");
  app.add_option("--synthetic", synthetic, "optics.json: render disks under known loads");
  app.add_option("--config", config,
                 "detection options JSON or a preset (default, fast), as for fringe detect");
  app.add_option("--fit", fit_config, "fit options JSON (CalibrationOptions)");
  app.add_option("--model", model, "linear, affine, power, monotone or auto (overrides --fit)")
      ->check(CLI::IsMember({"linear", "affine", "power", "monotone", "auto"}));
  app.add_option("--bootstrap", bootstrap, "bootstrap resamples (0 or 20..1e6)");
  app.add_option("--seed", seed, "bootstrap and cross-validation seed")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--out", out, "calibration.json to write")->required();
  app.add_option("--report", report, "also write the report plot (.png or .svg)");
  app.add_option("--points", points_out, "also write the (G2, P) points used as CSV");

  return RunCommand(app, argc, argv, [&] {
    // The report's format, checked before anything is written; with one curve per diameter
    // each gets its own file, the label before the extension (report_d12.7.png).
    const size_t report_dot = report.rfind('.');
    if (!report.empty()) {
      const std::string ext = report_dot == std::string::npos ? "" : report.substr(report_dot);
      if (ext != ".png" && ext != ".svg") {
        throw std::runtime_error("--report " + report + ": must end in .png or .svg");
      }
    }
    const int sources = !pairs.empty() + !images.empty() + !synthetic.empty();
    if (sources != 1) {
      throw std::runtime_error("give exactly one of --pairs, --images, --synthetic (got " +
                               std::to_string(sources) + ")");
    }
    CalibrationOptions options;
    if (!fit_config.empty())
      options = CalibrationOptionsFromJson(LoadJsonFile(fit_config), fit_config);
    if (!model.empty()) options.model = CalibrationModelFromString(model);
    if (bootstrap >= 0) options.bootstrap = bootstrap;
    if (seed >= 0) options.seed = static_cast<std::uint64_t>(seed);
    try {
      options.Check();
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("--bootstrap/--fit: ") + e.what());
    }
    StepOptions step;
    if (!config.empty()) step = StepOptionsFromConfig(config);
    if (!g2_operator.empty() && pairs.empty()) {
      throw std::runtime_error(
          "--g2-operator is for --pairs; with --images and --synthetic the "
          "operator is the --config's g2.gradient_operator");
    }

    // One or more curves (a synthetic calibration with diameters_mm makes one per diameter).
    struct Curve {
      std::vector<CalibrationPoint> points;
      nlohmann::json data;
      std::optional<double> radius_px;
      std::string label;  // "" for a single curve
    };
    std::vector<Curve> curves;
    if (!pairs.empty()) {
      curves.push_back(
          {LoadCalibrationPairs(pairs), {{"source", "pairs"}, {"file", pairs}}, {}, ""});
    } else if (!images.empty()) {
      const CalibrationImageSet set = LoadCalibrationImageSet(images);
      int saturated = 0;
      Curve c;
      c.points = MeasureCalibrationImages(set, step, &saturated);
      c.data = {{"source", "images"},
                {"file", images},
                {"images", set.images.size()},
                {"grains_with_saturated_pixels", saturated},
                {"g2_options", G2OptionsToJson(step.g2)}};
      if (!config.empty()) c.data["detect_config"] = config;
      curves.push_back(c);
    } else {
      const CalibrationOptics optics =
          CalibrationOpticsFromJson(LoadJsonFile(synthetic), synthetic);
      const std::vector<double> diameters = optics.diameters_mm.empty()
                                                ? std::vector<double>{optics.diameter_mm}
                                                : optics.diameters_mm;
      for (double d : diameters) {
        CalibrationOptics o = optics;
        o.diameter_mm = d;
        o.diameters_mm.clear();
        try {
          o.Check();
        } catch (const std::invalid_argument& e) {
          throw std::runtime_error(synthetic + ": diameters_mm " + FormatValue(d) + ": " +
                                   e.what());
        }
        std::vector<SyntheticDisk> disks;
        Curve c;
        c.points = RenderCalibrationPoints(o, step.g2, &disks);
        int saturated = 0;
        for (const SyntheticDisk& disk : disks) saturated += disk.saturated;
        c.data = {{"source", "synthetic"},
                  {"file", synthetic},
                  {"optics", CalibrationOpticsToJson(o)},
                  {"grains_with_saturated_pixels", saturated},
                  {"g2_options", G2OptionsToJson(step.g2)}};
        c.radius_px = o.RadiusPx();
        if (diameters.size() > 1) c.label = "d" + FormatValue(d);
        curves.push_back(c);
      }
    }

    std::vector<Calibration> fitted;
    std::vector<CalibrationPoint> all_points;
    for (const Curve& curve : curves) {
      Calibration cal = FitCalibration(curve.points, options);
      nlohmann::json data = curve.data;
      data["points"] = curve.points.size();
      data["g2_range"] = cal.data_summary["g2_range"];
      data["pressure_range"] = cal.data_summary["pressure_range"];
      data["weighted"] = cal.data_summary["weighted"];
      cal.data_summary = data;
      cal.radius_px = curve.radius_px;
      if (!pairs.empty()) {
        if (!g2_operator.empty()) {
          cal.g2_operator = GradientOperatorFromString(g2_operator);
        } else {
          cal.warnings.push_back(
              "the G2 operator of the pairs is not known (no --g2-operator): the calibration "
              "accepts G2 of any operator");
        }
      } else {
        cal.g2_operator = step.g2.gradient_operator;
      }
      all_points.insert(all_points.end(), curve.points.begin(), curve.points.end());
      if (!curve.label.empty()) {
        std::printf("class      %s mm: radius %.4g px\n", curve.label.substr(1).c_str(),
                    *curve.radius_px);
      }
      PrintCalibration(cal, curve.points.size(), options);
      fitted.push_back(cal);
    }
    const Calibration result =
        fitted.size() == 1
            ? fitted.front()
            : CalibrationClasses(fitted, {{"source", "synthetic"}, {"file", synthetic}});
    WriteFileAtomic(out, CalibrationToJson(result).dump(1) + "\n");
    if (!points_out.empty()) WriteFileAtomic(points_out, PointsCsv(all_points));
    std::string reports;
    if (!report.empty()) {
      for (size_t k = 0; k < fitted.size(); ++k) {
        std::string path = report;
        if (fitted.size() > 1) {
          path = report.substr(0, report_dot) + "_" + curves[k].label + report.substr(report_dot);
        }
        WriteCalibrationReport(fitted[k], curves[k].points, path);
        reports += ", " + path;
      }
    }
    std::printf("wrote      %s%s%s%s\n", out.c_str(), reports.c_str(),
                points_out.empty() ? "" : ", ", points_out.c_str());
  });
}

}  // namespace fringe
