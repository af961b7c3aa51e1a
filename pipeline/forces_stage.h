// The forces stage of `fringe process`: off by default, on with a "forces" object
// in the config. Each step's contacts (the tracking rule, confirmed on the step's polarized
// image) and its grains become a guess scene whose grain ids are the track ids; the contact
// forces are fitted to the polarized image (forces/contact_forces.h), warm-started from the
// previous step's forces of the same contacts, then reconciled across the network. contacts.csv
// gains the forces, tracks.csv each grain's sum |f| and force-based pressure, and the step's
// folder a forces.json with the per-grain figures.
#ifndef FRINGE_PIPELINE_FORCES_STAGE_H_
#define FRINGE_PIPELINE_FORCES_STAGE_H_

#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include "forces/contact_forces.h"
#include "imaging/synthetic/scene.h"
#include "tracking/contacts.h"
#include "tracking/tracker.h"

namespace fringe {

// The scene's wall for a tracking wall side (kNone for none).
Wall SceneWall(WallSide side);

// The bit depth a scene's polarized image spec gives an image of `image`'s depth: 8 (CV_8U), 16
// (CV_16U), else 32 (float).
int PolarizedBitDepth(const cv::Mat& image);

struct ForcesStageConfig {
  ForceFitOptions fit;  // warm_start on unless the config sets it
  // Image scale, material, the polarized image's description and effects; the experiment's scale
  // and the image's size and depth override. Default: the scene defaults (f_sigma 700 N/m, dark
  // field, no effects).
  Scene optics;
  std::string optics_source;  // the scene file the optics came from ("" = defaults)
  // Fit only the contacts G^2 confirms. Default: every candidate, and the fit decides (G^2 misses
  // the strongest contacts, whose fringes the camera does not resolve: 15 of 110 loaded contacts
  // of the sample's sequence at 265 N/m, each leaving its grain unexplainable).
  bool confirmed_only = false;
  // Warm-start chains (pipeline/step_runner.h): each run of this many consecutive manifest
  // positions is fitted in order by one worker, its first step cold; 1..10000. A split run's
  // shards hold whole chains, so its forces are those of a single run.
  int chain_steps = 8;
  std::string json_text;  // the "forces" object as given, for the hash of forces.json
};

// "forces": {ForceFitOptions keys..., "optics": "scene.json", "confirmed_only": false,
// "chain_steps": 8}; `base_dir` resolves a relative optics path. Strict: unknown keys throw
// std::runtime_error naming `source`.
ForcesStageConfig ForcesStageConfigFromJson(const nlohmann::json& json,
                                            const std::string& source,
                                            const std::string& base_dir);

struct ForcesStepSummary {
  int step = 0;
  int grains = 0;  // fitted
  int contacts = 0;
  int flagged = 0;
  double median_chi2 = 0.0;
  double seconds = 0.0;
  NetworkReport network;
};

class ForcesStage {
 public:
  ForcesStage(const ForcesStageConfig& config, double px_per_mm);

  // Fits the step's forces on `polarized` (gray) and fills the force columns of `tables`; writes
  // step_dir/forces.json (atomic) with `hash` as its provenance. The file keys every result by
  // the step's own grain ids (grains.json), not by track ids, so that ApplyStepForces can put
  // them into another tracker's tables of the same step. Throws std::runtime_error naming the
  // step on a bad image.
  ForcesStepSummary Run(const cv::Mat& polarized,
                        StepTables* tables,
                        const std::string& step_dir,
                        const std::string& hash = "");

  // A step fitted elsewhere (its forces.json, through ApplyStepForces) into the summary.
  void Record(const ForcesStepSummary& step) { steps_.push_back(step); }

  const std::vector<ForcesStepSummary>& steps() const { return steps_; }
  nlohmann::json SummaryJson() const;

 private:
  ForcesStageConfig config_;
  double px_per_mm_;
  // Previous step's forces by (track id, partner track id or -1, wall): F_n, F_t on that side.
  std::map<std::tuple<int, int, int>, std::pair<double, double>> previous_;
  std::vector<ForcesStepSummary> steps_;
};

// The provenance hash of a forces.json ("" when it has none or cannot be read).
std::string ForcesJsonHash(const std::string& path);

// Fills the force columns of `tables` (any tracker's tables of the same step: matched through
// each track's step grain id) from a step's forces.json; returns the step's summary. Throws
// std::runtime_error naming the file when it is unreadable or names a grain the step lacks.
ForcesStepSummary ApplyStepForces(const std::string& forces_json, StepTables* tables);

// The force network over a polarized image (8-bit BGR, longest side `longest_px`): a line from
// grain to grain (to the rim for a wall) for every fitted contact, width proportional to its
// normal force (the largest 8 px at full size).
cv::Mat DrawForceNetwork(const cv::Mat& polarized, const StepTables& tables, int longest_px);

}  // namespace fringe

#endif  // FRINGE_PIPELINE_FORCES_STAGE_H_
