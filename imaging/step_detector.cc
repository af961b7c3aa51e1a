#include "imaging/step_detector.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "util/json_reader.h"

namespace fringe {
namespace {

constexpr char kSchema[] = "fringe.grains/1";

template <typename T>
void SetOptional(nlohmann::json* j, const char* key, const std::optional<T>& v) {
  if (v) (*j)[key] = *v;
}

std::string CsvNumber(double v) {
  std::ostringstream ss;
  ss.precision(10);
  ss << v;
  return ss.str();
}

}  // namespace

std::vector<std::string> GrainRecord::Flags() const {
  std::vector<std::string> f;
  if (edge) f.push_back("edge");
  if (saturated) f.push_back("saturated");
  if (no_bar) f.push_back("no_bar");
  if (ambiguous_bar) f.push_back("ambiguous_bar");
  if (bar_clipped) f.push_back("bar_clipped");
  if (out_of_range) f.push_back("out_of_range");
  return f;
}

void StepOptions::Check() const {
  centres.Check();
  g2.Check();
  orientation.Check();
}

nlohmann::json StepOptionsToJson(const StepOptions& options) {
  nlohmann::json j = DetectOptionsToJson(options.centres);
  j["g2"] = G2OptionsToJson(options.g2);
  j["orientation"] = OrientationOptionsToJson(options.orientation);
  return j;
}

StepOptions StepOptionsFromJson(const nlohmann::json& json, const std::string& source) {
  if (!json.is_object()) ThrowJsonError(source, "", "expected an object of options");
  StepOptions o;
  nlohmann::json centres = json;
  if (json.contains("g2")) {
    o.g2 = G2OptionsFromJson(json["g2"], source);
    centres.erase("g2");
  }
  if (json.contains("orientation")) {
    o.orientation = OrientationOptionsFromJson(json["orientation"], source);
    centres.erase("orientation");
  }
  o.centres = DetectOptionsFromJson(centres, source);
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(source + ": " + e.what());
  }
  return o;
}

const std::vector<std::string>& StepOptionsPresetNames() {
  static const std::vector<std::string> kNames = {"default", "fast"};
  return kNames;
}

bool IsStepOptionsPreset(const std::string& name) {
  const auto& names = StepOptionsPresetNames();
  return std::find(names.begin(), names.end(), name) != names.end();
}

