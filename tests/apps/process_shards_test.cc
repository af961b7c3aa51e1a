// `fringe process --shard I/N` and the merge on a small rendered sequence (50
// grains, 9 steps): shards run side by side then merged give a single run's tables byte for
// byte; a missing shard makes the merge exit 3 naming its steps and is completed by rerunning
// that shard alone; shards refuse to mix options; a step's failure is reported with its shard;
// two processes on one shard compute each step once; the folder lock refuses a merge while a
// shard holds it.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Slurp;

testing::CommandResult Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

class ProcessShards : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    ASSERT_EQ(testing::RenderSmallSequence(FRINGE_BINARY, dir_->path()), "");
    // The single-process run every sharded one must reproduce.
    const auto r = Fringe("process " + Manifest() + " --threads 2 --no-report --out " + Single());
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Manifest() { return dir_->File("images") + "/experiment.json"; }
  static std::string Single() { return dir_->File("single"); }
  static void ExpectSameTables(const std::string& out) {
    for (const char* f : {"tracks.csv", "contacts.csv", "steps.csv"}) {
      const std::string a = Slurp(Single() + "/" + f), b = Slurp(out + "/" + f);
      EXPECT_FALSE(a.empty()) << f;
      EXPECT_TRUE(a == b) << f << " differs from the single run's";
    }
  }
  // The cases, grouped into three tests below: each test is a process of its own under CTest,
  // and the suite's set-up (rendering, the single run) is paid once per test.
  static void ShardsSideBySideThenTheMergeGiveTheSingleRunsTables();
  static void AMissingShardMakesTheMergeExitThreeAndRerunningItCompletesTheRun();
  static void ShardsOfOneRunRefuseToMixOptionsOrShardCounts();
  static void BadShardSpecsExitOneAndWriteNothing();
  static void AStepThatFailsInItsShardIsListedWithItsShardAndTheRestIsTracked();
  static void TwoProcessesOnOneShardComputeEachStepOnce();
  static void TheFolderLockRefusesAMergeWhileAShardHoldsIt();
  static testing::TempDir* dir_;
};
testing::TempDir* ProcessShards::dir_ = nullptr;

// "shard 1/2: steps 4-8, 5 computed, 0 resumed, 0 failed" -> computed.
int Computed(const std::string& out) {
  std::smatch m;
  if (!std::regex_search(out, m, std::regex("(\\d+) computed"))) return -1;
  return std::stoi(m[1]);
}

