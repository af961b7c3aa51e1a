#include "tests/testing/test_util.h"

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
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

CommandResult RunCommandLine(const std::string& command_line) {
  TempDir tmp;
  const std::string out = tmp.File("out.txt"), err = tmp.File("err.txt");
  const std::string command = command_line + " >" + out + " 2>" + err + " </dev/null";
  const int status = std::system(command.c_str());
  CommandResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = Slurp(out);
  r.err = Slurp(err);
  return r;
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
