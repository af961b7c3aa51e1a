// The SLURM scripts through the library: what WriteSlurmScripts writes (the array's #SBATCH
// lines, the exact fringe process command lines, bash accepting both), paths bash reads back
// unchanged however they are spelt, --sbatch-args split as sbatch reads it, bad options refused
// naming the field or the option before anything is written, and the submission to a stand-in
// sbatch that records what it was asked.
#include "pipeline/slurm.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using testing::Slurp;
using testing::Spit;

// samples/experiment_small: 5 steps.
const std::string kManifest = std::string(FRINGE_SAMPLES_DIR) + "/experiment_small/experiment.json";
constexpr int kManifestSteps = 5;

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  size_t start = 0;
  for (size_t end; (end = text.find('\n', start)) != std::string::npos; start = end + 1) {
    lines.push_back(text.substr(start, end - start));
  }
  return lines;
}

bool Has(const std::vector<std::string>& lines, const std::string& line) {
  return std::find(lines.begin(), lines.end(), line) != lines.end();
}

SlurmOptions Options(const std::string& out) {
  SlurmOptions o;
  o.manifest = kManifest;
  o.out_dir = out;
  o.shards = 2;
  o.cpus_per_task = 3;
  o.sbatch_args = "--partition short -t 01:00:00";
  o.fringe_binary = FRINGE_BINARY;
  return o;
}

TEST(Slurm, WritesTheArrayAndTheMergeScripts) {
  testing::TempDir tmp;
  const std::string out = tmp.File("run dir");  // a space, quoted in every line
  const SlurmScripts s = WriteSlurmScripts(Options(out));
  EXPECT_EQ(s.slurm_dir, out + "/slurm");
  EXPECT_EQ(s.array, "0-1");
  const std::vector<std::string> process = Lines(Slurp(s.process_path));
  const std::vector<std::string> merge = Lines(Slurp(s.merge_path));
  ASSERT_FALSE(process.empty());
  EXPECT_EQ(process[0], "#!/bin/bash");
  EXPECT_TRUE(Has(process, "#SBATCH --array=0-1"));
  EXPECT_TRUE(Has(process, "#SBATCH --cpus-per-task=3"));
  EXPECT_TRUE(Has(process, "#SBATCH --partition short"));
  EXPECT_TRUE(Has(process, "#SBATCH -t 01:00:00"));
  EXPECT_TRUE(Has(process, "#SBATCH \"--output=" + out + "/slurm/process_%A_%a.out\""));
  const std::string run = ShellQuote(fs::absolute(FRINGE_BINARY).string()) + " process " +
                          ShellQuote(fs::absolute(kManifest).lexically_normal().string()) +
                          " --out " + ShellQuote(out);
  EXPECT_TRUE(Has(process, run + " --shard \"${SLURM_ARRAY_TASK_ID}/2\" --threads "
                                 "\"${SLURM_CPUS_PER_TASK:-1}\""));
  EXPECT_TRUE(Has(merge, run + " --threads \"${SLURM_CPUS_PER_TASK:-1}\""));
  EXPECT_FALSE(Has(merge, "#SBATCH --array=0-1"));
  for (const std::string& path : {s.process_path, s.merge_path}) {
    EXPECT_EQ(fs::status(path).permissions() & fs::perms::owner_exec, fs::perms::owner_exec);
    const auto r = testing::RunCommandLine("bash -n " + ShellQuote(path));
    EXPECT_EQ(r.exit_code, 0) << path << ": " << r.err;
  }
}

TEST(Slurm, BashReadsAQuotedWordBackUnchanged) {
  for (const std::string& word :
       {std::string("plain"), std::string("two words"), std::string("it's"),
        std::string("'\"$HOME`id`\\*?[a]"), std::string("")}) {
    const auto r = testing::RunCommandLine("printf %s " + ShellQuote(word));
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_EQ(r.out, word);
  }
}

