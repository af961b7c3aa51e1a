// fringe calibrate: G^2 -> pressure from pairs, images of loaded grains, or rendered disks
// (pipeline/calibrate.h).
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "pipeline/calibrate.h"
#include "studies/synthetic_calibration.h"
#include "util/json_reader.h"

namespace fringe {
namespace {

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

// The rendered disks' points (studies/synthetic_calibration.h) as the library asks for them.
std::vector<CalibrationPoint> RenderDisks(const CalibrationOptics& optics,
                                          const G2Options& g2,
                                          int* saturated) {
  std::vector<SyntheticDisk> disks;
  std::vector<CalibrationPoint> points = RenderCalibrationPoints(optics, g2, &disks);
  for (const SyntheticDisk& disk : disks) *saturated += disk.saturated;
  return points;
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
    CalibrateOptions o;
    o.report = report;
    if (!report.empty()) {
      const size_t dot = report.rfind('.');
      const std::string ext = dot == std::string::npos ? "" : report.substr(dot);
      if (ext != ".png" && ext != ".svg") {
        throw std::runtime_error("--report " + report + ": must end in .png or .svg");
      }
    }
    const int sources = !pairs.empty() + !images.empty() + !synthetic.empty();
    if (sources != 1) {
      throw std::runtime_error("give exactly one of --pairs, --images, --synthetic (got " +
                               std::to_string(sources) + ")");
    }
    o.source = !pairs.empty()    ? CalibrationSource::kPairs
               : !images.empty() ? CalibrationSource::kImages
                                 : CalibrationSource::kSynthetic;
    o.input = !pairs.empty() ? pairs : !images.empty() ? images : synthetic;
    if (!fit_config.empty())
      o.fit = CalibrationOptionsFromJson(LoadJsonFile(fit_config), fit_config);
    if (!model.empty()) o.fit.model = CalibrationModelFromString(model);
    if (bootstrap >= 0) o.fit.bootstrap = bootstrap;
    if (seed >= 0) o.fit.seed = static_cast<std::uint64_t>(seed);
    try {
      o.fit.Check();
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("--bootstrap/--fit: ") + e.what());
    }
    if (!config.empty()) o.detect = StepOptionsFromConfig(config);
    o.detect_config = config;
    if (!g2_operator.empty() && pairs.empty()) {
      throw std::runtime_error(
          "--g2-operator is for --pairs; with --images and --synthetic the "
          "operator is the --config's g2.gradient_operator");
    }
    if (!g2_operator.empty()) o.pairs_g2_operator = GradientOperatorFromString(g2_operator);
    o.out = out;
    o.points = points_out;
    const CalibrateSummary s = CalibrateFromFiles(
        o, RenderDisks, [&](const CalibrationCurveData& curve, const Calibration& cal) {
          if (!curve.label.empty()) {
            std::printf("class      %s mm: radius %.4g px\n", curve.label.substr(1).c_str(),
                        *curve.radius_px);
          }
          PrintCalibration(cal, curve.points.size(), o.fit);
        });
    std::string reports;
    for (const std::string& path : s.reports) reports += ", " + path;
    std::printf("wrote      %s%s%s%s\n", out.c_str(), reports.c_str(),
                points_out.empty() ? "" : ", ", points_out.c_str());
  });
}

}  // namespace fringe
