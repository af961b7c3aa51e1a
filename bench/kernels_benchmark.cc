// The hot kernels the other benchmarks do not isolate, on the rig's full frame (5184 x 3456 px,
// the 1000-grain packing of bench_scenes.h, white image rendered without effects):
//  - the disk score's correlation with one disk of the large grains' radius (74.6 px at full
//    resolution), by DFT (as FindGrains does, with the kernel spectrum cached), by cv::filter2D
//    and by the direct spatial sum of studies/accuracy_baselines.h, at full resolution (arg 1) and
//    at FindGrains' auto coarse level for these radii (arg 4): what the coarse search buys;
//  - the Hough transform alone (cv::HoughLinesPointSet as MeasureOrientations calls it) on one
//    grain's bar midpoints, per angle step;
//  - cv::HoughCircles on the whole frame, with the best setting `fringe bench accuracy` found on
//    the small scene (the centre baseline).
// G^2 (g2_benchmark.cc), whole detection (detect_benchmark.cc), orientation per grain
// (orientation_benchmark.cc) and the renderer (render_benchmark.cc) are measured there.
#include <benchmark/benchmark.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "imaging/image_io.h"
#include "imaging/synthetic/reference_scenes.h"
#include "imaging/synthetic/renderer.h"
#include "studies/accuracy_baselines.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kLargeRadiusPx = 74.61;

const cv::Mat& FullFrameWhite() {
  static const cv::Mat white = [] {
    RenderOptions only;
    only.polarized = only.uv = false;
    return RenderScene(FullFramePacking(), only).white;
  }();
  return white;
}

// The grains' binary map at full resolution (1) or averaged over s x s blocks, CV_32F.
const cv::Mat& BinaryMap(int s) {
  static std::vector<std::pair<int, cv::Mat>> maps;
  for (const auto& m : maps) {
    if (m.first == s) return m.second;
  }
  cv::Mat gray, binary, out;
  cv::cvtColor(ToUnitFloat(FullFrameWhite()), gray, cv::COLOR_BGR2GRAY);
  cv::threshold(gray, binary, 0.5, 1.0, cv::THRESH_BINARY_INV);
  if (s == 1) {
    out = binary;
  } else {
    cv::resize(binary, out, cv::Size(binary.cols / s, binary.rows / s), 0, 0, cv::INTER_AREA);
  }
  maps.emplace_back(s, out);
  return maps.back().second;
}

cv::Mat Kernel(int s) {
  const double r = kLargeRadiusPx / s;
  return DiskCoverageKernel(r, static_cast<int>(std::ceil(r)) + 1);
}

// The map's spectrum, the cached kernel's spectrum, their product and the inverse DFT: one
// convolution as FindGrains' SpectralConvolver does it (the map's DFT counted every time).
void BM_ScoreCorrelationDft(benchmark::State& state) {
  const int s = static_cast<int>(state.range(0));
  const cv::Mat& map = BinaryMap(s);
  const cv::Mat kernel = Kernel(s);
  const int half = kernel.rows / 2;
  const int h = cv::getOptimalDFTSize(map.rows + half), w = cv::getOptimalDFTSize(map.cols + half);
  cv::Mat wrapped = cv::Mat::zeros(h, w, CV_32F), kernel_spectrum;
  for (int y = 0; y < kernel.rows; ++y) {
    for (int x = 0; x < kernel.cols; ++x) {
      wrapped.at<float>((y - half + h) % h, (x - half + w) % w) = kernel.at<float>(y, x);
    }
  }
  cv::dft(wrapped, kernel_spectrum, 0);
  for (auto _ : state) {
    cv::Mat padded = cv::Mat::zeros(h, w, CV_32F), spectrum, product, out;
    map.copyTo(padded(cv::Rect(0, 0, map.cols, map.rows)));
    cv::dft(padded, spectrum, 0);
    cv::mulSpectrums(spectrum, kernel_spectrum, product, 0);
    cv::idft(product, out, cv::DFT_SCALE | cv::DFT_REAL_OUTPUT);
    benchmark::DoNotOptimize(out.data);
  }
  state.counters["kernel_side"] = kernel.rows;
}
BENCHMARK(BM_ScoreCorrelationDft)->Arg(1)->Arg(4)->Unit(benchmark::kMillisecond);

