// Plain numeric tables read from CSV: one header line naming the columns, comma-separated
// fields, no quoting (a quote is an error naming the line; a UTF-8 byte-order mark and CRLF line
// ends are read). An empty field is a missing value (stored as NaN); a field that is not a
// finite number (garbage, "nan", "inf") is an error naming the file, the line and the column.
// This is the avalanche library's only input format: tracking writes tracks.csv, contacts.csv
// and steps.csv in it, and a simulation or a force sensor can write the same columns.
#ifndef FRINGE_UTIL_NUMERIC_TABLE_H_
#define FRINGE_UTIL_NUMERIC_TABLE_H_

#include <cstddef>
#include <string>
#include <vector>

namespace fringe {

class Table {
 public:
  Table() = default;
  // `source` names the table in messages (normally its file path).
  explicit Table(std::string source) : source_(std::move(source)) {}

  const std::string& source() const { return source_; }
  size_t rows() const { return rows_; }
  const std::vector<std::string>& names() const { return names_; }
  bool Has(const std::string& name) const { return Index(name) >= 0; }

  // A column's values, NaN where the field was empty. Throws std::runtime_error
  // "<source>: no column 'name' (columns: a, b, ...)" when absent.
  const std::vector<double>& Column(const std::string& name) const;
  // The column, which must have a value in every row: throws naming the first empty row.
  const std::vector<double>& Complete(const std::string& name) const;
  // True when at least one row of the column has a value (false when the column is absent).
  bool HasValues(const std::string& name) const;

  // Appends a column (tests, in-memory tables). All columns must end up the same length;
  // throws std::invalid_argument if `values` differs from the existing row count or the name
  // is already used.
  void AddColumn(const std::string& name, std::vector<double> values);

  // "<source>: line L (data row R), column 'name'" for data row `row` (0-based); the header is
  // line 1, so data row 0 is line 2.
  std::string Where(size_t row, const std::string& column) const;

 private:
  int Index(const std::string& name) const;

  std::string source_;
  std::vector<std::string> names_;
  std::vector<std::vector<double>> columns_;
  size_t rows_ = 0;
};

// The most data rows a table may have by default. The avalanche analysis holds its tables in
// memory (8 bytes a value) and needs ~220 bytes a tracks row in all (13 columns; 252 MB for 10^6
// rows, measured); the default keeps `fringe avalanches` under 1 GB, and a run beyond it raises the
// bound (the avalanche config's "max_table_rows") where the machine has the memory.
constexpr size_t kMaxCsvRows = 3000000;

// Parses CSV text. `wanted` lists the columns to keep (those of them the header has); empty
// keeps every column. The header must have unique, non-empty names; every data line must have
// as many fields as the header; blank lines (a trailing newline) are ignored. Errors throw
// std::runtime_error naming `source`, the line and the column.
Table ParseCsv(const std::string& text,
               const std::string& source,
               const std::vector<std::string>& wanted = {},
               size_t max_rows = kMaxCsvRows);
// Reads a CSV file line by line (tables of millions of rows are not held as text); a file of
// more than a header and `max_rows` lines is refused before any row is parsed.
Table ReadCsv(const std::string& path,
              const std::vector<std::string>& wanted = {},
              size_t max_rows = kMaxCsvRows);

// The same table as CSV text: values with %.10g, NaN as an empty field.
std::string TableToCsv(const Table& table);

}  // namespace fringe

#endif  // FRINGE_UTIL_NUMERIC_TABLE_H_
