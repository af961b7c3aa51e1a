// `fringe slurm` without SLURM: the two batch scripts it writes (their #SBATCH lines, absolute
// and quoted paths, the exact fringe process command lines, bash accepting them), the merge
// script run by bash as it would run on a node, bad input that fails before anything is
// written, and --submit where there is no sbatch. Submitting to a real cluster is
// tests/cluster's job.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using testing::Slurp;
using testing::Spit;

testing::CommandResult Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

int Lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

// One word for the shell that runs the test's command lines.
std::string Quote(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  for (size_t end; (end = text.find('\n', start)) != std::string::npos; start = end + 1) {
    lines.push_back(text.substr(start, end - start));
  }
  return lines;
}

bool HasLine(const std::vector<std::string>& lines, const std::string& line) {
  return std::find(lines.begin(), lines.end(), line) != lines.end();
}

// samples/experiment_small: 5 steps of the 50-grain sample scene, as grains.json tables.
const std::string kManifest = std::string(FRINGE_SAMPLES_DIR) + "/experiment_small/experiment.json";
constexpr int kManifestSteps = 5;

class SlurmCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    std::string pairs = "g2,pressure\n";
    for (int i = 1; i <= 12; ++i) {
      pairs += std::to_string(0.002 * i) + "," + std::to_string(250.0 * 0.002 * i) + "\n";
    }
    Spit(dir_->File("pairs.csv"), pairs);
    const auto r = Fringe("calibrate --pairs " + dir_->File("pairs.csv") +
                          " --model linear --out " + Calibration());
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Calibration() { return dir_->File("cal.json"); }
  static testing::TempDir* dir_;
};
testing::TempDir* SlurmCli::dir_ = nullptr;

