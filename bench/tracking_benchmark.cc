// Tracking at the rig's scale (the target: 8000 steps x 1000 grains linked with contacts in at
// most 60 s). The grains are the packing generator's 1000-grain full frame (seed 1, 9.4 px/mm,
// ~Z 4), moved each step by 0.25% pure shear with the walls (20 steps each way, repeating) plus
// seeded non-affine jitter about the sheared centres (sigma 0.5 px, fresh each step, so the
// contact network persists) and theta noise, then linked, their contacts found and Z computed, and
// the three CSV tables formatted in memory. Making each step's table is not timed (PauseTiming).
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "imaging/synthetic/packing.h"
#include "imaging/synthetic/sequence.h"
#include "tracking/tables.h"
#include "tracking/tracker.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Frame {
  std::vector<GrainRecord> grains;
  std::vector<double> base_x, base_y;  // affinely sheared centres (the jitter is added afresh)
  Walls walls;
  double px_per_mm = 9.4;
};

const Frame& FullFrame() {
  static const Frame frame = [] {
    PackingOptions options;  // 1000 grains, 5184 x 3456 px, 9.4 px/mm, 100 N/m
    options.phi = 0.80;
    const Scene scene = MakePacking(options).scene;
    Frame f;
    f.grains = TrueGrainRecords(scene);
    for (const GrainRecord& g : f.grains) {
      f.base_x.push_back(g.x_px);
      f.base_y.push_back(g.y_px);
    }
    f.walls = {scene.cell->x_left, scene.cell->x_right, scene.cell->y_top, scene.cell->y_bottom};
    f.px_per_mm = scene.image.px_per_mm;
    return f;
  }();
  return frame;
}

double Normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - static_cast<double>(rng() >> 11) * 0x1.0p-53;
  const double u2 = static_cast<double>(rng() >> 11) * 0x1.0p-53;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

// Shears the frame by +-0.25% about its cell centre, then jitters every centre.
void NextStep(int k, std::mt19937_64& rng, Frame* f, ExperimentStep* step) {
  const int leg = (k / 20) % 2;
  step->index = k;
  step->direction = leg == 0 ? 1 : -1;
  if (k > 0) step->strain += 0.0025 * step->direction;
  step->reversal = k > 0 && k % 20 == 0;
  if (k == 0) {
    step->walls = f->walls;
    return;
  }
  const double fx = std::exp(0.0025 * step->direction), fy = 1.0 / fx;
  Walls& w = f->walls;
  const double cx = 0.5 * (w.x_left + w.x_right), cy = 0.5 * (w.y_top + w.y_bottom);
  w.x_left = cx + (w.x_left - cx) * fx;
  w.x_right = cx + (w.x_right - cx) * fx;
  w.y_top = cy + (w.y_top - cy) * fy;
  w.y_bottom = cy + (w.y_bottom - cy) * fy;
  for (size_t i = 0; i < f->grains.size(); ++i) {
    GrainRecord& g = f->grains[i];
    f->base_x[i] = cx + (f->base_x[i] - cx) * fx;
    f->base_y[i] = cy + (f->base_y[i] - cy) * fy;
    g.x_px = f->base_x[i] + 0.5 * Normal(rng);
    g.y_px = f->base_y[i] + 0.5 * Normal(rng);
    double t = *g.theta_rad + 0.01 * Normal(rng);
    t -= kPi * std::floor(t / kPi);
    g.theta_rad = t;
    *g.pressure *= 1.0 + 0.01 * Normal(rng);
    g.energy = *g.pressure * *g.pressure;
  }
  step->walls = w;
}

// range(0): steps per iteration; range(1): 1 = walls, 0 = affine fit (no walls given).
void BM_TrackSteps(benchmark::State& state) {
  const int steps = static_cast<int>(state.range(0));
  const bool walls = state.range(1) != 0;
  long long rows = 0, contacts = 0, bytes = 0;
  double z = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    Frame frame = FullFrame();
    std::mt19937_64 rng(1);  // seed 1
    ExperimentStep step;
    std::string tracks, contact_rows, step_rows;
    Tracker tracker(frame.px_per_mm, TrackOptions{});
    state.ResumeTiming();
    for (int k = 0; k < steps; ++k) {
      state.PauseTiming();
      NextStep(k, rng, &frame, &step);
      if (!walls) step.walls.reset();
      state.ResumeTiming();
      const StepTables t = tracker.Add(step, frame.grains);
      tracks.clear();
      contact_rows.clear();
      step_rows.clear();
      AppendTracksCsv(t.tracks, frame.px_per_mm, &tracks);
      AppendContactsCsv(t.contacts, &contact_rows);
      AppendStepsCsv(t.step, &step_rows);
      bytes += static_cast<long long>(tracks.size() + contact_rows.size() + step_rows.size());
      benchmark::DoNotOptimize(tracks.data());
    }
    rows = tracker.totals().grain_rows;
    contacts = tracker.totals().pair_contacts + tracker.totals().wall_contacts;
    z = tracker.totals().z_sum / std::max(1, tracker.totals().z_steps);
    if (tracker.totals().matched != static_cast<long long>(steps - 1) * 1000) {
      state.SkipWithError("not every grain was linked");
    }
  }
  state.counters["steps"] = steps;
  state.counters["grain_rows"] = static_cast<double>(rows);
  state.counters["contacts_per_step"] = static_cast<double>(contacts) / steps;
  state.counters["mean_z"] = z;
  state.counters["csv_MB_per_step"] =
      static_cast<double>(bytes) / (1e6 * steps * static_cast<double>(state.iterations()));
  // Seconds per step (timed part only): steps over the measured time, inverted.
  state.counters["s_per_step"] =
      benchmark::Counter(static_cast<double>(steps) * static_cast<double>(state.iterations()),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_TrackSteps)->Args({500, 1})->Args({500, 0})->Unit(benchmark::kSecond)->Iterations(1);
// The full run of the issue, once.
BENCHMARK(BM_TrackSteps)->Args({8000, 1})->Unit(benchmark::kSecond)->Iterations(1);

}  // namespace
}  // namespace fringe
