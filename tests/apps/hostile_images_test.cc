// Hostile images: every case of the generated hostile image corpus
// (tests/hostile/image_corpus.h) through the commands that read images. `fringe detect` gets
// each as the image of its role; a case to refuse must exit 1 with one stderr line naming the
// file and the reason (and the bound, for the pixel cap), leave the output folder as it was, stay
// under 1 GB and 10 s (tests/testing/hostile.h); a case to read must give grains.json the size
// and channels of the file. `fringe process` gets each refused case as the one step of a
// manifest: the step fails, so the run fails (exit 1) with a last line naming the file, and
// writes no result.
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/hostile/image_corpus.h"
#include "tests/testing/hostile.h"
#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::HostileCase;
using testing::HostileRun;
using testing::ImageCase;

// The command without a FRINGE_MAX_PIXELS of the caller's: the cap named is the default.
std::string Fringe() { return std::string("env -u FRINGE_MAX_PIXELS ") + FRINGE_BINARY; }

std::string Quote(const std::string& s) { return "'" + s + "'"; }

// A fresh output folder holding one sentinel file, so that "unchanged" means something.
std::string OutputFolder(const testing::TempDir& tmp, const std::string& name) {
  const std::string out = tmp.File("out_" + name);
  fs::create_directories(out);
  testing::Spit(out + "/sentinel.txt", "a result of an earlier run\n");
  return out;
}

std::string DetectArgs(const std::string& corpus, const ImageCase& c, const std::string& out) {
  std::string args = "detect --radii " +
                     std::to_string(static_cast<int>(testing::kCorpusRadiusPx)) + " --out " +
                     Quote(out + "/grains.json");
  if (c.role != "white") args += " --white " + Quote(testing::CorpusWhiteImage(corpus));
  return args + " --" + c.role + " " + Quote(c.reference);
}

class HostileImages : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    cases_ = new std::vector<ImageCase>(testing::WriteImageCorpus(Corpus()));
  }
  static void TearDownTestSuite() {
    // The mode-000 file must be removable by an unprivileged owner too.
    for (const ImageCase& c : *cases_) {
      std::error_code ec;
      if (c.needs_unprivileged) fs::permissions(c.path, fs::perms::owner_all, ec);
    }
    delete cases_;
    delete dir_;
  }
  static std::string Corpus() { return dir_->File("corpus"); }
  static const ImageCase& Case(const std::string& name) {
    for (const ImageCase& c : *cases_) {
      if (c.name == name) return c;
    }
    throw std::logic_error("no corpus case " + name);
  }
  static testing::TempDir* dir_;
  static std::vector<ImageCase>* cases_;
};
testing::TempDir* HostileImages::dir_ = nullptr;
std::vector<ImageCase>* HostileImages::cases_ = nullptr;

void ExpectDetectRefuses(const std::string& corpus, const ImageCase& c, const std::string& out) {
  HostileCase h;
  h.name = c.name + " (" + c.what + ")";
  h.args = DetectArgs(corpus, c, out);
  h.out_dir = out;
  h.exit_code = 1;
  h.names = c.names;
  h.names.push_back(c.reference);
  testing::ExpectRefused(Fringe(), h);
}

TEST_F(HostileImages, DetectReadsOrRefusesEveryCase) {
  // Every kind the issue lists is in the corpus.
  for (const char* name :
       {"tiff_empty", "png_empty",    "tiff_cut_01",      "tiff_cut_50",      "tiff_cut_99",
        "png_cut_01", "png_cut_50",   "png_cut_99",       "tiff_wrong_magic", "png_wrong_magic",
        "tiff_huge",  "png_huge",     "tiff_1bit",        "tiff_uint32",      "tiff_multipage",
        "tiff_tiled", "jpeg_as_tiff", "rgb_as_polarized", "rgb_as_uv",        "gray_red_channel",
        "folder",     "fifo",         "unreadable"}) {
    EXPECT_NO_THROW(Case(name)) << name;
  }
  // And the BMP and JPEG damage that OpenCV and libjpeg reported on stderr themselves.
  for (const char* name :
       {"bmp_gray", "bmp_rgb", "bmp_cut_50", "bmp_rle8", "bmp_rle8_cut_50", "bmp_huge", "jpeg_gray",
        "jpeg_rgb", "jpeg_corrupt_body", "jpeg_cut_50"}) {
    EXPECT_NO_THROW(Case(name)) << name;
  }
  testing::TempDir tmp;
  for (const ImageCase& c : *cases_) {
    if (c.needs_unprivileged) continue;  // UnreadableFile below
    SCOPED_TRACE(c.name + ": " + c.what);
    const std::string out = OutputFolder(tmp, c.name);
    if (!c.read) {
      ExpectDetectRefuses(Corpus(), c, out);
      continue;
    }
    const HostileRun r = testing::RunHostile(Fringe() + " " + DetectArgs(Corpus(), c, out));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_LT(r.peak_mb, 1024.0);
    EXPECT_LT(r.seconds, 10.0);
    const json image = json::parse(testing::Slurp(out + "/grains.json"))["images"][c.role];
    EXPECT_EQ(image["file"], c.reference);
    EXPECT_EQ(image["width"], c.width);
    EXPECT_EQ(image["height"], c.height);
    EXPECT_EQ(image["channels"], c.channels);
    EXPECT_EQ(testing::Slurp(out + "/sentinel.txt"), "a result of an earlier run\n");
  }
}

