// `fringe slurm --submit` through a real SLURM: the test starts munged, slurmctld
// and slurmd for this machine alone from a temporary folder (tests/cluster/local_slurm.sh:
// nothing written to /etc, no systemd), submits a small rendered experiment as a two-task job
// array and its afterok merge, polls squeue, and checks the merged tracks.csv, contacts.csv and
// steps.csv byte for byte against a single-process run. Then it cancels an array task mid-way
// (scancel): the merge never starts (its dependency can no longer be met), the merge run by hand
// exits 3 naming the task's steps, and resubmitting that task alone and the merge completes the
// run, identical again. Where the machine cannot run the daemons (not root, no slurm-wlm), the
// tests are skipped with the reason.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <regex>
#include <string>
#include <thread>

#include "tests/testing/test_util.h"
#include "util/file_lock.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using testing::Slurp;

testing::CommandResult Shell(const std::string& command_line) {
  return testing::RunCommandLine(command_line);
}

testing::CommandResult Fringe(const std::string& args) {
  return Shell(std::string(FRINGE_BINARY) + " " + args);
}

std::string Trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

// A job's (or an array task's, "J_1") state as squeue keeps it for finished jobs (MinJobAge).
std::string JobState(const std::string& job) {
  return Trim(Shell("squeue -h -t all -j " + job + " -o %T").out);
}

// Polls until `job` (and every task of an array) has ended; returns its state(s), one per line.
std::string WaitForJob(const std::string& job, double timeout_s = 600) {
  const auto start = std::chrono::steady_clock::now();
  while (true) {
    const std::string states = JobState(job);
    if (!states.empty() && states.find("PENDING") == std::string::npos &&
        states.find("RUNNING") == std::string::npos &&
        states.find("CONFIGURING") == std::string::npos &&
        states.find("COMPLETING") == std::string::npos) {
      return states;
    }
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >
        timeout_s) {
      return "TIMEOUT (" + states + ")";
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
}

class SlurmEndToEnd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    const std::string cluster = dir_->File("cluster");
    fs::create_directories(cluster);
    const auto r = Shell(std::string("bash ") + FRINGE_LOCAL_SLURM + " start " + cluster);
    if (r.exit_code != 0) {
      skip_ = r.exit_code == 77 ? Trim(r.err)
                                : "local_slurm.sh start failed (exit " +
                                      std::to_string(r.exit_code) + "): " + Trim(r.err);
      if (r.exit_code != 77) failed_start_ = true;
      return;
    }
    started_ = true;
    setenv("SLURM_CONF", (cluster + "/slurm.conf").c_str(), 1);
    // The experiment and the single-process run every sharded one must reproduce.
    ASSERT_EQ(testing::RenderSmallSequence(FRINGE_BINARY, dir_->path()), "");
    const auto f = Fringe("process " + Manifest() + " --threads 2 --out " + dir_->File("single"));
    ASSERT_EQ(f.exit_code, 0) << f.err;
  }
  static void TearDownTestSuite() {
    if (started_) {
      Shell(std::string("bash ") + FRINGE_LOCAL_SLURM + " stop " + dir_->File("cluster"));
      unsetenv("SLURM_CONF");
    }
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (failed_start_) FAIL() << skip_;
    if (!started_) GTEST_SKIP() << "skipped: no local SLURM cluster here: " << skip_;
  }
  static std::string Manifest() { return dir_->File("images") + "/experiment.json"; }
  static void ExpectSameTables(const std::string& out) {
    for (const char* f : {"tracks.csv", "contacts.csv", "steps.csv"}) {
      const std::string a = Slurp(dir_->File("single") + "/" + f), b = Slurp(out + "/" + f);
      EXPECT_FALSE(a.empty()) << f;
      EXPECT_TRUE(a == b) << f << " differs from the single run's";
    }
  }
  // "process job 12 (array 0-1, 2 tasks)" / "merge job 13 (afterok:12)" -> the two ids.
  static std::pair<std::string, std::string> JobIds(const std::string& out) {
    std::smatch p, m;
    EXPECT_TRUE(std::regex_search(out, p, std::regex("process job (\\d+)"))) << out;
    EXPECT_TRUE(std::regex_search(out, m, std::regex("merge job (\\d+)"))) << out;
    return {p.size() > 1 ? p[1].str() : "", m.size() > 1 ? m[1].str() : ""};
  }
  static testing::TempDir* dir_;
  static bool started_, failed_start_;
  static std::string skip_;
};
testing::TempDir* SlurmEndToEnd::dir_ = nullptr;
bool SlurmEndToEnd::started_ = false;
bool SlurmEndToEnd::failed_start_ = false;
std::string SlurmEndToEnd::skip_;

