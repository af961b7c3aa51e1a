#include "pipeline/forces_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/core.hpp>
#include <set>
#include <sstream>
#include <stdexcept>

#include "imaging/image_io.h"
#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/scene.h"
#include "pipeline/forces_stage.h"
#include "tracking/contacts.h"
#include "util/atomic_file.h"
#include "util/csv_table.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

using nlohmann::json;

// The fit options of the config's "forces" object, with --threads over them.
ForceFitOptions LoadFitOptions(const std::string& config_path, int threads) {
  ForceFitOptions options;
  if (!config_path.empty()) {
    const json config = LoadJsonFile(config_path);
    if (!config.is_object() || !config.contains("forces"))
      throw std::runtime_error(config_path + ": no \"forces\" object");
    options = ForceFitOptionsFromJson(config.at("forces"), config_path + " (forces)");
  }
  if (threads != 0) {
    options.threads = threads;
    try {
      options.Check();
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(std::string("--threads: ") + e.what());
    }
  }
  return options;
}

// The guess scene, what it came from (the fit.json's "guess"), and the file that names it in
// messages.
struct ForcesGuess {
  Scene scene;
  json report = nullptr;
  std::string source;  // the scene file, else the grains.json
};

// The contacts of the tracking rule, confirmed on the image's G2; the rule's figures go into
// *report.
std::vector<ContactGuess> RuleContacts(const std::vector<GrainRecord>& grains,
                                       const cv::Mat& image,
                                       const ForcesRunOptions& options,
                                       json* report) {
  const ContactOptions co;
  std::optional<Walls> walls;
  if (options.walls_from_packing) walls = WallsFromPacking(grains);
  ContactRule rule;
  std::vector<GrainContact> found = FindContacts(grains, walls, co, &rule);
  int confirmed = 0;
  ConfirmContacts(grains, ContactG2Map(image), co, &found, &rule);
  std::vector<ContactGuess> guess;
  for (const GrainContact& c : found) {
    confirmed += c.confirmed.value_or(false);
    if (options.confirmed_only && !c.confirmed.value_or(false)) continue;
    ContactGuess g;
    g.a = c.a;
    g.b = c.b;
    g.wall = SceneWall(c.wall);
    guess.push_back(g);
  }
  *report = {{"source", "rule"},
             {"walls", options.walls_from_packing ? "packing" : "none"},
             {"candidates", found.size()},
             {"confirmed", confirmed},
             {"confirmed_only", options.confirmed_only},
             {"contacts", guess.size()},
             {"offset_px", rule.offset_px},
             {"tolerance_px", rule.tolerance_px},
             {"baseline_g2", rule.baseline_g2},
             {"threshold_g2", rule.threshold_g2}};
  return guess;
}

// The guess from a detected step: its grains, their contacts (contacts.csv or the rule), the
// optics of the scene already in *guess (else the defaults, sized to the image).
void GuessFromGrains(const ForcesRunOptions& options, const cv::Mat& image, ForcesGuess* guess) {
  Scene& scene = guess->scene;
  const json gj = LoadJsonFile(options.grains);
  const std::vector<GrainRecord> grains = GrainsFromJson(gj, options.grains);
  if (grains.empty()) throw std::runtime_error(options.grains + ": no grains");
  if (options.scene.empty()) {
    scene.image.width = image.cols;
    scene.image.height = image.rows;
    scene.polarized = PolarizedImageSpec{};
    scene.polarized->bit_depth = PolarizedBitDepth(image);
  }
  std::string scale_source = options.scene.empty() ? "the default" : options.scene;
  if (options.px_per_mm > 0.0) {
    scene.image.px_per_mm = options.px_per_mm;
    scale_source = "--px-per-mm";
  } else if (gj.contains("options") && gj["options"].is_object() &&
             gj["options"].contains("px_per_mm") && gj["options"]["px_per_mm"].is_number() &&
             gj["options"]["px_per_mm"].get<double>() > 0.0) {
    scene.image.px_per_mm = gj["options"]["px_per_mm"].get<double>();
    scale_source = options.grains;
  }
  std::vector<ContactGuess> contacts;
  if (!options.contacts.empty()) {
    contacts = ReadContactGuess(options.contacts, grains, options.step);
    guess->report = {{"source", options.contacts}, {"contacts", contacts.size()}};
  } else {
    contacts = RuleContacts(grains, image, options, &guess->report);
  }
  guess->report["px_per_mm"] = scene.image.px_per_mm;
  guess->report["px_per_mm_from"] = scale_source;
  try {
    scene = SceneFromDetection(grains, contacts, scene);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error((options.contacts.empty() ? options.grains : options.contacts) + ": " +
                             e.what());
  }
  if (options.scene.empty()) guess->source = options.grains;
}

