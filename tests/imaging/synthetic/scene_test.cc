// Scene parsing is strict and its errors say where: file, JSON path, bound.
#include "imaging/synthetic/scene.h"

#include <gtest/gtest.h>

#include "util/json_reader.h"

namespace fringe {
namespace {

// The example of the scene schema (docs/scene.md), one grain in diametral compression.
constexpr char kExample[] = R"({
  "schema": "fringe.scene/1",
  "image": {"width": 800, "height": 600, "px_per_mm": 9.4},
  "material": {"fringe_value_N_per_m": 700.0, "thickness_mm": 6.35},
  "grains": [
    {"id": 0, "x": 120.5, "y": 80.25, "radius": 60.0, "theta": 0.3,
     "contacts": [{"angle": 0.0, "normal": 1.5, "tangential": 0.0},
                  {"angle": 3.14159265358979, "normal": 1.5, "tangential": 0.0}]}
  ],
  "images": {
    "white": {"bit_depth": 8, "background": [0.78, 0.75, 0.47], "grain": [0.35, 0.24, 0.24]},
    "polarized": {"bit_depth": 16, "field": "dark", "wavelength_nm": 510},
    "uv": {"bit_depth": 8, "bar_width_px": 8, "bar_level": 1.0, "grain_level": 0.1, "background_level": 0.0}
  },
  "effects": [{"type": "blur", "sigma_px": 1.0}, {"type": "gaussian_noise", "sigma": 0.01, "seed": 3}]
})";

nlohmann::json Example() { return nlohmann::json::parse(kExample); }

