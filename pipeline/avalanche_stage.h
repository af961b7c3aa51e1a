// The avalanche stage: the analysis of a tracked run as `fringe avalanches`, `fringe process` and
// `fringe report` do it. Reads tracks.csv, contacts.csv and steps.csv (or a plain energy signal),
// writes global.csv, local_<criterion>.csv, stats.json, config.json and the plots into out_dir.
#ifndef FRINGE_PIPELINE_AVALANCHE_STAGE_H_
#define FRINGE_PIPELINE_AVALANCHE_STAGE_H_

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "avalanche/analysis.h"
#include "util/numeric_table.h"

namespace fringe {

// The commands' avalanche configuration: strict JSON (every key known, every value bounded).
struct AvalancheCommandConfig {
  // The commands' default is the fringe preset (thresholds relative to the run's own values).
  AvalancheConfig analysis = AvalancheConfig::Preset(AvalanchePreset::kFringe);
  std::string plots = "png";  // "png", "svg" or "none"
  // Data rows an input table may have, >= 1 (util/numeric_table.h, kMaxCsvRows): the analysis holds
  // its tables in memory, so a run beyond the default raises it where the machine has the memory.
  int max_table_rows = static_cast<int>(kMaxCsvRows);
};

// `path` empty: the preset's (or the fringe preset's) defaults. `preset` (--preset) replaces
// the file's "preset"; the file's other keys override the preset's numbers either way. Throws
// std::runtime_error naming the file and the key.
AvalancheCommandConfig LoadAvalancheConfig(const std::string& path,
                                           const std::optional<std::string>& preset);

// Renders every figure first, then writes every file into `dir` (each atomically): a failure
// before the writing starts leaves nothing behind. Returns the plots' paths.
std::vector<std::string> WriteAvalancheOutputs(const std::string& dir,
                                               const AvalancheAnalysis& analysis,
                                               const AvalancheCommandConfig& config,
                                               const nlohmann::json& inputs);

struct AvalancheStageResult {
  nlohmann::json headline;         // counts and exponents for the report
  std::vector<std::string> plots;  // files written (paths)
};

// `config` is the JSON of `fringe avalanches --config` (null: defaults); `source` names it.
AvalancheStageResult RunAvalancheStage(const std::string& tracks_csv,
                                       const std::string& contacts_csv,
                                       const std::string& steps_csv,
                                       const nlohmann::json& config,
                                       const std::string& source,
                                       const std::string& out_dir);

class HtmlReport;

// The report's "Avalanches" section (fringe process, fringe report): one row per data set (its
// resolved threshold, count, size exponent, flags), then the plots; `error` non-empty says the
// analysis failed instead.
void AddAvalancheSection(HtmlReport* report,
                         const AvalancheStageResult& aval,
                         const std::string& error);

}  // namespace fringe

#endif  // FRINGE_PIPELINE_AVALANCHE_STAGE_H_
