#include "tests/testing/test_util.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

#include "imaging/synthetic/effects.h"
#include "util/content_hash.h"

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

Scene ThreeGrainsScene() {
  Scene s;
  s.image.width = 200;
  s.image.height = 90;
  s.image.px_per_mm = 9.4;
  s.polarized = PolarizedImageSpec{};
  s.effects = BlurThenNoise(1.0, 0.02, 3);
  for (int i = 0; i < 3; ++i) {
    Grain g;
    g.id = 10 + i;
    g.x_px = 35 + 65 * i;
    g.y_px = 45;
    g.radius_px = 25;
    for (int k = 0; k < 3; ++k) {
      Contact c;
      c.angle_rad = 0.4 + 2 * 3.14159265358979 / 3 * k;
      c.normal_N = i < 2 ? 0.3 * (i + 1) : 0.0;
      g.contacts.push_back(c);
    }
    s.grains.push_back(g);
  }
  return s;
}

std::string TestDataPath(const std::string& relative) {
  return std::string(FRINGE_TEST_DATA_DIR) + "/" + relative;
}

std::string ExtraDataPath(const std::string& name) {
  const char* folder = std::getenv("FRINGE_EXTRA_DATA");
  if (folder == nullptr || *folder == '\0') return "";
  const std::string path = std::string(folder) + "/" + name;
  std::error_code error;
  return std::filesystem::is_regular_file(path, error) ? path : "";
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

std::string RenderSmallSequence(const std::string& fringe_binary, const std::string& dir) {
  namespace fs = std::filesystem;
  const std::string scene = std::string(FRINGE_SAMPLES_DIR) + "/scene_small.json";
  // Paths inside the cache are relative (the commands run there), so the copies hold no trace of
  // where they were made.
  const std::string commands =
      fringe_binary + " synth sequence --scene " + scene +
      " --cycles 1 --amplitude 0.01 --strain-step 0.0025 --quiet --out seq && " + fringe_binary +
      " synth render-sequence seq/experiment.json --blur 0.7 --noise 0.01 --out images";
  struct stat binary {};
  if (::stat(fringe_binary.c_str(), &binary) != 0) return fringe_binary + ": not found";
  const std::string key =
      HashHex(commands + " " + std::to_string(binary.st_size) + " " +
              std::to_string(binary.st_mtim.tv_sec) + "." + std::to_string(binary.st_mtim.tv_nsec));
  const fs::path cache = fs::path(FRINGE_TEST_CACHE_DIR) / ("small_sequence_" + key);
  std::error_code ec;
  fs::create_directories(FRINGE_TEST_CACHE_DIR, ec);
  // One process renders; the others wait for it on the lock, then copy.
  const std::string lock_path = cache.string() + ".lock";
  const int lock = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock < 0 || ::flock(lock, LOCK_EX) != 0) {
    if (lock >= 0) ::close(lock);
    return lock_path + ": cannot lock";
  }
  std::string error;
  if (!fs::exists(cache / "images" / "experiment.json")) {
    // What an earlier binary rendered is stale now: its folder and its lock file.
    const std::string current = cache.filename().string();
    for (const auto& entry : fs::directory_iterator(FRINGE_TEST_CACHE_DIR, ec)) {
      const std::string name = entry.path().filename().string();
      if (name.rfind("small_sequence_", 0) == 0 && name.rfind(current, 0) != 0) {
        fs::remove_all(entry.path(), ec);
      }
    }
    const fs::path building = cache.string() + ".building";
    fs::remove_all(building, ec);
    fs::create_directories(building, ec);
    const CommandResult r = RunCommandLine("cd '" + building.string() + "' && " + commands);
    if (r.exit_code != 0) {
      error = "rendering the small sequence failed (exit " + std::to_string(r.exit_code) +
              "): " + r.err;
    } else {
      fs::rename(building, cache, ec);
      if (ec) error = cache.string() + ": " + ec.message();
    }
  }
  ::close(lock);
  if (!error.empty()) return error;
  fs::create_directories(dir, ec);
  for (const char* part : {"seq", "images"}) {
    fs::copy(cache / part, fs::path(dir) / part, fs::copy_options::recursive, ec);
    if (ec)
      return (fs::path(dir) / part).string() + ": cannot copy the cached sequence: " + ec.message();
  }
  return "";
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
