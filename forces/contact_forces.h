// Contact forces from the fringes: the renderer run backwards, one grain at a time.
//
// Forward model. A grain's stress is the renderer's (DiskStress: the Flamant fields of its contact
// forces plus the isotropic term), and it is linear in the forces: per contact a unit normal and
// a unit tangential load give basis fields b(x) = (sxx - syy, 2 sxy), so the fringe order is
// N(x) = |sum_j p_j b_j(x)| / f_sigma. The intensity is the renderer's PolarizedModel of N (dark or
// bright field, white light), area-averaged over `sampling` x `sampling` sub-samples a pixel,
// with the background outside the disk, then blurred by the scene's blur effects (the same
// cv::GaussianBlur). With `fit_light`, a per-grain gain and offset absorb the illumination
// (gradient, vignette, an unknown light level). Derivatives are analytic: dI/dp_j =
// I'(N) (u . b_j) / (|u| f_sigma), u = sum p_j b_j, averaged and blurred like the intensity.
//
// Pixels used: those whose centre lies within R - pad of the grain's centre (pad at least the
// rim band's width + 1 when the scene draws one) and whose fringes the sampling resolves (the
// local fringe density below sampling / 4 fringes per pixel, from the current forces: near a
// contact the orders diverge and no finite sampling follows them).
//
// Solve. Levenberg-Marquardt on the pixel residuals in units of the image noise, normal forces
// kept >= 0. Newton's laws by a weighted residual, not a parameterisation: rows
// (sum f_x, sum f_y, sum F_t) / (balance_tolerance x sum F_n), so an imbalance of that share costs
// one pixel's noise. A parameterisation of the balanced subspace is exact only for exact contact
// angles; detected angles are off by a degree or two, and then the only balanced forces of two
// nearly opposite contacts are zero. Starts: a log grid of equal normal forces (centre fringe
// order 0.02-30), its best local minima, and the best one reweighted per contact by the fringe
// gradient energy (G^2) near each contact; the best solution is kept. A second solution whose
// cost is within `ambiguity_tolerance` of the best with forces more than 10 % different makes the
// grain `ambiguous`, and both are reported.
#ifndef FRINGE_FORCES_CONTACT_FORCES_H_
#define FRINGE_FORCES_CONTACT_FORCES_H_

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "imaging/synthetic/scene.h"

