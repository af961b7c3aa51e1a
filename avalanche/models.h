// Models with exact answers (docs/physics.md, "Models with exact answers"), seeded, for the tests
// and the benchmark.
#ifndef FRINGE_AVALANCHE_MODELS_H_
#define FRINGE_AVALANCHE_MODELS_H_

#include <cstdint>
#include <random>
#include <vector>

#include "util/numeric_table.h"

namespace fringe {

// Galton–Watson branching with Poisson(μ) offspring from one ancestor: the generation sizes
// Z_0 = 1, Z_1, ..., up to extinction (Z_{t+1} ~ Poisson(μ Z_t), exactly the sum of Z_t
// Poisson(μ) draws). The total Σ Z_t is Borel(μ). Throws std::runtime_error past
// `max_generations` (a guard; μ <= 1 dies out with probability 1).
std::vector<int64_t> BranchingGenerations(double mu,
                                          std::mt19937_64& rng,
                                          int64_t max_generations = 100000000);

// n Borel(μ) sizes (total progeny of independent trees), seeded.
std::vector<double> BorelSizes(double mu, int n, uint64_t seed);

// The signal of trees in a row, each tree's generations as consecutive samples of P, trees
// separated by `gap` zeros (gap >= 1), starting and ending with zeros; strain steps of
// `strain_step`. At threshold 0 each tree is one avalanche whose trapezoid area is
// strain_step · Σ Z_t exactly. `sizes` gets each tree's Σ Z_t.
struct BranchingSignal {
  std::vector<double> strain;
  std::vector<double> power;
  std::vector<double> energy;  // E_0 − cumulative release, so that −ΔE/Δγ = power
  std::vector<int64_t> sizes;
};
BranchingSignal MakeBranchingSignal(double mu,
                                    int trees,
                                    int gap,
                                    double strain_step,
                                    uint64_t seed,
                                    int64_t max_tree_size = 1000000);

// ABBM (mean-field depinning) velocity in dimensionless units, dv = (c − v) dt + √(2v) dW,
// advanced by the exact transition N ~ Poisson(v e^−dt / (1 − e^−dt)),
// v' = (1 − e^−dt) Gamma(c + N, 1). Returns `steps` + 1 samples from v(0) = v0.
std::vector<double> AbbmVelocity(double c, double dt, int64_t steps, double v0, uint64_t seed);

// A synthetic run in the table contract (tracks.csv, contacts.csv, steps.csv), for the benchmark
// and the command's tests: grains on a square lattice (spacing 15 mm) under cyclic pure shear,
// with contacts to the lattice neighbours (each missing at a step with probability 0.1). At each
// step a Poisson number of events picks a random grain and the `N` lattice grains nearest it
// (N from a discrete power law), which rotate, move non-affinely, lose energy and pressure past
// the paper's thresholds, each criterion with its own probability; an event goes on at the next
// step with probability `continue_probability`. Other grains fluctuate below the thresholds.
// G⁴ builds up slowly (so global avalanches are the steps where events release more).
struct SyntheticRunOptions {
  int steps = 8000;                   // shear steps (all in tracks.csv)
  int grains_x = 40;                  // lattice columns
  int grains_y = 25;                  // lattice rows
  int half_cycle_steps = 80;          // steps between reversals
  double strain_step = 0.0025;        // |Δγ| per step
  double events_per_step = 1.5;       // mean events started per step
  double event_size_exponent = 2.2;   // N ~ N^−a, a > 1
  int max_event_grains = 300;         // cap on N
  double continue_probability = 0.3;  // an event goes on at the next step
  double px_per_mm = 9.4;             // x, y in px = x_mm · px_per_mm
  uint64_t seed = 1;
};
struct SyntheticRun {
  Table tracks{"tracks.csv"};
  Table contacts{"contacts.csv"};
  Table steps{"steps.csv"};
};
SyntheticRun MakeSyntheticRun(const SyntheticRunOptions& options);

}  // namespace fringe

#endif  // FRINGE_AVALANCHE_MODELS_H_
