// fringe detect: one step's images to grains.json (and optionally grains.csv and an overlay).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "calibration/calibration.h"
#include "imaging/image_io.h"
#include "imaging/step_detector.h"
#include "pipeline/overlay.h"
#include "util/atomic_file.h"
#include "util/json_reader.h"

namespace fringe {
namespace {

std::vector<double> ParseRadii(const std::string& text) {
  std::vector<double> radii;
  size_t pos = 0;
  while (pos < text.size()) {
    const size_t comma = std::min(text.find(',', pos), text.size());
    const std::string item = text.substr(pos, comma - pos);
    try {
      size_t used = 0;
      radii.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw std::runtime_error("--radii " + text + ": '" + item + "' is not a number");
    }
    pos = comma + 1;
  }
  return radii;
}

}  // namespace

int RunDetect(int argc, char** argv) {
  CLI::App app(
      "Find grain centres (white image, or a dark-field polarized image alone), G2 (polarized) and "
      "orientation (UV) of one step. "
      "Images accept file:channel (red, green, blue, gray).",
      argv[0]);
  std::string white, polarized, uv, positions, config, out, csv, overlay, radii, calibration;
  int overlay_px = 2048;
  app.add_option("--white", white, "white-light image (centres)");
  app.add_option("--polarized", polarized, "image between crossed polarizers (G2)");
  app.add_option("--uv", uv, "UV image (orientation)");
  app.add_option("--positions", positions, "existing grains.json to take the centres from");
  app.add_option("--config", config,
                 "preset name (default, fast) or detection options JSON (docs/detect.md)");
  app.add_option("--calibration", calibration,
                 "calibration.json (fringe calibrate): adds pressure, pressure_sigma, energy");
  app.add_option("--radii", radii, "grain radii in px, e.g. 60,75 (overrides the config)");
  app.add_option("--out", out, "grains.json to write")->required();
  app.add_option("--csv", csv, "also write the table as CSV");
  app.add_option("--overlay", overlay, "also write an overlay PNG");
  app.add_option("--overlay-px", overlay_px, "longest side of the overlay, px")
      ->check(CLI::Range(64, 65535));

  return RunCommand(app, argc, argv, [&] {
    if (white.empty() && positions.empty() && polarized.empty()) {
      throw std::runtime_error("centres need --white, --polarized or --positions");
    }
    StepOptions options = StepOptionsFromConfig(config);
    if (!radii.empty()) {
      options.centres.radii_px = ParseRadii(radii);
      options.centres.diameters_mm.clear();
      try {
        options.centres.Check();
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error(std::string("--radii: ") + e.what());
      }
    }
    const auto start = std::chrono::steady_clock::now();
    StepImages images;
    nlohmann::json inputs = nlohmann::json::object();
    std::string first_name;
    cv::Size first_size;
    auto load = [&](const std::string& ref, const char* name, cv::Mat* m) {
      if (ref.empty()) return;
      *m = ReadImage(ref);
      CheckStepImage(ref, name, *m);
      if (first_name.empty()) {
        first_name = ref;
        first_size = m->size();
      } else if (m->size() != first_size) {
        throw std::runtime_error("images differ in size: " + first_name + " is " +
                                 std::to_string(first_size.width) + " x " +
                                 std::to_string(first_size.height) + " px, " + ref + " is " +
                                 std::to_string(m->cols) + " x " + std::to_string(m->rows) + " px");
      }
      inputs[name] = {
          {"file", ref}, {"width", m->cols}, {"height", m->rows}, {"channels", m->channels()}};
    };
    load(white, "white", &images.white);
    load(polarized, "polarized", &images.polarized);
    load(uv, "uv", &images.uv);
    std::vector<GrainRecord> given;
    if (!positions.empty()) {
      given = GrainsFromJson(LoadJsonFile(positions), positions);
      inputs["positions"] = positions;
    }
    const double read_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::optional<Calibration> cal;
    if (!calibration.empty()) {
      cal = CalibrationFromJson(LoadJsonFile(calibration), calibration);
      const std::string mismatch = G2OperatorMismatch(*cal, options.g2.gradient_operator);
      if (!mismatch.empty()) throw std::runtime_error(calibration + ": " + mismatch);
      if (images.polarized.empty()) {
        throw std::runtime_error("--calibration needs --polarized (pressure comes from G2)");
      }
      inputs["calibration"] = calibration;
    }
    StepResult result = DetectStep(images, options, positions.empty() ? nullptr : &given);
    int out_of_range = 0;
    if (cal) out_of_range = ApplyCalibration(*cal, options.g2.gradient_operator, &result.grains);
    const double total_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    WriteFileAtomic(out, GrainsToJson(result, options, inputs).dump(1) + "\n");
    if (!csv.empty()) WriteFileAtomic(csv, GrainsToCsv(result.grains));
    if (!overlay.empty()) {
      const cv::Mat& base = !images.white.empty()       ? images.white
                            : !images.polarized.empty() ? images.polarized
                                                        : images.uv;
      if (base.empty()) throw std::runtime_error("--overlay needs at least one image");
      WriteImage(overlay, DrawOverlay(base, result.grains, overlay_px));
    }

    int edge = 0, with_g2 = 0, with_theta = 0;
    for (const GrainRecord& g : result.grains) {
      edge += g.edge;
      with_g2 += g.g2.has_value();
      with_theta += g.theta_rad.has_value();
    }
    std::printf("grains     %zu (%d cut by the edge), size classes", result.grains.size(), edge);
    for (double r : result.class_radii_px) std::printf(" %.2f", r);
    std::printf(" px%s\n", result.radii_estimated ? " (estimated)" : "");
    if (result.detection) {
      const DetectionResult& d = *result.detection;
      std::printf(
          "centres    %s mode, %s grains, explained %.3f, purity %.3f, rim support %.3f%s\n",
          ToString(d.mode).c_str(), d.polarity.c_str(), d.quality.explained, d.quality.purity,
          d.quality.rim_support, d.quality.Poor() ? ": poor_detection" : "");
    }
    std::printf("measured   G2 for %d, theta for %d grains\n", with_g2, with_theta);
    if (cal) {
      std::printf("pressure   for %d grains (%s model), %d out of the calibrated G2 range\n",
                  with_g2 - out_of_range, ToString(cal->model).c_str(), out_of_range);
    }
    for (const std::string& w : result.warnings) std::printf("warning    %s\n", w.c_str());
    std::printf("wrote      %s%s%s%s%s\n", out.c_str(), csv.empty() ? "" : ", ", csv.c_str(),
                overlay.empty() ? "" : ", ", overlay.c_str());
    std::printf("time       %.3f s reading, %.3f s measuring\n", read_s, total_s - read_s);
  });
}

}  // namespace fringe
