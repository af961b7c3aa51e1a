// A real DEM run through Fringe: the tiny configuration of samples/dem's LAMMPS
// input (80 grains, one cycle to 2 %, 17 snapshots), started by the test itself, imported by
// `fringe import dem`, analysed by `fringe avalanches` and `fringe report`. Checked against the
// simulation's own numbers: the grains' pressure x area sums to the box's virial pressure x
// area (LAMMPS's compute pressure, virial.txt), Z of the force-bearing grains is in [3, 4.5]
// (a jammed frictional packing), and the imported rotation equals the integral of omega over
// each shear step (fix ave/atom's mean omega x the step's duration, a column the importer does
// not read). Skipped, with the reason, when LAMMPS (lmp) is not installed; .ci/install-deps
// installs it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "imaging/step_detector.h"
#include "imaging/synthetic/scene.h"
#include "tests/testing/test_util.h"
#include "tracking/dem_dump.h"
#include "util/json_reader.h"
#include "util/numeric_table.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;
const std::string kSamples = FRINGE_SAMPLES_DIR;

testing::CommandResult Fringe(const std::string& args) {
  return testing::RunCommandLine(std::string(FRINGE_BINARY) + " " + args);
}

// The numeric columns of a table (text columns left out).
Table Numeric(const std::string& path) {
  std::ifstream f(path);
  std::string header;
  std::getline(f, header);
  std::vector<std::string> wanted;
  std::stringstream ss(header);
  for (std::string name; std::getline(ss, name, ',');) {
    if (name != "wall" && name != "affine_source") wanted.push_back(name);
  }
  return ReadCsv(path, wanted);
}

// One tiny LAMMPS run per test process, imported once; its folder is removed at exit.
struct TinyRun {
  static constexpr double kDt = 4e-5;
  static constexpr int kStepTimesteps = 2000 + 4000;  // ndef + nrelax (given explicitly)
  testing::TempDir tmp;
  std::string skip;  // why the run is not available
  std::string dir, out;

  TinyRun() : dir(tmp.path()), out(tmp.path() + "/run") {
    if (testing::RunCommandLine("command -v lmp").exit_code != 0) {
      skip = "LAMMPS (lmp) is not installed: apt-get install lammps (.ci/install-deps does)";
      return;
    }
    const testing::CommandResult lmp = testing::RunCommandLine(
        "cd " + dir + " && lmp -in " + kSamples + "/dem/in.shear.lammps -var out " + dir +
        " -var grains 80 -var phi 0.80 -var cycles 1 -var amplitude 0.02 -var dt 4e-5 "
        "-var ndef 2000 "
        "-var nrelax 4000 -log " +
        dir + "/log.lammps -screen none");
    if (lmp.exit_code != 0) {
      skip = "lmp failed (exit " + std::to_string(lmp.exit_code) + "): " + lmp.err + lmp.out;
      ADD_FAILURE() << skip;
      return;
    }
    const testing::CommandResult import =
        Fringe("import dem --atoms " + dir + "/atoms.dump --contacts " + dir +
               "/contacts.dump --atom-columns 'theta=v_theta,sxx=c_sa[1],syy=c_sa[2],sxy=c_sa[4]' "
               "--contact-columns 'a=c_pl[1],b=c_pl[2],dist=c_pf[1],fn=c_pf[2],ftx=c_pf[3],"
               "fty=c_pf[4]' --length-scale 1000 --out " +
               out);
    EXPECT_EQ(import.exit_code, 0) << import.err << import.out;
  }
};

const TinyRun& Tiny() {
  static TinyRun run;
  return run;
}

#define SKIP_WITHOUT_LAMMPS() \
  if (!Tiny().skip.empty()) GTEST_SKIP() << Tiny().skip

