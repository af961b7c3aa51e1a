#include "util/numeric_table.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string_view>
#include <unordered_set>

#include "util/csv_dialect.h"

namespace fringe {
namespace {

constexpr double kMissing = std::numeric_limits<double>::quiet_NaN();

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

// "more than a header and N data rows, ...": the message of the row bound.
std::string RowBoundMessage(size_t max_rows) {
  return "more than a header and " + std::to_string(max_rows) + " data rows, the bound on a table" +
         (max_rows == kMaxCsvRows ? " (kMaxCsvRows; the avalanche config's \"max_table_rows\" "
                                    "raises it)"
                                  : " (\"max_table_rows\")");
}

// Builds a Table from lines, keeping the wanted columns.
class CsvBuilder {
 public:
  CsvBuilder(std::string source, const std::vector<std::string>& wanted, size_t max_rows)
      : source_(std::move(source)), wanted_(wanted.begin(), wanted.end()), max_rows_(max_rows) {}

  void AddLine(std::string_view line) {
    ++line_number_;
    if (line_number_ == 1) line = StripUtf8Bom(line);
    line = Trim(line);
    if (line.find('"') != std::string_view::npos) Fail(QuotedFieldError(line_number_));
    if (line_number_ == 1) {
      Header(line);
      return;
    }
    if (line.empty()) return;
    if (!have_header_) Fail("the header line is empty");
    if (rows_ >= max_rows_) Fail("line " + std::to_string(line_number_) + ": " + RowBound());
    size_t field = 0;
    ForEachCsvField(line, [&](std::string_view item) {
      if (field >= keep_.size()) {
        Fail("line " + std::to_string(line_number_) + " has more than " +
             std::to_string(keep_.size()) + " fields (the header's count)");
      }
      if (keep_[field] >= 0) {
        values_[keep_[field]].push_back(Parse(Trim(item), field));
      }
      ++field;
    });
    if (field != keep_.size()) {
      Fail("line " + std::to_string(line_number_) + " has " + std::to_string(field) +
           " fields, the header has " + std::to_string(keep_.size()));
    }
    ++rows_;
  }

  // Reserve room for about `rows` data rows (avoids regrowing columns of millions of values).
  void Reserve(size_t rows) {
    for (auto& v : values_) v.reserve(rows);
  }

  Table Finish() {
    if (!have_header_) Fail("no header line (the file is empty)");
    Table table(source_);
    for (size_t i = 0; i < kept_names_.size(); ++i) {
      table.AddColumn(kept_names_[i], std::move(values_[i]));
    }
    return table;
  }

 private:
  std::string RowBound() const { return RowBoundMessage(max_rows_); }
  [[noreturn]] void Fail(const std::string& what) const {
    throw std::runtime_error(source_ + ": " + what);
  }

  void Header(std::string_view line) {
    if (line.empty()) Fail("the header line is empty");
    std::unordered_set<std::string> seen;
    ForEachCsvField(line, [&](std::string_view field) {
      const std::string name(Trim(field));
      if (name.empty()) {
        Fail("line 1: column " + std::to_string(names_.size() + 1) + " has an empty name");
      }
      if (!seen.insert(name).second) Fail("line 1: column '" + name + "' appears twice");
      names_.push_back(name);
      if (wanted_.empty() || wanted_.count(name)) {
        keep_.push_back(static_cast<int>(kept_names_.size()));
        kept_names_.push_back(name);
      } else {
        keep_.push_back(-1);
      }
    });
    values_.resize(kept_names_.size());
    have_header_ = true;
  }

  double Parse(std::string_view item, size_t field) const {
    if (item.empty()) return kMissing;
    std::string_view digits = item;
    if (digits.front() == '+') digits.remove_prefix(1);
    double value = 0.0;
    const auto [end, error] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
    if (error != std::errc() || end != digits.data() + digits.size() || !std::isfinite(value)) {
      Fail("line " + std::to_string(line_number_) + " (data row " + std::to_string(rows_ + 1) +
           "), column '" + names_[field] + "': '" + std::string(item) + "' is not a finite number");
    }
    return value;
  }