// The guess of `options`, checked against the image: its size, and every grain at least partly
// on it.
ForcesGuess LoadGuess(const ForcesRunOptions& options, const cv::Mat& image) {
  ForcesGuess guess;
  guess.source = options.scene;
  if (!options.scene.empty()) {
    guess.scene = LoadScene(options.scene);
    if (!guess.scene.polarized)
      throw std::runtime_error(options.scene +
                               ": the scene describes no polarized image (\"polarized\")");
  }
  if (!options.grains.empty()) GuessFromGrains(options, image, &guess);
  const Scene& scene = guess.scene;
  if (image.cols != scene.image.width || image.rows != scene.image.height) {
    std::ostringstream m;
    m << options.polarized << ": " << image.cols << " x " << image.rows << " px, but "
      << guess.source << " describes " << scene.image.width << " x " << scene.image.height
      << " (image.width, image.height)";
    throw std::runtime_error(m.str());
  }
  for (const Grain& g : scene.grains) {
    if (g.x_px + g.radius_px < 0 || g.y_px + g.radius_px < 0 ||
        g.x_px - g.radius_px > image.cols - 1 || g.y_px - g.radius_px > image.rows - 1) {
      throw std::runtime_error(guess.source + ": grain " + std::to_string(g.id) +
                               " lies outside the image (grains[].x_px, y_px)");
    }
  }
  return guess;
}

// The camera response the fit uses for the file `reference`: the options', kAuto resolved by the
// scene's gamma effect, else sRGB for a JPEG (the colour space of JFIF and of cameras' JPEGs),
// else linear. `exponent` is set for kPower.
CameraResponse FileCameraResponse(const ForceFitOptions& o,
                                  const Scene& scene,
                                  const std::string& reference,
                                  double* exponent) {
  *exponent = o.camera_exponent;
  const CameraResponse by_scene = ResolveCameraResponse(o.camera_response, scene, exponent);
  if (o.camera_response != CameraResponse::kAuto || by_scene != CameraResponse::kLinear)
    return by_scene;
  const std::string path = ParseImageReference(reference).path;
  return ReadImageHeader(path).format == "JPEG" ? CameraResponse::kSrgb : CameraResponse::kLinear;
}

// The overlay, 8-bit: measured (in linear light, as fitted) | fitted (rendered with the scene's
// optics, no noise and no gamma, each fitted grain's light as the fit found it: gain x model +
// offset inside the grain) | difference (x4, mid-gray = 0).
cv::Mat ForcesOverlay(const cv::Mat& linear,
                      const Scene& fitted,
                      const std::vector<GrainForceFit>& fits) {
  Scene redraw = fitted;
  std::vector<Effect> kept;
  for (const Effect& e : redraw.effects) {
    if (e.type != EffectType::kGaussianNoise && e.type != EffectType::kPoissonNoise &&
        e.type != EffectType::kGamma)
      kept.push_back(e);
  }
  redraw.effects = kept;
  redraw.polarized->bit_depth = 32;
  RenderOptions ro;
  ro.white = ro.uv = false;
  cv::Mat model = RenderScene(redraw, ro).polarized;
  for (const GrainForceFit& f : fits) {
    const Grain& g = fitted.grains[f.grain_index];
    const int x0 = std::max(0, static_cast<int>(std::floor(g.x_px - g.radius_px)));
    const int x1 = std::min(model.cols - 1, static_cast<int>(std::ceil(g.x_px + g.radius_px)));
    const int y0 = std::max(0, static_cast<int>(std::floor(g.y_px - g.radius_px)));
    const int y1 = std::min(model.rows - 1, static_cast<int>(std::ceil(g.y_px + g.radius_px)));
    for (int y = y0; y <= y1; ++y) {
      float* row = model.ptr<float>(y);
      for (int x = x0; x <= x1; ++x) {
        if (std::hypot(x - g.x_px, y - g.y_px) <= g.radius_px)
          row[x] = static_cast<float>(f.gain * row[x] + f.offset);
      }
    }
  }
  const cv::Mat& measured = linear;
  cv::Mat diff = (measured - model) * 4.0 + 0.5;
  cv::Mat strip, overlay;
  cv::hconcat(std::vector<cv::Mat>{measured, model, diff}, strip);
  strip.convertTo(overlay, CV_8U, 255.0);
  return overlay;
}

