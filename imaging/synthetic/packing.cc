#include "imaging/synthetic/packing.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
// The cell must fit in the image less this fraction of each dimension on every side.
constexpr double kFitMargin = 0.02;
// Contacts carrying less than this fraction of the mean contact force are dropped.
constexpr double kDropRelative = 1e-9;
// A relaxed state whose mean overlap is below this fraction of the small radius is unjammed and
// keeps no contacts: its pressure is ~1e-9 x stiffness (2.5e-5 N/m at the default), and its
// forces are too close to the round-off of the coordinates (~1e-13 px) to balance to 1e-6.
constexpr double kZeroOverlapFraction = 1e-9;
// Smallest accepted target pressure, as a fraction of the stiffness (see kZeroOverlapFraction).
constexpr double kMinPressurePerStiffness = 1e-6;
// Largest accepted target pressure: overlaps of order 10% of a radius.
constexpr double kMaxPressurePerStiffness = 0.1;
// kCompress: packing-fraction step while looking for the jamming point.
constexpr double kPhiStep = 0.01;
constexpr double kMaxPhi = 0.95;

[[noreturn]] void Fail(const std::string& field,
                       const std::string& value,
                       const std::string& bound) {
  ThrowOptionError("PackingOptions", field, value, bound);
}

// Portable random numbers: std::uniform_*_distribution differ between standard libraries, so the
// same seed would give different scenes with libc++ and libstdc++.
double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

std::uint64_t UniformBelow(std::mt19937_64& rng, std::uint64_t n) {
  const std::uint64_t limit =
      std::numeric_limits<std::uint64_t>::max() - std::numeric_limits<std::uint64_t>::max() % n;
  std::uint64_t value;
  do {
    value = rng();
  } while (value >= limit);
  return value % n;
}

struct Geometry {
  int n_small = 0;
  int n_large = 0;
  double r_small_px = 0.0;
  double r_large_px = 0.0;
  double grain_area_px2 = 0.0;
  double cell_width_px = 0.0;  // at the requested phi
  double cell_height_px = 0.0;
};

Geometry ComputeGeometry(const PackingOptions& o) {
  Geometry g;
  g.n_large = static_cast<int>(std::lround(o.grains / (1.0 + o.small_per_large)));
  g.n_large = std::clamp(g.n_large, 0, o.grains);
  g.n_small = o.grains - g.n_large;
  g.r_small_px = 0.5 * o.small_diameter_mm * o.px_per_mm;
  g.r_large_px = g.r_small_px * o.diameter_ratio;
  g.grain_area_px2 =
      kPi * (g.n_small * g.r_small_px * g.r_small_px + g.n_large * g.r_large_px * g.r_large_px);
  const double cell_area = g.grain_area_px2 / o.phi;
  const double aspect = static_cast<double>(o.width_px) / o.height_px;
  g.cell_width_px = std::sqrt(cell_area * aspect);
  g.cell_height_px = g.cell_width_px / aspect;
  return g;
}

// Harmonic soft disks in a box with soft walls, in internal units: lengths in px, positions
// relative to the cell centre, stiffness 1 (the force of a contact is its overlap in px), unit
// masses.
class SoftDisks {
 public:
  struct Stats {
    int contacts = 0;            // overlapping pairs and wall contacts
    double mean_overlap = 0.0;   // px
    double max_net_force = 0.0;  // max over grains of |sum f|, px units
  };
  struct RelaxResult {
    long long iterations = 0;
    bool converged = false;
  };

  SoftDisks(std::vector<double> radius, double half_width, double half_height)
      : r_(std::move(radius)),
        x_(r_.size()),
        y_(r_.size()),
        vx_(r_.size()),
        vy_(r_.size()),
        fx_(r_.size()),
        fy_(r_.size()),
        x_built_(r_.size()),
        y_built_(r_.size()),
        hx_(half_width),
        hy_(half_height) {
    r_min_ = *std::min_element(r_.begin(), r_.end());
    r_max_ = *std::max_element(r_.begin(), r_.end());
    skin_ = 0.3 * r_min_;
  }

  int size() const { return static_cast<int>(r_.size()); }
  double half_width() const { return hx_; }
  double half_height() const { return hy_; }
  const std::vector<double>& x() const { return x_; }
  const std::vector<double>& y() const { return y_; }
  const std::vector<double>& r() const { return r_; }
  void SetPosition(int i, double x, double y) {
    x_[i] = x;
    y_[i] = y;
    needs_build_ = true;
  }

  // Affine map of the cell and the positions about the cell centre.
  void Scale(double factor) {
    hx_ *= factor;
    hy_ *= factor;
    for (int i = 0; i < size(); ++i) {
      x_[i] *= factor;
      y_[i] *= factor;
    }
    needs_build_ = true;
  }