// Root reads a file of mode 000 regardless of its permissions, so the refusal can only be seen
// by an unprivileged user; as root the case is skipped, saying so, rather than passed.
TEST_F(HostileImages, UnreadableFile) {
  const ImageCase& c = Case("unreadable");
  if (geteuid() == 0) {
    GTEST_SKIP() << "running as root (euid 0), which reads " << c.path
                 << " despite its mode 000: the refusal cannot be observed";
  }
  testing::TempDir tmp;
  ExpectDetectRefuses(Corpus(), c, OutputFolder(tmp, c.name));
}

// The pixel cap follows FRINGE_MAX_PIXELS: raised above 10^10 the oversized PNG gets past the
// header check (and fails on its missing data instead, still naming the file); a bad value is an
// error naming the variable.
TEST_F(HostileImages, PixelCapFollowsTheEnvironment) {
  const ImageCase& c = Case("png_huge");
  testing::TempDir tmp;
  const std::string out = OutputFolder(tmp, "cap");
  HostileCase h;
  h.name = "lowered cap";
  h.args = DetectArgs(Corpus(), Case("png_gray"), out);
  h.out_dir = out;
  h.names = {Case("png_gray").path, "96 x 96 px (9216 pixels) exceeds the pixel cap of 9000",
             "FRINGE_MAX_PIXELS"};
  testing::ExpectRefused("FRINGE_MAX_PIXELS=9000 " + std::string(FRINGE_BINARY), h);
  h.name = "bad value";
  h.names = {"FRINGE_MAX_PIXELS = '1e9'", "whole number of pixels"};
  testing::ExpectRefused("FRINGE_MAX_PIXELS=1e9 " + std::string(FRINGE_BINARY), h);
  h.name = "raised cap";
  h.args = DetectArgs(Corpus(), c, out);
  h.names = {c.path};
  const HostileRun r =
      testing::ExpectRefused("FRINGE_MAX_PIXELS=20000000000 " + std::string(FRINGE_BINARY), h);
  EXPECT_EQ(r.err.find("pixel cap"), std::string::npos) << r.err;
}

// One-step manifests: a step whose image is refused fails, and a run whose every step failed
// fails as a whole, its last stderr line naming the file. The folder of an earlier run is left
// exactly as it was: no result, no lock file, no empty step folder.
TEST_F(HostileImages, ProcessRefusesAStepOfEachRefusedCase) {
  testing::TempDir tmp;
  bool fresh_checked = false;
  for (const ImageCase& c : *cases_) {
    if (c.read || c.needs_unprivileged) continue;
    SCOPED_TRACE(c.name + ": " + c.what);
    const std::string manifest = tmp.File(c.name + ".json");
    json images = {{"white", c.reference}};
    if (c.role != "white") {
      images = {{"white", testing::CorpusWhiteImage(Corpus())}, {c.role, c.reference}};
    }
    json step = {{"index", 0}, {"strain", 0.0}, {"direction", 1}, {"images", images}};
    json experiment = {{"schema", "fringe.experiment/1"}, {"px_per_mm", 4}};
    experiment["steps"] = json::array();
    experiment["steps"].push_back(step);
    testing::Spit(manifest, experiment.dump());
    const std::string out = OutputFolder(tmp, c.name);
    const std::string before = testing::TreeDigest(out);
    const HostileRun r = testing::RunHostile(Fringe() + " process " + Quote(manifest) +
                                             " --threads 1 --no-report --out " + Quote(out));
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_LT(r.peak_mb, 1024.0);
    EXPECT_LT(r.seconds, 10.0);
    std::string last = r.err;
    if (!last.empty() && last.back() == '\n') last.pop_back();
    last = last.substr(last.rfind('\n') + 1);
    EXPECT_NE(last.find("every step failed"), std::string::npos) << r.err;
    EXPECT_NE(last.find(c.reference), std::string::npos) << r.err;
    for (const std::string& n : c.names) EXPECT_NE(last.find(n), std::string::npos) << r.err;
    EXPECT_EQ(testing::TreeDigest(out), before) << out << " changed";
    EXPECT_EQ(testing::Slurp(out + "/sentinel.txt"), "a result of an earlier run\n");
    // A folder the refused run had to make is not left behind either (once is enough).
    if (!fresh_checked) {
      fresh_checked = true;
      const std::string fresh = tmp.File("fresh_" + c.name);
      const HostileRun f = testing::RunHostile(Fringe() + " process " + Quote(manifest) +
                                               " --threads 1 --no-report --out " + Quote(fresh));
      EXPECT_EQ(f.exit_code, 1) << f.err;
      EXPECT_FALSE(fs::exists(fresh)) << fresh << ": left behind by a refused run";
    }
  }
  EXPECT_TRUE(fresh_checked);
}

}  // namespace
}  // namespace fringe
