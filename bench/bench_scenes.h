// The scenes every benchmark measures on: the rig's full frame, 5184 x 3456 px at 9.4 px/mm,
// 1000 grains from MakePacking's defaults (seed 1, phi 0.80 compressed to 100 N/m).
#ifndef FRINGE_BENCH_BENCH_SCENES_H_
#define FRINGE_BENCH_BENCH_SCENES_H_

#include <cstdint>

#include "apps/accuracy_baselines.h"
#include "imaging/synthetic/scene.h"

namespace fringe {

// The packing, made once per process.
const Scene& FullFramePacking();

// The same scene with the rig's optics: blur 1 px, then Gaussian noise sigma 0.02 (seeded).
Scene FullFrameWithRigEffects(uint64_t noise_seed);

// cv::HoughCircles as tuned by fringe bench accuracy on the small scene (the best of its grid,
// README "Accuracy and speed"): the baseline every full-frame Hough benchmark runs.
HoughCirclesSettings TunedHoughCircles();

}  // namespace fringe

#endif  // FRINGE_BENCH_BENCH_SCENES_H_
