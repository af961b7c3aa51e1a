// fringe synth calibration-study: what a lab learns before buying a camera. Disks in diametral
// compression are rendered at each camera scale, blur and noise over loads from 0.01 N to past
// saturation; each G2 model is fitted on one set of renders and tested on renders with other
// noise; the table says where the response saturates, where a linear law holds within the
// tolerance, and how well each model predicts P inside its valid range.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "apps/synthetic_calibration.h"
#include "calibration/calibration.h"
#include "pipeline/plot.h"
#include "util/atomic_file.h"

namespace fringe {
namespace {

std::vector<double> ParseList(const std::string& text, const char* option) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw std::runtime_error(std::string(option) + " " + text + ": '" + item +
                               "' is not a number");
    }
  }
  if (v.empty()) throw std::runtime_error(std::string(option) + ": empty list");
  return v;
}

struct ModelResult {
  CalibrationModel model;
  bool fitted = false;
  std::string reason;
  double median_error = 0.0;  // |P_pred - P| / P over test points inside the valid range
  double max_error = 0.0;
  int tested = 0;
  int out_of_range = 0;
};

struct AccurateRange {
  bool found = false;
  double force_lo_N = 0, force_hi_N = 0, pressure_lo = 0, pressure_hi = 0;
  double max_error = 0;
};

// The widest run of consecutive loads (ratio F_hi / F_lo, at least 3 loads) on which `model`
// fitted to the run's training points predicts every test point of the run within `tolerance`.
// Test load i lies halfway (in log) between training loads i and i + 1, with other noise.
AccurateRange FindAccurateRange(CalibrationModel model,
                                const std::vector<double>& forces,
                                const std::vector<CalibrationPoint>& train,
                                const std::vector<CalibrationPoint>& test,
                                int repeats,
                                double tolerance) {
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

std::string FormatRange(const AccurateRange& r) {
  if (!r.found) return "none";
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.3g – %.3g (×%.3g)", r.force_lo_N, r.force_hi_N,
                r.force_hi_N / r.force_lo_N);
  return buf;
}

}  // namespace

