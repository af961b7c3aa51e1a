// A real DEM run through Fringe (issue 15 §6): the tiny configuration of samples/dem's LAMMPS
// input (80 grains, one cycle to 2 %, 17 snapshots), started by the test itself, imported by
// `fringe import dem`, analysed by `fringe avalanches` and `fringe report`. Checked against the
// simulation's own numbers: the grains' pressure x area sums to the box's virial pressure x
// area (LAMMPS's compute pressure, virial.txt), Z of the force-bearing grains is in [3, 4.5]
// (a jammed frictional packing), and the imported rotation equals the integral of omega over
// each shear step (fix ave/atom's mean omega x the step's duration, a column the importer does
// not read). Skipped, with the reason, when LAMMPS (lmp) is not installed; .ci/install-deps
// installs it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "avalanche/table.h"
#include "tests/testing/test_util.h"
#include "tracking/dem_dump.h"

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
        " -var grains 80 -var cycles 1 -var amplitude 0.02 -var dt 4e-5 -var ndef 2000 "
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
}

}  // namespace
}  // namespace fringe
