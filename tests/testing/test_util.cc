#include "tests/testing/test_util.h"

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace fringe {
namespace testing {

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  const auto base = std::filesystem::temp_directory_path() /
                    ("fringe_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) +
                     "_" + std::to_string(std::random_device{}()));
  std::filesystem::create_directories(base);
  path_ = base.string();
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void Spit(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
}

std::string SharedDataPath(const std::string& relative) {
  return std::string(FRINGE_SHARED_DATA_DIR) + "/" + relative;
}

Scene BrazilianDiskScene(
    double force_N, double radius_px, int size_px, double px_per_mm, double fringe_value_N_per_m) {
  constexpr double kPi = 3.14159265358979323846;
  Scene s;
  s.image.width = size_px;
  s.image.height = size_px;
  s.image.px_per_mm = px_per_mm;
  s.material.fringe_value_N_per_m = fringe_value_N_per_m;
  Grain g;
  g.id = 0;
  g.x_px = 0.5 * (size_px - 1);
  g.y_px = 0.5 * (size_px - 1);
  g.radius_px = radius_px;
  g.contacts.push_back({0.5 * kPi, force_N, 0.0, -1, Wall::kNone});
  g.contacts.push_back({-0.5 * kPi, force_N, 0.0, -1, Wall::kNone});
  s.grains.push_back(g);
  PolarizedImageSpec p;
  p.bit_depth = 32;
  s.polarized = p;
  return s;
}

double MeanInDisk(const cv::Mat& image, double cx, double cy, double radius) {
  if (image.type() != CV_32FC1) throw std::invalid_argument("MeanInDisk: expected CV_32FC1");
  double sum = 0.0;
  long count = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= radius * radius) {
        sum += image.at<float>(y, x);
        ++count;
      }
    }
  }
  return count > 0 ? sum / count : 0.0;
}

}  // namespace testing
}  // namespace fringe
