#include "tracking/experiment.h"

#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>
#include <string>

#include "util/atomic_file.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr char kSchema[] = "fringe.experiment/1";
// A strain change against the step's direction larger than this is an error (round-off of
// strains written with ~15 digits stays far below it).
constexpr double kStrainSlack = 1e-12;

Walls ReadWalls(JsonObjectReader r) {
  Walls w;
  w.x_left = r.RequiredNumber("x_left", Bounds::Any());
  w.x_right = r.RequiredNumber("x_right", Bounds::Any());
  w.y_top = r.RequiredNumber("y_top", Bounds::Any());
  w.y_bottom = r.RequiredNumber("y_bottom", Bounds::Any());
  if (!(w.x_right > w.x_left)) {
    r.Fail("x_right",
           "= " + FormatValue(w.x_right) + ": must be > x_left = " + FormatValue(w.x_left));
  }
  if (!(w.y_bottom > w.y_top)) {
    r.Fail("y_bottom",
           "= " + FormatValue(w.y_bottom) + ": must be > y_top = " + FormatValue(w.y_top));
  }
  r.Finish();
  return w;
}

StepImageRefs ReadImages(JsonObjectReader r) {
  StepImageRefs images;
  images.white = r.RequiredString("white");
  images.polarized = r.String("polarized", "");
  images.uv = r.String("uv", "");
  if (images.white.empty()) r.Fail("white", "must not be empty");
  r.Finish();
  return images;
}

}  // namespace

void DeriveReversals(std::vector<ExperimentStep>* steps) {
  for (size_t k = 0; k < steps->size(); ++k) {
    (*steps)[k].reversal = k > 0 && (*steps)[k].direction != (*steps)[k - 1].direction;
  }
}

Experiment ExperimentFromJson(const nlohmann::json& json,
                              const std::string& source,
                              const std::string& base_dir) {
  JsonObjectReader r(json, "", source);
  const std::string schema = r.RequiredString("schema");
  if (schema != kSchema) {
    r.Fail("schema", "= \"" + schema + "\": must be \"" + std::string(kSchema) + "\"");
  }
  Experiment e;
  e.base_dir = base_dir;
  e.px_per_mm = r.RequiredNumber("px_per_mm", Bounds::Positive());
  if (const nlohmann::json* m = r.Get("metadata")) {
    if (!m->is_object())
      r.Fail("metadata", "expected an object, got " + std::string(m->type_name()));
    e.metadata = *m;
  }
  const nlohmann::json& steps = r.Required("steps");
  if (!steps.is_array())
    r.Fail("steps", "expected an array, got " + std::string(steps.type_name()));
  if (steps.empty()) r.Fail("steps", "must hold at least one step");
  for (size_t k = 0; k < steps.size(); ++k) {
    const std::string pointer = "/steps/" + std::to_string(k);
    JsonObjectReader s(steps[k], pointer, source);
    ExperimentStep step;
    step.index = s.RequiredInteger("index", 0, std::numeric_limits<int>::max());
    step.strain = s.RequiredNumber("strain", Bounds::Any());
    step.direction = s.RequiredInteger("direction", -1, 1);
    if (step.direction == 0) s.Fail("direction", "= 0: must be +1 or -1");
    if (k > 0) {
      const ExperimentStep& prev = e.steps.back();
      if (step.index <= prev.index) {
        s.Fail("index", "= " + std::to_string(step.index) +
                            ": must be greater than the previous step's index " +
                            std::to_string(prev.index));
      }
      const double change = step.strain - prev.strain;
      if (change * step.direction < -kStrainSlack * std::max(1.0, std::abs(prev.strain))) {
        s.Fail("direction", "= " + std::to_string(step.direction) + ": the strain changes by " +
                                FormatValue(change) + " from the previous step (" +
                                FormatValue(prev.strain) + " -> " + FormatValue(step.strain) +
                                "), against this direction");
      }
    }
    if (auto walls = s.Object("walls")) step.walls = ReadWalls(*walls);
    const bool has_images = s.Has("images");
    const bool has_grains = s.Has("grains");
    if (has_images == has_grains) {
      ThrowJsonError(source, pointer,
                     has_images ? "gives both \"images\" and \"grains\": give exactly one"
                                : "needs \"images\" (white, polarized, uv) or \"grains\" "
                                  "(a grains.json)");
    }
    if (has_grains) {
      step.grains = s.RequiredString("grains");
      if (step.grains.empty()) s.Fail("grains", "must not be empty");
    } else {
      step.images = ReadImages(*s.Object("images"));
    }
    s.Finish();
    e.steps.push_back(step);
  }
  r.Finish();
  DeriveReversals(&e.steps);
  return e;
}

Experiment LoadExperiment(const std::string& path) {
  const std::string base = std::filesystem::path(path).parent_path().string();
  return ExperimentFromJson(LoadJsonFile(path), path, base);
}

nlohmann::json ExperimentToJson(const Experiment& e) {
  nlohmann::json j;
  j["schema"] = kSchema;
  j["px_per_mm"] = e.px_per_mm;
  if (e.metadata.is_object()) j["metadata"] = e.metadata;
  j["steps"] = nlohmann::json::array();
  for (const ExperimentStep& s : e.steps) {
    nlohmann::json sj{{"index", s.index}, {"strain", s.strain}, {"direction", s.direction}};
    if (s.walls) {
      sj["walls"] = {{"x_left", s.walls->x_left},
                     {"x_right", s.walls->x_right},
                     {"y_top", s.walls->y_top},
                     {"y_bottom", s.walls->y_bottom}};
    }
    if (s.images) {
      nlohmann::json ij{{"white", s.images->white}};
      if (!s.images->polarized.empty()) ij["polarized"] = s.images->polarized;
      if (!s.images->uv.empty()) ij["uv"] = s.images->uv;
      sj["images"] = ij;
    } else {
      sj["grains"] = s.grains;
    }
    j["steps"].push_back(sj);
  }
  // The writer never produces what the reader refuses.
  try {
    ExperimentFromJson(j, "experiment", e.base_dir);
  } catch (const std::runtime_error& error) {
    throw std::invalid_argument(std::string("ExperimentToJson: ") + error.what());
  }
  return j;
}

void SaveExperiment(const Experiment& experiment, const std::string& path) {
  WriteFileAtomic(path, ExperimentToJson(experiment).dump(1) + "\n");
}

std::string ResolveExperimentPath(const Experiment& experiment, const std::string& reference) {
  if (reference.empty() || experiment.base_dir.empty() ||
      std::filesystem::path(reference).is_absolute()) {
    return reference;
  }
  return (std::filesystem::path(experiment.base_dir) / reference).string();
}

}  // namespace fringe
