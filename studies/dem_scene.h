// A DEM snapshot as a scene: one step of a `fringe import dem` folder, its grains
// and their contact forces (normal and tangential), as a fringe.scene/1 that `fringe synth
// render` draws, so a physical force network becomes image triplets and the whole image
// pipeline is scored against the simulation's truth.
#ifndef FRINGE_STUDIES_DEM_SCENE_H_
#define FRINGE_STUDIES_DEM_SCENE_H_

#include <string>

#include "imaging/synthetic/scene.h"

namespace fringe {

struct DemSceneOptions {
  int step = 0;                         // the `step` of the tables
  double px_per_mm = 9.4;               // the camera scale of the render, > 0
  double force_scale = 1.0;             // factor on every contact force, > 0
  double fringe_value_N_per_m = 700.0;  // the material of the render
  double thickness_mm = 6.35;
  double margin_mm = -1.0;  // around the periodic box; < 0: the largest radius
};

struct DemSceneResult {
  Scene scene;
  int contacts = 0;                   // DEM contacts drawn (each on both grains)
  double worst_force_imbalance = 0;   // max over grains of |sum f| / sum |f|
  double worst_torque_imbalance = 0;  // max over grains of |sum F_t| / sum |f|
};

// Reads DIR/import.json, energy.csv (the box), tracks.csv and contacts.csv at options.step.
// Grains are wrapped into the box and drawn with a margin; contacts across a periodic edge point
// at the partner's nearest image. The scene's force-balance tolerance is max(1e-3, 1.5 x the
// worst imbalance found), so a relaxed snapshot renders as the simulation left it. Throws
// std::runtime_error naming the file and the step.
DemSceneResult SceneFromDemStep(const std::string& dir, const DemSceneOptions& options);

}  // namespace fringe

#endif  // FRINGE_STUDIES_DEM_SCENE_H_
