#include "pipeline/process.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <map>
#include <stdexcept>

#include "calibration/calibration.h"
#include "imaging/image_io.h"
#include "pipeline/avalanche_stage.h"
#include "pipeline/html_report.h"
#include "tracking/contacts.h"
#include "tracking/tables.h"
#include "util/atomic_file.h"
#include "util/file_lock.h"
#include "util/json_reader.h"
#include "util/option_util.h"
#include "util/output_folder.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr int kMaxThreads = 256;  // StepRunOptions.threads' bound

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// Everything a run needs, loaded and checked before the output folder is touched.
struct ProcessPlan {
  std::string manifest;
  const ProcessOptions* options = nullptr;
  Experiment experiment;
  ProcessConfig config;
  TrackOptions track;
  StepRunOptions run;
  std::vector<size_t> which;  // the selected steps' positions in experiment.steps
  std::vector<size_t> block;  // those this run detects: a shard's block, else `which`
  Clock::time_point start;
};

// The calibration file into `run`; steps measured from images use the config's operator, so a
// mismatch is refused before any step.
void LoadRunCalibration(const std::string& path,
                        const Experiment& experiment,
                        const StepOptions& detect,
                        StepRunOptions* run) {
  run->calibration_text = ReadFileToString(path);
  run->calibration = CalibrationFromJson(ParseJson(run->calibration_text, path), path);
  const bool images = std::any_of(experiment.steps.begin(), experiment.steps.end(),
                                  [](const auto& s) { return s.images.has_value(); });
  const std::string mismatch = G2OperatorMismatch(*run->calibration, detect.g2.gradient_operator);
  if (images && !mismatch.empty()) throw std::runtime_error(path + ": " + mismatch);
}

// Stage 1, select the steps: the experiment, the config, the calibration, the steps selected and
// the block of them this run detects.
ProcessPlan PlanProcess(const std::string& manifest, const ProcessOptions& options) {
  ProcessPlan plan;
  plan.manifest = manifest;
  plan.options = &options;
  plan.start = options.started.value_or(Clock::now());
  plan.experiment = LoadExperiment(manifest);
  plan.config = LoadProcessConfig(options.config_path);
  const ProcessConfig& config = plan.config;
  StepRunOptions& run = plan.run;
  run.threads = options.threads;
  run.detect = config.detect;
  if (!options.calibration_path.empty()) {
    LoadRunCalibration(options.calibration_path, plan.experiment, config.detect, &run);
  }
  json track_json = config.track;
  track_json["detect"] = StepOptionsToJson(config.detect);
  plan.track = TrackOptionsFromJson(track_json, options.config_path + " (track)");
  plan.which = SelectSteps(plan.experiment, options.steps);
  if (config.forces) {
    // The forces are per-step work: fitted chain by chain in the detection stage.
    StepForcesOptions f;
    f.config = *config.forces;
    f.track = plan.track;
    f.chain_steps = config.forces->chain_steps;
    f.text = config.forces->json_text + " track " + TrackOptionsToJson(plan.track).dump();
    run.forces = f;
  }
  // Overlays for a few steps spread over the run.
  const std::vector<size_t>& which = plan.which;
  for (int k = 0; k < config.overlays && !which.empty(); ++k) {
    const size_t pos =
        which[std::min(which.size() - 1, k * which.size() / std::max(1, config.overlays))];
    run.overlay_steps.push_back(plan.experiment.steps[pos].index);
  }
  plan.block = options.shard ? ShardBlock(which, *options.shard, run) : which;
  run.Check();
  return plan;
}

// The output folder, held for the run: created if missing, locked (shared by shards, exclusive
// for a merge or a single run), cleared of the temporaries killed runs left. A run refused from
// here on leaves the folder as it found it: its lock file goes with the lock, the step folders
// that got nothing go with their locks, then these if they are empty.
class RunFolder {
 public:
  RunFolder(const std::string& out, bool shard, const ProcessCallbacks& callbacks)
      : empty_{{out + "/steps"}} {
    if (!fs::exists(out)) empty_.dirs.push_back(out);
    CreateOutputFolder("--out", out);
    lock_ = FileLock::Try(out + "/.fringe.lock",
                          shard ? FileLock::Mode::kShared : FileLock::Mode::kExclusive);
    if (!lock_.held()) {
      throw std::runtime_error(out + ": another fringe process is running on this folder (" +
                               (shard ? std::string("a merge or a single run")
                                      : std::string("a run, a merge or shards")) +
                               "); wait for it to finish, or use another --out");
    }
    if (const int stale = RemoveStaleTemporaries(out)) {
      if (callbacks.note) {
        callbacks.note(out + ": removed " + std::to_string(stale) +
                       " temporary file(s) of killed runs");
      }
    }
  }