int RunSynthCalibrationStudy(int argc, char** argv) {
  CLI::App app(
      "Render disks in diametral compression at several camera scales, blurs and noise levels, "
      "fit every G2 model and report where each holds (docs/calibration.md).",
      argv[0]);
  std::string out, scales = "3,5,9.4,15", blurs = "0.7,1.5", noises = "0.005,0.02";
  int forces = 20, repeats = 2;
  double tolerance = 0.05, force_min = 0.01, diameter = 15.875;
  app.add_option("--out", out, "folder for study.md and study.json")->required();
  app.add_option("--px-per-mm", scales, "camera scales, px/mm (comma-separated)");
  app.add_option("--blur", blurs, "blur sigmas, px (comma-separated)");
  app.add_option("--noise", noises, "noise sigmas, fraction of full scale (comma-separated)");
  app.add_option("--forces", forces, "loads per configuration, log-spaced")
      ->check(CLI::Range(4, 1000));
  app.add_option("--force-min", force_min, "smallest load, N")->check(CLI::PositiveNumber);
  app.add_option("--repeats", repeats, "renders per load and set (fit set, test set)")
      ->check(CLI::Range(1, 100));
  app.add_option("--diameter-mm", diameter, "disk diameter, mm")->check(CLI::PositiveNumber);
  app.add_option("--tolerance", tolerance, "relative error defining the linear range")
      ->check(CLI::Range(1e-4, 1.0));

  return RunCommand(app, argc, argv, [&] {
    const std::vector<double> s = ParseList(scales, "--px-per-mm");
    const std::vector<double> b = ParseList(blurs, "--blur");
    const std::vector<double> z = ParseList(noises, "--noise");
    std::filesystem::create_directories(out);
    nlohmann::json rows = nlohmann::json::array();
    plot::Figure fig;
    fig.title =
        "G2 of a disk in diametral compression (D = " + std::to_string(diameter).substr(0, 6) +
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
       << tolerance * 100 << " % by: linear | affine | power | monotone | linear law: P (N/m) |\n"
       << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (double scale : s) {
      for (double blur : b) {
        for (double noise : z) {
          CalibrationOptics optics;
          optics.px_per_mm = scale;
          optics.diameter_mm = diameter;
          optics.blur_sigma_px = blur;
          optics.noise_sigma = noise;
          optics.force_min_N = force_min;
          optics.forces = forces;
          optics.repeats = repeats;
          optics.seed = 1;
          optics.Check();
          std::vector<SyntheticDisk> disks;
          const std::vector<CalibrationPoint> train =
              RenderCalibrationPoints(optics, G2Options{}, &disks);
          // Test loads halfway (in log) between the training loads, with other noise.
          CalibrationOptics test_optics = optics;
          test_optics.seed = 1000003;
          {
            const std::vector<double> fl = optics.Forces();
            const double half = std::sqrt(fl[1] / fl[0]);
            test_optics.force_min_N = fl.front() * half;
            test_optics.force_max_N = fl.back() / half;
            test_optics.forces = forces - 1;
          }
          const std::vector<CalibrationPoint> test =
              RenderCalibrationPoints(test_optics, G2Options{});
          const std::vector<double> f = optics.Forces();
          // Peak of the G2 response.
          size_t peak = 0;
          double peak_g = -1;
          for (size_t i = 0; i < f.size(); ++i) {
            double mean = 0;
            for (int k = 0; k < repeats; ++k) mean += train[i * repeats + k].g2 / repeats;
            if (mean > peak_g) {
              peak_g = mean;
              peak = i;
            }
          }
          nlohmann::json row = {{"px_per_mm", scale},
                                {"radius_px", optics.RadiusPx()},
                                {"blur_sigma_px", blur},
                                {"noise_sigma", noise},
                                {"force_max_N", optics.MaxForceN()},
                                {"g2_peak_force_N", f[peak]},
                                {"g2_peak", peak_g}};
          CalibrationOptions auto_opts;
          auto_opts.bootstrap = 0;
          std::string auto_model = "-";
          double valid_end_force = 0;
          try {
            const Calibration c = FitCalibration(train, auto_opts);
            auto_model = ToString(c.model);
            for (size_t i = 0; i < c.bins.size(); ++i) {
              if (c.bins[i].kept) valid_end_force = f[std::min(i, f.size() - 1)];
            }
            row["auto_model"] = auto_model;
            row["valid_g2_max"] = c.g2_max;
          } catch (const std::invalid_argument& e) {
            row["auto_error"] = e.what();
          }
          row["valid_end_force_N"] = valid_end_force;
          std::vector<ModelResult> results;
          for (CalibrationModel m : {CalibrationModel::kLinear, CalibrationModel::kAffine,
                                     CalibrationModel::kPower, CalibrationModel::kMonotone}) {
            ModelResult r;
            r.model = m;
            CalibrationOptions o;
            o.model = m;
            o.bootstrap = 0;
            try {
              const Calibration c = FitCalibration(train, o);
              r.fitted = true;
              std::vector<double> errors;
              // Only loads inside the calibrated load range are a fair test.
              double kept_hi = 0;
              for (const BinSummary& bin : c.bins) {
                if (bin.kept) kept_hi = bin.pressure;
              }
              for (const CalibrationPoint& p : test) {
                const Prediction pr = c.Predict(p.g2);
                if (!pr.pressure || p.pressure > kept_hi * 1.0001) {
                  ++r.out_of_range;
                  continue;
                }
                errors.push_back(std::fabs(*pr.pressure - p.pressure) / p.pressure);
              }
              r.tested = static_cast<int>(errors.size());
              if (!errors.empty()) {
                std::sort(errors.begin(), errors.end());
                r.median_error = errors[errors.size() / 2];
                r.max_error = errors.back();
              }
            } catch (const std::invalid_argument& e) {
              r.reason = e.what();
            }
            results.push_back(r);
            nlohmann::json mj = {{"fitted", r.fitted}};
            if (r.fitted) {
              mj["median_relative_error"] = r.median_error;
              mj["max_relative_error"] = r.max_error;
              mj["tested"] = r.tested;
              mj["out_of_range"] = r.out_of_range;
            } else {
              mj["reason"] = r.reason;
            }
            row["models"][ToString(m)] = mj;
          }
          std::vector<AccurateRange> ranges;
          for (CalibrationModel m : {CalibrationModel::kLinear, CalibrationModel::kAffine,
                                     CalibrationModel::kPower, CalibrationModel::kMonotone}) {
            ranges.push_back(FindAccurateRange(m, f, train, test, repeats, tolerance));
            const AccurateRange& r = ranges.back();
            if (r.found) {
              row["models"][ToString(m)]["accurate_range"] = {{"force_lo_N", r.force_lo_N},
                                                              {"force_hi_N", r.force_hi_N},
                                                              {"pressure_lo", r.pressure_lo},
                                                              {"pressure_hi", r.pressure_hi},
                                                              {"max_relative_error", r.max_error}};
            }
          }
          const AccurateRange& lin = ranges[0];
          {
            std::vector<double> fx, gy, lx, ly;
            for (size_t i = 0; i < f.size(); ++i) {
              double mean = 0;
              for (int k = 0; k < repeats; ++k) mean += train[i * repeats + k].g2 / repeats;
              fx.push_back(f[i]);
              gy.push_back(mean);
              if (lin.found && f[i] >= lin.force_lo_N * (1 - 1e-9) &&
                  f[i] <= lin.force_hi_N * (1 + 1e-9)) {
                lx.push_back(f[i]);
                ly.push_back(mean);
              }
            }
            // One colour per camera scale; solid for the first blur, dashed for others.
            const plot::Color c = plot::PaletteColor(
                static_cast<int>(std::find(s.begin(), s.end(), scale) - s.begin()));
            if (noise == z.front()) {
              char label[96];
              std::snprintf(label, sizeof label, "%.3g px/mm, blur %.2g px", scale, blur);
              plot::Series& line = panel.AddLine(fx, gy, label);
              line.color = c;
              line.dashed = blur != b.front();
              plot::Series& m = panel.AddMarkers(lx, ly);
              m.color = c;
              m.marker = plot::Marker::kCircle;
              m.marker_size = 3.0;
            }
          }
          nlohmann::json points = nlohmann::json::array();
          for (size_t i = 0; i < train.size(); ++i) {
            points.push_back({{"force_N", disks[i].force_N},
                              {"pressure", train[i].pressure},
                              {"g2", train[i].g2},
                              {"center_fringe_order", disks[i].center_fringe_order},
                              {"unresolved_pixels", disks[i].unresolved_pixels}});
          }
          row["points"] = points;
          rows.push_back(row);

          char buf[512];
          std::snprintf(buf, sizeof buf, "| %.3g | %.1f | %.2g | %.3g | %.3g | %.3g | %s | ", scale,
                        optics.RadiusPx(), blur, noise, f[peak], valid_end_force,
                        auto_model.c_str());
          md << buf;
          for (const AccurateRange& r : ranges) md << FormatRange(r) << " | ";
          if (lin.found) {
            std::snprintf(buf, sizeof buf, "%.3g – %.3g |", lin.pressure_lo, lin.pressure_hi);
            md << buf;
          } else {
            md << "– |";
          }
          md << "\n";
          std::printf(
              "px/mm %-5.3g blur %-4.2g noise %-6.3g  G2 peak at %.3g N, linear within "
              "tolerance %s N, monotone %s N\n",
              scale, blur, noise, f[peak], FormatRange(lin).c_str(),
              FormatRange(ranges[3]).c_str());
          std::fflush(stdout);
        }
      }
    }
    const nlohmann::json study = {{"schema", "fringe.calibration_study/1"},
                                  {"tolerance", tolerance},
                                  {"forces", forces},
                                  {"repeats", repeats},
                                  {"force_min_N", force_min},
                                  {"diameter_mm", diameter},
                                  {"rows", rows}};
    WriteFileAtomic(out + "/study.json", study.dump(1) + "\n");
    WriteFileAtomic(out + "/study.md", md.str());
    plot::SaveFigure(fig, out + "/study.png");
    std::printf("wrote      %s/study.md, %s/study.json, %s/study.png\n", out.c_str(), out.c_str(),
                out.c_str());
  });
}

}  // namespace fringe
