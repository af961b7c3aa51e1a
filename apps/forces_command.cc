// fringe forces --polarized IMG --scene guess.json --out fitted.json: contact forces fitted to
// the fringes, grain by grain (pipeline/forces_run.h, forces/contact_forces.h, docs/forces.md).
#include <cstdio>
#include <string>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "pipeline/forces_run.h"

namespace fringe {

int RunForces(int argc, char** argv) {
  CLI::App app(
      "Fit every contact force of a scene's grains to a polarized image: the renderer run "
      "backwards. Writes the scene with the fitted forces (fringe synth render redraws it), its "
      "per-grain figures beside it (OUT.fit.json) and optionally a CSV.",
      argv[0]);
  ForcesRunOptions o;
  std::string walls_mode = "packing";
  app.add_option("--polarized", o.polarized, "polarized image (file or file:channel)")->required();
  app.add_option("--scene", o.scene,
                 "guess: a fringe.scene/1 with grains, radii and contact angles (forces ignored) "
                 "and the polarized image's description and effects; with --grains, only its "
                 "optics (image scale, material, polarized image, effects) are used");
  app.add_option("--grains", o.grains,
                 "guess from a detected step: grains.json (fringe detect); contacts from the "
                 "tracking rule, confirmed on the polarized image's G2 (docs/tracking.md)");
  app.add_option("--contacts", o.contacts,
                 "with --grains: contacts.csv (grain_a, grain_b, wall, confirmed; the grains' "
                 "ids) instead of the rule");
  app.add_flag("--confirmed-only", o.confirmed_only,
               "with --grains and the rule: only the contacts G2 confirms (default: every "
               "candidate, the fit decides; G2 misses the strongest contacts, whose fringes the "
               "camera does not resolve)");
  app.add_option("--step", o.step, "with --contacts: the step of contacts.csv to use");
  app.add_option("--walls", walls_mode,
                 "with --grains: packing (walls at the packing's extremes) or none")
      ->check(CLI::IsMember({"packing", "none"}));
  app.add_option("--px-per-mm", o.px_per_mm,
                 "with --grains: image scale (default: the grains.json's, else the --scene's)")
      ->check(CLI::PositiveNumber);
  app.add_option("--out", o.out, "fitted scene JSON")->required();
  app.add_option("--config", o.config, "JSON with a \"forces\" object (ForceFitOptions)");
  app.add_option("--csv", o.csv, "per-contact table");
  app.add_option("--overlay", o.overlay,
                 "PNG: the measured image, the fitted scene redrawn (noise-free, each grain with "
                 "its fitted gain and offset) and their difference (x4, mid-gray = 0), side by "
                 "side");
  app.add_option("--threads", o.threads, "grains fitted in parallel (default: the config's, 1)");

  return RunCommand(app, argc, argv, [&] {
    o.walls_from_packing = walls_mode == "packing";
    const ForcesRunSummary s = FitForcesFromFiles(o);
    std::printf("forces     %d grains, %d contacts fitted, %d grains flagged\n", s.grains,
                s.contacts, s.flagged);
    if (s.network) {
      std::printf(
          "network    %d contacts seen from both sides (disagreement %.3g before, 0 after), %d "
          "one-sided; imbalance %.2g -> %.2g\n",
          s.network->pairs, s.network->disagreement_before, s.network->one_sided,
          s.network->imbalance_before, s.network->imbalance_after);
    }
    std::printf("wrote      %s, %s.fit.json%s%s%s%s\n", o.out.c_str(), o.out.c_str(),
                o.csv.empty() ? "" : ", ", o.csv.c_str(), o.overlay.empty() ? "" : ", ",
                o.overlay.c_str());
    std::printf("time       %.3f s (%.4f s a grain, %d thread(s))\n", s.seconds,
                s.grains == 0 ? 0.0 : s.seconds / s.grains, s.threads);
  });
}

}  // namespace fringe
