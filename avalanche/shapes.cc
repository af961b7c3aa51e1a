#include "avalanche/shapes.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// P at strain s from the piecewise-linear samples, with `hint` a sample index at or before s.
double PowerAt(const std::vector<double>& strain,
               const std::vector<double>& power,
               size_t* hint,
               double s) {
  size_t i = *hint;
  while (i + 1 < strain.size() && strain[i + 1] <= s) ++i;
  *hint = i;
  if (i + 1 >= strain.size()) return power[i];
  const double t = (s - strain[i]) / (strain[i + 1] - strain[i]);
  return power[i] + std::clamp(t, 0.0, 1.0) * (power[i + 1] - power[i]);
}

}  // namespace

TemporalShapes AverageTemporalShapes(const std::vector<double>& strain,
                                     const GlobalAvalancheResult& global,
                                     const std::vector<double>& edges_in,
                                     int classes,
                                     int points,
                                     bool collapse) {
  if (points < 2) throw std::invalid_argument("AverageTemporalShapes: points must be >= 2");
  TemporalShapes out;
  out.gamma = kNaN;
  const auto& av = global.avalanches;
  std::vector<double> edges = edges_in;
  if (edges.empty() && !av.empty() && classes > 0) {
    double lo = av[0].duration, hi = av[0].duration;
    for (const auto& a : av) {
      lo = std::min(lo, a.duration);
      hi = std::max(hi, a.duration);
    }
    hi *= 1.0 + 1e-9;
    if (!(hi > lo)) hi = lo * (1 + 1e-9) + 1e-300;
    for (int c = 0; c <= classes; ++c) {
      edges.push_back(lo * std::pow(hi / lo, static_cast<double>(c) / classes));
    }
  }
  // γ from ln S on ln D.
  if (collapse) {
    double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (const auto& a : av) {
      if (!(a.duration > 0 && a.size > 0)) continue;
      const double x = std::log(a.duration), y = std::log(a.size);
      n += 1;
      sx += x;
      sy += y;
      sxx += x * x;
      sxy += x * y;
    }
    const double var = n > 0 ? sxx - sx * sx / n : 0;
    if (n < 3) {
      out.flags.push_back("too_few_avalanches");
    } else if (!(var > 1e-12 * std::max(1.0, sxx))) {
      out.flags.push_back("durations_equal");
    } else {
      out.gamma = (sxy - sx * sy / n) / var;
    }
  }
  for (size_t c = 0; c + 1 < edges.size(); ++c) {
    TemporalShape shape;
    shape.d_lo = edges[c];
    shape.d_hi = edges[c + 1];
    shape.t.resize(points);
    for (int k = 0; k < points; ++k) shape.t[k] = static_cast<double>(k) / (points - 1);
    std::vector<double> sum(points, 0.0), sum2(points, 0.0), raw(points, 0.0);
    double sum_d = 0;
    for (const auto& a : av) {
      if (!(a.duration >= shape.d_lo && a.duration < shape.d_hi) || !(a.peak_power > 0)) continue;
      size_t hint = static_cast<size_t>(std::max(a.first_sample - 1, 0));
      for (int k = 0; k < points; ++k) {
        const double p =
            PowerAt(strain, global.power, &hint, a.start_strain + shape.t[k] * a.duration);
        const double r = p / a.peak_power;
        sum[k] += r;
        sum2[k] += r * r;
        raw[k] += p;
      }
      sum_d += a.duration;
      ++shape.count;
    }
    if (shape.count == 0) continue;
    shape.mean_duration = sum_d / shape.count;
    shape.mean.resize(points);
    shape.sd.resize(points);
    for (int k = 0; k < points; ++k) {
      shape.mean[k] = sum[k] / shape.count;
      shape.sd[k] = std::sqrt(std::max(0.0, sum2[k] / shape.count - shape.mean[k] * shape.mean[k]));
    }
    if (collapse && std::isfinite(out.gamma)) {
      shape.collapsed.resize(points);
      const double scale = std::pow(shape.mean_duration, out.gamma - 1.0);
      for (int k = 0; k < points; ++k) shape.collapsed[k] = raw[k] / shape.count / scale;
    }
    out.classes.push_back(shape);
  }
  return out;
}

