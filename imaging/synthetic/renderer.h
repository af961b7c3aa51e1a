// Renders a scene's white, polarized and UV images (docs/physics.md, "The photoelastic law",
// "Stress in a disk under point loads"). Lazy by construction: only the images the scene (and the
// caller) ask for are made, effects run only when listed, unloaded grains cost no stress
// evaluation, and stress is evaluated only at pixels a grain covers.
//
// Pixel values are area averages. Grain edges use the exact disk/pixel overlap area. Inside a
// loaded grain the fringe order N is evaluated at pixel centres; where it changes by more than
// 1/samples_per_fringe between neighbouring pixels the pixel is supersampled on an n x n grid with
// n = ceil(samples_per_fringe x change), capped at max_supersampling. Where even the cap cannot
// resolve the fringes (near the contact singularities) the pixel takes the area average of the
// oscillation, I0/2, and the grain is flagged in its render statistics (and truth.json).
#ifndef FRINGE_IMAGING_SYNTHETIC_RENDERER_H_
#define FRINGE_IMAGING_SYNTHETIC_RENDERER_H_

#include <cstdint>
#include <functional>
#include <opencv2/core.hpp>
#include <vector>

#include "imaging/synthetic/scene.h"

namespace fringe {

struct RenderOptions {
  bool white = true;          // render the white image if the scene has one
  bool polarized = true;      // render the polarized image if the scene has one
  bool uv = true;             // render the UV image if the scene has one
  bool apply_effects = true;  // run the scene's effects (off: the exact area-averaged image)
  // Called after each grain with (grains done, total); may be empty.
  std::function<void(size_t, size_t)> progress;
};

// What the renderer learnt about one grain (polarized image only; zeros otherwise).
struct GrainRenderInfo {
  int id = 0;
  bool loaded = false;
  double pressure_N_per_m = 0.0;               // docs/physics.md ("Grain pressure, energy and G²")
  double center_fringe_order = 0.0;            // N at the centre
  int64_t supersampled_pixels = 0;             // pixels averaged over sub-samples for fast fringes
  int64_t unresolved_pixels = 0;               // pixels set to the oscillation average I0/2
  double rim_traction_residual_N_per_m = 0.0;  // largest |traction| on the rim (should be ~0)
  double rim_traction_relative = 0.0;          // the same over the isotropic stress scale
};

struct RenderStats {
  int64_t stress_evaluations = 0;  // evaluations of the stress field (pixel centres + sub-samples)
  int64_t supersampled_pixels = 0;
  int64_t unresolved_pixels = 0;
  int64_t covered_pixels = 0;  // pixels touched by some grain
};

struct RenderedScene {
  cv::Mat white;      // BGR (or gray) at the scene's bit depth; empty if not rendered
  cv::Mat polarized;  // gray; empty if not rendered
  cv::Mat uv;         // gray; empty if not rendered
  std::vector<GrainRenderInfo> grains;  // one per scene grain, in scene order
  RenderStats stats;
};

RenderedScene RenderScene(const Scene& scene, const RenderOptions& options = {});

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_RENDERER_H_