 private:
  struct EmptyFolders {
    std::vector<std::string> dirs;
    ~EmptyFolders() {
      for (const std::string& d : dirs) {
        std::error_code ec;
        fs::remove(d, ec);  // only an empty folder goes
      }
    }
  };
  EmptyFolders empty_;  // declared first: removed after the lock is released
  FileLock lock_;
};

// The run's shard count: the shard's, else the folder's run.json's (a merge), else 0 (a single
// run). A sharded run's identity is written by its first process and checked by every later one.
int RunShardCount(const ProcessPlan& plan) {
  const std::string& out = plan.options->out_dir;
  const std::optional<ShardSpec>& shard = plan.options->shard;
  std::optional<json> identity = ReadRunIdentity(out);
  const int shards = shard ? shard->count : identity ? identity->at("shards").get<int>() : 0;
  if (shards > 0) {
    CheckOrWriteRunIdentity(
        out, RunIdentity(plan.experiment, plan.manifest, plan.run, plan.which, shards));
  }
  return shards;
}

void CountOutcomes(const std::vector<StepOutcome>& outcomes, ProcessSummary* summary) {
  for (const StepOutcome& o : outcomes) {
    summary->failed += o.status == StepStatus::kFailed;
    summary->resumed += o.status == StepStatus::kResumed;
    summary->computed += o.status == StepStatus::kDone;
    if (o.status == StepStatus::kFailed) summary->failed_steps.push_back({o.index, o.error, {}});
  }
}

// Stage 2a, a shard: detects its block, recorded in DIR/shards, and nothing else.
void DetectShard(const ProcessPlan& plan,
                 const ProcessCallbacks& callbacks,
                 ProcessSummary* summary) {
  const std::string& out = plan.options->out_dir;
  const ShardSpec& shard = *plan.options->shard;
  std::vector<int> indices;
  for (size_t p : plan.block) indices.push_back(plan.experiment.steps[p].index);
  WriteShardRecord(out, shard, indices, "running", {});
  const std::vector<StepOutcome> outcomes = RunSteps(plan.experiment, out, plan.run, plan.block);
  if (callbacks.detection_finished) callbacks.detection_finished();
  WriteShardRecord(out, shard, indices, "finished", outcomes);
  CountOutcomes(outcomes, summary);
  summary->first_step = indices.front();
  summary->last_step = indices.back();
  summary->shard_record = ShardRecordPath(out, shard);
  summary->written.push_back(summary->shard_record);
  summary->total_s = SecondsSince(plan.start);
}

// The detected steps of a single run or a merge, in manifest order.
struct DetectedSteps {
  std::vector<StepOutcome> outcomes;
  std::vector<size_t> at;          // each outcome's position in experiment.steps
  std::map<size_t, int> shard_of;  // a merge: the shard of each failed step's position
};

// A merge with steps no shard finished: out_dir/missing_steps.json and the summary say which,
// and which shards to rerun.
void ListMissingSteps(const ProcessPlan& plan,
                      const MergeCheck& check,
                      int shards,
                      ProcessSummary* summary) {
  const std::string& out = plan.options->out_dir;
  json missing = json::array();
  ProcessMissingSteps m;
  for (const auto& s : check.missing) {
    const int index = plan.experiment.steps[s.position].index;
    missing.push_back({{"step", index}, {"shard", s.shard}});
    m.steps.push_back(index);
  }
  m.listed_in = out + "/missing_steps.json";
  WriteFileAtomic(m.listed_in, json{{"missing", missing},
                                    {"count", check.missing.size()},
                                    {"shards", shards},
                                    {"rerun", check.shards_to_rerun},
                                    {"notes", check.shard_notes}}
                                       .dump(1) +
                                   "\n");
  m.shards = shards;
  m.shards_to_rerun = check.shards_to_rerun;
  m.shard_notes = check.shard_notes;
  if (fs::exists(out + "/slurm/process.sbatch")) m.sbatch_script = out + "/slurm/process.sbatch";
  summary->written.push_back(m.listed_in);
  summary->missing = std::move(m);
}

