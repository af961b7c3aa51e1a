// `fringe bench accuracy`: what accuracy costs in time. Renders a seeded reference scene, then for
// every accuracy knob of the image stages and of the contact-force fit measures the error against
// the truth the renderer knows and the time per call (median of `runs` timed calls in this
// process, after one untimed warm-up call whose output is the one scored; every call is
// deterministic, so the scored output is the output of every call; the forces stage differs,
// see below). Time is process CPU time with OpenCV's thread pool switched off for the
// sweep (every stage then runs on one thread), so other jobs on a shared machine inflate it far
// less than wall time; the wall times of the same calls are kept too.
//
// Scenes. full: imaging/synthetic/reference_scenes.h's FullFramePacking() (5184 x 3456 px, 1000
// grains, 9.4 px/mm, seed 1), the frame every benchmark shares. small: the same packing generator
// on 1296 x 864 px with 50 grains (seed 1). The measured images carry the rig's optics (blur 1 px,
// then Gaussian noise sigma 0.02, seed 1): 8-bit BGR white, 16-bit polarized, 8-bit UV.
//
// Stages, each a table, with its primary error (the y axis of its Pareto front) first:
//  detection  FindGrains on the white image (radii estimated, as by default). Truth grains and
//             detections are matched one to one, nearest first, within half the true radius.
//             Errors: centre RMS over matched grains (px), missed and false grains, radius RMS.
//             Only rows that miss and invent no grain may be on the front. Baselines:
//             cv::HoughCircles (its best setting of a grid searched on the small scene, radii
//             given) and the full-resolution score by a spatial correlation and by cv::filter2D
//             (accuracy_baselines.h); FindGrains at coarse_scale 1 is the full-resolution DFT.
//  g2         MeasureG2 on the noisy polarized image at the true circles. Reference: MeasureG2
//             with the same operator and rim pad, no noise correction, on the same scene
//             rendered with the rig's blur but without its noise, at max_supersampling 64 in
//             float: the best that operator can do on that mask and those optics. The error is
//             what noise, 16-bit storage, the supersampling cap and the noise correction cost;
//             not the operator's own discretisation or the blur, which the G^2 -> pressure
//             calibration absorbs. Error: RMS of (G^2 - ref) / ref over the grains whose
//             reference G^2 >= 1e-4 /px^2.
//  orientation  MeasureOrientations on the noisy UV image at the true circles. Error: RMS of the
//             pi-periodic angle difference (deg) over grains with theta whose bar is not clipped.
//  renderer_polarized  The polarized image alone, noise-free float, against the same scene at
//             max_supersampling 64 (samples_per_fringe 4). "Contact handling" in this renderer is
//             the unresolved-fringe rule: a pixel whose fringes would need more sub-samples than
//             the cap takes the oscillation average I0/2; sweeping the cap and samples_per_fringe
//             sweeps it. Error: RMS intensity error (fraction of full scale) over pixels within a
//             grain; also the worst grain-mean error and the unresolved pixel count. The
//             reference itself still has unresolved pixels (reported).
//  renderer_uv  The UV image alone, noise-free float, UvImageSpec.supersampling against 64.
//  step       DetectStep with each named preset (StepOptionsPreset): whole-step time and every
//             error at the detected circles. No front (two rows).
//  forces     FitGrainForces (forces/contact_forces.h) on the noisy 16-bit polarized image, given
//             true centres, radii and contact angles, on a seeded subset of the interior grains
//             (wholly in view, no wall contact, loaded, two contacts or more): 40 grains on full,
//             20 on small (seed 1). The packing's forces are physical (F = k overlap,
//             frictionless: no tangential loads). Knobs: the default, then one changed at a time:
//             sampling 1 / 3, restarts 3, tangential off, coarse_radius_px 20 and 0 (full
//             resolution). Errors over the fitted grains' contacts whose true normal force exceeds
//             2 % of their median: median (primary) and 90th percentile of |F_n - true| / true;
//             median of |F_t - true| / true F_n (tangential rows only); the share of grains flagged
//             (any flag). Time: CPU of FitGrainForces (what FitForces runs per grain, one thread)
//             summed over the chosen grains, and per grain. Each grain is fitted once per
//             configuration, the configurations interleaved grain by grain, and the timed fits
//             are the scored ones (no warm-up, and `runs` does not apply: a fit is 0.1-1 s, and
//             `runs` rounds would make the stage minutes long on small). The network pass
//             (ReconcileContacts) is not part of it: few partners of a subset are fitted.
//
// Library code: never prints; progress goes through the callback. Uses fringe::synthetic, which
// is why it lives in studies/ (measurement libraries do not link the renderer).
#ifndef FRINGE_STUDIES_ACCURACY_SWEEP_H_
#define FRINGE_STUDIES_ACCURACY_SWEEP_H_

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "imaging/synthetic/scene.h"

