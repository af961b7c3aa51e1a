// AvalancheConfig as JSON, beside its struct: the strict reader of a config file's analysis keys
// ("preset", "global", "energy_column", "criteria", "statistics", "temporal_shapes",
// "spatial_shape", "density_map") and the JSON a run writes of the config it used. The commands'
// own keys (plots, table bounds) wrap it in pipeline/avalanche_stage.
#ifndef FRINGE_AVALANCHE_CONFIG_JSON_H_
#define FRINGE_AVALANCHE_CONFIG_JSON_H_

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "avalanche/analysis.h"
#include "util/json_reader.h"

namespace fringe {

// The JSON key of a criterion's threshold: the key given is the mode ("threshold",
// "threshold_median" or "threshold_quantile"), and the number under it.
const char* ThresholdKey(ThresholdMode mode);
double ThresholdParameter(const LocalCriterion& criterion);

// Every analysis key of the config, as AvalancheConfigFromJson reads them back.
nlohmann::json AvalancheConfigToJson(const AvalancheConfig& config);

// Reads the analysis keys of the object `r` reads (every key bounded, errors name the file and
// the JSON path). `preset_flag` (--preset) replaces the file's "preset"; the file's other keys
// override the preset's numbers either way. Leaves r unfinished (the caller reads its own keys,
// then calls r.Finish()) and the config unchecked (AvalancheConfig::Check after that).
AvalancheConfig ReadAvalancheConfig(JsonObjectReader& r,
                                    const std::optional<std::string>& preset_flag);

}  // namespace fringe

#endif  // FRINGE_AVALANCHE_CONFIG_JSON_H_
