#include "tracking/linker.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "tracking/point_grid.h"
#include "util/option_util.h"

namespace fringe {
namespace {

[[noreturn]] void Fail(const std::string& field,
                       const std::string& value,
                       const std::string& bound) {
  ThrowOptionError("LinkOptions", field, value, bound);
}

double MedianRadius(std::vector<double> radii) {
  if (radii.empty()) return 0.0;
  const size_t mid = radii.size() / 2;
  std::nth_element(radii.begin(), radii.begin() + mid, radii.end());
  return radii[mid];
}

}  // namespace

std::string ToString(AffineSource source) {
  switch (source) {
    case AffineSource::kAuto:
      return "auto";
    case AffineSource::kWalls:
      return "walls";
    case AffineSource::kFit:
      return "fit";
    case AffineSource::kNone:
      return "none";
    case AffineSource::kBox:
      return "box";
  }
  throw std::logic_error("unknown AffineSource");
}

AffineSource AffineSourceFromString(const std::string& name) {
  return EnumFromName(
      name, {AffineSource::kAuto, AffineSource::kWalls, AffineSource::kFit, AffineSource::kNone},
      "affine source");
}

void LinkOptions::Check() const {
  if (!(gate_px >= 0.0) || !std::isfinite(gate_px)) Fail("gate_px", FormatValue(gate_px), ">= 0");
  if (!(gate_radius_factor > 0.0 && gate_radius_factor <= 10.0)) {
    Fail("gate_radius_factor", FormatValue(gate_radius_factor), "in (0, 10]");
  }
  if (!(fit_ratio > 0.0 && fit_ratio <= 1.0))
    Fail("fit_ratio", FormatValue(fit_ratio), "in (0, 1]");
  if (!(fit_min_spread_px > 0.0) || !std::isfinite(fit_min_spread_px)) {
    Fail("fit_min_spread_px", FormatValue(fit_min_spread_px), "> 0");
  }
  if (!(fit_trim >= 1.0) || !std::isfinite(fit_trim))
    Fail("fit_trim", FormatValue(fit_trim), ">= 1");
  if (!(radius_tolerance > 0.0 && radius_tolerance <= 10.0)) {
    Fail("radius_tolerance", FormatValue(radius_tolerance), "in (0, 10]");
  }
}

Linker::Linker(const LinkOptions& options) : options_(options) { options_.Check(); }

std::vector<int> Linker::Assign(const std::vector<double>& px,
                                const std::vector<double>& py,
                                const std::vector<double>& radius,
                                const std::vector<GrainRecord>& grains,
                                const std::vector<int>& free,
                                double gate,
                                AssignmentStats* stats) {
  const int rows = static_cast<int>(px.size());
  std::vector<int> out(rows, -1);
  if (rows == 0 || free.empty()) return out;
  gx_.resize(free.size());
  gy_.resize(free.size());
  for (size_t k = 0; k < free.size(); ++k) {
    gx_[k] = grains[free[k]].x_px;
    gy_[k] = grains[free[k]].y_px;
  }
  PointGrid grid;
  grid.Build(gx_, gy_, gate);
  std::vector<AssignmentEdge> edges;
  edges.reserve(static_cast<size_t>(rows) + rows / 4);
  for (int r = 0; r < rows; ++r) {
    grid.ForEachWithin(px[r], py[r], gate, [&](int k, double d2) {
      const double rg = grains[free[k]].radius_px;
      if (std::abs(rg - radius[r]) <= options_.radius_tolerance * std::max(rg, radius[r])) {
        edges.push_back({r, k, d2});
      }
    });
  }
  const std::vector<int> cols =
      SolveAssignment(rows, static_cast<int>(free.size()), edges, 0.5 * gate * gate, stats);
  for (int r = 0; r < rows; ++r) {
    if (cols[r] >= 0) out[r] = free[cols[r]];
  }
  return out;
}

Affine Linker::ChooseMap(const std::vector<GrainRecord>& grains,
                         const std::optional<Walls>& walls,
                         const std::string& what,
                         LinkStats* stats) {
  AffineSource source = options_.affine;
  if (source == AffineSource::kAuto) {
    source = last_walls_ && walls ? AffineSource::kWalls : AffineSource::kFit;
  }
  if (source == AffineSource::kWalls) {
    if (!last_walls_ || !walls) {
      throw std::runtime_error(what +
                               ": affine source \"walls\" needs the walls of this step and "
                               "of the previous one in the manifest");
    }
    stats->affine_source = AffineSource::kWalls;
    return AffineFromWalls(*last_walls_, *walls);
  }
  stats->affine_source = AffineSource::kNone;
  if (source == AffineSource::kNone) return Affine::Identity();

  // kFit. First pass: confident links under the previous step's map.
  std::vector<int> direct;
  for (size_t t = 0; t < tracks_.size(); ++t) {
    if (tracks_[t].missed == 0) direct.push_back(static_cast<int>(t));
  }
  if (direct.empty() || grains.empty()) return Affine::Identity();
  stats->affine_source = AffineSource::kFit;
  const double gate = stats->gate_px;
  gx_.resize(grains.size());
  gy_.resize(grains.size());
  for (size_t i = 0; i < grains.size(); ++i) {
    gx_[i] = grains[i].x_px;
    gy_[i] = grains[i].y_px;
  }
  PointGrid grid;
  grid.Build(gx_, gy_, gate);
  std::vector<int> choice(direct.size(), -1), chosen_by(grains.size(), 0);
  for (size_t d = 0; d < direct.size(); ++d) {
    const Track& t = tracks_[direct[d]];
    const double qx = last_map_.X(t.last.x_px, t.last.y_px);
    const double qy = last_map_.Y(t.last.x_px, t.last.y_px);
    int best = -1;
    double d1 = 0.0, d2 = -1.0;  // squared: nearest, second nearest (-1: none)
    grid.ForEachWithin(qx, qy, gate, [&](int i, double dist2) {
      const double rg = grains[i].radius_px, rt = t.last.radius_px;
      if (std::abs(rg - rt) > options_.radius_tolerance * std::max(rg, rt)) return;
      if (best < 0 || dist2 < d1) {
        if (best >= 0) d2 = d1;
        best = i;
        d1 = dist2;
      } else if (d2 < 0.0 || dist2 < d2) {
        d2 = dist2;
      }
    });
    if (best < 0) continue;
    if (d2 >= 0.0 && !(d1 < options_.fit_ratio * options_.fit_ratio * d2)) continue;
    choice[d] = best;
    ++chosen_by[best];
  }
  std::vector<PointPair> pairs;
  for (size_t d = 0; d < direct.size(); ++d) {
    if (choice[d] < 0 || chosen_by[choice[d]] != 1) continue;
    const Track& t = tracks_[direct[d]];
    pairs.push_back({t.last.x_px, t.last.y_px, grains[choice[d]].x_px, grains[choice[d]].y_px});
  }
  const Affine first = FitAffine(pairs, options_.fit_min_spread_px, what + ": first-pass");

  // Second pass: the global assignment under the first fit, then a trimmed refit to all links.
  std::vector<double> px(direct.size()), py(direct.size()), pr(direct.size());
  for (size_t d = 0; d < direct.size(); ++d) {
    const Track& t = tracks_[direct[d]];
    px[d] = first.X(t.last.x_px, t.last.y_px);
    py[d] = first.Y(t.last.x_px, t.last.y_px);
    pr[d] = t.last.radius_px;
  }
  std::vector<int> all(grains.size());
  std::iota(all.begin(), all.end(), 0);
  const std::vector<int> linked = Assign(px, py, pr, grains, all, gate, nullptr);
  pairs.clear();
  std::vector<double> residual2;
  double sum2 = 0.0;
  for (size_t d = 0; d < direct.size(); ++d) {
    if (linked[d] < 0) continue;
    const GrainRecord& g = grains[linked[d]];
    const double r2 = (g.x_px - px[d]) * (g.x_px - px[d]) + (g.y_px - py[d]) * (g.y_px - py[d]);
    residual2.push_back(r2);
    sum2 += r2;
  }
  const double rms = residual2.empty() ? 0.0 : std::sqrt(sum2 / residual2.size());
  const double keep = std::max(options_.fit_trim * rms, 0.02 * gate);
  size_t k = 0;
  for (size_t d = 0; d < direct.size(); ++d) {
    if (linked[d] < 0) continue;
    if (residual2[k++] > keep * keep) continue;
    const Track& t = tracks_[direct[d]];
    pairs.push_back({t.last.x_px, t.last.y_px, grains[linked[d]].x_px, grains[linked[d]].y_px});
  }
  stats->fit_links = static_cast<int>(pairs.size());
  return FitAffine(pairs, options_.fit_min_spread_px, what);
}

LinkResult Linker::Add(const std::vector<GrainRecord>& grains,
                       const std::optional<Walls>& walls,
                       const std::string& what) {
  LinkResult result;
  LinkStats& stats = result.stats;
  const int n = static_cast<int>(grains.size());
  stats.grains = n;
  result.grains.resize(n);

  std::vector<int> direct, bridge;
  for (size_t t = 0; t < tracks_.size(); ++t) {
    (tracks_[t].missed == 0 ? direct : bridge).push_back(static_cast<int>(t));
  }
  std::vector<int> track_of(n, -1);  // index into tracks_
  if (started_) {
    std::vector<double> radii;
    radii.reserve(direct.size());
    for (const int t : direct) radii.push_back(tracks_[t].last.radius_px);
    if (radii.empty()) {
      for (const int t : bridge) radii.push_back(tracks_[t].last.radius_px);
    }
    stats.gate_px = options_.gate_px > 0.0 ? options_.gate_px
                                           : options_.gate_radius_factor * MedianRadius(radii);
    const Affine map = ChooseMap(grains, walls, what, &stats);
    stats.affine = map;
    const double gate = stats.gate_px;

    std::vector<int> free(n);
    std::iota(free.begin(), free.end(), 0);
    std::vector<double> px, py, pr;
    auto link = [&](const std::vector<int>& rows, bool bridged) {
      px.resize(rows.size());
      py.resize(rows.size());
      pr.resize(rows.size());
      for (size_t r = 0; r < rows.size(); ++r) {
        const Track& t = tracks_[rows[r]];
        px[r] = map.X(t.at_x, t.at_y);
        py[r] = map.Y(t.at_x, t.at_y);
        pr[r] = t.last.radius_px;
      }
      AssignmentStats a;
      const std::vector<int> linked = Assign(px, py, pr, grains, free, gate, &a);
      if (!bridged) stats.assignment = a;
      for (size_t r = 0; r < rows.size(); ++r) {
        const int i = linked[r];
        if (i < 0) continue;
        const Track& t = tracks_[rows[r]];
        track_of[i] = rows[r];
        LinkedGrain& out = result.grains[i];
        out.track_id = t.id;
        out.has_previous = true;
        out.bridged = bridged;
        out.previous = t.last;
        out.affine_x_px = px[r];
        out.affine_y_px = py[r];
        ++stats.matched;
        stats.bridged += bridged;
      }
      free.erase(std::remove_if(free.begin(), free.end(), [&](int i) { return track_of[i] >= 0; }),
                 free.end());
    };
    if (gate > 0.0) {
      link(direct, false);
      if (options_.bridge && !bridge.empty() && !free.empty()) link(bridge, true);
    }
    double sum2 = 0.0, max2 = 0.0;
    for (int i = 0; i < n; ++i) {
      if (track_of[i] < 0) continue;
      const LinkedGrain& g = result.grains[i];
      const double dx = grains[i].x_px - g.affine_x_px, dy = grains[i].y_px - g.affine_y_px;
      sum2 += dx * dx + dy * dy;
      max2 = std::max(max2, dx * dx + dy * dy);
    }
    if (stats.matched > 0) {
      stats.max_residual_px = std::sqrt(max2);
      stats.rms_residual_px = std::sqrt(sum2 / stats.matched);
    }
    // Tracks not found: missed once (kept for bridging) or ended.
    std::vector<char> found(tracks_.size(), 0);
    for (int i = 0; i < n; ++i) {
      if (track_of[i] >= 0) found[track_of[i]] = 1;
    }
    std::vector<Track> kept;
    kept.reserve(tracks_.size() + n);
    for (size_t t = 0; t < tracks_.size(); ++t) {
      if (found[t]) continue;
      Track track = tracks_[t];
      if (track.missed == 0) ++stats.lost;
      if (track.missed == 0 && options_.bridge) {
        const double x = map.X(track.at_x, track.at_y), y = map.Y(track.at_x, track.at_y);
        track.at_x = x;
        track.at_y = y;
        track.missed = 1;
        kept.push_back(track);
      } else {
        ++stats.ended;
      }
    }
    for (int i = 0; i < n; ++i) {
      if (track_of[i] < 0) continue;
      Track track = tracks_[track_of[i]];
      track.last = grains[i];
      track.at_x = grains[i].x_px;
      track.at_y = grains[i].y_px;
      track.missed = 0;
      kept.push_back(track);
    }
    tracks_.swap(kept);
    last_map_ = map;
  }
  // New tracks, numbered in the order of the table's ids (then rows).
  std::vector<int> fresh;
  for (int i = 0; i < n; ++i) {
    if (track_of[i] < 0) fresh.push_back(i);
  }
  std::stable_sort(fresh.begin(), fresh.end(),
                   [&](int a, int b) { return grains[a].id < grains[b].id; });
  for (const int i : fresh) {
    Track track;
    track.id = next_id_++;
    track.last = grains[i];
    track.at_x = grains[i].x_px;
    track.at_y = grains[i].y_px;
    tracks_.push_back(track);
    result.grains[i].track_id = track.id;
    ++stats.new_tracks;
  }
  // Keep the live tracks in id order (deterministic scans).
  std::sort(tracks_.begin(), tracks_.end(),
            [](const Track& a, const Track& b) { return a.id < b.id; });
  last_walls_ = walls;
  started_ = true;
  return result;
}

}  // namespace fringe
