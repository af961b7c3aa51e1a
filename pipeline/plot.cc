#include "pipeline/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <stdexcept>

#include "pipeline/html_report.h"
#include "util/atomic_file.h"

namespace fringe {
namespace plot {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct Pt {
  double x, y;
};
struct Box {
  double x, y, w, h;
};

enum class Anchor { kStart, kMiddle, kEnd };

// Drawing primitives in pixel coordinates; the two backends implement them.
class Canvas {
 public:
  virtual ~Canvas() = default;
  virtual void BeginClip(const Box& box) = 0;
  virtual void EndClip() = 0;
  virtual void Polyline(const std::vector<Pt>& pts, Color c, double width, bool dashed) = 0;
  virtual void Polygon(const std::vector<Pt>& pts, Color c, double opacity) = 0;
  virtual void FillRect(const Box& b, Color c, double opacity) = 0;
  virtual void StrokeRect(const Box& b, Color c, double width) = 0;
  virtual void Dot(Pt p, Marker m, double size, Color c) = 0;
  // Text centred vertically on p.y, anchored horizontally at p.x; vertical: rotated 90° ccw
  // (then anchored along the rotated direction).
  virtual void Text(Pt p, const std::string& s, double size, Anchor a, bool vertical, Color c) = 0;
};

// Approximate advance of text in px (both backends lay out with the same number).
double TextWidth(const std::string& s, double size) {
  return 0.56 * size * static_cast<double>(s.size());
}

std::string Hex(Color c) {
  char b[8];
  std::snprintf(b, sizeof(b), "#%02x%02x%02x", c.r, c.g, c.b);
  return b;
}

// SVG text shares the HTML report's escaping (&, <, >, ").
std::string Escape(const std::string& s) { return HtmlReport::Escape(s); }

std::string F(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.2f", v);
  return b;
}

class SvgCanvas : public Canvas {
 public:
  SvgCanvas(int w, int h) {
    out_ << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
         << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << h
         << "\" viewBox=\"0 0 " << w << " " << h << "\" font-family=\"Helvetica, Arial, "
         << "sans-serif\">\n<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
  }
  std::string Finish() {
    out_ << "</svg>\n";
    return out_.str();
  }
  void BeginClip(const Box& b) override {
    const int id = clips_++;
    out_ << "<clipPath id=\"c" << id << "\"><rect x=\"" << F(b.x) << "\" y=\"" << F(b.y)
         << "\" width=\"" << F(b.w) << "\" height=\"" << F(b.h) << "\"/></clipPath>\n<g clip-path"
         << "=\"url(#c" << id << ")\">\n";
  }
  void EndClip() override { out_ << "</g>\n"; }
  void Polyline(const std::vector<Pt>& pts, Color c, double width, bool dashed) override {
    if (pts.size() < 2) return;
    out_ << "<polyline fill=\"none\" stroke=\"" << Hex(c) << "\" stroke-width=\"" << F(width)
         << "\" stroke-linejoin=\"round\"" << (dashed ? " stroke-dasharray=\"6,4\"" : "")
         << " points=\"";
    for (const Pt& p : pts) out_ << F(p.x) << "," << F(p.y) << " ";
    out_ << "\"/>\n";
  }
  void Polygon(const std::vector<Pt>& pts, Color c, double opacity) override {
    if (pts.size() < 3) return;
    out_ << "<polygon fill=\"" << Hex(c) << "\" fill-opacity=\"" << F(opacity)
         << "\" stroke=\"none\" points=\"";
    for (const Pt& p : pts) out_ << F(p.x) << "," << F(p.y) << " ";
    out_ << "\"/>\n";
  }
  void FillRect(const Box& b, Color c, double opacity) override {
    out_ << "<rect x=\"" << F(b.x) << "\" y=\"" << F(b.y) << "\" width=\"" << F(b.w)
         << "\" height=\"" << F(b.h) << "\" fill=\"" << Hex(c) << "\"";
    if (opacity < 1) out_ << " fill-opacity=\"" << F(opacity) << "\"";
    out_ << "/>\n";
  }
  void StrokeRect(const Box& b, Color c, double width) override {
    out_ << "<rect x=\"" << F(b.x) << "\" y=\"" << F(b.y) << "\" width=\"" << F(b.w)
         << "\" height=\"" << F(b.h) << "\" fill=\"none\" stroke=\"" << Hex(c)
         << "\" stroke-width=\"" << F(width) << "\"/>\n";
  }
  void Dot(Pt p, Marker m, double size, Color c) override {
    const std::string col = Hex(c);
    switch (m) {
      case Marker::kNone:
        return;
      case Marker::kCircle:
        out_ << "<circle cx=\"" << F(p.x) << "\" cy=\"" << F(p.y) << "\" r=\"" << F(size)
             << "\" fill=\"" << col << "\"/>\n";
        return;
      case Marker::kSquare:
        FillRect({p.x - size, p.y - size, 2 * size, 2 * size}, c, 1.0);
        return;
      case Marker::kTriangle:
        Polygon({{p.x, p.y - size}, {p.x + size, p.y + size}, {p.x - size, p.y + size}}, c, 1.0);
        return;
      case Marker::kCross:
        Polyline({{p.x - size, p.y - size}, {p.x + size, p.y + size}}, c, 1.5, false);
        Polyline({{p.x - size, p.y + size}, {p.x + size, p.y - size}}, c, 1.5, false);
        return;
    }
  }
  void Text(Pt p, const std::string& s, double size, Anchor a, bool vertical, Color c) override {
    const char* anchor = a == Anchor::kStart ? "start" : a == Anchor::kMiddle ? "middle" : "end";
    out_ << "<text x=\"" << F(p.x) << "\" y=\"" << F(p.y) << "\" font-size=\"" << F(size)
         << "\" text-anchor=\"" << anchor << "\" dominant-baseline=\"middle\" fill=\"" << Hex(c)
         << "\"";
    if (vertical) out_ << " transform=\"rotate(-90 " << F(p.x) << " " << F(p.y) << ")\"";
    out_ << ">" << Escape(s) << "</text>\n";
  }

