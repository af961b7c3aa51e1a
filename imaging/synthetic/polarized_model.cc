#include "imaging/synthetic/polarized_model.h"

#include "imaging/synthetic/effects.h"

namespace fringe {

PolarizedModel MakePolarizedModel(const Scene& scene) {
  const PolarizedImageSpec& spec = *scene.polarized;
  PolarizedModel m;
  m.bright = spec.field == Field::kBright;
  m.i0 = spec.light_level;
  m.background = spec.background_level >= 0 ? spec.background_level : m.Unloaded();
  for (const Effect& e : scene.effects) {
    if (e.type != EffectType::kWhiteLight) continue;
    const Spectrum s = WhiteLightSpectrum(e, spec.wavelength_nm);
    m.scales.clear();
    m.weights = s.weights;
    m.max_scale = 0.0;
    for (double lambda : s.wavelengths_nm) {
      m.scales.push_back(spec.wavelength_nm / lambda);
      m.max_scale = std::max(m.max_scale, m.scales.back());
    }
  }
  return m;
}

}  // namespace fringe
