// fringe process EXPERIMENT.json --out DIR: the daily run (pipeline/process.h). Detection (and
// calibration) of every step in parallel, resumable, then tracking, then avalanches, then
// DIR/report.html. A step that fails is listed in DIR/failed_steps.json and the rest goes on;
// the exit code is then kExitPartial (3).
// With --shard I/N only shard I's block of steps is detected (pipeline/shards.h); the run
// without --shard on a sharded folder is the merge: it computes no step, lists the missing ones
// with their shards (exit 3, nothing tracked), and otherwise tracks as a single run would.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <thread>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "apps/manifest_options.h"
#include "pipeline/process.h"
#include "pipeline/progress.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;

constexpr int kExitPartial = 3;

// A folder of images named by a pattern: its manifest written into DIR (rewritten identically on
// a resume); returns the manifest's path.
std::string ScanIntoManifest(const std::string& folder,
                             const std::string& out,
                             PatternScanOptions scan) {
  scan.folder = folder;
  scan.manifest_dir = out;
  const PatternScan found = ExperimentFromPattern(scan);
  for (const std::string& w : found.warnings) std::cerr << "warning: " << w << "\n";
  CreateOutputFolder("--out", out);
  const std::string manifest = (fs::path(out) / "experiment.json").string();
  SaveExperiment(found.experiment, manifest);
  std::cerr << manifest << ": " << found.experiment.steps.size() << " steps, "
            << found.files_matched << " images matched '" << scan.pattern << "'\n";
  return manifest;
}

// A merge with steps missing: which, and how to rerun their shards.
void PrintMissingSteps(const ProcessSummary& s, int selected) {
  const ProcessMissingSteps& m = *s.missing;
  std::string list;
  for (size_t i = 0; i < m.steps.size() && i < 40; ++i) {
    list += (i ? ", " : "") + std::to_string(m.steps[i]);
  }
  if (m.steps.size() > 40) list += ", ...";
  std::cerr << s.out_dir << ": " << m.steps.size() << " of " << selected
            << " steps missing, nothing tracked: steps " << list << "\n";
  for (const std::string& note : m.shard_notes) std::cerr << "  " << note << "\n";
  std::string array;
  for (int i : m.shards_to_rerun) array += (array.empty() ? "" : ",") + std::to_string(i);
  if (!m.sbatch_script.empty()) {
    std::cerr << "  rerun them: jid=$(sbatch --parsable --array=" << array << " " << s.out_dir
              << "/slurm/process.sbatch) && sbatch --dependency=afterok:$jid " << s.out_dir
              << "/slurm/merge.sbatch\n";
  } else {
    for (int i : m.shards_to_rerun) {
      std::cerr << "  rerun: fringe process " << s.manifest << " --out " << s.out_dir << " --shard "
                << ToString(ShardSpec{i, m.shards}) << " (with the same options)\n";
    }
  }
  std::cerr << "  (listed in " << m.listed_in << ")\n";
}

void PrintSummary(const ProcessSummary& s) {
  if (s.shard) {
    for (const std::string& w : s.warnings) std::cerr << "warning: " << w << "\n";
    std::printf("shard      %s: steps %d-%d, %d computed, %d resumed, %d failed\n",
                ToString(*s.shard).c_str(), s.first_step, s.last_step, s.computed, s.resumed,
                s.failed);
    std::printf("record     %s\n", s.shard_record.c_str());
    std::printf("time       %.2f s\n", s.total_s);
    return;
  }
  if (s.missing) return PrintMissingSteps(s, s.selected);
  std::printf("steps      %d: %d computed, %d resumed, %d failed%s\n", s.selected, s.computed,
              s.resumed, s.failed, s.failed > 0 ? " (see failed_steps.json)" : "");
  if (!s.poor_detection_steps.empty()) {
    std::printf("detection  %zu step(s) with poor_detection: see steps.csv\n",
                s.poor_detection_steps.size());
  }
  std::printf("detect     %.2f s wall, %.3f s per step per worker, %d threads\n", s.detect_s,
              s.detect_s_per_step, s.threads);
  std::printf("tracks     %d over %lld grain rows, mean Z %.3f (%.2f s)\n", s.track.tracks,
              s.track.grain_rows, s.mean_z, s.track_s);
  if (s.avalanche_error.empty()) {
    std::printf("avalanches %s (%.2f s)\n", s.avalanche_headline.dump().c_str(), s.avalanche_s);
  }
  if (!s.report_path.empty()) std::printf("report     %s\n", s.report_path.c_str());
  std::printf("time       %.2f s\n", s.total_s);
}

}  // namespace

int RunProcess(int argc, char** argv) {
  CLI::App app(
      "Process an experiment: detect every step in parallel (resumable), calibrate, track, "
      "detect avalanches, and write DIR/report.html (docs/process.md).",
      argv[0]);
  std::string manifest, shard_text;
  ProcessOptions options;
  options.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool no_report = false;
  PatternScanOptions scan;
  app.add_option("experiment", manifest,
                 "experiment manifest (fringe.experiment/1), or with --pattern the images' folder")
      ->required();
  AddPatternOptions(app, &scan, /*required=*/false);
  app.add_option("--out", options.out_dir, "output folder (created if missing; rerun to resume)")
      ->required();
  app.add_option("--config", options.config_path,
                 "options JSON {\"detect\", \"track\", \"avalanche\", \"overlays\"}, or a "
                 "detection preset name (default, fast)");
  app.add_option("--calibration", options.calibration_path, "calibration.json (fringe calibrate)");
  app.add_option("--threads", options.threads, "detection workers (one step each)")
      ->check(CLI::Range(1, 256));
  app.add_option("--steps", options.steps, "only steps A:B (manifest indices, inclusive)");
  app.add_flag("--no-report", no_report, "skip report.html");
  app.add_option("--shard", shard_text,
                 "I/N: detect only shard I's contiguous block of the N (0 <= I < N) into DIR, "
                 "no tracking; the run without --shard then merges (docs/cluster.md)");

  int exit_code = kExitOk;
  const int rc = RunCommand(app, argc, argv, [&] {
    options.started = std::chrono::steady_clock::now();
    options.report = !no_report;
    if (!scan.pattern.empty()) {
      manifest = ScanIntoManifest(manifest, options.out_dir, scan);
    } else if (fs::is_directory(manifest)) {
      throw std::runtime_error(manifest +
                               " is a folder: give its manifest, or --pattern, --walls and "
                               "--px-per-mm to scan it");
    }
    if (!shard_text.empty()) options.shard = ParseShard(shard_text);
    std::unique_ptr<ProgressReporter> bar;
    ProcessCallbacks callbacks;
    callbacks.detection_started = [&](int total) {
      bar = std::make_unique<ProgressReporter>("steps", total);
    };
    callbacks.step_finished = [&](const StepRunProgress& p) {
      bar->Update(p.done, p.resumed, p.failed);
    };
    callbacks.detection_finished = [&] { bar->Finish(); };
    callbacks.note = [](const std::string& line) { std::cerr << line << "\n"; };
    const ProcessSummary summary = ProcessExperiment(manifest, options, callbacks);
    PrintSummary(summary);
    if (summary.partial()) exit_code = kExitPartial;
  });
  return rc != kExitOk ? rc : exit_code;
}

}  // namespace fringe