// Stage 2b, a merge: every step must be done or failed in its shard; the done ones are resumed
// (nothing is computed), the failed ones carry their shard. nullopt when steps are missing.
std::optional<DetectedSteps> ResumeShardedRun(const ProcessPlan& plan,
                                              int shards,
                                              ProcessSummary* summary) {
  const std::string& out = plan.options->out_dir;
  const MergeCheck check = CheckShardedRun(plan.experiment, out, plan.run, plan.which, shards);
  if (!check.missing.empty()) {
    ListMissingSteps(plan, check, shards, summary);
    return std::nullopt;
  }
  fs::remove(out + "/missing_steps.json");
  DetectedSteps d;
  d.outcomes = RunSteps(plan.experiment, out, plan.run, check.done);
  d.at = check.done;
  for (const auto& f : check.failed) {
    StepOutcome o;
    o.index = plan.experiment.steps[f.position].index;
    o.status = StepStatus::kFailed;
    o.error = f.error;
    summary->warnings.push_back("step " + std::to_string(o.index) + " failed in shard " +
                                ToString(ShardSpec{f.shard, shards}) + ": " + o.error);
    d.shard_of[f.position] = f.shard;
    d.outcomes.push_back(o);
    d.at.push_back(f.position);
  }
  // Back in manifest order.
  std::vector<size_t> order(d.outcomes.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return d.at[a] < d.at[b]; });
  DetectedSteps sorted;
  sorted.shard_of = std::move(d.shard_of);
  for (size_t i : order) {
    sorted.outcomes.push_back(d.outcomes[i]);
    sorted.at.push_back(d.at[i]);
  }
  return sorted;
}

// The steps that go on to the tracking: every step detected or resumed, read from its
// grains.json.
struct TrackInput {
  Experiment tracked;
  std::vector<size_t> from;  // each tracked step's position in experiment.steps
};

// Stage 3, collect: counts the outcomes, writes out_dir/failed_steps.json, and keeps the steps
// that have grains. Throws when every step failed (the earlier run's files then stay as they
// were, failed_steps.json included).
TrackInput CollectDetectedSteps(const ProcessPlan& plan,
                                const DetectedSteps& detected,
                                int shards,
                                ProcessSummary* summary) {
  double compute_s = 0;
  json failed_json = json::array();
  TrackInput input;
  input.tracked = plan.experiment;
  input.tracked.steps.clear();
  for (size_t k = 0; k < detected.outcomes.size(); ++k) {
    const StepOutcome& o = detected.outcomes[k];
    if (o.status == StepStatus::kFailed) {
      ++summary->failed;
      json f = {{"step", o.index}, {"error", o.error}};
      ProcessFailedStep failed{o.index, o.error, {}};
      if (const auto it = detected.shard_of.find(detected.at[k]); it != detected.shard_of.end()) {
        f["shard"] = ToString(ShardSpec{it->second, shards});
        failed.shard = ShardSpec{it->second, shards};
      }
      failed_json.push_back(f);
      summary->failed_steps.push_back(failed);
      continue;
    }
    summary->resumed += o.status == StepStatus::kResumed;
    if (o.status == StepStatus::kDone) {
      ++summary->computed;
      compute_s += o.seconds;
    }
    ExperimentStep s = plan.experiment.steps[detected.at[k]];
    input.from.push_back(detected.at[k]);
    s.images.reset();
    s.grains = fs::absolute(o.grains_path).string();
    input.tracked.steps.push_back(s);
  }
  summary->detect_s_per_step = summary->computed > 0 ? compute_s / summary->computed : 0.0;
  if (input.tracked.steps.empty()) {
    throw std::runtime_error("every step failed, nothing tracked (the first: step " +
                             failed_json[0]["step"].dump() + ": " +
                             failed_json[0]["error"].get<std::string>() + ")");
  }
  const std::string path = plan.options->out_dir + "/failed_steps.json";
  WriteFileAtomic(path, json{{"failed", failed_json}, {"count", summary->failed}}.dump(1) + "\n");
  summary->written.push_back(path);
  DeriveReversals(&input.tracked.steps);
  return input;
}