  // FIRE 2.0 (Guenole et al., Comput. Mater. Sci. 175, 109584, 2020): semi-implicit Euler, the
  // half step back on uphill motion, and a delay before the time step grows.
  RelaxResult Relax(long long max_iterations, double force_tolerance) {
    constexpr double kDtStart = 0.1;  // units of sqrt(m / k)
    constexpr double kDtMax = 0.5;    // stable up to ~2 / sqrt(2 Z) with Z ~ 6
    constexpr double kDtMin = 0.002;
    constexpr double kFInc = 1.1;
    constexpr double kFDec = 0.5;
    constexpr double kAlphaStart = 0.25;
    constexpr double kFAlpha = 0.99;
    constexpr int kDelay = 20;
    const double max_move = 0.25 * r_min_;

    RelaxResult result;
    std::fill(vx_.begin(), vx_.end(), 0.0);
    std::fill(vy_.begin(), vy_.end(), 0.0);
    Stats stats = ComputeForces();
    if (Converged(stats, force_tolerance)) {
      result.converged = true;
      return result;
    }
    double dt = kDtStart;
    double alpha = kAlphaStart;
    int n_positive = 0;
    const int n = size();
    for (long long it = 1; it <= max_iterations; ++it) {
      result.iterations = it;
      double power = 0.0;
      for (int i = 0; i < n; ++i) power += fx_[i] * vx_[i] + fy_[i] * vy_[i];
      if (power > 0.0) {
        ++n_positive;
        if (n_positive > kDelay) {
          dt = std::min(dt * kFInc, kDtMax);
          alpha *= kFAlpha;
        }
      } else {
        n_positive = 0;
        if (it > kDelay) {
          dt = std::max(dt * kFDec, kDtMin);
          alpha = kAlphaStart;
        }
        for (int i = 0; i < n; ++i) {
          x_[i] -= 0.5 * dt * vx_[i];
          y_[i] -= 0.5 * dt * vy_[i];
          vx_[i] = 0.0;
          vy_[i] = 0.0;
        }
      }
      double v2 = 0.0;
      double f2 = 0.0;
      for (int i = 0; i < n; ++i) {
        vx_[i] += dt * fx_[i];
        vy_[i] += dt * fy_[i];
        v2 += vx_[i] * vx_[i] + vy_[i] * vy_[i];
        f2 += fx_[i] * fx_[i] + fy_[i] * fy_[i];
      }
      const double mix = f2 > 0.0 ? alpha * std::sqrt(v2 / f2) : 0.0;
      double max_step2 = 0.0;
      for (int i = 0; i < n; ++i) {
        vx_[i] = (1.0 - alpha) * vx_[i] + mix * fx_[i];
        vy_[i] = (1.0 - alpha) * vy_[i] + mix * fy_[i];
        max_step2 = std::max(max_step2, vx_[i] * vx_[i] + vy_[i] * vy_[i]);
      }
      // Cap the largest displacement (only matters for the first steps from random overlaps).
      const double step_scale = std::min(1.0, max_move / (dt * std::sqrt(max_step2) + 1e-300));
      for (int i = 0; i < n; ++i) {
        x_[i] += step_scale * dt * vx_[i];
        y_[i] += step_scale * dt * vy_[i];
      }
      stats = ComputeForces();
      if (Converged(stats, force_tolerance)) {
        result.converged = true;
        return result;
      }
    }
    return result;
  }

  // Net force and overlap statistics at the current positions (rebuilds neighbours if needed).
  Stats ComputeForces() {
    MaybeBuildNeighbours();
    const int n = size();
    std::fill(fx_.begin(), fx_.end(), 0.0);
    std::fill(fy_.begin(), fy_.end(), 0.0);
    Stats stats;
    double overlap_sum = 0.0;
    for (const auto& [i, j] : pairs_) {
      const double dx = x_[j] - x_[i];
      const double dy = y_[j] - y_[i];
      const double rs = r_[i] + r_[j];
      const double d2 = dx * dx + dy * dy;
      if (d2 >= rs * rs || d2 == 0.0) continue;
      const double d = std::sqrt(d2);
      const double overlap = rs - d;
      const double f = overlap / d;
      fx_[i] -= f * dx;
      fy_[i] -= f * dy;
      fx_[j] += f * dx;
      fy_[j] += f * dy;
      ++stats.contacts;
      overlap_sum += overlap;
    }
    for (int i = 0; i < n; ++i) {
      const double left = r_[i] - (x_[i] + hx_);
      const double right = x_[i] + r_[i] - hx_;
      const double top = r_[i] - (y_[i] + hy_);
      const double bottom = y_[i] + r_[i] - hy_;
      if (left > 0.0) fx_[i] += left, ++stats.contacts, overlap_sum += left;
      if (right > 0.0) fx_[i] -= right, ++stats.contacts, overlap_sum += right;
      if (top > 0.0) fy_[i] += top, ++stats.contacts, overlap_sum += top;
      if (bottom > 0.0) fy_[i] -= bottom, ++stats.contacts, overlap_sum += bottom;
      stats.max_net_force = std::max(stats.max_net_force, fx_[i] * fx_[i] + fy_[i] * fy_[i]);
    }
    stats.max_net_force = std::sqrt(stats.max_net_force);
    stats.mean_overlap = stats.contacts > 0 ? overlap_sum / stats.contacts : 0.0;
    return stats;
  }

  // Overlapping pairs (i < j), px.
  template <typename Visit>
  void ForEachOverlap(Visit&& visit) {
    MaybeBuildNeighbours();
    for (const auto& [i, j] : pairs_) {
      const double dx = x_[j] - x_[i];
      const double dy = y_[j] - y_[i];
      const double rs = r_[i] + r_[j];
      const double d2 = dx * dx + dy * dy;
      if (d2 >= rs * rs || d2 == 0.0) continue;
      visit(std::min(i, j), std::max(i, j), rs - std::sqrt(d2));
    }
  }

  double zero_overlap() const { return kZeroOverlapFraction * r_min_; }

 private:
  // The net force of a grain cannot be resolved below a few ulps of its coordinates.
  double RoundoffForce() const {
    return 64.0 * std::numeric_limits<double>::epsilon() * (hx_ + hy_ + 2.0 * r_max_);
  }

  bool Converged(const Stats& stats, double force_tolerance) const {
    if (stats.contacts == 0) return true;
    const double scale = std::max(stats.mean_overlap, zero_overlap());
    return stats.max_net_force <= std::max(force_tolerance * scale, RoundoffForce());
  }

  void MaybeBuildNeighbours() {
    if (!needs_build_) {
      const double limit2 = 0.25 * skin_ * skin_;
      bool moved = false;
      for (int i = 0; i < size() && !moved; ++i) {
        const double dx = x_[i] - x_built_[i];
        const double dy = y_[i] - y_built_[i];
        moved = dx * dx + dy * dy > limit2;
      }
      if (!moved) return;
    }
    BuildNeighbours();
  }

