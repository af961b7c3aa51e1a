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

SyntheticRun MakeSyntheticRun(const SyntheticRunOptions& o) {
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  constexpr double kSpacingMm = 15.0;
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (o.steps < 1 || o.grains_x < 1 || o.grains_y < 1 || o.half_cycle_steps < 1 ||
      !(o.event_size_exponent > 1.0) || o.max_event_grains < 1) {
    throw std::invalid_argument("MakeSyntheticRun: impossible options");
  }
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::poisson_distribution<int> events(o.events_per_step);
  const int nx = o.grains_x, ny = o.grains_y, n = nx * ny;
  auto U = [&](double a, double b) { return a + (b - a) * uniform(rng); };

  // Lattice neighbours; grains ordered by BFS distance from each centre on demand.
  std::vector<double> x0(n), y0(n);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      x0[j * nx + i] = kSpacingMm * (i + 1);
      y0[j * nx + i] = kSpacingMm * (j + 1);
    }
  }
  auto cluster = [&](int centre, int size) {
    std::vector<int> out;
    std::vector<char> seen(n, 0);
    std::vector<int> frontier = {centre};
    seen[centre] = 1;
    while (!frontier.empty() && static_cast<int>(out.size()) < size) {
      const size_t pick = static_cast<size_t>(uniform(rng) * frontier.size()) % frontier.size();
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
  };

  struct Event {
    int centre, size;
    bool rotation, displacement, energy_drop, pressure_drop, energy_rise, pressure_rise;
  };
  std::vector<Event> live;
  std::vector<double> g4(n), g2(n), theta(n), na_x(n, 0.0), na_y(n, 0.0);
  for (int g = 0; g < n; ++g) {
    g4[g] = U(500, 1500);
    g2[g] = std::sqrt(g4[g]);
    theta[g] = U(0, 3.14159265358979323846);
  }
  const size_t rows = static_cast<size_t>(o.steps) * n;
  std::vector<double> c_step, c_id, c_x, c_y, c_xmm, c_ymm, c_dxa, c_dya, c_dth, c_dna, c_g4, c_dg4,
      c_dg2;
  for (auto* v : {&c_step, &c_id, &c_x, &c_y, &c_xmm, &c_ymm, &c_dxa, &c_dya, &c_dth, &c_dna, &c_g4,
                  &c_dg4, &c_dg2}) {
    v->reserve(rows);
  }
  std::vector<double> k_step, k_a, k_b;
  std::vector<double> s_step, s_strain, s_acc, s_dir, s_rev, s_z;
  double strain = 0.0, accumulated = 0.0;
  int direction = 1, previous_direction = 1;
  std::vector<char> rot(n), disp(n), edrop(n), pdrop(n), erise(n), prise(n);
  for (int step = 0; step < o.steps; ++step) {
    if (step > 0) {
      direction = ((step - 1) / o.half_cycle_steps) % 2 == 0 ? 1 : -1;
      strain += direction * o.strain_step;
      accumulated += o.strain_step;
    }
    const double d_strain = step > 0 ? direction * o.strain_step : 0.0;
    // Events of this step: those going on, then new ones.
    std::vector<Event> now;
    for (const Event& e : live) {
      if (uniform(rng) < o.continue_probability) now.push_back(e);
    }
    const int fresh = step > 0 ? events(rng) : 0;
    for (int k = 0; k < fresh; ++k) {
      Event e;
      e.centre = static_cast<int>(uniform(rng) * n) % n;
      const double s = std::floor(std::pow(1.0 - uniform(rng), -1.0 / (o.event_size_exponent - 1)));
      e.size = static_cast<int>(std::min<double>(s, o.max_event_grains));
      e.rotation = uniform(rng) < 0.8;
      e.displacement = uniform(rng) < 0.7;
      e.energy_drop = uniform(rng) < 0.6;
      e.pressure_drop = e.energy_drop && uniform(rng) < 0.8;
      e.energy_rise = !e.energy_drop && uniform(rng) < 0.5;
      e.pressure_rise = e.energy_rise && uniform(rng) < 0.8;
      now.push_back(e);
    }
    live = now;
    std::fill(rot.begin(), rot.end(), 0);
    std::fill(disp.begin(), disp.end(), 0);
    std::fill(edrop.begin(), edrop.end(), 0);
    std::fill(pdrop.begin(), pdrop.end(), 0);
    std::fill(erise.begin(), erise.end(), 0);
    std::fill(prise.begin(), prise.end(), 0);
    for (const Event& e : now) {
      for (int g : cluster(e.centre, e.size)) {
        rot[g] |= e.rotation;
        disp[g] |= e.displacement;
        edrop[g] |= e.energy_drop;
        pdrop[g] |= e.pressure_drop;
        erise[g] |= e.energy_rise;
        prise[g] |= e.pressure_rise;
      }
    }
    for (int g = 0; g < n; ++g) {
      double dth = kNaN, dna = kNaN, dg4 = kNaN, dg2 = kNaN, dxa = kNaN, dya = kNaN;
      if (step > 0) {
        dth = (rot[g] ? U(8.5, 30.0) : std::fabs(1.5 * normal(rng))) * kDeg;
        dth = std::min(dth, 0.5 * 3.14159265358979323846);
        double jump = disp[g] ? U(1.3, 5.0) : std::fabs(0.25 * normal(rng));
        jump = std::min(jump, disp[g] ? 5.0 : 1.1);
        const double angle = U(0, 2 * 3.14159265358979323846);
        na_x[g] += jump * std::cos(angle);
        na_y[g] += jump * std::sin(angle);
        dna = jump;
        const double old4 = g4[g], old2 = g2[g];
        double change4 = 0.3 + 3.0 * normal(rng);
        change4 = std::clamp(change4, -50.0, 50.0);
        if (edrop[g]) change4 = -U(61, 400);
        if (erise[g]) change4 = U(61, 400);
        g4[g] = std::max(0.0, g4[g] + change4);
        double change2 = std::clamp(0.05 + 0.5 * normal(rng), -2.5, 2.5);
        if (pdrop[g]) change2 = -U(3.1, 12);
        if (prise[g]) change2 = U(3.1, 12);
        g2[g] = std::max(0.0, g2[g] + change2);
        dg4 = g4[g] - old4;
        dg2 = g2[g] - old2;
        dxa = o.px_per_mm * x0[g] * 0.5 * d_strain;
        dya = -o.px_per_mm * y0[g] * 0.5 * d_strain;
      }
      const double xmm = x0[g] * (1 + 0.5 * strain) + na_x[g];
      const double ymm = y0[g] * (1 - 0.5 * strain) + na_y[g];
      c_step.push_back(step);
      c_id.push_back(g);
      c_x.push_back(xmm * o.px_per_mm);
      c_y.push_back(ymm * o.px_per_mm);
      c_xmm.push_back(xmm);
      c_ymm.push_back(ymm);
      c_dxa.push_back(dxa);
      c_dya.push_back(dya);
      c_dth.push_back(dth);
      c_dna.push_back(dna);
      c_g4.push_back(g4[g]);
      c_dg4.push_back(dg4);
      c_dg2.push_back(dg2);
    }
    // Contacts: right and upper lattice neighbours, each present with probability 0.9.
    int pairs = 0;
    for (int g = 0; g < n; ++g) {
      const int i = g % nx, j = g / nx;
      for (int h : {i + 1 < nx ? g + 1 : -1, j + 1 < ny ? g + nx : -1}) {
        if (h < 0 || uniform(rng) >= 0.9) continue;
        k_step.push_back(step);
        k_a.push_back(g);
        k_b.push_back(h);
        ++pairs;
      }
    }
    s_step.push_back(step);
    s_strain.push_back(strain);
    s_acc.push_back(accumulated);
    s_dir.push_back(direction);
    s_rev.push_back(step > 1 && direction != previous_direction ? 1 : 0);
    s_z.push_back(2.0 * pairs / n);
    previous_direction = direction;
  }
  SyntheticRun run;
  run.tracks.AddColumn("step", std::move(c_step));
  run.tracks.AddColumn("grain_id", std::move(c_id));
  run.tracks.AddColumn("x", std::move(c_x));
  run.tracks.AddColumn("y", std::move(c_y));
  run.tracks.AddColumn("x_mm", std::move(c_xmm));
  run.tracks.AddColumn("y_mm", std::move(c_ymm));
  run.tracks.AddColumn("g4", std::move(c_g4));
  run.tracks.AddColumn("dx_affine", std::move(c_dxa));
  run.tracks.AddColumn("dy_affine", std::move(c_dya));
  run.tracks.AddColumn("dna_mm", std::move(c_dna));
  run.tracks.AddColumn("dtheta", std::move(c_dth));
  run.tracks.AddColumn("dg2_sum", std::move(c_dg2));
  run.tracks.AddColumn("dg4", std::move(c_dg4));
  run.contacts.AddColumn("step", std::move(k_step));
  run.contacts.AddColumn("grain_a", std::move(k_a));
  run.contacts.AddColumn("grain_b", std::move(k_b));
  run.steps.AddColumn("step", std::move(s_step));
  run.steps.AddColumn("strain", std::move(s_strain));
  run.steps.AddColumn("strain_accumulated", std::move(s_acc));
  run.steps.AddColumn("direction", std::move(s_dir));
  run.steps.AddColumn("reversal", std::move(s_rev));
  run.steps.AddColumn("z", std::move(s_z));
  return run;
}

}  // namespace fringe
