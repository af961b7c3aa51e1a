// Crowded frames: the camera sees only the middle of a packing, so grains run off all four image
// edges, with the illumination, blur and noise of a real rig and, for dark-field polarized
// frames, the faint bright rim that refraction draws at every disk edge.
//
// The packing is the FIRE packing of packing.h (protocol kFixed) in a virtual cell larger than the
// image by four large diameters a side, so that the wall layering stays out of view. The image
// is a window on the middle of that cell: grains wholly outside it are dropped, grains cut by its
// edges keep all their contacts (a partner off the image becomes partner -1, the force stays), so
// every kept grain is exactly as balanced as in the packing and the scene validates with
// allow_unbalanced false. The scene has no cell (no walls in view).
//
// phi in view is steered to the request. The window is placed, among a grid of shifts of up to
// two large radii, where phi in view is closest to the request (loaded frames) or just above it
// (unloaded frames, whose centres are then dilated about the image centre, by at most 4%, until
// phi in view is the request: that only opens gaps, and there are no forces to keep). While the
// best window misses by more than phi_tolerance the packing is remade, up to max_attempts times,
// at a corrected cell fraction and with the next seed of a fixed sequence (a loose packing keeps
// its density fluctuations when remade from the same seed); the best window of all is kept.
//
// Frictionless disks carry forces only when jammed (phi above ~0.84 here; physics of packing.h),
// so `loaded` needs phi_in_view >= kMinLoadedPhiInView; the forces are then scaled by one common
// factor (which keeps every balance) to the requested mean pressure.
#ifndef FRINGE_IMAGING_SYNTHETIC_CROWDED_FRAME_H_
#define FRINGE_IMAGING_SYNTHETIC_CROWDED_FRAME_H_

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/scene.h"

namespace fringe {

// Lowest phi_in_view for which a frictionless packing is reliably jammed (carries forces).
constexpr double kMinLoadedPhiInView = 0.85;

struct CrowdedFrameOptions {
  // Image size, px, 16..60000 each; with the virtual cell (8 large radii a side, / 0.95) at most
  // 65535 px a side and 10^6 grains.
  int width_px = 480;
  int height_px = 360;
  double px_per_mm = 9.4;         // camera scale, px/mm, > 0
  double small_radius_px = 16.0;  // radius of the small grains, px, [2, 2000]
  double large_radius_px = 20.0;  // radius of the large grains, px, [small, 10 x small]
  double small_per_large = 1.0;   // small:large number ratio, [0, 1000]
  double phi_in_view = 0.80;      // grain-area fraction of the image, [0.5, 0.9]
  double phi_tolerance = 0.005;   // accepted |phi in view - phi_in_view|, [1e-4, 0.05]
  int max_attempts = 6;           // packings tried to meet phi_tolerance, 1..20
  std::uint64_t seed = 1;         // packing (sizes, positions, theta) and noise seed

  bool loaded = false;              // keep the packing's forces (phi_in_view >= 0.85), else none
  double pressure_N_per_m = 100.0;  // loaded: mean pressure of force-bearing grains, (0, 1e6]

  bool white = true;                     // images to describe in the scene
  bool polarized = true;                 //
  bool uv = false;                       //
  int bit_depth = 8;                     // of every image: 8, 16 or 32 (float)
  std::vector<double> background{0.75};  // white background, gray (1) or RGB (3), [0, 1]
  std::vector<double> grain{0.35};       // white grain colour, as many values, [0, 1]; may be
                                         // brighter than the background
  Field field = Field::kDark;            // polarized field
  double polarized_background = -1.0;    // polarized level outside grains, [0, 1]; < 0: default
  double rim_width_px = 0.0;             // polarized rim band width, px: 0 = none, or
                                         // (0, small_radius_px]
  double rim_level = 0.15;               // polarized rim band level, [0, 1]

  double illumination_amplitude = 0.0;      // I *= 1 + a u, u in [-1, 1] across the image, [-1, 1]
  double illumination_direction_rad = 0.5;  // direction of the gradient, rad, [-10, 10]
  double vignette_strength = 0.0;           // I *= 1 - s (r / r_corner)^2, [0, 1]
  double blur_sigma_px = 0.0;               // Gaussian blur, px, [0, 100]
  double noise_sigma = 0.0;  // additive Gaussian noise, fraction of full scale, [0, 1]

  // Throws std::invalid_argument "CrowdedFrameOptions.<field> = <value>: must be <bound>".
  void Check() const;
};

nlohmann::json CrowdedFrameOptionsToJson(const CrowdedFrameOptions& options);
// Strict (unknown keys, wrong types throw std::runtime_error naming `source`); missing keys keep
// their defaults; does not call Check().
CrowdedFrameOptions CrowdedFrameOptionsFromJson(const nlohmann::json& json,
                                                const std::string& source);

// The truth a crowded frame knows about itself.
struct CrowdedFrameReport {
  double phi_in_view = 0.0;            // GrainAreaFractionInView of the scene
  double border_grain_fraction = 0.0;  // BorderGrainFraction of the scene
  int grains = 0;                      // grains in the scene (wholly or partly in view)
  int grains_cut_left = 0;             // grains crossing each image edge
  int grains_cut_right = 0;
  int grains_cut_top = 0;
  int grains_cut_bottom = 0;
  int loaded_grains = 0;               // grains with non-zero forces
  double mean_pressure_N_per_m = 0.0;  // over grains in the scene with >= 2 contacts; 0 if none
  int attempts = 0;                    // packings made
  bool phi_within_tolerance = false;   // |phi_in_view - requested| <= phi_tolerance
  PackingReport packing;               // of the virtual cell the window was cut from
};

nlohmann::json CrowdedFrameReportToJson(const CrowdedFrameReport& report);

struct CrowdedFrame {
  Scene scene;
  CrowdedFrameReport report;
};

// Deterministic for given options. Throws std::invalid_argument from options.Check(), and
// std::runtime_error if a loaded frame comes out with no force-bearing grain in view.
CrowdedFrame MakeCrowdedFrame(const CrowdedFrameOptions& options);
Scene CrowdedFrameScene(const CrowdedFrameOptions& options);  // MakeCrowdedFrame(...).scene

// Grain area inside the image [-0.5, W - 0.5] x [-0.5, H - 0.5] over the image area. Each disk's
// part is exact (circle_coverage.h); the lens where two soft disks overlap is counted once (its
// exact area, taken as in view when the midpoint of its chord is).
double GrainAreaFractionInView(const Scene& scene);

// Share of the image border's length (the four edges of the same rectangle) that lies inside
// some grain: the exact union of the grains' chords along each edge.
double BorderGrainFraction(const Scene& scene);

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_CROWDED_FRAME_H_