 private:
  std::ostringstream out_;
  int clips_ = 0;
};

class ImageCanvas : public Canvas {
 public:
  ImageCanvas(int w, int h) : image_(h, w, CV_8UC3, cv::Scalar(255, 255, 255)) {}
  const cv::Mat& image() const { return image_; }

  void BeginClip(const Box& b) override {
    const cv::Rect r =
        cv::Rect(cv::Point(Round(b.x), Round(b.y)), cv::Point(Round(b.x + b.w), Round(b.y + b.h))) &
        cv::Rect(0, 0, image_.cols, image_.rows);
    clip_ = r;
  }
  void EndClip() override { clip_.reset(); }

  void Polyline(const std::vector<Pt>& pts, Color c, double width, bool dashed) override {
    if (pts.size() < 2) return;
    cv::Mat target = Target();
    const cv::Point2d off = Offset();
    const int thickness = std::max(1, Round(width));
    auto seg = [&](Pt a, Pt b) {
      cv::line(target, Fixed(a, off), Fixed(b, off), Bgr(c), thickness, cv::LINE_AA, kShift);
    };
    if (!dashed) {
      for (size_t i = 1; i < pts.size(); ++i) seg(pts[i - 1], pts[i]);
      return;
    }
    // Dashes of 6 px on, 4 off, carried along the polyline.
    double phase = 0.0;
    for (size_t i = 1; i < pts.size(); ++i) {
      const Pt a = pts[i - 1], b = pts[i];
      const double len = std::hypot(b.x - a.x, b.y - a.y);
      double t = 0.0;
      while (t < len) {
        const double period = std::fmod(phase + t, 10.0);
        const double run = period < 6.0 ? 6.0 - period : 10.0 - period;
        const double t1 = std::min(len, t + run);
        if (period < 6.0) {
          seg({a.x + (b.x - a.x) * t / len, a.y + (b.y - a.y) * t / len},
              {a.x + (b.x - a.x) * t1 / len, a.y + (b.y - a.y) * t1 / len});
        }
        t = t1;
      }
      phase += len;
    }
  }
  void Polygon(const std::vector<Pt>& pts, Color c, double opacity) override {
    if (pts.size() < 3) return;
    std::vector<cv::Point> poly;
    const cv::Point2d off = Offset();
    for (const Pt& p : pts) poly.push_back(Fixed(p, off));
    Blend(opacity, [&](cv::Mat& layer) {
      cv::fillPoly(layer, std::vector<std::vector<cv::Point>>{poly}, Bgr(c), cv::LINE_AA, kShift);
    });
  }
  void FillRect(const Box& b, Color c, double opacity) override {
    Polygon({{b.x, b.y}, {b.x + b.w, b.y}, {b.x + b.w, b.y + b.h}, {b.x, b.y + b.h}}, c, opacity);
  }
  void StrokeRect(const Box& b, Color c, double width) override {
    Polyline({{b.x, b.y}, {b.x + b.w, b.y}, {b.x + b.w, b.y + b.h}, {b.x, b.y + b.h}, {b.x, b.y}},
             c, width, false);
  }
  void Dot(Pt p, Marker m, double size, Color c) override {
    cv::Mat target = Target();
    const cv::Point2d off = Offset();
    switch (m) {
      case Marker::kNone:
        return;
      case Marker::kCircle:
        cv::circle(target, Fixed(p, off), Round(size * (1 << kShift)), Bgr(c), cv::FILLED,
                   cv::LINE_AA, kShift);
        return;
      case Marker::kSquare:
        FillRect({p.x - size, p.y - size, 2 * size, 2 * size}, c, 1.0);
        return;
      case Marker::kTriangle:
        Polygon({{p.x, p.y - size}, {p.x + size, p.y + size}, {p.x - size, p.y + size}}, c, 1.0);
        return;
      case Marker::kCross:
        Polyline({{p.x - size, p.y - size}, {p.x + size, p.y + size}}, c, 1.5, false);
        Polyline({{p.x - size, p.y + size}, {p.x + size, p.y - size}}, c, 1.5, false);
        return;
    }
  }
  void Text(Pt p, const std::string& s, double size, Anchor a, bool vertical, Color c) override {
    if (s.empty()) return;
    const double scale = size / 30.0;  // Hershey simplex: cap height ≈ 22 px at scale 1
    const int thickness = size >= 15 ? 2 : 1;
    int baseline = 0;
    const cv::Size ts = cv::getTextSize(s, cv::FONT_HERSHEY_SIMPLEX, scale, thickness, &baseline);
    // Render on a white tile, then (for vertical text) rotate and darken-blend onto the image.
    cv::Mat tile(ts.height + baseline + 4, ts.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(tile, s, cv::Point(2, ts.height + 2), cv::FONT_HERSHEY_SIMPLEX, scale, Bgr(c),
                thickness, cv::LINE_AA);
    if (vertical) cv::rotate(tile, tile, cv::ROTATE_90_COUNTERCLOCKWISE);
    const double along = vertical ? tile.rows : tile.cols;
    double x0, y0;
    const double shift = a == Anchor::kStart ? 0.0 : a == Anchor::kMiddle ? along / 2 : along;
    if (vertical) {
      x0 = p.x - tile.cols / 2.0;
      y0 = p.y - tile.rows + shift;
    } else {
      x0 = p.x - shift;
      y0 = p.y - tile.rows / 2.0;
    }
    const cv::Rect dst = cv::Rect(Round(x0), Round(y0), tile.cols, tile.rows) &
                         cv::Rect(0, 0, image_.cols, image_.rows);
    if (dst.empty()) return;
    const cv::Rect src(dst.x - Round(x0), dst.y - Round(y0), dst.width, dst.height);
    cv::Mat roi = image_(dst);
    cv::min(roi, tile(src), roi);  // dark text over a light figure
  }

 private:
  static constexpr int kShift = 4;  // sub-pixel coordinates: 1/16 px

  static int Round(double v) { return static_cast<int>(std::lround(v)); }
  static cv::Scalar Bgr(Color c) { return cv::Scalar(c.b, c.g, c.r); }
  cv::Mat Target() { return clip_ ? image_(*clip_) : image_; }
  cv::Point2d Offset() const { return clip_ ? cv::Point2d(clip_->x, clip_->y) : cv::Point2d(0, 0); }
  static cv::Point Fixed(Pt p, cv::Point2d off) {
    const double k = 1 << kShift;
    // Far-away points are pulled in so the fixed-point coordinates cannot overflow.
    const double x = std::clamp(p.x - off.x, -1e5, 1e5), y = std::clamp(p.y - off.y, -1e5, 1e5);
    return cv::Point(Round(x * k), Round(y * k));
  }
  // Draw with `draw` on a copy of the target, then mix it in at `opacity`.
  template <typename Draw>
  void Blend(double opacity, Draw draw) {
    cv::Mat target = Target();
    if (opacity >= 1.0) {
      draw(target);
      return;
    }
    cv::Mat layer = target.clone();
    draw(layer);
    cv::addWeighted(layer, opacity, target, 1.0 - opacity, 0.0, target);
  }

  cv::Mat image_;
  std::optional<cv::Rect> clip_;
};

// ---------------------------------------------------------------------------------------------
// Layout.

struct Axis {
  double lo = 0, hi = 1;
  Scale scale = Scale::kLinear;
  double Map(double v) const {  // to [0, 1]
    if (scale == Scale::kLog10)
      return (std::log10(v) - std::log10(lo)) / (std::log10(hi) - std::log10(lo));
    return (v - lo) / (hi - lo);
  }
  bool Valid(double v) const { return std::isfinite(v) && (scale == Scale::kLinear || v > 0); }
};

void Extend(double v, const Axis& a, double* lo, double* hi) {
  if (!a.Valid(v)) return;
  *lo = std::min(*lo, v);
  *hi = std::max(*hi, v);
}

Axis MakeAxis(Scale scale,
              double lo,
              double hi,
              const std::optional<std::pair<double, double>>& fixed) {
  Axis a;
  a.scale = scale;
  if (fixed) {
    a.lo = fixed->first;
    a.hi = fixed->second;
    if (scale == Scale::kLog10 && !(a.lo > 0)) a.lo = a.hi > 0 ? a.hi / 10 : 1;
    if (!(a.hi > a.lo)) a.hi = a.lo + (scale == Scale::kLog10 ? a.lo * 9 : 1);
    return a;
  }
  if (!(lo <= hi)) {  // no data
    lo = scale == Scale::kLog10 ? 1 : 0;
    hi = scale == Scale::kLog10 ? 10 : 1;
  }
  if (scale == Scale::kLog10) {
    a.lo = std::pow(10.0, std::floor(std::log10(lo) + 1e-9));
    a.hi = std::pow(10.0, std::ceil(std::log10(hi) - 1e-9));
    if (!(a.hi > a.lo)) a.hi = a.lo * 10;
  } else {
    if (hi == lo) {
      const double d = lo == 0 ? 1.0 : std::fabs(lo) * 0.1;
      lo -= d;
      hi += d;
    }
    const double pad = 0.04 * (hi - lo);
    a.lo = lo - pad;
    a.hi = hi + pad;
  }
  return a;
}

Color Viridis(double t) {
  static const double kStops[][3] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},
                                     {44, 113, 142}, {33, 144, 141}, {39, 173, 129},
                                     {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};
  t = std::clamp(t, 0.0, 1.0) * 8.0;
  const int i = std::min(7, static_cast<int>(t));
  const double f = t - i;
  Color c;
  c.r = static_cast<uint8_t>(std::lround(kStops[i][0] + f * (kStops[i + 1][0] - kStops[i][0])));
  c.g = static_cast<uint8_t>(std::lround(kStops[i][1] + f * (kStops[i + 1][1] - kStops[i][1])));
  c.b = static_cast<uint8_t>(std::lround(kStops[i][2] + f * (kStops[i + 1][2] - kStops[i][2])));
  return c;
}

std::string TickLabel(double v, double step) {
  char b[32];
  if (v != 0 && (std::fabs(v) >= 1e5 || std::fabs(v) < 1e-3)) {
    std::snprintf(b, sizeof(b), "%.3g", v);
  } else {
    const int digits =
        step > 0 ? std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9))) : 0;
    std::snprintf(b, sizeof(b), "%.*f", std::min(digits, 6), v);
  }
  std::string s = b;
  if (s == "-0") s = "0";
  return s;
}

