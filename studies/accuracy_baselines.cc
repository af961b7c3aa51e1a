#include "studies/accuracy_baselines.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "imaging/circle_coverage.h"
#include "imaging/image_io.h"
#include "util/option_util.h"

namespace fringe {
namespace {

// The image as 8-bit gray (HoughCircles needs CV_8UC1).
cv::Mat Gray8(const cv::Mat& image) {
  if (image.empty()) throw std::invalid_argument("baseline: empty image");
  cv::Mat unit = ToUnitFloat(image), gray;
  if (unit.channels() == 3) {
    cv::cvtColor(unit, gray, cv::COLOR_BGR2GRAY);
  } else if (unit.channels() == 1) {
    gray = unit;
  } else {
    throw std::invalid_argument("baseline: expected a gray or BGR image, got " +
                                std::to_string(unit.channels()) + " channels");
  }
  cv::Mat out;
  gray.convertTo(out, CV_8U, 255.0);
  return out;
}

double BorderMedian(const cv::Mat& gray8) {
  std::vector<int> hist(256, 0);
  const int band = std::max(1, std::min(gray8.cols, gray8.rows) / 100);
  int total = 0;
  for (int y = 0; y < gray8.rows; ++y) {
    const uchar* p = gray8.ptr<uchar>(y);
    const bool full = y < band || y >= gray8.rows - band;
    for (int x = 0; x < gray8.cols; ++x) {
      if (!full && x >= band && x < gray8.cols - band) x = gray8.cols - band;
      if (x >= gray8.cols) break;
      ++hist[p[x]];
      ++total;
    }
  }
  int seen = 0;
  for (int v = 0; v < 256; ++v) {
    seen += hist[v];
    if (2 * seen >= total) return v;
  }
  return 0;
}

}  // namespace

nlohmann::json HoughCirclesSettingsToJson(const HoughCirclesSettings& s) {
  return {{"method", s.alt ? "HOUGH_GRADIENT_ALT" : "HOUGH_GRADIENT"},
          {"dp", s.dp},
          {"min_dist_px", s.min_dist_px},
          {"param1", s.param1},
          {"param2", s.param2},
          {"min_radius_px", s.min_radius_px},
          {"max_radius_px", s.max_radius_px},
          {"blur_sigma_px", s.blur_sigma_px}};
}

std::string Describe(const HoughCirclesSettings& s) {
  return std::string(s.alt ? "HOUGH_GRADIENT_ALT" : "HOUGH_GRADIENT") + " dp=" + FormatValue(s.dp) +
         " minDist=" + FormatValue(s.min_dist_px) + " param1=" + FormatValue(s.param1) +
         " param2=" + FormatValue(s.param2) + " radius=" + std::to_string(s.min_radius_px) + ".." +
         std::to_string(s.max_radius_px) + " blur=" + FormatValue(s.blur_sigma_px);
}

std::vector<HoughCirclesSettings> HoughCirclesGrid(const std::vector<double>& radii_px,
                                                   bool quick) {
  if (radii_px.empty()) throw std::invalid_argument("HoughCirclesGrid: no radii");
  HoughCirclesSettings base;
  base.min_radius_px = static_cast<int>(std::floor(0.9 * radii_px.front()));
  base.max_radius_px = static_cast<int>(std::ceil(1.1 * radii_px.back()));
  base.min_dist_px = radii_px.front();
  std::vector<HoughCirclesSettings> grid;
  auto add = [&](bool alt, double dp, double p1, double p2, double blur) {
    HoughCirclesSettings s = base;
    s.alt = alt;
    s.dp = dp;
    s.param1 = p1;
    s.param2 = p2;
    s.blur_sigma_px = blur;
    grid.push_back(s);
  };
  if (quick) {
    add(false, 2.0, 100, 30, 2.0);
    add(false, 1.0, 100, 30, 0.0);
    add(true, 1.5, 100, 0.8, 2.0);
    add(true, 1.5, 300, 0.9, 0.0);
    return grid;
  }
  for (double blur : {0.0, 2.0}) {
    for (double dp : {1.0, 2.0}) {
      for (double p1 : {50.0, 100.0, 200.0}) {
        for (double p2 : {15.0, 30.0, 50.0}) add(false, dp, p1, p2, blur);
      }
    }
    for (double p1 : {100.0, 300.0}) {
      for (double p2 : {0.7, 0.85}) add(true, 1.5, p1, p2, blur);
    }
  }
  return grid;
}

std::vector<BaselineCircle> RunHoughCircles(const cv::Mat& image, const HoughCirclesSettings& s) {
  cv::Mat gray = Gray8(image);
  if (s.blur_sigma_px > 0.0) {
    cv::GaussianBlur(gray, gray, cv::Size(0, 0), s.blur_sigma_px, s.blur_sigma_px);
  }
  std::vector<cv::Vec3f> found;
  cv::HoughCircles(gray, found, s.alt ? cv::HOUGH_GRADIENT_ALT : cv::HOUGH_GRADIENT, s.dp,
                   s.min_dist_px, s.param1, s.param2, s.min_radius_px, s.max_radius_px);
  std::vector<BaselineCircle> out;
  out.reserve(found.size());
  for (const cv::Vec3f& c : found) out.push_back({c[0], c[1], c[2]});
  return out;
}

std::string ToString(ScoreCorrelation method) {
  return method == ScoreCorrelation::kSpatial ? "spatial" : "filter2d";
}

void CorrelateSpatial(const cv::Mat& src, const cv::Mat& kernel, cv::Mat* dst) {
  if (src.empty() || src.type() != CV_32FC1) {
    throw std::invalid_argument("CorrelateSpatial: source must be a non-empty CV_32FC1 image");
  }
  if (kernel.type() != CV_32FC1 || kernel.rows != kernel.cols || kernel.rows % 2 == 0) {
    throw std::invalid_argument("CorrelateSpatial: kernel must be CV_32FC1, square, odd side");
  }
  const int h = kernel.rows / 2, w = src.cols, rows = src.rows;
  cv::Mat padded;
  cv::copyMakeBorder(src, padded, h, h, h, h, cv::BORDER_CONSTANT, cv::Scalar(0));
  // prefix(y, x) = sum of padded(y, 0 .. x - 1).
  cv::Mat prefix(padded.rows, padded.cols + 1, CV_32F);
  for (int y = 0; y < padded.rows; ++y) {
    const float* p = padded.ptr<float>(y);
    float* s = prefix.ptr<float>(y);
    s[0] = 0.0f;
    for (int x = 0; x < padded.cols; ++x) s[x + 1] = s[x] + p[x];
  }
  struct Tap {
    int column;
    float weight;
  };
  struct KernelRow {
    int run_begin = 0, run_end = 0;  // taps [run_begin, run_end) are exactly 1
    std::vector<Tap> taps;           // the other non-zero taps
  };
  std::vector<KernelRow> kernel_rows(kernel.rows);
  for (int j = 0; j < kernel.rows; ++j) {
    const float* k = kernel.ptr<float>(j);
    KernelRow& kr = kernel_rows[j];
    for (int i = 0; i < kernel.cols;) {
      if (k[i] != 1.0f) {
        ++i;
        continue;
      }
      int e = i;
      while (e < kernel.cols && k[e] == 1.0f) ++e;
      if (e - i > kr.run_end - kr.run_begin) {
        kr.run_begin = i;
        kr.run_end = e;
      }
      i = e;
    }
    for (int i = 0; i < kernel.cols; ++i) {
      if (k[i] != 0.0f && (i < kr.run_begin || i >= kr.run_end)) kr.taps.push_back({i, k[i]});
    }
  }
  dst->create(rows, w, CV_32F);
  for (int y = 0; y < rows; ++y) {
    float* out = dst->ptr<float>(y);
    std::fill(out, out + w, 0.0f);
    for (int j = 0; j < kernel.rows; ++j) {
      const KernelRow& kr = kernel_rows[j];
      const float* p = padded.ptr<float>(y + j);
      const float* s = prefix.ptr<float>(y + j);
      if (kr.run_end > kr.run_begin) {
        const float* hi = s + kr.run_end;
        const float* lo = s + kr.run_begin;
        for (int x = 0; x < w; ++x) out[x] += hi[x] - lo[x];
      }
      for (const Tap& t : kr.taps) {
        const float* q = p + t.column;
        const float wt = t.weight;
        for (int x = 0; x < w; ++x) out[x] += wt * q[x];
      }
    }
  }
}

cv::Mat DiskCoverageKernel(double radius_px, int half) {
  cv::Mat k(2 * half + 1, 2 * half + 1, CV_32F);
  for (int y = 0; y < k.rows; ++y) {
    for (int x = 0; x < k.cols; ++x) {
      k.at<float>(y, x) = static_cast<float>(PixelCoverage(half, half, radius_px, x, y));
    }
  }
  return k;
}

std::vector<BaselineCircle> FindGrainsDirectScore(const cv::Mat& white,
                                                  const DirectScoreOptions& options) {
  if (options.radii_px.empty()) throw std::invalid_argument("FindGrainsDirectScore: no radii");
  const cv::Mat gray = Gray8(white);
  cv::Mat distance;
  cv::absdiff(gray, cv::Scalar(BorderMedian(gray)), distance);
  cv::Mat binary8, binary;
  cv::threshold(distance, binary8, 0, 1, cv::THRESH_BINARY | cv::THRESH_OTSU);
  binary8.convertTo(binary, CV_32F);

  struct Candidate {
    double x, y, score;
    int size_class;
  };
  std::vector<Candidate> candidates;
  for (size_t c = 0; c < options.radii_px.size(); ++c) {
    const double r = options.radii_px[c], r_out = r * (1.0 + options.ring_width) + 0.5;
    const int half = static_cast<int>(std::ceil(r_out)) + 1;
    const cv::Mat disk = DiskCoverageKernel(r, half), outer = DiskCoverageKernel(r_out, half);
    const double disk_area = cv::sum(disk)[0], ring_area = cv::sum(outer)[0] - disk_area;
    cv::Mat disk_fill, outer_fill;
    if (options.correlation == ScoreCorrelation::kSpatial) {
      CorrelateSpatial(binary, disk, &disk_fill);
      CorrelateSpatial(binary, outer, &outer_fill);
    } else {
      cv::filter2D(binary, disk_fill, CV_32F, disk, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
      cv::filter2D(binary, outer_fill, CV_32F, outer, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
    }
    // score = disk fill / disk area - (outer fill - disk fill) / ring area.
    cv::Mat score =
        disk_fill * (1.0 / disk_area + 1.0 / ring_area) - outer_fill * (1.0 / ring_area);
    cv::Mat dilated;
    cv::dilate(score, dilated, cv::Mat());
    for (int y = 1; y + 1 < score.rows; ++y) {
      const float* s = score.ptr<float>(y);
      const float* d = dilated.ptr<float>(y);
      const float* up = score.ptr<float>(y - 1);
      const float* down = score.ptr<float>(y + 1);
      for (int x = 1; x + 1 < score.cols; ++x) {
        const float v = s[x];
        if (v < options.min_score || v < d[x]) continue;
        const double cx = s[x - 1] - 2.0 * v + s[x + 1], cy = up[x] - 2.0 * v + down[x];
        const double dx = cx < 0 ? std::clamp(0.5 * (s[x - 1] - s[x + 1]) / cx, -0.5, 0.5) : 0.0;
        const double dy = cy < 0 ? std::clamp(0.5 * (up[x] - down[x]) / cy, -0.5, 0.5) : 0.0;
        candidates.push_back({x + dx, y + dy, v, static_cast<int>(c)});
      }
    }
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  std::vector<BaselineCircle> accepted;
  for (const Candidate& c : candidates) {
    const double rc = options.radii_px[c.size_class];
    bool clash = false;
    for (const BaselineCircle& a : accepted) {
      const double limit = rc + a.radius_px - options.max_overlap * std::min(rc, a.radius_px);
      if (std::hypot(c.x - a.x_px, c.y - a.y_px) < limit) {
        clash = true;
        break;
      }
    }
    if (!clash) accepted.push_back({c.x, c.y, rc});
  }
  return accepted;
}

HoughCirclesSettings TunedHoughCircles() {
  HoughCirclesSettings s;
  s.dp = 1.0;
  s.min_dist_px = 59.69;
  s.param1 = 50.0;
  s.param2 = 15.0;
  s.min_radius_px = 53;
  s.max_radius_px = 83;
  s.blur_sigma_px = 2.0;
  return s;
}

}  // namespace fringe
