#include "bench/bench_scenes.h"

#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/packing.h"

namespace fringe {

const Scene& FullFramePacking() {
  static const Scene scene = [] {
    PackingOptions options;
    options.seed = 1;
    return MakePacking(options).scene;
  }();
  return scene;
}

Scene FullFrameWithRigEffects(uint64_t noise_seed) {
  Scene scene = FullFramePacking();
  scene.effects = BlurThenNoise(1.0, 0.02, noise_seed);
  return scene;
}

HoughCirclesSettings TunedHoughCircles() {
  HoughCirclesSettings s;
  s.dp = 1.0;
  s.min_dist_px = 59.69;
  s.param1 = 50.0;
  s.param2 = 15.0;
  s.min_radius_px = 53;
  s.max_radius_px = 83;
  s.blur_sigma_px = 2.0;
  return s;
}

}  // namespace fringe