// What the tracking leaves for the report besides the summary: the force network's figure.
struct TrackedRun {
  std::string network_png;  // "" without forces
  int network_step = 0;
};

// Stage 4, track (with forces): the tables, summary.json and, with forces, each step's fitted
// forces (from its forces.json) in the tables and the force network of the middle step.
TrackedRun TrackSteps(const ProcessPlan& plan, const TrackInput& input, ProcessSummary* summary) {
  const auto track_start = Clock::now();
  const std::string& out = plan.options->out_dir;
  const Experiment& experiment = plan.experiment;
  const TrackOptions& track = plan.track;
  Tracker tracker(experiment.px_per_mm, track);
  // The forces were fitted with the detection (chain by chain); here they join the tables.
  std::optional<ForcesStage> forces;
  if (plan.config.forces) forces.emplace(*plan.config.forces, experiment.px_per_mm);
  bool forces_skipped_warned = false;
  const int network_k = static_cast<int>(input.tracked.steps.size()) / 2;  // the report's step
  std::optional<StepTables> network_tables;
  cv::Mat network_image;
  {
    TrackTableFiles files(out);
    PoorDetectionGate gate;
    auto write = [&](const StepTables& t) {
      if (t.step.poor_detection) summary->poor_detection_steps.push_back(t.step.step);
      files.Write(t, experiment.px_per_mm);
    };
    for (size_t k = 0; k < input.tracked.steps.size(); ++k) {
      const LoadedStep loaded = LoadStep(input.tracked, k, track);
      // With forces, the step's polarized image confirms its contacts as in its chain.
      cv::Mat polarized, g2_map;
      const ExperimentStep& original = experiment.steps[input.from[k]];
      if (forces && original.images && !original.images->polarized.empty()) {
        polarized = ReadImage(ResolveExperimentPath(experiment, original.images->polarized));
        if (track.contacts.confirm) g2_map = ContactG2Map(polarized);
      } else if (forces && !forces_skipped_warned) {
        summary->warnings.push_back(
            "forces: steps without a polarized image are not fitted (step " +
            std::to_string(original.index) + " and any others)");
        forces_skipped_warned = true;
      }
      StepTables tables =
          tracker.Add(input.tracked.steps[k], loaded.grains, g2_map.empty() ? nullptr : &g2_map);
      if (!polarized.empty()) {
        forces->Record(ApplyStepForces(StepDir(out, tables.step.step) + "/forces.json", &tables));
        if (static_cast<int>(k) == network_k) {
          network_tables = tables;
          network_image = polarized;
        }
      }
      if (auto done = gate.Push(std::move(tables), loaded.poor_detection)) write(*done);
    }
    if (auto last = gate.Flush()) write(*last);
    files.Commit();
    for (const std::string& p : files.paths()) summary->written.push_back(p);
  }
  TrackedRun run;
  if (network_tables) {
    run.network_png = out + "/force_network.png";
    run.network_step = network_tables->step.step;
    WriteImage(run.network_png, DrawForceNetwork(network_image, *network_tables, 1600));  // atomic
    summary->written.push_back(run.network_png);
  }
  const json track_summary = TrackSummaryToJson(tracker.totals(), track, experiment.px_per_mm);
  WriteFileAtomic(out + "/summary.json", track_summary.dump(1) + "\n");
  summary->written.push_back(out + "/summary.json");
  summary->track = tracker.totals();
  summary->mean_z =
      summary->track.z_steps > 0 ? summary->track.z_sum / summary->track.z_steps : 0.0;
  if (forces) summary->forces = forces->SummaryJson();
  summary->track_s = SecondsSince(track_start);
  return run;
}

// Stage 5, avalanches: the analysis of the tables into out_dir/avalanches. A failure is a
// warning of the run, not its end.
AvalancheStageResult FindAvalanches(const ProcessPlan& plan, ProcessSummary* summary) {
  const auto aval_start = Clock::now();
  const std::string& out = plan.options->out_dir;
  AvalancheStageResult aval;
  try {
    aval = RunAvalancheStage(out + "/tracks.csv", out + "/contacts.csv", out + "/steps.csv",
                             plan.config.avalanche, plan.options->config_path, out + "/avalanches");
  } catch (const std::exception& e) {
    summary->avalanche_error = e.what();
    summary->warnings.push_back("avalanche analysis: " + summary->avalanche_error);
  }
  summary->avalanche_headline = aval.headline;
  for (const std::string& p : aval.plots) summary->written.push_back(p);
  summary->avalanche_s = SecondsSince(aval_start);
  return aval;
}

