#include "imaging/synthetic/crowded_frame.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "imaging/circle_coverage.h"
#include "imaging/synthetic/effects.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Virtual cell margin beyond the image on every side, in large-grain radii: four diameters, so
// that with the window shifted by up to kMaxShiftRadii the nearest wall is still three diameters
// from the image (the layering of a frictionless packing against a flat wall decays within ~2).
constexpr double kMarginRadii = 8.0;
constexpr double kMaxShiftRadii = 2.0;
constexpr int kShiftSteps = 9;  // window shifts per axis tried, over [-2, 2] large radii
// Unloaded frames: the largest dilation of the centres that brings a dense window to the request
// (gaps open by <= 4% of a centre distance), the window density aimed at (the middle of the
// accepted range [1, kMaxDilation^2] x request), and the bisection steps (2^-30 of the range).
constexpr double kMaxDilation = 1.04;
constexpr double kDilationAim = 1.04;
constexpr int kDilationSteps = 30;
// The packing must fit its image with a 2% margin a side (PackingOptions::Check): leave 2.5%.
constexpr double kPackingFit = 0.95;
constexpr double kMaxPhiCell = 0.95;  // cell fractions tried stay in [0.3, 0.95]

[[noreturn]] void Fail(const std::string& field,
                       const std::string& value,
                       const std::string& bound) {
  ThrowOptionError("CrowdedFrameOptions", field, value, bound);
}

void CheckColour(const std::vector<double>& colour, const char* field) {
  if (colour.size() != 1 && colour.size() != 3) {
    Fail(field, std::to_string(colour.size()) + " values", "1 (gray) or 3 (RGB) values");
  }
  for (double v : colour) {
    if (!(v >= 0.0 && v <= 1.0)) Fail(field, FormatValue(v), "in [0, 1] (every value)");
  }
}

// The image rectangle, px: pixel centres on integers.
struct Rect {
  double x0, y0, x1, y1;
};
Rect ImageRect(const Scene& s) { return {-0.5, -0.5, s.image.width - 0.5, s.image.height - 0.5}; }

bool DiskMeetsRect(double x, double y, double r, const Rect& rect) {
  const double dx = std::max({rect.x0 - x, 0.0, x - rect.x1});
  const double dy = std::max({rect.y0 - y, 0.0, y - rect.y1});
  return dx * dx + dy * dy < r * r;
}

// Area of the lens where two disks overlap (0 if they do not).
double LensArea(double r1, double r2, double d) {
  if (d >= r1 + r2) return 0.0;
  if (d <= std::abs(r1 - r2)) return kPi * std::min(r1, r2) * std::min(r1, r2);
  const double a1 = std::acos(std::clamp((d * d + r1 * r1 - r2 * r2) / (2 * d * r1), -1.0, 1.0));
  const double a2 = std::acos(std::clamp((d * d + r2 * r2 - r1 * r1) / (2 * d * r2), -1.0, 1.0));
  const double k = (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2);
  return r1 * r1 * a1 + r2 * r2 * a2 - 0.5 * std::sqrt(std::max(k, 0.0));
}

// Calls visit(i, j) for every pair of overlapping grains (i < j), via a uniform grid.
template <typename Visit>
void ForEachOverlappingPair(const std::vector<Grain>& grains, Visit&& visit) {
  if (grains.empty()) return;
  double r_max = 0.0, x_min = std::numeric_limits<double>::infinity(), y_min = x_min;
  for (const Grain& g : grains) {
    r_max = std::max(r_max, g.radius_px);
    x_min = std::min(x_min, g.x_px);
    y_min = std::min(y_min, g.y_px);
  }
  const double bin = 2.0 * r_max;
  // Bins from -1 (the neighbours of bin 0) up: shifted by one so the key packs two unsigned words.
  auto key = [](long long bx, long long by) {
    return (static_cast<std::uint64_t>(bx + 1) << 32) | static_cast<std::uint32_t>(by + 1);
  };
  std::unordered_map<std::uint64_t, std::vector<int>> bins;
  for (size_t i = 0; i < grains.size(); ++i) {
    const long long bx = static_cast<long long>((grains[i].x_px - x_min) / bin);
    const long long by = static_cast<long long>((grains[i].y_px - y_min) / bin);
    bins[key(bx, by)].push_back(static_cast<int>(i));
  }
  for (size_t i = 0; i < grains.size(); ++i) {
    const Grain& a = grains[i];
    const long long bx = static_cast<long long>((a.x_px - x_min) / bin);
    const long long by = static_cast<long long>((a.y_px - y_min) / bin);
    for (long long cy = by - 1; cy <= by + 1; ++cy) {
      for (long long cx = bx - 1; cx <= bx + 1; ++cx) {
        const auto it = bins.find(key(cx, cy));
        if (it == bins.end()) continue;
        for (int j : it->second) {
          if (j <= static_cast<int>(i)) continue;
          const Grain& b = grains[j];
          const double d = std::hypot(b.x_px - a.x_px, b.y_px - a.y_px);
          if (d < a.radius_px + b.radius_px) visit(static_cast<int>(i), j, d);
        }
      }
    }
  }
}