constexpr double kFontPx = 14, kSmallFontPx = 12;  // labels and title; ticks, legend, colour bar

// A panel's plot area and its axes: data to canvas coordinates.
struct PlotFrame {
  Box area;
  Axis xa, ya;
  double X(double v) const { return area.x + xa.Map(v) * area.w; }
  double Y(double v) const { return area.y + area.h - ya.Map(v) * area.h; }
};

// The axes from everything drawn (or the panel's fixed ranges; a heat map fills its box
// exactly), and the area shrunk to equal scales when the panel asks for them.
PlotFrame PanelFrame(const Panel& p, const Box& area) {
  PlotFrame frame{area, {}, {}};
  Axis xa0, ya0;
  xa0.scale = p.x_scale;
  ya0.scale = p.y_scale;
  double xl = kInf, xh = -kInf, yl = kInf, yh = -kInf;
  for (const Series& s : p.series) {
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!xa0.Valid(s.x[i]) || !ya0.Valid(s.y[i])) continue;
      Extend(s.x[i], xa0, &xl, &xh);
      const double e = i < s.y_error.size() && std::isfinite(s.y_error[i]) ? s.y_error[i] : 0.0;
      Extend(s.y[i] + e, ya0, &yl, &yh);
      Extend(ya0.Valid(s.y[i] - e) ? s.y[i] - e : s.y[i], ya0, &yl, &yh);
    }
  }
  for (const Band& b : p.bands) {
    for (size_t i = 0; i < b.x.size(); ++i) {
      Extend(b.x[i], xa0, &xl, &xh);
      if (i < b.y_lo.size()) Extend(b.y_lo[i], ya0, &yl, &yh);
      if (i < b.y_hi.size()) Extend(b.y_hi[i], ya0, &yl, &yh);
    }
  }
  if (p.heat_map) {
    Extend(p.heat_map->x0, xa0, &xl, &xh);
    Extend(p.heat_map->x1, xa0, &xl, &xh);
    Extend(p.heat_map->y0, ya0, &yl, &yh);
    Extend(p.heat_map->y1, ya0, &yl, &yh);
  }
  Axis& xa = frame.xa;
  Axis& ya = frame.ya;
  xa = MakeAxis(p.x_scale, xl, xh, p.x_range);
  ya = MakeAxis(p.y_scale, yl, yh, p.y_range);
  if (p.heat_map && !p.x_range) {  // maps fill their box exactly
    xa.lo = p.heat_map->x0;
    xa.hi = p.heat_map->x1;
  }
  if (p.heat_map && !p.y_range) {
    ya.lo = p.heat_map->y0;
    ya.hi = p.heat_map->y1;
  }
  if (p.equal_aspect && xa.scale == Scale::kLinear && ya.scale == Scale::kLinear) {
    Box& a = frame.area;
    const double sx = a.w / (xa.hi - xa.lo), sy = a.h / (ya.hi - ya.lo);
    const double s = std::min(sx, sy);
    const double w = (xa.hi - xa.lo) * s, h = (ya.hi - ya.lo) * s;
    a.x += (a.w - w) / 2;
    a.y += (a.h - h) / 2;
    a.w = w;
    a.h = h;
  }
  return frame;
}

