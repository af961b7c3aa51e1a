// `fringe process` on a SLURM cluster (docs/cluster.md), as a library call: the two batch
// scripts of a run split into shards, out_dir/slurm/process.sbatch (a job array whose task I runs
// the detection of shard I/N of the steps, fringe process --shard) and out_dir/slurm/merge.sbatch
// (the run over all the steps once the array has succeeded: every detection is then resumed, and
// it tracks, finds the avalanches and writes the report); and their submission to sbatch, the
// merge after the array. Nothing here prints.
#ifndef FRINGE_PIPELINE_SLURM_H_
#define FRINGE_PIPELINE_SLURM_H_

#include <functional>
#include <string>
#include <vector>

namespace fringe {

constexpr int kMaxCpusPerTask = 256;  // fringe process --threads' bound

struct SlurmOptions {
  std::string manifest;  // the experiment manifest (fringe.experiment/1); required
  std::string out_dir;   // the run's output folder; the scripts go to out_dir/slurm; required
  int shards = 1;        // array tasks, each detecting 1/N of the steps: 1..kMaxShards, <= steps
  std::string config;    // fringe process --config: options JSON or a detection preset; "" = none
  std::string calibration;  // fringe process --calibration: calibration.json; "" = none
  // sbatch options for both scripts as shell words, one #SBATCH line an option ("--partition
  // short -t 01:00:00"); never --array (that is `shards`). "" = none.
  std::string sbatch_args;
  int cpus_per_task = 1;      // CPUs of each task, its fringe process --threads: 1..kMaxCpusPerTask
  std::string fringe_binary;  // the fringe binary the scripts run (made absolute); required

  void Check() const;  // throws std::invalid_argument "SlurmOptions.field = value: must be ..."
};

struct SlurmScripts {
  std::string slurm_dir;     // out_dir/slurm, absolute
  std::string process_path;  // the array's script
  std::string merge_path;    // the merge's script
  std::string array;         // the array's task range, "0-(N-1)"
  int shards = 1;
  int cpus_per_task = 1;
};

// Checks everything first (the manifest, the shard count against its steps and against a run
// already split in out_dir, the config and calibration files, the paths), then writes both
// scripts (mode 0755). Throws std::invalid_argument from options.Check(), std::runtime_error
// naming the option or the file; out_dir (or its slurm folder) is then left as it was.
SlurmScripts WriteSlurmScripts(const SlurmOptions& options);

struct SlurmJobs {
  long long process = 0;   // the array's job id
  long long merge = 0;     // the merge's job id
  std::string dependency;  // "afterok:<array job id>"
  std::string jobs_json;   // slurm_dir/jobs.json, written once both are queued
};

// Submits the array, then the merge with --dependency=afterok on it, through `sbatch --parsable`
// found on $PATH; `array_queued(id)` (may be empty) is called once the array is queued. Throws
// std::runtime_error when sbatch is missing or fails (naming the queued array, if any, and how
// to submit the merge by hand).
SlurmJobs SubmitSlurmScripts(const SlurmScripts& scripts,
                             const std::function<void(long long)>& array_queued = {});

// `text` as one bash word: single quotes, each embedded ' written '\''.
std::string ShellQuote(const std::string& text);

// The #SBATCH lines of sbatch_args: a word beginning with '-' starts an option, the words after
// it that do not are its values ("--partition short -t 01:00:00" is two lines). Throws
// std::runtime_error naming --sbatch-args for --array, a value before any option, an unmatched
// quote or a line break.
std::vector<std::string> SbatchArgLines(const std::string& text);

}  // namespace fringe

#endif  // FRINGE_PIPELINE_SLURM_H_