  // Verlet list with a skin, built with a uniform grid of bins at least one interaction range
  // wide. Grains outside the grid (pushed through a soft wall) are clamped to its edge bins, which
  // keeps every pair within range in adjacent bins.
  void BuildNeighbours() {
    const int n = size();
    const double range = 2.0 * r_max_ + skin_;
    const double x0 = -hx_ - r_max_;
    const double y0 = -hy_ - r_max_;
    const int nx = std::max(1, static_cast<int>((2.0 * (hx_ + r_max_)) / range));
    const int ny = std::max(1, static_cast<int>((2.0 * (hy_ + r_max_)) / range));
    const double bin_w = 2.0 * (hx_ + r_max_) / nx;
    const double bin_h = 2.0 * (hy_ + r_max_) / ny;
    head_.assign(static_cast<size_t>(nx) * ny, -1);
    next_.assign(n, -1);
    bin_of_.assign(n, 0);
    for (int i = 0; i < n; ++i) {
      const int bx = std::clamp(static_cast<int>(std::floor((x_[i] - x0) / bin_w)), 0, nx - 1);
      const int by = std::clamp(static_cast<int>(std::floor((y_[i] - y0) / bin_h)), 0, ny - 1);
      const int b = by * nx + bx;
      bin_of_[i] = b;
      next_[i] = head_[b];
      head_[b] = i;
    }
    pairs_.clear();
    const double range2 = range * range;
    for (int i = 0; i < n; ++i) {
      const int bx = bin_of_[i] % nx;
      const int by = bin_of_[i] / nx;
      for (int cy = std::max(0, by - 1); cy <= std::min(ny - 1, by + 1); ++cy) {
        for (int cx = std::max(0, bx - 1); cx <= std::min(nx - 1, bx + 1); ++cx) {
          for (int j = head_[cy * nx + cx]; j >= 0; j = next_[j]) {
            if (j <= i) continue;
            const double dx = x_[j] - x_[i];
            const double dy = y_[j] - y_[i];
            const double reach = r_[i] + r_[j] + skin_;
            if (dx * dx + dy * dy < std::min(reach * reach, range2)) pairs_.emplace_back(i, j);
          }
        }
      }
    }
    // Deterministic, cache-friendly order.
    std::sort(pairs_.begin(), pairs_.end());
    x_built_ = x_;
    y_built_ = y_;
    needs_build_ = false;
  }

  std::vector<double> r_, x_, y_, vx_, vy_, fx_, fy_, x_built_, y_built_;
  double hx_, hy_;
  double r_min_ = 0.0, r_max_ = 0.0, skin_ = 0.0;
  bool needs_build_ = true;
  std::vector<std::pair<int, int>> pairs_;
  std::vector<int> head_, next_, bin_of_;
};

// Contacts after relaxation, in internal units (overlaps in px), with the drop rules applied.
struct ContactNetwork {
  struct Pair {
    int i, j;
    double overlap;
  };
  struct WallContact {
    int i;
    Wall wall;
    double overlap;
  };
  std::vector<Pair> pairs;
  std::vector<WallContact> walls;
  std::vector<int> count;           // contacts per grain
  std::vector<double> overlap_sum;  // sum of overlaps per grain, px
  double mean_pressure = 0.0;       // dimensionless: mean over force-bearing grains of
  double max_pressure = 0.0;        // sum(overlap) / (2 pi R)
};

ContactNetwork MeasureContacts(SoftDisks& disks) {
  ContactNetwork net;
  const int n = disks.size();
  const auto& x = disks.x();
  const auto& y = disks.y();
  const auto& r = disks.r();
  disks.ForEachOverlap([&](int i, int j, double overlap) { net.pairs.push_back({i, j, overlap}); });
  for (int i = 0; i < n; ++i) {
    const double left = r[i] - (x[i] + disks.half_width());
    const double right = x[i] + r[i] - disks.half_width();
    const double top = r[i] - (y[i] + disks.half_height());
    const double bottom = y[i] + r[i] - disks.half_height();
    if (left > 0.0) net.walls.push_back({i, Wall::kLeft, left});
    if (right > 0.0) net.walls.push_back({i, Wall::kRight, right});
    if (top > 0.0) net.walls.push_back({i, Wall::kTop, top});
    if (bottom > 0.0) net.walls.push_back({i, Wall::kBottom, bottom});
  }
  double sum = 0.0;
  for (const auto& p : net.pairs) sum += p.overlap;
  for (const auto& w : net.walls) sum += w.overlap;
  const size_t total = net.pairs.size() + net.walls.size();
  const double mean = total > 0 ? sum / total : 0.0;
  // Unjammed (zero-force) states keep no contacts; otherwise drop the negligible ones.
  const double threshold =
      mean < disks.zero_overlap() ? std::numeric_limits<double>::infinity() : kDropRelative * mean;
  net.pairs.erase(std::remove_if(net.pairs.begin(), net.pairs.end(),
                                 [&](const auto& p) { return p.overlap < threshold; }),
                  net.pairs.end());
  net.walls.erase(std::remove_if(net.walls.begin(), net.walls.end(),
                                 [&](const auto& w) { return w.overlap < threshold; }),
                  net.walls.end());
  net.count.assign(n, 0);
  net.overlap_sum.assign(n, 0.0);
  for (const auto& p : net.pairs) {
    ++net.count[p.i];
    ++net.count[p.j];
    net.overlap_sum[p.i] += p.overlap;
    net.overlap_sum[p.j] += p.overlap;
  }
  for (const auto& w : net.walls) {
    ++net.count[w.i];
    net.overlap_sum[w.i] += w.overlap;
  }
  int bearing = 0;
  double pressure_sum = 0.0;
  for (int i = 0; i < n; ++i) {
    if (net.count[i] < 2) continue;
    const double p = net.overlap_sum[i] / (2.0 * kPi * r[i]);
    ++bearing;
    pressure_sum += p;
    net.max_pressure = std::max(net.max_pressure, p);
  }
  net.mean_pressure = bearing > 0 ? pressure_sum / bearing : 0.0;
  return net;
}

