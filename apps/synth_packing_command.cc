// fringe synth packing --grains N --phi F --out scene.json: a relaxed random bidisperse packing
// (imaging/synthetic/packing.h), written as a scene, with the options and report beside it.
#include <chrono>
#include <cstdio>
#include <string>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/scene.h"
#include "util/atomic_file.h"

namespace fringe {
namespace {

// scene.json -> scene.packing.json: the options used and the report, next to the scene.
std::string SidecarPath(const std::string& scene_path) {
  const std::string suffix = ".json";
  const bool has_suffix =
      scene_path.size() > suffix.size() &&
      scene_path.compare(scene_path.size() - suffix.size(), suffix.size(), suffix) == 0;
  const std::string stem =
      has_suffix ? scene_path.substr(0, scene_path.size() - suffix.size()) : scene_path;
  return stem + ".packing.json";
}

}  // namespace

int RunSynthPacking(int argc, char** argv) {
  CLI::App app(
      "Make a random bidisperse packing of frictionless soft disks, relaxed with FIRE in a "
      "walled cell centred in the image, and write it as a scene (with its options and report "
      "in <out>.packing.json).",
      argv[0]);
  PackingOptions options;
  std::string out, protocol = ToString(options.protocol);
  app.add_option("--grains", options.grains, "number of grains")
      ->required()
      ->check(CLI::PositiveNumber);
  app.add_option("--phi", options.phi,
                 "requested packing fraction, grain area / cell area, (0, 0.95]; compress "
                 "raises it until the target pressure")
      ->required()
      ->check(CLI::PositiveNumber & CLI::Range(0.0, 0.95));
  app.add_option("--seed", options.seed, "random seed (sizes, positions, orientations)")
      ->capture_default_str();
  app.add_option("--width", options.width_px, "image width, px")
      ->capture_default_str()
      ->check(CLI::Range(1, 65535));
  app.add_option("--height", options.height_px, "image height, px")
      ->capture_default_str()
      ->check(CLI::Range(1, 65535));
  app.add_option("--px-per-mm", options.px_per_mm, "camera scale, px/mm")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--pressure", options.pressure_N_per_m,
                 "compress: target mean grain pressure, N/m (0 = no compression)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_option("--protocol", protocol,
                 "compress: close the walls to the target pressure; fixed: keep phi")
      ->capture_default_str()
      ->check(CLI::IsMember({"compress", "fixed"}));
  app.add_option("--stiffness", options.stiffness_N_per_m,
                 "contact stiffness k, N/m (F = k overlap)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--out", out, "scene JSON to write (atomically)")->required();

  return RunCommand(app, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    options.protocol = PackingProtocolFromString(protocol);
    options.Check();
    const PackingResult result = MakePacking(options);
    const PackingReport& r = result.report;
    SaveScene(result.scene, out);
    const std::string sidecar = SidecarPath(out);
    const nlohmann::json record = {{"options", PackingOptionsToJson(options)},
                                   {"report", PackingReportToJson(r)}};
    WriteFileAtomic(sidecar, record.dump(1) + "\n");
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    const int bearing = options.grains - r.rattlers;
    std::printf(
        "grains     %d: %d small (r %.4g px), %d large (r %.4g px) on %d x %d px at "
        "%.4g px/mm\n",
        options.grains, r.small_grains, r.small_radius_px, r.large_grains, r.large_radius_px,
        options.width_px, options.height_px, options.px_per_mm);
    std::printf("phi        %.4f requested, %.4f final (%s", r.phi_requested, r.phi_final,
                protocol.c_str());
    if (options.pressure_N_per_m > 0.0 && options.protocol == PackingProtocol::kCompress) {
      std::printf(" to %.4g N/m: %s)\n", options.pressure_N_per_m,
                  r.target_pressure_reached ? "reached" : "NOT reached");
    } else {
      std::printf(")\n");
    }
    std::printf("pressure   mean %.4g N/m, max %.4g N/m over %d force-bearing grains\n",
                r.mean_pressure_N_per_m, r.max_pressure_N_per_m, bearing);
    std::printf("contacts   %d (mean force %.4g N), Z = %.3f, %d rattlers (< 2 contacts)\n",
                r.contacts, r.mean_contact_force_N, r.mean_coordination, r.rattlers);
    std::printf(
        "balance    largest imbalance %.2g relative, %.2g N; overlaps <= %.2f%% of a "
        "radius\n",
        r.max_imbalance_relative, r.max_imbalance_N, 100.0 * r.max_overlap_fraction);
    std::printf("fire       %lld iterations in %d stage%s, %s\n", r.fire_iterations, r.stages,
                r.stages == 1 ? "" : "s", r.converged ? "converged" : "NOT converged");
    std::printf("wrote      %s, %s\n", out.c_str(), sidecar.c_str());
    std::printf("time       %.3f s\n", seconds);
  });
}

}  // namespace fringe
