// LAMMPS / LIGGGHTS text dumps, read one snapshot at a time: `dump custom` (ITEM: ATOMS) and
// `dump local` (ITEM: ENTRIES), plain or gzip-compressed (zlib reads both). Every snapshot is
//   ITEM: TIMESTEP / <int>
//   [ITEM: TIME / <float>]                      (dump_modify time yes)
//   ITEM: NUMBER OF ATOMS | NUMBER OF ENTRIES / <int>
//   ITEM: BOX BOUNDS [xy xz yz] <bx> <by> <bz> / three lines "lo hi [tilt]"
//   ITEM: ATOMS <names> | ITEM: ENTRIES <names> / one line of numbers per row
// Columns are found by name in the ATOMS / ENTRIES header. Anything else (a truncated snapshot, a
// row with too few or too many fields, text in a number, a box with hi < lo, an unknown item) is
// a std::runtime_error naming the file, the snapshot (0-based) and the line.
#ifndef FRINGE_TRACKING_DEM_DUMP_H_
#define FRINGE_TRACKING_DEM_DUMP_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace fringe {

// The most rows one snapshot may have (a 2D packing of 10^7 grains is far beyond any run).
constexpr int64_t kMaxDumpRows = 10000000;

struct DumpBox {
  double xlo = 0.0, xhi = 0.0, ylo = 0.0, yhi = 0.0, zlo = 0.0, zhi = 0.0;
  double xy = 0.0, xz = 0.0, yz = 0.0;  // tilt factors (triclinic boxes)
  bool triclinic = false;
  bool periodic_x = false, periodic_y = false;  // "pp" in the BOX BOUNDS line

  // LAMMPS writes a triclinic box's bounding box; these are the box's own edges.
  double Lx() const;
  double Ly() const;
  double CentreX() const;
  double CentreY() const;
};

struct DumpSnapshot {
  int index = 0;  // 0-based, in file order
  int64_t timestep = 0;
  std::optional<double> time;  // ITEM: TIME, when written
  DumpBox box;
  std::vector<std::string> columns;
  size_t rows = 0;
  std::vector<double> values;  // rows x columns, row-major
  int64_t line = 0;            // 1-based line of its ITEM: TIMESTEP
  int64_t first_row_line = 0;  // 1-based line of its first row

  // The column's position, or -1.
  int Column(const std::string& name) const;
  double At(size_t row, int column) const { return values[row * columns.size() + column]; }
  // "<file>: snapshot K (timestep T, line L)".
  std::string Where(const std::string& path) const;
};

class DumpReader {
 public:
  // Throws std::runtime_error naming the file when it cannot be opened.
  explicit DumpReader(const std::string& path);
  ~DumpReader();
  DumpReader(const DumpReader&) = delete;
  DumpReader& operator=(const DumpReader&) = delete;

  // The next snapshot into `out` (its storage reused); false at the end of the file. `kind` is
  // "ATOMS" or "ENTRIES": a snapshot of the other kind is an error. With `wanted`, only the
  // columns it names are parsed (the others are skipped and hold NaN): most of a dump's columns
  // are not read, and parsing numbers is most of the time.
  bool Next(const std::string& kind,
            DumpSnapshot* out,
            const std::vector<std::string>* wanted = nullptr);
  const std::string& path() const { return path_; }

 private:
  // The next line without its end (CR LF too); false at the end of the file.
  bool Line(std::string_view* line);
  [[noreturn]] void Fail(const std::string& what) const;

  struct Gz;
  std::string path_;
  std::unique_ptr<Gz> gz_;
  std::vector<char> buffer_;
  size_t begin_ = 0, end_ = 0;
  bool eof_ = false;
  bool unterminated_ = false;  // the last line had no '\n'
  std::string carry_;          // a line split across two reads
  std::vector<char> parse_;    // per column of the snapshot being read: parse it
  int64_t line_ = 0;
  int snapshots_ = 0;
  std::optional<std::string> pending_;  // a line read ahead
};

}  // namespace fringe

#endif  // FRINGE_TRACKING_DEM_DUMP_H_
