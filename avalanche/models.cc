#include "avalanche/models.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace fringe {

std::vector<int64_t> BranchingGenerations(double mu,
                                          std::mt19937_64& rng,
                                          int64_t max_generations) {
  if (!(mu >= 0.0)) throw std::invalid_argument("BranchingGenerations: mu must be >= 0");
  std::vector<int64_t> z = {1};
  while (true) {
    const double mean = mu * static_cast<double>(z.back());
    if (mean <= 0.0) break;
    std::poisson_distribution<int64_t> offspring(mean);
    const int64_t next = offspring(rng);
    if (next == 0) break;
    z.push_back(next);
    if (static_cast<int64_t>(z.size()) > max_generations) {
      throw std::runtime_error("BranchingGenerations: more than " +
                               std::to_string(max_generations) + " generations");
    }
  }
  return z;
}

std::vector<double> BorelSizes(double mu, int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<double> sizes(n);
  for (int i = 0; i < n; ++i) {
    int64_t total = 0;
    for (int64_t g : BranchingGenerations(mu, rng)) total += g;
    sizes[i] = static_cast<double>(total);
  }
  return sizes;
}

BranchingSignal MakeBranchingSignal(
    double mu, int trees, int gap, double strain_step, uint64_t seed, int64_t max_tree_size) {
  if (gap < 1) throw std::invalid_argument("MakeBranchingSignal: gap must be >= 1");
  std::mt19937_64 rng(seed);
  BranchingSignal s;
  auto push = [&](double p) {
    const double g = s.strain.empty() ? 0.0 : s.strain.back() + strain_step;
    const double e = s.energy.empty() ? 1e9 : s.energy.back() - p * strain_step;
    s.strain.push_back(g);
    s.power.push_back(p);
    s.energy.push_back(e);
  };
  for (int i = 0; i < gap; ++i) push(0.0);
  while (static_cast<int>(s.sizes.size()) < trees) {
    const std::vector<int64_t> z = BranchingGenerations(mu, rng);
    int64_t total = 0;
    for (int64_t g : z) total += g;
    if (total > max_tree_size) continue;  // keeps the signal short; the tests know
    for (int64_t g : z) push(static_cast<double>(g));
    for (int i = 0; i < gap; ++i) push(0.0);
    s.sizes.push_back(total);
  }
  return s;
}

std::vector<double> AbbmVelocity(double c, double dt, int64_t steps, double v0, uint64_t seed) {
  if (!(c > 0.0) || !(dt > 0.0) || !(v0 >= 0.0)) {
    throw std::invalid_argument("AbbmVelocity: c, dt must be > 0 and v0 >= 0");
  }
  std::mt19937_64 rng(seed);
  const double decay = std::exp(-dt), scale = -std::expm1(-dt);
  std::vector<double> v(static_cast<size_t>(steps) + 1);
  v[0] = v0;
  for (int64_t i = 0; i < steps; ++i) {
    const double mean = v[i] * decay / scale;
    int64_t n = 0;
    if (mean > 0.0) {
      std::poisson_distribution<int64_t> poisson(mean);
      n = poisson(rng);
    }
    std::gamma_distribution<double> gamma(c + static_cast<double>(n), 1.0);
    v[i + 1] = scale * gamma(rng);
  }
  return v;
}

}  // namespace fringe

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The run's random numbers: one engine and its distributions, drawn in the order the run needs.
struct RunRandom {
  explicit RunRandom(const SyntheticRunOptions& o) : rng(o.seed), events(o.events_per_step) {}
  double Uniform() { return uniform(rng); }
  double U(double a, double b) { return a + (b - a) * uniform(rng); }
  double Normal() { return normal(rng); }

  std::mt19937_64 rng;
  std::uniform_real_distribution<double> uniform{0.0, 1.0};
  std::normal_distribution<double> normal{0.0, 1.0};
  std::poisson_distribution<int> events;
};

// The square lattice of grains, row-major, kSpacingMm apart.
struct Lattice {
  int nx = 0, ny = 0, n = 0;
  std::vector<double> x0, y0;  // rest positions, mm
};

