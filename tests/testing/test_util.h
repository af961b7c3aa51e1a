// Shared helpers for Fringe's tests: temporary folders, scenes with closed-form answers, and
// small image statistics.
#ifndef FRINGE_TESTS_TESTING_TEST_UTIL_H_
#define FRINGE_TESTS_TESTING_TEST_UTIL_H_

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <opencv2/core.hpp>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "imaging/synthetic/calibration_scenes.h"
#include "imaging/synthetic/scene.h"

namespace fringe {
namespace testing {

// A fresh folder under the system temp dir, removed with its contents on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

// A whole file's bytes ("" if it cannot be read: tests compare, they do not diagnose).
std::string Slurp(const std::string& path);
// Writes `bytes` to `path`, replacing it.
void Spit(const std::string& path, const std::string& bytes);

// Runs a shell command line with stdin from /dev/null; captures its exit code (-1 if it did not
// exit normally), stdout and stderr.
struct CommandResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};
CommandResult RunCommandLine(const std::string& command_line);

// The small rendered sequence several end-to-end suites run on: samples/scene_small.json sheared
// one cycle (amplitude 0.01, steps of 0.0025: 9 steps), rendered with blur 0.7 and noise 0.01,
// all seeded. Writes dir/seq (`fringe synth sequence`: the truth) and dir/images (`fringe synth
// render-sequence`: dir/images/experiment.json and the step images). Rendered once per fringe
// binary into a cache in the build folder (a suite's every test process would otherwise render
// it again), then copied, so a test may change its copy. Returns "" or what failed.
std::string RenderSmallSequence(const std::string& fringe_binary, const std::string& dir);

// Path of a real test image under tests/data (their licences and provenance: tests/data/README.md).
std::string TestDataPath(const std::string& relative);

// Path of `name` in the folder named by the environment variable FRINGE_EXTRA_DATA (data whose
// licence keeps it out of the repository: tests/data/README.md), or "" when the variable is
// unset or empty or the file is not there: the test then skips, saying what is missing.
std::string ExtraDataPath(const std::string& name);

// Two loaded grains (three balanced contacts each, 0.3 and 0.6 N) and an unloaded one, radius
// 25 px, rig optics (9.4 px/mm, blur 1 px, noise 0.02): the forces fit's small known scene.
Scene ThreeGrainsScene();

// BrazilianDiskScene lives in imaging/synthetic/calibration_scenes.h (the calibration uses it).
using ::fringe::BrazilianDiskScene;

// Mean of a CV_32FC1 image over the pixels whose centres are within `radius` of (cx, cy).
double MeanInDisk(const cv::Mat& image, double cx, double cy, double radius);

// Index of the item (anything with x_px, y_px) nearest to (x, y) within `max_distance`, or -1;
// its distance goes to *distance when found.
template <typename Item>
int NearestIndex(
    const std::vector<Item>& items, double x, double y, double max_distance, double* distance) {
  int best = -1;
  double best_d = max_distance;
  for (size_t i = 0; i < items.size(); ++i) {
    const double d = std::hypot(items[i].x_px - x, items[i].y_px - y);
    if (d < best_d) {
      best_d = d;
      best = static_cast<int>(i);
    }
  }
  if (best >= 0) *distance = best_d;
  return best;
}

// A case of an options struct's Check(): what to break and the field its message must name.
template <typename Options>
struct OptionsCheckCase {
  std::string name;
  std::function<void(Options&)> mutate;
  std::string field;
};
template <typename Options>
void PrintTo(const OptionsCheckCase<Options>& c, std::ostream* os) {
  *os << c.name;
}

// Expects options.Check() to throw std::invalid_argument reading
// "<type>.<field> = <value>: ... must be <bound>".
template <typename Options>
void ExpectCheckNamesField(const Options& options,
                           const std::string& type,
                           const OptionsCheckCase<Options>& c) {
  try {
    options.Check();
    ADD_FAILURE() << "Check() accepted " << c.name;
  } catch (const std::invalid_argument& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(type + "." + c.field + " = ", 0), 0u) << message;
    EXPECT_NE(message.find("must be "), std::string::npos) << message;
  }
}

}  // namespace testing
}  // namespace fringe

#endif  // FRINGE_TESTS_TESTING_TEST_UTIL_H_
