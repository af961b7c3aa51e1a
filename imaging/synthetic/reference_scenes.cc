#include "imaging/synthetic/reference_scenes.h"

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

}  // namespace fringe