Lattice MakeLattice(int nx, int ny) {
  constexpr double kSpacingMm = 15.0;
  Lattice l;
  l.nx = nx;
  l.ny = ny;
  l.n = nx * ny;
  l.x0.resize(l.n);
  l.y0.resize(l.n);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      l.x0[j * nx + i] = kSpacingMm * (i + 1);
      l.y0[j * nx + i] = kSpacingMm * (j + 1);
    }
  }
  return l;
}

// A cluster of `size` lattice neighbours about `centre`, grown from a random frontier grain.
std::vector<int> Cluster(const Lattice& l, int centre, int size, RunRandom& random) {
  const int nx = l.nx, ny = l.ny, n = l.n;
  std::vector<int> out;
  std::vector<char> seen(n, 0);
  std::vector<int> frontier = {centre};
  seen[centre] = 1;
  while (!frontier.empty() && static_cast<int>(out.size()) < size) {
    const size_t pick = static_cast<size_t>(random.Uniform() * frontier.size()) % frontier.size();
    const int g = frontier[pick];
    frontier.erase(frontier.begin() + static_cast<long>(pick));
    out.push_back(g);
    const int i = g % nx, j = g / nx;
    const int nb[4][2] = {{i - 1, j}, {i + 1, j}, {i, j - 1}, {i, j + 1}};
    for (const auto& q : nb) {
      if (q[0] < 0 || q[1] < 0 || q[0] >= nx || q[1] >= ny) continue;
      const int h = q[1] * nx + q[0];
      if (!seen[h]) {
        seen[h] = 1;
        frontier.push_back(h);
      }
    }
  }
  return out;
}

struct Event {
  int centre, size;
  bool rotation, displacement, energy_drop, pressure_drop, energy_rise, pressure_rise;
};

// The run from step to step: the shear, the events going on, and each grain's state.
struct RunState {
  double strain = 0.0, accumulated = 0.0;
  int direction = 1, previous_direction = 1;
  std::vector<Event> live;
  std::vector<double> g4, g2, theta, na_x, na_y;  // na: non-affine displacement, mm
  // Per grain: touched this step by an event with rotation, displacement, energy drop, ...
  std::vector<char> rot, disp, edrop, pdrop, erise, prise;
};

// The columns of the tables, filled step by step.
struct RunColumns {
  std::vector<double> c_step, c_id, c_x, c_y, c_xmm, c_ymm, c_dxa, c_dya, c_dth, c_dna, c_g4, c_dg4,
      c_dg2;
  std::vector<double> k_step, k_a, k_b;
  std::vector<double> s_step, s_strain, s_acc, s_dir, s_rev, s_z;
};

// Events of this step: those going on (each with continue_probability), then new ones, of a
// power-law size.
void StepEvents(const SyntheticRunOptions& o, int step, int n, RunRandom& random, RunState* s) {
  std::vector<Event> now;
  for (const Event& e : s->live) {
    if (random.Uniform() < o.continue_probability) now.push_back(e);
  }
  const int fresh = step > 0 ? random.events(random.rng) : 0;
  for (int k = 0; k < fresh; ++k) {
    Event e;
    e.centre = static_cast<int>(random.Uniform() * n) % n;
    const double size =
        std::floor(std::pow(1.0 - random.Uniform(), -1.0 / (o.event_size_exponent - 1)));
    e.size = static_cast<int>(std::min<double>(size, o.max_event_grains));
    e.rotation = random.Uniform() < 0.8;
    e.displacement = random.Uniform() < 0.7;
    e.energy_drop = random.Uniform() < 0.6;
    e.pressure_drop = e.energy_drop && random.Uniform() < 0.8;
    e.energy_rise = !e.energy_drop && random.Uniform() < 0.5;
    e.pressure_rise = e.energy_rise && random.Uniform() < 0.8;
    now.push_back(e);
  }
  s->live = now;
}

// Each grain's flags: what the clusters of this step's events do to it.
void MarkEventGrains(const Lattice& l, RunRandom& random, RunState* s) {
  std::fill(s->rot.begin(), s->rot.end(), 0);
  std::fill(s->disp.begin(), s->disp.end(), 0);
  std::fill(s->edrop.begin(), s->edrop.end(), 0);
  std::fill(s->pdrop.begin(), s->pdrop.end(), 0);
  std::fill(s->erise.begin(), s->erise.end(), 0);
  std::fill(s->prise.begin(), s->prise.end(), 0);
  for (const Event& e : s->live) {
    for (int g : Cluster(l, e.centre, e.size, random)) {
      s->rot[g] |= e.rotation;
      s->disp[g] |= e.displacement;
      s->edrop[g] |= e.energy_drop;
      s->pdrop[g] |= e.pressure_drop;
      s->erise[g] |= e.energy_rise;
      s->prise[g] |= e.pressure_rise;
    }
  }
}

