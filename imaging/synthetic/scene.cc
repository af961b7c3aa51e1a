#include "imaging/synthetic/scene.h"

#include <cmath>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "util/atomic_file.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr char kSchema[] = "fringe.scene/1";
constexpr double kMaxForceN = 1e6;  // beyond any photoelastic rig
constexpr double kMaxRadiusPx = 1e5;
constexpr double kMaxCoordinatePx = 1e7;

const std::vector<Wall> kWalls = {Wall::kNone, Wall::kLeft, Wall::kRight, Wall::kTop,
                                  Wall::kBottom};
const std::vector<Field> kFields = {Field::kDark, Field::kBright};
const std::vector<ImageKind> kKinds = {ImageKind::kWhite, ImageKind::kPolarized, ImageKind::kUv};
const std::vector<EffectType> kEffects = {
    EffectType::kBlur,         EffectType::kGaussianNoise,
    EffectType::kPoissonNoise, EffectType::kIlluminationGradient,
    EffectType::kVignette,     EffectType::kGamma,
    EffectType::kJpeg,         EffectType::kWhiteLight,
    EffectType::kRim};

int BitDepth(JsonObjectReader& r, int default_value) {
  const int depth = r.Integer("bit_depth", default_value, 1, 64);
  if (depth != 8 && depth != 16 && depth != 32) {
    r.Fail("bit_depth", "= " + std::to_string(depth) + ": must be 8, 16 or 32");
  }
  return depth;
}

Contact ParseContact(JsonObjectReader r) {
  Contact c;
  c.angle_rad = r.RequiredNumber("angle", Bounds::Closed(-100.0, 100.0));
  c.normal_N = r.Number("normal", 0.0, Bounds::Closed(0.0, kMaxForceN));
  c.tangential_N = r.Number("tangential", 0.0, Bounds::Closed(-kMaxForceN, kMaxForceN));
  c.partner_id = r.Integer("partner", -1, -1, std::numeric_limits<int>::max());
  c.half_width_px = r.Number("half_width_px", 0.0, Bounds::Closed(0.0, kMaxRadiusPx));
  const std::string wall = r.Choice("wall", "none", {"none", "left", "right", "top", "bottom"});
  c.wall = WallFromString(wall);
  r.Finish();
  return c;
}

Grain ParseGrain(JsonObjectReader r) {
  Grain g;
  g.id = r.RequiredInteger("id", 0, std::numeric_limits<int>::max());
  g.x_px = r.RequiredNumber("x", Bounds::Closed(-kMaxCoordinatePx, kMaxCoordinatePx));
  g.y_px = r.RequiredNumber("y", Bounds::Closed(-kMaxCoordinatePx, kMaxCoordinatePx));
  g.radius_px = r.RequiredNumber("radius", Bounds::LeftOpen(0.0, kMaxRadiusPx));
  const double theta = r.Number("theta", 0.0, Bounds::Closed(-1e3, 1e3));
  g.theta_rad = std::fmod(theta, kPi);
  if (g.theta_rad < 0) g.theta_rad += kPi;
  if (g.theta_rad >= kPi) g.theta_rad = 0.0;
  if (const nlohmann::json* contacts = r.Get("contacts")) {
    if (!contacts->is_array()) r.Fail("contacts", "expected an array of contacts");
    for (size_t i = 0; i < contacts->size(); ++i) {
      const std::string pointer = r.PointerOf("contacts") + "/" + std::to_string(i);
      g.contacts.push_back(ParseContact(JsonObjectReader((*contacts)[i], pointer, r.source())));
      if (g.contacts.back().half_width_px > 0.5 * g.radius_px) {
        throw std::runtime_error(r.source() + ": " + pointer + "/half_width_px = " +
                                 FormatValue(g.contacts.back().half_width_px) +
                                 ": must be at most half the grain's radius (" +
                                 FormatValue(0.5 * g.radius_px) + " px)");
      }
    }
  }
  r.Finish();
  return g;
}

