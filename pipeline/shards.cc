#include "pipeline/shards.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <map>
#include <set>
#include <stdexcept>

#include "util/atomic_file.h"
#include "util/content_hash.h"
#include "util/json_reader.h"

#ifndef FRINGE_VERSION
#define FRINGE_VERSION "unknown"
#endif

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kRunSchema = "fringe.run/1";

std::string Now() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

std::string Host() {
  char name[256] = {0};
  if (::gethostname(name, sizeof name - 1) != 0) return "?";
  return name;
}

std::string RunJsonPath(const std::string& out_dir) { return out_dir + "/run.json"; }

}  // namespace

ShardSpec ParseShard(const std::string& text) {
  const size_t slash = text.find('/');
  auto bad = [&](const std::string& why) {
    return std::runtime_error("--shard " + text + ": " + why);
  };
  if (slash == std::string::npos || slash == 0 || slash + 1 == text.size()) {
    throw bad("expected I/N (shard I of N, 0 <= I < N)");
  }
  ShardSpec s;
  try {
    size_t used = 0;
    s.index = std::stoi(text.substr(0, slash), &used);
    if (used != slash) throw std::invalid_argument("I");
    const std::string n = text.substr(slash + 1);
    s.count = std::stoi(n, &used);
    if (used != n.size()) throw std::invalid_argument("N");
  } catch (const std::exception&) {
    throw bad("I and N must be integers");
  }
  if (s.count < 1 || s.count > kMaxShards) {
    throw bad("N must be in [1, " + std::to_string(kMaxShards) + "]");
  }
  if (s.index < 0 || s.index >= s.count) throw bad("I must be in [0, N - 1]");
  return s;
}

std::string ToString(const ShardSpec& shard) {
  return std::to_string(shard.index) + "/" + std::to_string(shard.count);
}

namespace {

// The shard of each unit: units [I u / N, (I + 1) u / N) go to shard I.
int ShardOfUnit(size_t unit, size_t units, int count) {
  int i = static_cast<int>((unit * count) / units);
  while (i + 1 < count && (i + 1) * units / count <= unit) ++i;
  while (i > 0 && i * units / count > unit) --i;
  return i;
}

}  // namespace

std::vector<size_t> ShardBlock(const std::vector<size_t>& which,
                               const ShardSpec& shard,
                               const StepRunOptions& options) {
  const std::vector<std::vector<size_t>> units = WorkUnits(which, options);
  if (static_cast<size_t>(shard.count) > units.size()) {
    throw std::runtime_error("--shard " + ToString(shard) + ": N must be at most the run's " +
                             std::to_string(units.size()) +
                             (options.forces ? " warm-start chains of " +
                                                   std::to_string(options.forces->chain_steps) +
                                                   " steps (forces.chain_steps)"
                                             : std::string(" steps")));
  }
  std::vector<size_t> block;
  const size_t lo = shard.index * units.size() / shard.count;
  const size_t hi = (shard.index + 1) * units.size() / shard.count;
  for (size_t u = lo; u < hi; ++u) block.insert(block.end(), units[u].begin(), units[u].end());
  return block;
}

json RunIdentity(const Experiment& experiment,
                 const std::string& manifest_path,
                 const StepRunOptions& options,
                 const std::vector<size_t>& which,
                 int shards) {
  std::vector<int> indices;
  for (size_t p : which) indices.push_back(experiment.steps[p].index);
  std::string index_text;
  for (int i : indices) index_text += std::to_string(i) + ",";
  return json{{"schema", kRunSchema},
              {"fringe_version", FRINGE_VERSION},
              {"manifest", fs::absolute(manifest_path).lexically_normal().string()},
              {"manifest_hash", HashHex(ReadFileToString(manifest_path))},
              {"steps",
               {{"count", indices.size()},
                {"first", indices.empty() ? -1 : indices.front()},
                {"last", indices.empty() ? -1 : indices.back()},
                {"hash", HashHex(index_text)}}},
              {"detect", StepOptionsToJson(options.detect)},
              {"calibration",
               options.calibration ? json(HashHex(options.calibration_text)) : json(nullptr)},
              {"shards", shards}};
}

std::optional<json> ReadRunIdentity(const std::string& out_dir) {
  const std::string path = RunJsonPath(out_dir);
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::nullopt;
  json j = LoadJsonFile(path);
  if (!j.is_object() || j.value("schema", "") != kRunSchema || !j.contains("shards") ||
      !j["shards"].is_number_integer()) {
    throw std::runtime_error(path + ": not a " + std::string(kRunSchema) +
                             " file (schema and shards required)");
  }
  return j;
}