double WrapAngle(double angle) {
  if (angle <= -kPi) angle += 2.0 * kPi;
  if (angle > kPi) angle -= 2.0 * kPi;
  return angle;
}

// Writes a relaxed state into the scene: positions (cell centre + internal coordinates), the
// cell, and every grain's contacts (sorted by rim angle); fills the report's contact, balance,
// coordination and pressure fields. Grains keep their id, radius and theta; grain i of the scene
// is disk i.
void StoreRelaxedState(const SoftDisks& disks,
                       const ContactNetwork& net,
                       double cx,
                       double cy,
                       double stiffness_N_per_m,
                       Scene* scene,
                       PackingReport* report) {
  const int n = disks.size();
  const double newton_per_px = stiffness_N_per_m / (scene->image.px_per_mm * 1000.0);
  Cell cell;
  cell.x_left = cx - disks.half_width();
  cell.x_right = cx + disks.half_width();
  cell.y_top = cy - disks.half_height();
  cell.y_bottom = cy + disks.half_height();
  scene->cell = cell;
  for (int i = 0; i < n; ++i) {
    Grain& grain = scene->grains[i];
    grain.x_px = cx + disks.x()[i];
    grain.y_px = cy + disks.y()[i];
    grain.contacts.clear();
  }
  const auto& radius = disks.r();
  report->max_overlap_fraction = 0.0;
  report->max_imbalance_N = 0.0;
  report->max_imbalance_relative = 0.0;
  report->rattlers = 0;
  double force_sum = 0.0;
  for (const auto& p : net.pairs) {
    const double angle =
        WrapAngle(std::atan2(disks.y()[p.j] - disks.y()[p.i], disks.x()[p.j] - disks.x()[p.i]));
    const double mirror = angle > 0.0 ? angle - kPi : angle + kPi;
    Contact ci;
    ci.angle_rad = angle;
    ci.normal_N = newton_per_px * p.overlap;
    ci.partner_id = scene->grains[p.j].id;
    Contact cj = ci;
    cj.angle_rad = mirror;
    cj.partner_id = scene->grains[p.i].id;
    scene->grains[p.i].contacts.push_back(ci);
    scene->grains[p.j].contacts.push_back(cj);
    force_sum += ci.normal_N;
    report->max_overlap_fraction =
        std::max(report->max_overlap_fraction, p.overlap / std::min(radius[p.i], radius[p.j]));
  }
  for (const auto& w : net.walls) {
    Contact c;
    c.wall = w.wall;
    c.normal_N = newton_per_px * w.overlap;
    switch (w.wall) {
      case Wall::kLeft:
        c.angle_rad = kPi;
        break;
      case Wall::kRight:
        c.angle_rad = 0.0;
        break;
      case Wall::kTop:
        c.angle_rad = -0.5 * kPi;
        break;
      default:
        c.angle_rad = 0.5 * kPi;
        break;
    }
    scene->grains[w.i].contacts.push_back(c);
    force_sum += c.normal_N;
  }
  report->contacts = static_cast<int>(net.pairs.size() + net.walls.size());
  report->mean_contact_force_N = report->contacts > 0 ? force_sum / report->contacts : 0.0;

  int bearing = 0;
  long long bearing_contacts = 0;
  for (Grain& grain : scene->grains) {
    std::sort(grain.contacts.begin(), grain.contacts.end(),
              [](const Contact& a, const Contact& b) { return a.angle_rad < b.angle_rad; });
    const int count = static_cast<int>(grain.contacts.size());
    if (count < 2) {
      ++report->rattlers;
    } else {
      ++bearing;
      bearing_contacts += count;
    }
    if (count == 0) continue;
    double fx = 0.0, fy = 0.0, magnitude = 0.0;
    for (const Contact& c : grain.contacts) {
      fx -= c.normal_N * std::cos(c.angle_rad);
      fy -= c.normal_N * std::sin(c.angle_rad);
      magnitude += std::abs(c.normal_N);
    }
    const double imbalance = std::hypot(fx, fy);
    report->max_imbalance_N = std::max(report->max_imbalance_N, imbalance);
    if (magnitude > 0.0) {
      report->max_imbalance_relative =
          std::max(report->max_imbalance_relative, imbalance / magnitude);
    }
  }
  report->mean_coordination = bearing > 0 ? static_cast<double>(bearing_contacts) / bearing : 0.0;
  report->mean_pressure_N_per_m = stiffness_N_per_m * net.mean_pressure;
  report->max_pressure_N_per_m = stiffness_N_per_m * net.max_pressure;
  report->cell = cell;
}

}  // namespace

std::string ToString(PackingProtocol protocol) {
  switch (protocol) {
    case PackingProtocol::kCompress:
      return "compress";
    case PackingProtocol::kFixed:
      return "fixed";
  }
  throw std::logic_error("unknown PackingProtocol");
}

PackingProtocol PackingProtocolFromString(const std::string& name) {
  return EnumFromName(name, {PackingProtocol::kCompress, PackingProtocol::kFixed},
                      "packing protocol");
}

