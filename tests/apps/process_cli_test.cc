// `fringe process` end to end on a small rendered sequence (50 grains, 9 steps): what it writes,
// its agreement with the sequence's truth, resuming (after a finished run, after a kill, after a
// change of options or inputs), a corrupt image that fails only its step, and the report opened
// in a headless browser.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <thread>

#include "imaging/image_io.h"
#include "imaging/synthetic/effects.h"
#include "imaging/synthetic/scene.h"
#include "tests/testing/test_util.h"
#include "util/csv_table.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Slurp;
using testing::Spit;

testing::CommandResult Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

// One rendered sequence for the whole suite (seeded: packing of samples/scene_small.json, theta
// noise seed 1, image noise seed 1).
class ProcessCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    ASSERT_EQ(testing::RenderSmallSequence(FRINGE_BINARY, dir_->path()), "");
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Seq() { return dir_->File("seq"); }
  static std::string Images() { return dir_->File("images"); }
  static std::string Manifest() { return Images() + "/experiment.json"; }
  static testing::TempDir* dir_;
};
testing::TempDir* ProcessCli::dir_ = nullptr;

json ReadJson(const std::string& path) { return json::parse(Slurp(path)); }

TEST_F(ProcessCli, TracksMatchTheTruthAndTheReportRenders) {
  testing::TempDir out;
  const auto r = Fringe("process " + Manifest() + " --threads 2 --out " + out.path());
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  for (const char* f :
       {"tracks.csv", "contacts.csv", "steps.csv", "summary.json", "failed_steps.json",
        "process.json", "report.html", "avalanches/stats.json", "avalanches/global.csv"}) {
    EXPECT_TRUE(fs::exists(out.File(f))) << f;
  }
  const json headline = ReadJson(out.File("process.json"))["headline"];
  EXPECT_EQ(headline["steps"], 9);
  EXPECT_EQ(headline["failed"], 0);
  // Every grain of every step is found and keeps one id: the truth has 50 grains, 9 steps, and
  // the grains move far less than half a spacing per step.
  const CsvTable tracks = CsvTable::Load(out.File("tracks.csv"));
  EXPECT_EQ(tracks.rows(), 9u * 50u);
  EXPECT_EQ(headline["tracks"], 50);
  // Positions against the truth of each step: every tracked grain within 0.2 px of a true one
  // (the detector's error at noise 0.01 is ~0.02 px), theta within 1 degree.
  const int step_col = tracks.RequiredColumn("step"), x_col = tracks.RequiredColumn("x"),
            y_col = tracks.RequiredColumn("y"), th_col = tracks.RequiredColumn("theta");
  int checked = 0;
  double worst = 0, worst_theta = 0;
  for (int step = 0; step < 9; ++step) {
    char name[32];
    std::snprintf(name, sizeof name, "/step_%05d/truth.json", step);
    const json truth = ReadJson(Images() + name);
    for (size_t row = 0; row < tracks.rows(); ++row) {
      if (static_cast<int>(tracks.Number(row, step_col)) != step) continue;
      const double x = tracks.Number(row, x_col), y = tracks.Number(row, y_col);
      double best = 1e9, theta_err = 0;
      for (const json& g : truth["grains"]) {
        const double d = std::hypot(g["x"].get<double>() - x, g["y"].get<double>() - y);
        if (d < best) {
          best = d;
          if (auto th = tracks.OptionalNumber(row, th_col)) {
            double e = std::fabs(*th - g["theta"].get<double>());
            e = std::min(e, 3.14159265358979 - e);
            theta_err = e * 180 / 3.14159265358979;
          }
        }
      }
      worst = std::max(worst, best);
      worst_theta = std::max(worst_theta, theta_err);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 450);
  EXPECT_LT(worst, 0.2);
  EXPECT_LT(worst_theta, 1.0);
  // Z per step against the truth's contacts: within 0.5 of the true mean coordination.
  const CsvTable steps = CsvTable::Load(out.File("steps.csv"));
  EXPECT_EQ(steps.rows(), 9u);
  // The truth's Z: mean contacts (walls included) of grains with at least 2 (the rattler rule
  // of docs/tracking.md).
  const json truth0 = ReadJson(Images() + "/step_00000/truth.json");
  double z_sum = 0;
  int bearing = 0;
  for (const json& g : truth0["grains"]) {
    if (g["contacts"].size() >= 2) {
      z_sum += g["contacts"].size();
      ++bearing;
    }
  }
  ASSERT_GT(bearing, 0);
  const double z_true = z_sum / bearing;
  EXPECT_NEAR(steps.Number(0, steps.RequiredColumn("z")), z_true, 0.5);

  // The report opens in a headless browser and every embedded image decodes.
  const std::string html = Slurp(out.File("report.html"));
  EXPECT_EQ(html.find("http://"), std::string::npos);
  EXPECT_EQ(html.find("https://"), std::string::npos);
  if (std::system("command -v chromium >/dev/null 2>&1") != 0) {
    GTEST_SKIP() << "chromium not installed (.ci/install-deps installs it)";
  }
  const auto dom = testing::RunCommandLine(
      "chromium --headless --no-sandbox --disable-gpu --virtual-time-budget=5000 --dump-dom "
      "file://" +
      out.File("report.html"));
  const size_t at = dom.out.find("images loaded ");
  ASSERT_NE(at, std::string::npos) << dom.err.substr(0, 2000);
  int loaded = -1, total = -1;
  std::sscanf(dom.out.c_str() + at, "images loaded %d of %d", &loaded, &total);
  EXPECT_GT(total, 3);
  EXPECT_EQ(loaded, total);
}

// The forces stage: configured by a "forces" object naming the optics, it fills
// contacts.csv's force columns and tracks.csv's sum |f| and force-based pressure, writes each
// step's forces.json, and the report shows the force network. Scored against the sequence's
// truth (each step's scene.json: the forces the DEM relaxation found), grains matched by
// position; in each warm-start chain the steps after the first start from the one before.
TEST_F(ProcessCli, ForcesStageFillsTheTablesAgainstTheTruth) {
  testing::TempDir out;
  Scene optics = LoadScene(Seq() + "/step_00000/scene.json");
  optics.effects = BlurThenNoise(0.7, 0.01, 1);
  SaveScene(optics, out.File("optics.json"));
  // Chains of two steps: step 0 cold, step 1 warm from it, step 2 cold again.
  Spit(out.File("c.json"), R"({"forces": {"optics": "optics.json", "chain_steps": 2}})");
  auto r = Fringe("process " + Manifest() + " --steps 0:2 --threads 2 --config " +
                  out.File("c.json") + " --out " + out.File("run"));
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  // The same run as two shards (a whole chain each) and the merge: the forces are the single
  // run's, byte for byte; three shards would split a chain and are refused. Shard 0's chain
  // (steps 0 and 1) is the single run's, copied (it resumes: the fits cost minutes under the
  // sanitizers); shard 1 fits step 2, its chain's first and only step, on its own.
  fs::create_directories(out.File("sharded/steps"));
  for (const char* step : {"step_00000", "step_00001"}) {
    fs::copy(out.File("run/steps/") + step, out.File("sharded/steps/") + step,
             fs::copy_options::recursive);
  }
  for (const char* shard : {"0/2", "1/2"}) {
    r = Fringe("process " + Manifest() + " --steps 0:2 --threads 2 --config " + out.File("c.json") +
               " --out " + out.File("sharded") + " --shard " + shard);
    ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
    EXPECT_NE(
        r.out.find(std::string(shard) == "0/2" ? "0 computed, 2 resumed" : "1 computed, 0 resumed"),
        std::string::npos)
        << r.out;
  }
  r = Fringe("process " + Manifest() + " --steps 0:2 --threads 2 --config " + out.File("c.json") +
             " --out " + out.File("sharded") + " --shard 0/3");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--shard 0/3: N must be at most the run's 2 warm-start chains of 2 steps "
                       "(forces.chain_steps)"),
            std::string::npos)
      << r.err;
  r = Fringe("process " + Manifest() + " --steps 0:2 --threads 2 --no-report --config " +
             out.File("c.json") + " --out " + out.File("sharded"));
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  EXPECT_EQ(ReadJson(out.File("sharded/process.json"))["headline"]["forces"]["steps"], 3);
  for (const char* f : {"tracks.csv", "contacts.csv", "steps.csv"}) {
    EXPECT_TRUE(Slurp(out.File("run/") + f) == Slurp(out.File("sharded/") + f)) << f;
  }
  const json forces = ReadJson(out.File("run/process.json"))["headline"]["forces"];
  EXPECT_EQ(forces["steps"], 3);
  EXPECT_TRUE(fs::exists(out.File("run/force_network.png")));
  EXPECT_TRUE(fs::exists(out.File("run/steps/step_00001/forces.json")));
  EXPECT_NE(Slurp(out.File("run/report.html")).find("Contact forces"), std::string::npos);
  const CsvTable tracks = CsvTable::Load(out.File("run/tracks.csv"));
  const CsvTable contacts = CsvTable::Load(out.File("run/contacts.csv"));
  const int ts = tracks.RequiredColumn("step"), tid = tracks.RequiredColumn("grain_id"),
            tx = tracks.RequiredColumn("x"), ty = tracks.RequiredColumn("y"),
            tp = tracks.RequiredColumn("force_pressure_N_per_m");
  const int cs = contacts.RequiredColumn("step"), ca = contacts.RequiredColumn("grain_a"),
            cb = contacts.RequiredColumn("grain_b"), cw = contacts.RequiredColumn("wall"),
            cn = contacts.RequiredColumn("normal_N");
  std::vector<double> force_error, pressure_error;
  for (int step = 0; step < 3; ++step) {
    char name[64];
    std::snprintf(name, sizeof name, "/step_%05d/scene.json", step);
    const Scene truth = LoadScene(Seq() + name);
    std::map<int, const Grain*> truth_of;  // track id -> true grain
    for (size_t i = 0; i < tracks.rows(); ++i) {
      if (tracks.Number(i, ts) != step) continue;
      const double x = tracks.Number(i, tx), y = tracks.Number(i, ty);
      const Grain* nearest = nullptr;
      for (const Grain& g : truth.grains) {
        if (!nearest ||
            std::hypot(g.x_px - x, g.y_px - y) < std::hypot(nearest->x_px - x, nearest->y_px - y)) {
          nearest = &g;
        }
      }
      ASSERT_LT(std::hypot(nearest->x_px - x, nearest->y_px - y), 1.0);
      const int id = static_cast<int>(tracks.Number(i, tid));
      truth_of[id] = nearest;
      const double p = GrainPressureNPerM(*nearest, truth.image.px_per_mm);
      if (p > 10.0) pressure_error.push_back(std::abs(tracks.Number(i, tp) - p) / p);
    }
    const std::map<std::string, Wall> walls = {{"x_left", Wall::kLeft},
                                               {"x_right", Wall::kRight},
                                               {"y_top", Wall::kTop},
                                               {"y_bottom", Wall::kBottom}};
    for (size_t i = 0; i < contacts.rows(); ++i) {
      if (contacts.Number(i, cs) != step) continue;
      const Grain& a = *truth_of.at(static_cast<int>(contacts.Number(i, ca)));
      const int b = static_cast<int>(contacts.Number(i, cb));
      for (const Contact& c : a.contacts) {
        const bool same =
            b >= 0 ? c.partner_id == truth_of.at(b)->id : c.wall == walls.at(contacts.Field(i, cw));
        if (same && c.normal_N > 0.05) {
          force_error.push_back(std::abs(contacts.Number(i, cn) - c.normal_N) / c.normal_N);
        }
      }
    }
  }
  std::sort(force_error.begin(), force_error.end());
  std::sort(pressure_error.begin(), pressure_error.end());
  ASSERT_GT(force_error.size(), 250u);
  const double median = force_error[force_error.size() / 2],
               p90 = force_error[force_error.size() * 9 / 10];
  std::printf(
      "process forces: %zu contacts, median %.4f, 90th %.4f; %zu grain pressures, median "
      "%.4f; %.3f s a grain\n",
      force_error.size(), median, p90, pressure_error.size(),
      pressure_error[pressure_error.size() / 2], forces["seconds_per_grain"].get<double>());
  EXPECT_LE(median, 0.01);
  EXPECT_LE(p90, 0.05);
  EXPECT_LE(pressure_error[pressure_error.size() / 2], 0.01);
}

