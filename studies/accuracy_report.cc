#include "studies/accuracy_report.h"

#include <algorithm>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <utility>

namespace fringe {
namespace {

struct StagePlot {
  const char* stage;
  const char* title;
  const char* y_label;
};

// The panel of one stage: its rows with an error above 0, at their median CPU time.
void AddStagePanel(const std::vector<const SweepRow*>& rows, const StagePlot& sp, plot::Figure* f) {
  plot::Panel& p = f->AddPanel();
  p.title = sp.title;
  p.x_label = "median CPU time per call, ms";
  p.y_label = sp.y_label;
  p.x_scale = p.y_scale = plot::Scale::kLog10;
  std::vector<double> fx, fy, ox, oy, lx, ly, bx, by, dx, dy, qx, qy;
  std::vector<std::pair<double, double>> front;
  for (const SweepRow* r : rows) {
    const double t = 1e3 * r->time_s;
    if (r->on_front) front.push_back({t, r->error});
    if (r->kind == "baseline") {
      bx.push_back(t);
      by.push_back(r->error);
    } else if (!r->eligible) {
      lx.push_back(t);
      ly.push_back(r->error);
    } else {
      ox.push_back(t);
      oy.push_back(r->error);
    }
    for (const std::string& preset : r->presets) {
      (preset == "default" ? dx : qx).push_back(t);
      (preset == "default" ? dy : qy).push_back(r->error);
    }
  }
  std::sort(front.begin(), front.end());
  for (const auto& [t, e] : front) {
    fx.push_back(t);
    fy.push_back(e);
  }
  plot::Series& all = p.AddMarkers(ox, oy, "configurations");
  all.color = plot::Gray();
  all.marker = plot::Marker::kCircle;
  all.marker_size = 4;
  if (!lx.empty()) {
    plot::Series& lost = p.AddMarkers(lx, ly, "loses grains");
    lost.color = plot::Gray();
    lost.marker = plot::Marker::kCross;
  }
  plot::Series& line = p.AddLine(fx, fy, "Pareto front");
  line.color = plot::PaletteColor(0);
  line.marker = plot::Marker::kCircle;
  line.marker_size = 4;
  if (!bx.empty()) {
    plot::Series& base = p.AddMarkers(bx, by, "baselines");
    base.color = plot::PaletteColor(3);
    base.marker = plot::Marker::kSquare;
  }
  if (!dx.empty()) {
    plot::Series& d = p.AddMarkers(dx, dy, "preset default");
    d.color = plot::Black();
    d.marker = plot::Marker::kSquare;
    d.marker_size = 7;
  }
  if (!qx.empty()) {
    plot::Series& q = p.AddMarkers(qx, qy, "preset fast");
    q.color = plot::PaletteColor(2);
    q.marker = plot::Marker::kTriangle;
    q.marker_size = 8;
  }
}

}  // namespace

plot::Figure AccuracyFigure(const AccuracySweepResult& result) {
  const StagePlot stages[] = {
      {"detection", "centres (FindGrains and baselines)", "centre RMS error, px"},
      {"g2", "G2 (MeasureG2)", "G2 relative RMS error"},
      {"orientation", "orientation (MeasureOrientations)", "theta RMS error, deg"},
      {"renderer_polarized", "renderer: polarized image", "RMS intensity error"},
      {"renderer_uv", "renderer: UV image", "RMS intensity error"},
      {"forces", "contact forces (FitGrainForces, true contacts)", "median relative normal error"},
  };
  plot::Figure f;
  f.title = "fringe bench accuracy (" + ToString(result.size) + "): time against error";
  f.columns = 2;
  f.width = 1400;
  f.height = 1500;
  for (const StagePlot& sp : stages) {
    std::vector<const SweepRow*> rows;
    for (const SweepRow& r : result.rows) {
      if (r.stage == sp.stage && r.error > 0.0) rows.push_back(&r);
    }
    if (!rows.empty()) AddStagePanel(rows, sp, &f);
  }
  return f;
}

std::vector<OutputFile> AccuracyFiles(const AccuracySweepResult& result) {
  const plot::Figure figure = AccuracyFigure(result);
  std::string svg, png;
  if (!figure.panels.empty()) {
    svg = plot::RenderSvg(figure);
    std::vector<uchar> bytes;
    if (!cv::imencode(".png", plot::RenderImage(figure), bytes)) {
      throw std::runtime_error("could not encode accuracy.png");
    }
    png.assign(bytes.begin(), bytes.end());
  }
  std::vector<OutputFile> files;
  for (const std::string& stage : AccuracyStages()) {
    std::string md = StageMarkdown(result, stage);
    if (!md.empty()) files.push_back({"accuracy_" + stage + ".md", std::move(md)});
  }
  files.push_back({"accuracy.md", AccuracyMarkdown(result)});
  files.push_back({"accuracy.json", AccuracyToJson(result).dump(1) + "\n"});
  if (!svg.empty()) {
    files.push_back({"accuracy.svg", std::move(svg)});
    files.push_back({"accuracy.png", std::move(png)});
  }
  return files;
}

}  // namespace fringe
