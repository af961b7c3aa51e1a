// truth.json: what a rendered scene really contains, for tests and benchmarks to score against
// (schema "fringe.truth/1").
#ifndef FRINGE_IMAGING_SYNTHETIC_TRUTH_H_
#define FRINGE_IMAGING_SYNTHETIC_TRUTH_H_

#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/scene.h"

namespace fringe {

// Per grain: id, x, y, radius, theta, pressure_N_per_m, contacts (angle, normal, tangential,
// partner / wall) and the renderer's flags; per image: the file name in `files` (keyed by
// "white", "polarized", "uv"), its size, channels, bit depth, spec and the effects applied.
nlohmann::json MakeTruth(const Scene& scene,
                         const RenderedScene& rendered,
                         const std::map<std::string, std::string>& files);

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_TRUTH_H_