namespace fringe {

enum class BenchSize { kFull, kSmall };
std::string ToString(BenchSize size);                    // "full", "small"
BenchSize BenchSizeFromString(const std::string& name);  // throws std::invalid_argument

// The stages in table order: detection, g2, orientation, renderer_polarized, renderer_uv, step,
// forces.
const std::vector<std::string>& AccuracyStages();

struct AccuracySweepOptions {
  BenchSize size = BenchSize::kFull;  // reference scene, see the file comment
  int runs = 5;  // timed calls per configuration, median reported, 1..1000 (>= 5 to publish)
  // Stages to run, a subset of AccuracyStages() ("renderer" stands for both renderer stages);
  // empty: all.
  std::vector<std::string> stages;
  // Two or three configurations per stage (forces: the default and sampling 1), a 4-point
  // HoughCircles grid and no full-resolution score baselines (tests).
  bool quick = false;
  // Relative timing jitter tolerated by SweepRow::on_front_within_noise, [0, 10].
  double timing_tolerance = 0.15;
  // Relative error difference below which SweepRow::on_front_within_noise counts two errors as
  // equal, [0, 10]: an RMS over n grains is itself uncertain by ~1 / sqrt(2 n) of its value
  // (2 % at n = 1000) as a measure of the method rather than of this one scene.
  double error_tolerance = 0.02;
  // Called with a line of progress ("detection: coarse_scale=2 ..."); may be empty.
  std::function<void(const std::string&)> progress;

  // Throws std::invalid_argument "AccuracySweepOptions.<field> = <value>: must be ...".
  void Check() const;
};

struct SweepRow {
  std::string stage;                 // one of AccuracyStages()
  std::string config;                // the knobs that differ from the defaults, "default" if none
  std::string kind = "knob";         // "knob", "reference" or "baseline"
  std::vector<std::string> presets;  // presets whose setting for this stage this row is
  nlohmann::json knobs = nlohmann::json::object();  // the configuration, for accuracy.json
  std::vector<double> times_s;                      // process CPU time of every timed call, s
  double time_s = 0.0;               // their median, s: the cost the front and tables use
  std::vector<double> wall_times_s;  // wall time of the same calls, s
  double wall_time_s = 0.0;          // their median, s
  std::string error_name;            // the primary error's name, e.g. "centre_rms_px"
  double error = 0.0;                // its value
  bool eligible = true;              // may be on the front (detection: nothing missed/invented)
  std::vector<std::pair<std::string, double>> metrics;  // every error and count, in table order
  bool on_front = false;                                // strict Pareto front of the stage
  bool on_front_within_noise = false;  // with timing_ and error_tolerance (studies/pareto.h)
};

struct AccuracySweepResult {
  BenchSize size = BenchSize::kFull;
  int runs = 0;
  double timing_tolerance = 0.0;
  double error_tolerance = 0.0;
  nlohmann::json scene;  // image size, grains, scale, effects, pressure
  nlohmann::json hough_tuning = nlohmann::json::object();  // grid size, best settings, score
  std::vector<SweepRow> rows;  // stage by stage, in AccuracyStages() order
  double total_s = 0.0;        // wall time of the whole sweep
};

// Runs the sweep. Throws std::invalid_argument from options.Check().
AccuracySweepResult RunAccuracySweep(const AccuracySweepOptions& options);

// Fills on_front / on_front_within_noise of every row, stage by stage, among eligible rows of the
// stages that have a front (all but "step").
void MarkParetoFronts(double timing_tolerance, double error_tolerance, std::vector<SweepRow>* rows);

// The reference scene of a size (no effects), see the file comment.
Scene AccuracyScene(BenchSize size);

// Markdown: one stage's table (with a heading), and all stages with a header naming the scene,
// the runs and the HoughCircles tuning.
std::string StageMarkdown(const AccuracySweepResult& result, const std::string& stage);
std::string AccuracyMarkdown(const AccuracySweepResult& result);
// Every row and the context ("schema": "fringe.bench_accuracy/1").
nlohmann::json AccuracyToJson(const AccuracySweepResult& result);

}  // namespace fringe

#endif  // FRINGE_STUDIES_ACCURACY_SWEEP_H_