// Spans (full-height x ranges) and bands (filled between y_lo and y_hi).
void DrawSpansAndBands(Canvas& c, const Panel& p, const PlotFrame& f) {
  for (const Span& s : p.spans) {
    if (!f.xa.Valid(s.x0) || !f.xa.Valid(s.x1)) continue;
    c.FillRect({f.X(s.x0), f.area.y, f.X(s.x1) - f.X(s.x0), f.area.h}, s.color, s.opacity);
  }
  for (const Band& b : p.bands) {
    std::vector<Pt> poly;
    for (size_t i = 0; i < b.x.size() && i < b.y_hi.size(); ++i) {
      if (f.xa.Valid(b.x[i]) && f.ya.Valid(b.y_hi[i]))
        poly.push_back({f.X(b.x[i]), f.Y(b.y_hi[i])});
    }
    for (size_t i = std::min(b.x.size(), b.y_lo.size()); i-- > 0;) {
      if (f.xa.Valid(b.x[i]) && f.ya.Valid(b.y_lo[i]))
        poly.push_back({f.X(b.x[i]), f.Y(b.y_lo[i])});
    }
    c.Polygon(poly, b.color, b.opacity);
  }
}

// The heat map's colour range: its finite values', or the given ends.
void HeatMapRange(const HeatMap& h, double* lo, double* hi) {
  *lo = kInf;
  *hi = -kInf;
  for (double v : h.values) {
    if (std::isfinite(v)) {
      *lo = std::min(*lo, v);
      *hi = std::max(*hi, v);
    }
  }
  if (h.lo) *lo = *h.lo;
  if (h.hi) *hi = *h.hi;
  if (!(*hi > *lo)) *hi = *lo + 1;
}

