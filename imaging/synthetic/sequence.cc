#include "imaging/synthetic/sequence.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "imaging/synthetic/renderer.h"
#include "imaging/synthetic/truth.h"
#include "util/atomic_file.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
// amplitude / strain_step must be a whole number to this relative tolerance.
constexpr double kWholeStepsTolerance = 1e-6;

[[noreturn]] void Fail(const std::string& field,
                       const std::string& value,
                       const std::string& bound) {
  ThrowOptionError("SequenceOptions", field, value, bound);
}

// Portable random numbers (as in packing.cc): std::*_distribution differ between standard
// libraries.
double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Box-Muller; one value per call (the second is dropped: simplicity over speed).
double StandardNormal(std::mt19937_64& rng) {
  const double u1 = 1.0 - Uniform01(rng);  // (0, 1]
  const double u2 = Uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

double WrapPi(double theta) {
  double t = std::fmod(theta, kPi);
  if (t < 0.0) t += kPi;
  if (t >= kPi) t -= kPi;
  return t;
}

// Neighbours of every grain (centre distance < factor (R_i + R_j)) through a uniform grid.
std::vector<std::vector<int>> Neighbours(const Scene& scene, double factor) {
  const int n = static_cast<int>(scene.grains.size());
  std::vector<std::vector<int>> out(n);
  if (n == 0) return out;
  double r_max = 0.0, x_min = std::numeric_limits<double>::infinity(), y_min = x_min;
  double x_max = -x_min, y_max = -x_min;
  for (const Grain& g : scene.grains) {
    r_max = std::max(r_max, g.radius_px);
    x_min = std::min(x_min, g.x_px);
    y_min = std::min(y_min, g.y_px);
    x_max = std::max(x_max, g.x_px);
    y_max = std::max(y_max, g.y_px);
  }
  const double bin = 2.0 * factor * r_max;
  const int nx = std::max(1, static_cast<int>((x_max - x_min) / bin) + 1);
  const int ny = std::max(1, static_cast<int>((y_max - y_min) / bin) + 1);
  std::vector<int> head(static_cast<size_t>(nx) * ny, -1), next(n, -1), bx(n), by(n);
  for (int i = 0; i < n; ++i) {
    bx[i] = std::min(nx - 1, static_cast<int>((scene.grains[i].x_px - x_min) / bin));
    by[i] = std::min(ny - 1, static_cast<int>((scene.grains[i].y_px - y_min) / bin));
    const size_t b = static_cast<size_t>(by[i]) * nx + bx[i];
    next[i] = head[b];
    head[b] = i;
  }
  for (int i = 0; i < n; ++i) {
    const Grain& gi = scene.grains[i];
    for (int cy = std::max(0, by[i] - 1); cy <= std::min(ny - 1, by[i] + 1); ++cy) {
      for (int cx = std::max(0, bx[i] - 1); cx <= std::min(nx - 1, bx[i] + 1); ++cx) {
        for (int j = head[static_cast<size_t>(cy) * nx + cx]; j >= 0; j = next[j]) {
          if (j == i) continue;
          const Grain& gj = scene.grains[j];
          const double reach = factor * (gi.radius_px + gj.radius_px);
          const double dx = gj.x_px - gi.x_px, dy = gj.y_px - gi.y_px;
          if (dx * dx + dy * dy < reach * reach) out[i].push_back(j);
        }
      }
    }
    std::sort(out[i].begin(), out[i].end());  // deterministic order
  }
  return out;
}

double SumP2(const Scene& scene) {
  double sum = 0.0;
  for (const Grain& g : scene.grains) {
    const double p = GrainPressureNPerM(g, scene.image.px_per_mm);
    sum += p * p;
  }
  return sum;
}

}  // namespace

