// `fringe process` end to end with ground truth: a rendered shear sequence (120 grains, 2 cycles,
// 81 steps) calibrated with rendered disks of the same optics (both diameters, 4 contacts each),
// processed by `fringe process`; its global avalanches against those of the true energies.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/testing/test_util.h"
#include "util/csv_table.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Slurp;
using testing::Spit;

testing::CommandResult Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

std::string FormatThreshold(double t) {
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", t);
  return text;
}

struct Avalanche {
  double start = 0, size = 0;
};

std::vector<Avalanche> ReadAvalanches(const std::string& path) {
  const CsvTable t = CsvTable::Load(path);
  std::vector<Avalanche> out;
  const int s = t.RequiredColumn("start_strain"), z = t.RequiredColumn("size");
  for (size_t r = 0; r < t.rows(); ++r) out.push_back({t.Number(r, s), t.Number(r, z)});
  return out;
}

struct Score {
  int large = 0, matched = 0, spurious = 0;
};

// One packing (seed), sheared, rendered, calibrated, processed and compared.
Score RunPacking(int seed) {
  Score score;
  testing::TempDir dir;
  // The packing, with a photoelastic response (fringe value 4000 N/m) that keeps its loads, up
  // to ~1500 N/m, below fringe saturation at 4 px/mm (grain radii 25 and 32 px: coarser than the
  // rig's camera, and half the pixels of 5 px/mm, which matched as well and took twice as long).
  auto r = Fringe("synth packing --grains 120 --phi 0.8 --seed " + std::to_string(seed) +
                  " --width 880 --height 680 "
                  "--px-per-mm 4 --out " +
                  dir.File("packing.json"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (r.exit_code != 0) return score;
  json scene = json::parse(Slurp(dir.File("packing.json")));
  scene["material"]["fringe_value_N_per_m"] = 4000.0;
  Spit(dir.File("scene.json"), scene.dump());
  r = Fringe("synth sequence --scene " + dir.File("scene.json") +
             " --cycles 2 --amplitude 0.05 --strain-step 0.0025 --quiet --out " + dir.File("seq"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (r.exit_code != 0) return score;
  r = Fringe("synth render-sequence " + dir.File("seq/experiment.json") +
             " --blur 0.7 --noise 0.01 --out " + dir.File("images"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (r.exit_code != 0) return score;

  // The calibration: disks of both diameters with the images' optics, 4 contacts each (the
  // packing's grains carry 3-6).
  Spit(dir.File("optics.json"), R"({"px_per_mm": 4, "diameters_mm": [12.7, 15.875],
    "contacts": 4, "fringe_value_N_per_m": 4000, "blur_sigma_px": 0.7, "noise_sigma": 0.01,
    "bit_depth": 16, "light_level": 1.0, "forces": 30, "repeats": 2})");
  r = Fringe("calibrate --synthetic " + dir.File("optics.json") + " --out " + dir.File("cal.json"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (r.exit_code != 0) return score;
  EXPECT_EQ(json::parse(Slurp(dir.File("cal.json")))["classes"].size(), 2u);

  // The true energy signal E = sum P^2 per step, on the monotone strain coordinate, and the
  // threshold: 2 % of the largest true power P = -dE/dgamma.
  const CsvTable seq = CsvTable::Load(dir.File("seq/sequence.csv"));
  const int strain_col = seq.RequiredColumn("strain"), e_col = seq.RequiredColumn("sum_p2"),
            dir_col = seq.RequiredColumn("direction");
  std::vector<double> gamma, energy;
  std::vector<int> reversal;
  for (size_t k = 0; k < seq.rows(); ++k) {
    gamma.push_back(k == 0 ? 0.0
                           : gamma.back() + std::fabs(seq.Number(k, strain_col) -
                                                      seq.Number(k - 1, strain_col)));
    energy.push_back(seq.Number(k, e_col));
    reversal.push_back(k > 0 && seq.Number(k, dir_col) != seq.Number(k - 1, dir_col));
  }
  EXPECT_EQ(gamma.size(), 81u);
  const double step = 0.0025;
  double max_power = 0;
  std::string truth_csv = "strain,energy,reversal\n";
  for (size_t k = 0; k < gamma.size(); ++k) {
    if (k > 0) max_power = std::max(max_power, -(energy[k] - energy[k - 1]) / step);
    char row[128];
    std::snprintf(row, sizeof row, "%.12g,%.12g,%d\n", gamma[k], energy[k], reversal[k]);
    truth_csv += row;
  }
  const double threshold = 0.01 * max_power;
  Spit(dir.File("truth_energy.csv"), truth_csv);
  char config[160];
  std::snprintf(config, sizeof config, R"({"avalanche": {"global": {"threshold": %.17g}}})",
                threshold);
  Spit(dir.File("config.json"), config);
  r = Fringe("avalanches global --energy " + dir.File("truth_energy.csv") + " --threshold " +
             FormatThreshold(threshold) + " --out " + dir.File("truth"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (r.exit_code != 0) return score;

  // The images, processed with that calibration and threshold.
  r = Fringe("process " + dir.File("images/experiment.json") + " --calibration " +
             dir.File("cal.json") + " --config " + dir.File("config.json") +
             " --threads 2 --no-report --out " + dir.File("run"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  if (r.exit_code != 0) return score;
  const CsvTable steps = CsvTable::Load(dir.File("run/steps.csv"));
  EXPECT_EQ(steps.rows(), gamma.size());
  if (steps.rows() != gamma.size()) return score;
  for (size_t k = 0; k < steps.rows(); ++k) {
    EXPECT_NEAR(steps.Number(k, steps.RequiredColumn("strain_accumulated")), gamma[k], 1e-9);
  }

  // Every true avalanche larger than 10x the threshold (its size, the area of P - P_th, above
  // 10 P_th times one strain step) must have an image avalanche starting within one step and
  // within 25 % of its size; at least 90 % of them.
  const std::vector<Avalanche> truth = ReadAvalanches(dir.File("truth/global.csv"));
  const std::vector<Avalanche> found = ReadAvalanches(dir.File("run/avalanches/global.csv"));
  for (const Avalanche& t : truth) {
    if (t.size <= 10 * threshold * step) continue;
    ++score.large;
    double best = 1e300;
    for (const Avalanche& f : found) {
      if (std::fabs(f.start - t.start) <= step + 1e-9) {
        best = std::min(best, std::fabs(f.size - t.size) / t.size);
      }
    }
    score.matched += best <= 0.25;
    std::printf("seed %d: true avalanche at %.4f, size %.4g: best image match %.1f %%\n", seed,
                t.start, t.size, best < 1e299 ? 100 * best : -1.0);
  }
  for (const Avalanche& f : found) {
    if (f.size <= 10 * threshold * step) continue;
    bool near = false;
    for (const Avalanche& t : truth) near = near || std::fabs(f.start - t.start) <= step + 1e-9;
    score.spurious += !near;
  }
  return score;
}

TEST(ProcessEndToEnd, GlobalAvalanchesFromTheImagesMatchThoseOfTheTruePressures) {
  Score total;
  for (int seed : {2, 3, 4}) {
    const Score s = RunPacking(seed);
    total.large += s.large;
    total.matched += s.matched;
    total.spurious += s.spurious;
  }
  std::printf(
      "%d true avalanches > 10x threshold, %d matched; %d large image avalanches with no "
      "true one\n",
      total.large, total.matched, total.spurious);
  ASSERT_GE(total.large, 8) << "too few large avalanches for the test to mean anything";
  EXPECT_GE(total.matched, 0.9 * total.large);
}

}  // namespace
}  // namespace fringe