// The per-contact table: one row per fitted side.
std::string ForcesCsv(const Scene& scene, const std::vector<GrainForceFit>& fits) {
  std::ostringstream csv;
  csv << "grain_id,contact,angle_rad,partner_id,wall,normal_N,normal_se_N,tangential_N,"
         "tangential_se_N,chi2,flags,residual_rms\n";
  for (const GrainForceFit& f : fits) {
    const Grain& g = scene.grains[f.grain_index];
    std::string flags;
    for (const std::string& s : f.flags) flags += (flags.empty() ? "" : ";") + s;
    for (size_t k = 0; k < f.contacts.size(); ++k) {
      const Contact& c = g.contacts[k];
      char line[512];
      std::snprintf(line, sizeof line, "%d,%zu,%.6f,%d,%s,%.6g,%.3g,%.6g,%.3g,%.4g,%s,%.4g\n", g.id,
                    k, f.contacts[k].angle_rad, c.partner_id, ToString(c.wall).c_str(),
                    f.contacts[k].normal_N, f.contacts[k].normal_se_N, f.contacts[k].tangential_N,
                    f.contacts[k].tangential_se_N, f.chi2, flags.c_str(),
                    f.contacts[k].residual_rms);
      csv << line;
    }
  }
  return csv.str();
}

}  // namespace

void ForcesRunOptions::Check() const {
  if (polarized.empty()) ThrowOptionError("ForcesRunOptions", "polarized", "\"\"", "an image");
  if (out.empty()) ThrowOptionError("ForcesRunOptions", "out", "\"\"", "a file name");
  if (!(px_per_mm >= 0.0) || !std::isfinite(px_per_mm)) {
    ThrowOptionError("ForcesRunOptions", "px_per_mm", FormatValue(px_per_mm),
                     "> 0, or 0 for the grains' own scale");
  }
}

std::vector<ContactGuess> ReadContactGuess(const std::string& path,
                                           const std::vector<GrainRecord>& grains,
                                           int step) {
  const CsvTable t = CsvTable::Load(path);
  const int ca = t.RequiredColumn("grain_a"), cb = t.RequiredColumn("grain_b");
  const int cw = t.Column("wall"), cc = t.Column("confirmed"), cs = t.Column("step");
  std::set<long long> steps;
  if (cs >= 0) {
    for (size_t r = 0; r < t.rows(); ++r) steps.insert(std::llround(t.Number(r, cs)));
  }
  if (steps.size() > 1 && step < 0) {
    throw std::runtime_error(path + ": rows of " + std::to_string(steps.size()) +
                             " steps; name one with --step");
  }
  std::map<int, int> index;
  for (size_t i = 0; i < grains.size(); ++i) index[grains[i].id] = static_cast<int>(i);
  auto grain = [&](size_t r, int column) {
    const double v = t.Number(r, column);
    const auto it = index.find(static_cast<int>(std::llround(v)));
    if (v != std::round(v) || it == index.end())
      t.Fail(r, column, "no grain with this id in the grains");
    return it->second;
  };
  std::vector<ContactGuess> out;
  for (size_t r = 0; r < t.rows(); ++r) {
    if (cs >= 0 && step >= 0 && std::llround(t.Number(r, cs)) != step) continue;
    if (cc >= 0 && t.Field(r, cc) == "0") continue;
    ContactGuess g;
    g.a = grain(r, ca);
    const double b = t.Number(r, cb);
    if (b >= 0) {
      g.b = grain(r, cb);
    } else {
      if (cw < 0 || t.Field(r, cw).empty()) t.Fail(r, cb, "a wall contact (-1) names no wall");
      const std::string w = t.Field(r, cw);
      for (WallSide side :
           {WallSide::kXLeft, WallSide::kXRight, WallSide::kYTop, WallSide::kYBottom}) {
        if (ToString(side) == w) g.wall = SceneWall(side);
      }
      if (g.wall == Wall::kNone) t.Fail(r, cw, "not x_left, x_right, y_top or y_bottom");
    }
    out.push_back(g);
  }
  return out;
}