TEST_F(ProcessCli, ResumesAndRedoesWhatChanged) {
  testing::TempDir out;
  auto r = Fringe("process " + Manifest() + " --threads 2 --no-report --out " + out.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string tracks = Slurp(out.File("tracks.csv"));
  r = Fringe("process " + Manifest() + " --threads 2 --no-report --out " + out.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json h = ReadJson(out.File("process.json"))["headline"];
  EXPECT_EQ(h["resumed"], 9);
  EXPECT_EQ(h["computed"], 0);
  EXPECT_EQ(Slurp(out.File("tracks.csv")), tracks);
  // A changed option redoes every step.
  Spit(out.File("c.json"), R"({"detect": {"g2": {"rim_pad_px": 3}}})");
  r = Fringe("process " + Manifest() + " --config " + out.File("c.json") + " --no-report --out " +
             out.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  h = ReadJson(out.File("process.json"))["headline"];
  EXPECT_EQ(h["computed"], 9);
  // A changed input redoes its step only.
  const fs::path image = fs::path(Images()) / "step_00004" / "uv.tiff";
  fs::last_write_time(image, fs::last_write_time(image) + std::chrono::seconds(5));
  r = Fringe("process " + Manifest() + " --config " + out.File("c.json") + " --no-report --out " +
             out.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  h = ReadJson(out.File("process.json"))["headline"];
  EXPECT_EQ(h["computed"], 1);
  EXPECT_EQ(h["resumed"], 8);
}

TEST_F(ProcessCli, KilledRunResumesWithoutRedoingFinishedSteps) {
  testing::TempDir out;
  const std::string command = std::string(FRINGE_BINARY) + " process " + Manifest() +
                              " --threads 1 --no-report --out " + out.path() + " >/dev/null 2>&1";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", ("exec " + command).c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  // Kill it once at least two steps are written but before the last.
  const std::string third = out.path() + "/steps/step_00002/grains.json";
  for (int i = 0; i < 3000 && !fs::exists(third); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  int finished = 0;
  for (int step = 0; step < 9; ++step) {
    char name[48];
    std::snprintf(name, sizeof name, "/steps/step_%05d/grains.json", step);
    finished += fs::exists(out.path() + name);
  }
  ASSERT_GE(finished, 3);
  // No partial file: every grains.json that exists parses.
  for (const auto& e : fs::recursive_directory_iterator(out.path())) {
    if (e.path().filename() == "grains.json") {
      EXPECT_NO_THROW(ReadJson(e.path().string()));
    }
  }
  const auto r = Fringe("process " + Manifest() + " --threads 1 --no-report --out " + out.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json h = ReadJson(out.File("process.json"))["headline"];
  EXPECT_EQ(h["resumed"].get<int>(), finished);
  EXPECT_EQ(h["computed"].get<int>(), 9 - finished);
}

TEST_F(ProcessCli, CorruptImageFailsOnlyItsStep) {
  testing::TempDir copy;
  fs::copy(Images(), copy.path(), fs::copy_options::recursive);
  const std::string bad = copy.path() + "/step_00003/polarized.tiff";
  const std::string bytes = Slurp(bad);
  Spit(bad, bytes.substr(0, bytes.size() / 3));  // truncated
  fs::remove(copy.path() + "/step_00006/white.tiff");
  testing::TempDir out;
  const auto r =
      Fringe("process " + copy.path() + "/experiment.json --threads 2 --out " + out.path());
  EXPECT_EQ(r.exit_code, 3) << r.err << r.out;
  const json failed = ReadJson(out.File("failed_steps.json"));
  ASSERT_EQ(failed["count"], 2);
  EXPECT_EQ(failed["failed"][0]["step"], 3);
  EXPECT_NE(failed["failed"][0]["error"].get<std::string>().find("polarized.tiff"),
            std::string::npos);
  EXPECT_EQ(failed["failed"][1]["step"], 6);
  EXPECT_NE(failed["failed"][1]["error"].get<std::string>().find("white.tiff"), std::string::npos);
  EXPECT_EQ(CsvTable::Load(out.File("steps.csv")).rows(), 7u);
  EXPECT_TRUE(fs::exists(out.File("report.html")));
}

// The self-check across steps: a frame of another scene than its neighbours (step 4's white image
// mirrored: a valid frame of a different arrangement) and a blank frame (step 7) are marked
// poor_detection in steps.csv, the warnings and the console; the other steps are not.
TEST_F(ProcessCli, StepsOfAnotherSceneOrBlankAreMarkedPoorDetection) {
  testing::TempDir copy;
  fs::copy(Images(), copy.path(), fs::copy_options::recursive);
  const std::string mirrored = copy.path() + "/step_00004/white.tiff";
  cv::Mat white = ReadImage(mirrored), flipped;
  cv::flip(white, flipped, 1);
  WriteImage(mirrored, flipped);
  const std::string blank = copy.path() + "/step_00007/white.tiff";
  WriteImage(blank, cv::Mat(white.size(), white.type(), cv::Scalar::all(128)));
  testing::TempDir out;
  const auto r = Fringe("process " + copy.path() +
                        "/experiment.json --threads 2 --no-report --out " + out.path());
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const CsvTable steps = CsvTable::Load(out.File("steps.csv"));
  ASSERT_EQ(steps.rows(), 9u);
  const int col = steps.RequiredColumn("poor_detection");
  for (size_t row = 0; row < steps.rows(); ++row) {
    const int step = static_cast<int>(steps.Number(row, steps.RequiredColumn("step")));
    EXPECT_EQ(steps.Number(row, col), step == 4 || step == 7 ? 1.0 : 0.0) << "step " << step;
  }
  EXPECT_NE(r.out.find("2 step(s) with poor_detection"), std::string::npos) << r.out;
  const json process = ReadJson(out.File("process.json"));
  EXPECT_EQ(process["headline"]["poor_detection"], 2);
}

TEST_F(ProcessCli, BadArgumentsFailClearly) {
  testing::TempDir out;
  auto r = Fringe("process " + Manifest() + " --steps 5:2 --out " + out.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--steps 5:2"), std::string::npos) << r.err;
  r = Fringe("process " + out.File("missing.json") + " --out " + out.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("missing.json"), std::string::npos) << r.err;
  Spit(out.File("c.json"), R"({"detect": {"g2": {"rim_pad": 3}}})");
  r = Fringe("process " + Manifest() + " --config " + out.File("c.json") + " --out " + out.path());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("rim_pad"), std::string::npos) << r.err;
}

// A folder of images named by a pattern and a CSV of the walls give the same run as the manifest:
// the strains derived from the walls (Hencky, ln Lx/Lx0) equal the sequence's.
TEST_F(ProcessCli, PatternAndWallsCsvGiveTheSameRunAsTheManifest) {
  const json manifest = ReadJson(Manifest());
  testing::TempDir tmp;
  std::string csv = "step,x_left,x_right,y_top,y_bottom\n";
  for (const json& s : manifest["steps"]) {
    const json& w = s["walls"];
    char row[256];
    std::snprintf(row, sizeof row, "%d,%.17g,%.17g,%.17g,%.17g\n", s["index"].get<int>(),
                  w["x_left"].get<double>(), w["x_right"].get<double>(), w["y_top"].get<double>(),
                  w["y_bottom"].get<double>());
    csv += row;
  }
  Spit(tmp.File("walls.csv"), csv);
  const std::string scan = " --pattern 'step_%05d/{white,polarized,uv}.tiff' --walls " +
                           tmp.File("walls.csv") + " --px-per-mm " +
                           std::to_string(manifest["px_per_mm"].get<double>());
  // fringe manifest writes the same steps as the renderer's manifest.
  auto r = Fringe("manifest " + Images() + scan + " --out " + tmp.File("m/experiment.json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("9 steps, 27 images"), std::string::npos) << r.out;
  const json written = ReadJson(tmp.File("m/experiment.json"));
  ASSERT_EQ(written["steps"].size(), manifest["steps"].size());
  for (size_t k = 0; k < manifest["steps"].size(); ++k) {
    EXPECT_NEAR(written["steps"][k]["strain"].get<double>(),
                manifest["steps"][k]["strain"].get<double>(), 1e-12)
        << k;
    EXPECT_EQ(written["steps"][k]["direction"], manifest["steps"][k]["direction"]) << k;
    // Paths relative to the manifest written, to the same files.
    const std::string uv = written["steps"][k]["images"]["uv"];
    EXPECT_EQ(fs::weakly_canonical(fs::path(tmp.File("m")) / uv),
              fs::weakly_canonical(fs::path(Images()) /
                                   manifest["steps"][k]["images"]["uv"].get<std::string>()))
        << k;
  }
  // fringe process on the folder and on the manifest: the same tracks.
  r = Fringe("process " + Images() + scan + " --threads 2 --no-report --out " + tmp.File("a"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(tmp.File("a/experiment.json")));
  r = Fringe("process " + Manifest() + " --threads 2 --no-report --out " + tmp.File("b"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Slurp(tmp.File("a/tracks.csv")), Slurp(tmp.File("b/tracks.csv")));
  EXPECT_EQ(Slurp(tmp.File("a/steps.csv")), Slurp(tmp.File("b/steps.csv")));
  // The rerun on the folder resumes every step (the manifest it writes is the same).
  r = Fringe("process " + Images() + scan + " --threads 2 --no-report --out " + tmp.File("a"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(ReadJson(tmp.File("a/process.json"))["headline"]["resumed"], 9) << r.err;

  // A folder without --pattern, --pattern without --walls, a bad CSV: clear errors, nothing
  // written.
  r = Fringe("process " + Images() + " --out " + tmp.File("c"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("is a folder"), std::string::npos) << r.err;
  r = Fringe("process " + Images() + " --pattern 'x_%d.tiff' --out " + tmp.File("c"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--walls"), std::string::npos) << r.err;
  Spit(tmp.File("bad.csv"), "step,strain\n0,0\n1,zero\n");
  r = Fringe("manifest " + Images() + " --pattern 'step_%05d/{white,polarized,uv}.tiff' --walls " +
             tmp.File("bad.csv") + " --px-per-mm 6 --out " + tmp.File("d/experiment.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.csv: line 3, column 'strain' = 'zero'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp.File("d/experiment.json")));
}

}  // namespace
}  // namespace fringe
