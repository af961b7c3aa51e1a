// A run split into shards through the library: the shards' blocks partition the steps (each step
// in exactly one shard, whole warm-start chains with forces), and the shards with their merge
// give the tables of one run, byte for byte; a merge with a shard missing names its steps and
// tracks nothing. On samples/experiment_small (5 steps given as grains.json: no detection, so
// the test takes seconds).
#include "pipeline/shards.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "pipeline/process.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using testing::Slurp;

const std::string kManifest = std::string(FRINGE_SAMPLES_DIR) + "/experiment_small/experiment.json";
constexpr int kManifestSteps = 5;

TEST(Shards, ParseAndPrintRoundTrip) {
  for (const ShardSpec& s : {ShardSpec{0, 1}, ShardSpec{3, 7}, ShardSpec{99999, 100000}}) {
    const ShardSpec back = ParseShard(ToString(s));
    EXPECT_EQ(back.index, s.index);
    EXPECT_EQ(back.count, s.count);
  }
  for (const char* bad : {"1", "2/2", "-1/2", "0/0", "a/b", "0/100001"}) {
    EXPECT_THROW(ParseShard(bad), std::runtime_error) << bad;
  }
}

TEST(Shards, BlocksPartitionTheStepsAndKeepChainsWhole) {
  std::vector<size_t> which;
  for (size_t p = 0; p < 23; ++p) which.push_back(p);
  for (int chain : {1, 4}) {
    StepRunOptions run;
    if (chain > 1) {
      run.forces = StepForcesOptions{};
      run.forces->chain_steps = chain;
    }
    const int units = static_cast<int>(WorkUnits(which, run).size());
    for (int n = 1; n <= units; ++n) {
      std::vector<int> shard_of(which.size(), -1);
      size_t next = 0;  // blocks are contiguous and in order
      for (int i = 0; i < n; ++i) {
        const std::vector<size_t> block = ShardBlock(which, ShardSpec{i, n}, run);
        ASSERT_FALSE(block.empty()) << i << "/" << n;
        for (size_t p : block) {
          ASSERT_EQ(p, next++) << i << "/" << n;
          shard_of[p] = i;
        }
      }
      EXPECT_EQ(next, which.size()) << n;
      // A chain (position / chain) never spans two shards.
      for (size_t p = 1; p < which.size(); ++p) {
        if (p / chain == (p - 1) / chain) {
          EXPECT_EQ(shard_of[p], shard_of[p - 1]) << p;
        }
      }
    }
    EXPECT_THROW(ShardBlock(which, ShardSpec{0, units + 1}, run), std::runtime_error);
  }
}

ProcessOptions Options(const std::string& out, std::optional<ShardSpec> shard = std::nullopt) {
  ProcessOptions o;
  o.out_dir = out;
  o.threads = 2;
  o.report = false;
  o.shard = shard;
  return o;
}

TEST(Shards, ShardsAndTheirMergeGiveTheTablesOfOneRun) {
  testing::TempDir tmp;
  const ProcessSummary single = ProcessExperiment(kManifest, Options(tmp.File("single")));
  ASSERT_TRUE(single.tracked());
  EXPECT_EQ(single.selected, kManifestSteps);
  int detected = 0;
  for (int i = 0; i < 2; ++i) {
    const ProcessSummary s =
        ProcessExperiment(kManifest, Options(tmp.File("split"), ShardSpec{i, 2}));
    EXPECT_FALSE(s.tracked());
    EXPECT_FALSE(s.partial());
    EXPECT_TRUE(fs::exists(s.shard_record)) << s.shard_record;
    detected += s.computed;
    EXPECT_FALSE(fs::exists(tmp.File("split/tracks.csv")));
  }
  EXPECT_EQ(detected, kManifestSteps);
  const ProcessSummary merge = ProcessExperiment(kManifest, Options(tmp.File("split")));
  ASSERT_TRUE(merge.tracked());
  EXPECT_EQ(merge.computed, 0);
  EXPECT_EQ(merge.resumed, kManifestSteps);
  for (const char* f : {"tracks.csv", "contacts.csv", "steps.csv", "summary.json"}) {
    EXPECT_EQ(Slurp(tmp.File("split/") + f), Slurp(tmp.File("single/") + f)) << f;
  }
}

TEST(Shards, AMergeWithAShardMissingNamesItsStepsAndTracksNothing) {
  testing::TempDir tmp;
  const std::string out = tmp.File("split");
  ProcessExperiment(kManifest, Options(out, ShardSpec{0, 2}));
  const ProcessSummary merge = ProcessExperiment(kManifest, Options(out));
  ASSERT_TRUE(merge.missing.has_value());
  EXPECT_TRUE(merge.partial());
  EXPECT_FALSE(merge.tracked());
  // Shard 1 of 2 holds units [5 / 2, 5) of the 5 single-step units: positions 2 to 4.
  const std::vector<size_t> block = ShardBlock({0, 1, 2, 3, 4}, ShardSpec{1, 2}, StepRunOptions{});
  EXPECT_EQ(block, (std::vector<size_t>{2, 3, 4}));
  const Experiment experiment = LoadExperiment(kManifest);
  std::vector<int> expected;
  for (size_t p : block) expected.push_back(experiment.steps[p].index);
  EXPECT_EQ(merge.missing->steps, expected);
  EXPECT_EQ(merge.missing->shards_to_rerun, std::vector<int>{1});
  EXPECT_EQ(merge.missing->shards, 2);
  EXPECT_TRUE(fs::exists(merge.missing->listed_in));
  EXPECT_FALSE(fs::exists(out + "/tracks.csv"));
  // The missing shard run, the merge completes and the list goes.
  ProcessExperiment(kManifest, Options(out, ShardSpec{1, 2}));
  const ProcessSummary done = ProcessExperiment(kManifest, Options(out));
  EXPECT_TRUE(done.tracked());
  EXPECT_FALSE(fs::exists(out + "/missing_steps.json"));
}

}  // namespace
}  // namespace fringe