void ProcessShards::ShardsSideBySideThenTheMergeGiveTheSingleRunsTables() {
  testing::TempDir out;
  // Three shards at once, one worker each, into one folder.
  std::string cmd;
  for (int i = 0; i < 3; ++i) {
    cmd += std::string(FRINGE_BINARY) + " process " + Manifest() + " --threads 1 --out " +
           out.path() + " --shard " + std::to_string(i) + "/3 > " + out.path() + "/../shard" +
           std::to_string(i) + ".txt 2>&1 & ";
  }
  auto r = testing::RunCommandLine(cmd + "wait");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  int computed = 0;
  for (int i = 0; i < 3; ++i) {
    const std::string log = Slurp(out.path() + "/../shard" + std::to_string(i) + ".txt");
    fs::remove(out.path() + "/../shard" + std::to_string(i) + ".txt");
    EXPECT_NE(log.find("shard      " + std::to_string(i) + "/3: steps " + std::to_string(3 * i) +
                       "-" + std::to_string(3 * i + 2) + ", 3 computed"),
              std::string::npos)
        << log;
    computed += Computed(log);
  }
  EXPECT_EQ(computed, 9);
  // A shard writes no tables.
  EXPECT_FALSE(fs::exists(out.File("tracks.csv")));
  const json record = json::parse(Slurp(out.File("shards/shard_1_of_3.json")));
  EXPECT_EQ(record["status"], "finished");
  EXPECT_EQ(record["steps"]["first"], 3);
  EXPECT_EQ(record["computed"], 3);
  EXPECT_EQ(json::parse(Slurp(out.File("run.json")))["shards"], 3);

  r = Fringe("process " + Manifest() + " --threads 2 --no-report --out " + out.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json headline = json::parse(Slurp(out.File("process.json")))["headline"];
  EXPECT_EQ(headline["computed"], 0);  // the merge detects nothing
  EXPECT_EQ(headline["resumed"], 9);
  ExpectSameTables(out.path());
}

void ProcessShards::AMissingShardMakesTheMergeExitThreeAndRerunningItCompletesTheRun() {
  testing::TempDir out;
  auto r = Fringe("process " + Manifest() + " --threads 2 --out " + out.path() + " --shard 0/2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Fringe("process " + Manifest() + " --threads 2 --no-report --out " + out.path());
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("5 of 9 steps missing, nothing tracked: steps 4, 5, 6, 7, 8"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("shard 1/2: no record"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--shard 1/2"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out.File("tracks.csv")));  // nothing tracked from a partial run
  const json missing = json::parse(Slurp(out.File("missing_steps.json")));
  EXPECT_EQ(missing["count"], 5);
  EXPECT_EQ(missing["rerun"], json::array({1}));
  EXPECT_EQ(missing["missing"][0], (json{{"step", 4}, {"shard", 1}}));

  // A shard that was killed mid-way: its record says running, two of its steps are there.
  r = Fringe("process " + Manifest() + " --threads 2 --out " + out.path() + " --shard 1/2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json record = json::parse(Slurp(out.File("shards/shard_1_of_2.json")));
  record["status"] = "running";
  testing::Spit(out.File("shards/shard_1_of_2.json"), record.dump());
  fs::remove_all(out.File("steps/step_00006"));
  fs::remove_all(out.File("steps/step_00008"));
  r = Fringe("process " + Manifest() + " --threads 2 --no-report --out " + out.path());
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("2 of 9 steps missing, nothing tracked: steps 6, 8"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("its record says running since"), std::string::npos) << r.err;

  r = Fringe("process " + Manifest() + " --threads 2 --out " + out.path() + " --shard 1/2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Computed(r.out), 2) << r.out;  // only what was missing
  r = Fringe("process " + Manifest() + " --threads 2 --no-report --out " + out.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_FALSE(fs::exists(out.File("missing_steps.json")));
  ExpectSameTables(out.path());
}

void ProcessShards::ShardsOfOneRunRefuseToMixOptionsOrShardCounts() {
  testing::TempDir out;
  auto r = Fringe("process " + Manifest() + " --threads 2 --out " + out.path() + " --shard 0/2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string steps_before = Slurp(out.File("shards/shard_0_of_2.json"));
  struct Case {
    std::string args;
    std::string names;
  };
  for (const Case& c : std::vector<Case>{
           {"--shard 1/2 --config fast",
            "detect/g2/noise_max_samples is 100000 here but 1000000 in run.json"},
           {"--shard 1/3", "shards is 3 here but 2 in run.json"},
           {"--steps 0:7 --shard 1/2", "steps/count is 8 here but 9 in run.json"},
           {"--config fast", "detect/orientation/refine_iterations is 1 here but 3"}}) {
    r = Fringe("process " + Manifest() + " --out " + out.path() + " " + c.args);
    EXPECT_EQ(r.exit_code, 1) << c.args;
    EXPECT_NE(r.err.find(out.path() + "/run.json: this run does not match"), std::string::npos)
        << r.err;
    EXPECT_NE(r.err.find(c.names), std::string::npos) << c.args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  EXPECT_FALSE(fs::exists(out.File("shards/shard_1_of_2.json")));
  EXPECT_FALSE(fs::exists(out.File("steps/step_00004")));
  EXPECT_EQ(Slurp(out.File("shards/shard_0_of_2.json")), steps_before);
}

void ProcessShards::BadShardSpecsExitOneAndWriteNothing() {
  testing::TempDir dir;
  const std::string out = dir.File("out");
  for (const auto& [spec, names] : std::vector<std::pair<std::string, std::string>>{
           {"2/2", "--shard 2/2: I must be in [0, N - 1]"},
           {"-1/2", "--shard -1/2: I must be in [0, N - 1]"},
           {"0/0", "--shard 0/0: N must be in [1, 100000]"},
           {"1/20", "--shard 1/20: N must be at most the run's 9 steps"},
           {"a/b", "--shard a/b: I and N must be integers"},
           {"1", "--shard 1: expected I/N"},
           {"1/2x", "--shard 1/2x: I and N must be integers"}}) {
    const auto r = Fringe("process " + Manifest() + " --out " + out + " --shard " + spec);
    EXPECT_EQ(r.exit_code, 1) << spec;
    EXPECT_NE(r.err.find(names), std::string::npos) << spec << ": " << r.err;
    EXPECT_FALSE(fs::exists(out)) << spec;
  }
}

void ProcessShards::AStepThatFailsInItsShardIsListedWithItsShardAndTheRestIsTracked() {
  testing::TempDir out;
  // A copy of the images with step 5's polarized image truncated.
  const std::string images = out.File("images");
  fs::copy(dir_->File("images"), images, fs::copy_options::recursive);
  const json manifest = json::parse(Slurp(images + "/experiment.json"));
  std::string polarized;
  for (const json& s : manifest["steps"]) {
    if (s["index"] == 5) polarized = images + "/" + s["images"]["polarized"].get<std::string>();
  }
  ASSERT_TRUE(fs::exists(polarized)) << polarized;
  fs::resize_file(polarized, 100);
  const std::string run = out.File("run");
  auto r =
      Fringe("process " + images + "/experiment.json --threads 2 --out " + run + " --shard 1/2");
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("step 5 failed"), std::string::npos) << r.err;
  r = Fringe("process " + images + "/experiment.json --threads 2 --out " + run + " --shard 0/2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Fringe("process " + images + "/experiment.json --threads 2 --no-report --out " + run);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  const json failed = json::parse(Slurp(run + "/failed_steps.json"));
  ASSERT_EQ(failed["count"], 1);
  EXPECT_EQ(failed["failed"][0]["step"], 5);
  EXPECT_EQ(failed["failed"][0]["shard"], "1/2");
  EXPECT_NE(failed["failed"][0]["error"].get<std::string>().find(polarized), std::string::npos);
  const json headline = json::parse(Slurp(run + "/process.json"))["headline"];
  EXPECT_EQ(headline["failed"], 1);
  EXPECT_EQ(headline["computed"], 0);
  EXPECT_TRUE(fs::exists(run + "/tracks.csv"));
}

void ProcessShards::TwoProcessesOnOneShardComputeEachStepOnce() {
  testing::TempDir out;
  const std::string one = std::string(FRINGE_BINARY) + " process " + Manifest() +
                          " --threads 1 --out " + out.path() + " --shard 0/1";
  const auto r = testing::RunCommandLine(one + " > " + out.path() + "/../a.txt 2>&1 & " + one +
                                         " > " + out.path() + "/../b.txt 2>&1; wait");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string a = Slurp(out.path() + "/../a.txt"), b = Slurp(out.path() + "/../b.txt");
  fs::remove(out.path() + "/../a.txt");
  fs::remove(out.path() + "/../b.txt");
  EXPECT_EQ(Computed(a) + Computed(b), 9) << a << b;
  const auto merge = Fringe("process " + Manifest() + " --no-report --out " + out.path());
  ASSERT_EQ(merge.exit_code, 0) << merge.err;
  ExpectSameTables(out.path());
}

void ProcessShards::TheFolderLockRefusesAMergeWhileAShardHoldsIt() {
  testing::TempDir out;
  auto r = Fringe("process " + Manifest() + " --threads 2 --out " + out.path() + " --shard 0/1");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // util-linux flock(1) holds the folder's lock as a running shard (shared) or merge
  // (exclusive) does, from another process.
  const std::string lock = out.File(".fringe.lock");
  r = testing::RunCommandLine("flock -s " + lock + " " + FRINGE_BINARY + " process " + Manifest() +
                              " --no-report --out " + out.path());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find(out.path() +
                       ": another fringe process is running on this folder (a run, a merge or "
                       "shards)"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(out.File("tracks.csv")));
  r = testing::RunCommandLine("flock -x " + lock + " " + FRINGE_BINARY + " process " + Manifest() +
                              " --out " + out.path() + " --shard 0/1");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("(a merge or a single run)"), std::string::npos) << r.err;
  // Shards share it.
  r = testing::RunCommandLine("flock -s " + lock + " " + FRINGE_BINARY + " process " + Manifest() +
                              " --out " + out.path() + " --shard 0/1");
  EXPECT_EQ(r.exit_code, 0) << r.err;
}

TEST_F(ProcessShards, SideBySideShardsAndTheirLocksGiveTheSingleRunsTables) {
  ShardsSideBySideThenTheMergeGiveTheSingleRunsTables();
  TwoProcessesOnOneShardComputeEachStepOnce();
  TheFolderLockRefusesAMergeWhileAShardHoldsIt();
}

TEST_F(ProcessShards, MissingAndFailedStepsAreNamedWithTheirShard) {
  AMissingShardMakesTheMergeExitThreeAndRerunningItCompletesTheRun();
  AStepThatFailsInItsShardIsListedWithItsShardAndTheRestIsTracked();
}

TEST_F(ProcessShards, MixedOptionsAndBadShardSpecsAreRefused) {
  ShardsOfOneRunRefuseToMixOptionsOrShardCounts();
  BadShardSpecsExitOneAndWriteNothing();
}

}  // namespace
}  // namespace fringe