StepOptions StepOptionsPreset(const std::string& name) {
  StepOptions o;
  if (name == "default") return o;
  if (name == "fast") {
    // Measured by `fringe bench accuracy` (README "Accuracy and speed"): the noise estimate from
    // 1e5 pixels; one orientation refinement pass instead of three. The centres keep the
    // defaults: since those are 64 edge rays, 32 rays saved 2 % of the centres' time for 40 %
    // more error, and coarse_scale 8 lost 12 of 1000 grains on the rig's frame.
    o.g2.noise_max_samples = 100000;
    o.orientation.refine_iterations = 1;
    return o;
  }
  std::string known;
  for (const std::string& n : StepOptionsPresetNames()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown preset '" + name + "' (known: " + known + ")");
}

StepOptions StepOptionsFromConfig(const std::string& name_or_path) {
  if (name_or_path.empty()) return StepOptions{};
  if (IsStepOptionsPreset(name_or_path)) return StepOptionsPreset(name_or_path);
  return StepOptionsFromJson(LoadJsonFile(name_or_path), name_or_path);
}

void CheckStepImage(const std::string& reference, const std::string& role, const cv::Mat& image) {
  if (role == "white" || image.channels() == 1) return;
  throw std::runtime_error(
      reference + ": the " + role + " image must be gray (1 channel), but it has " +
      std::to_string(image.channels()) + " channels: name the channel that carries it, e.g. " +
      reference + ":green");
}

StepResult DetectStep(const StepImages& images,
                      const StepOptions& options,
                      const std::vector<GrainRecord>* positions) {
  options.Check();
  const cv::Mat* first = nullptr;
  for (const cv::Mat* m : {&images.white, &images.polarized, &images.uv}) {
    if (m->empty()) continue;
    if (first != nullptr && m->size() != first->size()) {
      throw std::invalid_argument(
          "the step's images differ in size: " + std::to_string(first->cols) + " x " +
          std::to_string(first->rows) + " px and " + std::to_string(m->cols) + " x " +
          std::to_string(m->rows) + " px");
    }
    first = m;
  }
  StepResult result;
  if (positions != nullptr) {
    for (const GrainRecord& p : *positions) {
      GrainRecord r;
      r.id = p.id;
      r.x_px = p.x_px;
      r.y_px = p.y_px;
      r.radius_px = p.radius_px;
      r.size_class = p.size_class;
      r.edge = p.edge;
      result.grains.push_back(r);
    }
  } else if (!images.white.empty() || !images.polarized.empty()) {
    // Without a white image the centres come from the polarized frame alone (PeGS-style
    // dark-field frames: grains seen by their rims; the mode is chosen as always).
    const bool from_polarized = images.white.empty();
    DetectionResult d =
        FindGrains(from_polarized ? images.polarized : images.white, options.centres);
    if (from_polarized) {
      d.warnings.insert(d.warnings.begin(), "centres from the polarized image (no white image), " +
                                                ToString(d.mode) + " mode");
    }
    for (size_t i = 0; i < d.grains.size(); ++i) {
      const DetectedGrain& g = d.grains[i];
      GrainRecord r;
      r.id = static_cast<int>(i);
      r.x_px = g.x_px;
      r.y_px = g.y_px;
      r.radius_px = g.radius_px;
      r.size_class = g.size_class;
      r.edge = g.edge;
      result.grains.push_back(r);
    }
    result.class_radii_px = d.class_radii_px;
    result.radii_estimated = d.radii_estimated;
    result.warnings = d.warnings;
    result.detection = std::move(d);
  } else {
    throw std::invalid_argument(
        "no centres: give a white image, a polarized image or existing positions");
  }
  std::vector<GrainCircle> circles;
  for (const GrainRecord& g : result.grains) circles.push_back({g.x_px, g.y_px, g.radius_px});
  if (!images.polarized.empty()) {
    G2Summary summary;
    const std::vector<GrainG2> g2 = MeasureG2(images.polarized, circles, options.g2, &summary);
    for (size_t i = 0; i < g2.size(); ++i) {
      GrainRecord& r = result.grains[i];
      r.g2 = g2[i].mean;
      r.g2_sum = g2[i].sum;
      if (g2[i].pixels > 0) r.g2_pixels = g2[i].pixels;
      r.saturated = g2[i].saturated;
    }
    result.g2_summary = summary;
  }
  if (!images.uv.empty()) {
    const std::vector<GrainOrientation> th =
        MeasureOrientations(images.uv, circles, options.orientation);
    for (size_t i = 0; i < th.size(); ++i) {
      GrainRecord& r = result.grains[i];
      r.theta_rad = th[i].theta_rad;
      if (th[i].theta_rad) r.theta_confidence = th[i].confidence;
      r.no_bar = th[i].no_bar;
      r.ambiguous_bar = th[i].ambiguous_bar;
      r.bar_clipped = th[i].bar_clipped;
    }
  }
  return result;
}

nlohmann::json GrainsToJson(const StepResult& result,
                            const StepOptions& options,
                            const nlohmann::json& inputs) {
  nlohmann::json j;
  j["schema"] = kSchema;
  j["images"] = inputs;
  j["options"] = StepOptionsToJson(options);
  if (!result.class_radii_px.empty()) j["class_radii_px"] = result.class_radii_px;
  j["radii_estimated"] = result.radii_estimated;
  if (result.detection) {
    const DetectionResult& d = *result.detection;
    j["centres"] = {{"mode", ToString(d.mode)},
                    {"polarity", d.polarity},
                    {"background_source", d.background_source},
                    {"polarity_evidence",
                     {{"dark", d.polarity_evidence[0]}, {"bright", d.polarity_evidence[1]}}},
                    {"background", d.background},
                    {"threshold", d.threshold},
                    {"threshold_method", ToString(d.threshold_method)},
                    {"coarse_scale", d.coarse_scale}};
    j["quality"] = DetectionQualityToJson(d.quality);
  }
  if (result.g2_summary) {
    j["g2_operator"] = ToString(options.g2.gradient_operator);
    j["g2_noise"] = {{"sigma", result.g2_summary->noise_sigma},
                     {"estimated", result.g2_summary->noise_sigma_estimated},
                     {"bias_per_pixel", result.g2_summary->bias_per_pixel}};
  }
  j["warnings"] = result.warnings;
  j["grains"] = nlohmann::json::array();
  for (const GrainRecord& g : result.grains) {
    nlohmann::json gj{{"id", g.id},
                      {"x", g.x_px},
                      {"y", g.y_px},
                      {"radius", g.radius_px},
                      {"size_class", g.size_class}};
    SetOptional(&gj, "g2", g.g2);
    SetOptional(&gj, "g2_sum", g.g2_sum);
    SetOptional(&gj, "g2_pixels", g.g2_pixels);
    SetOptional(&gj, "theta", g.theta_rad);
    SetOptional(&gj, "theta_confidence", g.theta_confidence);
    if (g.g2) gj["g4"] = *g.g2 * *g.g2;
    SetOptional(&gj, "pressure", g.pressure);
    SetOptional(&gj, "pressure_sigma", g.pressure_sigma);
    SetOptional(&gj, "energy", g.energy);
    gj["flags"] = g.Flags();
    j["grains"].push_back(gj);
  }
  return j;
}

std::vector<GrainRecord> GrainsFromJson(const nlohmann::json& json, const std::string& source) {
  if (!json.is_object() || !json.contains("grains") || !json["grains"].is_array()) {
    ThrowJsonError(source, "/grains", "expected a grains table (schema fringe.grains/1)");
  }
  const auto schema = json.find("schema");
  if (schema == json.end() || !schema->is_string() || *schema != kSchema) {
    ThrowJsonError(source, "/schema",
                   (schema == json.end() ? std::string("missing") : "= " + schema->dump()) +
                       ": expected \"" + std::string(kSchema) + "\"");
  }
  std::vector<GrainRecord> out;
  const auto& grains = json["grains"];
  for (size_t i = 0; i < grains.size(); ++i) {
    JsonObjectReader r(grains[i], "/grains/" + std::to_string(i), source);
    GrainRecord g;
    g.id = r.RequiredInteger("id", 0, std::numeric_limits<int>::max());
    g.x_px = r.RequiredNumber("x", Bounds::Any());
    g.y_px = r.RequiredNumber("y", Bounds::Any());
    g.radius_px = r.RequiredNumber("radius", Bounds::Positive());
    g.size_class = r.Integer("size_class", 0, 0, 1000);
    g.g2 = r.OptionalNumber("g2", Bounds::Any());
    g.g2_sum = r.OptionalNumber("g2_sum", Bounds::Any());
    // At most 2^53, where a double still counts pixels exactly (and far inside int64_t: a
    // larger count made the cast undefined, fuzz/regressions.md).
    if (auto px = r.OptionalNumber("g2_pixels", Bounds::Closed(0, 9007199254740992.0))) {
      g.g2_pixels = static_cast<int64_t>(*px);
    }
    g.theta_rad = r.OptionalNumber("theta", Bounds::Any());
    g.theta_confidence = r.OptionalNumber("theta_confidence", Bounds::Any());
    g.pressure = r.OptionalNumber("pressure", Bounds::Any());
    g.pressure_sigma = r.OptionalNumber("pressure_sigma", Bounds::AtLeast(0));
    g.energy = r.OptionalNumber("energy", Bounds::AtLeast(0));
    r.Get("g4");  // derived from g2
    if (const auto* flags = r.Get("flags")) {
      if (!flags->is_array()) {
        ThrowJsonError(source, "/grains/" + std::to_string(i) + "/flags", "must be an array");
      }
      for (const auto& f : *flags) {
        if (!f.is_string()) {
          ThrowJsonError(source, "/grains/" + std::to_string(i) + "/flags",
                         "must be an array of strings");
        }
        const std::string name = f.get<std::string>();
        if (name == "edge")
          g.edge = true;
        else if (name == "saturated")
          g.saturated = true;
        else if (name == "no_bar")
          g.no_bar = true;
        else if (name == "ambiguous_bar")
          g.ambiguous_bar = true;
        else if (name == "bar_clipped")
          g.bar_clipped = true;
        else if (name == "out_of_range")
          g.out_of_range = true;
        else
          ThrowJsonError(source, "/grains/" + std::to_string(i) + "/flags",
                         "unknown flag \"" + name + "\"");
      }
    }
    r.Finish();
    out.push_back(g);
  }
  return out;
}

std::optional<GradientOperator> G2OperatorFromGrainsJson(const nlohmann::json& json,
                                                         const std::string& source) {
  const nlohmann::json* name = nullptr;
  std::string path = "/g2_operator";
  if (json.is_object() && json.contains("g2_operator")) {
    name = &json["g2_operator"];
  } else if (json.is_object() && json.contains("options") && json["options"].is_object() &&
             json["options"].contains("g2") && json["options"]["g2"].is_object() &&
             json["options"]["g2"].contains("gradient_operator")) {
    name = &json["options"]["g2"]["gradient_operator"];
    path = "/options/g2/gradient_operator";
  }
  if (name == nullptr) return std::nullopt;
  if (!name->is_string()) ThrowJsonError(source, path, "must be a string");
  try {
    return GradientOperatorFromString(name->get<std::string>());
  } catch (const std::invalid_argument& e) {
    ThrowJsonError(source, path, e.what());
  }
}

bool GrainsJsonPoorDetection(const nlohmann::json& json) {
  const auto q = json.find("quality");
  if (q == json.end() || !q->is_object()) return false;
  const auto flags = q->find("flags");
  if (flags == q->end() || !flags->is_array()) return false;
  for (const auto& f : *flags) {
    if (f.is_string() && f.get<std::string>() == "poor_detection") return true;
  }
  return false;
}

std::string GrainsToCsv(const std::vector<GrainRecord>& grains) {
  std::string s =
      "id,x,y,radius,size_class,g2,g2_sum,g2_pixels,g4,theta,theta_confidence,pressure,"
      "pressure_sigma,energy,flags\n";
  auto opt = [](const auto& v) { return v ? CsvNumber(static_cast<double>(*v)) : std::string(); };
  for (const GrainRecord& g : grains) {
    std::string flags;
    for (const std::string& f : g.Flags()) flags += (flags.empty() ? "" : "|") + f;
    s += std::to_string(g.id) + "," + CsvNumber(g.x_px) + "," + CsvNumber(g.y_px) + "," +
         CsvNumber(g.radius_px) + "," + std::to_string(g.size_class) + "," + opt(g.g2) + "," +
         opt(g.g2_sum) + "," + opt(g.g2_pixels) + "," +
         (g.g2 ? CsvNumber(*g.g2 * *g.g2) : std::string()) + "," + opt(g.theta_rad) + "," +
         opt(g.theta_confidence) + "," + opt(g.pressure) + "," + opt(g.pressure_sigma) + "," +
         opt(g.energy) + "," + flags + "\n";
  }
  return s;
}

}  // namespace fringe
