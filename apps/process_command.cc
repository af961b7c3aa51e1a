// fringe process EXPERIMENT.json --out DIR: the daily run. Detection (and calibration) of every
// step in parallel, resumable (pipeline/step_runner.h), then tracking, then avalanches, then
// DIR/report.html. A step that fails is listed in DIR/failed_steps.json and the rest goes on;
// the exit code is then kExitPartial (3).
// With --shard I/N only shard I's block of steps is detected (pipeline/shards.h); the run
// without --shard on a sharded folder is the merge: it computes no step, lists the missing ones
// with their shards (exit 3, nothing tracked), and otherwise tracks as a single run would.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "apps/manifest_options.h"
#include "imaging/image_io.h"
#include "pipeline/avalanche_stage.h"
#include "pipeline/forces_stage.h"
#include "pipeline/html_report.h"
#include "pipeline/progress.h"
#include "pipeline/shards.h"
#include "pipeline/step_runner.h"
#include "tracking/contacts.h"
#include "tracking/tables.h"
#include "tracking/tracker.h"
#include "util/atomic_file.h"
#include "util/file_lock.h"
#include "util/json_reader.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kExitPartial = 3;

struct ProcessConfig {
  StepOptions detect;
  json track = json::object();              // TrackOptions JSON without "detect"
  json avalanche = nullptr;                 // `fringe avalanches --config` JSON
  int overlays = 3;                         // step overlays in the report
  std::optional<ForcesStageConfig> forces;  // the forces stage, off unless configured
};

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

// "A:B" (manifest step indices, inclusive; either side may be empty) to positions.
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

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

}  // namespace

