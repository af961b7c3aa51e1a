// The plain CSV table (util/csv_table.h): CsvTable::Parse, then every field as a number (each
// on its own: a bad field throws), as the readers built on it do.
#include "fuzz/fuzz_util.h"
#include "util/csv_table.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fringe::fuzz::ExpectClearError("csv_table", [&] {
    const fringe::CsvTable table =
        fringe::CsvTable::Parse(fringe::fuzz::Text(data, size), "table.csv");
    FRINGE_FUZZ_CHECK("csv_table", !table.header().empty());
    const int columns = static_cast<int>(table.header().size());
    for (size_t row = 0; row < table.rows(); ++row) {
      for (int column = 0; column < columns; ++column) {
        fringe::fuzz::ExpectClearError("csv_table", [&] { table.OptionalNumber(row, column); });
      }
    }
    fringe::fuzz::ExpectClearError("csv_table", [&] { table.RequiredColumn("step"); });
  });
  return 0;
}