void GrainPressuresSumToTheBoxVirial() {
  const Table tracks = Numeric(Tiny().out + "/tracks.csv");
  // virial.txt: "# timestep pressure_virial area", one line per snapshot.
  std::ifstream virial(Tiny().dir + "/virial.txt");
  std::vector<double> pressure, area;
  for (std::string line; std::getline(virial, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ss(line);
    double timestep = 0, p = 0, a = 0;
    ss >> timestep >> p >> a;
    pressure.push_back(p);
    area.push_back(a);
  }
  const auto& step = tracks.Column("step");
  const auto& p = tracks.Column("pressure");
  std::vector<double> sum(pressure.size(), 0.0);
  const auto& radius = tracks.Column("radius");  // px = mm (--px-per-mm 1)
  for (size_t i = 0; i < tracks.rows(); ++i) {
    const double r = radius[i] * 1e-3;
    sum[static_cast<size_t>(step[i])] += p[i] * kPi * r * r;
  }
  ASSERT_EQ(pressure.size(), 17u);
  ASSERT_EQ(static_cast<size_t>(step.back()) + 1, pressure.size());
  for (size_t k = 0; k < pressure.size(); ++k) {
    EXPECT_NEAR(sum[k], pressure[k] * area[k], 1e-6 * std::abs(pressure[k] * area[k]))
        << "snapshot " << k;
    EXPECT_GT(pressure[k], 0.0) << "snapshot " << k << ": the packing is not jammed";
  }
}

void CoordinationOfAJammedPacking() {
  const Table steps = Numeric(Tiny().out + "/steps.csv");
  ASSERT_EQ(steps.rows(), 17u);
  for (size_t k = 0; k < steps.rows(); ++k) {
    const double z = steps.Column("z")[k];
    EXPECT_GE(z, 3.0) << "step " << k;
    EXPECT_LE(z, 4.5) << "step " << k;
  }
  // One cycle: up to +2 % in 8 steps, back in 8: one reversal, at step 9.
  EXPECT_EQ(steps.Column("reversal")[9], 1.0);
  EXPECT_NEAR(steps.Column("strain")[8], 0.02, 1e-9);
  EXPECT_NEAR(steps.Column("strain_accumulated")[16], 0.04, 1e-9);
}

void RotationIsTheIntegralOfOmega() {
  const Table tracks = Numeric(Tiny().out + "/tracks.csv");
  // f_wmean of snapshot k: the mean omega over the shear step that ended there.
  DumpReader reader(Tiny().dir + "/atoms.dump");
  DumpSnapshot s;
  std::map<std::pair<int, int>, double> integral;  // (step, id) -> rad
  for (int k = 0; reader.Next("ATOMS", &s); ++k) {
    const int id = s.Column("id"), w = s.Column("f_wmean");
    ASSERT_GE(w, 0) << "the sample's dump lost its f_wmean column";
    for (size_t r = 0; r < s.rows; ++r) {
      integral[{k, static_cast<int>(s.At(r, id))}] =
          s.At(r, w) * TinyRun::kStepTimesteps * TinyRun::kDt;
    }
  }
  const auto& step = tracks.Column("step");
  const auto& id = tracks.Column("grain_id");
  const auto& dtheta = tracks.Column("dtheta_signed");
  double largest = 0.0;
  int compared = 0;
  for (size_t i = 0; i < tracks.rows(); ++i) {
    if (step[i] == 0) continue;
    const double expected = integral.at({static_cast<int>(step[i]), static_cast<int>(id[i])});
    EXPECT_NEAR(dtheta[i], expected, 1e-9 * std::max(1e-3, std::abs(expected)))
        << "step " << step[i] << " grain " << id[i];
    largest = std::max(largest, std::abs(expected));
    ++compared;
  }
  EXPECT_EQ(compared, 16 * 80);
  EXPECT_GT(largest, 1e-3) << "no grain rotated: the comparison would be empty";
}

void AvalanchesAndTheReportRunUnchanged() {
  const std::string out = Tiny().out;
  const testing::CommandResult a = Fringe(
      "avalanches --tracks " + out + "/tracks.csv --contacts " + out + "/contacts.csv --steps " +
      out + "/steps.csv --preset paper_simulation --out " + out + "/avalanches_sim");
  EXPECT_EQ(a.exit_code, 0) << a.err;
  EXPECT_TRUE(std::filesystem::exists(out + "/avalanches_sim/stats.json"));
  const testing::CommandResult g =
      Fringe("avalanches global --energy " + out + "/energy.csv --out " + out + "/global");
  EXPECT_EQ(g.exit_code, 0) << g.err;
  const testing::CommandResult r = Fringe("report " + out + " --preset paper_simulation");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  const std::string html = testing::Slurp(out + "/report.html");
  EXPECT_NE(html.find("Fringe report: simulation"), std::string::npos);
  EXPECT_NE(html.find("lengths mm"), std::string::npos);
  EXPECT_NE(html.find("local_energy_drop"), std::string::npos);
}

// Spearman's rank correlation (no ties expected).
double Spearman(std::vector<double> a, std::vector<double> b) {
  auto ranks = [](const std::vector<double>& v) {
    std::vector<size_t> order(v.size());
    for (size_t i = 0; i < v.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](size_t i, size_t j) { return v[i] < v[j]; });
    std::vector<double> r(v.size());
    for (size_t i = 0; i < v.size(); ++i) r[order[i]] = static_cast<double>(i);
    return r;
  };
  const std::vector<double> ra = ranks(a), rb = ranks(b);
  double d2 = 0;
  for (size_t i = 0; i < ra.size(); ++i) d2 += (ra[i] - rb[i]) * (ra[i] - rb[i]);
  const double n = static_cast<double>(ra.size());
  return 1.0 - 6.0 * d2 / (n * (n * n - 1.0));
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// DEM snapshots as rendered truth: steps 8 and 9 drawn by fringe synth scene
// --from-dem and fringe synth render, then the image pipeline (detect, track, forces) scored
// against the simulation: each stage's error printed, and held to bounds.
void ImagePipelineAgainstTheSimulation() {
  const std::string dir = Tiny().dir, out = Tiny().out;
  std::map<int, Scene> scenes;
  std::map<int, std::vector<GrainRecord>> detected;
  for (int k : {8, 9}) {
    const std::string tag = std::to_string(k);
    const std::string scene = dir + "/scene" + tag + ".json", render = dir + "/render" + tag;
    auto r = Fringe("synth scene --from-dem " + out + " --step " + tag + " --px-per-mm 4 --out " +
                    scene);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = Fringe("synth render " + scene + " --out " + render);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    r = Fringe("detect --white " + render + "/white.tiff --polarized " + render +
               "/polarized.tiff --uv " + render + "/uv.tiff --out " + dir + "/grains" + tag +
               ".json");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    scenes[k] = LoadScene(scene);
    detected[k] = GrainsFromJson(LoadJsonFile(dir + "/grains" + tag + ".json"), "grains");
  }
  // Centres and orientation at step 8: each drawn grain against the nearest detected one.
  const Scene& truth = scenes[8];
  const std::vector<GrainRecord>& found = detected[8];
  std::map<int, int> dem_of_detected;  // detected id -> DEM id
  std::vector<double> centre_err, theta_err, g2, pressure;
  const Table tracks = Numeric(out + "/tracks.csv");
  std::map<int, double> dem_pressure;
  for (size_t i = 0; i < tracks.rows(); ++i) {
    if (tracks.Column("step")[i] == 8) {
      dem_pressure[static_cast<int>(tracks.Column("grain_id")[i])] = tracks.Column("pressure")[i];
    }
  }
  for (const Grain& g : truth.grains) {
    double best = 1e9;
    const GrainRecord* match = nullptr;
    for (const GrainRecord& d : found) {
      const double e = std::hypot(d.x_px - g.x_px, d.y_px - g.y_px);
      if (e < best) best = e, match = &d;
    }
    if (!match || best > 0.5 * g.radius_px) continue;
    dem_of_detected[match->id] = g.id;
    centre_err.push_back(best);
    if (match->theta_rad) {
      double d = std::fmod(std::abs(*match->theta_rad - g.theta_rad), kPi);
      theta_err.push_back(std::min(d, kPi - d) * 180.0 / kPi);
    }
    if (match->g2) {
      g2.push_back(*match->g2);
      pressure.push_back(dem_pressure.at(g.id));
    }
  }
  const double rho = Spearman(g2, pressure);
  std::printf("[dem->images] centres: %zu of %zu found, median error %.3f px, worst %.3f px\n",
              centre_err.size(), truth.grains.size(), Median(centre_err),
              *std::max_element(centre_err.begin(), centre_err.end()));
  std::printf("[dem->images] theta: median error %.2f deg over %zu grains\n", Median(theta_err),
              theta_err.size());
  std::printf("[dem->images] G2 against the DEM pressure: Spearman %.3f over %zu grains\n", rho,
              g2.size());
  EXPECT_GE(centre_err.size(), truth.grains.size() * 95 / 100);
  EXPECT_LT(Median(centre_err), 0.5);
  EXPECT_LT(Median(theta_err), 2.0);
  EXPECT_GT(rho, 0.8);

  // Tracks and contacts: the two detected steps linked by fringe track.
  std::ofstream manifest(dir + "/experiment.json");
  manifest << "{\"schema\": \"fringe.experiment/1\", \"px_per_mm\": 4, \"steps\": ["
           << "{\"index\": 8, \"strain\": 0.02, \"direction\": 1, \"grains\": \"grains8.json\"},"
           << "{\"index\": 9, \"strain\": 0.0175, \"direction\": -1, \"grains\": "
              "\"grains9.json\"}]}\n";
  manifest.close();
  auto r = Fringe("track " + dir + "/experiment.json --out " + dir + "/track");
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const Table steps = Numeric(dir + "/track/steps.csv");
  const double matched = steps.Column("matched")[1];
  // Contacts at step 8 (ids of the detection at step 8 = its track ids): against the DEM's,
  // leaving out those across the periodic edge (drawn on opposite sides of the image).
  const Table found_contacts = Numeric(dir + "/track/contacts.csv");
  const Table dem_contacts = Numeric(out + "/contacts.csv");
  std::map<int, const Grain*> by_id;
  for (const Grain& g : truth.grains) by_id[g.id] = &g;
  std::set<std::pair<int, int>> dem_pairs, image_pairs;
  std::set<int> edge_grains;  // grains with a contact across the periodic edge
  for (size_t i = 0; i < dem_contacts.rows(); ++i) {
    if (dem_contacts.Column("step")[i] != 8) continue;
    const int a = static_cast<int>(dem_contacts.Column("grain_a")[i]);
    const int b = static_cast<int>(dem_contacts.Column("grain_b")[i]);
    const Grain *ga = by_id.at(a), *gb = by_id.at(b);
    const double d = std::hypot(ga->x_px - gb->x_px, ga->y_px - gb->y_px);
    if (d > 1.5 * (ga->radius_px + gb->radius_px)) {  // across the periodic edge
      edge_grains.insert(a);
      edge_grains.insert(b);
      continue;
    }
    dem_pairs.insert({a, b});
  }
  // The track ids of step 8 are the detection's table order; map them through the grains.
  const Table found_tracks = Numeric(dir + "/track/tracks.csv");
  std::map<int, int> dem_of_track;
  for (size_t i = 0; i < found_tracks.rows(); ++i) {
    if (found_tracks.Column("step")[i] != 8) continue;
    const auto it = dem_of_detected.find(static_cast<int>(found_tracks.Column("source_id")[i]));
    if (it != dem_of_detected.end()) {
      dem_of_track[static_cast<int>(found_tracks.Column("grain_id")[i])] = it->second;
    }
  }
  for (size_t i = 0; i < found_contacts.rows(); ++i) {
    if (found_contacts.Column("step")[i] != 8 || found_contacts.Column("grain_b")[i] < 0) continue;
    const auto a = dem_of_track.find(static_cast<int>(found_contacts.Column("grain_a")[i]));
    const auto b = dem_of_track.find(static_cast<int>(found_contacts.Column("grain_b")[i]));
    if (a == dem_of_track.end() || b == dem_of_track.end()) continue;
    image_pairs.insert({std::min(a->second, b->second), std::max(a->second, b->second)});
  }
  size_t both = 0;
  for (const auto& p : image_pairs) both += dem_pairs.count(p);
  const double recall = static_cast<double>(both) / static_cast<double>(dem_pairs.size());
  const double precision = static_cast<double>(both) / static_cast<double>(image_pairs.size());
  std::printf("[dem->images] tracks: %.0f of %zu grains linked from step 8 to 9\n", matched,
              detected[9].size());
  std::printf(
      "[dem->images] contacts: %zu DEM (not across the edge), %zu found, recall %.3f, "
      "precision %.3f\n",
      dem_pairs.size(), image_pairs.size(), recall, precision);
  EXPECT_GE(matched, 0.9 * static_cast<double>(detected[9].size()));
  EXPECT_GT(recall, 0.9);
  EXPECT_GT(precision, 0.9);

  // Contact forces from the detected step, against the DEM's normal forces.
  r = Fringe("forces --polarized " + dir + "/render8/polarized.tiff --grains " + dir +
             "/grains8.json --scene " + dir + "/scene8.json --walls none --out " + dir +
             "/fitted8.json");
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  const Scene fitted = LoadScene(dir + "/fitted8.json");
  std::map<std::pair<int, int>, double> dem_normal;
  for (size_t i = 0; i < dem_contacts.rows(); ++i) {
    if (dem_contacts.Column("step")[i] != 8) continue;
    dem_normal[{static_cast<int>(dem_contacts.Column("grain_a")[i]),
                static_cast<int>(dem_contacts.Column("grain_b")[i])}] =
        dem_contacts.Column("normal_N")[i];
  }
  std::vector<double> rel, rel_edge;
  double mean_force = 0;
  for (const auto& [k, v] : dem_normal) mean_force += v / static_cast<double>(dem_normal.size());
  for (const Grain& g : fitted.grains) {
    const auto a = dem_of_detected.find(g.id);
    if (a == dem_of_detected.end()) continue;
    for (const Contact& c : g.contacts) {
      const auto b = dem_of_detected.find(c.partner_id);
      if (c.partner_id < 0 || b == dem_of_detected.end()) continue;
      const auto it =
          dem_normal.find({std::min(a->second, b->second), std::max(a->second, b->second)});
      if (it == dem_normal.end() || !dem_pairs.count(it->first)) continue;
      // Grains with a contact across the periodic edge miss that load in the image: their fit
      // is scored apart.
      const bool inner = !edge_grains.count(a->second) && !edge_grains.count(b->second);
      (inner ? rel : rel_edge).push_back(std::abs(c.normal_N - it->second) / mean_force);
    }
  }
  auto p90 = [](std::vector<double> v) -> double {
    if (v.empty()) return NAN;
    std::sort(v.begin(), v.end());
    return v[v.size() * 9 / 10];
  };
  std::printf(
      "[dem->images] forces: %zu contact sides of grains in full view: normal error "
      "median %.4f, 90th %.4f of the mean DEM force %.3g N; %zu sides of grains with a "
      "contact across the periodic edge: median %.4f, 90th %.4f\n",
      rel.size(), Median(rel), p90(rel), mean_force, rel_edge.size(), Median(rel_edge),
      p90(rel_edge));
  EXPECT_GT(rel.size(), dem_pairs.size() / 2);
  EXPECT_LT(Median(rel), 0.02);
  EXPECT_LT(p90(rel), 0.1);
}

// Bad input at the command line (no LAMMPS needed): exit 1, one line on stderr naming the file
// and the line, and no output folder left behind.
TEST(DemCli, BadDumpsExitOneWithOneLineAndWriteNothing) {
  testing::TempDir dir;
  testing::Spit(dir.File("atoms.dump"),
                "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 10\n"
                "0 10\n0 1\nITEM: ATOMS id radius x y\n1 1 2 2\n");
  const std::string out = dir.File("out");
  auto r = Fringe("import dem --atoms " + dir.File("atoms.dump") + " --out " + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("atoms.dump"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("line 10: file ends after 1 of 2 rows"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  r = Fringe("import dem --atoms " + dir.File("missing.dump") + " --out " + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("missing.dump"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  r = Fringe("import dem --atoms " + dir.File("atoms.dump") + " --length-scale 0 --out " + out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--length-scale"), std::string::npos) << r.err;
  r = Fringe("import dem --atoms " + dir.File("atoms.dump") + " --atom-columns bogus=x --out " +
             out);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown key 'bogus'"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
  // A folder that is no import, and a step that is not there.
  r = Fringe("synth scene --from-dem " + dir.path() + " --step 0 --out " + dir.File("s.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("import.json"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.File("s.json")));
  r = Fringe("report " + dir.File("nowhere"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("tracks.csv"), std::string::npos) << r.err;
}

// One LAMMPS run (ctest starts every test in its own process), every check on it.
TEST(DemRun, TinyLammpsRunThroughFringe) {
  SKIP_WITHOUT_LAMMPS();
  {
    SCOPED_TRACE("GrainPressuresSumToTheBoxVirial");
    GrainPressuresSumToTheBoxVirial();
  }
  {
    SCOPED_TRACE("CoordinationOfAJammedPacking");
    CoordinationOfAJammedPacking();
  }
  {
    SCOPED_TRACE("RotationIsTheIntegralOfOmega");
    RotationIsTheIntegralOfOmega();
  }
  {
    SCOPED_TRACE("AvalanchesAndTheReportRunUnchanged");
    AvalanchesAndTheReportRunUnchanged();
  }
  {
    SCOPED_TRACE("ImagePipelineAgainstTheSimulation");
    ImagePipelineAgainstTheSimulation();
  }
}

}  // namespace
}  // namespace fringe