std::vector<double> LocalRotation(const Scene& before, const Scene& after, double factor) {
  if (before.grains.size() != after.grains.size()) {
    throw std::invalid_argument("LocalRotation: the two scenes have different numbers of grains");
  }
  const int n = static_cast<int>(before.grains.size());
  const std::vector<std::vector<int>> neighbours = Neighbours(before, factor);
  std::vector<double> omega(n, 0.0);
  for (int i = 0; i < n; ++i) {
    if (neighbours[i].size() < 2) continue;
    const Grain& bi = before.grains[i];
    const Grain& ai = after.grains[i];
    const double ui_x = ai.x_px - bi.x_px, ui_y = ai.y_px - bi.y_px;
    double dd_xx = 0, dd_xy = 0, dd_yy = 0;             // sum d d^T
    double wd_xx = 0, wd_xy = 0, wd_yx = 0, wd_yy = 0;  // sum w d^T
    for (const int j : neighbours[i]) {
      const Grain& bj = before.grains[j];
      const Grain& aj = after.grains[j];
      const double dx = bj.x_px - bi.x_px, dy = bj.y_px - bi.y_px;
      const double wx = (aj.x_px - bj.x_px) - ui_x, wy = (aj.y_px - bj.y_px) - ui_y;
      dd_xx += dx * dx;
      dd_xy += dx * dy;
      dd_yy += dy * dy;
      wd_xx += wx * dx;
      wd_xy += wx * dy;
      wd_yx += wy * dx;
      wd_yy += wy * dy;
    }
    const double det = dd_xx * dd_yy - dd_xy * dd_xy;
    // All neighbours on a line: no 2-D gradient.
    if (!(det > 1e-9 * (dd_xx + dd_yy) * (dd_xx + dd_yy))) continue;
    // G = W D^-1, D^-1 = [dd_yy, -dd_xy; -dd_xy, dd_xx] / det.
    const double g_xy = (-wd_xx * dd_xy + wd_xy * dd_xx) / det;
    const double g_yx = (wd_yx * dd_yy - wd_yy * dd_xy) / det;
    omega[i] = 0.5 * (g_yx - g_xy);
  }
  return omega;
}

void SequenceOptions::Check() const {
  if (cycles < 1 || cycles > 100000) Fail("cycles", std::to_string(cycles), "in 1..100000");
  if (!(amplitude > 0.0 && amplitude <= 2.0)) {
    Fail("amplitude", FormatValue(amplitude), "in (0, 2]");
  }
  if (!(strain_step > 0.0 && strain_step <= amplitude)) {
    Fail("strain_step", FormatValue(strain_step),
         "in (0, amplitude = " + FormatValue(amplitude) + "]");
  }
  const double legs = amplitude / strain_step;
  if (std::abs(legs - std::round(legs)) > kWholeStepsTolerance * legs) {
    Fail("strain_step", FormatValue(strain_step),
         "a divisor of amplitude = " + FormatValue(amplitude) +
             " (a whole number of steps per leg; amplitude / strain_step = " + FormatValue(legs) +
             ")");
  }
  if (static_cast<double>(cycles) * 2.0 * std::round(legs) > 1e7) {
    Fail("cycles", std::to_string(cycles),
         "small enough for at most 1e7 steps (2 x cycles x amplitude / strain_step)");
  }
  relax.Check();
  if (!(rotation_factor >= 0.0 && rotation_factor <= 10.0)) {
    Fail("rotation_factor", FormatValue(rotation_factor), "in [0, 10]");
  }
  if (!(theta_noise_rad >= 0.0 && theta_noise_rad <= 1.0)) {
    Fail("theta_noise_rad", FormatValue(theta_noise_rad), "in [0, 1]");
  }
  if (!(neighbour_factor >= 1.0 && neighbour_factor <= 3.0)) {
    Fail("neighbour_factor", FormatValue(neighbour_factor), "in [1, 3]");
  }
}

int SequenceOptions::StepsPerLeg() const {
  return static_cast<int>(std::lround(amplitude / strain_step));
}

int SequenceOptions::StepCount() const { return 1 + 2 * cycles * StepsPerLeg(); }

nlohmann::json SequenceOptionsToJson(const SequenceOptions& o) {
  return {{"cycles", o.cycles},
          {"amplitude", o.amplitude},
          {"strain_step", o.strain_step},
          {"stiffness_N_per_m", o.relax.stiffness_N_per_m},
          {"force_tolerance", o.relax.force_tolerance},
          {"max_iterations", o.relax.max_iterations},
          {"rotation_factor", o.rotation_factor},
          {"theta_noise_rad", o.theta_noise_rad},
          {"seed", o.seed},
          {"neighbour_factor", o.neighbour_factor}};
}