TEST_F(SlurmCli, IsListedInTheHelp) {
  const auto r = Fringe("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("  slurm "), std::string::npos) << r.out;
  const auto help = Fringe("slurm --help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("--shards"), std::string::npos) << help.out;
}

TEST_F(SlurmCli, WritesTheArrayAndTheMergeScripts) {
  testing::TempDir tmp;
  // A space, a single quote and a % in the folder: bash, sbatch and SLURM's %A patterns each
  // need their own quoting.
  const std::string out = tmp.File("run dir's 50%");
  const auto r = Fringe("slurm " + kManifest + " --out " + Quote(out) + " --shards 3" +
                        " --cpus-per-task 4 --config fast --calibration " + Calibration() +
                        " --sbatch-args \"--partition short -t 01:00:00 --mem=4G --comment "
                        "'two words'\"");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string process_path = out + "/slurm/process.sbatch";
  const std::string merge_path = out + "/slurm/merge.sbatch";
  EXPECT_NE(r.out.find(process_path), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(merge_path), std::string::npos) << r.out;
  for (const std::string& p : {process_path, merge_path}) {
    ASSERT_TRUE(fs::is_regular_file(p)) << p;
    EXPECT_NE(fs::status(p).permissions() & fs::perms::owner_exec, fs::perms::none) << p;
    const auto bash = testing::RunCommandLine("bash -n " + Quote(p));
    EXPECT_EQ(bash.exit_code, 0) << p << ": " << bash.err;
  }

  const std::string binary = fs::canonical(FRINGE_BINARY).string();
  const std::string manifest = fs::absolute(kManifest).lexically_normal().string();
  const std::string quoted_out = "'" + tmp.path() + "/run dir'\\''s 50%'";
  const std::string options = " --config 'fast' --calibration '" + Calibration() + "'";
  // sbatch reads #SBATCH words with backslash escapes and double quotes; SLURM's filename
  // patterns read %% as %.
  const std::string sbatch_dir = tmp.path() + "/run dir\\'s 50%%/slurm/";
  const std::vector<std::string> user_lines = {"#SBATCH --partition short", "#SBATCH -t 01:00:00",
                                               "#SBATCH --mem=4G",
                                               "#SBATCH --comment \"two words\""};

  const std::vector<std::string> process = SplitLines(Slurp(process_path));
  ASSERT_GE(process.size(), 10u);
  EXPECT_EQ(process[0], "#!/bin/bash");
  EXPECT_TRUE(HasLine(process, "#SBATCH --job-name=fringe-process"));
  EXPECT_TRUE(HasLine(process, "#SBATCH --array=0-2"));
  EXPECT_TRUE(HasLine(process, "#SBATCH --cpus-per-task=4"));
  EXPECT_TRUE(HasLine(process, "#SBATCH \"--output=" + sbatch_dir + "process_%A_%a.out\""))
      << Slurp(process_path);
  for (const std::string& line : user_lines) EXPECT_TRUE(HasLine(process, line)) << line;
  // The #SBATCH lines come before the first command (sbatch stops reading them there).
  const size_t set_line = process.size() - 2;
  EXPECT_EQ(process[set_line], "set -euo pipefail");
  for (size_t i = 1; i < set_line; ++i) EXPECT_EQ(process[i][0], '#') << process[i];
  EXPECT_EQ(process.back(), "'" + binary + "' process '" + manifest + "' --out " + quoted_out +
                                options +
                                " --shard \"${SLURM_ARRAY_TASK_ID}/3\""
                                " --threads \"${SLURM_CPUS_PER_TASK:-1}\"");

  const std::string merge_text = Slurp(merge_path);
  const std::vector<std::string> merge = SplitLines(merge_text);
  ASSERT_GE(merge.size(), 10u);
  EXPECT_EQ(merge[0], "#!/bin/bash");
  EXPECT_TRUE(HasLine(merge, "#SBATCH --job-name=fringe-merge"));
  EXPECT_TRUE(HasLine(merge, "#SBATCH --cpus-per-task=4"));
  EXPECT_TRUE(HasLine(merge, "#SBATCH \"--output=" + sbatch_dir + "merge_%j.out\""));
  for (const std::string& line : user_lines) EXPECT_TRUE(HasLine(merge, line)) << line;
  EXPECT_EQ(merge_text.find("--array"), merge_text.find("--array=I,J"));  // only the advice
  EXPECT_NE(merge_text.find("--dependency=afterok:"), std::string::npos);
  EXPECT_EQ(merge[merge.size() - 2], "set -euo pipefail");
  EXPECT_EQ(merge.back(), "'" + binary + "' process '" + manifest + "' --out " + quoted_out +
                              options + " --threads \"${SLURM_CPUS_PER_TASK:-1}\"");
}

TEST_F(SlurmCli, TheMergeScriptRunsTheWholeProcessUnderBash) {
  // Outside SLURM the merge is a plain bash script: run it, and fringe process must receive the
  // quoted paths intact and leave the run's results in DIR.
  testing::TempDir tmp;
  const std::string out = tmp.File("it's a run");
  const auto r = Fringe("slurm " + kManifest + " --out " + Quote(out) + " --shards 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto run = testing::RunCommandLine("env -u SLURM_CPUS_PER_TASK bash " +
                                           Quote(out + "/slurm/merge.sbatch"));
  ASSERT_EQ(run.exit_code, 0) << run.err << run.out;
  EXPECT_NE(run.out.find("steps      5: 5 computed"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find(", 1 threads"), std::string::npos) << run.out;
  for (const char* f : {"tracks.csv", "process.json", "report.html"}) {
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  }
}

TEST_F(SlurmCli, BadInputFailsNamingTheOptionAndWritesNothing) {
  testing::TempDir tmp;
  const std::string out = tmp.File("out");
  const std::string ok = kManifest + " --out " + out;
  struct Case {
    std::string args;
    std::string message;
  };
  const std::vector<Case> cases = {
      {ok + " --shards 0", "--shards 0: must be in [1, 100000]"},
      {ok + " --shards 100001", "--shards 100001: must be in [1, 100000]"},
      {ok + " --shards " + std::to_string(kManifestSteps + 1),
       "--shards 6: must be <= 5, the steps of " + kManifest},
      {tmp.File("missing.json") + " --out " + out + " --shards 1", "missing.json"},
      {ok + " --shards 1 --calibration " + tmp.File("nocal.json"),
       "--calibration " + tmp.File("nocal.json") + ": file does not exist"},
      {ok + " --shards 1 --config " + tmp.File("noconfig.json"),
       "--config " + tmp.File("noconfig.json") + ": file does not exist"},
      {ok + " --shards 1 --cpus-per-task 0", "--cpus-per-task 0: must be in [1, 256]"},
      {ok + " --shards 1 --sbatch-args 'short -t 10'", "--sbatch-args: 'short' comes before"},
      {ok + " --shards 1 --sbatch-args \"--comment 'open\"", "unmatched '"},
      {ok + " --shards 1 --sbatch-args --array=0-9", "--sbatch-args: --array=0-9"},
  };
  for (const Case& c : cases) {
    const auto r = Fringe("slurm " + c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args << ": " << r.err;
    EXPECT_EQ(Lines(r.err), 1) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.args << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.args;
  }
  // A folder that already exists keeps everything it had, and gets no slurm/.
  fs::create_directories(out);
  auto r = Fringe("slurm " + ok + " --shards 9");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_FALSE(fs::exists(out + "/slurm"));
  // A folder whose shards ran split another way (its run.json, written by the first shard).
  r = Fringe("process " + ok + " --shard 0/2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Fringe("slurm " + ok + " --shards 3");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find(out + "/run.json: this folder's run is split into 2 shards: use --shards 2"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(out + "/slurm"));
}

TEST_F(SlurmCli, SubmitWithoutSbatchFailsButKeepsTheScripts) {
  testing::TempDir tmp;
  const std::string empty = tmp.File("empty_bin");
  fs::create_directories(empty);
  const std::string out = tmp.File("out");
  const auto r =
      testing::RunCommandLine("PATH=" + Quote(empty) + " " + std::string(FRINGE_BINARY) +
                              " slurm " + kManifest + " --out " + out + " --shards 2 --submit");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_EQ(r.err,
            "fringe slurm: error: --submit: sbatch not found on PATH (SLURM is not installed "
            "here); the scripts are in " +
                out + "/slurm: submit them on the cluster (docs/cluster.md)\n");
  EXPECT_TRUE(fs::is_regular_file(out + "/slurm/process.sbatch"));
  EXPECT_TRUE(fs::is_regular_file(out + "/slurm/merge.sbatch"));
  EXPECT_FALSE(fs::exists(out + "/slurm/jobs.json"));
  EXPECT_NE(r.out.find(out + "/slurm/process.sbatch"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace fringe
