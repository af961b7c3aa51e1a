// fringe synth scene --from-dem DIR --step K --out scene.json: one snapshot of a DEM run
// (fringe import dem) as a scene with its contact forces (studies/dem_scene.h), for `fringe synth
// render`.
#include <cstdio>
#include <string>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "imaging/synthetic/scene.h"
#include "studies/dem_scene.h"

namespace fringe {

int RunSynthScene(int argc, char** argv) {
  CLI::App app(
      "Write one step of a DEM run imported by fringe import dem as a scene (fringe.scene/1): "
      "its grains, orientations and contact forces, for fringe synth render.",
      argv[0]);
  std::string dir, out;
  DemSceneOptions o;
  app.add_option("--from-dem", dir, "folder written by fringe import dem")->required();
  app.add_option("--step", o.step, "the step (snapshot) to draw")->capture_default_str();
  app.add_option("--px-per-mm", o.px_per_mm, "camera scale of the render, px/mm")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--force-scale", o.force_scale,
                 "factor on every contact force (more or fewer fringes)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--fringe-value", o.fringe_value_N_per_m, "material f_sigma, N/m")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--thickness", o.thickness_mm, "disk thickness, mm")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--margin", o.margin_mm, "margin around the box, mm (default: largest radius)");
  app.add_option("--out", out, "the scene")->required();
  return RunCommand(app, argc, argv, [&] {
    const DemSceneResult r = SceneFromDemStep(dir, o);
    SaveScene(r.scene, out);
    std::printf("scene      %zu grains, %d contacts (step %d), %d x %d px at %.4g px/mm\n",
                r.scene.grains.size(), r.contacts, o.step, r.scene.image.width,
                r.scene.image.height, o.px_per_mm);
    std::printf(
        "balance    worst |sum f| / sum |f| %.3g, |sum F_t| / sum |f| %.3g "
        "(force_balance_tolerance %.3g)\n",
        r.worst_force_imbalance, r.worst_torque_imbalance, r.scene.force_balance_tolerance);
    std::printf("wrote      %s\n", out.c_str());
  });
}

}  // namespace fringe
