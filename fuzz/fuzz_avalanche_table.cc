// The avalanche tables (util/numeric_table.h: tracks.csv, contacts.csv, steps.csv): ReadCsv, which
// streams a file, and ParseCsv, which parses text, on the same bytes. Both must agree: both
// throw, or both return the same columns and values. A second ParseCsv keeps only some columns,
// as the avalanche stage does.
#include <cmath>
#include <cstring>
#include <optional>

#include "fuzz/fuzz_util.h"
#include "util/numeric_table.h"

namespace {

// Same names, rows and values (NaN equal to NaN).
bool SameTable(const fringe::Table& a, const fringe::Table& b) {
  if (a.names() != b.names() || a.rows() != b.rows()) return false;
  for (const std::string& name : a.names()) {
    const std::vector<double>& x = a.Column(name);
    const std::vector<double>& y = b.Column(name);
    for (size_t r = 0; r < x.size(); ++r) {
      if (std::memcmp(&x[r], &y[r], sizeof(double)) != 0 && !(x[r] == y[r])) return false;
    }
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static fringe::fuzz::ScratchFile file("table.csv");
  const std::string text = fringe::fuzz::Text(data, size);
  const std::string& path = file.Write(data, size);
  std::optional<fringe::Table> parsed, read;
  fringe::fuzz::ExpectClearError("avalanche_table", [&] { parsed = fringe::ParseCsv(text, path); });
  fringe::fuzz::ExpectClearError("avalanche_table", [&] { read = fringe::ReadCsv(path); });
  if (parsed.has_value() != read.has_value()) {
    fringe::fuzz::Fail("avalanche_table", std::string("ParseCsv ") +
                                              (parsed ? "accepts" : "refuses") + " what ReadCsv " +
                                              (read ? "accepts" : "refuses"));
  }
  if (parsed && !SameTable(*parsed, *read)) {
    fringe::fuzz::Fail("avalanche_table", "ParseCsv and ReadCsv read different tables");
  }
  fringe::fuzz::ExpectClearError("avalanche_table", [&] {
    const fringe::Table some = fringe::ParseCsv(text, path, {"step", "grain_a", "energy"});
    for (const std::string& name : some.names()) some.Complete(name);
  });
  return 0;
}