void WarnPoorDetection(ProcessSummary* summary) {
  const std::vector<int>& poor = summary->poor_detection_steps;
  if (poor.empty()) return;
  std::string list;
  for (size_t i = 0; i < poor.size() && i < 20; ++i)
    list += (i ? ", " : "") + std::to_string(poor[i]);
  if (poor.size() > 20) list += ", ...";
  summary->warnings.push_back(std::to_string(poor.size()) +
                              " step(s) with poor_detection (the detection's self-check failed, or "
                              "the step's grains do not continue its neighbours' tracks): " +
                              list + "; see steps.csv and each step's grains.json \"quality\"");
}

json OptionsUsed(const ProcessPlan& plan) {
  return {{"detect", StepOptionsToJson(plan.config.detect)},
          {"track", TrackOptionsToJson(plan.track)},
          {"avalanche", plan.config.avalanche}};
}

// out_dir/process.json: the headline figures, the inputs, the options used and the warnings.
void WriteProcessJson(const ProcessPlan& plan, ProcessSummary* summary) {
  const ProcessSummary& s = *summary;
  const json headline = {{"steps", s.selected},
                         {"computed", s.computed},
                         {"resumed", s.resumed},
                         {"failed", s.failed},
                         {"poor_detection", s.poor_detection_steps.size()},
                         {"grain_rows", s.track.grain_rows},
                         {"tracks", s.track.tracks},
                         {"mean_z", s.mean_z},
                         {"detect_s", s.detect_s},
                         {"detect_s_per_step", s.detect_s_per_step},
                         {"track_s", s.track_s},
                         {"avalanche_s", s.avalanche_s},
                         {"total_s", s.total_s},
                         {"threads", s.threads},
                         {"avalanches", s.avalanche_headline},
                         {"forces", s.forces ? *s.forces : json(nullptr)}};
  const std::string path = plan.options->out_dir + "/process.json";
  WriteFileAtomic(path, json{{"headline", headline},
                             {"experiment", plan.manifest},
                             {"calibration", plan.options->calibration_path},
                             // The operator of tracks.csv's G2 columns (steps from images).
                             {"g2_operator", ToString(plan.config.detect.g2.gradient_operator)},
                             {"options", OptionsUsed(plan)},
                             {"warnings", s.warnings}}
                                .dump(1) +
                            "\n");
  summary->written.push_back(path);
}

void AddSummarySection(const ProcessSummary& s, HtmlReport* report) {
  const TrackTotals& t = s.track;
  report->Heading("Summary");
  report->Table({{"quantity", "value"},
                 {"steps", std::to_string(s.selected) + " (" + std::to_string(s.computed) +
                               " computed, " + std::to_string(s.resumed) + " resumed, " +
                               std::to_string(s.failed) + " failed)"},
                 {"steps with poor_detection",
                  std::to_string(s.poor_detection_steps.size()) +
                      (s.poor_detection_steps.empty() ? "" : " (see Warnings and steps.csv)")},
                 {"grain rows", std::to_string(t.grain_rows)},
                 {"tracks", std::to_string(t.tracks)},
                 {"links matched / new / lost", std::to_string(t.matched) + " / " +
                                                    std::to_string(t.new_tracks) + " / " +
                                                    std::to_string(t.lost)},
                 {"mean Z (force-bearing grains)", Fmt("%.3f", s.mean_z)},
                 {"largest link residual (px)", Fmt("%.3g", t.max_residual_px)},
                 {"detection time per step (s, one worker)", Fmt("%.3f", s.detect_s_per_step)},
                 {"wall time (s): detect / track / avalanches / total",
                  Fmt("%.1f", s.detect_s) + " / " + Fmt("%.1f", s.track_s) + " / " +
                      Fmt("%.1f", s.avalanche_s) + " / " + Fmt("%.1f", s.total_s)}});
}

