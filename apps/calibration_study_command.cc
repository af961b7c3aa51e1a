// fringe synth calibration-study: what a lab learns before buying a camera
// (studies/calibration_study.h). Parses the lists, prints a line per configuration as it is done
// and writes study.md, study.json and study.png.
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "pipeline/plot.h"
#include "studies/calibration_study.h"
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

}  // namespace

int RunSynthCalibrationStudy(int argc, char** argv) {
  CLI::App app(
      "Render disks in diametral compression at several camera scales, blurs and noise levels, "
      "fit every G2 model and report where each holds (docs/calibration.md).",
      argv[0]);
  CalibrationStudyOptions options;
  std::string out, scales = "3,5,9.4,15", blurs = "0.7,1.5", noises = "0.005,0.02";
  app.add_option("--out", out, "folder for study.md and study.json")->required();
  app.add_option("--px-per-mm", scales, "camera scales, px/mm (comma-separated)");
  app.add_option("--blur", blurs, "blur sigmas, px (comma-separated)");
  app.add_option("--noise", noises, "noise sigmas, fraction of full scale (comma-separated)");
  app.add_option("--forces", options.forces, "loads per configuration, log-spaced")
      ->check(CLI::Range(4, 1000));
  app.add_option("--force-min", options.force_min_N, "smallest load, N")
      ->check(CLI::PositiveNumber);
  app.add_option("--repeats", options.repeats, "renders per load and set (fit set, test set)")
      ->check(CLI::Range(1, 100));
  app.add_option("--diameter-mm", options.diameter_mm, "disk diameter, mm")
      ->check(CLI::PositiveNumber);
  app.add_option("--tolerance", options.tolerance, "relative error defining the linear range")
      ->check(CLI::Range(1e-4, 1.0));

  return RunCommand(app, argc, argv, [&] {
    options.px_per_mm = ParseList(scales, "--px-per-mm");
    options.blur_sigma_px = ParseList(blurs, "--blur");
    options.noise_sigma = ParseList(noises, "--noise");
    options.row_done = [](const CalibrationStudyRow& row) {
      std::printf(
          "px/mm %-5.3g blur %-4.2g noise %-6.3g  G2 peak at %.3g N, linear within "
          "tolerance %s N, monotone %s N\n",
          row.px_per_mm, row.blur_sigma_px, row.noise_sigma, row.g2_peak_force_N,
          FormatRange(row.ranges[0]).c_str(), FormatRange(row.ranges[3]).c_str());
      std::fflush(stdout);
    };
    std::filesystem::create_directories(out);
    const CalibrationStudyResult result = RunCalibrationStudy(options);
    WriteFileAtomic(out + "/study.json", result.study.dump(1) + "\n");
    WriteFileAtomic(out + "/study.md", result.markdown);
    plot::SaveFigure(result.figure, out + "/study.png");
    std::printf("wrote      %s/study.md, %s/study.json, %s/study.png\n", out.c_str(), out.c_str(),
                out.c_str());
  });
}

}  // namespace fringe