void DrawHeatMap(Canvas& c, const HeatMap& h, const PlotFrame& f, double lo, double hi) {
  const double cw = (h.x1 - h.x0) / std::max(h.nx, 1), ch = (h.y1 - h.y0) / std::max(h.ny, 1);
  for (int iy = 0; iy < h.ny; ++iy) {
    for (int ix = 0; ix < h.nx; ++ix) {
      const size_t k = static_cast<size_t>(iy) * h.nx + ix;
      if (k >= h.values.size() || !std::isfinite(h.values[k])) continue;
      const double x0 = f.X(h.x0 + ix * cw), x1 = f.X(h.x0 + (ix + 1) * cw);
      const double y0 = f.Y(h.y0 + iy * ch), y1 = f.Y(h.y0 + (iy + 1) * ch);
      c.FillRect({x0, y1, x1 - x0 + 0.5, y0 - y1 + 0.5}, Viridis((h.values[k] - lo) / (hi - lo)),
                 1.0);
    }
  }
}

// Vertical lines, then each series: its line through the valid points (broken at invalid ones),
// error bars and markers.
void DrawLinesAndSeries(Canvas& c, const Panel& p, const PlotFrame& f) {
  for (const VLine& v : p.vlines) {
    if (!f.xa.Valid(v.x)) continue;
    c.Polyline({{f.X(v.x), f.area.y}, {f.X(v.x), f.area.y + f.area.h}}, v.color, v.line_width,
               v.dashed);
  }
  for (const Series& s : p.series) {
    std::vector<Pt> run;
    auto flush = [&] {
      if (s.line) c.Polyline(run, s.color, s.line_width, s.dashed);
      run.clear();
    };
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!f.xa.Valid(s.x[i]) || !f.ya.Valid(s.y[i])) {
        flush();
        continue;
      }
      run.push_back({f.X(s.x[i]), f.Y(s.y[i])});
    }
    flush();
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!f.xa.Valid(s.x[i]) || !f.ya.Valid(s.y[i])) continue;
      const Pt pt{f.X(s.x[i]), f.Y(s.y[i])};
      if (i < s.y_error.size() && std::isfinite(s.y_error[i]) && s.y_error[i] > 0) {
        const double e = s.y_error[i];
        const double top = f.Y(s.y[i] + e);
        const double bottom = f.ya.Valid(s.y[i] - e) ? f.Y(s.y[i] - e) : f.area.y + f.area.h + 5;
        c.Polyline({{pt.x, top}, {pt.x, bottom}}, s.color, 1.0, false);
        c.Polyline({{pt.x - 3, top}, {pt.x + 3, top}}, s.color, 1.0, false);
        c.Polyline({{pt.x - 3, bottom}, {pt.x + 3, bottom}}, s.color, 1.0, false);
      }
      c.Dot(pt, s.marker, s.marker_size, s.color);
    }
  }
}