// The lens where two soft disks overlap, placed at the midpoint of its chord.
struct Lens {
  double x, y, area;
};

std::vector<Lens> Lenses(const std::vector<Grain>& grains) {
  std::vector<Lens> lenses;
  ForEachOverlappingPair(grains, [&](int i, int j, double d) {
    const Grain& a = grains[i];
    const Grain& b = grains[j];
    if (d <= 0.0) return;
    const double t = (d * d + a.radius_px * a.radius_px - b.radius_px * b.radius_px) / (2 * d * d);
    lenses.push_back({a.x_px + t * (b.x_px - a.x_px), a.y_px + t * (b.y_px - a.y_px),
                      LensArea(a.radius_px, b.radius_px, d)});
  });
  return lenses;
}

// Grain area in `rect` with the grains shifted by (dx, dy): exact disk parts, each lens counted
// once (taken as inside when its chord midpoint is).
double GrainAreaInRect(const std::vector<Grain>& grains,
                       const std::vector<Lens>& lenses,
                       double dx,
                       double dy,
                       const Rect& rect) {
  double area = 0.0;
  for (const Grain& g : grains) {
    const double x = g.x_px + dx, y = g.y_px + dy;
    if (!DiskMeetsRect(x, y, g.radius_px, rect)) continue;
    area += DiskRectangleArea(x, y, g.radius_px, rect.x0, rect.y0, rect.x1, rect.y1);
  }
  for (const Lens& l : lenses) {
    const double x = l.x + dx, y = l.y + dy;
    if (x >= rect.x0 && x <= rect.x1 && y >= rect.y0 && y <= rect.y1) area -= l.area;
  }
  return area;
}

// Grains dilated by `scale` about (cx, cy) (centres only; radii kept).
std::vector<Grain> Dilated(const std::vector<Grain>& grains, double scale, double cx, double cy) {
  std::vector<Grain> out = grains;
  for (Grain& g : out) {
    g.x_px = cx + scale * (g.x_px - cx);
    g.y_px = cy + scale * (g.y_px - cy);
  }
  return out;
}

// Chord of the disk along the line coord = c (coord: y for a horizontal edge, x for a vertical
// one), clipped to [lo, hi]; empty when lo >= hi.
std::pair<double, double> Chord(
    double along, double across, double r, double c, double lo, double hi) {
  const double d = c - across;
  if (std::abs(d) >= r) return {0.0, 0.0};
  const double h = std::sqrt(r * r - d * d);
  return {std::max(lo, along - h), std::min(hi, along + h)};
}

double UnionLength(std::vector<std::pair<double, double>> intervals) {
  std::sort(intervals.begin(), intervals.end());
  double total = 0.0, start = 0.0, end = -std::numeric_limits<double>::infinity();
  for (const auto& [a, b] : intervals) {
    if (b <= a) continue;
    if (a > end) {
      if (end > start) total += end - start;
      start = a;
      end = b;
    } else {
      end = std::max(end, b);
    }
  }
  if (end > start) total += end - start;
  return total;
}

