// The avalanche configuration (pipeline/avalanche_stage.h, `fringe avalanches --config`): only a
// file API exists, LoadAvalancheConfig, so the bytes go to a scratch file.
#include <optional>

#include "fuzz/fuzz_util.h"
#include "pipeline/avalanche_stage.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static fringe::fuzz::ScratchFile file("avalanche.json");
  const std::string& path = file.Write(data, size);
  fringe::fuzz::ExpectClearError("avalanche_config",
                                 [&] { fringe::LoadAvalancheConfig(path, std::nullopt); });
  return 0;
}
