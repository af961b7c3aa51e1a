// Plain CSV tables: one header line, comma-separated fields without quoting (a quote is an error
// naming the line), an empty field is a missing value; a UTF-8 byte-order mark and CRLF line ends
// are read. Every error names the file, the line and the column, so a user can fix the row.
#ifndef FRINGE_UTIL_CSV_TABLE_H_
#define FRINGE_UTIL_CSV_TABLE_H_

#include <optional>
#include <string>
#include <vector>

namespace fringe {

class CsvTable {
 public:
  // Parses `text`; `source` names it in errors. Throws std::runtime_error on an empty text, a
  // duplicate or empty header name, or a row whose field count differs from the header's.
  // Blank lines and lines starting with '#' are skipped; "\r\n" line ends are accepted.
  static CsvTable Parse(const std::string& text, const std::string& source);
  // Errors name the path; a file above 256 MiB (these are small tables) is refused unread.
  static CsvTable Load(const std::string& path);

  const std::vector<std::string>& header() const { return header_; }
  size_t rows() const { return rows_.size(); }
  const std::string& source() const { return source_; }

  // Index of a column, or -1.
  int Column(const std::string& name) const;
  // Index of a column that must exist (throws naming the file and the columns it has).
  int RequiredColumn(const std::string& name) const;

  const std::string& Field(size_t row, int column) const { return rows_[row][column]; }
  // The field as a finite number; empty, NaN, Inf or not a number throws
  // "<source>: line L, column 'name' = 'text': <what>".
  double Number(size_t row, int column) const;
  // Empty: std::nullopt; otherwise as Number.
  std::optional<double> OptionalNumber(size_t row, int column) const;
  // "<source>: line L" for messages about a row.
  std::string Where(size_t row) const;
  [[noreturn]] void Fail(size_t row, int column, const std::string& what) const;

 private:
  std::string source_;
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> rows_;
  std::vector<int> lines_;  // 1-based line number of each row
};

}  // namespace fringe

#endif  // FRINGE_UTIL_CSV_TABLE_H_