void PackingOptions::Check() const {
  if (grains < 1 || grains > 1000000) Fail("grains", std::to_string(grains), "in 1..1000000");
  if (!(phi > 0.0 && phi <= kMaxPhi))
    Fail("phi", FormatValue(phi), "in (0, " + FormatValue(kMaxPhi) + "]");
  if (width_px < 1 || width_px > 65535) Fail("width_px", std::to_string(width_px), "in 1..65535");
  if (height_px < 1 || height_px > 65535) {
    Fail("height_px", std::to_string(height_px), "in 1..65535");
  }
  if (!(px_per_mm > 0.0 && std::isfinite(px_per_mm)))
    Fail("px_per_mm", FormatValue(px_per_mm), "> 0");
  if (!(small_diameter_mm > 0.0 && std::isfinite(small_diameter_mm))) {
    Fail("small_diameter_mm", FormatValue(small_diameter_mm), "> 0");
  }
  if (small_diameter_mm * px_per_mm < 2.0) {
    Fail("small_diameter_mm", FormatValue(small_diameter_mm),
         "at least 2 px, " + FormatValue(2.0 / px_per_mm) + " mm at " + FormatValue(px_per_mm) +
             " px/mm");
  }
  if (!(diameter_ratio >= 1.0 && diameter_ratio <= 10.0)) {
    Fail("diameter_ratio", FormatValue(diameter_ratio), "in [1, 10]");
  }
  if (!(small_per_large >= 0.0 && small_per_large <= 1000.0)) {
    Fail("small_per_large", FormatValue(small_per_large), "in [0, 1000]");
  }
  if (!(stiffness_N_per_m > 0.0 && std::isfinite(stiffness_N_per_m))) {
    Fail("stiffness_N_per_m", FormatValue(stiffness_N_per_m), "> 0");
  }
  if (!(pressure_N_per_m == 0.0 ||
        (pressure_N_per_m >= kMinPressurePerStiffness * stiffness_N_per_m &&
         pressure_N_per_m <= kMaxPressurePerStiffness * stiffness_N_per_m))) {
    Fail("pressure_N_per_m", FormatValue(pressure_N_per_m),
         "0 (no compression) or in [" + FormatValue(kMinPressurePerStiffness) + ", " +
             FormatValue(kMaxPressurePerStiffness) + "] x stiffness_N_per_m = [" +
             FormatValue(kMinPressurePerStiffness * stiffness_N_per_m) + ", " +
             FormatValue(kMaxPressurePerStiffness * stiffness_N_per_m) + "] N/m");
  }
  if (!(pressure_tolerance > 0.0 && pressure_tolerance <= 0.5)) {
    Fail("pressure_tolerance", FormatValue(pressure_tolerance), "in (0, 0.5]");
  }
  if (!(force_tolerance > 0.0 && force_tolerance <= 1e-2)) {
    Fail("force_tolerance", FormatValue(force_tolerance), "in (0, 0.01]");
  }
  if (max_iterations < 1) Fail("max_iterations", std::to_string(max_iterations), ">= 1");
  if (max_compression_stages < 1) {
    Fail("max_compression_stages", std::to_string(max_compression_stages), ">= 1");
  }

  const Geometry g = ComputeGeometry(*this);
  const double fit_w = (1.0 - 2.0 * kFitMargin) * width_px;
  const double fit_h = (1.0 - 2.0 * kFitMargin) * height_px;
  if (g.cell_width_px > fit_w || g.cell_height_px > fit_h) {
    // The cell has the image's aspect ratio, so both sides fit once its area does.
    const double phi_min = g.grain_area_px2 / (fit_w * fit_h);
    char cell[160];
    std::snprintf(cell, sizeof(cell), "%.0f x %.0f px", g.cell_width_px, g.cell_height_px);
    char fit[160];
    std::snprintf(fit, sizeof(fit), "%.0f x %.0f px", fit_w, fit_h);
    throw std::invalid_argument(
        "PackingOptions.phi = " + FormatValue(phi) + ": the cell for " + std::to_string(grains) +
        " grains at " + FormatValue(px_per_mm) + " px/mm would be " + cell + ", larger than the " +
        fit + " that fit in the " + std::to_string(width_px) + " x " + std::to_string(height_px) +
        " image with a 2% margin; must be at least " +
        FormatValue(std::ceil(phi_min * 1000.0) / 1000.0) +
        " (or use fewer grains, a lower px_per_mm or a larger image)");
  }
  const double min_side = std::min(g.cell_width_px, g.cell_height_px);
  if (min_side < 2.0 * (g.n_large > 0 ? g.r_large_px : g.r_small_px)) {
    Fail("phi", FormatValue(phi),
         "low enough that the cell (" + FormatValue(g.cell_width_px) + " x " +
             FormatValue(g.cell_height_px) +
             " px) is at least one grain diameter across (use more grains or a less elongated "
             "image)");
  }
}

nlohmann::json PackingOptionsToJson(const PackingOptions& o) {
  return {{"grains", o.grains},
          {"phi", o.phi},
          {"seed", o.seed},
          {"width_px", o.width_px},
          {"height_px", o.height_px},
          {"px_per_mm", o.px_per_mm},
          {"small_diameter_mm", o.small_diameter_mm},
          {"diameter_ratio", o.diameter_ratio},
          {"small_per_large", o.small_per_large},
          {"pressure_N_per_m", o.pressure_N_per_m},
          {"pressure_tolerance", o.pressure_tolerance},
          {"stiffness_N_per_m", o.stiffness_N_per_m},
          {"protocol", ToString(o.protocol)},
          {"force_tolerance", o.force_tolerance},
          {"max_iterations", o.max_iterations},
          {"max_compression_stages", o.max_compression_stages}};
}

