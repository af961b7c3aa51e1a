// A run split across processes: `fringe process --shard I/N` does the per-step work
// of one contiguous block of steps into the shared output folder, exactly as a single run writes
// it; the merge (`fringe process` without --shard) checks that every step is done once, with the
// same options and inputs, before tracking. What ties the shards together:
//   DIR/run.json                the run's identity (fringe.run/1): manifest, its hash, the steps
//                               selected, the detection options, the calibration, the shard count;
//                               the first shard writes it, every later shard and the merge must
//                               match it or refuse.
//   DIR/shards/shard_I_of_N.json  each shard's record: host, pid, times, its steps, what failed.
//   DIR/.fringe.lock            held shared by shards, exclusively by a merge or a single run.
#ifndef FRINGE_PIPELINE_SHARDS_H_
#define FRINGE_PIPELINE_SHARDS_H_

#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/step_runner.h"
#include "tracking/experiment.h"

namespace fringe {

struct ShardSpec {
  int index = 0;  // 0 .. count - 1 (SLURM_ARRAY_TASK_ID)
  int count = 1;
};

constexpr int kMaxShards = 100000;

// "I/N" with 0 <= I < N <= kMaxShards. Throws std::runtime_error naming --shard and the bound.
ShardSpec ParseShard(const std::string& text);
std::string ToString(const ShardSpec& shard);  // "I/N"

// Shard I's block of `which`: whole work units (pipeline/step_runner.h WorkUnits: single steps,
// or with forces whole warm-start chains), units [I u / N, (I + 1) u / N) of the u units.
// Throws std::runtime_error when N > u (a shard would be empty).
std::vector<size_t> ShardBlock(const std::vector<size_t>& which,
                               const ShardSpec& shard,
                               const StepRunOptions& options);

// The identity every shard and the merge must share: schema, Fringe version, the manifest's
// absolute path and FNV-1a hash, the selected steps' indices (first, last, count), the detection
// options, the calibration's hash, the forces options' hash, and the shard count.
nlohmann::json RunIdentity(const Experiment& experiment,
                           const std::string& manifest_path,
                           const StepRunOptions& options,
                           const std::vector<size_t>& which,
                           int shards);

// DIR/run.json, if there is one (throws std::runtime_error naming it when it is not valid).
std::optional<nlohmann::json> ReadRunIdentity(const std::string& out_dir);

// Writes `identity` as DIR/run.json if there is none; otherwise throws std::runtime_error naming
// DIR/run.json and every field that differs, with both values.
void CheckOrWriteRunIdentity(const std::string& out_dir, const nlohmann::json& identity);

// DIR/shards/shard_I_of_N.json: `status` "running" (written first) or "finished".
std::string ShardRecordPath(const std::string& out_dir, const ShardSpec& shard);
void WriteShardRecord(const std::string& out_dir,
                      const ShardSpec& shard,
                      const std::vector<int>& step_indices,
                      const std::string& status,
                      const std::vector<StepOutcome>& outcomes);

// What the merge found: steps done, steps a shard reported failed (with its error), and steps
// missing (no shard finished them).
struct MergeCheck {
  std::vector<size_t> done;  // positions into experiment.steps, in `which` order
  struct Failed {
    size_t position;
    int shard;
    std::string error;
  };
  std::vector<Failed> failed;
  struct Missing {
    size_t position;
    int shard;
  };
  std::vector<Missing> missing;
  std::vector<int> shards_to_rerun;  // sorted, unique
  // Per shard with missing steps, what its record says ("no record: never started", "record says
  // running since T on H (pid P): killed, or still running", ...).
  std::vector<std::string> shard_notes;
};

MergeCheck CheckShardedRun(const Experiment& experiment,
                           const std::string& out_dir,
                           const StepRunOptions& options,
                           const std::vector<size_t>& which,
                           int shards);

}  // namespace fringe

#endif  // FRINGE_PIPELINE_SHARDS_H_