int RunProcess(int argc, char** argv) {
  CLI::App app(
      "Process an experiment: detect every step in parallel (resumable), calibrate, track, "
      "detect avalanches, and write DIR/report.html (docs/process.md).",
      argv[0]);
  std::string manifest, out, config_path, calibration_path, steps_range;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool no_report = false;
  PatternScanOptions scan;
  app.add_option("experiment", manifest,
                 "experiment manifest (fringe.experiment/1), or with --pattern the images' folder")
      ->required();
  AddPatternOptions(app, &scan, /*required=*/false);
  app.add_option("--out", out, "output folder (created if missing; rerun to resume)")->required();
  app.add_option("--config", config_path,
                 "options JSON {\"detect\", \"track\", \"avalanche\", \"overlays\"}, or a "
                 "detection preset name (default, fast)");
  app.add_option("--calibration", calibration_path, "calibration.json (fringe calibrate)");
  app.add_option("--threads", threads, "detection workers (one step each)")
      ->check(CLI::Range(1, 256));
  app.add_option("--steps", steps_range, "only steps A:B (manifest indices, inclusive)");
  app.add_flag("--no-report", no_report, "skip report.html");
  std::string shard_text;
  app.add_option("--shard", shard_text,
                 "I/N: detect only shard I's contiguous block of the N (0 <= I < N) into DIR, "
                 "no tracking; the run without --shard then merges (docs/cluster.md)");

  int exit_code = kExitOk;
  const int rc = RunCommand(app, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    if (!scan.pattern.empty()) {
      // A folder of images: write its manifest into DIR (rewritten identically on a resume).
      scan.folder = manifest;
      scan.manifest_dir = out;
      const PatternScan found = ExperimentFromPattern(scan);
      for (const std::string& w : found.warnings) std::cerr << "warning: " << w << "\n";
      CreateOutputFolder("--out", out);
      manifest = (fs::path(out) / "experiment.json").string();
      SaveExperiment(found.experiment, manifest);
      std::cerr << manifest << ": " << found.experiment.steps.size() << " steps, "
                << found.files_matched << " images matched '" << scan.pattern << "'\n";
    } else if (fs::is_directory(manifest)) {
      throw std::runtime_error(manifest +
                               " is a folder: give its manifest, or --pattern, --walls and "
                               "--px-per-mm to scan it");
    }
    const Experiment experiment = LoadExperiment(manifest);
    const ProcessConfig config = LoadProcessConfig(config_path);
    StepRunOptions run;
    run.threads = threads;
    run.detect = config.detect;
    if (!calibration_path.empty()) {
      run.calibration_text = ReadFileToString(calibration_path);
      run.calibration =
          CalibrationFromJson(ParseJson(run.calibration_text, calibration_path), calibration_path);
      // Steps measured from images use the config's operator: refuse a mismatch before any step.
      const bool images = std::any_of(experiment.steps.begin(), experiment.steps.end(),
                                      [](const auto& s) { return s.images.has_value(); });
      const std::string mismatch =
          G2OperatorMismatch(*run.calibration, config.detect.g2.gradient_operator);
      if (images && !mismatch.empty()) {
        throw std::runtime_error(calibration_path + ": " + mismatch);
      }
    }
    json track_json = config.track;
    track_json["detect"] = StepOptionsToJson(config.detect);
    const TrackOptions track = TrackOptionsFromJson(track_json, config_path + " (track)");
    const std::vector<size_t> which = SelectSteps(experiment, steps_range);
    if (config.forces) {
      // The forces are per-step work: fitted chain by chain in the detection stage.
      StepForcesOptions f;
      f.config = *config.forces;
      f.track = track;
      f.chain_steps = config.forces->chain_steps;
      f.text = config.forces->json_text + " track " + TrackOptionsToJson(track).dump();
      run.forces = f;
    }
    // Overlays for a few steps spread over the run.
    for (int k = 0; k < config.overlays && !which.empty(); ++k) {
      const size_t pos =
          which[std::min(which.size() - 1, k * which.size() / std::max(1, config.overlays))];
      run.overlay_steps.push_back(experiment.steps[pos].index);
    }
    const std::optional<ShardSpec> shard =
        shard_text.empty() ? std::nullopt : std::optional<ShardSpec>(ParseShard(shard_text));
    const std::vector<size_t> block = shard ? ShardBlock(which, *shard, run) : which;
    run.Check();
    // A run refused from here on leaves the folder as it found it: its lock file goes with the
    // lock, the step folders that got nothing go with their locks, then these if they are empty.
    struct EmptyFolders {
      std::vector<std::string> dirs;
      ~EmptyFolders() {
        for (const std::string& d : dirs) {
          std::error_code ec;
          fs::remove(d, ec);  // only an empty folder goes
        }
      }
    } empty_folders;
    empty_folders.dirs.push_back(out + "/steps");
    if (!fs::exists(out)) empty_folders.dirs.push_back(out);
    CreateOutputFolder("--out", out);
    // Shards share the folder; a merge or a single run has it to itself.
    const FileLock dir_lock = FileLock::Try(
        out + "/.fringe.lock", shard ? FileLock::Mode::kShared : FileLock::Mode::kExclusive);
    if (!dir_lock.held()) {
      throw std::runtime_error(out + ": another fringe process is running on this folder (" +
                               (shard ? std::string("a merge or a single run")
                                      : std::string("a run, a merge or shards")) +
                               "); wait for it to finish, or use another --out");
    }
    // What killed runs left behind here: their temporaries (never a partial file by its name).
    if (const int stale = RemoveStaleTemporaries(out)) {
      std::cerr << out << ": removed " << stale << " temporary file(s) of killed runs\n";
    }
    std::optional<json> identity = ReadRunIdentity(out);
    const int shards = shard ? shard->count : identity ? identity->at("shards").get<int>() : 0;
    if (shards > 0) {
      CheckOrWriteRunIdentity(out, RunIdentity(experiment, manifest, run, which, shards));
    }

    // 1. Detection: of this shard's block; of every step in a single run; of none in a merge.
    ProgressReporter bar("steps", static_cast<int>(block.size()));
    std::vector<std::string> warnings;
    run.progress = [&](const StepRunProgress& p, const StepOutcome& o) {
      if (o.status == StepStatus::kFailed) {
        warnings.push_back("step " + std::to_string(o.index) + " failed: " + o.error);
      }
      bar.Update(p.done, p.resumed, p.failed);
    };
    if (shard) {
      std::vector<int> indices;
      for (size_t p : block) indices.push_back(experiment.steps[p].index);
      WriteShardRecord(out, *shard, indices, "running", {});
      const std::vector<StepOutcome> outcomes = RunSteps(experiment, out, run, block);
      bar.Finish();
      WriteShardRecord(out, *shard, indices, "finished", outcomes);
      int failed = 0, resumed = 0, computed = 0;
      for (const StepOutcome& o : outcomes) {
        failed += o.status == StepStatus::kFailed;
        resumed += o.status == StepStatus::kResumed;
        computed += o.status == StepStatus::kDone;
      }
      for (const std::string& w : warnings) std::cerr << "warning: " << w << "\n";
      std::printf("shard      %s: steps %d-%d, %d computed, %d resumed, %d failed\n",
                  ToString(*shard).c_str(), indices.front(), indices.back(), computed, resumed,
                  failed);
      std::printf("record     %s\n", ShardRecordPath(out, *shard).c_str());
      std::printf("time       %.2f s\n",
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
      if (failed > 0) exit_code = kExitPartial;
      return;
    }
    std::vector<StepOutcome> outcomes;
    std::vector<size_t> outcome_at;  // each outcome's position in experiment.steps
    std::map<size_t, int> shard_of;  // a merge: the shard of each failed step's position
    if (shards > 0) {
      const MergeCheck check = CheckShardedRun(experiment, out, run, which, shards);
      if (!check.missing.empty()) {
        json missing = json::array();
        for (const auto& m : check.missing) {
          missing.push_back({{"step", experiment.steps[m.position].index}, {"shard", m.shard}});
        }
        WriteFileAtomic(out + "/missing_steps.json", json{{"missing", missing},
                                                          {"count", check.missing.size()},
                                                          {"shards", shards},
                                                          {"rerun", check.shards_to_rerun},
                                                          {"notes", check.shard_notes}}
                                                             .dump(1) +
                                                         "\n");
        std::string list;
        for (size_t i = 0; i < check.missing.size() && i < 40; ++i) {
          list +=
              (i ? ", " : "") + std::to_string(experiment.steps[check.missing[i].position].index);
        }
        if (check.missing.size() > 40) list += ", ...";
        std::cerr << out << ": " << check.missing.size() << " of " << which.size()
                  << " steps missing, nothing tracked: steps " << list << "\n";
        for (const std::string& note : check.shard_notes) std::cerr << "  " << note << "\n";
        std::string array;
        for (int i : check.shards_to_rerun) {
          array += (array.empty() ? "" : ",") + std::to_string(i);
        }
        if (fs::exists(out + "/slurm/process.sbatch")) {
          std::cerr << "  rerun them: jid=$(sbatch --parsable --array=" << array << " " << out
                    << "/slurm/process.sbatch) && sbatch --dependency=afterok:$jid " << out
                    << "/slurm/merge.sbatch\n";
        } else {
          for (int i : check.shards_to_rerun) {
            std::cerr << "  rerun: fringe process " << manifest << " --out " << out << " --shard "
                      << ToString(ShardSpec{i, shards}) << " (with the same options)\n";
          }
        }
        std::cerr << "  (listed in " << out << "/missing_steps.json)\n";
        exit_code = kExitPartial;
        return;
      }
      fs::remove(out + "/missing_steps.json");
      // Every step is done or failed in its shard: resume the done ones (nothing is computed).
      outcomes = RunSteps(experiment, out, run, check.done);
      outcome_at = check.done;
      for (const auto& f : check.failed) {
        StepOutcome o;
        o.index = experiment.steps[f.position].index;
        o.status = StepStatus::kFailed;
        o.error = f.error;
        warnings.push_back("step " + std::to_string(o.index) + " failed in shard " +
                           ToString(ShardSpec{f.shard, shards}) + ": " + o.error);
        shard_of[f.position] = f.shard;
        outcomes.push_back(o);
        outcome_at.push_back(f.position);
      }
      // Back in manifest order.
      std::vector<size_t> order(outcomes.size());
      for (size_t i = 0; i < order.size(); ++i) order[i] = i;
      std::sort(order.begin(), order.end(),
                [&](size_t a, size_t b) { return outcome_at[a] < outcome_at[b]; });
      std::vector<StepOutcome> sorted;
      std::vector<size_t> sorted_at;
      for (size_t i : order) {
        sorted.push_back(outcomes[i]);
        sorted_at.push_back(outcome_at[i]);
      }
      outcomes = std::move(sorted);
      outcome_at = std::move(sorted_at);
    } else {
      outcomes = RunSteps(experiment, out, run, which);
      outcome_at = which;
    }
    bar.Finish();
    const double detect_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    int failed = 0, resumed = 0, computed = 0;
    double compute_s = 0;
    json failed_json = json::array();
    Experiment tracked = experiment;
    tracked.steps.clear();
    std::vector<size_t> tracked_from;  // each tracked step's position in experiment.steps
    for (size_t k = 0; k < outcomes.size(); ++k) {
      const StepOutcome& o = outcomes[k];
      if (o.status == StepStatus::kFailed) {
        ++failed;
        json f = {{"step", o.index}, {"error", o.error}};
        if (const auto it = shard_of.find(outcome_at[k]); it != shard_of.end()) {
          f["shard"] = ToString(ShardSpec{it->second, shards});
        }
        failed_json.push_back(f);
        continue;
      }
      resumed += o.status == StepStatus::kResumed;
      if (o.status == StepStatus::kDone) {
        ++computed;
        compute_s += o.seconds;
      }
      ExperimentStep s = experiment.steps[outcome_at[k]];
      tracked_from.push_back(outcome_at[k]);
      s.images.reset();
      s.grains = fs::absolute(o.grains_path).string();
      tracked.steps.push_back(s);
    }
    // Nothing to track: the earlier run's files stay as they were, failed_steps.json included.
    if (tracked.steps.empty()) {
      throw std::runtime_error("every step failed, nothing tracked (the first: step " +
                               failed_json[0]["step"].dump() + ": " +
                               failed_json[0]["error"].get<std::string>() + ")");
    }
    WriteFileAtomic(out + "/failed_steps.json",
                    json{{"failed", failed_json}, {"count", failed}}.dump(1) + "\n");
    DeriveReversals(&tracked.steps);

    // 2. Tracking.
    const auto track_start = std::chrono::steady_clock::now();
    Tracker tracker(experiment.px_per_mm, track);
    // The forces were fitted with the detection (chain by chain); here they join the tables.
    std::optional<ForcesStage> forces;
    if (config.forces) forces.emplace(*config.forces, experiment.px_per_mm);
    bool forces_skipped_warned = false;
    const int network_k = static_cast<int>(tracked.steps.size()) / 2;  // the report's step
    std::optional<StepTables> network_tables;
    cv::Mat network_image;
    std::vector<int> poor_steps;  // steps.csv poor_detection = 1
    {
      TrackTableFiles files(out);
      PoorDetectionGate gate;
      auto write = [&](const StepTables& t) {
        if (t.step.poor_detection) poor_steps.push_back(t.step.step);
        files.Write(t, experiment.px_per_mm);
      };
      for (size_t k = 0; k < tracked.steps.size(); ++k) {
        const LoadedStep loaded = LoadStep(tracked, k, track);
        // With forces, the step's polarized image confirms its contacts as in its chain.
        cv::Mat polarized, g2_map;
        const ExperimentStep& original = experiment.steps[tracked_from[k]];
        if (forces && original.images && !original.images->polarized.empty()) {
          polarized = ReadImage(ResolveExperimentPath(experiment, original.images->polarized));
          if (track.contacts.confirm) g2_map = ContactG2Map(polarized);
        } else if (forces && !forces_skipped_warned) {
          warnings.push_back("forces: steps without a polarized image are not fitted (step " +
                             std::to_string(original.index) + " and any others)");
          forces_skipped_warned = true;
        }
        StepTables tables =
            tracker.Add(tracked.steps[k], loaded.grains, g2_map.empty() ? nullptr : &g2_map);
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
    }
    std::string network_png;
    if (network_tables) {
      network_png = out + "/force_network.png";
      WriteImage(network_png, DrawForceNetwork(network_image, *network_tables, 1600));  // atomic
    }
    json track_summary = TrackSummaryToJson(tracker.totals(), track, experiment.px_per_mm);
    WriteFileAtomic(out + "/summary.json", track_summary.dump(1) + "\n");
    const double track_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - track_start).count();

    // 3. Avalanches.
    const auto aval_start = std::chrono::steady_clock::now();
    AvalancheStageResult aval;
    std::string aval_error;
    try {
      aval = RunAvalancheStage(out + "/tracks.csv", out + "/contacts.csv", out + "/steps.csv",
                               config.avalanche, config_path, out + "/avalanches");
    } catch (const std::exception& e) {
      aval_error = e.what();
      warnings.push_back("avalanche analysis: " + aval_error);
    }
    const double aval_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - aval_start).count();
    const double total_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    if (!poor_steps.empty()) {
      std::string list;
      for (size_t i = 0; i < poor_steps.size() && i < 20; ++i)
        list += (i ? ", " : "") + std::to_string(poor_steps[i]);
      if (poor_steps.size() > 20) list += ", ...";
      warnings.push_back(std::to_string(poor_steps.size()) +
                         " step(s) with poor_detection (the detection's self-check failed, or "
                         "the step's grains do not continue its neighbours' tracks): " +
                         list + "; see steps.csv and each step's grains.json \"quality\"");
    }
    const TrackTotals& t = tracker.totals();
    const double mean_z = t.z_steps > 0 ? t.z_sum / t.z_steps : 0.0;
    json headline = {{"steps", which.size()},
                     {"computed", computed},
                     {"resumed", resumed},
                     {"failed", failed},
                     {"poor_detection", poor_steps.size()},
                     {"grain_rows", t.grain_rows},
                     {"tracks", t.tracks},
                     {"mean_z", mean_z},
                     {"detect_s", detect_s},
                     {"detect_s_per_step", computed > 0 ? compute_s / computed : 0.0},
                     {"track_s", track_s},
                     {"avalanche_s", aval_s},
                     {"total_s", total_s},
                     {"threads", threads},
                     {"avalanches", aval.headline},
                     {"forces", forces ? forces->SummaryJson() : json(nullptr)}};
    WriteFileAtomic(out + "/process.json",
                    json{{"headline", headline},
                         {"experiment", manifest},
                         {"calibration", calibration_path},
                         // The operator of tracks.csv's G2 columns (steps from images).
                         {"g2_operator", ToString(config.detect.g2.gradient_operator)},
                         {"options",
                          {{"detect", StepOptionsToJson(config.detect)},
                           {"track", TrackOptionsToJson(track)},
                           {"avalanche", config.avalanche}}},
                         {"warnings", warnings}}
                            .dump(1) +
                        "\n");

    // 4. Report.
    if (!no_report) {
      HtmlReport report("Fringe report: " + manifest);
      report.Heading("Summary");
      report.Table({{"quantity", "value"},
                    {"steps", std::to_string(which.size()) + " (" + std::to_string(computed) +
                                  " computed, " + std::to_string(resumed) + " resumed, " +
                                  std::to_string(failed) + " failed)"},
                    {"steps with poor_detection",
                     std::to_string(poor_steps.size()) +
                         (poor_steps.empty() ? "" : " (see Warnings and steps.csv)")},
                    {"grain rows", std::to_string(t.grain_rows)},
                    {"tracks", std::to_string(t.tracks)},
                    {"links matched / new / lost", std::to_string(t.matched) + " / " +
                                                       std::to_string(t.new_tracks) + " / " +
                                                       std::to_string(t.lost)},
                    {"mean Z (force-bearing grains)", Fmt("%.3f", mean_z)},
                    {"largest link residual (px)", Fmt("%.3g", t.max_residual_px)},
                    {"detection time per step (s, one worker)",
                     Fmt("%.3f", computed > 0 ? compute_s / computed : 0.0)},
                    {"wall time (s): detect / track / avalanches / total",
                     Fmt("%.1f", detect_s) + " / " + Fmt("%.1f", track_s) + " / " +
                         Fmt("%.1f", aval_s) + " / " + Fmt("%.1f", total_s)}});
      AddAvalancheSection(&report, aval, aval_error);
      if (forces) {
        report.Heading("Contact forces");
        const json f = forces->SummaryJson();
        report.Table(
            {{"quantity", "value"},
             {"steps fitted", f["steps"].dump()},
             {"grains fitted (all steps)",
              f["grains_fitted"].dump() + " (" + f["grains_flagged"].dump() + " flagged)"},
             {"contacts fitted (both sides)", f["contacts_fitted"].dump()},
             {"median chi2 (1 = down to the image noise)",
              Fmt("%.3g", f["median_chi2"].get<double>())},
             {"third law: median disagreement before the network pass",
              Fmt("%.3g", f["median_disagreement_before"].get<double>())},
             {"median imbalance after", Fmt("%.3g", f["median_imbalance_after"].get<double>())},
             {"wall time per grain x threads (s)",
              Fmt("%.3f", f["seconds_per_grain"].get<double>() * threads)}});
        if (!network_png.empty()) {
          report.Image(network_png,
                       "force network of step " + std::to_string(network_tables->step.step) +
                           " (line width proportional to the normal force)",
                       560);
        }
      }
      report.Heading("Step overlays");
      for (int index : run.overlay_steps) {
        const std::string p = StepDir(out, index) + "/overlay.png";
        if (fs::exists(p)) report.Image(p, "step " + std::to_string(index), 560);
      }
      report.Heading("Calibration");
      if (run.calibration) {
        const std::vector<Calibration> curves = run.calibration->classes.empty()
                                                    ? std::vector<Calibration>{*run.calibration}
                                                    : run.calibration->classes;
        if (curves.size() > 1) {
          report.Paragraph(calibration_path + ": " + std::to_string(curves.size()) +
                           " curves, one per grain radius; each grain uses the nearest.");
        }
        for (const Calibration& c : curves) {
          std::vector<std::vector<std::string>> rows = {{"parameter", "value", "95 % interval"}};
          for (const CalibrationParameter& p : c.parameters) {
            rows.push_back(
                {p.name, Fmt("%.6g", p.value),
                 p.ci_low ? Fmt("%.6g", *p.ci_low) + " – " + Fmt("%.6g", *p.ci_high) : "–"});
          }
          report.Paragraph((curves.size() > 1 ? "radius " + Fmt("%.4g", *c.radius_px) + " px"
                                              : calibration_path) +
                           ": " + ToString(c.model) + " model, valid G2 " + Fmt("%.4g", c.g2_min) +
                           " – " + Fmt("%.4g", c.g2_max) + " " + c.options.g2_unit);
          if (rows.size() > 1) report.Table(rows);
        }
      } else {
        report.Paragraph("No calibration: energies are G4 (the squared G2) per grain.");
      }
      report.Heading("Warnings");
      report.Warnings(warnings);
      report.Heading("Options used");
      report.Preformatted(json{
          {"detect", StepOptionsToJson(config.detect)},
          {"track", TrackOptionsToJson(track)},
          {"avalanche",
           config.avalanche}}.dump(1));
      report.Write(out + "/report.html");
    }

    std::printf("steps      %zu: %d computed, %d resumed, %d failed%s\n", which.size(), computed,
                resumed, failed, failed > 0 ? " (see failed_steps.json)" : "");
    if (!poor_steps.empty()) {
      std::printf("detection  %zu step(s) with poor_detection: see steps.csv\n", poor_steps.size());
    }
    std::printf("detect     %.2f s wall, %.3f s per step per worker, %d threads\n", detect_s,
                computed > 0 ? compute_s / computed : 0.0, threads);
    std::printf("tracks     %d over %lld grain rows, mean Z %.3f (%.2f s)\n", t.tracks,
                t.grain_rows, mean_z, track_s);
    if (aval_error.empty()) {
      std::printf("avalanches %s (%.2f s)\n", aval.headline.dump().c_str(), aval_s);
    }
    if (!no_report) std::printf("report     %s/report.html\n", out.c_str());
    std::printf("time       %.2f s\n", total_s);
    if (failed > 0) exit_code = kExitPartial;
  });
  return rc != kExitOk ? rc : exit_code;
}

}  // namespace fringe