// The frame, ticks with their labels, the axis labels and the title.
void DrawAxes(Canvas& c, const Panel& p, const PlotFrame& f, const Box& cell) {
  const Box& area = f.area;
  const Color ink = Black();
  c.StrokeRect(area, ink, 1.0);
  const Ticks xt = AxisTicks(f.xa.lo, f.xa.hi, f.xa.scale);
  for (size_t i = 0; i < xt.values.size(); ++i) {
    const double x = f.X(xt.values[i]);
    if (x < area.x - 0.5 || x > area.x + area.w + 0.5) continue;
    const bool major = !xt.labels[i].empty();
    c.Polyline({{x, area.y + area.h}, {x, area.y + area.h - (major ? 6 : 3)}}, ink, 1.0, false);
    if (major) {
      c.Text({x, area.y + area.h + 14}, xt.labels[i], kSmallFontPx, Anchor::kMiddle, false, ink);
    }
  }
  const Ticks yt = AxisTicks(f.ya.lo, f.ya.hi, f.ya.scale);
  for (size_t i = 0; i < yt.values.size(); ++i) {
    const double y = f.Y(yt.values[i]);
    if (y < area.y - 0.5 || y > area.y + area.h + 0.5) continue;
    const bool major = !yt.labels[i].empty();
    c.Polyline({{area.x, y}, {area.x + (major ? 6 : 3), y}}, ink, 1.0, false);
    if (major) c.Text({area.x - 5, y}, yt.labels[i], kSmallFontPx, Anchor::kEnd, false, ink);
  }
  if (!p.x_label.empty()) {
    c.Text({area.x + area.w / 2, area.y + area.h + 36}, p.x_label, kFontPx, Anchor::kMiddle, false,
           ink);
  }
  if (!p.y_label.empty()) {
    c.Text({cell.x + 14, area.y + area.h / 2}, p.y_label, kFontPx, Anchor::kMiddle, true, ink);
  }
  if (!p.title.empty()) {
    c.Text({area.x + area.w / 2, cell.y + 16}, p.title, kFontPx + 1, Anchor::kMiddle, false, ink);
  }
}

