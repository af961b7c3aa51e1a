// The avalanche analysis of a tracked run as `fringe avalanches` does it, callable from
// `fringe process`: reads tracks.csv, contacts.csv and steps.csv, writes global.csv,
// local_<criterion>.csv, stats.json, config.json and the plots into out_dir.
#ifndef FRINGE_APPS_AVALANCHE_STAGE_H_
#define FRINGE_APPS_AVALANCHE_STAGE_H_

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace fringe {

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

#endif  // FRINGE_APPS_AVALANCHE_STAGE_H_