Effect ParseEffect(JsonObjectReader r) {
  Effect e;
  const std::string type = r.RequiredString("type");
  try {
    e.type = EffectTypeFromString(type);
  } catch (const std::invalid_argument& ex) {
    r.Fail("type", ex.what());
  }
  if (const nlohmann::json* images = r.Get("images")) {
    if (!images->is_array()) r.Fail("images", "expected an array of image names");
    for (size_t i = 0; i < images->size(); ++i) {
      const auto& v = (*images)[i];
      const std::string p = r.PointerOf("images") + "/" + std::to_string(i);
      if (!v.is_string()) ThrowJsonError(r.source(), p, "expected an image name");
      try {
        e.images.push_back(ImageKindFromString(v.get<std::string>()));
      } catch (const std::invalid_argument& ex) {
        ThrowJsonError(r.source(), p, ex.what());
      }
    }
  }
  switch (e.type) {
    case EffectType::kBlur:
      e.sigma_px = r.RequiredNumber("sigma_px", Bounds::Closed(0.0, 100.0));
      break;
    case EffectType::kGaussianNoise:
      e.sigma = r.RequiredNumber("sigma", Bounds::Closed(0.0, 1.0));
      e.seed = r.Unsigned("seed", 0);
      break;
    case EffectType::kPoissonNoise:
      e.photons = r.RequiredNumber("photons", Bounds::LeftOpen(0.0, 1e9));
      e.seed = r.Unsigned("seed", 0);
      break;
    case EffectType::kIlluminationGradient:
      e.amplitude = r.RequiredNumber("amplitude", Bounds::Closed(-1.0, 1.0));
      e.direction_rad = r.Number("direction", 0.0, Bounds::Closed(-100.0, 100.0));
      break;
    case EffectType::kVignette:
      e.strength = r.RequiredNumber("strength", Bounds::Closed(0.0, 1.0));
      break;
    case EffectType::kGamma:
      e.gamma = r.RequiredNumber("gamma", Bounds::LeftOpen(0.0, 10.0));
      break;
    case EffectType::kJpeg:
      e.quality = r.Integer("quality", 90, 1, 100);
      break;
    case EffectType::kWhiteLight: {
      e.wavelengths_nm = r.Numbers("wavelengths_nm", {}, Bounds::Closed(200.0, 2000.0), 1, 1000);
      e.weights = r.Numbers("weights", {}, Bounds::AtLeast(0.0), 1, 1000);
      if (e.weights.size() != e.wavelengths_nm.size()) {
        r.Fail("weights", "has " + std::to_string(e.weights.size()) +
                              " values: must have one per wavelength (" +
                              std::to_string(e.wavelengths_nm.size()) + ")");
      }
      double total = 0;
      for (double w : e.weights) total += w;
      if (!e.weights.empty() && !(total > 0)) r.Fail("weights", "must not all be zero");
      for (ImageKind k : e.images) {
        if (k != ImageKind::kPolarized) r.Fail("images", "white_light applies to polarized only");
      }
      e.images = {ImageKind::kPolarized};
      break;
    }
    case EffectType::kRim:
      e.width_px = r.RequiredNumber("width_px", Bounds::LeftOpen(0.0, kMaxRadiusPx));
      e.level = r.RequiredNumber("level", Bounds::Closed(0.0, 1.0));
      break;
  }
  r.Finish();
  return e;
}

void ParseImages(JsonObjectReader r, Scene* scene) {
  if (auto w = r.Object("white")) {
    WhiteImageSpec s;
    s.bit_depth = BitDepth(*w, s.bit_depth);
    s.background = w->Numbers("background", s.background, Bounds::Closed(0, 1), 1, 3);
    s.grain = w->Numbers("grain", s.grain, Bounds::Closed(0, 1), 1, 3);
    if (s.background.size() == 2) w->Fail("background", "must have 1 (gray) or 3 (RGB) values");
    if (s.grain.size() != s.background.size()) {
      w->Fail("grain", "must have as many values as background (" +
                           std::to_string(s.background.size()) + ")");
    }
    w->Finish();
    scene->white = s;
  }
  if (auto p = r.Object("polarized")) {
    PolarizedImageSpec s;
    s.bit_depth = BitDepth(*p, s.bit_depth);
    s.field = FieldFromString(p->Choice("field", "dark", {"dark", "bright"}));
    s.wavelength_nm = p->Number("wavelength_nm", s.wavelength_nm, Bounds::Closed(200, 2000));
    s.light_level = p->Number("light_level", s.light_level, Bounds::Closed(0, 1));
    s.background_level = p->Number("background_level", s.background_level, Bounds::Closed(0, 1));
    if (!p->Has("background_level")) s.background_level = -1.0;
    s.max_supersampling = p->Integer("max_supersampling", s.max_supersampling, 1, 64);
    s.samples_per_fringe =
        p->Number("samples_per_fringe", s.samples_per_fringe, Bounds::Closed(0.5, 64));
    p->Finish();
    scene->polarized = s;
  }
  if (auto u = r.Object("uv")) {
    UvImageSpec s;
    s.bit_depth = BitDepth(*u, s.bit_depth);
    s.bar_width_px = u->Number("bar_width_px", s.bar_width_px, Bounds::LeftOpen(0, 1e5));
    s.bar_level = u->Number("bar_level", s.bar_level, Bounds::Closed(0, 1));
    s.grain_level = u->Number("grain_level", s.grain_level, Bounds::Closed(0, 1));
    s.background_level = u->Number("background_level", s.background_level, Bounds::Closed(0, 1));
    s.supersampling = u->Integer("supersampling", s.supersampling, 1, 64);
    u->Finish();
    scene->uv = s;
  }
  r.Finish();
}

