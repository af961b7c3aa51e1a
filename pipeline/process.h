// The run of an experiment (`fringe process`) as a library call: the detection (and calibration)
// of every step in parallel, resumable (pipeline/step_runner.h), then the tracking (with the
// contact forces when configured), the avalanches and out_dir/report.html. A step that fails is
// listed in out_dir/failed_steps.json and the rest goes on; the summary then says the run is
// partial.
// With a shard, only that shard's block of steps is detected (pipeline/shards.h); a run without
// a shard on a sharded folder is the merge: it computes no step, lists the missing ones with
// their shards (nothing tracked), and otherwise tracks as a single run would.
// Nothing here prints: progress and notes go through ProcessCallbacks, the rest is the summary.
#ifndef FRINGE_PIPELINE_PROCESS_H_
#define FRINGE_PIPELINE_PROCESS_H_

#include <chrono>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "imaging/step_detector.h"
#include "pipeline/forces_stage.h"
#include "pipeline/shards.h"
#include "pipeline/step_runner.h"
#include "tracking/experiment.h"
#include "tracking/tracker.h"

namespace fringe {

struct ProcessOptions {
  std::string out_dir;           // output folder, created if missing; a rerun resumes; required
  std::string config_path;       // ProcessConfig JSON or a detection preset name; "" = defaults
  std::string calibration_path;  // calibration.json (fringe calibrate); "" = energies stay G4
  int threads = 1;               // detection workers (one step each), 1..256
  // Only the manifest's steps A..B (indices, inclusive) as "A:B", either side may be empty; ""
  // selects every step. Read against the experiment (a range that selects no step is refused).
  std::string steps;
  bool report = true;  // write out_dir/report.html
  // Detect only this shard's block of the steps into out_dir, no tracking; 0 <= index < count
  // <= kMaxShards. Unset: a single run, or the merge of a sharded folder.
  std::optional<ShardSpec> shard;
  // When the run began, so that the caller's preparation (scanning a folder of images into a
  // manifest) counts in the run's times; unset = at the call.
  std::optional<std::chrono::steady_clock::time_point> started;

  void Check() const;  // throws std::invalid_argument "ProcessOptions.field = value: must be ..."
};

// The options file of a run: {"detect", "track", "avalanche", "overlays", "forces"}, every key
// optional, or a detection preset name (default, fast).
struct ProcessConfig {
  StepOptions detect;                               // as for fringe detect
  nlohmann::json track = nlohmann::json::object();  // TrackOptions JSON without "detect"
  nlohmann::json avalanche = nullptr;       // `fringe avalanches --config` JSON (null: defaults)
  int overlays = 3;                         // step overlays in the report, 0..1000
  std::optional<ForcesStageConfig> forces;  // the forces stage, off unless configured
};

// `path` empty: the defaults. Throws std::runtime_error naming the file and the key.
ProcessConfig LoadProcessConfig(const std::string& path);

// The positions in experiment.steps of the steps whose index is in `range` ("A:B", inclusive,
// either side may be empty; "" = all). Throws std::runtime_error naming --steps when the range
// is malformed or selects no step.
std::vector<size_t> SelectSteps(const Experiment& experiment, const std::string& range);

// What a run reports as it goes; every member may be empty. Called from the calling thread,
// except step_finished, which workers call one at a time.
struct ProcessCallbacks {
  std::function<void(int total)> detection_started;  // detection of `total` steps begins
  std::function<void(const StepRunProgress&)> step_finished;
  std::function<void()> detection_finished;
  std::function<void(const std::string& line)> note;  // a line for the user (stale temporaries)
};

struct ProcessFailedStep {
  int step = 0;  // the manifest's step index
  std::string error;
  std::optional<ShardSpec> shard;  // a merge: the shard it failed in
};

// A merge that found steps no shard finished: nothing is tracked.
struct ProcessMissingSteps {
  std::vector<int> steps;                // their indices, in manifest order
  int shards = 0;                        // the run's shard count
  std::vector<int> shards_to_rerun;      // sorted, unique
  std::vector<std::string> shard_notes;  // per shard, what its record says
  std::string listed_in;                 // out_dir/missing_steps.json
  std::string sbatch_script;  // out_dir/slurm/process.sbatch when fringe slurm wrote it, else ""
};

struct ProcessSummary {
  std::string manifest;  // the manifest's path as given
  std::string out_dir;
  std::optional<ShardSpec> shard;              // a shard's run: only its block was detected
  std::optional<ProcessMissingSteps> missing;  // a merge with missing steps
  int selected = 0;                            // steps selected (of the run, not the shard)
  int computed = 0, resumed = 0, failed = 0;   // of the steps this run detected or resumed
  std::vector<ProcessFailedStep> failed_steps;
  int first_step = 0, last_step = 0;  // a shard: its block's first and last step index
  std::string shard_record;           // a shard: its record's path
  std::vector<std::string> warnings;  // also in process.json and the report
  // Of a tracked run:
  std::vector<int> poor_detection_steps;  // steps.csv poor_detection = 1
  TrackTotals track;
  double mean_z = 0.0;             // mean coordination of the force-bearing grains
  double detect_s = 0.0;           // wall time from the start to the end of the detection
  double detect_s_per_step = 0.0;  // mean detection time of a computed step, one worker
  double track_s = 0.0, avalanche_s = 0.0, total_s = 0.0;  // wall times
  int threads = 1;
  nlohmann::json avalanche_headline;     // counts and exponents (null when the analysis failed)
  std::string avalanche_error;           // why the avalanche analysis failed ("" = it did not)
  std::optional<nlohmann::json> forces;  // the forces stage's summary, when configured
  std::vector<std::string> written;      // the run's files, in the order they were written
  std::string report_path;               // out_dir/report.html, "" when not written

  bool tracked() const { return !shard && !missing; }
  // Some step failed, or (a merge) some step is missing: the run is not complete.
  bool partial() const { return failed > 0 || missing.has_value(); }
};

// Runs the experiment of the manifest at `manifest_path` into options.out_dir. Throws
// std::invalid_argument from options.Check(), std::runtime_error for bad input (naming the file)
// or when every step failed (nothing is then tracked); a failed or missing step is data in the
// summary.
ProcessSummary ProcessExperiment(const std::string& manifest_path,
                                 const ProcessOptions& options,
                                 const ProcessCallbacks& callbacks = {});

}  // namespace fringe

#endif  // FRINGE_PIPELINE_PROCESS_H_
