// The CSV dialect both table readers share (csv_table: text fields, small tables; numeric_table:
// columns of numbers, millions of rows): one header line, comma-separated fields, no quoting, a
// UTF-8 byte-order mark before the header ignored. One place for the dialect's rules, so the two
// readers cannot drift apart in what they accept or in how they refuse it.
#ifndef FRINGE_UTIL_CSV_DIALECT_H_
#define FRINGE_UTIL_CSV_DIALECT_H_

#include <cstddef>
#include <string>
#include <string_view>

namespace fringe {

// Spreadsheets write a byte-order mark before the header: it is not part of the first name.
inline std::string_view StripUtf8Bom(std::string_view text) {
  constexpr std::string_view kBom = "\xEF\xBB\xBF";
  return text.substr(0, kBom.size()) == kBom ? text.substr(kBom.size()) : text;
}

// "line N: a quoted field: ...", the refusal of a line holding a quote.
inline std::string QuotedFieldError(size_t line_number) {
  return "line " + std::to_string(line_number) +
         ": a quoted field: these tables have no quoting (write plain names and numbers, "
         "without '\"')";
}

// Calls field(text) for every comma-separated field of `line`, untrimmed, left to right.
template <typename Field>
void ForEachCsvField(std::string_view line, Field field) {
  size_t pos = 0;
  while (true) {
    const size_t comma = line.find(',', pos);
    field(line.substr(pos, comma == std::string_view::npos ? std::string_view::npos : comma - pos));
    if (comma == std::string_view::npos) return;
    pos = comma + 1;
  }
}

}  // namespace fringe

#endif  // FRINGE_UTIL_CSV_DIALECT_H_
