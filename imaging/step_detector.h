// One shear step's images to a table of grains: centres from the white image (or given
// positions), G^2 from the polarized image, orientation from the UV image. Each image is
// optional; what was not measured is absent (std::nullopt), never 0.
#ifndef FRINGE_IMAGING_STEP_DETECTOR_H_
#define FRINGE_IMAGING_STEP_DETECTOR_H_

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "imaging/disk_finder.h"
#include "imaging/grain_g2.h"
#include "imaging/orientation.h"

namespace fringe {

// All options of a step. In JSON (a --config file) the centre-finding options are top-level
// keys (radii_px, diameters_mm, px_per_mm, threshold, ...), the others under "g2" and
// "orientation".
struct StepOptions {
  DetectOptions centres;
  G2Options g2;
  OrientationOptions orientation;

  void Check() const;
};
nlohmann::json StepOptionsToJson(const StepOptions& options);
StepOptions StepOptionsFromJson(const nlohmann::json& json, const std::string& source);

// Named presets, for `--config NAME` (anything that is not a preset name is a file path):
// "default" is StepOptions{} exactly; "fast" trades accuracy for time, knob by knob where
// `fringe bench accuracy` measured the trade worthwhile (both lie on the Pareto front of each
// stage's sweep: README "Accuracy and speed"). Names in the order listed here.
const std::vector<std::string>& StepOptionsPresetNames();
bool IsStepOptionsPreset(const std::string& name);
// Throws std::invalid_argument "unknown preset '<name>' (known: default, fast)".
StepOptions StepOptionsPreset(const std::string& name);
// `--config` of every command that detects: empty gives the defaults, a preset name the preset,
// anything else is read as a StepOptions JSON file (errors name the file and the field).
StepOptions StepOptionsFromConfig(const std::string& name_or_path);

struct GrainRecord {
  int id = 0;
  double x_px = 0.0;
  double y_px = 0.0;
  double radius_px = 0.0;
  int size_class = 0;
  bool edge = false;                 // cut by the image border
  std::optional<double> g2;          // mean G^2 (noise-corrected), 1/px^2
  std::optional<double> g2_sum;      // sum over the mask, 1/px^2
  std::optional<int64_t> g2_pixels;  // mask pixels
  bool saturated = false;
  std::optional<double> theta_rad;  // [0, pi)
  std::optional<double> theta_confidence;
  bool no_bar = false;
  bool ambiguous_bar = false;
  bool bar_clipped = false;
  // From a calibration (calibration/), when one was applied; pressure in the calibration's unit.
  std::optional<double> pressure;        // P(G^2)
  std::optional<double> pressure_sigma;  // 1-sigma prediction uncertainty of P
  std::optional<double> energy;          // e = P^2
  bool out_of_range = false;             // G^2 outside the calibration's valid range: no P

  std::vector<std::string> Flags() const;  // "edge", "saturated", "no_bar", ...
};

struct StepImages {
  cv::Mat white;      // empty if not given
  cv::Mat polarized;  // empty if not given
  cv::Mat uv;         // empty if not given
};

struct StepResult {
  std::vector<GrainRecord> grains;
  std::vector<double> class_radii_px;
  bool radii_estimated = false;
  std::optional<DetectionResult> detection;  // present when centres came from the white image
  std::optional<G2Summary> g2_summary;       // present when G^2 was measured
  std::vector<std::string> warnings;
};

// Refuses an image read from `reference` that cannot be the step's `role` ("white",
// "polarized" or "uv"), with a std::runtime_error naming the reference: the polarized and UV
// images must be gray, since G^2 and the bar are measured on one channel and which channel
// carries them depends on the light, so none is picked silently ("name a channel, e.g.
// frame.png:green"); the white image may be gray or colour. Called where the images are read,
// before any measurement.
void CheckStepImage(const std::string& reference, const std::string& role, const cv::Mat& image);

// Measures one step. Centres come from images.white, or, when `positions` is given, from it
// (only their geometry: id, centre, radius, size class, edge; G^2 and theta are measured afresh
// at those circles). Throws std::invalid_argument when neither
// is available or when the given images differ in size.
StepResult DetectStep(const StepImages& images,
                      const StepOptions& options,
                      const std::vector<GrainRecord>* positions = nullptr);

// grains.json ("schema": "fringe.grains/1") and back. `inputs` names each image's reference and
// size; `options` are written as used.
nlohmann::json GrainsToJson(const StepResult& result,
                            const StepOptions& options,
                            const nlohmann::json& inputs);
// Reads every field back, measurements and flags included (g4 is derived from g2, not stored).
std::vector<GrainRecord> GrainsFromJson(const nlohmann::json& json, const std::string& source);
// The operator that made a grains.json's G^2: its "g2_operator" (written whenever G^2 was
// measured), else, in a file from before that key, its options' g2.gradient_operator; nullopt
// when neither is there. Throws std::runtime_error naming `source` for an unknown name.
std::optional<GradientOperator> G2OperatorFromGrainsJson(const nlohmann::json& json,
                                                         const std::string& source);
// True when a grains.json's detection self-check ("quality": {"flags"}) says poor_detection.
bool GrainsJsonPoorDetection(const nlohmann::json& json);
// The CSV of grains.csv: one header line, one grain a row; unmeasured fields empty.
std::string GrainsToCsv(const std::vector<GrainRecord>& grains);

}  // namespace fringe

#endif  // FRINGE_IMAGING_STEP_DETECTOR_H_
