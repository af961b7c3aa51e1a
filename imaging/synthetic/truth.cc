#include "imaging/synthetic/truth.h"

namespace fringe {

nlohmann::json MakeTruth(const Scene& scene,
                         const RenderedScene& rendered,
                         const std::map<std::string, std::string>& files) {
  const nlohmann::json scene_json = SceneToJson(scene);
  nlohmann::json t;
  t["schema"] = "fringe.truth/1";
  t["image"] = scene_json["image"];
  t["material"] = scene_json["material"];
  if (scene.cell) t["cell"] = scene_json["cell"];
  t["grains"] = nlohmann::json::array();
  for (size_t i = 0; i < scene.grains.size(); ++i) {
    const Grain& g = scene.grains[i];
    const GrainRenderInfo& info = rendered.grains[i];
    nlohmann::json gj = scene_json["grains"][i];
    gj["pressure_N_per_m"] = info.pressure_N_per_m;
    gj["loaded"] = info.loaded;
    gj["edge"] = g.x_px - g.radius_px < -0.5 || g.y_px - g.radius_px < -0.5 ||
                 g.x_px + g.radius_px > scene.image.width - 0.5 ||
                 g.y_px + g.radius_px > scene.image.height - 0.5;
    if (!rendered.polarized.empty() && info.loaded) {
      gj["center_fringe_order"] = info.center_fringe_order;
      gj["supersampled_pixels"] = info.supersampled_pixels;
      gj["unresolved_pixels"] = info.unresolved_pixels;
      gj["fringes_unresolved"] = info.unresolved_pixels > 0;
      gj["rim_traction_residual_N_per_m"] = info.rim_traction_residual_N_per_m;
    }
    t["grains"].push_back(gj);
  }
  nlohmann::json images = nlohmann::json::object();
  auto describe = [&](const char* name, const cv::Mat& m, ImageKind kind) {
    if (m.empty()) return;
    nlohmann::json j = scene_json["images"][name];
    j["width"] = m.cols;
    j["height"] = m.rows;
    j["channels"] = m.channels();
    auto it = files.find(name);
    if (it != files.end()) j["file"] = it->second;
    j["effects"] = nlohmann::json::array();
    for (size_t e = 0; e < scene.effects.size(); ++e) {
      if (scene.effects[e].AppliesTo(kind)) j["effects"].push_back(scene_json["effects"][e]);
    }
    images[name] = j;
  };
  describe("white", rendered.white, ImageKind::kWhite);
  describe("polarized", rendered.polarized, ImageKind::kPolarized);
  describe("uv", rendered.uv, ImageKind::kUv);
  t["images"] = images;
  t["render"] = {{"stress_evaluations", rendered.stats.stress_evaluations},
                 {"supersampled_pixels", rendered.stats.supersampled_pixels},
                 {"unresolved_pixels", rendered.stats.unresolved_pixels}};
  return t;
}

}  // namespace fringe
