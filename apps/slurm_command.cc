// fringe slurm EXPERIMENT.json --out DIR --shards N: `fringe process` on a SLURM cluster
// (pipeline/slurm.h). Writes DIR/slurm/process.sbatch, a job array whose task I runs the
// detection of shard I/N of the steps (fringe process --shard), and DIR/slurm/merge.sbatch, the
// run over all the steps once the array has succeeded: every detection is then resumed, and it
// tracks, finds the avalanches and writes the report. With --submit both go to sbatch, the merge
// after the array (docs/cluster.md).
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "pipeline/shards.h"
#include "pipeline/slurm.h"

namespace fringe {

int RunSlurm(int argc, char** argv) {
  CLI::App app(
      "Write the SLURM batch scripts of a fringe process run split into shards: DIR/slurm/"
      "process.sbatch (a job array, one shard of the steps' detection a task) and "
      "DIR/slurm/merge.sbatch (tracking, avalanches, report after the array); --submit submits "
      "both (docs/cluster.md).",
      argv[0]);
  SlurmOptions o;
  bool submit = false;
  app.add_option("experiment", o.manifest, "experiment manifest (fringe.experiment/1)")->required();
  app.add_option("--out", o.out_dir, "output folder of the run; the scripts go to DIR/slurm")
      ->required();
  app.add_option("--shards", o.shards, "array tasks, each detecting 1/N of the steps (1 to steps)")
      ->required();
  app.add_option("--config", o.config,
                 "fringe process options JSON, or a detection preset name (default, fast)");
  app.add_option("--calibration", o.calibration, "calibration.json (fringe calibrate)");
  app.add_option("--sbatch-args", o.sbatch_args,
                 "sbatch options for both scripts, one #SBATCH line per option, e.g. "
                 "'--partition short -t 01:00:00 --mem=4G' (give negative values as --opt=-1)");
  app.add_option("--cpus-per-task", o.cpus_per_task,
                 "CPUs of each task, its fringe process --threads (default 1)");
  app.add_flag("--submit", submit,
               "submit with sbatch: the array, then the merge with --dependency=afterok");
  return RunCommand(app, argc, argv, [&] {
    // Everything is checked before anything is written.
    if (o.shards < 1 || o.shards > kMaxShards) {
      throw std::runtime_error("--shards " + std::to_string(o.shards) + ": must be in [1, " +
                               std::to_string(kMaxShards) + "]");
    }
    if (o.cpus_per_task < 1 || o.cpus_per_task > kMaxCpusPerTask) {
      throw std::runtime_error("--cpus-per-task " + std::to_string(o.cpus_per_task) +
                               ": must be in [1, " + std::to_string(kMaxCpusPerTask) +
                               "] (fringe process --threads)");
    }
    std::error_code error;
    o.fringe_binary = std::filesystem::read_symlink("/proc/self/exe", error).string();
    if (error) {
      throw std::runtime_error("/proc/self/exe: cannot find the fringe binary: " + error.message());
    }
    const SlurmScripts scripts = WriteSlurmScripts(o);
    std::printf("wrote      %s (array %s, %d CPU%s a task)\n", scripts.process_path.c_str(),
                scripts.array.c_str(), o.cpus_per_task, o.cpus_per_task == 1 ? "" : "s");
    std::printf("wrote      %s\n", scripts.merge_path.c_str());
    std::fflush(stdout);
    if (!submit) return;
    const SlurmJobs jobs = SubmitSlurmScripts(scripts, [&](long long process_job) {
      std::printf("process job %lld (array %s, %d tasks)\n", process_job, scripts.array.c_str(),
                  o.shards);
      std::fflush(stdout);
    });
    std::printf("merge job %lld (%s)\n", jobs.merge, jobs.dependency.c_str());
  });
}

}  // namespace fringe