// Chords of the scene's grains along the four edges: left, right, top, bottom.
std::vector<std::vector<std::pair<double, double>>> EdgeChords(const Scene& scene) {
  const Rect rect = ImageRect(scene);
  std::vector<std::vector<std::pair<double, double>>> edges(4);
  for (const Grain& g : scene.grains) {
    edges[0].push_back(Chord(g.y_px, g.x_px, g.radius_px, rect.x0, rect.y0, rect.y1));
    edges[1].push_back(Chord(g.y_px, g.x_px, g.radius_px, rect.x1, rect.y0, rect.y1));
    edges[2].push_back(Chord(g.x_px, g.y_px, g.radius_px, rect.y0, rect.x0, rect.x1));
    edges[3].push_back(Chord(g.x_px, g.y_px, g.radius_px, rect.y1, rect.x0, rect.x1));
  }
  return edges;
}

// The packing behind a frame: a kFixed FIRE packing of the bidisperse mix in a cell of the image
// plus the margin, at the cell packing fraction `phi_cell`.
// Attempt k (from 0) uses its own seed: an unjammed packing of a few hundred grains has density
// fluctuations of several per cent over a small window, and a packing remade from the same seed
// keeps them.
PackingResult MakeVirtualPacking(const CrowdedFrameOptions& o, double phi_cell, int attempt) {
  const double margin = kMarginRadii * o.large_radius_px;
  const double cell_w = o.width_px + 2.0 * margin, cell_h = o.height_px + 2.0 * margin;
  const double spl = o.small_per_large;
  const double mean_area =
      kPi * (spl * o.small_radius_px * o.small_radius_px + o.large_radius_px * o.large_radius_px) /
      (1.0 + spl);
  PackingOptions p;
  p.grains = std::max(1, static_cast<int>(std::lround(phi_cell * cell_w * cell_h / mean_area)));
  p.phi = phi_cell;
  p.seed = o.seed + 0x9E3779B97F4A7C15ull * static_cast<std::uint64_t>(attempt);
  p.width_px = static_cast<int>(std::ceil(cell_w / kPackingFit)) + 1;
  p.height_px = static_cast<int>(std::ceil(cell_h / kPackingFit)) + 1;
  p.px_per_mm = o.px_per_mm;
  p.small_diameter_mm = 2.0 * o.small_radius_px / o.px_per_mm;
  p.diameter_ratio = o.large_radius_px / o.small_radius_px;
  p.small_per_large = spl;
  p.protocol = PackingProtocol::kFixed;
  p.pressure_N_per_m = 0.0;
  return MakePacking(p);
}

}  // namespace

