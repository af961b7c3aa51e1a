// `fringe bench g2-operators`: which G^2 operator (imaging/gradient_squared.h) measures the load
// best on images that are not clean. A calibration belongs to its operator (physics.md, "Grain
// pressure, energy and G²"), so what matters is not how close an operator comes to |grad I|^2 but
// how well its G^2 ranks and predicts the pressure of a grain.
//
// Scenes. Single disks of the rig's large grains (15.875 mm, f_sigma 700 N/m, I0 0.9) under
// `contacts` normal loads at random rim angles with random balanced magnitudes
// (imaging/synthetic/calibration_scenes.h: CalibrationDiskScene, a new configuration per disk), at
// loads log-spaced in the centre fringe order N0 = 8F / (pi D f_sigma) of the diametral disk at
// the same pressure P = F / (pi R). Disk k of every condition has the same contact configuration
// and the same load (seed = options.seed + k), and every operator measures the same image: the
// comparison is paired. Truth: the scene's pressure, sum F_n / (2 pi R) (physics.md, "Grain
// pressure, energy and G²").
//
// Conditions (G2OperatorConditions()): clean; the rig (blur 1 px, then noise sigma 0.02, 16-bit);
// strong noise (0.05); JPEG at quality 90 and 75 of a blurred, noise-free 8-bit image (the
// third-party finite-element images are JPEG); aliased (4 px/mm, one sample per pixel, no blur:
// near the contacts the fringes are finer than the pixel). G^2 is measured at the true circle with
// the default G2Options except the operator, and noise_sigma set to the condition's known sigma
// (a lone disk on a dark background has too few unclipped pixels to estimate it; JPEG conditions
// have no additive noise: sigma 0).
//
// Metrics per (condition, operator):
//  spearman      Spearman rank correlation of per-disk G^2 against P over every disk (N0 in
//                [n0_min, n0_max], within the monotone part of the response at 9.4 px/mm).
//  linear_rel_rms  RMS relative residual (G^2 - fit) / fit of the least-squares line
//                G^2 = a P + b over the disks with N0 in [n0_min_linear, n0_max_linear], where the
//                response is close to linear (README "Calibration": a line predicts P within 5 %
//                over 2.7-12.7 N at 9.4 px/mm, N0 = 0.6-2.9): the scatter a calibration curve
//                cannot absorb.
//  loglog_rms    RMS residual of ln G^2 about the line ln G^2 = ln a + b ln P over every disk with
//                G^2 > 0: the relative scatter about a power law over the whole range.
//
// Library code: never prints; progress through the callback. Uses fringe::synthetic, so it
// lives in studies/ like accuracy_sweep (measurement libraries do not link the renderer).
#ifndef FRINGE_STUDIES_G2_OPERATOR_SWEEP_H_
#define FRINGE_STUDIES_G2_OPERATOR_SWEEP_H_

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "imaging/gradient_squared.h"

namespace fringe {

// One image condition of the sweep.
struct G2Condition {
  std::string name;         // "clean", "rig", "noise_0.05", "jpeg_90", "jpeg_75", "aliased"
  std::string description;  // for the table
  double px_per_mm = 9.4;
  double blur_px = 0.0;      // Gaussian blur sigma, px (0: none)
  double noise_sigma = 0.0;  // additive Gaussian noise after the blur, fraction of full scale
  int bit_depth = 16;        // 8 or 16
  int jpeg_quality = 0;      // JPEG round trip at this quality after blur and noise (0: none)
  int max_supersampling = 16;
  double n0_min = 0.2, n0_max = 6.0;                // load schedule, centre fringe order
  double n0_min_linear = 0.6, n0_max_linear = 3.0;  // disks of the linear fit
};

// The conditions in table order (see the file comment).
const std::vector<G2Condition>& G2OperatorConditions();

// The operators in table order: four_direction, central, sobel, scharr.
const std::vector<GradientOperator>& AllGradientOperators();

struct G2OperatorSweepOptions {
  int disks = 40;                       // disks (loads) per condition, [8, 10000]
  int contacts = 4;                     // contacts per disk, 2..8 (2: diametral)
  std::uint64_t seed = 1;               // disk k uses seed + k (configuration and noise)
  std::vector<std::string> conditions;  // names to run; empty: all
  // Called with a line of progress; may be empty.
  std::function<void(const std::string&)> progress;

  // Throws std::invalid_argument "G2OperatorSweepOptions.<field> = <value>: must be ...".
  void Check() const;
};

struct G2OperatorRow {
  std::string condition;
  GradientOperator op = GradientOperator::kFourDirection;
  int disks = 0;                // disks measured
  double spearman = 0.0;        // rank correlation of G^2 with P over every disk
  double linear_rel_rms = 0.0;  // RMS relative residual of G^2 = a P + b in the linear range
  int linear_disks = 0;         // disks in the linear range
  double slope = 0.0;           // a, 1/px^2 per N/m
  double intercept = 0.0;       // b, 1/px^2
  double loglog_rms = 0.0;      // RMS of ln G^2 about ln a + b ln P
  int spearman_rank = 0;  // 1 + operators of the condition with a higher spearman (ties share)
  int scatter_rank = 0;   // 1 + operators of the condition with a lower linear_rel_rms
};

struct G2OperatorSweepResult {
  int disks = 0;
  int contacts = 0;
  std::uint64_t seed = 0;
  std::vector<G2Condition> conditions;  // those run, in order
  std::vector<G2OperatorRow> rows;      // condition by condition, operators in order
  double total_s = 0.0;                 // wall time
};

// Runs the sweep. Throws std::invalid_argument from options.Check().
G2OperatorSweepResult RunG2OperatorSweep(const G2OperatorSweepOptions& options);

// Spearman rank correlation of two equally long samples (ties take their mean rank): the Pearson
// correlation of the ranks. 0 when either sample is constant. Throws std::invalid_argument for
// different lengths or fewer than 2 values.
double SpearmanCorrelation(const std::vector<double>& a, const std::vector<double>& b);

// A table per metric plus every operator's mean rank; and every row ("schema":
// "fringe.bench_g2_operators/1").
std::string G2OperatorMarkdown(const G2OperatorSweepResult& result);
nlohmann::json G2OperatorToJson(const G2OperatorSweepResult& result);

}  // namespace fringe

#endif  // FRINGE_STUDIES_G2_OPERATOR_SWEEP_H_