SequenceOptions SequenceOptionsFromJson(const nlohmann::json& json, const std::string& source) {
  JsonObjectReader r(json, "", source);
  const SequenceOptions d;
  constexpr int kIntMax = std::numeric_limits<int>::max();
  SequenceOptions o;
  o.cycles = r.Integer("cycles", d.cycles, -kIntMax, kIntMax);
  o.amplitude = r.Number("amplitude", d.amplitude, Bounds::Any());
  o.strain_step = r.Number("strain_step", d.strain_step, Bounds::Any());
  o.relax.stiffness_N_per_m =
      r.Number("stiffness_N_per_m", d.relax.stiffness_N_per_m, Bounds::Any());
  o.relax.force_tolerance = r.Number("force_tolerance", d.relax.force_tolerance, Bounds::Any());
  o.relax.max_iterations =
      r.Integer("max_iterations", static_cast<int>(d.relax.max_iterations), -kIntMax, kIntMax);
  o.rotation_factor = r.Number("rotation_factor", d.rotation_factor, Bounds::Any());
  o.theta_noise_rad = r.Number("theta_noise_rad", d.theta_noise_rad, Bounds::Any());
  o.seed = r.Unsigned("seed", d.seed);
  o.neighbour_factor = r.Number("neighbour_factor", d.neighbour_factor, Bounds::Any());
  r.Finish();
  return o;
}

SequenceSummary MakeSequence(const Scene& initial,
                             const SequenceOptions& options,
                             const std::function<void(const SequenceStep&)>& visit) {
  options.Check();
  if (!initial.cell) {
    throw std::invalid_argument(
        "MakeSequence: the scene has no cell: pure shear moves the walls (make the scene with "
        "`fringe synth packing`)");
  }
  if (initial.grains.empty()) throw std::invalid_argument("MakeSequence: the scene has no grains");
  const Cell cell0 = *initial.cell;
  const double cx = 0.5 * (cell0.x_left + cell0.x_right);
  const double cy = 0.5 * (cell0.y_top + cell0.y_bottom);
  const double hx0 = 0.5 * (cell0.x_right - cell0.x_left);
  const double hy0 = 0.5 * (cell0.y_bottom - cell0.y_top);
  const int per_leg = options.StepsPerLeg();
  const int total = options.StepCount();
  std::mt19937_64 rng(options.seed);

  SequenceSummary summary;
  SequenceStep step;
  step.scene = initial;
  step.relax = RelaxScene(options.relax, &step.scene);
  int strain_steps = 0;  // strain = strain_steps x strain_step, exactly reversible
  for (int k = 0; k < total; ++k) {
    if (k > 0) {
      const int leg_position = (k - 1) % (2 * per_leg);
      step.direction = leg_position < per_leg ? 1 : -1;
      strain_steps += step.direction;
      step.strain = strain_steps * options.strain_step;
      const Scene before = step.scene;
      // Walls from the strain (no accumulated round-off); grains by the step's affine map.
      const double fx =
          std::exp(step.strain) * hx0 / (0.5 * (before.cell->x_right - before.cell->x_left));
      const double fy =
          std::exp(-step.strain) * hy0 / (0.5 * (before.cell->y_bottom - before.cell->y_top));
      Cell cell;
      cell.x_left = cx - hx0 * std::exp(step.strain);
      cell.x_right = cx + hx0 * std::exp(step.strain);
      cell.y_top = cy - hy0 * std::exp(-step.strain);
      cell.y_bottom = cy + hy0 * std::exp(-step.strain);
      step.scene.cell = cell;
      for (Grain& g : step.scene.grains) {
        g.x_px = cx + (g.x_px - cx) * fx;
        g.y_px = cy + (g.y_px - cy) * fy;
      }
      step.relax = RelaxScene(options.relax, &step.scene);
      const std::vector<double> omega = LocalRotation(before, step.scene, options.neighbour_factor);
      for (size_t i = 0; i < step.scene.grains.size(); ++i) {
        Grain& g = step.scene.grains[i];
        const double noise =
            options.theta_noise_rad > 0.0 ? options.theta_noise_rad * StandardNormal(rng) : 0.0;
        g.theta_rad = WrapPi(g.theta_rad + options.rotation_factor * omega[i] + noise);
      }
    }
    step.index = k;
    step.sum_p2 = SumP2(step.scene);
    summary.steps = k + 1;
    summary.fire_iterations += step.relax.fire_iterations;
    summary.converged = summary.converged && step.relax.converged;
    summary.sum_p2.push_back(step.sum_p2);
    summary.strain.push_back(step.strain);
    if (options.progress) {
      SequenceProgress p;
      p.step = k;
      p.steps = total;
      p.strain = step.strain;
      p.fire_iterations = step.relax.fire_iterations;
      p.converged = step.relax.converged;
      options.progress(p);
    }
    visit(step);
  }
  return summary;
}