void CrowdedFrameOptions::Check() const {
  if (width_px < 16 || width_px > 60000) Fail("width_px", std::to_string(width_px), "in 16..60000");
  if (height_px < 16 || height_px > 60000) {
    Fail("height_px", std::to_string(height_px), "in 16..60000");
  }
  if (!(px_per_mm > 0.0 && std::isfinite(px_per_mm))) {
    Fail("px_per_mm", FormatValue(px_per_mm), "> 0");
  }
  if (!(small_radius_px >= 2.0 && small_radius_px <= 2000.0)) {
    Fail("small_radius_px", FormatValue(small_radius_px), "in [2, 2000]");
  }
  if (!(large_radius_px >= small_radius_px && large_radius_px <= 10.0 * small_radius_px)) {
    Fail("large_radius_px", FormatValue(large_radius_px),
         "in [small_radius_px, 10 x small_radius_px] = [" + FormatValue(small_radius_px) + ", " +
             FormatValue(10.0 * small_radius_px) + "]");
  }
  if (!(small_per_large >= 0.0 && small_per_large <= 1000.0)) {
    Fail("small_per_large", FormatValue(small_per_large), "in [0, 1000]");
  }
  if (!(phi_in_view >= 0.5 && phi_in_view <= 0.9)) {
    Fail("phi_in_view", FormatValue(phi_in_view), "in [0.5, 0.9]");
  }
  if (!(phi_tolerance >= 1e-4 && phi_tolerance <= 0.05)) {
    Fail("phi_tolerance", FormatValue(phi_tolerance), "in [0.0001, 0.05]");
  }
  if (max_attempts < 1 || max_attempts > 20) {
    Fail("max_attempts", std::to_string(max_attempts), "in 1..20");
  }
  if (loaded && phi_in_view < kMinLoadedPhiInView) {
    Fail("phi_in_view", FormatValue(phi_in_view),
         "at least " + FormatValue(kMinLoadedPhiInView) +
             " when loaded (frictionless disks carry forces only when jammed)");
  }
  if (!(pressure_N_per_m > 0.0 && pressure_N_per_m <= 1e6)) {
    Fail("pressure_N_per_m", FormatValue(pressure_N_per_m), "in (0, 1e6]");
  }
  if (!white && !polarized && !uv) Fail("white", "false", "true if polarized and uv are false");
  if (bit_depth != 8 && bit_depth != 16 && bit_depth != 32) {
    Fail("bit_depth", std::to_string(bit_depth), "8, 16 or 32");
  }
  CheckColour(background, "background");
  CheckColour(grain, "grain");
  if (grain.size() != background.size()) {
    Fail("grain", std::to_string(grain.size()) + " values",
         "as many values as background (" + std::to_string(background.size()) + ")");
  }
  if (!(polarized_background <= 1.0)) {
    Fail("polarized_background", FormatValue(polarized_background), "<= 1 (< 0: the default)");
  }
  if (!(rim_width_px >= 0.0 && rim_width_px <= small_radius_px)) {
    Fail("rim_width_px", FormatValue(rim_width_px),
         "0 (no rim) or in (0, small_radius_px = " + FormatValue(small_radius_px) + "]");
  }
  if (!(rim_level >= 0.0 && rim_level <= 1.0)) {
    Fail("rim_level", FormatValue(rim_level), "in [0, 1]");
  }
  if (!(illumination_amplitude >= -1.0 && illumination_amplitude <= 1.0)) {
    Fail("illumination_amplitude", FormatValue(illumination_amplitude), "in [-1, 1]");
  }
  if (!(illumination_direction_rad >= -10.0 && illumination_direction_rad <= 10.0)) {
    Fail("illumination_direction_rad", FormatValue(illumination_direction_rad), "in [-10, 10]");
  }
  if (!(vignette_strength >= 0.0 && vignette_strength <= 1.0)) {
    Fail("vignette_strength", FormatValue(vignette_strength), "in [0, 1]");
  }
  if (!(blur_sigma_px >= 0.0 && blur_sigma_px <= 100.0)) {
    Fail("blur_sigma_px", FormatValue(blur_sigma_px), "in [0, 100]");
  }
  if (!(noise_sigma >= 0.0 && noise_sigma <= 1.0)) {
    Fail("noise_sigma", FormatValue(noise_sigma), "in [0, 1]");
  }
  // The virtual packing behind the frame must be a valid PackingOptions.
  const double margin = 2.0 * kMarginRadii * large_radius_px;
  const double limit = kPackingFit * (65535 - 1) - margin;
  if (width_px > limit) {
    Fail("width_px", std::to_string(width_px),
         "at most " + FormatValue(std::floor(limit)) + " with large_radius_px " +
             FormatValue(large_radius_px) + " (the virtual cell adds 8 large radii a side)");
  }
  if (height_px > limit) {
    Fail("height_px", std::to_string(height_px),
         "at most " + FormatValue(std::floor(limit)) + " with large_radius_px " +
             FormatValue(large_radius_px) + " (the virtual cell adds 8 large radii a side)");
  }
  const double grains = kMaxPhiCell * (width_px + margin) * (height_px + margin) /
                        (kPi * small_radius_px * small_radius_px);
  if (grains > 1e6) {
    Fail("small_radius_px", FormatValue(small_radius_px),
         "large enough that the virtual cell holds at most 10^6 grains (it would hold up to " +
             FormatValue(std::round(grains)) + ")");
  }
}