nlohmann::json EffectToJson(const Effect& e) {
  nlohmann::json j{{"type", ToString(e.type)}};
  if (!e.images.empty() && e.type != EffectType::kWhiteLight) {
    for (ImageKind k : e.images) j["images"].push_back(ToString(k));
  }
  switch (e.type) {
    case EffectType::kBlur:
      j["sigma_px"] = e.sigma_px;
      break;
    case EffectType::kGaussianNoise:
      j["sigma"] = e.sigma;
      j["seed"] = e.seed;
      break;
    case EffectType::kPoissonNoise:
      j["photons"] = e.photons;
      j["seed"] = e.seed;
      break;
    case EffectType::kIlluminationGradient:
      j["amplitude"] = e.amplitude;
      j["direction"] = e.direction_rad;
      break;
    case EffectType::kVignette:
      j["strength"] = e.strength;
      break;
    case EffectType::kGamma:
      j["gamma"] = e.gamma;
      break;
    case EffectType::kJpeg:
      j["quality"] = e.quality;
      break;
    case EffectType::kWhiteLight:
      if (!e.wavelengths_nm.empty()) {
        j["wavelengths_nm"] = e.wavelengths_nm;
        j["weights"] = e.weights;
      }
      break;
    case EffectType::kRim:
      j["width_px"] = e.width_px;
      j["level"] = e.level;
      break;
  }
  return j;
}

}  // namespace

std::string ToString(Wall wall) {
  switch (wall) {
    case Wall::kNone:
      return "none";
    case Wall::kLeft:
      return "left";
    case Wall::kRight:
      return "right";
    case Wall::kTop:
      return "top";
    case Wall::kBottom:
      return "bottom";
  }
  return "none";
}
Wall WallFromString(const std::string& name) { return EnumFromName(name, kWalls, "wall"); }

std::string ToString(Field field) { return field == Field::kDark ? "dark" : "bright"; }
Field FieldFromString(const std::string& name) { return EnumFromName(name, kFields, "field"); }

std::string ToString(ImageKind kind) {
  switch (kind) {
    case ImageKind::kWhite:
      return "white";
    case ImageKind::kPolarized:
      return "polarized";
    case ImageKind::kUv:
      return "uv";
  }
  return "white";
}
ImageKind ImageKindFromString(const std::string& name) {
  return EnumFromName(name, kKinds, "image");
}

std::string ToString(EffectType type) {
  switch (type) {
    case EffectType::kBlur:
      return "blur";
    case EffectType::kGaussianNoise:
      return "gaussian_noise";
    case EffectType::kPoissonNoise:
      return "poisson_noise";
    case EffectType::kIlluminationGradient:
      return "illumination_gradient";
    case EffectType::kVignette:
      return "vignette";
    case EffectType::kGamma:
      return "gamma";
    case EffectType::kJpeg:
      return "jpeg";
    case EffectType::kWhiteLight:
      return "white_light";
    case EffectType::kRim:
      return "rim";
  }
  return "blur";
}
EffectType EffectTypeFromString(const std::string& name) {
  return EnumFromName(name, kEffects, "effect type");
}

bool Effect::AppliesTo(ImageKind kind) const {
  if (images.empty()) return true;
  for (ImageKind k : images) {
    if (k == kind) return true;
  }
  return false;
}

bool Grain::Loaded() const {
  for (const Contact& c : contacts) {
    if (c.normal_N != 0.0 || c.tangential_N != 0.0) return true;
  }
  return false;
}

double GrainPressureNPerM(const Grain& grain, double px_per_mm) {
  double sum = 0.0;
  for (const Contact& c : grain.contacts) sum += c.normal_N;
  const double radius_m = grain.radius_px / px_per_mm * 1e-3;
  return sum / (2.0 * kPi * radius_m);
}