PackingOptions PackingOptionsFromJson(const nlohmann::json& json, const std::string& source) {
  // Types and unknown keys here; ranges are Check()'s.
  JsonObjectReader r(json, "", source);
  const PackingOptions d;
  constexpr int kIntMax = std::numeric_limits<int>::max();
  PackingOptions o;
  o.grains = r.Integer("grains", d.grains, -kIntMax, kIntMax);
  o.phi = r.Number("phi", d.phi, Bounds::Any());
  o.seed = r.Unsigned("seed", d.seed);
  o.width_px = r.Integer("width_px", d.width_px, -kIntMax, kIntMax);
  o.height_px = r.Integer("height_px", d.height_px, -kIntMax, kIntMax);
  o.px_per_mm = r.Number("px_per_mm", d.px_per_mm, Bounds::Any());
  o.small_diameter_mm = r.Number("small_diameter_mm", d.small_diameter_mm, Bounds::Any());
  o.diameter_ratio = r.Number("diameter_ratio", d.diameter_ratio, Bounds::Any());
  o.small_per_large = r.Number("small_per_large", d.small_per_large, Bounds::Any());
  o.pressure_N_per_m = r.Number("pressure_N_per_m", d.pressure_N_per_m, Bounds::Any());
  o.pressure_tolerance = r.Number("pressure_tolerance", d.pressure_tolerance, Bounds::Any());
  o.stiffness_N_per_m = r.Number("stiffness_N_per_m", d.stiffness_N_per_m, Bounds::Any());
  o.protocol =
      PackingProtocolFromString(r.Choice("protocol", ToString(d.protocol), {"compress", "fixed"}));
  o.force_tolerance = r.Number("force_tolerance", d.force_tolerance, Bounds::Any());
  o.max_iterations =
      r.Integer("max_iterations", static_cast<int>(d.max_iterations), -kIntMax, kIntMax);
  o.max_compression_stages =
      r.Integer("max_compression_stages", d.max_compression_stages, -kIntMax, kIntMax);
  r.Finish();
  return o;
}

nlohmann::json PackingReportToJson(const PackingReport& r) {
  return {{"small_grains", r.small_grains},
          {"large_grains", r.large_grains},
          {"small_radius_px", r.small_radius_px},
          {"large_radius_px", r.large_radius_px},
          {"phi_requested", r.phi_requested},
          {"phi_final", r.phi_final},
          {"cell",
           {{"x_left", r.cell.x_left},
            {"x_right", r.cell.x_right},
            {"y_top", r.cell.y_top},
            {"y_bottom", r.cell.y_bottom}}},
          {"mean_pressure_N_per_m", r.mean_pressure_N_per_m},
          {"max_pressure_N_per_m", r.max_pressure_N_per_m},
          {"mean_contact_force_N", r.mean_contact_force_N},
          {"contacts", r.contacts},
          {"mean_coordination", r.mean_coordination},
          {"rattlers", r.rattlers},
          {"max_imbalance_relative", r.max_imbalance_relative},
          {"max_imbalance_N", r.max_imbalance_N},
          {"max_overlap_fraction", r.max_overlap_fraction},
          {"fire_iterations", r.fire_iterations},
          {"stages", r.stages},
          {"converged", r.converged},
          {"target_pressure_reached", r.target_pressure_reached}};
}

namespace {

// The packing being relaxed: its disks, their scale (cell side / requested cell side) and the
// report's counters.
struct Relaxation {
  const PackingOptions& options;
  SoftDisks& disks;
  PackingReport& report;
  double k = 0.0;      // stiffness, N/m
  double scale = 1.0;  // cell side / requested cell side

  double PhiOf(double s) const { return options.phi / (s * s); }