nlohmann::json CrowdedFrameOptionsToJson(const CrowdedFrameOptions& o) {
  return {{"width_px", o.width_px},
          {"height_px", o.height_px},
          {"px_per_mm", o.px_per_mm},
          {"small_radius_px", o.small_radius_px},
          {"large_radius_px", o.large_radius_px},
          {"small_per_large", o.small_per_large},
          {"phi_in_view", o.phi_in_view},
          {"phi_tolerance", o.phi_tolerance},
          {"max_attempts", o.max_attempts},
          {"seed", o.seed},
          {"loaded", o.loaded},
          {"pressure_N_per_m", o.pressure_N_per_m},
          {"white", o.white},
          {"polarized", o.polarized},
          {"uv", o.uv},
          {"bit_depth", o.bit_depth},
          {"background", o.background},
          {"grain", o.grain},
          {"field", ToString(o.field)},
          {"polarized_background", o.polarized_background},
          {"rim_width_px", o.rim_width_px},
          {"rim_level", o.rim_level},
          {"illumination_amplitude", o.illumination_amplitude},
          {"illumination_direction_rad", o.illumination_direction_rad},
          {"vignette_strength", o.vignette_strength},
          {"blur_sigma_px", o.blur_sigma_px},
          {"noise_sigma", o.noise_sigma}};
}

CrowdedFrameOptions CrowdedFrameOptionsFromJson(const nlohmann::json& json,
                                                const std::string& source) {
  // Types and unknown keys here; ranges are Check()'s.
  JsonObjectReader r(json, "", source);
  const CrowdedFrameOptions d;
  constexpr int kIntMax = std::numeric_limits<int>::max();
  CrowdedFrameOptions o;
  o.width_px = r.Integer("width_px", d.width_px, -kIntMax, kIntMax);
  o.height_px = r.Integer("height_px", d.height_px, -kIntMax, kIntMax);
  o.px_per_mm = r.Number("px_per_mm", d.px_per_mm, Bounds::Any());
  o.small_radius_px = r.Number("small_radius_px", d.small_radius_px, Bounds::Any());
  o.large_radius_px = r.Number("large_radius_px", d.large_radius_px, Bounds::Any());
  o.small_per_large = r.Number("small_per_large", d.small_per_large, Bounds::Any());
  o.phi_in_view = r.Number("phi_in_view", d.phi_in_view, Bounds::Any());
  o.phi_tolerance = r.Number("phi_tolerance", d.phi_tolerance, Bounds::Any());
  o.max_attempts = r.Integer("max_attempts", d.max_attempts, -kIntMax, kIntMax);
  o.seed = r.Unsigned("seed", d.seed);
  o.loaded = r.Bool("loaded", d.loaded);
  o.pressure_N_per_m = r.Number("pressure_N_per_m", d.pressure_N_per_m, Bounds::Any());
  o.white = r.Bool("white", d.white);
  o.polarized = r.Bool("polarized", d.polarized);
  o.uv = r.Bool("uv", d.uv);
  o.bit_depth = r.Integer("bit_depth", d.bit_depth, -kIntMax, kIntMax);
  o.background = r.Numbers("background", d.background, Bounds::Any(), 1, 3);
  o.grain = r.Numbers("grain", d.grain, Bounds::Any(), 1, 3);
  o.field = FieldFromString(r.Choice("field", ToString(d.field), {"dark", "bright"}));
  o.polarized_background = r.Number("polarized_background", d.polarized_background, Bounds::Any());
  o.rim_width_px = r.Number("rim_width_px", d.rim_width_px, Bounds::Any());
  o.rim_level = r.Number("rim_level", d.rim_level, Bounds::Any());
  o.illumination_amplitude =
      r.Number("illumination_amplitude", d.illumination_amplitude, Bounds::Any());
  o.illumination_direction_rad =
      r.Number("illumination_direction_rad", d.illumination_direction_rad, Bounds::Any());
  o.vignette_strength = r.Number("vignette_strength", d.vignette_strength, Bounds::Any());
  o.blur_sigma_px = r.Number("blur_sigma_px", d.blur_sigma_px, Bounds::Any());
  o.noise_sigma = r.Number("noise_sigma", d.noise_sigma, Bounds::Any());
  r.Finish();
  return o;
}