void AddForcesSection(const ProcessSummary& s, const TrackedRun& tracked, HtmlReport* report) {
  report->Heading("Contact forces");
  const json& f = *s.forces;
  report->Table(
      {{"quantity", "value"},
       {"steps fitted", f["steps"].dump()},
       {"grains fitted (all steps)",
        f["grains_fitted"].dump() + " (" + f["grains_flagged"].dump() + " flagged)"},
       {"contacts fitted (both sides)", f["contacts_fitted"].dump()},
       {"median chi2 (1 = down to the image noise)", Fmt("%.3g", f["median_chi2"].get<double>())},
       {"third law: median disagreement before the network pass",
        Fmt("%.3g", f["median_disagreement_before"].get<double>())},
       {"median imbalance after", Fmt("%.3g", f["median_imbalance_after"].get<double>())},
       {"wall time per grain x threads (s)",
        Fmt("%.3f", f["seconds_per_grain"].get<double>() * s.threads)}});
  if (!tracked.network_png.empty()) {
    report->Image(tracked.network_png,
                  "force network of step " + std::to_string(tracked.network_step) +
                      " (line width proportional to the normal force)",
                  560);
  }
}

void AddCalibrationSection(const ProcessPlan& plan, HtmlReport* report) {
  report->Heading("Calibration");
  const std::optional<Calibration>& calibration = plan.run.calibration;
  if (!calibration) {
    report->Paragraph("No calibration: energies are G4 (the squared G2) per grain.");
    return;
  }
  const std::string& path = plan.options->calibration_path;
  const std::vector<Calibration> curves =
      calibration->classes.empty() ? std::vector<Calibration>{*calibration} : calibration->classes;
  if (curves.size() > 1) {
    report->Paragraph(path + ": " + std::to_string(curves.size()) +
                      " curves, one per grain radius; each grain uses the nearest.");
  }
  for (const Calibration& c : curves) {
    std::vector<std::vector<std::string>> rows = {{"parameter", "value", "95 % interval"}};
    for (const CalibrationParameter& p : c.parameters) {
      rows.push_back({p.name, Fmt("%.6g", p.value),
                      p.ci_low ? Fmt("%.6g", *p.ci_low) + " – " + Fmt("%.6g", *p.ci_high) : "–"});
    }
    report->Paragraph((curves.size() > 1 ? "radius " + Fmt("%.4g", *c.radius_px) + " px" : path) +
                      ": " + ToString(c.model) + " model, valid G2 " + Fmt("%.4g", c.g2_min) +
                      " – " + Fmt("%.4g", c.g2_max) + " " + c.options.g2_unit);
    if (rows.size() > 1) report->Table(rows);
  }
}

// Stage 6, report: out_dir/report.html.
void WriteProcessReport(const ProcessPlan& plan,
                        const AvalancheStageResult& aval,
                        const TrackedRun& tracked,
                        ProcessSummary* summary) {
  const std::string& out = plan.options->out_dir;
  HtmlReport report("Fringe report: " + plan.manifest);
  AddSummarySection(*summary, &report);
  AddAvalancheSection(&report, aval, summary->avalanche_error);
  if (summary->forces) AddForcesSection(*summary, tracked, &report);
  report.Heading("Step overlays");
  for (int index : plan.run.overlay_steps) {
    const std::string p = StepDir(out, index) + "/overlay.png";
    if (fs::exists(p)) report.Image(p, "step " + std::to_string(index), 560);
  }
  AddCalibrationSection(plan, &report);
  report.Heading("Warnings");
  report.Warnings(summary->warnings);
  report.Heading("Options used");
  report.Preformatted(OptionsUsed(plan).dump(1));
  summary->report_path = out + "/report.html";
  report.Write(summary->report_path);
  summary->written.push_back(summary->report_path);
}

}  // namespace

void ProcessOptions::Check() const {
  if (out_dir.empty()) ThrowOptionError("ProcessOptions", "out_dir", "\"\"", "a folder name");
  if (threads < 1 || threads > kMaxThreads) {
    ThrowOptionError("ProcessOptions", "threads", std::to_string(threads),
                     "in [1, " + std::to_string(kMaxThreads) + "]");
  }
  if (shard && (shard->count < 1 || shard->count > kMaxShards || shard->index < 0 ||
                shard->index >= shard->count)) {
    ThrowOptionError("ProcessOptions", "shard", ToString(*shard),
                     "I/N with 0 <= I < N <= " + std::to_string(kMaxShards));
  }
}