  // Scales the cell to `new_scale`, relaxes, reports progress; returns the mean pressure
  // (dimensionless, sum(overlap) / (2 pi R)).
  double Relax(double new_scale) {
    disks.Scale(new_scale / scale);
    scale = new_scale;
    const SoftDisks::RelaxResult relaxed =
        disks.Relax(options.max_iterations, options.force_tolerance);
    report.fire_iterations += relaxed.iterations;
    report.converged = report.converged && relaxed.converged;
    const double pressure = MeasureContacts(disks).mean_pressure;
    if (options.progress) {
      PackingProgress progress;
      progress.stage = report.stages;
      progress.phi = PhiOf(scale);
      progress.mean_pressure_N_per_m = k * pressure;
      progress.fire_iterations = relaxed.iterations;
      progress.converged = relaxed.converged;
      options.progress(progress);
    }
    ++report.stages;
    return pressure;
  }
};

// Sizes: n_large large grains at random ids.
std::vector<double> GrainRadii(const Geometry& g, int n, std::mt19937_64& rng) {
  std::vector<double> radius(n, g.r_small_px);
  std::fill(radius.begin(), radius.begin() + g.n_large, g.r_large_px);
  for (int i = n - 1; i > 0; --i) {
    std::swap(radius[i], radius[UniformBelow(rng, static_cast<std::uint64_t>(i) + 1)]);
  }
  return radius;
}

// The disks placed uniformly in the cell, each inside the walls where it fits, with a random
// orientation each.
SoftDisks PlaceGrains(const Geometry& g,
                      const std::vector<double>& radius,
                      std::mt19937_64& rng,
                      std::vector<double>* theta) {
  const int n = static_cast<int>(radius.size());
  SoftDisks disks(radius, 0.5 * g.cell_width_px, 0.5 * g.cell_height_px);
  theta->resize(n);
  for (int i = 0; i < n; ++i) {
    // Uniform in the cell, the grain inside the walls where it fits.
    const double span_x = std::max(0.0, g.cell_width_px - 2.0 * radius[i]);
    const double span_y = std::max(0.0, g.cell_height_px - 2.0 * radius[i]);
    const double x = (Uniform01(rng) - 0.5) * span_x;
    const double y = (Uniform01(rng) - 0.5) * span_y;
    disks.SetPosition(i, x, y);
    (*theta)[i] = kPi * Uniform01(rng);
  }
  return disks;
}

struct PressurePoint {
  double phi = 0.0, pressure = 0.0;
};

// The compression's bracket of the target pressure: lo below it (every trial starts from lo's
// relaxed state), hi above it once found.
struct PressureBracket {
  PressurePoint lo;
  PressurePoint prev_lo;  // the lo before lo, if it carried load (for extrapolation)
  bool have_prev_lo = false;
  double phi_unjammed = -1.0;  // largest lo phi with P = 0 (-1: none)
  PressurePoint hi;
  bool have_hi = false;
  int same_side = 0;  // consecutive trials that moved the same end of the bracket
  bool last_moved_lo = false;
};

// The next trial's phi: regula falsi inside the bracket (bisection after two moves of one end,
// or when it falls near an end); before there is a hi, extrapolation from lo, overshooting a
// little on purpose. At most kMaxPhi.
double NextPhi(const PressureBracket& b, double target) {
  const PressurePoint& lo = b.lo;
  const PressurePoint& hi = b.hi;
  double phi_next;
  if (b.have_hi) {
    phi_next = lo.phi + (target - lo.pressure) * (hi.phi - lo.phi) / (hi.pressure - lo.pressure);
    const double margin = 0.01 * (hi.phi - lo.phi);
    if (b.same_side >= 2 || !(phi_next > lo.phi + margin && phi_next < hi.phi - margin)) {
      phi_next = 0.5 * (lo.phi + hi.phi);
    }
  } else {
    if (lo.pressure > 0.0 && b.have_prev_lo && lo.pressure > b.prev_lo.pressure) {
      phi_next = lo.phi + (target - lo.pressure) * (lo.phi - b.prev_lo.phi) /
                              (lo.pressure - b.prev_lo.pressure);
    } else if (lo.pressure > 0.0 && b.phi_unjammed > 0.0) {
      // P rises from 0 somewhere after phi_unjammed: the slope through (phi_unjammed, 0)
      // underestimates it, so this step overshoots, which brackets the target.
      phi_next = lo.phi + (target - lo.pressure) * (lo.phi - b.phi_unjammed) / lo.pressure;
    } else {
      phi_next = lo.phi + kPhiStep;
    }
    // Overshoot a little on purpose: a bracket is worth more than a near miss from below.
    phi_next = lo.phi + 1.05 * (phi_next - lo.phi);
    phi_next = std::clamp(phi_next, lo.phi + 0.01 * kPhiStep, lo.phi + 2.0 * kPhiStep);
  }
  return std::min(phi_next, kMaxPhi);
}

// A trial below the target becomes lo. hi was measured from an older state: if lo has since
// rearranged onto a softer branch (the line through the last two lo points stays below the
// target at hi), or the bracket has collapsed onto hi, it no longer brackets: it is dropped, to
// extrapolate again.
void MoveLo(const PressurePoint& point, double target, PressureBracket* b) {
  if (b->lo.pressure > 0.0) {
    b->prev_lo = b->lo;
    b->have_prev_lo = true;
  }
  b->lo = point;
  if (point.pressure == 0.0) b->phi_unjammed = point.phi;
  if (b->have_hi) {
    const PressurePoint& lo = b->lo;
    const PressurePoint& prev_lo = b->prev_lo;
    const PressurePoint& hi = b->hi;
    const bool stale = b->have_prev_lo && lo.pressure > prev_lo.pressure &&
                       lo.pressure + (hi.phi - lo.phi) * (lo.pressure - prev_lo.pressure) /
                                         (lo.phi - prev_lo.phi) <
                           target;
    if (stale || hi.phi - lo.phi < 1e-7) {
      b->have_hi = false;
      b->same_side = 0;
    }
  }
}

// Root of P(phi) = target. P = 0 below jamming and grows about linearly above it (harmonic
// contacts). Every trial compresses the last state below the target (lo), never decompresses:
// a decompressed packing can rearrange and unjam, which would break the bracket. So: step phi
// up from lo until P > target, then regula falsi (Illinois-safeguarded by bisection) inside
// [lo, hi], each trial warm-started from lo's relaxed state. Ends in the state closest to the
// target when none is within the tolerance; returns the last pressure.
double CompressToTarget(Relaxation& r, double target, double pressure) {
  const PackingOptions& options = r.options;
  const double tol = options.pressure_tolerance;
  auto within = [&](double p) { return std::abs(p - target) <= tol * target; };
  PressureBracket b;
  b.lo = {options.phi, pressure};
  b.phi_unjammed = pressure > 0.0 ? -1.0 : options.phi;
  SoftDisks lo_state = r.disks;
  double lo_scale = r.scale;
  SoftDisks best_state = r.disks;  // closest to the target so far
  double best_scale = r.scale, best_error = std::abs(pressure - target);
  bool done = false;
  for (int stage = 1; stage < options.max_compression_stages && !done; ++stage) {
    const double phi_next = NextPhi(b, target);
    r.disks = lo_state;
    r.scale = lo_scale;
    pressure = r.Relax(std::sqrt(options.phi / phi_next));
    const PressurePoint point{phi_next, pressure};
    if (std::abs(pressure - target) < best_error) {
      best_error = std::abs(pressure - target);
      best_state = r.disks;
      best_scale = r.scale;
    }
    if (within(pressure)) break;
    const bool moved_lo = pressure < target;
    b.same_side = (stage > 1 && moved_lo == b.last_moved_lo) ? b.same_side + 1 : 1;
    b.last_moved_lo = moved_lo;
    if (moved_lo) {
      MoveLo(point, target, &b);
      lo_state = r.disks;
      lo_scale = r.scale;
    } else {
      b.hi = point;
      b.have_hi = true;
    }
    done = phi_next >= kMaxPhi;
  }
  if (!within(pressure)) {
    r.disks = best_state;
    r.scale = best_scale;
  }
  return pressure;
}

// The scene of the relaxed packing, centred in the image, with its report's figures.
Scene PackingScene(const PackingOptions& options,
                   const std::vector<double>& radius,
                   const std::vector<double>& theta,
                   const Relaxation& r,
                   double target,
                   PackingReport* report) {
  const int n = options.grains;
  const ContactNetwork net = MeasureContacts(r.disks);
  const double cx = 0.5 * (options.width_px - 1);
  const double cy = 0.5 * (options.height_px - 1);
  Scene scene;
  scene.image.width = options.width_px;
  scene.image.height = options.height_px;
  scene.image.px_per_mm = options.px_per_mm;
  scene.white = WhiteImageSpec{};
  scene.polarized = PolarizedImageSpec{};
  scene.uv = UvImageSpec{};
  scene.grains.resize(n);
  for (int i = 0; i < n; ++i) {
    Grain& grain = scene.grains[i];
    grain.id = i;
    grain.radius_px = radius[i];
    grain.theta_rad = theta[i];
  }
  StoreRelaxedState(r.disks, net, cx, cy, r.k, &scene, report);
  report->phi_final = r.PhiOf(r.scale);
  report->target_pressure_reached =
      target == 0.0 || std::abs(net.mean_pressure - target) <= options.pressure_tolerance * target;
  return scene;
}

}  // namespace