nlohmann::json CrowdedFrameReportToJson(const CrowdedFrameReport& r) {
  return {{"phi_in_view", r.phi_in_view},
          {"border_grain_fraction", r.border_grain_fraction},
          {"grains", r.grains},
          {"grains_cut_left", r.grains_cut_left},
          {"grains_cut_right", r.grains_cut_right},
          {"grains_cut_top", r.grains_cut_top},
          {"grains_cut_bottom", r.grains_cut_bottom},
          {"loaded_grains", r.loaded_grains},
          {"mean_pressure_N_per_m", r.mean_pressure_N_per_m},
          {"attempts", r.attempts},
          {"phi_within_tolerance", r.phi_within_tolerance},
          {"packing", PackingReportToJson(r.packing)}};
}

double GrainAreaFractionInView(const Scene& scene) {
  const Rect rect = ImageRect(scene);
  return GrainAreaInRect(scene.grains, Lenses(scene.grains), 0.0, 0.0, rect) /
         ((rect.x1 - rect.x0) * (rect.y1 - rect.y0));
}

double BorderGrainFraction(const Scene& scene) {
  double covered = 0.0;
  for (auto& edge : EdgeChords(scene)) covered += UnionLength(std::move(edge));
  return covered / (2.0 * (scene.image.width + scene.image.height));
}

