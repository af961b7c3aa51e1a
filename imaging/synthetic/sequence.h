// Quasi-static pure shear of a relaxed packing: the sequences behind `fringe synth sequence`, for
// tracking tests and demos (docs/physics.md, "Shear, strain and displacements"). Each step moves
// the walls and the grains affinely about the cell centre by the strain step, then re-minimises
// with the packing's FIRE (imaging/synthetic/packing.h RelaxScene), so each step's scene carries
// its relaxed contacts and loads and `fringe synth render` can draw any step.
//
// Strain is the Hencky (logarithmic) strain of pure shear, gamma = ln(Lx / Lx0) = -ln(Ly / Ly0):
// the cell is Lx0 e^gamma by Ly0 e^-gamma, its area constant, and steps of +-strain_step add
// exactly, so the cell returns to its start at the end of each cycle. A cycle is one leg of
// amplitude / strain_step steps at direction +1 (x extends, y compresses: strain rises to
// +amplitude) and one leg back at direction -1 (strain returns to 0).
//
// Orientation rule (the bars of frictionless disks have no torque to follow, so a rule stands in
// for it): theta_new = theta + rotation_factor x omega + theta_noise_rad x N(0, 1), wrapped into
// [0, pi). omega is the local rotation of the grain's neighbourhood between the two relaxed
// states: with d_j the vector to neighbour j (centre distance < neighbour_factor (R_i + R_j))
// before the step and w_j the change of the neighbour's displacement relative to the grain's own,
// the least-squares gradient G = (sum w_j d_j^T)(sum d_j d_j^T)^-1 gives
// omega = (G_yx - G_xy) / 2 (zero for the affine part, which has no rotation; zero when fewer
// than two neighbours or all on a line). The noise is seeded (std::mt19937_64, Box-Muller).
#ifndef FRINGE_IMAGING_SYNTHETIC_SEQUENCE_H_
#define FRINGE_IMAGING_SYNTHETIC_SEQUENCE_H_

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "imaging/step_detector.h"
#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/scene.h"

namespace fringe {

// Reported after each step is relaxed.
struct SequenceProgress {
  int step = 0;                   // index of the step just made
  int steps = 0;                  // total number of steps, step 0 included
  double strain = 0.0;            // Hencky strain of that step
  long long fire_iterations = 0;  // FIRE iterations of that step
  bool converged = false;         // its FIRE met the force tolerance
};

struct SequenceOptions {
  int cycles = 1;                // shear cycles 0 -> +amplitude -> 0, 1..100000
  double amplitude = 0.05;       // strain amplitude, (0, 2]
  double strain_step = 0.0025;   // |strain change| per step, (0, amplitude]; must divide amplitude
  RelaxOptions relax;            // FIRE of every step (stiffness, tolerance, iterations)
  double rotation_factor = 0.5;  // theta += factor x local rotation omega, [0, 10]
  double theta_noise_rad = 0.0035;  // sigma of the seeded Gaussian theta noise per step, [0, 1]
  std::uint64_t seed = 1;           // seed of the theta noise
  double neighbour_factor = 1.2;    // neighbourhood: centre distance < factor (R_i + R_j), [1, 3]
  std::function<void(const SequenceProgress&)> progress;  // optional, called after each step

  // Throws std::invalid_argument "SequenceOptions.<field> = <value>: must be ..." (relax fields
  // through RelaxOptions::Check()).
  void Check() const;
  int StepsPerLeg() const;  // amplitude / strain_step, rounded
  int StepCount() const;    // 1 + 2 x cycles x StepsPerLeg()
};

nlohmann::json SequenceOptionsToJson(const SequenceOptions& options);  // all fields but progress
// Strict (util/json_reader.h): unknown keys and wrong types throw, naming `source` and the
// JSON path; missing keys keep their defaults. Does not call Check().
SequenceOptions SequenceOptionsFromJson(const nlohmann::json& json, const std::string& source);

struct SequenceStep {
  int index = 0;        // 0 = the initial packing, re-relaxed in its own cell
  double strain = 0.0;  // Hencky strain, [0, amplitude]
  int direction = 1;    // +1 or -1: the sign of the strain change that led to this step (+1 at 0)
  Scene scene;          // relaxed grains, contacts and cell of this step
  PackingReport relax;  // its relaxation
  double sum_p2 = 0.0;  // stored energy proxy: sum over grains of P^2, (N/m)^2 (docs/physics.md,
                        // "Grain pressure, energy and G²")
};

struct SequenceSummary {
  int steps = 0;
  long long fire_iterations = 0;
  bool converged = true;       // every step's FIRE met the force tolerance
  std::vector<double> sum_p2;  // per step
  std::vector<double> strain;  // per step
};

// Shears `initial` (a scene with a cell, e.g. from MakePacking) and calls `visit` with each step
// in order, step 0 first, so a caller can write steps without holding them all. Deterministic.
// Throws std::invalid_argument from options.Check() or for a scene without a cell or grains.
SequenceSummary MakeSequence(const Scene& initial,
                             const SequenceOptions& options,
                             const std::function<void(const SequenceStep&)>& visit);

// omega_i of the orientation rule for every grain, from `before` to `after` (the same grains in the
// same order), neighbourhoods taken in `before` with `neighbour_factor`. Radians, positive from +x
// towards +y.
std::vector<double> LocalRotation(const Scene& before, const Scene& after, double neighbour_factor);

// truth.json of a scene that was not rendered: MakeTruth (imaging/synthetic/truth.h) with no
// images, so per grain the centre, radius, theta, contacts, pressure_N_per_m, loaded and edge,
// and an empty "images" object.
nlohmann::json UnrenderedTruth(const Scene& scene);

// The scene's grains as a step table: id, centre, radius, size class (index of the grain's
// radius among the scene's distinct radii, smallest first), edge (cut by the image border),
// theta, pressure = the true P in N/m and energy = P^2. No G^2 (nothing was rendered).
std::vector<GrainRecord> TrueGrainRecords(const Scene& scene);

// grains.json ("fringe.grains/1") of TrueGrainRecords, its "images" naming `truth_file` as the
// source instead of images.
nlohmann::json TrueGrainsJson(const Scene& scene, const std::string& truth_file);

// Writes step_dir/scene.json, step_dir/truth.json (UnrenderedTruth) and step_dir/grains.json
// (TrueGrainsJson), each atomically, creating step_dir if needed.
void WriteSequenceStep(const SequenceStep& step, const std::string& step_dir);

// "step_00042".
std::string SequenceStepName(int index);

}  // namespace fringe

#endif  // FRINGE_IMAGING_SYNTHETIC_SEQUENCE_H_