// The heat map's colour bar, right of the plot, with its ticks and label.
void DrawColorBar(Canvas& c, const HeatMap& h, const Box& area, double lo, double hi) {
  const Color ink = Black();
  const Box bar{area.x + area.w + 14, area.y, 16, area.h};
  const int steps = 64;
  for (int i = 0; i < steps; ++i) {
    const double y0 = bar.y + bar.h * (1.0 - (i + 1.0) / steps);
    c.FillRect({bar.x, y0, bar.w, bar.h / steps + 0.5}, Viridis((i + 0.5) / steps), 1.0);
  }
  c.StrokeRect(bar, ink, 1.0);
  const Ticks bt = AxisTicks(lo, hi, Scale::kLinear);
  for (size_t i = 0; i < bt.values.size(); ++i) {
    if (bt.labels[i].empty()) continue;
    const double y = bar.y + bar.h * (1.0 - (bt.values[i] - lo) / (hi - lo));
    if (y < bar.y - 0.5 || y > bar.y + bar.h + 0.5) continue;
    c.Polyline({{bar.x + bar.w, y}, {bar.x + bar.w + 4, y}}, ink, 1.0, false);
    c.Text({bar.x + bar.w + 6, y}, bt.labels[i], kSmallFontPx, Anchor::kStart, false, ink);
  }
  if (!h.label.empty()) {
    c.Text({bar.x + bar.w + 64, bar.y + bar.h / 2}, h.label, kSmallFontPx, Anchor::kMiddle, true,
           ink);
  }
}

// The legend, top right inside the plot: labelled bands, then labelled series.
void DrawLegend(Canvas& c, const Panel& p, const Box& area) {
  struct Entry {
    std::string label;
    Color color;
    bool line, dashed, band;
    Marker marker;
  };
  std::vector<Entry> entries;
  for (const Band& b : p.bands) {
    if (!b.label.empty()) entries.push_back({b.label, b.color, false, false, true, Marker::kNone});
  }
  for (const Series& s : p.series) {
    if (!s.label.empty()) entries.push_back({s.label, s.color, s.line, s.dashed, false, s.marker});
  }
  if (entries.empty()) return;
  double w = 0;
  for (const Entry& e : entries) w = std::max(w, TextWidth(e.label, kSmallFontPx));
  const double row = 18, bw = w + 44, bh = row * entries.size() + 8;
  const Box box{area.x + area.w - bw - 8, area.y + 8, bw, bh};
  c.FillRect(box, {255, 255, 255}, 0.85);
  c.StrokeRect(box, {160, 160, 160}, 1.0);
  for (size_t i = 0; i < entries.size(); ++i) {
    const Entry& e = entries[i];
    const double y = box.y + 4 + row * (i + 0.5);
    const double x = box.x + 6;
    if (e.band) c.FillRect({x, y - 5, 24, 10}, e.color, 0.35);
    if (e.line) c.Polyline({{x, y}, {x + 24, y}}, e.color, 2.0, e.dashed);
    c.Dot({x + 12, y}, e.marker, 4.0, e.color);
    c.Text({x + 32, y}, e.label, kSmallFontPx, Anchor::kStart, false, Black());
  }
}

void DrawPanel(Canvas& c, const Panel& p, const Box& cell) {
  const bool colorbar = p.heat_map.has_value();
  const Box area{cell.x + 78, cell.y + (p.title.empty() ? 14 : 34),
                 cell.w - 78 - (colorbar ? 124 : 18), cell.h - (p.title.empty() ? 14 : 34) - 52};
  if (area.w < 20 || area.h < 20) return;
  const PlotFrame frame = PanelFrame(p, area);

  c.BeginClip(frame.area);
  DrawSpansAndBands(c, p, frame);
  double hm_lo = 0, hm_hi = 1;
  if (p.heat_map) {
    HeatMapRange(*p.heat_map, &hm_lo, &hm_hi);
    DrawHeatMap(c, *p.heat_map, frame, hm_lo, hm_hi);
  }
  DrawLinesAndSeries(c, p, frame);
  c.EndClip();

  DrawAxes(c, p, frame, cell);
  if (p.heat_map) DrawColorBar(c, *p.heat_map, frame.area, hm_lo, hm_hi);
  if (p.legend) DrawLegend(c, p, frame.area);
}

