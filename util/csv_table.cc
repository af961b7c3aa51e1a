#include "util/csv_table.h"

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <stdexcept>

#include "util/atomic_file.h"
#include "util/csv_dialect.h"

namespace fringe {
namespace {

// These tables are small (pairs, walls, contact lists); a bigger file is not one of them, and is
// refused before it is read.
constexpr std::uintmax_t kMaxCsvTableBytes = 256 << 20;

std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> fields;
  ForEachCsvField(line, [&](std::string_view f) {
    // Surrounding blanks are not data.
    const size_t a = f.find_first_not_of(" \t");
    const size_t b = f.find_last_not_of(" \t");
    fields.emplace_back(a == std::string_view::npos ? std::string_view() : f.substr(a, b - a + 1));
  });
  return fields;
}

}  // namespace

CsvTable CsvTable::Parse(const std::string& text, const std::string& source) {
  CsvTable t;
  t.source_ = source;
  size_t pos = text.size() - StripUtf8Bom(text).size();
  int line_number = 0;
  bool have_header = false;
  while (pos <= text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos || line[0] == '#') {
      if (end == text.size()) break;
      continue;
    }
    if (line.find('"') != std::string::npos) {
      throw std::runtime_error(source + ": " + QuotedFieldError(line_number));
    }
    std::vector<std::string> fields = SplitFields(line);
    if (!have_header) {
      std::set<std::string> seen;
      for (size_t c = 0; c < fields.size(); ++c) {
        if (fields[c].empty()) {
          throw std::runtime_error(source + ": line " + std::to_string(line_number) +
                                   ": header column " + std::to_string(c + 1) + " has no name");
        }
        if (!seen.insert(fields[c]).second) {
          throw std::runtime_error(source + ": line " + std::to_string(line_number) +
                                   ": header names column '" + fields[c] + "' twice");
        }
      }
      t.header_ = std::move(fields);
      have_header = true;
    } else {
      if (fields.size() != t.header_.size()) {
        throw std::runtime_error(source + ": line " + std::to_string(line_number) + ": " +
                                 std::to_string(fields.size()) + " fields, the header has " +
                                 std::to_string(t.header_.size()));
      }
      t.rows_.push_back(std::move(fields));
      t.lines_.push_back(line_number);
    }
    if (end == text.size()) break;
  }
  if (!have_header) throw std::runtime_error(source + ": empty table (no header line)");
  return t;
}

CsvTable CsvTable::Load(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_regular_file(path, ec)) {
    const std::uintmax_t bytes = std::filesystem::file_size(path, ec);
    if (!ec && bytes > kMaxCsvTableBytes) {
      throw std::runtime_error(path + ": " + std::to_string(bytes) + " bytes: larger than the " +
                               std::to_string(kMaxCsvTableBytes) + "-byte bound on this table");
    }
  }
  return Parse(ReadFileToString(path), path);
}

int CsvTable::Column(const std::string& name) const {
  for (size_t c = 0; c < header_.size(); ++c) {
    if (header_[c] == name) return static_cast<int>(c);
  }
  return -1;
}

int CsvTable::RequiredColumn(const std::string& name) const {
  const int c = Column(name);
  if (c < 0) {
    std::string have;
    for (const std::string& h : header_) have += (have.empty() ? "" : ",") + h;
    throw std::runtime_error(source_ + ": no column '" + name + "' (the header is: " + have + ")");
  }
  return c;
}

std::string CsvTable::Where(size_t row) const {
  return source_ + ": line " + std::to_string(lines_[row]);
}

void CsvTable::Fail(size_t row, int column, const std::string& what) const {
  throw std::runtime_error(Where(row) + ", column '" + header_[column] + "' = '" +
                           rows_[row][column] + "': " + what);
}

double CsvTable::Number(size_t row, int column) const {
  const std::string& f = rows_[row][column];
  if (f.empty()) Fail(row, column, "missing value");
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(f.c_str(), &end);
  if (end != f.c_str() + f.size()) Fail(row, column, "not a number");
  if (!std::isfinite(v)) Fail(row, column, "must be finite");
  if (errno == ERANGE && v != 0.0) Fail(row, column, "out of the range of a double");
  return v;
}

std::optional<double> CsvTable::OptionalNumber(size_t row, int column) const {
  if (rows_[row][column].empty()) return std::nullopt;
  return Number(row, column);
}

}  // namespace fringe