ProcessConfig LoadProcessConfig(const std::string& path) {
  ProcessConfig c;
  if (path.empty()) return c;
  if (IsStepOptionsPreset(path)) {
    c.detect = StepOptionsFromConfig(path);
    return c;
  }
  const json j = LoadJsonFile(path);
  JsonObjectReader r(j, "", path);
  if (const json* d = r.Get("detect")) c.detect = StepOptionsFromJson(*d, path + " (detect)");
  if (const json* t = r.Get("track")) c.track = *t;
  if (const json* a = r.Get("avalanche")) c.avalanche = *a;
  c.overlays = r.Integer("overlays", c.overlays, 0, 1000);
  if (const json* f = r.Get("forces")) {
    c.forces = ForcesStageConfigFromJson(*f, path, fs::path(path).parent_path().string());
  }
  r.Finish();
  return c;
}

std::vector<size_t> SelectSteps(const Experiment& e, const std::string& range) {
  std::vector<size_t> out;
  long lo = std::numeric_limits<long>::min(), hi = std::numeric_limits<long>::max();
  if (!range.empty()) {
    const size_t colon = range.find(':');
    if (colon == std::string::npos) {
      throw std::runtime_error("--steps " + range + ": expected A:B (either may be empty)");
    }
    try {
      if (colon > 0) lo = std::stol(range.substr(0, colon));
      if (colon + 1 < range.size()) hi = std::stol(range.substr(colon + 1));
    } catch (const std::exception&) {
      throw std::runtime_error("--steps " + range + ": A and B must be step indices");
    }
    if (lo > hi) throw std::runtime_error("--steps " + range + ": A must be <= B");
  }
  for (size_t i = 0; i < e.steps.size(); ++i) {
    if (e.steps[i].index >= lo && e.steps[i].index <= hi) out.push_back(i);
  }
  if (out.empty()) throw std::runtime_error("--steps " + range + ": selects no step");
  return out;
}

ProcessSummary ProcessExperiment(const std::string& manifest_path,
                                 const ProcessOptions& options,
                                 const ProcessCallbacks& callbacks) {
  options.Check();
  ProcessPlan plan = PlanProcess(manifest_path, options);
  const RunFolder folder(options.out_dir, options.shard.has_value(), callbacks);
  const int shards = RunShardCount(plan);
  ProcessSummary summary;
  summary.manifest = manifest_path;
  summary.out_dir = options.out_dir;
  summary.shard = options.shard;
  summary.selected = static_cast<int>(plan.which.size());
  summary.threads = options.threads;

  // Stage 2, detect (or resume): a shard's block; every step in a single run; none in a merge.
  if (callbacks.detection_started) callbacks.detection_started(static_cast<int>(plan.block.size()));
  plan.run.progress = [&](const StepRunProgress& p, const StepOutcome& o) {
    if (o.status == StepStatus::kFailed) {
      summary.warnings.push_back("step " + std::to_string(o.index) + " failed: " + o.error);
    }
    if (callbacks.step_finished) callbacks.step_finished(p);
  };
  if (options.shard) {
    DetectShard(plan, callbacks, &summary);
    return summary;
  }
  std::optional<DetectedSteps> detected;
  if (shards > 0) {
    detected = ResumeShardedRun(plan, shards, &summary);
    if (!detected) return summary;
  } else {
    detected = DetectedSteps{
        RunSteps(plan.experiment, options.out_dir, plan.run, plan.which), plan.which, {}};
  }
  if (callbacks.detection_finished) callbacks.detection_finished();
  summary.detect_s = SecondsSince(plan.start);
  const TrackInput input = CollectDetectedSteps(plan, *detected, shards, &summary);

  const TrackedRun tracked = TrackSteps(plan, input, &summary);
  const AvalancheStageResult aval = FindAvalanches(plan, &summary);
  summary.total_s = SecondsSince(plan.start);
  WarnPoorDetection(&summary);
  WriteProcessJson(plan, &summary);
  if (options.report) WriteProcessReport(plan, aval, tracked, &summary);
  return summary;
}

}  // namespace fringe