std::string ErrorOf(const nlohmann::json& j) {
  try {
    SceneFromJson(j, "scene.json");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(Scene, ParsesTheSchemaExample) {
  const Scene s = SceneFromJson(Example(), "scene.json");
  ASSERT_EQ(s.grains.size(), 1u);
  EXPECT_EQ(s.grains[0].contacts.size(), 2u);
  EXPECT_DOUBLE_EQ(s.grains[0].radius_px, 60.0);
  ASSERT_TRUE(s.white && s.polarized && s.uv);
  EXPECT_EQ(s.polarized->bit_depth, 16);
  ASSERT_EQ(s.effects.size(), 2u);
  EXPECT_EQ(s.effects[1].type, EffectType::kGaussianNoise);
  EXPECT_EQ(s.effects[1].seed, 3u);
}

TEST(Scene, ContactPatchWidthRoundTrips) {
  nlohmann::json j = Example();
  j["grains"][0]["contacts"][0]["half_width_px"] = 4.5;
  const Scene s = SceneFromJson(j, "scene.json");
  EXPECT_EQ(s.grains[0].contacts[0].half_width_px, 4.5);
  EXPECT_EQ(s.grains[0].contacts[1].half_width_px, 0.0);  // a point load by default
  const nlohmann::json back = SceneToJson(s);
  EXPECT_EQ(back["grains"][0]["contacts"][0]["half_width_px"], 4.5);
  EXPECT_FALSE(back["grains"][0]["contacts"][1].contains("half_width_px"));
}

TEST(Scene, RoundTripsThroughJson) {
  const Scene a = SceneFromJson(Example(), "a");
  const Scene b = SceneFromJson(SceneToJson(a), "b");
  EXPECT_EQ(SceneToJson(a), SceneToJson(b));
}

TEST(Scene, ImagesNotListedAreAbsent) {
  nlohmann::json j = Example();
  j["images"].erase("white");
  j["images"].erase("uv");
  const Scene s = SceneFromJson(j, "scene.json");
  EXPECT_FALSE(s.white.has_value());
  EXPECT_FALSE(s.uv.has_value());
  EXPECT_TRUE(s.polarized.has_value());
}

TEST(Scene, UnknownKeysAreErrorsNamingTheirPath) {
  nlohmann::json j = Example();
  j["grains"][0]["contacts"][1]["nromal"] = 1.0;
  EXPECT_EQ(ErrorOf(j), "scene.json: /grains/0/contacts/1/nromal: unknown key");
  j = Example();
  j["images"]["uv"]["bar_widht_px"] = 3;
  EXPECT_EQ(ErrorOf(j), "scene.json: /images/uv/bar_widht_px: unknown key");
  j = Example();
  j["colour"] = "red";
  EXPECT_EQ(ErrorOf(j), "scene.json: /colour: unknown key");
  j = Example();
  j["effects"][0]["sigma"] = 1;  // gaussian_noise's key on a blur
  EXPECT_EQ(ErrorOf(j), "scene.json: /effects/0/sigma: unknown key");
}

TEST(Scene, ValuesOutOfBoundsNameFieldAndBound) {
  struct Case {
    const char* pointer;
    nlohmann::json value;
    const char* expected;
  };
  const std::vector<Case> cases = {
      {"/grains/0/radius", -1.0, "scene.json: /grains/0/radius = -1: must be in (0, 100000]"},
      {"/image/width", 0, "scene.json: /image/width = 0: must be in [1, 65535]"},
      {"/image/px_per_mm", "9.4", "scene.json: /image/px_per_mm: expected a number, got string"},
      {"/images/polarized/bit_depth", 12,
       "scene.json: /images/polarized/bit_depth = 12: must be 8, 16 or 32"},
      {"/images/polarized/field", "grey",
       "scene.json: /images/polarized/field = \"grey\": must be one of dark, bright"},
      {"/grains/0/contacts/0/normal", -2.0,
       "scene.json: /grains/0/contacts/0/normal = -2: must be in [0, 1000000]"},
      {"/effects/1/sigma", 2.0, "scene.json: /effects/1/sigma = 2: must be in [0, 1]"},
      {"/effects/0/type", "sharpen",
       "scene.json: /effects/0/type: unknown effect type 'sharpen' (known: blur, gaussian_noise, "
       "poisson_noise, illumination_gradient, vignette, gamma, jpeg, white_light, rim)"},
      {"/schema", "fringe.scene/2",
       "scene.json: /schema = \"fringe.scene/2\": expected \"fringe.scene/1\""},
      {"/grains/0/contacts/1/half_width_px", -1.0,
       "scene.json: /grains/0/contacts/1/half_width_px = -1: must be in [0, 100000]"},
      {"/grains/0/contacts/1/half_width_px", 31.0,
       "scene.json: /grains/0/contacts/1/half_width_px = 31: must be at most half the grain's "
       "radius (30 px)"},
  };
  for (const Case& c : cases) {
    nlohmann::json j = Example();
    j[nlohmann::json::json_pointer(c.pointer)] = c.value;
    EXPECT_EQ(ErrorOf(j), c.expected) << c.pointer;
  }
  nlohmann::json j = Example();
  j.erase("grains");
  EXPECT_EQ(ErrorOf(j), "scene.json: /: missing required key \"grains\"");
}

TEST(Scene, UnbalancedGrainIsAnErrorNamingIt) {
  nlohmann::json j = Example();
  j["grains"][0]["id"] = 17;
  j["grains"][0]["contacts"][1]["normal"] = 1.0;
  const std::string error = ErrorOf(j);
  EXPECT_NE(error.find("scene.json: /grains/0/contacts: grain 17: forces do not balance"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("allow_unbalanced"), std::string::npos);
  j["allow_unbalanced"] = true;
  EXPECT_EQ(ErrorOf(j), "");
}

TEST(Scene, UnbalancedTorqueIsAnError) {
  nlohmann::json j = Example();
  j["grains"][0]["contacts"][0]["tangential"] = 0.2;
  j["grains"][0]["contacts"][1]["tangential"] = 0.2;  // forces cancel, torques add
  EXPECT_NE(ErrorOf(j).find("torques do not balance"), std::string::npos);
  j["grains"][0]["contacts"][1]["tangential"] = -0.2;  // both: net force 0.4 N along y
  EXPECT_NE(ErrorOf(j).find("forces do not balance"), std::string::npos);
}

TEST(Scene, DuplicateIdsAreErrors) {
  nlohmann::json j = Example();
  j["grains"].push_back(j["grains"][0]);
  EXPECT_EQ(ErrorOf(j), "scene.json: /grains/1/id = 0: duplicate grain id");
}

TEST(Scene, ThetaIsNormalisedToZeroPi) {
  nlohmann::json j = Example();
  j["grains"][0]["theta"] = 0.3 + 3.14159265358979323846;
  EXPECT_NEAR(SceneFromJson(j, "s").grains[0].theta_rad, 0.3, 1e-12);
  j["grains"][0]["theta"] = -0.3;
  EXPECT_NEAR(SceneFromJson(j, "s").grains[0].theta_rad, 3.14159265358979323846 - 0.3, 1e-12);
}

TEST(Scene, SyntaxErrorsGiveLineAndColumn) {
  try {
    ParseJson("{\n  \"schema\": \"fringe.scene/1\",\n  \"image\": {,}\n}", "bad.json");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("bad.json:3:", 0), 0u) << e.what();
  }
}

TEST(Scene, PressureFollowsPhysicsSection4) {
  const Scene s = SceneFromJson(Example(), "s");
  // 3 N of normal load on R = 60 px at 9.4 px/mm: 3 / (2 pi 6.383 mm) = 74.80 N/m.
  EXPECT_NEAR(GrainPressureNPerM(s.grains[0], 9.4), 3.0 / (2 * 3.14159265358979 * 60 / 9400), 1e-9);
}

TEST(Scene, RimEffectParsesStrictlyAndRoundTrips) {
  nlohmann::json j = Example();
  j["effects"] = {{{"type", "rim"}, {"width_px", 2.5}, {"level", 0.2}, {"images", {"polarized"}}}};
  const Scene s = SceneFromJson(j, "scene.json");
  ASSERT_EQ(s.effects.size(), 1u);
  EXPECT_EQ(s.effects[0].type, EffectType::kRim);
  EXPECT_DOUBLE_EQ(s.effects[0].width_px, 2.5);
  EXPECT_DOUBLE_EQ(s.effects[0].level, 0.2);
  EXPECT_FALSE(s.effects[0].AppliesTo(ImageKind::kWhite));
  EXPECT_EQ(SceneToJson(SceneFromJson(SceneToJson(s), "b")), SceneToJson(s));

  struct Case {
    const char* pointer;
    nlohmann::json value;
    const char* expected;
  };
  const std::vector<Case> cases = {
      {"/effects/0/width_px", 0.0, "scene.json: /effects/0/width_px = 0: must be in (0, 100000]"},
      {"/effects/0/level", 1.5, "scene.json: /effects/0/level = 1.5: must be in [0, 1]"},
      {"/effects/0/sigma_px", 1.0, "scene.json: /effects/0/sigma_px: unknown key"},
  };
  for (const Case& c : cases) {
    nlohmann::json bad = j;
    bad[nlohmann::json::json_pointer(c.pointer)] = c.value;
    EXPECT_EQ(ErrorOf(bad), c.expected) << c.pointer;
  }
  nlohmann::json missing = j;
  missing["effects"][0].erase("level");
  EXPECT_EQ(ErrorOf(missing), "scene.json: /effects/0: missing required key \"level\"");
  // One rim per image: a second one for the polarized image (the first names no images, so it
  // applies to every image) is an error naming it.
  nlohmann::json two = j;
  two["effects"].insert(two["effects"].begin(),
                        nlohmann::json{{"type", "rim"}, {"width_px", 1.0}, {"level", 0.5}});
  EXPECT_EQ(ErrorOf(two),
            "scene.json: /effects/1: a second rim for the polarized image: at most one rim per "
            "image");
}

}  // namespace
}  // namespace fringe

