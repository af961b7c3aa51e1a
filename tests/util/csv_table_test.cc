// The text CSV tables (util/csv_table) and the dialect they share with the numeric tables
// (util/csv_dialect.h): the same file is read the same way, and refused with the same words, by
// both readers.
#include "util/csv_table.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "util/csv_dialect.h"
#include "util/numeric_table.h"

namespace fringe {
namespace {

std::string CsvTableError(const std::string& text) {
  try {
    CsvTable::Parse(text, "t.csv");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

std::string TableError(const std::string& text) {
  try {
    ParseCsv(text, "t.csv");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(CsvTable, ReadsFieldsTrimmedWithCommentsCrlfAndAByteOrderMark) {
  const CsvTable t =
      CsvTable::Parse("\xEF\xBB\xBFstep, x\r\n# a comment\n\n1, 2.5 \r\n2,\n", "t.csv");
  ASSERT_EQ(t.header(), (std::vector<std::string>{"step", "x"}));
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.Field(0, 1), "2.5");
  EXPECT_EQ(t.Number(0, 1), 2.5);
  EXPECT_FALSE(t.OptionalNumber(1, 1).has_value());
  // Line numbers count the comment and blank lines, so a message points at the file's line.
  EXPECT_EQ(t.Where(1), "t.csv: line 5");
}

TEST(CsvTable, NumbersAreFiniteOrRefusedNamingLineAndColumn) {
  const CsvTable t = CsvTable::Parse("a,b\nnan,1e999\nx,\n", "t.csv");
  auto error = [&](size_t row, int column) {
    try {
      t.Number(row, column);
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error(0, 0), "t.csv: line 2, column 'a' = 'nan': must be finite");
  EXPECT_EQ(error(0, 1), "t.csv: line 2, column 'b' = '1e999': must be finite");
  EXPECT_EQ(error(1, 0), "t.csv: line 3, column 'a' = 'x': not a number");
  EXPECT_EQ(error(1, 1), "t.csv: line 3, column 'b' = '': missing value");
  EXPECT_THROW(t.RequiredColumn("c"), std::runtime_error);
}

TEST(CsvTable, StructuralErrors) {
  EXPECT_EQ(CsvTableError(""), "t.csv: empty table (no header line)");
  EXPECT_EQ(CsvTableError("a,,b\n"), "t.csv: line 1: header column 2 has no name");
  EXPECT_EQ(CsvTableError("a,a\n"), "t.csv: line 1: header names column 'a' twice");
  EXPECT_EQ(CsvTableError("a,b\n1\n"), "t.csv: line 2: 1 fields, the header has 2");
}

// One dialect: a quote is refused with the same message by both readers, a byte-order mark is
// read by both, and both split the same line into the same fields.
TEST(CsvDialect, BothReadersShareIt) {
  const std::string quoted = "a,b\n1,\"2\"\n";
  EXPECT_EQ(CsvTableError(quoted), "t.csv: " + QuotedFieldError(2));
  EXPECT_EQ(TableError(quoted), "t.csv: " + QuotedFieldError(2));

  const std::string bom =
      "\xEF\xBB\xBF"
      "a,b\n1,2\n";
  EXPECT_EQ(CsvTable::Parse(bom, "t.csv").header()[0], "a");
  EXPECT_EQ(ParseCsv(bom, "t.csv").names()[0], "a");

  std::vector<std::string> fields;
  ForEachCsvField(",x, y ,", [&](std::string_view f) { fields.emplace_back(f); });
  EXPECT_EQ(fields, (std::vector<std::string>{"", "x", " y ", ""}));
  EXPECT_EQ(StripUtf8Bom("\xEF\xBB\xBF"), "");
  EXPECT_EQ(StripUtf8Bom("\xEF\xBB"), "\xEF\xBB");
}

}  // namespace
}  // namespace fringe