nlohmann::json UnrenderedTruth(const Scene& scene) {
  RenderedScene nothing;
  nothing.grains.resize(scene.grains.size());
  for (size_t i = 0; i < scene.grains.size(); ++i) {
    const Grain& g = scene.grains[i];
    nothing.grains[i].id = g.id;
    nothing.grains[i].loaded = g.Loaded();
    nothing.grains[i].pressure_N_per_m = GrainPressureNPerM(g, scene.image.px_per_mm);
  }
  return MakeTruth(scene, nothing, {});
}

std::vector<GrainRecord> TrueGrainRecords(const Scene& scene) {
  std::vector<double> radii;
  for (const Grain& g : scene.grains) radii.push_back(g.radius_px);
  std::sort(radii.begin(), radii.end());
  radii.erase(std::unique(radii.begin(), radii.end()), radii.end());
  std::vector<GrainRecord> out;
  out.reserve(scene.grains.size());
  for (const Grain& g : scene.grains) {
    GrainRecord r;
    r.id = g.id;
    r.x_px = g.x_px;
    r.y_px = g.y_px;
    r.radius_px = g.radius_px;
    r.size_class =
        static_cast<int>(std::lower_bound(radii.begin(), radii.end(), g.radius_px) - radii.begin());
    // As truth.json's "edge": any part of the disk beyond the outer pixel edges.
    r.edge = g.x_px - g.radius_px < -0.5 || g.y_px - g.radius_px < -0.5 ||
             g.x_px + g.radius_px > scene.image.width - 0.5 ||
             g.y_px + g.radius_px > scene.image.height - 0.5;
    r.theta_rad = g.theta_rad;
    const double p = GrainPressureNPerM(g, scene.image.px_per_mm);
    r.pressure = p;
    r.energy = p * p;
    out.push_back(r);
  }
  return out;
}

nlohmann::json TrueGrainsJson(const Scene& scene, const std::string& truth_file) {
  StepResult result;
  result.grains = TrueGrainRecords(scene);
  for (const Grain& g : scene.grains) result.class_radii_px.push_back(g.radius_px);
  std::sort(result.class_radii_px.begin(), result.class_radii_px.end());
  result.class_radii_px.erase(
      std::unique(result.class_radii_px.begin(), result.class_radii_px.end()),
      result.class_radii_px.end());
  nlohmann::json j = GrainsToJson(result, StepOptions{}, {{"truth", truth_file}});
  // Nothing was detected: the detection options would mislead.
  j.erase("options");
  j.erase("radii_estimated");
  j["source"] = "truth (fringe synth sequence): pressure is the true P in N/m, energy P^2";
  return j;
}

void WriteSequenceStep(const SequenceStep& step, const std::string& step_dir) {
  std::error_code error;
  std::filesystem::create_directories(step_dir, error);
  if (error) {
    throw std::runtime_error(step_dir + ": cannot create the folder: " + error.message());
  }
  SaveScene(step.scene, step_dir + "/scene.json");
  WriteFileAtomic(step_dir + "/truth.json", UnrenderedTruth(step.scene).dump(1) + "\n");
  WriteFileAtomic(step_dir + "/grains.json",
                  TrueGrainsJson(step.scene, "truth.json").dump(1) + "\n");
}

std::string SequenceStepName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "step_%05d", index);
  return name;
}

}  // namespace fringe
