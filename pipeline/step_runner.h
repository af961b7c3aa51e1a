// The detection stage of `fringe process`: every step of an experiment through DetectStep (and
// the calibration), in parallel, one step per worker, each result written atomically as
// DIR/steps/step_NNNNN/grains.json with the hash of everything that made it. A rerun skips every
// step whose grains.json carries the hash it would write now, and redoes the rest; a step that
// fails (missing or corrupt image, images of different sizes) is reported and the others go on.
// Each step is worked on under its folder's lock (step_NNNNN/.lock), so processes sharing the
// output folder (shards, pipeline/shards.h) never compute or write one step at once.
// With forces configured, the unit of work is a chain of `chain_steps` consecutive manifest
// positions (position / chain_steps): one worker detects them in order, tracks them with a
// tracker of its own, and fits each step's contact forces warm-started from the step before
// in the chain (the first cold), writing step_NNNNN/forces.json. A step's forces thus depend on
// its chain alone, never on how the run was split or scheduled.
#ifndef FRINGE_PIPELINE_STEP_RUNNER_H_
#define FRINGE_PIPELINE_STEP_RUNNER_H_

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "calibration/calibration.h"
#include "imaging/step_detector.h"
#include "pipeline/forces_stage.h"
#include "tracking/experiment.h"
#include "tracking/tracker.h"

namespace fringe {

enum class StepStatus { kDone, kResumed, kFailed };
std::string ToString(StepStatus status);  // "done", "resumed", "failed"

struct StepOutcome {
  int index = 0;  // the manifest's step index
  StepStatus status = StepStatus::kDone;
  std::string error;        // kFailed: what went wrong, naming the file
  std::string grains_path;  // the step's grains.json (absent when failed)
  double seconds = 0.0;     // wall time of this step's detection (0 when resumed)
  int grains = 0;
  bool forces_fitted = false;  // forces.json written by this run
  double forces_seconds = 0.0;
};

// The forces stage run step by step (see above).
struct StepForcesOptions {
  ForcesStageConfig config;  // fit options, optics
  TrackOptions track;        // the chain tracker's: contacts and their confirmation
  int chain_steps = 8;       // warm-start chain length, 1..10000 (1: every step cold)
  std::string text;          // the forces and track config as JSON text, for the hash
};

struct StepRunProgress {
  int done = 0;  // steps finished (computed, resumed or failed)
  int total = 0;
  int failed = 0;
  int resumed = 0;
  double elapsed_s = 0.0;
};

struct StepRunOptions {
  int threads = 1;                          // workers, 1..256; each holds one step's images
  StepOptions detect;                       // as for fringe detect
  std::optional<Calibration> calibration;   // applied to each step's grains when given
  std::string calibration_text;             // its file's bytes, for the hash
  std::optional<StepForcesOptions> forces;  // the forces stage, when configured
  std::vector<int> overlay_steps;           // step indices that also get an overlay.png
  int overlay_px = 1600;                    // longest side of an overlay, px
  // Called (from any worker, serialised) after each step; may be empty.
  std::function<void(const StepRunProgress&, const StepOutcome&)> progress;

  void Check() const;  // throws std::invalid_argument naming the field and the bound
};

// The hash a step's grains.json must carry to be reused: FNV-1a (64 bit) over the Fringe
// version, the detection options, the calibration file, and for each input file its resolved
// path, size and modification time (a changed image is redone without reading it whole).
std::string StepInputHash(const Experiment& experiment,
                          const ExperimentStep& step,
                          const StepRunOptions& options);

// Runs the steps of `experiment` whose position in experiment.steps is listed in `which` (all
// when empty) into out_dir/steps/. Steps given as grains.json are taken as they are (copied,
// with the calibration applied when given). Never throws for a step's failure; throws
// std::invalid_argument for bad options and std::runtime_error when out_dir cannot be written.
std::vector<StepOutcome> RunSteps(const Experiment& experiment,
                                  const std::string& out_dir,
                                  const StepRunOptions& options,
                                  const std::vector<size_t>& which = {});

// The grain count of the step's grains.json when it carries the hash this run would write (the
// step is done and would be resumed); nullopt otherwise.
std::optional<int> DoneStepGrains(const Experiment& experiment,
                                  const ExperimentStep& step,
                                  const std::string& out_dir,
                                  const StepRunOptions& options);

// The units of work of `positions` (manifest positions, in order): runs of consecutive
// positions in one chain (position / chain_steps) with forces configured, single steps without.
std::vector<std::vector<size_t>> WorkUnits(const std::vector<size_t>& positions,
                                           const StepRunOptions& options);

// For each step of `unit` (one of WorkUnits), whether it is done: its grains.json carries this
// run's hash and, with forces configured and a polarized image, its forces.json carries the
// hash of its chain up to it.
std::vector<bool> UnitStepsDone(const Experiment& experiment,
                                const std::vector<size_t>& unit,
                                const std::string& out_dir,
                                const StepRunOptions& options);

// out_dir/steps/step_NNNNN (index zero-padded to 5 digits).
std::string StepDir(const std::string& out_dir, int index);

}  // namespace fringe

#endif  // FRINGE_PIPELINE_STEP_RUNNER_H_