  std::string source_;
  std::unordered_set<std::string> wanted_;
  size_t max_rows_;
  std::vector<std::string> names_;
  std::vector<int> keep_;  // per header field: index into kept_names_, or -1
  std::vector<std::string> kept_names_;
  std::vector<std::vector<double>> values_;
  size_t line_number_ = 0;
  size_t rows_ = 0;
  bool have_header_ = false;
};

}  // namespace

int Table::Index(const std::string& name) const {
  for (size_t i = 0; i < names_.size(); ++i) {
    if (names_[i] == name) return static_cast<int>(i);
  }
  return -1;
}

const std::vector<double>& Table::Column(const std::string& name) const {
  const int i = Index(name);
  if (i < 0) {
    std::string known;
    for (const std::string& n : names_) known += (known.empty() ? "" : ", ") + n;
    throw std::runtime_error(source_ + ": no column '" + name + "' (columns: " + known + ")");
  }
  return columns_[i];
}

const std::vector<double>& Table::Complete(const std::string& name) const {
  const std::vector<double>& values = Column(name);
  for (size_t r = 0; r < values.size(); ++r) {
    if (std::isnan(values[r])) throw std::runtime_error(Where(r, name) + ": the value is missing");
  }
  return values;
}

bool Table::HasValues(const std::string& name) const {
  const int i = Index(name);
  if (i < 0) return false;
  for (double v : columns_[i]) {
    if (!std::isnan(v)) return true;
  }
  return false;
}

void Table::AddColumn(const std::string& name, std::vector<double> values) {
  if (Index(name) >= 0) throw std::invalid_argument(source_ + ": column '" + name + "' twice");
  if (!names_.empty() && values.size() != rows_) {
    throw std::invalid_argument(source_ + ": column '" + name + "' has " +
                                std::to_string(values.size()) + " rows, the table " +
                                std::to_string(rows_));
  }
  rows_ = values.size();
  names_.push_back(name);
  columns_.push_back(std::move(values));
}

std::string Table::Where(size_t row, const std::string& column) const {
  return source_ + ": line " + std::to_string(row + 2) + " (data row " + std::to_string(row + 1) +
         "), column '" + column + "'";
}

Table ParseCsv(const std::string& text,
               const std::string& source,
               const std::vector<std::string>& wanted,
               size_t max_rows) {
  CsvBuilder builder(source, wanted, max_rows);
  const std::string_view all(text);
  size_t pos = 0;
  while (pos < all.size()) {
    size_t end = all.find('\n', pos);
    if (end == std::string_view::npos) end = all.size();
    builder.AddLine(all.substr(pos, end - pos));
    pos = end + 1;
  }
  return builder.Finish();
}

Table ReadCsv(const std::string& path, const std::vector<std::string>& wanted, size_t max_rows) {
  if (!std::filesystem::exists(path)) throw std::runtime_error(path + ": file does not exist");
  if (std::filesystem::is_directory(path)) {
    throw std::runtime_error(path + ": is a folder, not a file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open the file");
  // Count the lines first (a fast pass over the bytes): a table above the bound is refused
  // before any row is held, and the columns are reserved at their exact size.
  size_t lines = 0;
  {
    std::vector<char> buffer(1 << 16);
    char last = '\n';
    while (in.read(buffer.data(), static_cast<std::streamsize>(buffer.size())) || in.gcount() > 0) {
      const auto n = static_cast<size_t>(in.gcount());
      lines += static_cast<size_t>(std::count(buffer.data(), buffer.data() + n, '\n'));
      last = buffer[n - 1];
    }
    if (in.bad()) throw std::runtime_error(path + ": read error");
    if (last != '\n') ++lines;
    in.clear();
    in.seekg(0);
  }
  if (lines > max_rows + 1) {
    throw std::runtime_error(path + ": " + std::to_string(lines) +
                             " lines: " + RowBoundMessage(max_rows));
  }
  CsvBuilder builder(path, wanted, max_rows);
  builder.Reserve(lines > 0 ? lines - 1 : 0);
  std::string line;
  while (std::getline(in, line)) builder.AddLine(line);
  if (in.bad()) throw std::runtime_error(path + ": read error");
  return builder.Finish();
}

std::string TableToCsv(const Table& table) {
  std::string out;
  const auto& names = table.names();
  for (size_t c = 0; c < names.size(); ++c) out += (c ? "," : "") + names[c];
  out += '\n';
  std::vector<const std::vector<double>*> columns;
  for (const std::string& n : names) columns.push_back(&table.Column(n));
  char buffer[32];
  for (size_t r = 0; r < table.rows(); ++r) {
    for (size_t c = 0; c < columns.size(); ++c) {
      if (c) out += ',';
      const double v = (*columns[c])[r];
      if (std::isnan(v)) continue;
      std::snprintf(buffer, sizeof(buffer), "%.10g", v);
      out += buffer;
    }
    out += '\n';
  }
  return out;
}

}  // namespace fringe