ForcesRunSummary FitForcesFromFiles(const ForcesRunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  const ForceFitOptions fit_options = LoadFitOptions(options.config, options.threads);
  if (options.scene.empty() && options.grains.empty())
    throw std::runtime_error("give --scene (a guess) or --grains (a detected step)");
  if (options.grains.empty() && (!options.contacts.empty() || options.px_per_mm > 0.0 ||
                                 options.step >= 0 || options.confirmed_only))
    throw std::runtime_error(
        "--contacts, --step, --px-per-mm and --confirmed-only go with --grains");
  const cv::Mat image = ReadImage(options.polarized);
  if (image.channels() != 1)
    throw std::runtime_error(options.polarized + ": " + std::to_string(image.channels()) +
                             " channels; name one (" + options.polarized + ":green)");
  const ForcesGuess guess = LoadGuess(options, image);
  // The camera's response, and the frame in linear light: the fit's input and the overlay's.
  ForceFitOptions linear_options = fit_options;
  linear_options.camera_response = FileCameraResponse(fit_options, guess.scene, options.polarized,
                                                      &linear_options.camera_exponent);
  const cv::Mat linear = ToLinearLight(ToUnitFloat(image), linear_options.camera_response,
                                       linear_options.camera_exponent);
  const CameraResponse used = linear_options.camera_response;
  linear_options.camera_response = CameraResponse::kLinear;
  // Default optics (no --scene): the frame's light level from the image, not full scale.
  Scene scene_lit = guess.scene;
  json light = nullptr;
  if (options.scene.empty() && scene_lit.polarized->field == Field::kDark) {
    const double level = EstimateLightLevel(linear, scene_lit);
    if (level > 0) {
      scene_lit.polarized->light_level = level;
      light = level;
    }
  }
  const Scene& scene = scene_lit;

  std::vector<GrainForceFit> fits = FitForces(linear, scene, linear_options);
  NetworkReport network;
  if (fit_options.network) network = ReconcileContacts(scene, fit_options, &fits);
  const Scene fitted = WithFittedForces(scene, fits);

  ForcesRunSummary summary;
  json per_grain = json::array();
  for (const GrainForceFit& f : fits) {
    per_grain.push_back(GrainForceFitToJson(f));
    summary.flagged += !f.flags.empty();
    summary.contacts += static_cast<int>(f.contacts.size());
  }
  summary.grains = static_cast<int>(fits.size());
  if (fit_options.network) summary.network = network;
  summary.threads = fit_options.threads;
  const json report = {
      {"schema", "fringe.forces/1"},
      {"polarized", options.polarized},
      {"scene", guess.source},
      {"guess", guess.report},
      {"options", ForceFitOptionsToJson(fit_options)},
      {"camera_response",
       {{"used", ToString(used)},
        {"exponent",
         used == CameraResponse::kPower ? json(linear_options.camera_exponent) : json(nullptr)}}},
      {"light_level_from_image", light},
      {"network", fit_options.network ? NetworkReportToJson(network) : json(nullptr)},
      {"grains", per_grain}};
  const cv::Mat overlay = options.overlay.empty() ? cv::Mat() : ForcesOverlay(linear, fitted, fits);
  const std::string csv = ForcesCsv(scene, fits);
  // Every output under a temporary name first, renamed together at the end.
  PendingFiles pending;
  summary.written = {options.out, options.out + ".fit.json"};
  pending.AddBytes(options.out, SceneToJson(fitted).dump(1) + "\n");
  pending.AddBytes(options.out + ".fit.json", report.dump(1) + "\n");
  if (!options.csv.empty()) {
    pending.AddBytes(options.csv, csv);
    summary.written.push_back(options.csv);
  }
  if (!overlay.empty()) {
    WriteImage(pending.Add(options.overlay), overlay);
    summary.written.push_back(options.overlay);
  }
  pending.Commit();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace fringe