// The track rows of a step: after the first, each grain's rotation, non-affine jump and changes
// of G^4 and G^2 (large where an event touches it, small noise elsewhere), and its affine
// displacement.
void GrainRows(const SyntheticRunOptions& o,
               const Lattice& l,
               int step,
               RunRandom& random,
               RunState* s,
               RunColumns* out) {
  constexpr double kDeg = kPi / 180.0;
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  const double d_strain = step > 0 ? s->direction * o.strain_step : 0.0;
  for (int g = 0; g < l.n; ++g) {
    double dth = kNaN, dna = kNaN, dg4 = kNaN, dg2 = kNaN, dxa = kNaN, dya = kNaN;
    if (step > 0) {
      dth = (s->rot[g] ? random.U(8.5, 30.0) : std::fabs(1.5 * random.Normal())) * kDeg;
      dth = std::min(dth, 0.5 * kPi);
      double jump = s->disp[g] ? random.U(1.3, 5.0) : std::fabs(0.25 * random.Normal());
      jump = std::min(jump, s->disp[g] ? 5.0 : 1.1);
      const double angle = random.U(0, 2 * kPi);
      s->na_x[g] += jump * std::cos(angle);
      s->na_y[g] += jump * std::sin(angle);
      dna = jump;
      const double old4 = s->g4[g], old2 = s->g2[g];
      double change4 = 0.3 + 3.0 * random.Normal();
      change4 = std::clamp(change4, -50.0, 50.0);
      if (s->edrop[g]) change4 = -random.U(61, 400);
      if (s->erise[g]) change4 = random.U(61, 400);
      s->g4[g] = std::max(0.0, s->g4[g] + change4);
      double change2 = std::clamp(0.05 + 0.5 * random.Normal(), -2.5, 2.5);
      if (s->pdrop[g]) change2 = -random.U(3.1, 12);
      if (s->prise[g]) change2 = random.U(3.1, 12);
      s->g2[g] = std::max(0.0, s->g2[g] + change2);
      dg4 = s->g4[g] - old4;
      dg2 = s->g2[g] - old2;
      dxa = o.px_per_mm * l.x0[g] * 0.5 * d_strain;
      dya = -o.px_per_mm * l.y0[g] * 0.5 * d_strain;
    }
    const double xmm = l.x0[g] * (1 + 0.5 * s->strain) + s->na_x[g];
    const double ymm = l.y0[g] * (1 - 0.5 * s->strain) + s->na_y[g];
    out->c_step.push_back(step);
    out->c_id.push_back(g);
    out->c_x.push_back(xmm * o.px_per_mm);
    out->c_y.push_back(ymm * o.px_per_mm);
    out->c_xmm.push_back(xmm);
    out->c_ymm.push_back(ymm);
    out->c_dxa.push_back(dxa);
    out->c_dya.push_back(dya);
    out->c_dth.push_back(dth);
    out->c_dna.push_back(dna);
    out->c_g4.push_back(s->g4[g]);
    out->c_dg4.push_back(dg4);
    out->c_dg2.push_back(dg2);
  }
}

// Contacts: right and upper lattice neighbours, each present with probability 0.9. Returns the
// number of pairs.
int ContactRows(const Lattice& l, int step, RunRandom& random, RunColumns* out) {
  const int nx = l.nx, ny = l.ny;
  int pairs = 0;
  for (int g = 0; g < l.n; ++g) {
    const int i = g % nx, j = g / nx;
    for (int h : {i + 1 < nx ? g + 1 : -1, j + 1 < ny ? g + nx : -1}) {
      if (h < 0 || random.Uniform() >= 0.9) continue;
      out->k_step.push_back(step);
      out->k_a.push_back(g);
      out->k_b.push_back(h);
      ++pairs;
    }
  }
  return pairs;
}

