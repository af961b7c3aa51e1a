// Plots for every Fringe figure: one figure model, two backends (SVG text, PNG through OpenCV).
//
// A Figure holds panels on a grid (`columns` per row, filled row by row); each Panel has its
// own axes and draws, bottom to top: shaded x-spans, filled bands, the heat map, vertical
// markers, series (lines, markers, error bars), then axes, ticks, labels and the legend. Data
// outside a panel's range is clipped to it. Ranges are automatic (the data's extent, padded 4 %
// on linear axes, whole decades on log axes) unless set. On a log10 axis values <= 0 are
// skipped (a line breaks there).
//
//   plot::Figure f;
//   f.title = "Energy and power";
//   f.columns = 1;
//   plot::Panel& p = f.AddPanel();
//   p.x_label = "strain";
//   p.y_label = "E";
//   p.AddLine(strain, energy, "E");                    // a line in the next palette colour
//   p.spans.push_back({0.0, 0.2, plot::Gray(), 0.15});   // a shaded x-span (reversals)
//   plot::Panel& q = f.AddPanel();
//   q.x_scale = q.y_scale = plot::Scale::kLog10;
//   q.AddMarkers(x, pdf, "data").y_error = pdf_err;     // markers with error bars
//   q.AddLine(x, fit, "fit").dashed = true;
//   plot::SaveFigure(f, "out/pdf.png");                 // or .svg; written atomically
//
// Heat maps: Panel::heat_map (nx × ny values, row-major with y rows ascending, over [x0, x1] ×
// [y0, y1]) with a colour bar (viridis) labelled heat_map->label; NaN cells are left blank.
// Bands: filled polygons between y_lo(x) and y_hi(x) (confidence bands). Text is ASCII.
#ifndef FRINGE_PIPELINE_PLOT_H_
#define FRINGE_PIPELINE_PLOT_H_

#include <cstdint>
#include <deque>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

namespace fringe {
namespace plot {

struct Color {
  uint8_t r = 0, g = 0, b = 0;
};
// A qualitative palette (10 colours, then repeating): blue, orange, green, red, purple, ...
Color PaletteColor(int index);
inline Color Black() { return {0, 0, 0}; }
inline Color Gray() { return {128, 128, 128}; }

enum class Scale { kLinear, kLog10 };
enum class Marker { kNone, kCircle, kSquare, kTriangle, kCross };

struct Series {
  std::vector<double> x, y;
  std::string label;        // in the legend; empty: not listed
  Color color;              //
  bool line = true;         // join the points
  double line_width = 1.5;  // px
  bool dashed = false;      //
  Marker marker = Marker::kNone;
  double marker_size = 5.0;     // px, radius
  std::vector<double> y_error;  // empty, or one symmetric error bar half-length per point
};

// The region between two curves, filled (a confidence band).
struct Band {
  std::vector<double> x, y_lo, y_hi;
  Color color;
  double opacity = 0.25;  // [0, 1]
  std::string label;
};

// A shaded range of x over the whole height (e.g. shear reversals).
struct Span {
  double x0 = 0, x1 = 0;
  Color color = Gray();
  double opacity = 0.15;
};

// A vertical marker line at x.
struct VLine {
  double x = 0;
  Color color = Gray();
  bool dashed = true;
  double line_width = 1.0;
};

struct HeatMap {
  int nx = 0, ny = 0;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  std::vector<double> values;    // nx × ny, row-major, row 0 at y0
  std::string label;             // colour-bar label
  std::optional<double> lo, hi;  // colour range; default: the values' finite extent
};

struct Panel {
  std::string title;
  std::string x_label, y_label;
  Scale x_scale = Scale::kLinear;
  Scale y_scale = Scale::kLinear;
  std::optional<std::pair<double, double>> x_range, y_range;  // default: automatic
  std::vector<Series> series;
  std::vector<Band> bands;
  std::vector<Span> spans;
  std::vector<VLine> vlines;
  std::optional<HeatMap> heat_map;
  bool legend = true;         // when any series or band has a label
  bool equal_aspect = false;  // one x unit = one y unit on screen (maps), linear axes only

  // Append a series in the next palette colour and return it for further settings.
  Series& AddLine(const std::vector<double>& x,
                  const std::vector<double>& y,
                  const std::string& label = "");
  Series& AddMarkers(const std::vector<double>& x,
                     const std::vector<double>& y,
                     const std::string& label = "");
};

struct Figure {
  std::string title;
  int width = 1200;  // px (SVG user units)
  int height = 800;
  int columns = 1;           // panels per row
  std::deque<Panel> panels;  // a deque: references returned by AddPanel stay valid

  Panel& AddPanel() {
    panels.emplace_back();
    return panels.back();
  }
};

// The figure as an SVG document.
std::string RenderSvg(const Figure& figure);
// The figure as an 8-bit BGR image (anti-aliased lines, cv::putText text).
cv::Mat RenderImage(const Figure& figure);
// The bytes of the file `path` names: PNG (RenderImage, encoded) or SVG (RenderSvg) by its
// extension; std::invalid_argument for another extension.
std::string EncodeFigure(const Figure& figure, const std::string& path);
// Writes EncodeFigure's bytes to `path` atomically (WriteFileAtomic). Throws
// std::invalid_argument for an extension other than .png/.svg, std::runtime_error when the file
// cannot be written.
void SaveFigure(const Figure& figure, const std::string& path);

// Tick positions and labels of an axis over [lo, hi]: "nice" steps (1, 2, 5 × 10^k) on linear
// axes, decades (and 2, 5 between them when fewer than 3 decades) on log10 axes.
struct Ticks {
  std::vector<double> values;
  std::vector<std::string> labels;
};
Ticks AxisTicks(double lo, double hi, Scale scale);

}  // namespace plot
}  // namespace fringe

#endif  // FRINGE_PIPELINE_PLOT_H_