namespace fringe {
namespace {

// A grain left nearly unloaded by a relaxation is held to 1e-3 of the scene's mean load, not to
// its own: 1e-11 N of imbalance on a 1e-9 N grain is invisible next to 2 N grains.
TEST(Scene, NearlyUnloadedGrainIsHeldToTheScenesLoadScale) {
  Scene s;
  Grain loaded;
  loaded.id = 0;
  loaded.x_px = 100;
  loaded.y_px = 100;
  loaded.radius_px = 30;
  loaded.contacts.push_back({0.0, 2.0, 0.0, -1, Wall::kNone});
  loaded.contacts.push_back({3.14159265358979, 2.0, 0.0, -1, Wall::kNone});
  Grain weak = loaded;
  weak.id = 1;
  weak.x_px = 300;
  weak.contacts = {{0.0, 1e-9, 0.0, -1, Wall::kNone},
                   {3.14159265358979, 1e-9 - 3e-11, 0.0, -1, Wall::kNone}};
  s.grains = {loaded, weak};
  EXPECT_NO_THROW(ValidateScene(s, "scene.json"));
  // An imbalance that is large against the load scale still fails.
  s.grains[1].contacts[0].normal_N = 6e-3;
  s.grains[1].contacts[1].normal_N = 1e-3;
  EXPECT_THROW(ValidateScene(s, "scene.json"), std::runtime_error);
}

}  // namespace
}  // namespace fringe
