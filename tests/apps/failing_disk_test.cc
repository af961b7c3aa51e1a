// Failing disks, interrupted writes and concurrent runs, through `fringe process`
// on a small rendered sequence (50 grains, 9 steps):
// - past a file-size limit (ulimit -f, RLIMIT_FSIZE) and on a full file system (a 16 MB tmpfs,
//   where the machine lets the test mount one): a clear error naming the file, the earlier run's
//   files byte for byte as they were, no temporary left;
// - kill -9 at many moments of a run: every file present afterwards parses (only temporaries of
//   the killed process may remain, and the next run removes them);
// - a read-only output folder, an output path that is a file: clear errors;
// - two runs on one folder at once: the second refuses, the first finishes intact.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "imaging/image_io.h"
#include "tests/testing/hostile.h"
#include "tests/testing/test_util.h"
#include "util/atomic_file.h"
#include "util/csv_table.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Slurp;

testing::CommandResult Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

std::string LastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  const size_t nl = t.rfind('\n');
  return nl == std::string::npos ? t : t.substr(nl + 1);
}

// Temporaries left under `dir` (names TemporaryPathFor gives).
int Temporaries(const std::string& dir) {
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    n += e.is_regular_file() && ParseTemporaryName(e.path().filename().string(), nullptr, nullptr);
  }
  return n;
}

// Every file under `dir` but the locks and temporaries, parsed by its kind; returns how many.
int ParseEveryFile(const std::string& dir) {
  int parsed = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    const std::string ext = e.path().extension().string();
    if (name == ".fringe.lock" || name == ".lock" || name == ".chain.lock" ||
        ParseTemporaryName(name, nullptr, nullptr)) {
      continue;
    }
    const std::string path = e.path().string();
    if (ext == ".json") {
      EXPECT_NO_THROW(json::parse(Slurp(path))) << path;
    } else if (ext == ".csv") {
      EXPECT_NO_THROW(CsvTable::Load(path)) << path;
    } else if (ext == ".png" || ext == ".tiff") {
      EXPECT_NO_THROW(ReadImage(path)) << path;
    } else if (ext == ".html") {
      const std::string html = Slurp(path);
      EXPECT_NE(html.find("</html>"), std::string::npos) << path << " is cut short";
    } else {
      ADD_FAILURE() << "unexpected file " << path;
    }
    ++parsed;
  }
  return parsed;
}

class FailingDisk : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    ASSERT_EQ(testing::RenderSmallSequence(FRINGE_BINARY, dir_->path()), "");
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Manifest() { return dir_->File("images") + "/experiment.json"; }
  static testing::TempDir* dir_;
};
testing::TempDir* FailingDisk::dir_ = nullptr;

