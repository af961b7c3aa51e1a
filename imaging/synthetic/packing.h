// Random bidisperse packings of frictionless soft disks in a rectangular cell: the scenes behind
// `fringe synth packing`. Grains are placed at random (overlapping) in a cell centred in the image,
// then the energy of harmonic disk-disk and disk-wall repulsion is minimised with FIRE (Bitzek et
// al., PRL 97, 170201, 2006, with the FIRE 2.0 refinements of Guenole et al. 2020). A contact of
// overlap delta carries the normal force F = k delta (k in N/m, delta in m). The grain pressure is
// that of docs/physics.md ("Grain pressure, energy and G²"), P = sum F_n / (2 pi R); it does not
// depend on px_per_mm, since P = k sum(delta_px) / (2 pi R_px).
//
// Frictionless disks jam only above phi_J ~ 0.84 (a little less in a small walled cell). Protocol
// kCompress therefore closes the walls (an affine shrink of cell and positions about the cell
// centre, relaxing at each stage) until the mean pressure reaches the target; it never opens
// them, so a packing already above the target at the requested phi is kept as it is (and
// report.target_pressure_reached is false: lower phi). kFixed keeps the requested phi and reports
// whatever forces result (none if the packing is not jammed).
//
// The pressure of a grain is averaged over force-bearing grains (>= 2 contacts). A relaxed state
// whose overlaps are all below ~1e-9 of a radius counts as unjammed and carries no contacts.
#ifndef FRINGE_IMAGING_SYNTHETIC_PACKING_H_
#define FRINGE_IMAGING_SYNTHETIC_PACKING_H_

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "imaging/synthetic/scene.h"

namespace fringe {

enum class PackingProtocol {
  kCompress,  // relax at phi, then close the walls until the mean pressure reaches the target
  kFixed,     // relax at the requested phi; forces are whatever results
};
std::string ToString(PackingProtocol protocol);                      // "compress", "fixed"
PackingProtocol PackingProtocolFromString(const std::string& name);  // throws invalid_argument

// Reported after every relaxation stage (the first at the requested phi, then each compression).
struct PackingProgress {
  int stage = 0;                       // 0 = relaxation at the requested phi
  double phi = 0.0;                    // packing fraction of this stage
  double mean_pressure_N_per_m = 0.0;  // over force-bearing grains after relaxing
  long long fire_iterations = 0;       // FIRE iterations of this stage
  bool converged = false;              // this stage's FIRE met the force tolerance
};

struct PackingOptions {
  int grains = 1000;       // number of grains, 1..1000000
  double phi = 0.80;       // requested packing fraction (grain area / cell area), (0, 0.95]
  std::uint64_t seed = 1;  // seed of the std::mt19937_64 behind sizes, positions and theta
  int width_px = 5184;     // image width, px, 1..65535
  int height_px = 3456;    // image height, px, 1..65535
  double px_per_mm = 9.4;  // camera scale, px/mm, > 0
  double small_diameter_mm = 12.7;  // diameter of the small grains, mm, > 0
  double diameter_ratio = 1.25;     // large / small diameter, [1, 10]
  double small_per_large = 3.3;  // small:large number ratio, [0, 1000]; large = round(N / (1 + r))
  double pressure_N_per_m = 100.0;   // target mean grain pressure, N/m: 0 (none) or [1e-6, 0.1] x k
  double pressure_tolerance = 0.01;  // kCompress: accepted relative pressure error, (0, 0.5]
  double stiffness_N_per_m = 2.5e4;  // contact stiffness k (F = k overlap), N/m, > 0
  PackingProtocol protocol = PackingProtocol::kCompress;  // see PackingProtocol
  double force_tolerance = 1e-10;      // FIRE stops when every |net force| < this x mean contact
                                       // force (or at the round-off floor), (0, 1e-2]
  long long max_iterations = 2000000;  // FIRE iterations per relaxation stage, >= 1
  int max_compression_stages = 60;     // kCompress: relaxations in the pressure search, >= 1
  std::function<void(const PackingProgress&)> progress;  // optional, called after each stage

  // Throws std::invalid_argument "PackingOptions.<field> = <value>: must be ..." naming the first
  // violated bound, including the one that the cell for `phi` fit in the image (2% margin a side).
  void Check() const;
};

nlohmann::json PackingOptionsToJson(const PackingOptions& options);  // all fields but progress
// Strict: an unknown key or a wrong type throws std::runtime_error naming `source` and the JSON
// path (util/json_reader.h).
// Missing keys keep their defaults. Does not call Check().
PackingOptions PackingOptionsFromJson(const nlohmann::json& json, const std::string& source);

struct PackingReport {
  int small_grains = 0;
  int large_grains = 0;
  double small_radius_px = 0.0;
  double large_radius_px = 0.0;
  double phi_requested = 0.0;
  double phi_final = 0.0;              // after compression (equal to phi_requested for kFixed)
  Cell cell;                           // final walls, px
  double mean_pressure_N_per_m = 0.0;  // mean over force-bearing grains (>= 2 contacts); 0 if none
  double max_pressure_N_per_m = 0.0;
  double mean_contact_force_N = 0.0;    // over all reported contacts (a pair counts once)
  int contacts = 0;                     // grain-grain pairs plus wall contacts
  double mean_coordination = 0.0;       // Z: mean contacts (walls included) of force-bearing grains
  int rattlers = 0;                     // grains with < 2 contacts
  double max_imbalance_relative = 0.0;  // max over grains with contacts of |sum f| / sum |f|
  double max_imbalance_N = 0.0;         // max over grains of |sum f|, N
  double max_overlap_fraction = 0.0;    // max overlap / smaller radius over grain pairs
  long long fire_iterations = 0;        // all stages
  int stages = 0;                       // relaxations run
  bool converged = false;               // every stage's FIRE met the force tolerance
  bool target_pressure_reached = false;  // |P - target| <= pressure_tolerance x target, or
                                         // target 0 (evaluated for kFixed too)
};

nlohmann::json PackingReportToJson(const PackingReport& report);

struct PackingResult {
  Scene scene;  // image geometry, default material, the cell, grains 0..N-1, default image specs
  PackingReport report;
};

// Deterministic: the same options give the identical scene. Throws std::invalid_argument from
// options.Check(). Non-convergence is reported (report.converged), not thrown.
PackingResult MakePacking(const PackingOptions& options);

// Re-relaxing an existing configuration (the steps of a shear sequence): the same harmonic
// disks, walls and FIRE minimiser as MakePacking, in the scene's own cell.
struct RelaxOptions {
  double stiffness_N_per_m = 2.5e4;    // contact stiffness k (F = k overlap), N/m, > 0
  double force_tolerance = 1e-10;      // as PackingOptions::force_tolerance, (0, 1e-2]
  long long max_iterations = 2000000;  // FIRE iterations, >= 1

  // Throws std::invalid_argument "RelaxOptions.<field> = <value>: must be ...".
  void Check() const;
};

// Minimises the energy of the scene's grains (from their current centres) inside scene->cell,
// which stays where it is, then stores the relaxed centres and replaces every grain's contacts
// with the relaxed network, exactly as MakePacking does (frictionless: normal forces only; grain
// ids, radii, theta and everything else in the scene are kept). The report's contact, pressure,
// balance and FIRE fields describe the result; phi_requested = phi_final = grain area / cell
// area, stages = 1; target_pressure_reached is false (there is no target). Throws
// std::invalid_argument for a scene without a cell or grains, or from options.Check().
PackingReport RelaxScene(const RelaxOptions& options, Scene* scene);

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_PACKING_H_