TEST(Slurm, SbatchArgsAreOneLineAnOption) {
  EXPECT_EQ(SbatchArgLines("--partition short -t 01:00:00 --mem=4G"),
            (std::vector<std::string>{"#SBATCH --partition short", "#SBATCH -t 01:00:00",
                                      "#SBATCH --mem=4G"}));
  EXPECT_EQ(SbatchArgLines("--comment 'a b' --x=\"#1\""),
            (std::vector<std::string>{"#SBATCH --comment \"a b\"", "#SBATCH --x=\\#1"}));
  EXPECT_TRUE(SbatchArgLines("").empty());
  for (const char* bad : {"short -t 1", "--array=0-3", "-a 0-3", "--comment 'open"}) {
    EXPECT_THROW(SbatchArgLines(bad), std::runtime_error) << bad;
  }
}

TEST(Slurm, BadOptionsAreRefusedBeforeAnythingIsWritten) {
  testing::TempDir tmp;
  const std::string out = tmp.File("out");
  using Case = testing::OptionsCheckCase<SlurmOptions>;
  const std::vector<Case> cases = {
      {"no manifest", [](SlurmOptions& o) { o.manifest.clear(); }, "manifest"},
      {"no folder", [](SlurmOptions& o) { o.out_dir.clear(); }, "out_dir"},
      {"no shard", [](SlurmOptions& o) { o.shards = 0; }, "shards"},
      {"no cpu", [](SlurmOptions& o) { o.cpus_per_task = 0; }, "cpus_per_task"},
      {"no binary", [](SlurmOptions& o) { o.fringe_binary.clear(); }, "fringe_binary"},
  };
  for (const Case& c : cases) {
    SlurmOptions o = Options(out);
    c.mutate(o);
    testing::ExpectCheckNamesField(o, "SlurmOptions", c);
    EXPECT_THROW(WriteSlurmScripts(o), std::invalid_argument) << c.name;
  }
  // Bounds that need the manifest or the files name the command's option.
  SlurmOptions more = Options(out);
  more.shards = kManifestSteps + 1;
  try {
    WriteSlurmScripts(more);
    ADD_FAILURE() << "more shards than steps";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--shards 6: must be <= 5"), std::string::npos)
        << e.what();
  }
  SlurmOptions calibration = Options(out);
  calibration.calibration = tmp.File("none.json");
  EXPECT_THROW(WriteSlurmScripts(calibration), std::runtime_error);
  EXPECT_FALSE(fs::exists(out));
}

TEST(Slurm, SubmitsTheArrayThenTheMergeAfterIt) {
  testing::TempDir tmp;
  const SlurmScripts s = WriteSlurmScripts(Options(tmp.File("out")));
  // A stand-in sbatch: records its arguments, answers job ids 41 then 42 ("id;cluster").
  fs::create_directories(tmp.File("bin"));
  Spit(tmp.File("bin/sbatch"), "#!/bin/sh\necho \"$@\" >> " + ShellQuote(tmp.File("calls")) +
                                   "\nn=$(wc -l < " + ShellQuote(tmp.File("calls")) +
                                   ")\necho \"$((40 + n));cluster\"\n");
  fs::permissions(tmp.File("bin/sbatch"), fs::perms(0755));
  const std::string path = getenv("PATH") ? getenv("PATH") : "";
  setenv("PATH", (tmp.File("bin") + ":" + path).c_str(), 1);
  long long queued = 0;
  const SlurmJobs jobs = SubmitSlurmScripts(s, [&](long long id) { queued = id; });
  setenv("PATH", path.c_str(), 1);
  EXPECT_EQ(queued, 41);
  EXPECT_EQ(jobs.process, 41);
  EXPECT_EQ(jobs.merge, 42);
  EXPECT_EQ(jobs.dependency, "afterok:41");
  EXPECT_EQ(Lines(Slurp(tmp.File("calls"))),
            (std::vector<std::string>{"--parsable " + s.process_path,
                                      "--parsable --dependency=afterok:41 " + s.merge_path}));
  const nlohmann::json recorded = nlohmann::json::parse(Slurp(jobs.jobs_json));
  EXPECT_EQ(recorded["process"], 41);
  EXPECT_EQ(recorded["merge"], 42);
  EXPECT_EQ(recorded["shards"], 2);
  // Without sbatch on PATH: refused, naming where the scripts are.
  setenv("PATH", tmp.File("nowhere").c_str(), 1);
  try {
    SubmitSlurmScripts(s);
    ADD_FAILURE() << "no sbatch";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(s.slurm_dir), std::string::npos) << e.what();
  }
  setenv("PATH", path.c_str(), 1);
}

}  // namespace
}  // namespace fringe