SyntheticRun ToRun(RunColumns c) {
  SyntheticRun run;
  run.tracks.AddColumn("step", std::move(c.c_step));
  run.tracks.AddColumn("grain_id", std::move(c.c_id));
  run.tracks.AddColumn("x", std::move(c.c_x));
  run.tracks.AddColumn("y", std::move(c.c_y));
  run.tracks.AddColumn("x_mm", std::move(c.c_xmm));
  run.tracks.AddColumn("y_mm", std::move(c.c_ymm));
  run.tracks.AddColumn("g4", std::move(c.c_g4));
  run.tracks.AddColumn("dx_affine", std::move(c.c_dxa));
  run.tracks.AddColumn("dy_affine", std::move(c.c_dya));
  run.tracks.AddColumn("dna_mm", std::move(c.c_dna));
  run.tracks.AddColumn("dtheta", std::move(c.c_dth));
  run.tracks.AddColumn("dg2_sum", std::move(c.c_dg2));
  run.tracks.AddColumn("dg4", std::move(c.c_dg4));
  run.contacts.AddColumn("step", std::move(c.k_step));
  run.contacts.AddColumn("grain_a", std::move(c.k_a));
  run.contacts.AddColumn("grain_b", std::move(c.k_b));
  run.steps.AddColumn("step", std::move(c.s_step));
  run.steps.AddColumn("strain", std::move(c.s_strain));
  run.steps.AddColumn("strain_accumulated", std::move(c.s_acc));
  run.steps.AddColumn("direction", std::move(c.s_dir));
  run.steps.AddColumn("reversal", std::move(c.s_rev));
  run.steps.AddColumn("z", std::move(c.s_z));
  return run;
}

}  // namespace

SyntheticRun MakeSyntheticRun(const SyntheticRunOptions& o) {
  if (o.steps < 1 || o.grains_x < 1 || o.grains_y < 1 || o.half_cycle_steps < 1 ||
      !(o.event_size_exponent > 1.0) || o.max_event_grains < 1) {
    throw std::invalid_argument("MakeSyntheticRun: impossible options");
  }
  RunRandom random(o);
  // Lattice neighbours; grains ordered by BFS distance from each centre on demand.
  const Lattice lattice = MakeLattice(o.grains_x, o.grains_y);
  const int n = lattice.n;
  RunState s;
  s.g4.resize(n);
  s.g2.resize(n);
  s.theta.resize(n);
  s.na_x.assign(n, 0.0);
  s.na_y.assign(n, 0.0);
  for (int g = 0; g < n; ++g) {
    s.g4[g] = random.U(500, 1500);
    s.g2[g] = std::sqrt(s.g4[g]);
    s.theta[g] = random.U(0, kPi);
  }
  const size_t rows = static_cast<size_t>(o.steps) * n;
  RunColumns c;
  for (auto* v : {&c.c_step, &c.c_id, &c.c_x, &c.c_y, &c.c_xmm, &c.c_ymm, &c.c_dxa, &c.c_dya,
                  &c.c_dth, &c.c_dna, &c.c_g4, &c.c_dg4, &c.c_dg2}) {
    v->reserve(rows);
  }
  for (auto* v : {&s.rot, &s.disp, &s.edrop, &s.pdrop, &s.erise, &s.prise}) v->resize(n);
  for (int step = 0; step < o.steps; ++step) {
    if (step > 0) {
      s.direction = ((step - 1) / o.half_cycle_steps) % 2 == 0 ? 1 : -1;
      s.strain += s.direction * o.strain_step;
      s.accumulated += o.strain_step;
    }
    StepEvents(o, step, n, random, &s);
    MarkEventGrains(lattice, random, &s);
    GrainRows(o, lattice, step, random, &s, &c);
    const int pairs = ContactRows(lattice, step, random, &c);
    c.s_step.push_back(step);
    c.s_strain.push_back(s.strain);
    c.s_acc.push_back(s.accumulated);
    c.s_dir.push_back(s.direction);
    c.s_rev.push_back(step > 1 && s.direction != s.previous_direction ? 1 : 0);
    c.s_z.push_back(2.0 * pairs / n);
    s.previous_direction = s.direction;
  }
  return ToRun(std::move(c));
}

}  // namespace fringe
