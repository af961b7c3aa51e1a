// Scenes for calibrating G^2 against pressure without a rig: single disks in diametral
// compression (the Brazilian test) rendered with a camera's optics. Behind
// `fringe calibrate --synthetic optics.json` and `fringe synth calibration-study`.
#ifndef FRINGE_IMAGING_SYNTHETIC_CALIBRATION_SCENES_H_
#define FRINGE_IMAGING_SYNTHETIC_CALIBRATION_SCENES_H_

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "imaging/synthetic/scene.h"

namespace fringe {

// A square image with one grain at its centre under two opposite normal loads `force_N` along
// the y axis, rendered as a 32-bit float dark-field polarized image only, with no effects.
Scene BrazilianDiskScene(double force_N,
                         double radius_px,
                         int size_px,
                         double px_per_mm = 9.4,
                         double fringe_value_N_per_m = 700.0);

// The camera and the load schedule (optics.json).
struct CalibrationOptics {
  double px_per_mm = 9.4;               // camera scale, px/mm, [0.5, 200]
  double diameter_mm = 15.875;          // disk diameter, mm, > 0 (the rig's large grains)
  double fringe_value_N_per_m = 700.0;  // f_sigma of the material, N/m, > 0
  double blur_sigma_px = 0.7;           // Gaussian blur of the optics, px, [0, 50] (0: none)
  double noise_sigma = 0.005;           // additive noise, fraction of full scale, [0, 0.5]
  int bit_depth = 16;                   // 8, 16 or 32 (float)
  double light_level = 0.9;             // I0, fraction of full scale, (0, 1]
  double force_min_N = 0.01;            // smallest load, N, > 0
  double force_max_N = 0.0;             // largest load, N; 0: auto, past saturation (see .cc)
  int forces = 20;                      // loads, log-spaced from min to max, 2..10000
  int repeats = 1;                      // renders per load with different noise seeds, 1..1000
  std::uint64_t seed = 1;               // first noise seed
  int max_supersampling = 16;           // renderer cap on sub-samples per pixel axis, 1..64
  // Contacts per disk, 2..8: 2 is the diametral (Brazilian) load; K >= 3 puts K normal loads at
  // random rim angles (at least 25 degrees apart) with random balanced magnitudes, a new
  // configuration per disk (seeded), scaled so that the pressure sum f / (2 pi R) equals the
  // diametral one at the same force: P = F / (pi R). A packing's grains carry 3-6 contacts, and
  // G^2 at a given P falls as the stress becomes less anisotropic, so a calibration for grains in
  // a packing should be made with its contact number (docs/calibration.md).
  int contacts = 2;
  // Diameters to calibrate, one curve each (fringe calibrate --synthetic writes them as the
  // classes of one calibration, applied to each grain by its radius); empty: diameter_mm only.
  std::vector<double> diameters_mm;

  void Check() const;  // throws std::invalid_argument naming the field and the bound
  double RadiusPx() const { return 0.5 * diameter_mm * px_per_mm; }
  int ImageSizePx() const;  // the disk plus a margin of blur and stencil
  // force_max_N, or when 0 the load at which the centre fringe order reaches R / 2 px (fringes
  // about 2 px apart even at the centre, far past saturation).
  double MaxForceN() const;
  std::vector<double> Forces() const;  // the load schedule, ascending
};
nlohmann::json CalibrationOpticsToJson(const CalibrationOptics& optics);
CalibrationOptics CalibrationOpticsFromJson(const nlohmann::json& json, const std::string& source);

// The disk of `optics` under diametral loads `force_N`, its image effects seeded with `seed`.
Scene DiametralDiskScene(const CalibrationOptics& optics, double force_N, std::uint64_t seed);

// The disk of `optics` at load scale `force_N` with optics.contacts contacts: the diametral
// scene for 2, else random balanced normal loads summing to 2 force_N (geometry and image effects
// seeded with `seed`). Its pressure is force_N / (pi R) either way.
Scene CalibrationDiskScene(const CalibrationOptics& optics, double force_N, std::uint64_t seed);

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_CALIBRATION_SCENES_H_
