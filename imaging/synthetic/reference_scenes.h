// The reference scenes every benchmark measures on: the rig's full frame, 5184 x 3456 px at
// 9.4 px/mm, 1000 grains from MakePacking's defaults (seed 1, phi 0.80 compressed to 100 N/m).
#ifndef FRINGE_IMAGING_SYNTHETIC_REFERENCE_SCENES_H_
#define FRINGE_IMAGING_SYNTHETIC_REFERENCE_SCENES_H_

#include <cstdint>

#include "imaging/synthetic/scene.h"

namespace fringe {

// The packing, made once per process.
const Scene& FullFramePacking();

// The same scene with the rig's optics: blur 1 px, then Gaussian noise sigma 0.02 (seeded).
Scene FullFrameWithRigEffects(uint64_t noise_seed);

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_REFERENCE_SCENES_H_