namespace fringe {

// How the stored pixel values relate to light. I = sin^2(pi N) holds for light, so the fit works in
// linear light: the image is first mapped through the inverse of the camera's response.
enum class CameraResponse {
  kAuto,    // the scene's gamma effect when it lists one (a power), else linear; the file-level
            // call (FitForcesFromFiles) makes a JPEG without such a scene sRGB
  kLinear,  // values are light (a raw-developed 16-bit TIFF, a render)
  kSrgb,    // the sRGB curve (IEC 61966-2-1) of consumer cameras' JPEGs
  kPower,   // stored = light^camera_exponent (the renderer's gamma effect)
};
std::string ToString(CameraResponse response);
CameraResponse CameraResponseFromString(const std::string& name);  // std::invalid_argument

// Where the contact angles are refined (with angle_bound_rad > 0).
enum class AngleSearch {
  kFull,    // at full resolution after the search: steps of a half, a quarter and an eighth of
            // the bound, each trial refitted on the whole grain (most accurate; 3-4x the fit)
  kCoarse,  // on the search's binned copy before the full-resolution refinement, same steps
            // (about 1.1x the fit); grains too small to be binned are refined at full resolution
};
std::string ToString(AngleSearch search);
AngleSearch AngleSearchFromString(const std::string& name);  // std::invalid_argument

// The image (one channel, [0, 1] float) in linear light under `response` (not kAuto).
cv::Mat ToLinearLight(const cv::Mat& unit, CameraResponse response, double exponent);
// kAuto resolved for `scene`: kPower with the exponent of its polarized image's gamma effect, or
// kLinear; any other response is returned as it is. `exponent` is set for kPower.
CameraResponse ResolveCameraResponse(CameraResponse response, const Scene& scene, double* exponent);

struct ForceFitOptions {
  bool tangential = true;             // fit tangential forces (off: normal forces only)
  int sampling = 2;                   // forward-model sub-samples per pixel axis, 1..8
  double rim_pad_px = 2.0;            // pixels used lie within R - pad, [0, 100]
  double balance_tolerance = 1e-3;    // imbalance / sum F_n costing one pixel's noise, (0, 1]
  int restarts = 1;                   // grid minima started from, 1..10
  int max_iterations = 60;            // Levenberg-Marquardt iterations per start, 1..1000
  bool fit_light = true;              // per-grain gain and offset
  double ambiguity_tolerance = 0.02;  // relative cost gap below which two solutions tie, [0, 1]
  double noise_sigma = 0.0;           // image noise, fraction of full scale; 0: estimated
  int threads = 1;                    // grains fitted in parallel, 1..256
  bool network = true;                // fringe forces: the third-law pass after the grain fits
  // Grains larger than 1.5 x this are searched on a copy binned to about this radius, then
  // refined at full resolution; 0: always full resolution. [0, 1000] px.
  double coarse_radius_px = 12.0;
  // Start from the scene's forces (in a sequence: the previous step's fit of the same grain). A
  // fit from them that reaches the noise (chi^2 <= 2) is kept without the search; otherwise they
  // are one more start. Either way their solution is kept over any other whose cost is within
  // ambiguity_tolerance of it, so forces keep their identities from step to step.
  bool warm_start = false;
  // Contact angles: fixed (0), or each refined within +- this of the scene's (coordinate descent,
  // steps of a half, a quarter and an eighth of it, where angle_search says), rad, [0, 0.3].
  double angle_bound_rad = 0.0;
  AngleSearch angle_search = AngleSearch::kFull;
  // Half-width of every contact's patch (Contact::half_width_px, Hertz pressure), px; < 0: each
  // contact's own from the scene (0 there: point loads). At most half the grain's radius.
  // [-1, 1000].
  double contact_half_width_px = -1.0;
  CameraResponse camera_response = CameraResponse::kAuto;
  double camera_exponent = 1.0 / 2.2;  // with kPower: stored = light^exponent, (0, 10]