void ValidateScene(const Scene& scene, const std::string& source) {
  std::set<int> ids;
  // The load scale of the scene: the mean sum |f| of its loaded grains. A nearly unloaded grain
  // is held to 1e-3 of it rather than to its own vanishing load, whose relative imbalance after
  // a relaxation can be large while its stresses are invisible.
  double load_sum = 0;
  int loaded = 0;
  for (const Grain& g : scene.grains) {
    double m = 0;
    for (const Contact& c : g.contacts) m += std::hypot(c.normal_N, c.tangential_N);
    if (m > 0) {
      load_sum += m;
      ++loaded;
    }
  }
  const double load_floor = loaded > 0 ? 1e-3 * load_sum / loaded : 0.0;
  for (size_t i = 0; i < scene.grains.size(); ++i) {
    const Grain& g = scene.grains[i];
    const std::string pointer = "/grains/" + std::to_string(i);
    if (!ids.insert(g.id).second) {
      ThrowJsonError(source, pointer + "/id", "= " + std::to_string(g.id) + ": duplicate grain id");
    }
    if (scene.allow_unbalanced) continue;
    double fx = 0, fy = 0, ft = 0, magnitude = 0;
    for (const Contact& c : g.contacts) {
      const double ca = std::cos(c.angle_rad), sa = std::sin(c.angle_rad);
      // Normal force points into the grain (-n); tangential along t = (-sin, cos).
      fx += -c.normal_N * ca - c.tangential_N * sa;
      fy += -c.normal_N * sa + c.tangential_N * ca;
      ft += c.tangential_N;
      magnitude += std::hypot(c.normal_N, c.tangential_N);
    }
    const double tolerance =
        scene.force_balance_tolerance * std::max(magnitude, load_floor) + 1e-12;
    const double net = std::hypot(fx, fy);
    std::ostringstream msg;
    msg.precision(4);
    if (net > tolerance) {
      msg << "grain " << g.id << ": forces do not balance: |sum f| = " << net << " N > tolerance "
          << tolerance << " N (force_balance_tolerance " << scene.force_balance_tolerance
          << " x max(sum |f|, 1e-3 x the scene's mean)); fix the contacts or set "
          << "\"allow_unbalanced\": true";
      ThrowJsonError(source, pointer + "/contacts", msg.str());
    }
    if (std::abs(ft) > tolerance) {
      msg << "grain " << g.id << ": torques do not balance: |sum F_t| = " << std::abs(ft)
          << " N > tolerance " << tolerance
          << " N; fix the tangential forces or set \"allow_unbalanced\": true";
      ThrowJsonError(source, pointer + "/contacts", msg.str());
    }
  }
}

Scene SceneFromJson(const nlohmann::json& json, const std::string& source) {
  JsonObjectReader r(json, "", source);
  const std::string schema = r.RequiredString("schema");
  if (schema != kSchema) {
    r.Fail("schema", "= \"" + schema + "\": expected \"" + std::string(kSchema) + "\"");
  }
  r.String("description", "");
  Scene scene;
  {
    JsonObjectReader image(r.Required("image"), r.PointerOf("image"), source);
    scene.image.width = image.RequiredInteger("width", 1, 65535);
    scene.image.height = image.RequiredInteger("height", 1, 65535);
    scene.image.px_per_mm = image.RequiredNumber("px_per_mm", Bounds::LeftOpen(0.0, 1e4));
    image.Finish();
    if (static_cast<double>(scene.image.width) * scene.image.height > 4.0e8) {
      r.Fail("image",
             "width x height = " +
                 std::to_string(static_cast<long long>(scene.image.width) * scene.image.height) +
                 " px: must be <= 4e8");
    }
  }
  if (auto m = r.Object("material")) {
    scene.material.fringe_value_N_per_m = m->Number(
        "fringe_value_N_per_m", scene.material.fringe_value_N_per_m, Bounds::LeftOpen(0.0, 1e9));
    scene.material.thickness_mm =
        m->Number("thickness_mm", scene.material.thickness_mm, Bounds::LeftOpen(0.0, 1e4));
    m->Finish();
  }
  if (auto c = r.Object("cell")) {
    Cell cell;
    cell.x_left = c->RequiredNumber("x_left", Bounds::Any());
    cell.x_right = c->RequiredNumber("x_right", Bounds::Any());
    cell.y_top = c->RequiredNumber("y_top", Bounds::Any());
    cell.y_bottom = c->RequiredNumber("y_bottom", Bounds::Any());
    if (!(cell.x_right > cell.x_left)) c->Fail("x_right", "must be > x_left");
    if (!(cell.y_bottom > cell.y_top)) c->Fail("y_bottom", "must be > y_top");
    c->Finish();
    scene.cell = cell;
  }
  const nlohmann::json& grains = r.Required("grains");
  if (!grains.is_array()) r.Fail("grains", "expected an array of grains");
  for (size_t i = 0; i < grains.size(); ++i) {
    scene.grains.push_back(
        ParseGrain(JsonObjectReader(grains[i], "/grains/" + std::to_string(i), source)));
  }
  if (auto images = r.Object("images")) ParseImages(*images, &scene);
  if (const nlohmann::json* effects = r.Get("effects")) {
    if (!effects->is_array()) r.Fail("effects", "expected an array of effects");
    for (size_t i = 0; i < effects->size(); ++i) {
      scene.effects.push_back(
          ParseEffect(JsonObjectReader((*effects)[i], "/effects/" + std::to_string(i), source)));
    }
    // One rim per image: the renderer draws each image's band once, at the geometric stage.
    for (ImageKind kind : kKinds) {
      int rims = 0;
      for (size_t i = 0; i < scene.effects.size(); ++i) {
        const Effect& e = scene.effects[i];
        if (e.type != EffectType::kRim || !e.AppliesTo(kind)) continue;
        if (++rims > 1) {
          ThrowJsonError(
              source, "/effects/" + std::to_string(i),
              "a second rim for the " + ToString(kind) + " image: at most one rim per image");
        }
      }
    }
  }
  scene.allow_unbalanced = r.Bool("allow_unbalanced", false);
  scene.force_balance_tolerance =
      r.Number("force_balance_tolerance", scene.force_balance_tolerance, Bounds::LeftOpen(0, 1));
  r.Finish();
  ValidateScene(scene, source);
  return scene;
}