PackingResult MakePacking(const PackingOptions& options) {
  options.Check();
  const Geometry g = ComputeGeometry(options);
  const int n = options.grains;
  std::mt19937_64 rng(options.seed);
  const std::vector<double> radius = GrainRadii(g, n, rng);
  std::vector<double> theta;
  SoftDisks disks = PlaceGrains(g, radius, rng, &theta);

  PackingReport report;
  report.small_grains = g.n_small;
  report.large_grains = g.n_large;
  report.small_radius_px = g.r_small_px;
  report.large_radius_px = g.r_large_px;
  report.phi_requested = options.phi;
  report.converged = true;

  const double k = options.stiffness_N_per_m;
  const double target = options.pressure_N_per_m / k;  // dimensionless, sum(overlap) / (2 pi R)
  Relaxation relaxation{options, disks, report, k, 1.0};
  const double tol = options.pressure_tolerance;
  const double pressure = relaxation.Relax(1.0);
  if (options.protocol == PackingProtocol::kCompress && target > 0.0 &&
      pressure < target * (1.0 - tol)) {
    CompressToTarget(relaxation, target, pressure);
  }
  Scene scene = PackingScene(options, radius, theta, relaxation, target, &report);
  return {std::move(scene), report};
}

void RelaxOptions::Check() const {
  if (!(stiffness_N_per_m > 0.0 && std::isfinite(stiffness_N_per_m))) {
    ThrowOptionError("RelaxOptions", "stiffness_N_per_m", FormatValue(stiffness_N_per_m), "> 0");
  }
  if (!(force_tolerance > 0.0 && force_tolerance <= 1e-2)) {
    ThrowOptionError("RelaxOptions", "force_tolerance", FormatValue(force_tolerance),
                     "in (0, 0.01]");
  }
  if (max_iterations < 1) {
    ThrowOptionError("RelaxOptions", "max_iterations", std::to_string(max_iterations), ">= 1");
  }
}

PackingReport RelaxScene(const RelaxOptions& options, Scene* scene) {
  options.Check();
  if (!scene->cell) {
    throw std::invalid_argument("RelaxScene: the scene has no cell: the walls are needed");
  }
  if (scene->grains.empty()) throw std::invalid_argument("RelaxScene: the scene has no grains");
  const Cell& cell = *scene->cell;
  const double hx = 0.5 * (cell.x_right - cell.x_left);
  const double hy = 0.5 * (cell.y_bottom - cell.y_top);
  if (!(hx > 0.0 && hy > 0.0 && std::isfinite(hx) && std::isfinite(hy))) {
    throw std::invalid_argument(
        "RelaxScene: the cell must have x_right > x_left and y_bottom > "
        "y_top");
  }
  const double cx = 0.5 * (cell.x_left + cell.x_right);
  const double cy = 0.5 * (cell.y_top + cell.y_bottom);
  const int n = static_cast<int>(scene->grains.size());
  std::vector<double> radius(n);
  double grain_area = 0.0;
  for (int i = 0; i < n; ++i) {
    const Grain& g = scene->grains[i];
    if (!(g.radius_px > 0.0) || !std::isfinite(g.x_px) || !std::isfinite(g.y_px)) {
      throw std::invalid_argument("RelaxScene: grain " + std::to_string(g.id) +
                                  ": needs a finite centre and a radius > 0");
    }
    radius[i] = g.radius_px;
    grain_area += kPi * g.radius_px * g.radius_px;
  }
  SoftDisks disks(radius, hx, hy);
  for (int i = 0; i < n; ++i) {
    disks.SetPosition(i, scene->grains[i].x_px - cx, scene->grains[i].y_px - cy);
  }
  const SoftDisks::RelaxResult relaxed =
      disks.Relax(options.max_iterations, options.force_tolerance);
  const ContactNetwork net = MeasureContacts(disks);
  PackingReport report;
  const auto [r_min, r_max] = std::minmax_element(radius.begin(), radius.end());
  report.small_radius_px = *r_min;
  report.large_radius_px = *r_max;
  for (const double r : radius) {
    if (*r_max > *r_min && r > 0.5 * (*r_min + *r_max)) {
      ++report.large_grains;
    } else {
      ++report.small_grains;
    }
  }
  report.phi_requested = grain_area / (4.0 * hx * hy);
  report.phi_final = report.phi_requested;
  report.fire_iterations = relaxed.iterations;
  report.stages = 1;
  report.converged = relaxed.converged;
  StoreRelaxedState(disks, net, cx, cy, options.stiffness_N_per_m, scene, &report);
  return report;
}

}  // namespace fringe