void CheckOrWriteRunIdentity(const std::string& out_dir, const json& identity) {
  const std::optional<json> old = ReadRunIdentity(out_dir);
  if (!old) {
    json j = identity;
    j["created"] = Now();
    j["host"] = Host();
    WriteFileAtomic(RunJsonPath(out_dir), j.dump(1) + "\n");
    return;
  }
  std::string diff;
  for (const auto& [key, value] : identity.items()) {
    const json was = old->contains(key) ? (*old)[key] : json(nullptr);
    if (was == value) continue;
    if (was.is_object() && value.is_object()) {
      // Name the nested fields that differ, not the whole objects.
      for (const json& op : json::diff(was, value)) {
        const json::json_pointer at(op["path"].get<std::string>());
        const std::string here = value.contains(at) ? value[at].dump() : "absent";
        const std::string there = was.contains(at) ? was[at].dump() : "absent";
        diff += (diff.empty() ? "" : "; ") + key + op["path"].get<std::string>() + " is " + here +
                " here but " + there + " in run.json";
      }
    } else {
      diff += (diff.empty() ? "" : "; ") + key + " is " + value.dump() + " here but " + was.dump() +
              " in run.json";
    }
  }
  if (!diff.empty()) {
    throw std::runtime_error(RunJsonPath(out_dir) +
                             ": this run does not match the one its shards started (" + diff +
                             "): use another --out, or delete run.json and the steps to start "
                             "over");
  }
}

std::string ShardRecordPath(const std::string& out_dir, const ShardSpec& shard) {
  return out_dir + "/shards/shard_" + std::to_string(shard.index) + "_of_" +
         std::to_string(shard.count) + ".json";
}

void WriteShardRecord(const std::string& out_dir,
                      const ShardSpec& shard,
                      const std::vector<int>& step_indices,
                      const std::string& status,
                      const std::vector<StepOutcome>& outcomes) {
  const std::string path = ShardRecordPath(out_dir, shard);
  json record = json::object();
  if (status != "running") {
    try {
      record = LoadJsonFile(path);  // keeps "started"
    } catch (const std::exception&) {
      record = json::object();
    }
  }
  record["shard"] = ToString(shard);
  record["status"] = status;
  record["host"] = Host();
  record["pid"] = static_cast<long>(::getpid());
  record[status == "running" ? "started" : "finished"] = Now();
  record["steps"] = {{"first", step_indices.empty() ? -1 : step_indices.front()},
                     {"last", step_indices.empty() ? -1 : step_indices.back()},
                     {"count", step_indices.size()}};
  int computed = 0, resumed = 0;
  json failed = json::array();
  for (const StepOutcome& o : outcomes) {
    computed += o.status == StepStatus::kDone;
    resumed += o.status == StepStatus::kResumed;
    if (o.status == StepStatus::kFailed) failed.push_back({{"step", o.index}, {"error", o.error}});
  }
  record["computed"] = computed;
  record["resumed"] = resumed;
  record["failed"] = failed;
  std::error_code ec;
  fs::create_directories(out_dir + "/shards", ec);
  if (ec) throw std::runtime_error(out_dir + "/shards: cannot create: " + ec.message());
  WriteFileAtomic(path, record.dump(1) + "\n");
}

MergeCheck CheckShardedRun(const Experiment& experiment,
                           const std::string& out_dir,
                           const StepRunOptions& options,
                           const std::vector<size_t>& which,
                           int shards) {
  // Each shard's record: its failures by step index, and its status for the notes.
  std::vector<json> records(shards);
  std::map<int, std::string> failed_error;
  for (int i = 0; i < shards; ++i) {
    const std::string path = ShardRecordPath(out_dir, ShardSpec{i, shards});
    std::error_code ec;
    if (!fs::exists(path, ec)) continue;
    try {
      records[i] = LoadJsonFile(path);
      if (records[i].value("status", "") == "finished" && records[i].contains("failed")) {
        for (const json& f : records[i]["failed"]) {
          failed_error[f.value("step", -1)] = f.value("error", std::string("?"));
        }
      }
    } catch (const std::exception&) {
      records[i] = nullptr;  // unreadable: as if it had never finished
    }
  }
  MergeCheck check;
  std::set<int> rerun;
  const std::vector<std::vector<size_t>> units = WorkUnits(which, options);
  for (size_t u = 0; u < units.size(); ++u) {
    const int shard = ShardOfUnit(u, units.size(), shards);
    const std::vector<bool> done = UnitStepsDone(experiment, units[u], out_dir, options);
    for (size_t i = 0; i < units[u].size(); ++i) {
      const size_t p = units[u][i];
      if (done[i]) {
        check.done.push_back(p);
      } else if (const auto it = failed_error.find(experiment.steps[p].index);
                 it != failed_error.end()) {
        check.failed.push_back({p, shard, it->second});
      } else {
        check.missing.push_back({p, shard});
        rerun.insert(shard);
      }
    }
  }
  check.shards_to_rerun.assign(rerun.begin(), rerun.end());
  for (int i : check.shards_to_rerun) {
    const json& r = records[i];
    std::string note = "shard " + ToString(ShardSpec{i, shards}) + ": ";
    if (r.is_null()) {
      note += "no record (never started, or its record is unreadable)";
    } else if (r.value("status", "") == "running") {
      note += "its record says running since " + r.value("started", std::string("?")) + " on " +
              r.value("host", std::string("?")) + " (pid " + r["pid"].dump() +
              "): killed, or still running";
    } else {
      note += "finished at " + r.value("finished", std::string("?")) +
              " but its steps are not there with this run's hash (inputs or options changed "
              "since, or the files were removed)";
    }
    check.shard_notes.push_back(note);
  }
  return check;
}

}  // namespace fringe
