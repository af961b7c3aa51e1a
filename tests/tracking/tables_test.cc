// The table contract with the avalanche reader: exact header names and order, empty fields for
// missing values, one field per header column on every row, %.10g numbers, and files that appear
// only when complete.
#include "tracking/tables.h"

#include <gtest/gtest.h>

#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <sstream>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, ',')) out.push_back(field);
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) out.push_back(line);
  return out;
}

TEST(Tables, HeadersFollowTheContract) {
  const std::string tracks =
      "step,grain_id,x,y,radius,x_mm,y_mm,theta,g2,g2_sum,g4,pressure,energy,dx,dy,dx_affine,"
      "dy_affine,dx_na,dy_na,dna_mm,dtheta,dtheta_signed,dg2,dg2_sum,dg4,dpressure,denergy,edge,"
      "bridged";
  EXPECT_EQ(TracksCsvHeader().rfind(tracks + ",", 0), 0u) << TracksCsvHeader();
  EXPECT_EQ(ContactsCsvHeader().rfind("step,grain_a,grain_b,wall,confirmed", 0), 0u);
  EXPECT_EQ(
      StepsCsvHeader().rfind("step,strain,strain_accumulated,direction,reversal,z,matched,new,lost,"
                             "max_residual_px",
                             0),
      0u);
  EXPECT_NE(StepsCsvHeader().find(",affine_source,"), std::string::npos);
}

TEST(Tables, RowsHaveEveryFieldAndEmptyForMissing) {
  TrackRow first;
  first.step = 3;
  first.grain_id = 17;
  first.grain.x_px = 1234.56789012345;
  first.grain.y_px = 10.0;
  first.grain.radius_px = 60.0;
  TrackRow later = first;
  later.has_previous = true;
  later.dx_px = 4.0;
  later.dy_px = -5.0;
  later.dx_affine_px = 1.0;
  later.dy_affine_px = -1.0;
  later.grain.theta_rad = 0.5;
  later.grain.g2 = 0.002;
  later.dtheta = 0.1;
  later.dtheta_signed = -0.1;
  later.bridged = true;
  later.grain.edge = true;
  std::string csv = TracksCsvHeader();
  AppendTracksCsv({first, later}, 10.0, &csv);
  const std::vector<std::string> lines = Lines(csv);
  ASSERT_EQ(lines.size(), 3u);
  const std::vector<std::string> header = Split(lines[0]);
  auto column = [&](const std::string& name) {
    return static_cast<size_t>(std::find(header.begin(), header.end(), name) - header.begin());
  };
  const std::vector<std::string> a = Split(lines[1]), b = Split(lines[2]);
  ASSERT_EQ(a.size(), header.size());
  ASSERT_EQ(b.size(), header.size());
  EXPECT_EQ(a[column("x")], "1234.56789");  // %.10g
  EXPECT_EQ(a[column("x_mm")], "123.456789");
  EXPECT_EQ(a[column("theta")], "");
  EXPECT_EQ(a[column("dx")], "");
  EXPECT_EQ(a[column("dna_mm")], "");
  EXPECT_EQ(a[column("edge")], "0");
  EXPECT_EQ(b[column("dx_na")], "3");
  EXPECT_EQ(b[column("dy_na")], "-4");
  EXPECT_EQ(b[column("dna_mm")], "0.5");  // |(3, -4)| px / 10 px/mm
  EXPECT_EQ(b[column("g4")], "4e-06");
  EXPECT_EQ(b[column("dtheta_signed")], "-0.1");
  EXPECT_EQ(b[column("bridged")], "1");
  EXPECT_EQ(b[column("edge")], "1");
}

