// The DEM import (tracking/dem_dump.h, tracking/dem_import.h) on hand-made LAMMPS dumps: every
// format case checked field by field against values worked out by hand, and every malformed
// dump refused with its file, snapshot and line, leaving nothing written.
#include "tracking/dem_import.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "tests/testing/test_util.h"
#include "tracking/dem_dump.h"
#include "util/numeric_table.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

using Rows = std::vector<std::vector<double>>;

// The shortest text that reads back as v.
std::string Num(double v) {
  char buf[40];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

struct Box {
  double xlo = 0, xhi = 10, ylo = 0, yhi = 10;
};

std::string Snapshot(const char* kind,
                     long long timestep,
                     const Box& box,
                     const std::string& columns,
                     const Rows& rows,
                     const std::string& time = "") {
  std::ostringstream s;
  s << "ITEM: TIMESTEP\n" << timestep << "\n";
  if (!time.empty()) s << "ITEM: TIME\n" << time << "\n";
  s << "ITEM: NUMBER OF " << kind << "\n" << rows.size() << "\n";
  s << "ITEM: BOX BOUNDS pp pp pp\n"
    << Num(box.xlo) << " " << Num(box.xhi) << "\n"
    << Num(box.ylo) << " " << Num(box.yhi) << "\n-0.5 0.5\n";
  s << "ITEM: " << kind << " " << columns << "\n";
  for (const auto& r : rows) {
    for (size_t i = 0; i < r.size(); ++i) s << (i ? " " : "") << Num(r[i]);
    s << "\n";
  }
  return s.str();
}

// The box of Hencky strain g about the centre (5, 5) of the 10 x 10 box.
Box Strained(double g) {
  return {5 - 5 * std::exp(g), 5 + 5 * std::exp(g), 5 - 5 * std::exp(-g), 5 + 5 * std::exp(-g)};
}

const char* kAtomColumns = "id type radius x y ix iy d_theta";
const char* kContactColumns = "c_pl[1] c_pl[2] c_pf[1] c_pf[2] c_pf[3] c_pf[4]";

// Three grains: 1 and 2 overlap by 0.1; 3 overlaps 1 by 0.1 across the periodic x boundary; 2
// and 3 are listed but open (fn 0). At step 1 the box is strained by 0.01, every grain moves
// affinely, grain 2 also by (0.02, -0.01) and grain 3 by (0.5, 0), which carries it across
// the boundary (image flag 1).
struct ThreeGrains {
  std::string atoms, contacts;
  double g = 0.01;
  ThreeGrains() {
    atoms = Snapshot("ATOMS", 0, Box(), kAtomColumns,
                     {{2, 1, 1.0, 3.9, 5, 0, 0, 3.0},
                      {1, 1, 1.0, 2.0, 5, 0, 0, 0.1},
                      {3, 1, 1.5, 9.6, 5, 0, 0, -0.2}});
    contacts = Snapshot("ENTRIES", 0, Box(), kContactColumns,
                        {{1, 2, 1.9, 10, 0, 2}, {3, 1, 2.4, 8, 0, 3}, {2, 3, 4.3, 0, 0, 0}});
    const Box b = Strained(g);
    const double ex = std::exp(g), ey = std::exp(-g), lx = b.xhi - b.xlo;
    auto ax = [&](double x) { return 5 + (x - 5) * ex; };
    auto ay = [&](double y) { return 5 + (y - 5) * ey; };
    const double x3 = ax(9.6) + 0.5;  // beyond xhi: wrapped, image flag 1
    atoms += Snapshot("ATOMS", 100, b, kAtomColumns,
                      {{1, 1, 1.0, ax(2.0), ay(5), 0, 0, 0.3},
                       {3, 1, 1.5, x3 - lx, ay(5), 1, 0, -0.34},
                       {2, 1, 1.0, ax(3.9) + 0.02, ay(5) - 0.01, 0, 0, 3.5}});
    contacts += Snapshot("ENTRIES", 100, b, kContactColumns, {{1, 2, 1.95, 5, 0, 0}});
  }
};

struct Imported {
  Table tracks, contacts, steps, energy;
};

// The numeric columns of a table (contacts.csv's wall and steps.csv's affine_source are text).
Table Numeric(const std::string& path) {
  const std::string text = testing::Slurp(path);
  std::vector<std::string> wanted;
  std::stringstream header(text.substr(0, text.find('\n')));
  for (std::string name; std::getline(header, name, ',');) {
    if (name != "wall" && name != "affine_source") wanted.push_back(name);
  }
  return ReadCsv(path, wanted);
}

Imported Read(const std::string& dir) {
  return {Numeric(dir + "/tracks.csv"), Numeric(dir + "/contacts.csv"), Numeric(dir + "/steps.csv"),
          Numeric(dir + "/energy.csv")};
}

// The tables hold 10 significant digits.
#define EXPECT_CLOSE(a, b) EXPECT_NEAR(a, b, 1e-9 * std::max(1.0, std::abs(b)))

DemImportOptions Options(const testing::TempDir& dir, bool with_contacts = true) {
  DemImportOptions o;
  o.atoms_path = dir.File("atoms.dump");
  o.atom_columns = {{"theta", "d_theta"}};
  if (with_contacts) {
    o.contacts_path = dir.File("contacts.dump");
    o.contact_columns = {{"a", "c_pl[1]"},  {"b", "c_pl[2]"},   {"dist", "c_pf[1]"},
                         {"fn", "c_pf[2]"}, {"ftx", "c_pf[3]"}, {"fty", "c_pf[4]"}};
  }
  o.length_scale_mm = 2.0;
  o.px_per_mm = 3.0;
  return o;
}

TEST(DemImport, ThreeGrainsFieldByField) {
  testing::TempDir dir;
  ThreeGrains run;
  testing::Spit(dir.File("atoms.dump"), run.atoms);
  testing::Spit(dir.File("contacts.dump"), run.contacts);
  const std::string out = dir.File("out");
  std::filesystem::create_directory(out);
  const DemImportSummary s = ImportDem(Options(dir), out);
  EXPECT_EQ(s.snapshots, 2);
  EXPECT_EQ(s.grains, 3);
  EXPECT_EQ(s.contact_rows_open, 1);
  EXPECT_EQ(s.positions, "x y + image flags");
  const Imported t = Read(out);
  const double L = 2.0, ppm = 3.0;

  // tracks.csv: in (step, grain id) order.
  ASSERT_EQ(t.tracks.rows(), 6u);
  const auto& id = t.tracks.Column("grain_id");
  EXPECT_EQ(id, (std::vector<double>{1, 2, 3, 1, 2, 3}));
  EXPECT_DOUBLE_EQ(t.tracks.Column("x_mm")[0], 2.0 * L);
  EXPECT_DOUBLE_EQ(t.tracks.Column("x")[0], 2.0 * L * ppm);
  EXPECT_DOUBLE_EQ(t.tracks.Column("radius")[2], 1.5 * L * ppm);
  EXPECT_EQ(t.tracks.Column("size_class"), (std::vector<double>{0, 0, 1, 0, 0, 1}));
  // Rotation: theta mod pi; dtheta the change of the accumulated angle, not aliased.
  EXPECT_CLOSE(t.tracks.Column("theta")[1], 3.0);
  EXPECT_CLOSE(t.tracks.Column("theta")[4], 3.5 - kPi);
  EXPECT_CLOSE(t.tracks.Column("dtheta_signed")[3], 0.2);
  EXPECT_CLOSE(t.tracks.Column("dtheta_signed")[4], 0.5);
  EXPECT_CLOSE(t.tracks.Column("dtheta_signed")[5], -0.14);
  EXPECT_CLOSE(t.tracks.Column("dtheta")[5], 0.14);
  EXPECT_TRUE(std::isnan(t.tracks.Column("dtheta")[0]));
  // Displacements: measured, affine (the box about its centre), non-affine.
  const double ex = std::exp(0.01) - 1.0;
  EXPECT_CLOSE(t.tracks.Column("dx_affine")[5], 4.6 * ex * L * ppm);
  EXPECT_CLOSE(t.tracks.Column("dx")[5], (4.6 * ex + 0.5) * L * ppm);
  EXPECT_CLOSE(t.tracks.Column("dx_na")[5], 0.5 * L * ppm);
  EXPECT_CLOSE(t.tracks.Column("dna_mm")[5], 0.5 * L);
  EXPECT_CLOSE(t.tracks.Column("dx_na")[4], 0.02 * L * ppm);
  EXPECT_CLOSE(t.tracks.Column("dy_na")[4], -0.01 * L * ppm);
  EXPECT_CLOSE(t.tracks.Column("dna_mm")[3], 0.0);
  // Pressure from the contact forces (Love-Weber, l = R - overlap / 2), energy = P^2.
  const double p1 = (10 * 0.95 + 8 * 0.95) / (2 * kPi * 1.0);
  const double p2 = 10 * 0.95 / (2 * kPi * 1.0);
  const double p3 = 8 * 1.45 / (2 * kPi * 2.25);
  EXPECT_CLOSE(t.tracks.Column("pressure")[0], p1);
  EXPECT_CLOSE(t.tracks.Column("pressure")[1], p2);
  EXPECT_CLOSE(t.tracks.Column("pressure")[2], p3);
  EXPECT_CLOSE(t.tracks.Column("energy")[2], p3 * p3);
  // Step 1: only 1-2 touch, fn 5, overlap 0.05.
  const double q1 = 5 * 0.975 / (2 * kPi);
  EXPECT_CLOSE(t.tracks.Column("dpressure")[3], q1 - p1);
  EXPECT_CLOSE(t.tracks.Column("denergy")[5], 0.0 - p3 * p3);
  EXPECT_EQ(t.tracks.Column("contacts"), (std::vector<double>{2, 1, 1, 1, 1, 0}));
  EXPECT_EQ(t.tracks.Column("rattler"), (std::vector<double>{0, 1, 1, 1, 1, 1}));
  // Force sums: |F| per grain (N), and sum F_n / (2 pi R) with R in metres.
  EXPECT_CLOSE(t.tracks.Column("force_sum_N")[0], std::hypot(10, 2) + std::hypot(8, 3));
  EXPECT_CLOSE(t.tracks.Column("force_pressure_N_per_m")[2], 8 / (2 * kPi * 1.5 * L * 1e-3));

  // contacts.csv: pairs in id order, the tangential component along a's (-sin, cos) kept
  // through the swap of (3, 1) to (1, 3).
  ASSERT_EQ(t.contacts.rows(), 3u);
  EXPECT_EQ(t.contacts.Column("grain_a"), (std::vector<double>{1, 1, 1}));
  EXPECT_EQ(t.contacts.Column("grain_b"), (std::vector<double>{2, 3, 2}));
  EXPECT_EQ(t.contacts.Column("normal_N"), (std::vector<double>{10, 8, 5}));
  EXPECT_CLOSE(t.contacts.Column("tangential_N")[0], 2.0);
  EXPECT_CLOSE(t.contacts.Column("tangential_N")[1], 3.0);
  EXPECT_CLOSE(t.contacts.Column("gap_px")[0], -0.1 * L * ppm);
  EXPECT_CLOSE(t.contacts.Column("gap_px")[1], -0.1 * L * ppm);

  // steps.csv: Hencky strain, Z over grains with >= 2 contacts.
  ASSERT_EQ(t.steps.rows(), 2u);
  EXPECT_CLOSE(t.steps.Column("strain")[1], 0.01);
  EXPECT_CLOSE(t.steps.Column("strain_accumulated")[1], 0.01);
  EXPECT_EQ(t.steps.Column("z")[0], 2.0);
  EXPECT_TRUE(std::isnan(t.steps.Column("z")[1]));  // no force-bearing grain
  EXPECT_EQ(t.steps.Column("pair_contacts"), (std::vector<double>{2, 1}));
  EXPECT_EQ(t.steps.Column("rattlers"), (std::vector<double>{2, 3}));
  EXPECT_EQ(t.steps.Column("matched"), (std::vector<double>{0, 3}));

  // energy.csv: sum of P^2 and the virial identity sum P_i a_i = sum_c F_n dist / 2.
  EXPECT_CLOSE(t.energy.Column("energy")[0], p1 * p1 + p2 * p2 + p3 * p3);
  EXPECT_CLOSE(t.energy.Column("pressure")[0] * 100.0, (10 * 1.9 + 8 * 2.4) / 2.0);
  EXPECT_TRUE(std::filesystem::exists(out + "/import.json"));
}

TEST(DemImport, PerAtomStressGivesThePressure) {
  testing::TempDir dir;
  const std::string cols = "id radius xu yu c_sa[1] c_sa[2]";
  testing::Spit(
      dir.File("atoms.dump"),
      Snapshot("ATOMS", 0, Box(), cols, {{7, 0.5, 1, 1, -2.0, -4.0}, {9, 1, 4, 4, 1, -3}}));
  DemImportOptions o;
  o.atoms_path = dir.File("atoms.dump");
  o.atom_columns = {{"sxx", "c_sa[1]"}, {"syy", "c_sa[2]"}};
  o.pressure_scale = 10.0;
  const std::string out = dir.File("out");
  std::filesystem::create_directory(out);
  const DemImportSummary s = ImportDem(o, out);
  EXPECT_EQ(s.positions, "xu yu");
  const Table tracks = Numeric(out + "/tracks.csv");
  EXPECT_CLOSE(tracks.Column("pressure")[0], 6.0 / (2 * kPi * 0.25) * 10.0);
  EXPECT_CLOSE(tracks.Column("pressure")[1], 2.0 / (2 * kPi) * 10.0);
  EXPECT_TRUE(std::isnan(tracks.Column("theta")[0]));  // no rotation column
}

TEST(DemImport, DirectionsReversalsAndTheAccumulatedStrain) {
  testing::TempDir dir;
  std::string atoms;
  const double strains[] = {0.0, 0.01, 0.02, 0.01, 0.0, 0.01};
  for (int k = 0; k < 6; ++k) {
    atoms += Snapshot("ATOMS", 10 * k, Strained(strains[k]), "id radius x y",
                      {{1, 1, 5, 5}, {2, 1, 7, 5}});
  }
  testing::Spit(dir.File("atoms.dump"), atoms);
  DemImportOptions o;
  o.atoms_path = dir.File("atoms.dump");
  const std::string out = dir.File("out");
  std::filesystem::create_directory(out);
  ImportDem(o, out);
  const Table steps = Numeric(out + "/steps.csv");
  EXPECT_EQ(steps.Column("direction"), (std::vector<double>{1, 1, 1, -1, -1, 1}));
  EXPECT_EQ(steps.Column("reversal"), (std::vector<double>{0, 0, 0, 1, 0, 1}));
  const auto& acc = steps.Column("strain_accumulated");
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(acc[k], 0.01 * k, 1e-12) << k;
  const Table energy = Numeric(out + "/energy.csv");
  EXPECT_EQ(energy.Column("reversal"), steps.Column("reversal"));
  EXPECT_TRUE(std::isnan(energy.Column("energy")[0]));  // no pressure without stress or contacts
}

TEST(DemImport, UnwrapsByContinuityWithoutImageFlags) {
  testing::TempDir dir;
  // One grain crossing x = 10 each step by +0.6 in a fixed periodic box.
  std::string atoms;
  for (int k = 0; k < 4; ++k) {
    double x = 9.0 + 0.6 * k;
    x -= 10.0 * std::floor(x / 10.0);
    atoms += Snapshot("ATOMS", k, Box(), "id radius x y", {{1, 1, x, 5}, {2, 1, 2, 2}});
  }
  testing::Spit(dir.File("atoms.dump"), atoms);
  DemImportOptions o;
  o.atoms_path = dir.File("atoms.dump");
  const std::string out = dir.File("out");
  std::filesystem::create_directory(out);
  EXPECT_EQ(ImportDem(o, out).positions, "x y unwrapped by continuity across periodic boundaries");
  const Table tracks = Numeric(out + "/tracks.csv");
  for (int k = 1; k < 4; ++k) EXPECT_NEAR(tracks.Column("dx")[2 * k], 0.6, 1e-9) << k;
  EXPECT_CLOSE(tracks.Column("x_mm")[6], 10.8);
}

TEST(DemImport, IntegratesOmegaWithTheTrapezoidRule) {
  testing::TempDir dir;
  // omega(t) = 0.3 + 2 t is linear, so the trapezoid rule is exact: theta = 0.3 t + t^2. The
  // times come from ITEM: TIME in one file and from --timestep in the other.
  std::string with_time, without;
  for (int k = 0; k < 5; ++k) {
    const double t = 0.25 * k;
    const Rows rows = {{1, 1, 5, 5, 0.3 + 2 * t}};
    with_time += Snapshot("ATOMS", 1000 * k, Box(), "id radius x y omegaz", rows, Num(t));
    without += Snapshot("ATOMS", 1000 * k, Box(), "id radius x y omegaz", rows);
  }
  testing::Spit(dir.File("a.dump"), with_time);
  testing::Spit(dir.File("b.dump"), without);
  for (const char* name : {"a.dump", "b.dump"}) {
    DemImportOptions o;
    o.atoms_path = dir.File(name);
    if (std::string(name) == "b.dump") o.timestep = 0.25 / 1000;
    const std::string out = dir.File(std::string("out_") + name);
    std::filesystem::create_directory(out);
    EXPECT_EQ(ImportDem(o, out).rotation, "omegaz integrated (trapezoid between snapshots)");
    const Table tracks = Numeric(out + "/tracks.csv");
    double theta = 0.0;
    for (int k = 1; k < 5; ++k) {
      const double t0 = 0.25 * (k - 1), t1 = 0.25 * k;
      const double expected = (0.3 * t1 + t1 * t1) - (0.3 * t0 + t0 * t0);
      EXPECT_NEAR(tracks.Column("dtheta_signed")[k], expected, 1e-12) << name << " " << k;
      theta += expected;
    }
    EXPECT_CLOSE(theta, 0.3 + 1.0);
  }
  // Without a time, integrating is refused by name.
  DemImportOptions o;
  o.atoms_path = dir.File("b.dump");
  const std::string out = dir.File("out_c");
  std::filesystem::create_directory(out);
  try {
    ImportDem(o, out);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--timestep"), std::string::npos) << e.what();
  }
}

TEST(DemImport, WallAtomsByTypeAreWallContacts) {
  testing::TempDir dir;
  // Grain 1 at x = 1.5 touches the wall atom 5 (type 3) at x = 0.2 near the x_left edge, and
  // grain 2 near the top (small y) touches wall atom 6. Force vectors on a in fnx fny form.
  const std::string cols = "id type radius x y";
  testing::Spit(
      dir.File("atoms.dump"),
      Snapshot(
          "ATOMS", 0, Box(), cols,
          {{1, 1, 1.0, 1.5, 5}, {2, 1, 1.0, 5, 1.6}, {5, 3, 0.4, 0.2, 5}, {6, 3, 0.4, 5, 0.3}}));
  // Row 1: a = wall atom 5, the force on it points away from grain 1 (-x): compressive 4.
  testing::Spit(dir.File("contacts.dump"), Snapshot("ENTRIES", 0, Box(), "a b fnx fny",
                                                    {{5, 1, -4, 0}, {2, 6, 0, 2.5}, {5, 6, 0, 0}}));
  DemImportOptions o;
  o.atoms_path = dir.File("atoms.dump");
  o.contacts_path = dir.File("contacts.dump");
  o.wall_types = {3};
  const std::string out = dir.File("out");
  std::filesystem::create_directory(out);
  const DemImportSummary s = ImportDem(o, out);
  EXPECT_EQ(s.grains, 2);
  EXPECT_EQ(s.wall_atoms, 2);
  const Table c = Numeric(out + "/contacts.csv");
  ASSERT_EQ(c.rows(), 2u);
  EXPECT_EQ(c.Column("grain_a"), (std::vector<double>{1, 2}));
  EXPECT_EQ(c.Column("grain_b"), (std::vector<double>{-1, -1}));
  EXPECT_EQ(c.Column("normal_N"), (std::vector<double>{4, 2.5}));
  EXPECT_EQ(testing::Slurp(out + "/contacts.csv").find("x_left") != std::string::npos, true);
  EXPECT_EQ(testing::Slurp(out + "/contacts.csv").find("y_top") != std::string::npos, true);
  const Table steps = Numeric(out + "/steps.csv");
  EXPECT_EQ(steps.Column("wall_contacts")[0], 2);
  EXPECT_EQ(steps.Column("grains")[0], 2);
}

TEST(DemDump, ReadsGzipCrlfTriclinicAndTime) {
  testing::TempDir dir;
  const std::string text =
      "ITEM: TIMESTEP\r\n5\r\nITEM: TIME\r\n0.5\r\nITEM: NUMBER OF ATOMS\r\n1\r\n"
      "ITEM: BOX BOUNDS xy xz yz pp pp pp\r\n-1 11 0.5\r\n0 10 0\r\n-0.5 0.5 0\r\n"
      "ITEM: ATOMS id x y\r\n1 2.5 +3e-1\r\n\r\n";
  const std::string gz = dir.File("a.dump.gz");
  gzFile f = gzopen(gz.c_str(), "wb");
  gzwrite(f, text.data(), static_cast<unsigned>(text.size()));
  gzclose(f);
  DumpReader reader(gz);
  DumpSnapshot s;
  ASSERT_TRUE(reader.Next("ATOMS", &s));
  EXPECT_EQ(s.timestep, 5);
  EXPECT_EQ(s.time, 0.5);
  EXPECT_TRUE(s.box.triclinic);
  EXPECT_DOUBLE_EQ(s.box.xy, 0.5);
  EXPECT_DOUBLE_EQ(s.box.Lx(), 11.5);  // the bounding box -1..11 less the tilt 0.5
  EXPECT_DOUBLE_EQ(s.box.Ly(), 10.0);
  EXPECT_DOUBLE_EQ(s.box.CentreX(), -1 + 11.5 / 2 + 0.25);
  EXPECT_EQ(s.columns, (std::vector<std::string>{"id", "x", "y"}));
  EXPECT_DOUBLE_EQ(s.At(0, 2), 0.3);
  EXPECT_FALSE(reader.Next("ATOMS", &s));
}

// Every malformed input: the message names the file, the snapshot and the line, and the output
// folder stays empty.
struct BadCase {
  const char* name;
  std::string atoms, contacts;
  std::vector<std::string> expected;  // substrings of the message
};

void PrintTo(const BadCase& c, std::ostream* os) { *os << c.name; }

std::vector<BadCase> BadCases() {
  const std::string good = ThreeGrains().atoms;
  const std::string good_c = ThreeGrains().contacts;
  const std::string one = Snapshot("ATOMS", 0, Box(), kAtomColumns, {{1, 1, 1, 2, 5, 0, 0, 0}});
  std::vector<BadCase> cases;
  cases.push_back({"truncated_in_a_row",
                   good.substr(0, good.size() - 30),
                   "",
                   {"atoms.dump", "snapshot 1", "line 24", "row 3 of 3", "truncated"}});
  const std::string without_last = good.substr(0, good.rfind('\n', good.size() - 2) + 1);
  cases.push_back({"truncated_at_a_row",
                   without_last,
                   "",
                   {"atoms.dump", "snapshot 1", "after 2 of 3 rows", "truncated"}});
  cases.push_back({"missing_column",
                   Snapshot("ATOMS", 0, Box(), "id type radius x y", {{1, 1, 1, 2, 5}}),
                   "",
                   {"atoms.dump", "snapshot 0", "line 1", "d_theta", "theta"}});
  cases.push_back(
      {"count_changes", good + one, "", {"atoms.dump", "snapshot 2", "1 atoms, snapshot 0 had 3"}});
  cases.push_back({"duplicate_id",
                   Snapshot("ATOMS", 0, Box(), kAtomColumns,
                            {{4, 1, 1, 2, 5, 0, 0, 0}, {4, 1, 1, 6, 5, 0, 0, 0}}),
                   "",
                   {"atoms.dump", "snapshot 0", "atom id 4 twice", "lines 10 and 11"}});
  Box flipped;
  flipped.xhi = -1;
  cases.push_back({"flipped_box",
                   one + Snapshot("ATOMS", 5, flipped, kAtomColumns, {{1, 1, 1, 2, 5, 0, 0, 0}}),
                   "",
                   {"atoms.dump", "snapshot 1", "line 16", "hi < lo"}});
  std::string text = good;
  text.replace(text.find("3.9"), 3, "abc");
  cases.push_back({"text_in_number", text, "", {"atoms.dump", "snapshot 0", "line 10", "'abc'"}});
  cases.push_back({"too_few_fields",
                   Snapshot("ATOMS", 0, Box(), kAtomColumns, {{1, 1, 1, 2, 5, 0, 0}}),
                   "",
                   {"atoms.dump", "line 10", "7 fields", "8"}});
  cases.push_back({"not_a_dump", "hello\n", "", {"atoms.dump", "line 1", "ITEM: TIMESTEP"}});
  cases.push_back({"empty", "", "", {"atoms.dump", "no snapshot"}});
  cases.push_back({"local_as_atoms", good_c, "", {"atoms.dump", "dump local"}});
  cases.push_back({"timestep_repeats", one + one, "", {"atoms.dump", "snapshot 1", "timestep"}});
  std::string c_unknown = good_c;
  c_unknown.replace(c_unknown.find("\n3 1 "), 5, "\n33 1 ");
  cases.push_back({"unknown_contact_atom",
                   good,
                   c_unknown,
                   {"contacts.dump", "snapshot 0", "line 11", "atom id 33"}});
  cases.push_back({"contacts_short",
                   good,
                   good_c.substr(0, good_c.find("ITEM: TIMESTEP", 10)),
                   {"contacts.dump", "ends after 1 snapshots"}});
  std::string c_ts = good_c;
  c_ts.replace(c_ts.find("\n100\n"), 5, "\n101\n");
  cases.push_back({"timestep_mismatch",
                   good,
                   c_ts,
                   {"contacts.dump", "snapshot 1", "timestep 101", "timestep 100"}});
  return cases;
}

class DemImportBadInput : public ::testing::TestWithParam<BadCase> {};

TEST_P(DemImportBadInput, NamesFileSnapshotAndLineAndWritesNothing) {
  const BadCase& c = GetParam();
  testing::TempDir dir;
  testing::Spit(dir.File("atoms.dump"), c.atoms);
  testing::Spit(dir.File("contacts.dump"),
                c.contacts.empty() ? ThreeGrains().contacts : c.contacts);
  DemImportOptions o = Options(dir, !c.contacts.empty());
  const std::string out = dir.File("out");
  std::filesystem::create_directory(out);
  try {
    ImportDem(o, out);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    for (const std::string& s : c.expected) {
      EXPECT_NE(std::string(e.what()).find(s), std::string::npos)
          << "'" << s << "' not in: " << e.what();
    }
  }
  EXPECT_TRUE(std::filesystem::is_empty(out)) << "something was written";
}

INSTANTIATE_TEST_SUITE_P(Cases,
                         DemImportBadInput,
                         ::testing::ValuesIn(BadCases()),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(DemImport, ColumnFlagsAreParsedStrictly) {
  EXPECT_EQ(ParseDemColumns("sxx=c_sa[1],theta=d_theta", "--atom-columns", DemAtomKeys()).at("sxx"),
            "c_sa[1]");
  for (const char* bad : {"sxx", "=c", "sxx=", "foo=bar", "sxx=a,sxx=b"}) {
    EXPECT_THROW(ParseDemColumns(bad, "--atom-columns", DemAtomKeys()), std::invalid_argument)
        << bad;
  }
  DemImportOptions o;
  o.atoms_path = "a";
  o.length_scale_mm = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace fringe

namespace fringe {
namespace {

// Found by running hand-made inputs through fuzz_dem_dump (fuzz/regressions.md): the header's
// row count sized the values before a row was read, so 2^40 rows asked for 16 TiB, and
// 2^62 + 1 rows of 4 columns wrapped to a 4-value buffer that the next rows overran.
TEST(DemDump, RowCountBeyondTheFileIsATruncatedSnapshot) {
  testing::TempDir dir;
  const std::string header = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n";
  const std::string box = "ITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n";
  const struct {
    std::string count, rows, expected;
  } cases[] = {
      {"1099511627776", "ITEM: ATOMS id x\n1 0\n",
       "row count 1099511627776: more than 10000000, the bound on a snapshot (kMaxDumpRows)"},
      {"4611686018427387905", "ITEM: ATOMS id x y z\n1 0 0 0\n2 0 0 0\n3 0 0 0\n",
       "row count 4611686018427387905: more than 10000000"},
      {"20", "ITEM: ATOMS id x\n1 0\n2 0\n", "file ends after 2 of 20 rows"},
  };
  for (const auto& c : cases) {
    const std::string path = dir.File("huge.dump");
    testing::Spit(path, header + c.count + "\n" + box + c.rows);
    DumpReader reader(path);
    DumpSnapshot s;
    try {
      reader.Next("ATOMS", &s);
      ADD_FAILURE() << c.count << " rows: accepted";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(c.expected), std::string::npos) << e.what();
    }
  }
}

// The reader's numbers are bit for bit strtod's, in every form LAMMPS writes (%g, %.15g,
// %.17g, integers, exponents of any size).
TEST(DemDump, NumbersReadBackAsStrtodReadsThem) {
  testing::TempDir dir;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> mantissa(-10.0, 10.0);
  std::uniform_int_distribution<int> exponent(-30, 30);
  const char* formats[] = {"%g", "%.15g", "%.17g", "%.6e", "%.0f", "%.3f"};
  std::string text =
      "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n6000\nITEM: BOX BOUNDS pp pp pp\n"
      "0 1\n0 1\n0 1\nITEM: ATOMS a\n";
  std::vector<double> expected;
  for (int i = 0; i < 6000; ++i) {
    const double v = mantissa(rng) * std::pow(10.0, exponent(rng));
    char buf[64];
    std::snprintf(buf, sizeof(buf), formats[i % 6], v);
    text += std::string(buf) + "\n";
    expected.push_back(std::strtod(buf, nullptr));
  }
  testing::Spit(dir.File("n.dump"), text);
  DumpReader reader(dir.File("n.dump"));
  DumpSnapshot s;
  ASSERT_TRUE(reader.Next("ATOMS", &s));
  for (size_t i = 0; i < expected.size(); ++i) {
    ASSERT_EQ(std::memcmp(&s.values[i], &expected[i], sizeof(double)), 0)
        << "row " << i << ": " << s.values[i] << " vs " << expected[i];
  }
}

}  // namespace
}  // namespace fringe

namespace fringe {
namespace {

// Mesh walls (LIGGGHTS compute wall/gran/local): the grain and the force on it; the side from
// the force's direction, the tangential component along the grain's (-sin a, cos a).
TEST(DemImport, MeshWallContactsFromTheirForces) {
  testing::TempDir dir;
  const std::string atoms = Snapshot("ATOMS", 0, Box(), "id radius x y",
                                     {{1, 1.0, 1.05, 5}, {2, 1.0, 5, 8.9}, {3, 1.0, 5, 5}});
  // Grain 1 pushed +x by the left wall (3 N) with a tangential force -y (on its rim at angle pi,
  // (-sin, cos) = (0, -1): +2); grain 2 pushed -y by the bottom wall; a row with no force.
  const std::string walls = Snapshot("ENTRIES", 0, Box(), "c_w[3] c_w[10] c_w[11] c_w[13] c_w[14]",
                                     {{1, 3, 0, 0, -2}, {2, 0, -1.5, 0.5, 0}, {3, 0, 0, 0, 0}});
  testing::Spit(dir.File("atoms.dump"), atoms);
  testing::Spit(dir.File("walls.dump"), walls);
  DemImportOptions o;
  o.atoms_path = dir.File("atoms.dump");
  o.wall_contacts_path = dir.File("walls.dump");
  o.wall_columns = {{"atom", "c_w[3]"},
                    {"fnx", "c_w[10]"},
                    {"fny", "c_w[11]"},
                    {"ftx", "c_w[13]"},
                    {"fty", "c_w[14]"}};
  const std::string out = dir.File("out");
  std::filesystem::create_directory(out);
  const DemImportSummary s = ImportDem(o, out);
  EXPECT_EQ(s.wall_contacts, 2);
  EXPECT_EQ(s.contact_rows_open, 1);
  const Table c = Numeric(out + "/contacts.csv");
  ASSERT_EQ(c.rows(), 2u);
  EXPECT_EQ(c.Column("grain_a"), (std::vector<double>{1, 2}));
  EXPECT_EQ(c.Column("normal_N"), (std::vector<double>{3, 1.5}));
  EXPECT_CLOSE(c.Column("tangential_N")[0], 2.0);
  // Grain 2's rim angle is +pi/2 (the wall below in image rows): (-sin, cos) = (-1, 0): -0.5.
  EXPECT_CLOSE(c.Column("tangential_N")[1], -0.5);
  const std::string text = testing::Slurp(out + "/contacts.csv");
  EXPECT_NE(text.find(",1,-1,x_left,"), std::string::npos) << text;
  EXPECT_NE(text.find(",2,-1,y_bottom,"), std::string::npos) << text;
  // Love-Weber pressure with the wall's load: 3 N at l = R (no overlap column).
  EXPECT_CLOSE(Numeric(out + "/tracks.csv").Column("pressure")[0], 3.0 / (2 * kPi));
}

}  // namespace
}  // namespace fringe
