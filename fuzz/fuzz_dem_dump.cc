// The LAMMPS / LIGGGHTS dump reader (tracking/dem_dump.h): a file API, so the bytes go to a
// scratch file (plain or gzip: zlib reads both). Every snapshot is read, once as a dump custom
// (ATOMS, only some columns parsed, as the importer does) and once as a dump local (ENTRIES).
#include <vector>

#include "fuzz/fuzz_util.h"
#include "tracking/dem_dump.h"

namespace {

void ReadAll(const std::string& path,
             const std::string& kind,
             const std::vector<std::string>* wanted) {
  fringe::DumpReader reader(path);
  fringe::DumpSnapshot snapshot;
  while (reader.Next(kind, &snapshot, wanted)) {
    FRINGE_FUZZ_CHECK("dem_dump",
                      snapshot.values.size() == snapshot.rows * snapshot.columns.size());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static fringe::fuzz::ScratchFile file("dump.liggghts");
  static const std::vector<std::string> kWanted = {"id", "type", "x", "y", "radius"};
  const std::string& path = file.Write(data, size);
  fringe::fuzz::ExpectClearError("dem_dump", [&] { ReadAll(path, "ATOMS", &kWanted); });
  fringe::fuzz::ExpectClearError("dem_dump", [&] { ReadAll(path, "ENTRIES", nullptr); });
  return 0;
}