TEST_F(SlurmEndToEnd, AJobArrayAndItsMergeGiveTheSingleRunsTables) {
  const std::string out = dir_->File("sharded");
  const auto r = Fringe("slurm " + Manifest() + " --out " + out + " --shards 2 --submit");
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const auto [array, merge] = JobIds(r.out);
  EXPECT_EQ(WaitForJob(merge), "COMPLETED") << Slurp(out + "/slurm/merge_" + merge + ".out");
  EXPECT_EQ(WaitForJob(array), "COMPLETED\nCOMPLETED");
  ExpectSameTables(out);
  // Each task did its own block.
  for (int i = 0; i < 2; ++i) {
    const std::string record = Slurp(out + "/shards/shard_" + std::to_string(i) + "_of_2.json");
    EXPECT_NE(record.find("\"status\": \"finished\""), std::string::npos) << record;
  }
  EXPECT_TRUE(fs::exists(out + "/report.html"));
}

TEST_F(SlurmEndToEnd, ACancelledTaskIsNamedByTheMergeAndResubmittingItCompletesTheRun) {
  const std::string out = dir_->File("cancelled");
  // Task 1 will block on its first step's lock (held here) until it is cancelled: mid-way.
  fs::create_directories(out + "/steps/step_00004");
  FileLock held = FileLock::Wait(out + "/steps/step_00004/.lock", FileLock::Mode::kExclusive);
  auto r = Fringe("slurm " + Manifest() + " --out " + out + " --shards 2 --submit");
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const auto [array, merge] = JobIds(r.out);
  // Wait until task 1 is running and has written its record, then cancel it.
  const std::string record = out + "/shards/shard_1_of_2.json";
  for (int i = 0; i < 3000 && !fs::exists(record); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(fs::exists(record)) << JobState(array);
  EXPECT_EQ(JobState(array + "_1"), "RUNNING");
  ASSERT_EQ(Shell("scancel " + array + "_1").exit_code, 0);
  EXPECT_EQ(WaitForJob(array + "_1"), "CANCELLED");
  EXPECT_EQ(WaitForJob(array + "_0"), "COMPLETED");
  held.Release();
  // The merge's afterok can never be met: SLURM leaves it pending; cancel it.
  std::string reason;
  for (int i = 0; i < 100; ++i) {
    reason = Trim(Shell("squeue -h -j " + merge + " -o %r").out);
    if (reason == "DependencyNeverSatisfied") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_EQ(reason, "DependencyNeverSatisfied");
  Shell("scancel " + merge);

  // The merge by hand: exit 3, the cancelled task's steps and how to resubmit it.
  r = Fringe("process " + Manifest() + " --out " + out + " --no-report");
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("5 of 9 steps missing, nothing tracked: steps 4, 5, 6, 7, 8"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("shard 1/2: its record says running since"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("sbatch --parsable --array=1 " + out + "/slurm/process.sbatch"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(out + "/tracks.csv"));

  // Resubmit that task alone, then the merge after it.
  r = Shell("sbatch --parsable --array=1 " + out + "/slurm/process.sbatch");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string again = Trim(r.out.substr(0, r.out.find(';')));
  r = Shell("sbatch --parsable --dependency=afterok:" + again + " " + out + "/slurm/merge.sbatch");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string merge2 = Trim(r.out.substr(0, r.out.find(';')));
  EXPECT_EQ(WaitForJob(merge2), "COMPLETED") << Slurp(out + "/slurm/merge_" + merge2 + ".out");
  EXPECT_EQ(WaitForJob(again), "COMPLETED");
  ExpectSameTables(out);
}

}  // namespace
}  // namespace fringe
