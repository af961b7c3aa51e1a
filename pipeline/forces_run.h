// The contact forces of one polarized image (`fringe forces`) as a library call: a guess scene (a
// fringe.scene/1, or a detected step's grains.json with its contacts from the tracking rule or a
// contacts.csv), the forces fitted grain by grain (forces/contact_forces.h, docs/forces.md), then
// written together: the fitted scene, its per-grain figures (OUT.fit.json), optionally a CSV of
// the contacts and an overlay PNG. Nothing here prints; the summary holds the figures.
#ifndef FRINGE_PIPELINE_FORCES_RUN_H_
#define FRINGE_PIPELINE_FORCES_RUN_H_

#include <optional>
#include <string>
#include <vector>

#include "forces/contact_forces.h"
#include "forces/scene_guess.h"
#include "imaging/step_detector.h"

namespace fringe {

struct ForcesRunOptions {
  std::string polarized;  // the polarized image, a file or file:channel (gray); required
  // The guess: a fringe.scene/1 with grains, radii and contact angles (forces ignored) and the
  // polarized image's description and effects; with `grains`, only its optics. "" = none.
  std::string scene;
  std::string grains;    // the guess from a detected step's grains.json; "" = none
  std::string contacts;  // with grains: contacts.csv (the grains' ids) instead of the rule
  // With grains and the rule: only the contacts G2 confirms (default: every candidate, the fit
  // decides).
  bool confirmed_only = false;
  int step = -1;  // with contacts: the step of contacts.csv to use; < 0 = the only one
  bool walls_from_packing = true;  // with grains: walls at the packing's extremes (false: none)
  // With grains: the image scale, px/mm, > 0; 0 = the grains.json's, else the scene's.
  double px_per_mm = 0.0;
  std::string out;      // the fitted scene JSON (and out + ".fit.json"); required
  std::string config;   // JSON with a "forces" object (ForceFitOptions); "" = the defaults
  std::string csv;      // the per-contact table; "" = none
  std::string overlay;  // PNG: measured | fitted, redrawn noise-free | difference x4; "" = none
  int threads = 0;      // grains fitted in parallel (ForceFitOptions.threads); 0 = the config's

  void Check() const;  // throws std::invalid_argument "ForcesRunOptions.field = value: must be ..."
};

struct ForcesRunSummary {
  int grains = 0;                        // fitted
  int contacts = 0;                      // fitted, both sides
  int flagged = 0;                       // grains with flags
  std::optional<NetworkReport> network;  // when the fit options' network pass ran
  int threads = 1;                       // the fit's
  double seconds = 0.0;                  // wall time of the whole call
  std::vector<std::string> written;      // out, out.fit.json, then the CSV and the overlay if asked
};

// Fits, then writes every output together (all or none). Throws std::invalid_argument from
// options.Check(), std::runtime_error for bad input, naming the file or the option.
ForcesRunSummary FitForcesFromFiles(const ForcesRunOptions& options);

// contacts.csv (the columns `fringe track` writes: grain_a, grain_b, wall, confirmed; grain ids
// those of `grains`): rows not confirmed ("0") are left out. With a step column naming more than
// one step, `step` (>= 0) picks one. Throws std::runtime_error naming the file, row and column.
std::vector<ContactGuess> ReadContactGuess(const std::string& path,
                                           const std::vector<GrainRecord>& grains,
                                           int step);

}  // namespace fringe

#endif  // FRINGE_PIPELINE_FORCES_RUN_H_