TEST_F(FailingDisk, AFileSizeLimitFailsClearlyAndKeepsTheEarlierRun) {
  testing::TempDir out;
  auto r = Fringe("process " + Manifest() + " --threads 2 --out " + out.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string before = testing::TreeDigest(out.path());
  // The rerun resumes every step and rewrites the tables: tracks.csv is ~100 kB, the limit 8 kB
  // (dash counts ulimit -f in 512-byte blocks).
  const std::string limited = "ulimit -f 16; exec " + std::string(FRINGE_BINARY) + " process " +
                              Manifest() + " --threads 2 --out " + out.path();
  testing::HostileRun run = testing::RunHostile(limited);
  EXPECT_EQ(run.exit_code, 1) << "signal " << run.signal << ": " << run.err;
  std::string last = LastLine(run.err);
  EXPECT_NE(last.find(out.path() + "/tracks.csv: cannot write: write failed: File too large"),
            std::string::npos)
      << run.err;
  EXPECT_EQ(Temporaries(out.path()), 0);
  EXPECT_EQ(testing::TreeDigest(out.path()), before);
  // Other options: every step is redone, and no grains.json can be written.
  run = testing::RunHostile(limited + " --config fast");
  EXPECT_EQ(run.exit_code, 1) << "signal " << run.signal << ": " << run.err;
  last = LastLine(run.err);
  EXPECT_NE(last.find("every step failed, nothing tracked"), std::string::npos) << run.err;
  EXPECT_NE(last.find("grains.json: cannot write: write failed: File too large"), std::string::npos)
      << run.err;
  EXPECT_EQ(Temporaries(out.path()), 0);
  EXPECT_EQ(testing::TreeDigest(out.path()), before);
}

TEST_F(FailingDisk, AFullFileSystemFailsClearlyAndKeepsTheEarlierRun) {
  testing::TempDir dir;
  const std::string mnt = dir.File("small");
  fs::create_directories(mnt);
  const auto m = testing::RunCommandLine("mount -t tmpfs -o size=16m tmpfs " + mnt);
  if (m.exit_code != 0) {
    GTEST_SKIP() << "skipped: cannot mount a tmpfs here (" << m.err << ")";
  }
  struct Unmount {
    std::string path;
    ~Unmount() { testing::RunCommandLine("umount " + path); }
  } unmount{mnt};
  const std::string out = mnt + "/run";
  auto r = Fringe("process " + Manifest() + " --threads 2 --no-report --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string before = testing::TreeDigest(out);
  // Fill what is left, then rerun with other options: no grains.json can be written.
  testing::RunCommandLine("dd if=/dev/zero of=" + mnt + "/filler bs=4k 2>/dev/null");
  const testing::HostileRun run =
      testing::RunHostile(std::string(FRINGE_BINARY) + " process " + Manifest() +
                          " --threads 2 --config fast " + "--no-report --out " + out);
  EXPECT_EQ(run.exit_code, 1) << "signal " << run.signal << ": " << run.err;
  EXPECT_NE(LastLine(run.err).find("every step failed, nothing tracked"), std::string::npos)
      << run.err;
  EXPECT_NE(run.err.find("No space left on device"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find(out), std::string::npos) << run.err;
  EXPECT_EQ(Temporaries(out), 0);
  EXPECT_EQ(testing::TreeDigest(out), before);
  // With room again, the same command completes.
  fs::remove(mnt + "/filler");
  r = Fringe("process " + Manifest() + " --threads 2 --config fast --no-report --out " + out);
  EXPECT_EQ(r.exit_code, 0) << r.err << Slurp(out + "/failed_steps.json");
}

TEST_F(FailingDisk, KillNineAtAnyMomentLeavesOnlyFilesThatParse) {
  testing::TempDir out;
  // Kill a full run (detection, tracking, avalanches, report) at moments spread over it.
  const auto start = std::chrono::steady_clock::now();
  auto r = Fringe("process " + Manifest() + " --threads 2 --out " + out.File("clean"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const double full_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const std::string run = out.File("killed");
  int checked = 0;
  for (int k = 1; k <= 8; ++k) {
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const std::string command = "exec " + std::string(FRINGE_BINARY) + " process " + Manifest() +
                                  " --threads 2 --out " + run + " >/dev/null 2>&1";
      execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    // Each attempt resumes the one before, so later kills land later in the run.
    std::this_thread::sleep_for(std::chrono::duration<double>(full_s * k / 9.0));
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    if (fs::exists(run)) checked += ParseEveryFile(run);
  }
  EXPECT_GT(checked, 10);
  r = Fringe("process " + Manifest() + " --threads 2 --out " + run);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Temporaries(run), 0);  // the killed runs' temporaries were removed
  ParseEveryFile(run);
  for (const char* f : {"tracks.csv", "contacts.csv", "steps.csv"}) {
    EXPECT_TRUE(Slurp(run + "/" + f) == Slurp(out.File("clean/") + f)) << f;
  }
}

TEST_F(FailingDisk, ReadOnlyFoldersAndOutputsOfAnotherKindAreClearErrors) {
  testing::TempDir dir;
  // --out names a file.
  testing::Spit(dir.File("a_file"), "not a folder\n");
  testing::HostileCase file{"--out is a file",
                            "process " + Manifest() + " --out " + dir.File("a_file"),
                            dir.File("a_file"),
                            1,
                            {"--out " + dir.File("a_file") + ": exists and is not a folder"}};
  testing::ExpectRefused(FRINGE_BINARY, file);
  // A file's output names a folder.
  fs::create_directories(dir.File("a_folder"));
  testing::HostileCase folder{"--out of a file is a folder",
                              "synth packing --grains 10 --phi 0.5 --width 800 --height 800 "
                              "--out " +
                                  dir.File("a_folder"),
                              dir.File("a_folder"),
                              1,
                              {dir.File("a_folder")}};
  testing::ExpectRefused(FRINGE_BINARY, folder);
  // A read-only folder: a read-only tmpfs as root (permissions do not stop root), else 0555.
  const std::string ro = dir.File("ro");
  fs::create_directories(ro);
  bool mounted = false;
  if (geteuid() == 0) {
    mounted = testing::RunCommandLine("mount -t tmpfs -o size=64k,ro tmpfs " + ro).exit_code == 0;
    if (!mounted) GTEST_SKIP() << "skipped (read-only part): root, and no tmpfs can be mounted";
  } else {
    fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
  }
  testing::HostileCase readonly{"read-only output folder",
                                "process " + Manifest() + " --out " + ro,
                                ro,
                                1,
                                {"--out " + ro + ": cannot write into the folder"}};
  const testing::HostileRun r = testing::ExpectRefused(FRINGE_BINARY, readonly);
  EXPECT_TRUE(r.err.find("Read-only file system") != std::string::npos ||
              r.err.find("Permission denied") != std::string::npos)
      << r.err;
  testing::HostileCase readonly_sub{"a folder to create inside a read-only one",
                                    "process " + Manifest() + " --out " + ro + "/run",
                                    ro,
                                    1,
                                    {"--out " + ro + "/run: cannot create the folder"}};
  testing::ExpectRefused(FRINGE_BINARY, readonly_sub);
  if (mounted) testing::RunCommandLine("umount " + ro);
}

TEST_F(FailingDisk, ASecondRunOnTheSameFolderRefusesWhileTheFirstRuns) {
  testing::TempDir out;
  const std::string run = out.File("run");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const std::string command = "exec " + std::string(FRINGE_BINARY) + " process " + Manifest() +
                                " --threads 1 --out " + run + " >/dev/null 2>&1";
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // Once the first has written a step it holds the folder: the second must refuse.
  const std::string first_step = run + "/steps/step_00000/grains.json";
  for (int i = 0; i < 6000 && !fs::exists(first_step); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const auto second = Fringe("process " + Manifest() + " --threads 1 --out " + run);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_EQ(second.exit_code, 1) << second.err;
  EXPECT_NE(second.err.find(run + ": another fringe process is running on this folder"),
            std::string::npos)
      << second.err;
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_GT(ParseEveryFile(run), 15);
  EXPECT_EQ(json::parse(Slurp(run + "/process.json"))["headline"]["computed"], 9);
}

}  // namespace
}  // namespace fringe
