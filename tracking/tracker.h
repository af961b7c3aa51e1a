// A whole experiment, step by step: each step's grains (read from its grains.json or detected from
// its images), linked to the previous steps (tracking/linker.h), with contacts and coordination
// (tracking/contacts.h, tracking/coordination.h), as the rows of tracks.csv, contacts.csv and
// steps.csv (tracking/tables.h). The tracker holds only the live tracks, so memory does not grow
// with the number of steps.
#ifndef FRINGE_TRACKING_TRACKER_H_
#define FRINGE_TRACKING_TRACKER_H_

#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "imaging/step_detector.h"
#include "tracking/contacts.h"
#include "tracking/experiment.h"
#include "tracking/linker.h"

namespace fringe {

// Everything `fringe track --config` sets. In JSON: {"link": {...}, "contacts": {...},
// "detect": {...}}, each optional; "detect" is the JSON of `fringe detect --config`.
struct TrackOptions {
  LinkOptions link;
  ContactOptions contacts;
  StepOptions detect;  // for steps given as images

  void Check() const;
};
nlohmann::json TrackOptionsToJson(const TrackOptions& options);
// Strict: unknown keys and wrong types throw std::runtime_error naming `source` and the JSON
// pointer; values out of range throw from Check() (called here).
TrackOptions TrackOptionsFromJson(const nlohmann::json& json, const std::string& source);

// One grain at one step: a row of tracks.csv.
struct TrackRow {
  int step = 0;
  int grain_id = 0;   // persistent track id
  GrainRecord grain;  // this step's measurement (grain.id: its id in the step's table)
  bool has_previous = false;
  bool bridged = false;
  double dx_px = 0.0, dy_px = 0.0;                // measured displacement (when has_previous)
  double dx_affine_px = 0.0, dy_affine_px = 0.0;  // affine displacement (when has_previous)
  std::optional<double> dtheta, dtheta_signed, dg2, dg2_sum, dg4, dpressure, denergy;
  int contacts = 0;  // contacts of this grain at this step, walls included
  bool rattler = true;
  // From the contact forces (fringe process's forces stage), when fitted: the sum of the contact
  // force magnitudes sqrt(F_n^2 + F_t^2), N, and the force-based pressure sum F_n / (2 pi R), N/m.
  std::optional<double> force_sum_N, force_pressure_N_per_m;
};

// A row of contacts.csv.
struct ContactRow {
  int step = 0;
  int grain_a = 0;   // track ids; grain_a < grain_b for a pair
  int grain_b = -1;  // -1 for a wall
  WallSide wall = WallSide::kNone;
  std::optional<bool> confirmed;
  double gap_px = 0.0;
  // From the contact forces, when fitted: on grain_a's side (the network pass makes the two
  // sides agree), N; tangential along grain_a's (-sin alpha, cos alpha).
  std::optional<double> normal_N, tangential_N, normal_se_N, tangential_se_N;
};

// A row of steps.csv.
struct StepRow {
  int step = 0;
  double strain = 0.0;
  double strain_accumulated = 0.0;  // sum of |strain change| from the first step
  int direction = 1;
  bool reversal = false;
  std::optional<double> z;  // mean coordination of the force-bearing grains
  int matched = 0, new_tracks = 0, lost = 0, bridged = 0, ended = 0, grains = 0;
  int pair_contacts = 0, wall_contacts = 0, rattlers = 0;
  std::optional<double> max_residual_px, rms_residual_px;
  AffineSource affine_source = AffineSource::kNone;
  double gate_px = 0.0;
  std::optional<int> confirmed_contacts;  // when checked on G^2
  std::optional<double> z_confirmed;      // Z over the confirmed contacts only
  // The step's detection failed its self-check (grains.json "quality"), or fewer than
  // kMinLinkedShare of its grains continue a track, or their RMS link residual exceeds
  // kMaxResidualShareOfGate of the gate (a frame of another scene than its neighbours): its
  // measurements are not to be trusted.
  bool poor_detection = false;
};

// Share of a step's grains that must continue a track (matched or bridged) once tracks exist,
// and the largest RMS link residual, as a share of the gate, of a step of the same scene.
inline constexpr double kMinLinkedShare = 0.5;
inline constexpr double kMaxResidualShareOfGate = 0.25;

struct StepTables {
  StepRow step;
  std::vector<TrackRow> tracks;      // in grain_id order
  std::vector<ContactRow> contacts;  // in (grain_a, grain_b) order, walls (grain_b = -1) first
};

// Decides steps.csv's poor_detection, holding each step back by one: a step is poor when its
// detection failed its self-check, or when its links disagree with the step before AND the next
// step's links disagree with it (a frame of another scene: the good step after it, whose links
// to the odd one also disagree, is not blamed). The last step has no next one: its own links
// decide. Push() returns the previous step, final; Flush() the last.
class PoorDetectionGate {
 public:
  std::optional<StepTables> Push(StepTables tables, bool detection_poor);
  std::optional<StepTables> Flush();

 private:
  std::optional<StepTables> pending_;
  bool pending_links_disagree_ = false;
  bool pending_detection_poor_ = false;
};

struct TrackTotals {
  int steps = 0;
  long long grain_rows = 0;
  int tracks = 0;  // ids issued
  long long matched = 0, new_tracks = 0, lost = 0, bridged = 0, ended = 0;
  long long pair_contacts = 0, wall_contacts = 0, confirmed_contacts = 0;
  int steps_confirmed = 0;  // steps whose contacts were checked on G^2
  double z_sum = 0.0;       // over steps with a Z
  int z_steps = 0;
  double max_residual_px = 0.0;
  std::map<std::string, int> affine_sources;  // "walls", "fit", "none" -> steps
};

class Tracker {
 public:
  // Throws from options.Check() or for px_per_mm <= 0.
  Tracker(double px_per_mm, const TrackOptions& options);

  // The next step. `g2_map` (CV_32FC1, ContactG2Map of its polarized image) confirms contacts
  // when given and options.contacts.confirm. Steps must come in manifest order.
  StepTables Add(const ExperimentStep& step,
                 const std::vector<GrainRecord>& grains,
                 const cv::Mat* g2_map = nullptr);

  const TrackTotals& totals() const { return totals_; }
  double px_per_mm() const { return px_per_mm_; }

 private:
  double px_per_mm_;
  TrackOptions options_;
  Linker linker_;
  TrackTotals totals_;
  std::optional<double> last_strain_;
  double strain_accumulated_ = 0.0;
};

// A step's input as the manifest gives it.
struct LoadedStep {
  std::vector<GrainRecord> grains;
  cv::Mat g2_map;  // empty unless the step has a polarized image and confirmation is on
  std::vector<std::string> warnings;
  bool poor_detection = false;  // the detection's self-check flagged poor_detection
};

// Reads step k's grains.json, or detects its grains from its images (imaging/step_detector.h
// DetectStep with options.detect). Errors name the file (and step).
LoadedStep LoadStep(const Experiment& experiment, size_t k, const TrackOptions& options);

// summary.json: the totals, per-step means, the options and where the affine maps came from.
nlohmann::json TrackSummaryToJson(const TrackTotals& totals,
                                  const TrackOptions& options,
                                  double px_per_mm);

}  // namespace fringe

#endif  // FRINGE_TRACKING_TRACKER_H_