TEST(Tables, ContactAndStepRows) {
  ContactRow pair{2, 3, 9, WallSide::kNone, true, -0.25, {}, {}, {}, {}};
  ContactRow wall{2, 4, -1, WallSide::kXRight, std::nullopt, 0.5, {}, {}, {}, {}};
  std::string csv = ContactsCsvHeader();
  AppendContactsCsv({pair, wall}, &csv);
  EXPECT_EQ(csv, ContactsCsvHeader() + "2,3,9,,1,-0.25,,,,\n2,4,-1,x_right,,0.5,,,,\n");
  StepRow s;
  s.step = 5;
  s.strain = -0.0025;
  s.strain_accumulated = 0.0125;
  s.direction = -1;
  s.reversal = true;
  s.affine_source = AffineSource::kWalls;
  std::string steps;
  AppendStepsCsv(s, &steps);
  const std::vector<std::string> f = Split(Lines(steps)[0]);
  EXPECT_EQ(f.size(), Split(Lines(StepsCsvHeader())[0]).size());
  EXPECT_EQ(f[0], "5");
  EXPECT_EQ(f[1], "-0.0025");
  EXPECT_EQ(f[3], "-1");
  EXPECT_EQ(f[4], "1");
  EXPECT_EQ(f[5], "");  // no Z
  EXPECT_EQ(f[9], "");  // no residual at a first step
}

TEST(Tables, FilesAppearOnlyOnCommit) {
  testing::TempDir tmp;
  {
    TrackTableFiles files(tmp.path());
    StepTables t;
    files.Write(t, 1.0);
    // Destroyed without Commit: nothing is left behind.
  }
  EXPECT_TRUE(std::filesystem::is_empty(tmp.path()));
  {
    TrackTableFiles files(tmp.path());
    StepTables t;
    t.step.step = 0;
    files.Write(t, 1.0);
    files.Commit();
  }
  EXPECT_EQ(testing::Slurp(tmp.File("tracks.csv")), TracksCsvHeader());
  EXPECT_EQ(Lines(testing::Slurp(tmp.File("steps.csv"))).size(), 2u);
  EXPECT_THROW(TrackTableFiles(tmp.File("missing")), std::runtime_error);
}

}  // namespace
}  // namespace fringe

namespace fringe {
namespace {

std::string Reference(double v) {
  char buf[40];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::general, 10);
  return std::string(buf, r.ptr);
}

std::string Fast(double v) {
  std::string s;
  AppendNumber(v, &s);
  return s;
}

// AppendNumber is to_chars(general, 10) byte for byte: random bit patterns (every exponent),
// short decimals, integers, powers of ten, carries (9.9999999995) and exact ties at the 11th
// digit.
TEST(Tables, FastNumberIsToCharsGeneral10ByteForByte) {
  std::mt19937_64 rng(11);
  std::vector<double> values = {0.0,
                                -0.0,
                                1.0,
                                -1.0,
                                0.5,
                                2.5,
                                1e-5,
                                1e-4,
                                9.9999999995,
                                9.99999999949,
                                99999999995.0,
                                1234567890.0,
                                12345678905.0,
                                12345678915.0,
                                0.00012345678905,
                                1e10,
                                1e9,
                                123456789.5,
                                4.35e-5,
                                1e300,
                                5e-324,
                                1.7976931348623157e308};
  for (int i = 0; i < 500000; ++i) {
    const uint64_t bits = rng();
    double v = 0.0;
    std::memcpy(&v, &bits, sizeof(v));
    if (std::isfinite(v)) values.push_back(v);
  }
  std::uniform_int_distribution<long long> mantissa(-99999999999LL, 99999999999LL);
  std::uniform_int_distribution<int> exponent(-20, 20);
  for (int i = 0; i < 300000; ++i) {
    values.push_back(static_cast<double>(mantissa(rng)) * std::pow(10.0, exponent(rng)));
  }
  for (int e = -30; e <= 30; ++e) {
    values.push_back(std::pow(10.0, e));
    values.push_back(-3 * std::pow(10.0, e));
  }
  for (int k = 0; k < 10000; ++k) values.push_back(0.0025 * k);
  // Log-uniform magnitudes over the fast path's range, and values next to a tie at the 10th
  // digit ((m + 1/2) x 10^k rounded to a double), which the fast path hands to the exact one.
  std::uniform_real_distribution<double> log_magnitude(-17.0, 36.0);
  std::uniform_int_distribution<long long> ten_digits(1000000000LL, 9999999999LL);
  for (int i = 0; i < 300000; ++i) {
    values.push_back((i % 2 ? -1 : 1) * std::pow(10.0, log_magnitude(rng)));
    const int k = exponent(rng);
    values.push_back((static_cast<double>(ten_digits(rng)) + 0.5) * std::pow(10.0, k));
  }
  for (double v : values) ASSERT_EQ(Fast(v), Reference(v)) << std::hexfloat << v;
}

}  // namespace
}  // namespace fringe