void Draw(Canvas& c, const Figure& f) {
  const double top = f.title.empty() ? 0 : 36;
  if (!f.title.empty()) {
    c.Text({f.width / 2.0, 20}, f.title, 18, Anchor::kMiddle, false, Black());
  }
  const int n = static_cast<int>(f.panels.size());
  if (n == 0) return;
  const int cols = std::max(1, std::min(f.columns, n));
  const int rows = (n + cols - 1) / cols;
  const double cw = static_cast<double>(f.width) / cols;
  const double ch = (f.height - top) / rows;
  for (int i = 0; i < n; ++i) {
    DrawPanel(c, f.panels[i], {cw * (i % cols), top + ch * (i / cols), cw, ch});
  }
}

void CheckFigure(const Figure& f) {
  if (f.width < 100 || f.height < 100 || f.width > 20000 || f.height > 20000) {
    throw std::invalid_argument("plot::Figure: width and height must be in [100, 20000] px");
  }
}

}  // namespace

Color PaletteColor(int index) {
  static const Color kPalette[] = {
      {31, 119, 180}, {255, 127, 14},  {44, 160, 44},   {214, 39, 40},  {148, 103, 189},
      {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};
  return kPalette[((index % 10) + 10) % 10];
}

Series& Panel::AddLine(const std::vector<double>& x,
                       const std::vector<double>& y,
                       const std::string& label) {
  Series s;
  s.x = x;
  s.y = y;
  s.label = label;
  s.color = PaletteColor(static_cast<int>(series.size()));
  series.push_back(s);
  return series.back();
}

Series& Panel::AddMarkers(const std::vector<double>& x,
                          const std::vector<double>& y,
                          const std::string& label) {
  Series& s = AddLine(x, y, label);
  s.line = false;
  s.marker = Marker::kCircle;
  return s;
}

Ticks AxisTicks(double lo, double hi, Scale scale) {
  Ticks t;
  if (!(hi > lo)) return t;
  if (scale == Scale::kLog10) {
    if (!(lo > 0)) return t;
    const int d0 = static_cast<int>(std::floor(std::log10(lo) + 1e-9));
    const int d1 = static_cast<int>(std::ceil(std::log10(hi) - 1e-9));
    const int span = d1 - d0;
    const int every = std::max(1, (span + 7) / 8);  // at most ~8 labelled decades
    for (int d = d0; d <= d1; ++d) {
      const double v = std::pow(10.0, d);
      char b[16];
      std::snprintf(b, sizeof(b), "1e%d", d);
      const bool label = (d - d0) % every == 0;
      std::string text = label ? (d >= -2 && d <= 3 ? TickLabel(v, v) : std::string(b)) : "";
      t.values.push_back(v);
      t.labels.push_back(text);
      if (d == d1) break;
      for (int m = 2; m <= 9; ++m) {
        t.values.push_back(m * v);
        const bool lab = span < 3 && (m == 2 || m == 5);
        t.labels.push_back(lab ? TickLabel(m * v, m * v) : "");
      }
    }
    return t;
  }
  const double raw = (hi - lo) / 5.0;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * mag >= raw * 0.999) {
      step = m * mag;
      break;
    }
  }
  for (double v = std::ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step) {
    const double snapped = std::fabs(v) < step * 1e-9 ? 0.0 : v;
    t.values.push_back(snapped);
    t.labels.push_back(TickLabel(snapped, step));
  }
  return t;
}

std::string RenderSvg(const Figure& figure) {
  CheckFigure(figure);
  SvgCanvas c(figure.width, figure.height);
  Draw(c, figure);
  return c.Finish();
}

cv::Mat RenderImage(const Figure& figure) {
  CheckFigure(figure);
  ImageCanvas c(figure.width, figure.height);
  Draw(c, figure);
  return c.image();
}

std::string EncodeFigure(const Figure& figure, const std::string& path) {
  const size_t dot = path.find_last_of('.');
  std::string ext = dot == std::string::npos ? "" : path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
  if (ext == "svg") return RenderSvg(figure);
  if (ext == "png") {
    std::vector<uchar> bytes;
    if (!cv::imencode(".png", RenderImage(figure), bytes)) {
      throw std::runtime_error(path + ": PNG encoding failed");
    }
    return std::string(bytes.begin(), bytes.end());
  }
  throw std::invalid_argument(path + ": a figure is written as .png or .svg");
}

void SaveFigure(const Figure& figure, const std::string& path) {
  WriteFileAtomic(path, EncodeFigure(figure, path));
}

}  // namespace plot
}  // namespace fringe