Scene LoadScene(const std::string& path) { return SceneFromJson(LoadJsonFile(path), path); }

nlohmann::json SceneToJson(const Scene& scene) {
  nlohmann::json j;
  j["schema"] = kSchema;
  j["image"] = {{"width", scene.image.width},
                {"height", scene.image.height},
                {"px_per_mm", scene.image.px_per_mm}};
  j["material"] = {{"fringe_value_N_per_m", scene.material.fringe_value_N_per_m},
                   {"thickness_mm", scene.material.thickness_mm}};
  if (scene.cell) {
    j["cell"] = {{"x_left", scene.cell->x_left},
                 {"x_right", scene.cell->x_right},
                 {"y_top", scene.cell->y_top},
                 {"y_bottom", scene.cell->y_bottom}};
  }
  j["grains"] = nlohmann::json::array();
  for (const Grain& g : scene.grains) {
    nlohmann::json gj{{"id", g.id},
                      {"x", g.x_px},
                      {"y", g.y_px},
                      {"radius", g.radius_px},
                      {"theta", g.theta_rad}};
    gj["contacts"] = nlohmann::json::array();
    for (const Contact& c : g.contacts) {
      nlohmann::json cj{{"angle", c.angle_rad}, {"normal", c.normal_N}};
      if (c.tangential_N != 0.0) cj["tangential"] = c.tangential_N;
      if (c.partner_id >= 0) cj["partner"] = c.partner_id;
      if (c.wall != Wall::kNone) cj["wall"] = ToString(c.wall);
      if (c.half_width_px > 0.0) cj["half_width_px"] = c.half_width_px;
      gj["contacts"].push_back(cj);
    }
    j["grains"].push_back(gj);
  }
  nlohmann::json images = nlohmann::json::object();
  if (scene.white) {
    images["white"] = {{"bit_depth", scene.white->bit_depth},
                       {"background", scene.white->background},
                       {"grain", scene.white->grain}};
  }
  if (scene.polarized) {
    const PolarizedImageSpec& p = *scene.polarized;
    images["polarized"] = {{"bit_depth", p.bit_depth},
                           {"field", ToString(p.field)},
                           {"wavelength_nm", p.wavelength_nm},
                           {"light_level", p.light_level},
                           {"max_supersampling", p.max_supersampling},
                           {"samples_per_fringe", p.samples_per_fringe}};
    if (p.background_level >= 0) images["polarized"]["background_level"] = p.background_level;
  }
  if (scene.uv) {
    const UvImageSpec& u = *scene.uv;
    images["uv"] = {{"bit_depth", u.bit_depth},
                    {"bar_width_px", u.bar_width_px},
                    {"bar_level", u.bar_level},
                    {"grain_level", u.grain_level},
                    {"background_level", u.background_level},
                    {"supersampling", u.supersampling}};
  }
  j["images"] = images;
  j["effects"] = nlohmann::json::array();
  for (const Effect& e : scene.effects) j["effects"].push_back(EffectToJson(e));
  if (scene.allow_unbalanced) j["allow_unbalanced"] = true;
  j["force_balance_tolerance"] = scene.force_balance_tolerance;
  return j;
}

void SaveScene(const Scene& scene, const std::string& path) {
  WriteFileAtomic(path, SceneToJson(scene).dump(1) + "\n");
}

}  // namespace fringe
