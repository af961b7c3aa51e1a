// The scene: what the synthetic renderer draws and what truth.json reports. Coordinates and
// conventions are those of docs/physics.md ("Coordinates and units"): x is the column, y the row,
// pixel centres on integers, angles from +x towards +y. A contact at rim angle alpha sits at centre
// + R (cos alpha, sin alpha); its normal force is compressive when positive (pointing into the
// grain) and its tangential force is positive along (-sin alpha, cos alpha).
#ifndef FRINGE_IMAGING_SYNTHETIC_SCENE_H_
#define FRINGE_IMAGING_SYNTHETIC_SCENE_H_

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace fringe {

// Which wall of the cell a contact touches, if any.
enum class Wall { kNone, kLeft, kRight, kTop, kBottom };
std::string ToString(Wall wall);
Wall WallFromString(const std::string& name);  // throws std::invalid_argument

struct Contact {
  double angle_rad = 0.0;     // rim angle alpha of the contact point
  double normal_N = 0.0;      // normal force, N, > 0 compressive
  double tangential_N = 0.0;  // tangential force, N, along (-sin alpha, cos alpha)
  int partner_id = -1;        // id of the touching grain, -1 if none or a wall
  Wall wall = Wall::kNone;    // the wall touched, if the partner is a wall
  // Half-width a of the contact patch along the rim, px: the forces spread over it as a Hertz
  // pressure, p(s) ~ sqrt(1 - s^2 / a^2) (soft disks touch over a patch; a point load's stress
  // diverges where the real one is smooth). 0: a point load. [0, R / 2].
  double half_width_px = 0.0;
};

struct Grain {
  int id = 0;
  double x_px = 0.0;
  double y_px = 0.0;
  double radius_px = 1.0;
  double theta_rad = 0.0;  // orientation of the UV bar, [0, pi)
  std::vector<Contact> contacts;

  bool Loaded() const;  // any contact carries a non-zero force
};

struct ImageGeometry {
  int width = 800;         // px, 1..65535
  int height = 600;        // px, 1..65535
  double px_per_mm = 9.4;  // camera scale, > 0
};

struct Material {
  double fringe_value_N_per_m = 700.0;  // f_sigma at the reference wavelength, > 0
  double thickness_mm = 6.35;           // disk thickness T, > 0 (cancels in N, used for Pa)
};

// Walls of the cell, px. Optional: scenes made by `fringe synth packing` carry them.
struct Cell {
  double x_left = 0.0;
  double x_right = 0.0;
  double y_top = 0.0;
  double y_bottom = 0.0;
};

struct WhiteImageSpec {
  int bit_depth = 8;                                 // 8, 16 or 32 (float)
  std::vector<double> background{0.78, 0.75, 0.47};  // RGB (3 values) or gray (1), [0, 1]
  std::vector<double> grain{0.35, 0.24, 0.24};       // same number of values as background
};

enum class Field { kDark, kBright };
std::string ToString(Field field);
Field FieldFromString(const std::string& name);  // throws std::invalid_argument

struct PolarizedImageSpec {
  int bit_depth = 16;               // 8, 16 or 32 (float)
  Field field = Field::kDark;       // dark: I = I0 sin^2(pi N); bright: I = I0 cos^2(pi N)
  double wavelength_nm = 510.0;     // reference wavelength lambda0 at which f_sigma holds, > 0
  double light_level = 1.0;         // I0, fraction of full scale, [0, 1]
  double background_level = -1.0;   // outside the grains, [0, 1]; < 0: 0 for dark, I0 for bright
  int max_supersampling = 16;       // cap on sub-samples per pixel axis, 1..64
  double samples_per_fringe = 4.0;  // sub-samples per fringe period along the phase gradient, > 0
};

struct UvImageSpec {
  int bit_depth = 8;              // 8, 16 or 32 (float)
  double bar_width_px = 8.0;      // full width of the fluorescent bar, > 0
  double bar_level = 1.0;         // [0, 1]
  double grain_level = 0.1;       // [0, 1]
  double background_level = 0.0;  // [0, 1]
  int supersampling = 8;          // sub-samples per axis on bar and rim edge pixels, 1..64
};

enum class ImageKind { kWhite, kPolarized, kUv };
std::string ToString(ImageKind kind);
ImageKind ImageKindFromString(const std::string& name);  // throws std::invalid_argument

enum class EffectType {
  kBlur,                  // Gaussian blur, sigma_px
  kGaussianNoise,         // additive, sigma (fraction of full scale), seed
  kPoissonNoise,          // shot noise, photons at full scale, seed
  kIlluminationGradient,  // I *= 1 + amplitude * u, u in [-1, 1] along direction_rad
  kVignette,              // I *= 1 - strength * (r / r_corner)^2
  kGamma,                 // I = I^gamma
  kJpeg,                  // JPEG re-encoding at quality (1..100)
  kWhiteLight,            // polarized only: integrate sin^2 over a spectrum
  kRim,                   // a band of level inside every grain's edge, drawn by the renderer
};
std::string ToString(EffectType type);
EffectType EffectTypeFromString(const std::string& name);  // throws std::invalid_argument

struct Effect {
  EffectType type = EffectType::kBlur;
  std::vector<ImageKind> images;       // images it applies to; empty = every rendered image
  double sigma_px = 0.0;               // blur
  double sigma = 0.0;                  // gaussian_noise
  double photons = 0.0;                // poisson_noise: photons at full scale, > 0
  unsigned long long seed = 0;         // gaussian_noise, poisson_noise
  double amplitude = 0.0;              // illumination_gradient, [-1, 1]
  double direction_rad = 0.0;          // illumination_gradient
  double strength = 0.0;               // vignette, [0, 1]
  double gamma = 1.0;                  // gamma, > 0
  int quality = 90;                    // jpeg, 1..100
  std::vector<double> wavelengths_nm;  // white_light: sample wavelengths (default set if empty)
  std::vector<double> weights;         // white_light: spectrum x camera response per wavelength
  double width_px = 0.0;               // rim: full width of the band inside the edge, px, > 0
  double level = 0.0;                  // rim: intensity of the band, [0, 1]

  bool AppliesTo(ImageKind kind) const;
};

struct Scene {
  ImageGeometry image;
  Material material;
  std::optional<Cell> cell;
  std::vector<Grain> grains;
  std::optional<WhiteImageSpec> white;
  std::optional<PolarizedImageSpec> polarized;
  std::optional<UvImageSpec> uv;
  std::vector<Effect> effects;    // applied in this order
  bool allow_unbalanced = false;  // render grains whose forces or torques do not balance
  // Allowed |sum f| and |sum F_t| relative to max(the grain's sum |f|, 1e-3 x the mean sum |f|
  // of the scene's loaded grains), (0, 1].
  double force_balance_tolerance = 1e-3;
};

// Parses a scene (schema "fringe.scene/1"). Strict: an unknown key, a wrong type or a value out
// of range throws std::runtime_error naming `source`, the JSON path and the bound.
Scene SceneFromJson(const nlohmann::json& json, const std::string& source);
Scene LoadScene(const std::string& path);
nlohmann::json SceneToJson(const Scene& scene);
void SaveScene(const Scene& scene, const std::string& path);  // atomic

// Checks the physics: forces balance on every grain (unless allow_unbalanced), grains inside
// bounds. Throws std::runtime_error naming the grain. Called by SceneFromJson.
void ValidateScene(const Scene& scene, const std::string& source);

// Pressure per unit thickness of a grain, N/m (docs/physics.md, "Grain pressure, energy and G²"):
// sum of normal forces / (2 pi R).
double GrainPressureNPerM(const Grain& grain, double px_per_mm);

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_SCENE_H_