namespace {

// The image's rectangle for options `o`: pixel centres on integers.
Rect ViewOf(const CrowdedFrameOptions& o) {
  return {-0.5, -0.5, o.width_px - 0.5, o.height_px - 0.5};
}

// The packing whose best window comes nearest the request, the shift that takes that window
// into view, and the packings made.
struct BestWindow {
  PackingResult packing;
  double dx = 0.0, dy = 0.0;
  int attempts = 0;
};

// Packings at a corrected cell fraction until the best window meets the tolerance. A loaded
// frame takes the window closest to the request. An unloaded one (no forces to keep) wants a
// window at most kMaxDilation^2 denser than the request, then dilates the centres about the
// image centre until phi in view is the request: it only opens gaps.
BestWindow FindWindow(const CrowdedFrameOptions& o) {
  const int w = o.width_px, h = o.height_px;
  const Rect view = ViewOf(o);
  const double view_area = static_cast<double>(w) * h;
  const double max_shift = kMaxShiftRadii * o.large_radius_px;
  const double target = o.loaded ? o.phi_in_view : kDilationAim * o.phi_in_view;
  auto window_error = [&](double phi) {
    if (o.loaded) return std::abs(phi - o.phi_in_view);
    const double hi = kMaxDilation * kMaxDilation * o.phi_in_view;
    return phi < o.phi_in_view ? o.phi_in_view - phi : std::max(0.0, phi - hi);
  };
  BestWindow best;
  double best_error = std::numeric_limits<double>::infinity();
  double phi_cell = o.phi_in_view;
  int& attempts = best.attempts;
  while (attempts < o.max_attempts && best_error > o.phi_tolerance) {
    PackingResult packing = MakeVirtualPacking(o, phi_cell, attempts);
    ++attempts;
    const std::vector<Lens> lenses = Lenses(packing.scene.grains);
    const Cell& cell = packing.report.cell;
    // Shift taking the cell centre to the image centre; the window moves by (sx, sy) about it.
    const double cx = 0.5 * (cell.x_left + cell.x_right), cy = 0.5 * (cell.y_top + cell.y_bottom);
    double phi_sum = 0.0;
    int windows = 0;
    double attempt_error = std::numeric_limits<double>::infinity(), attempt_dx = 0, attempt_dy = 0;
    for (int a = 0; a < kShiftSteps; ++a) {
      for (int b = 0; b < kShiftSteps; ++b) {
        const double sx = max_shift * (2.0 * a / (kShiftSteps - 1) - 1.0);
        const double sy = max_shift * (2.0 * b / (kShiftSteps - 1) - 1.0);
        const double dx = 0.5 * (w - 1) - cx + sx, dy = 0.5 * (h - 1) - cy + sy;
        const double phi = GrainAreaInRect(packing.scene.grains, lenses, dx, dy, view) / view_area;
        phi_sum += phi;
        ++windows;
        if (window_error(phi) < attempt_error) {
          attempt_error = window_error(phi);
          attempt_dx = dx;
          attempt_dy = dy;
        }
      }
    }
    if (attempt_error < best_error) {
      best_error = attempt_error;
      best.dx = attempt_dx;
      best.dy = attempt_dy;
      best.packing = std::move(packing);
    }
    // The mean over windows estimates the in-view fraction this cell fraction gives.
    phi_cell = std::clamp(phi_cell + (target - phi_sum / windows), 0.3, kMaxPhiCell);
  }
  return best;
}

// An unloaded frame's centres dilated about the image centre until phi in view is the request.
// Bisection on the dilation: phi(1) >= request >= phi(kMaxDilation) when the window is in
// range; otherwise the nearer end.
void DilateToRequest(const CrowdedFrameOptions& o, std::vector<Grain>* placed) {
  const int w = o.width_px, h = o.height_px;
  const Rect view = ViewOf(o);
  const double view_area = static_cast<double>(w) * h;
  const double cx = 0.5 * (w - 1), cy = 0.5 * (h - 1);
  auto phi_at = [&](double scale) {
    const std::vector<Grain> g = Dilated(*placed, scale, cx, cy);
    return GrainAreaInRect(g, Lenses(g), 0.0, 0.0, view) / view_area;
  };
  double lo = 1.0, hi = kMaxDilation;
  if (phi_at(lo) > o.phi_in_view) {
    if (phi_at(hi) >= o.phi_in_view) {
      lo = hi;
    } else {
      for (int it = 0; it < kDilationSteps; ++it) {
        const double mid = 0.5 * (lo + hi);
        (phi_at(mid) > o.phi_in_view ? lo : hi) = mid;
      }
    }
    *placed = Dilated(*placed, lo, cx, cy);
  }
}

// The window: grains meeting the image, renumbered 0..n-1 in packing order (new_id: packing id
// -> scene id).
Scene WindowScene(const CrowdedFrameOptions& o,
                  const std::vector<Grain>& all,
                  std::unordered_map<int, int>* new_id) {
  const Rect view = ViewOf(o);
  Scene scene;
  scene.image = {o.width_px, o.height_px, o.px_per_mm};
  for (const Grain& g : all) {
    const double x = g.x_px, y = g.y_px;
    if (!DiskMeetsRect(x, y, g.radius_px, view)) continue;
    Grain kept = g;
    kept.x_px = x;
    kept.y_px = y;
    kept.id = static_cast<int>(scene.grains.size());
    (*new_id)[g.id] = kept.id;
    scene.grains.push_back(std::move(kept));
  }
  return scene;
}

// Contacts: kept whole (balance), partners renumbered or -1 when off the image; none if
// unloaded. The margin keeps the walls away from every kept grain. A loaded frame's forces are
// scaled by one common factor to the requested mean pressure.
void KeepContacts(const CrowdedFrameOptions& o,
                  const std::unordered_map<int, int>& new_id,
                  Scene* scene,
                  CrowdedFrameReport* report) {
  int bearing = 0;
  double pressure_sum = 0.0;
  for (Grain& g : scene->grains) {
    if (!o.loaded) {
      g.contacts.clear();
      continue;
    }
    for (Contact& c : g.contacts) {
      if (c.wall != Wall::kNone) {
        throw std::logic_error("MakeCrowdedFrame: a grain in view touches a wall of the cell");
      }
      const auto it = new_id.find(c.partner_id);
      c.partner_id = it == new_id.end() ? -1 : it->second;
    }
    if (g.contacts.size() >= 2) {
      ++bearing;
      pressure_sum += GrainPressureNPerM(g, o.px_per_mm);
    }
  }
  if (o.loaded) {
    if (bearing == 0 || !(pressure_sum > 0.0)) {
      throw std::runtime_error(
          "MakeCrowdedFrame: the packing at phi_in_view " + FormatValue(o.phi_in_view) +
          " carries no force in view (not jammed); raise phi_in_view or set loaded false");
    }
    // One common factor keeps every grain's balance and sets the mean pressure.
    const double factor = o.pressure_N_per_m / (pressure_sum / bearing);
    for (Grain& g : scene->grains) {
      for (Contact& c : g.contacts) c.normal_N *= factor;
    }
    report->mean_pressure_N_per_m = o.pressure_N_per_m;
  }
  for (const Grain& g : scene->grains) report->loaded_grains += g.Loaded();
}

// The images asked for, and the effects: rim, illumination gradient, vignette, blur then noise.
void AddImagesAndEffects(const CrowdedFrameOptions& o, Scene* scene) {
  if (o.white) {
    WhiteImageSpec spec;
    spec.bit_depth = o.bit_depth;
    spec.background = o.background;
    spec.grain = o.grain;
    scene->white = spec;
  }
  if (o.polarized) {
    PolarizedImageSpec spec;
    spec.bit_depth = o.bit_depth;
    spec.field = o.field;
    spec.background_level = o.polarized_background;
    scene->polarized = spec;
    if (o.rim_width_px > 0.0) {
      Effect rim;
      rim.type = EffectType::kRim;
      rim.images = {ImageKind::kPolarized};
      rim.width_px = o.rim_width_px;
      rim.level = o.rim_level;
      scene->effects.push_back(rim);
    }
  }
  if (o.uv) {
    UvImageSpec spec;
    spec.bit_depth = o.bit_depth;
    scene->uv = spec;
  }
  if (o.illumination_amplitude != 0.0) {
    Effect e;
    e.type = EffectType::kIlluminationGradient;
    e.amplitude = o.illumination_amplitude;
    e.direction_rad = o.illumination_direction_rad;
    scene->effects.push_back(e);
  }
  if (o.vignette_strength > 0.0) {
    Effect e;
    e.type = EffectType::kVignette;
    e.strength = o.vignette_strength;
    scene->effects.push_back(e);
  }
  if (o.blur_sigma_px > 0.0 || o.noise_sigma > 0.0) {
    for (const Effect& e : BlurThenNoise(o.blur_sigma_px, o.noise_sigma, o.seed)) {
      if ((e.type == EffectType::kBlur && e.sigma_px > 0.0) ||
          (e.type == EffectType::kGaussianNoise && e.sigma > 0.0)) {
        scene->effects.push_back(e);
      }
    }
  }
}

// The truth of the frame: grains, phi in view, the border fraction, the grains cut per edge.
void MeasureFrame(const CrowdedFrameOptions& o, const Scene& scene, CrowdedFrameReport* report) {
  report->grains = static_cast<int>(scene.grains.size());
  report->phi_in_view = GrainAreaFractionInView(scene);
  report->phi_within_tolerance = std::abs(report->phi_in_view - o.phi_in_view) <= o.phi_tolerance;
  report->border_grain_fraction = BorderGrainFraction(scene);
  const auto edges = EdgeChords(scene);
  int* cut[4] = {&report->grains_cut_left, &report->grains_cut_right, &report->grains_cut_top,
                 &report->grains_cut_bottom};
  for (int e = 0; e < 4; ++e) {
    for (const auto& [a, b] : edges[e]) *cut[e] += b > a;
  }
}

}  // namespace

CrowdedFrame MakeCrowdedFrame(const CrowdedFrameOptions& o) {
  o.Check();
  BestWindow best = FindWindow(o);
  std::vector<Grain> placed = best.packing.scene.grains;
  for (Grain& g : placed) {
    g.x_px += best.dx;
    g.y_px += best.dy;
  }
  if (!o.loaded) DilateToRequest(o, &placed);
  std::unordered_map<int, int> new_id;
  Scene scene = WindowScene(o, placed, &new_id);
  CrowdedFrameReport report;
  report.attempts = best.attempts;
  report.packing = best.packing.report;
  KeepContacts(o, new_id, &scene, &report);
  AddImagesAndEffects(o, &scene);
  ValidateScene(scene, "MakeCrowdedFrame");
  MeasureFrame(o, scene, &report);
  return {std::move(scene), report};
}

Scene CrowdedFrameScene(const CrowdedFrameOptions& options) {
  return MakeCrowdedFrame(options).scene;
}

}  // namespace fringe