void BM_ScoreCorrelationFilter2D(benchmark::State& state) {
  const int s = static_cast<int>(state.range(0));
  const cv::Mat& map = BinaryMap(s);
  const cv::Mat kernel = Kernel(s);
  cv::Mat out;
  for (auto _ : state) {
    cv::filter2D(map, out, CV_32F, kernel, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
    benchmark::DoNotOptimize(out.data);
  }
  state.counters["kernel_side"] = kernel.rows;
}
BENCHMARK(BM_ScoreCorrelationFilter2D)->Arg(1)->Arg(4)->Unit(benchmark::kMillisecond);

void BM_ScoreCorrelationSpatial(benchmark::State& state) {
  const int s = static_cast<int>(state.range(0));
  const cv::Mat& map = BinaryMap(s);
  const cv::Mat kernel = Kernel(s);
  cv::Mat out;
  for (auto _ : state) {
    CorrelateSpatial(map, kernel, &out);
    benchmark::DoNotOptimize(out.data);
  }
  state.counters["kernel_side"] = kernel.rows;
}
BENCHMARK(BM_ScoreCorrelationSpatial)->Arg(1)->Arg(4)->Unit(benchmark::kMillisecond);

// One grain of radius 60 px with an 8 px bar at 30 degrees: the midpoints of the bright runs of
// every row and column, relative to the centre (as orientation.cc collects them).
std::vector<cv::Point2f> BarMidpoints() {
  const double r = 60.0, half = 4.0, theta = 30.0 * kPi / 180.0;
  const double nx = -std::sin(theta), ny = std::cos(theta);
  auto bright = [&](int x, int y) {
    return x * x + y * y <= (r - 3) * (r - 3) && std::abs(x * nx + y * ny) <= half;
  };
  std::vector<cv::Point2f> points;
  const int n = static_cast<int>(r);
  for (int pass = 0; pass < 2; ++pass) {
    for (int a = -n; a <= n; ++a) {
      int start = 0;
      bool in = false;
      for (int b = -n; b <= n + 1; ++b) {
        const bool v = b <= n && (pass == 0 ? bright(b, a) : bright(a, b));
        if (v && !in) start = b;
        if (!v && in) {
          const float mid = 0.5f * static_cast<float>(start + b - 1);
          points.push_back(pass == 0 ? cv::Point2f(mid, static_cast<float>(a))
                                     : cv::Point2f(static_cast<float>(a), mid));
        }
        in = v;
      }
    }
  }
  return points;
}

// Arg: the angle step in thousandths of a degree; the rho band of the default options (8 px).
void BM_HoughLinesPointSet(benchmark::State& state) {
  const std::vector<cv::Point2f> points = BarMidpoints();
  const double step = 1e-3 * static_cast<double>(state.range(0)) * kPi / 180.0;
  std::vector<cv::Vec3d> lines;
  for (auto _ : state) {
    cv::HoughLinesPointSet(points, lines, 16, 6, -8.5, 8.5, 1.0, 0.0, kPi, step);
    benchmark::DoNotOptimize(lines.data());
  }
  state.counters["points"] = static_cast<double>(points.size());
}
BENCHMARK(BM_HoughLinesPointSet)
    ->Arg(250)
    ->Arg(1000)
    ->Arg(2000)
    ->Arg(4000)
    ->Unit(benchmark::kMicrosecond);

void BM_HoughCirclesFullFrame(benchmark::State& state) {
  const HoughCirclesSettings s = TunedHoughCircles();
  size_t found = 0;
  for (auto _ : state) found = RunHoughCircles(FullFrameWhite(), s).size();
  state.counters["circles"] = static_cast<double>(found);
}
BENCHMARK(BM_HoughCirclesFullFrame)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace fringe