  // Throws std::invalid_argument "ForceFitOptions.<field> = <value>: must be <bound>".
  void Check() const;
};
nlohmann::json ForceFitOptionsToJson(const ForceFitOptions& options);

// Strict: unknown keys and wrong types throw std::runtime_error naming `source`.
ForceFitOptions ForceFitOptionsFromJson(const nlohmann::json& json, const std::string& source);

struct ContactForceFit {
  double normal_N = 0.0;
  double tangential_N = 0.0;
  double normal_se_N = 0.0;      // standard errors from the covariance, scaled by the fit's
  double tangential_se_N = 0.0;  // reduced chi^2 when above 1 and by the residual's
                                 // correlation area (GrainForceFit::correlation_area)
  double angle_rad = 0.0;        // the contact's angle: the scene's, or refined (angle_bound_rad)
  double residual_rms = 0.0;     // pixel residual RMS within 0.45 R of the contact, full scale
  double half_width_px = 0.0;    // the patch half-width the fit modelled (0: a point load)
};

struct GrainForceFit {
  int grain_index = 0;  // in the scene
  int id = 0;
  std::vector<ContactForceFit> contacts;  // in the grain's contact order
  // Forces of the runner-up solution when `ambiguous` (normal, then tangential, per contact).
  std::vector<ContactForceFit> alternative;
  int pixels = 0;      // residual pixels used
  int excluded = 0;    // pixels inside the pad whose fringes the sampling cannot resolve
  int iterations = 0;  // of the kept solution
  double rms = 0.0;    // pixel residual RMS, fraction of full scale
  double chi2 = 0.0;   // rms^2 / noise^2: ~1 for a fit down to the noise
  double gain = 1.0;   // per-grain light gain and offset (1 and 0 without fit_light)
  double offset = 0.0;
  double imbalance = 0.0;  // |sum f| / sum F_n after the fit
  // G^2 (mean squared intensity gradient, full scale per px) of the grain's inner pixels,
  // measured and redrawn from the fit (noise-free, with its gain and offset).
  double g2_measured = 0.0;
  double g2_fitted = 0.0;
  // The residual's correlation area, px (>= 1): how many pixels share one pixel's error (1 for
  // white noise). The standard errors count pixels / this as independent.
  double correlation_area = 1.0;
  // one_contact, ambiguous, poor_fit, saturated, unloaded, invented_fringes
  std::vector<std::string> flags;
};

// Fits the forces of scene grain `index` to `polarized` (gray, any depth; the scene's polarized
// image description gives field, light levels and optics). Centres, radii and contact angles
// come from the scene; its forces are ignored (use FitGrainForcesFrom to start from them).
GrainForceFit FitGrainForces(const cv::Mat& polarized,
                             const Scene& scene,
                             size_t index,
                             const ForceFitOptions& options);

// The frame-level second search of FitForces: the fits (indices into `fits`) of grains searched
// on a binned copy and left poorly explained against the frame (chi^2 above 2 and twice the
// frame's median chi^2: texture or an underestimated noise raise every grain's), to be searched
// again with SecondSearchOptions (binned half as much); KeepBetterFit keeps the lower chi^2.
std::vector<size_t> SecondSearchFits(const Scene& scene,
                                     const std::vector<GrainForceFit>& fits,
                                     const ForceFitOptions& options);
ForceFitOptions SecondSearchOptions(const ForceFitOptions& options);
void KeepBetterFit(GrainForceFit* first, GrainForceFit second);

// The noise (fraction of full scale) of a frame whose noise is not known, from the pixels of the
// scene's grains with contacts away from their contacts and rims: the spread of the image about
// its smoothing at 0.08 R (camera noise and the disks' texture, which no stress field explains).
// FitForces and FitGrainForces use it when neither the options nor the scene give the noise; the
// whole-frame pixel noise when no grain qualifies.
double GrainNoiseSigma(const cv::Mat& unit, const Scene& scene);

// Flags `invented_fringes` on the fits whose redrawn G^2 over measured G^2 exceeds 3 x the
// frame's median ratio (with at least 5 grains to judge by): the fit drew fringes the image does
// not have. FitForces calls it last.
void FlagInventedFringes(std::vector<GrainForceFit>* fits);

// Every grain with at least one contact, in parallel over `options.threads`, then the second
// search of the poorly explained ones.
std::vector<GrainForceFit> FitForces(const cv::Mat& polarized,
                                     const Scene& scene,
                                     const ForceFitOptions& options);

// The network pass (Newton's third law): the two sides of a contact between two fitted grains
// (partner ids that name each other, at opposite rim angles) carry the same normal and the same
// tangential force in each grain's own convention. One weighted least-squares problem over all
// contacts: each fitted side pulls its contact's force towards its value with weight
// 1 / standard error^2, and every grain's force and torque balance is kept with the fit's
// weight (balance_tolerance). Contacts with one side (walls, partners not fitted) keep their own
// value under the same balance. The fits are updated in place.
struct NetworkReport {
  int pairs = 0;      // contacts seen from both sides
  int one_sided = 0;  // contacts with one fitted side
  // Median over pairs of |F_n(a) - F_n(b)| / mean, before the pass (0 after, by construction).
  double disagreement_before = 0.0;
  // Median over fitted grains of |sum f| / sum F_n, before and after.
  double imbalance_before = 0.0;
  double imbalance_after = 0.0;
  // Median over sides of |change| / standard error: how far the pass moved the fits.
  double median_shift_se = 0.0;
};
NetworkReport ReconcileContacts(const Scene& scene,
                                const ForceFitOptions& options,
                                std::vector<GrainForceFit>* fits);
nlohmann::json NetworkReportToJson(const NetworkReport& report);

// The scene with the fitted forces in place (allow_unbalanced set: fitted forces balance only to
// the fit's precision).
Scene WithFittedForces(const Scene& scene, const std::vector<GrainForceFit>& fits);

nlohmann::json GrainForceFitToJson(const GrainForceFit& fit);

}  // namespace fringe

#endif  // FRINGE_FORCES_CONTACT_FORCES_H_
