// The hostile text corpus: every broken JSON and CSV file through the fringe command that
// reads it, refused with exit 1 and one stderr line naming the file and the field, row or bound;
// the output folder (a sentinel file in it) unchanged; under 1 GB and 10 s each.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "tests/hostile/text_corpus.h"
#include "tests/testing/hostile.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using testing::TextCase;

// An output folder holding one sentinel file, as a previous run would have left it.
std::string SentinelFolder(const testing::TempDir& tmp, const std::string& name) {
  std::string flat = name;
  for (char& ch : flat) {
    if (ch == '/') ch = '_';
  }
  const std::string out = tmp.File("out/" + flat);
  fs::create_directories(out);
  testing::Spit(out + "/sentinel.txt", "an earlier result\n");
  return out;
}

void ExpectCaseRefused(const testing::TempDir& tmp, const TextCase& c) {
  const std::string out = SentinelFolder(tmp, c.name);
  testing::HostileCase h;
  h.name = c.name + " (" + c.what + ")";
  h.args = testing::WithOut(c.command, out);
  h.out_dir = c.out_dir.empty() ? out : c.out_dir;
  h.exit_code = c.exit_code;
  h.names = c.names;
  testing::ExpectRefused(FRINGE_BINARY, h);
}

TEST(HostileText, EveryBrokenFileIsRefusedClearly) {
  testing::TempDir tmp;
  const std::vector<TextCase> cases = testing::WriteTextCorpus(tmp.File("corpus"));
  int refused = 0;
  for (const TextCase& c : cases) {
    if (c.exit_code != 1) continue;
    ExpectCaseRefused(tmp, c);
    ++refused;
  }
  // Every loader and reader has its cases (a corpus that lost one would pass unseen).
  std::set<std::string> groups;
  for (const TextCase& c : cases) groups.insert(c.name.substr(0, c.name.find('/')));
  EXPECT_EQ(groups, (std::set<std::string>{"avalanches_config", "calibration", "contacts", "dem",
                                           "detect_config", "forces_config", "grains", "import",
                                           "manifest", "pairs", "process_config", "report", "scene",
                                           "steps", "tracks", "walls"}));
  EXPECT_GT(refused, 120);
}

TEST(HostileText, CrlfAndAByteOrderMarkAreRead) {
  testing::TempDir tmp;
  int accepted = 0;
  for (const TextCase& c : testing::WriteTextCorpus(tmp.File("corpus"))) {
    if (c.exit_code != 0) continue;
    const std::string out = SentinelFolder(tmp, c.name);
    const testing::HostileRun r =
        testing::RunHostile(std::string(FRINGE_BINARY) + " " + testing::WithOut(c.command, out));
    EXPECT_EQ(r.exit_code, 0) << c.name << ": " << r.err;
    ++accepted;
  }
  EXPECT_EQ(accepted, 8);  // CRLF and a BOM, each for pairs, tracks, contacts and steps
}

// A missing image fails its step, listed with the file in failed_steps.json; the rest goes on.
TEST(HostileText, AMissingImageFailsItsStepAndTheRestGoesOn) {
  testing::TempDir tmp;
  int partial = 0;
  for (const TextCase& c : testing::WriteTextCorpus(tmp.File("corpus"))) {
    if (c.exit_code != 3) continue;
    const std::string out = SentinelFolder(tmp, c.name);
    const testing::HostileRun r =
        testing::RunHostile(std::string(FRINGE_BINARY) + " " + testing::WithOut(c.command, out));
    EXPECT_EQ(r.exit_code, 3) << c.name << ": " << r.err;
    EXPECT_NE(r.err.find("1 failed"), std::string::npos) << c.name << ": " << r.err;
    const std::string failed = testing::Slurp(out + "/failed_steps.json");
    for (const std::string& n : c.names) {
      if (n == c.file) continue;  // the manifest itself is fine
      EXPECT_NE(failed.find(n.rfind("step ", 0) == 0 ? "\"step\": 1" : n), std::string::npos)
          << c.name << ": " << n << ": " << failed;
    }
    EXPECT_EQ(testing::Slurp(out + "/sentinel.txt"), "an earlier result\n");
    ++partial;
  }
  EXPECT_EQ(partial, 1);
}

TEST(HostileText, DeepNestingIsRefusedByItsBound) {
  testing::TempDir tmp;
  testing::WriteTextCorpus(tmp.File("corpus"));
  const std::vector<TextCase> cases = testing::WriteNestedJsonCorpus(tmp.File("corpus"));
  for (const TextCase& c : cases) ExpectCaseRefused(tmp, c);
  EXPECT_EQ(cases.size(), 8u);
}

// The two big files in a test of their own (~400 MB written; a few seconds under ASan).
TEST(HostileText, TenMillionGrainsAndRowsAreRefusedByTheirBounds) {
  testing::TempDir tmp;
  testing::WriteTextCorpus(tmp.File("corpus"));
  const std::vector<TextCase> cases = testing::WriteHugeTextCorpus(tmp.File("corpus"));
  for (const TextCase& c : cases) ExpectCaseRefused(tmp, c);
  EXPECT_EQ(cases.size(), 2u);
}

}  // namespace
}  // namespace fringe
