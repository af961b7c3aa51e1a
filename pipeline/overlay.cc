#include "pipeline/overlay.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "imaging/image_io.h"

namespace fringe {

cv::Mat DrawOverlay(const cv::Mat& base, const std::vector<GrainRecord>& grains, int max_side_px) {
  const double scale =
      std::min(1.0, static_cast<double>(max_side_px) / std::max(base.cols, base.rows));
  cv::Mat unit = ToUnitFloat(base), small, canvas;
  cv::resize(unit, small, cv::Size(), scale, scale, cv::INTER_AREA);
  small.convertTo(canvas, CV_8U, 255.0);
  if (canvas.channels() == 1) cv::cvtColor(canvas, canvas, cv::COLOR_GRAY2BGR);
  canvas = 0.6 * canvas;  // dim the image so the marks stand out

  // Colour range: the 5th to 95th percentile of the measured G2 (a few rattlers near 0 would
  // otherwise squash every loaded grain into the top of the scale).
  std::vector<double> values;
  for (const GrainRecord& g : grains) {
    if (g.g2 && *g.g2 > 0) values.push_back(*g.g2);
  }
  double lo = 0.0, hi = 0.0;
  if (!values.empty()) {
    std::sort(values.begin(), values.end());
    lo = values[static_cast<size_t>(0.05 * (values.size() - 1))];
    hi = values[static_cast<size_t>(0.95 * (values.size() - 1))];
  }
  cv::Mat lut(1, 256, CV_8UC1);
  for (int i = 0; i < 256; ++i) lut.at<uchar>(i) = static_cast<uchar>(i);
  cv::Mat colours;
  cv::applyColorMap(lut, colours, cv::COLORMAP_JET);
  // Line width and font follow the grains' size on the canvas.
  double radius_sum = 0.0;
  for (const GrainRecord& g : grains) radius_sum += g.radius_px;
  const double r_canvas = grains.empty() ? 20.0 : scale * radius_sum / grains.size();
  const int thickness = std::max(1, static_cast<int>(std::lround(r_canvas / 25.0)));
  const double font = std::clamp(r_canvas / 60.0, 0.3, 1.2);
  for (const GrainRecord& g : grains) {
    cv::Scalar colour(255, 255, 255);
    if (g.g2 && hi > lo) {
      const double t = std::clamp(std::log(std::max(*g.g2, lo) / lo) / std::log(hi / lo), 0.0, 1.0);
      const cv::Vec3b c = colours.at<cv::Vec3b>(0, static_cast<int>(std::lround(255 * t)));
      colour = cv::Scalar(c[0], c[1], c[2]);
    }
    if (g.edge) colour = cv::Scalar(160, 160, 160);
    const cv::Point2d centre(g.x_px * scale, g.y_px * scale);
    constexpr int kShift = 4;  // sub-pixel drawing
    auto fixed = [](const cv::Point2d& p) {
      return cv::Point(static_cast<int>(std::lround(p.x * (1 << kShift))),
                       static_cast<int>(std::lround(p.y * (1 << kShift))));
    };
    cv::circle(canvas, fixed(centre),
               static_cast<int>(std::lround(g.radius_px * scale * (1 << kShift))), colour,
               thickness, cv::LINE_AA, kShift);
    if (g.theta_rad) {
      const double half = 0.8 * g.radius_px * scale;
      const cv::Point2d d(std::cos(*g.theta_rad) * half, std::sin(*g.theta_rad) * half);
      cv::line(canvas, fixed(centre - d), fixed(centre + d), cv::Scalar(255, 255, 255), thickness,
               cv::LINE_AA, kShift);
    }
    cv::putText(canvas, std::to_string(g.id),
                cv::Point(static_cast<int>(centre.x) + 3, static_cast<int>(centre.y) - 3),
                cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  if (hi > lo) {
    char legend[160];
    std::snprintf(legend, sizeof(legend),
                  "G2 (log colour, 5-95%%): blue %.3g .. red %.3g 1/px^2; grey: edge; bar: theta",
                  lo, hi);
    const double legend_font = std::clamp(canvas.cols / 1400.0, 0.35, 1.0);
    cv::putText(canvas, legend, cv::Point(8, canvas.rows - 10), cv::FONT_HERSHEY_SIMPLEX,
                legend_font, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  return canvas;
}

}  // namespace fringe
