// The numeric CSV tables (util/numeric_table): header-driven columns, empty = missing, and every
// bad field an error naming the file, the line and the column.
#include "util/numeric_table.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

std::string ErrorOf(const std::string& text, const std::vector<std::string>& wanted = {}) {
  try {
    ParseCsv(text, "t.csv", wanted);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(Table, ReadsColumnsByHeaderWithMissingValues) {
  const Table t = ParseCsv("a,b , c\n1,2.5,\n-3e2,, 7\r\n\n", "t.csv");
  ASSERT_EQ(t.rows(), 2u);
  ASSERT_EQ(t.names(), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_EQ(t.Column("a")[0], 1.0);
  EXPECT_EQ(t.Column("a")[1], -300.0);
  EXPECT_EQ(t.Column("b")[0], 2.5);
  EXPECT_TRUE(std::isnan(t.Column("b")[1]));
  EXPECT_TRUE(std::isnan(t.Column("c")[0]));
  EXPECT_EQ(t.Column("c")[1], 7.0);
  EXPECT_TRUE(t.HasValues("c"));
  EXPECT_FALSE(t.Has("d"));
  EXPECT_FALSE(t.HasValues("d"));
}

TEST(Table, KeepsOnlyWantedColumns) {
  const Table t = ParseCsv("a,b,c\n1,2,3\n", "t.csv", {"c", "a", "zz"});
  EXPECT_EQ(t.names(), (std::vector<std::string>{"a", "c"}));
  EXPECT_EQ(t.Column("c")[0], 3.0);
  // Fields of unwanted columns are not parsed, so garbage there passes.
  EXPECT_NO_THROW(ParseCsv("a,b\n1,xyz\n", "t.csv", {"a"}));
}

TEST(Table, BadFieldsNameFileLineAndColumn) {
  for (const char* bad : {"abc", "nan", "NaN", "inf", "-inf", "1.5x", "1e999", "--1"}) {
    const std::string e = ErrorOf(std::string("step,dtheta\n0,0.1\n1,") + bad + "\n");
    EXPECT_NE(e.find("t.csv: line 3 (data row 2), column 'dtheta'"), std::string::npos)
        << bad << ": " << e;
    EXPECT_NE(e.find("not a finite number"), std::string::npos) << e;
  }
}

TEST(Table, StructuralErrors) {
  EXPECT_NE(ErrorOf("").find("no header"), std::string::npos);
  EXPECT_NE(ErrorOf("a,,b\n").find("empty name"), std::string::npos);
  EXPECT_NE(ErrorOf("a,a\n").find("'a' appears twice"), std::string::npos);
  EXPECT_NE(ErrorOf("a,b\n1,2,3\n").find("line 2 has more than 2"), std::string::npos);
  EXPECT_NE(ErrorOf("a,b\n1\n").find("line 2 has 1 fields, the header has 2"), std::string::npos);
}

TEST(Table, ReadsAByteOrderMarkAndRefusesQuotes) {
  const Table t = ParseCsv("\xEF\xBB\xBFstep,x\r\n0,1\r\n", "t.csv");
  EXPECT_EQ(t.names(), (std::vector<std::string>{"step", "x"}));
  EXPECT_EQ(t.Column("x")[0], 1.0);
  EXPECT_NE(ErrorOf("\"step\",x\n0,1\n").find("t.csv: line 1: a quoted field"), std::string::npos);
  EXPECT_NE(ErrorOf("step,x\n0,\"1\"\n").find("t.csv: line 2: a quoted field"), std::string::npos);
}

TEST(Table, CompleteNamesTheFirstEmptyRowAndMissingColumnsAreListed) {
  const Table t = ParseCsv("a,b\n1,2\n3,\n", "t.csv");
  try {
    t.Complete("b");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("line 3 (data row 2), column 'b'"), std::string::npos);
  }
  try {
    t.Column("zz");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no column 'zz' (columns: a, b)"), std::string::npos);
  }
}

TEST(Table, FileRoundTripAndMissingFile) {
  testing::TempDir tmp;
  Table t("mem");
  t.AddColumn("x", {1.0, 0.1234567891234, std::nan("")});
  t.AddColumn("y", {-2.0, 3.0, 4.0});
  testing::Spit(tmp.File("t.csv"), TableToCsv(t));
  const Table back = ReadCsv(tmp.File("t.csv"));
  ASSERT_EQ(back.rows(), 3u);
  EXPECT_EQ(back.Column("x")[1], 0.1234567891);  // %.10g
  EXPECT_TRUE(std::isnan(back.Column("x")[2]));
  EXPECT_EQ(back.Column("y")[0], -2.0);
  try {
    ReadCsv(tmp.File("absent.csv"));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("absent.csv: file does not exist"), std::string::npos);
  }
  EXPECT_THROW(t.AddColumn("z", {1.0}), std::invalid_argument);
}

}  // namespace
}  // namespace fringe
