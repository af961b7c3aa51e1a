// The experiment manifest, "schema": "fringe.experiment/1" (docs/tracking.md): the cell scale and,
// per shear step, its index, strain, direction, optional wall positions, and either its images or
// its grains.json. Paths are relative to the manifest's folder. The reader is strict: unknown
// keys, wrong types and out-of-range values throw std::runtime_error naming the file and the JSON
// pointer ("exp.json: /steps/3/direction = 0: must be +1 or -1").
#ifndef FRINGE_TRACKING_EXPERIMENT_H_
#define FRINGE_TRACKING_EXPERIMENT_H_

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace fringe {

// Cell walls in image px (x_left < x_right, y_top < y_bottom).
struct Walls {
  double x_left = 0.0;
  double x_right = 0.0;
  double y_top = 0.0;
  double y_bottom = 0.0;
};

// A step's images as image references (imaging/image_io.h: "file" or "file:channel"), relative to
// the manifest as written; empty = not given. `white` is required (it gives the centres).
struct StepImageRefs {
  std::string white;
  std::string polarized;
  std::string uv;
};

struct ExperimentStep {
  int index = 0;        // >= 0, strictly increasing along the manifest
  double strain = 0.0;  // signed, as the rig reports it
  // +1 or -1: the sign of the strain change that led to this step (at the first step, of the
  // change that follows). A step's strain never moves against its direction (zero-strain steps
  // are fine).
  int direction = 1;
  bool reversal = false;  // derived (not stored): direction differs from the previous step's
  std::optional<Walls> walls;
  std::string grains;  // grains.json (fringe.grains/1) reference; empty when `images` is given
  std::optional<StepImageRefs> images;  // exactly one of `grains` and `images`
};

struct Experiment {
  double px_per_mm = 0.0;             // camera scale, > 0
  std::vector<ExperimentStep> steps;  // at least one
  nlohmann::json metadata;  // optional free-form "metadata" object (e.g. the generator's options)
  std::string base_dir;     // folder the paths are relative to (not stored; "" = current folder)
};

// Sets every step's `reversal` from the directions.
void DeriveReversals(std::vector<ExperimentStep>* steps);

// Parses and validates a manifest; `base_dir` is where its relative paths point.
Experiment ExperimentFromJson(const nlohmann::json& json,
                              const std::string& source,
                              const std::string& base_dir);
// Reads a manifest file; paths are relative to its folder.
Experiment LoadExperiment(const std::string& path);

// The manifest as JSON (reversal and base_dir are not stored). Throws std::invalid_argument for
// an experiment the reader would reject.
nlohmann::json ExperimentToJson(const Experiment& experiment);
// Writes ExperimentToJson atomically.
void SaveExperiment(const Experiment& experiment, const std::string& path);

// A manifest path or image reference made usable from the current folder: relative ones are
// prefixed with base_dir (an image reference keeps its ":channel" suffix).
std::string ResolveExperimentPath(const Experiment& experiment, const std::string& reference);

}  // namespace fringe

#endif  // FRINGE_TRACKING_EXPERIMENT_H_
