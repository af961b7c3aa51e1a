#include "pipeline/calibration_report.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pipeline/plot.h"

namespace fringe {

void WriteCalibrationReport(const Calibration& cal,
                            const std::vector<CalibrationPoint>& points,
                            const std::string& path) {
  plot::Figure f;
  f.title = "Calibration: " + ToString(cal.model) +
            " model, R^2 = " + std::to_string(cal.r_squared).substr(0, 6) + ", " +
            std::to_string(cal.points_used) + " points used, " +
            std::to_string(cal.points_excluded) + " excluded";
  f.width = 1100;
  f.height = 900;
  f.columns = 1;
  const std::string gu = cal.options.g2_unit, pu = cal.options.pressure_unit;

  double g_lo = std::numeric_limits<double>::infinity(), g_hi = 0;
  for (const CalibrationPoint& p : points) {
    if (p.g2 > 0) g_lo = std::min(g_lo, p.g2);
    g_hi = std::max(g_hi, p.g2);
  }
  // Points excluded by the saturation search: loads above the last kept bin.
  double kept_hi = 0;
  for (const BinSummary& b : cal.bins) {
    if (b.kept) kept_hi = b.pressure;
  }
  std::vector<double> gk, pk, gx, px;
  for (const CalibrationPoint& p : points) {
    const bool excluded = p.pressure > kept_hi * (1 + 1e-9);
    (excluded ? gx : gk).push_back(p.g2);
    (excluded ? px : pk).push_back(p.pressure);
  }
  // The curve and its bands over the valid range (log-spaced when it spans decades).
  std::vector<double> cg, cp, c_lo, c_hi, s_lo, s_hi;
  const double lo = cal.g2_min > 0 ? cal.g2_min : std::max(g_lo, cal.g2_max * 1e-6);
  const int n = 200;
  for (int i = 0; i <= n; ++i) {
    const double t = static_cast<double>(i) / n;
    const double g = lo > 0 && cal.g2_max / lo > 10 ? lo * std::pow(cal.g2_max / lo, t)
                                                    : lo + t * (cal.g2_max - lo);
    const Prediction p = cal.Predict(std::min(g, cal.g2_max));
    if (!p.pressure) continue;
    cg.push_back(g);
    cp.push_back(*p.pressure);
    const double curve = p.curve_sigma.value_or(0.0) * 1.96;
    const double total = p.sigma.value_or(0.0) * 1.96;
    c_lo.push_back(*p.pressure - curve);
    c_hi.push_back(*p.pressure + curve);
    s_lo.push_back(*p.pressure - total);
    s_hi.push_back(*p.pressure + total);
  }

  plot::Panel& a = f.AddPanel();
  a.title = "P against G2 (log-log); grey: outside the valid G2 range";
  a.x_label = "G2 (" + gu + ")";
  a.y_label = "P (" + pu + ")";
  a.x_scale = a.y_scale = plot::Scale::kLog10;
  if (g_hi > 0 && g_lo < cal.g2_min) a.spans.push_back({g_lo * 0.5, cal.g2_min});
  if (g_hi > cal.g2_max) a.spans.push_back({cal.g2_max, g_hi * 2});
  a.bands.push_back({cg, s_lo, s_hi, plot::PaletteColor(0), 0.12, "95 % single grain"});
  a.bands.push_back({cg, c_lo, c_hi, plot::PaletteColor(0), 0.35, "95 % curve"});
  a.AddLine(cg, cp, "fit: " + ToString(cal.model)).color = plot::PaletteColor(0);
  plot::Series& used = a.AddMarkers(gk, pk, "points used");
  used.color = plot::Black();
  used.marker = plot::Marker::kCircle;
  used.marker_size = 3.5;
  if (!gx.empty()) {
    plot::Series& ex = a.AddMarkers(gx, px, "excluded (past the G2 response's end)");
    ex.color = plot::PaletteColor(3);
    ex.marker = plot::Marker::kCross;
  }
  for (double x : {cal.g2_min, cal.g2_max}) {
    if (x > 0) a.vlines.push_back({x, plot::PaletteColor(2), true, 1.0});
  }

  plot::Panel& r = f.AddPanel();
  r.title = "relative residuals (P_fit - P) / P";
  r.x_label = "G2 (" + gu + ")";
  r.y_label = "relative residual";
  r.x_scale = plot::Scale::kLog10;
  std::vector<double> rg, rr, xg, xr;
  for (const CalibrationPoint& p : points) {
    if (p.pressure <= 0 || p.g2 <= 0) continue;
    const double res = (cal.Curve(p.g2) - p.pressure) / p.pressure;
    const bool excluded = p.pressure > kept_hi * (1 + 1e-9);
    (excluded ? xg : rg).push_back(p.g2);
    (excluded ? xr : rr).push_back(std::clamp(res, -2.0, 2.0));
  }
  plot::Series& res = r.AddMarkers(rg, rr, "points used");
  res.color = plot::Black();
  res.marker = plot::Marker::kCircle;
  res.marker_size = 3.5;
  if (!xg.empty()) {
    plot::Series& ex = r.AddMarkers(xg, xr, "excluded (clipped to +-2)");
    ex.color = plot::PaletteColor(3);
    ex.marker = plot::Marker::kCross;
  }
  if (!rg.empty()) {
    const double x0 = *std::min_element(rg.begin(), rg.end());
    const double x1 = std::max(*std::max_element(rg.begin(), rg.end()), x0 * 1.0001);
    r.AddLine({x0, x1}, {0.0, 0.0}).color = plot::Gray();
  }
  r.y_range = std::make_pair(-1.0, 1.0);
  plot::SaveFigure(f, path);
}

}  // namespace fringe