SpatialShape AverageSpatialShape(const GrainTracks& tracks,
                                 const LocalAvalancheResult& local,
                                 int n_min,
                                 int n_max,
                                 double half_width,
                                 int bins) {
  if (bins < 1 || !(half_width > 0)) {
    throw std::invalid_argument("AverageSpatialShape: bins >= 1 and half_width > 0 needed");
  }
  SpatialShape shape;
  shape.n_min = n_min;
  shape.n_max = n_max;
  shape.bins = bins;
  shape.half_width = half_width;
  shape.density.assign(static_cast<size_t>(bins) * bins, 0.0);
  // Per avalanche in the class: grain -> (Σx, Σy, count) over its active rows.
  std::map<int32_t, std::map<int32_t, std::array<double, 3>>> members;
  for (size_t i = 0; i < local.active_rows.size(); ++i) {
    const size_t r = local.active_rows[i];
    const int32_t id = local.active_avalanche[i];
    const int n = local.avalanches[id].n_grains;
    if (n < n_min || n > n_max) continue;
    if (std::isnan(tracks.x_na_mm[r]) || std::isnan(tracks.y_na_mm[r])) continue;
    auto& m = members[id][tracks.grain[r]];
    m[0] += tracks.x_na_mm[r];
    m[1] += tracks.y_na_mm[r];
    m[2] += 1;
  }
  const double cell = 2 * half_width / bins;
  for (const auto& [id, grains] : members) {
    const LocalAvalanche& a = local.avalanches[id];
    if (std::isnan(a.x_na_mm)) continue;
    ++shape.count;
    for (const auto& [grain, m] : grains) {
      const double dx = m[0] / m[2] - a.x_na_mm, dy = m[1] / m[2] - a.y_na_mm;
      const int ix = static_cast<int>(std::floor((dx + half_width) / cell));
      const int iy = static_cast<int>(std::floor((dy + half_width) / cell));
      if (ix < 0 || iy < 0 || ix >= bins || iy >= bins) continue;
      shape.density[static_cast<size_t>(iy) * bins + ix] += 1.0;
    }
  }
  if (shape.count > 0) {
    for (double& d : shape.density) d /= shape.count * cell * cell;
  }
  return shape;
}

DensityMap AvalancheDensityMap(const GrainTracks& tracks,
                               const std::vector<LocalAvalanche>& avalanches,
                               int nx,
                               int ny,
                               double cycles,
                               const std::vector<double>& extent) {
  if (nx < 1 || ny < 1) throw std::invalid_argument("AvalancheDensityMap: nx, ny must be >= 1");
  DensityMap map;
  map.nx = nx;
  map.ny = ny;
  map.cycles = cycles;
  if (extent.size() == 4) {
    map.x0 = extent[0];
    map.x1 = extent[1];
    map.y0 = extent[2];
    map.y1 = extent[3];
  } else {
    double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
    for (size_t r = 0; r < tracks.rows(); ++r) {
      if (std::isnan(tracks.x_na_mm[r]) || std::isnan(tracks.y_na_mm[r])) continue;
      x0 = std::min(x0, tracks.x_na_mm[r]);
      x1 = std::max(x1, tracks.x_na_mm[r]);
      y0 = std::min(y0, tracks.y_na_mm[r]);
      y1 = std::max(y1, tracks.y_na_mm[r]);
    }
    map.x0 = x0;
    map.x1 = x1;
    map.y0 = y0;
    map.y1 = y1;
  }
  map.density.assign(static_cast<size_t>(nx) * ny, 0.0);
  if (!(map.x1 > map.x0) || !(map.y1 > map.y0)) {
    map.flags.push_back("no_extent");
    return map;
  }
  const double cw = (map.x1 - map.x0) / nx, ch = (map.y1 - map.y0) / ny;
  for (const LocalAvalanche& a : avalanches) {
    if (std::isnan(a.x_na_mm) || std::isnan(a.y_na_mm)) continue;
    const int ix = std::min(nx - 1, static_cast<int>(std::floor((a.x_na_mm - map.x0) / cw)));
    const int iy = std::min(ny - 1, static_cast<int>(std::floor((a.y_na_mm - map.y0) / ch)));
    if (ix < 0 || iy < 0 || a.x_na_mm > map.x1 || a.y_na_mm > map.y1) continue;
    map.density[static_cast<size_t>(iy) * nx + ix] += 1.0;
    ++map.counted;
  }
  double norm = cw * ch;
  if (cycles > 0) {
    norm *= cycles;
  } else {
    map.flags.push_back("cycles_unknown");
  }
  for (double& d : map.density) d /= norm;
  return map;
}

double CountCycles(const std::vector<double>& strain) {
  if (strain.size() < 2) return 0.0;
  double total = 0, lo = strain[0], hi = strain[0];
  for (size_t i = 1; i < strain.size(); ++i) {
    total += std::fabs(strain[i] - strain[i - 1]);
    lo = std::min(lo, strain[i]);
    hi = std::max(hi, strain[i]);
  }
  return hi > lo ? total / (2 * (hi - lo)) : 0.0;
}

}  // namespace fringe
