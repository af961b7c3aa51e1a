#include "tracking/dem_dump.h"

#include <zlib.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string_view>

namespace fringe {
namespace {

constexpr size_t kChunk = 1 << 20;

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r'; }

// Splits on blanks into `out` (views into `line`).
void Split(std::string_view line, std::vector<std::string_view>* out) {
  out->clear();
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSpace(line[i])) ++i;
    const size_t start = i;
    while (i < line.size() && !IsSpace(line[i])) ++i;
    if (i > start) out->push_back(line.substr(start, i - start));
  }
}

// Clinger's fast path: a decimal of at most 15 significant digits (what %.15g writes) times a
// power of ten within 10^+-22 is one correctly rounded multiplication or division of two exact
// doubles, so the result is bit for bit what strtod gives. Anything else goes to from_chars.
bool FastDouble(std::string_view s, double* v) {
  static constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                      1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                      1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
  const char* p = s.data();
  const char* end = p + s.size();
  bool negative = false;
  if (p < end && (*p == '-' || *p == '+')) negative = *p++ == '-';
  uint64_t mantissa = 0;
  int digits = 0, exponent = 0;
  bool any = false;
  while (p < end && *p >= '0' && *p <= '9') {
    if (mantissa != 0 || *p != '0') ++digits;
    mantissa = mantissa * 10 + static_cast<uint64_t>(*p++ - '0');
    any = true;
    if (digits > 15) return false;
  }
  if (p < end && *p == '.') {
    ++p;
    while (p < end && *p >= '0' && *p <= '9') {
      if (mantissa != 0 || *p != '0') ++digits;
      mantissa = mantissa * 10 + static_cast<uint64_t>(*p++ - '0');
      --exponent;
      any = true;
      if (digits > 15) return false;
    }
  }
  if (!any) return false;
  if (p < end && (*p == 'e' || *p == 'E')) {
    ++p;
    bool eneg = false;
    if (p < end && (*p == '-' || *p == '+')) eneg = *p++ == '-';
    if (p == end) return false;
    int e = 0;
    while (p < end && *p >= '0' && *p <= '9') {
      e = e * 10 + (*p++ - '0');
      if (e > 1000) return false;
    }
    exponent += eneg ? -e : e;
  }
  if (p != end || exponent < -22 || exponent > 22) return false;
  double x = static_cast<double>(mantissa);  // exact: < 10^15 < 2^53
  x = exponent < 0 ? x / kPow10[-exponent] : x * kPow10[exponent];
  *v = negative ? -x : x;
  return true;
}

bool ParseDouble(std::string_view s, double* v) {
  if (FastDouble(s, v)) return true;
  const char* first = s.data();
  if (!s.empty() && s[0] == '+') ++first;
  const auto r = std::from_chars(first, s.data() + s.size(), *v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(*v);
}

bool ParseInt(std::string_view s, int64_t* v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && IsSpace(s.front())) s.remove_prefix(1);
  while (!s.empty() && IsSpace(s.back())) s.remove_suffix(1);
  return s;
}

}  // namespace

double DumpBox::Lx() const {
  if (!triclinic) return xhi - xlo;
  // The bounding box of a triclinic box is widened by the tilts (LAMMPS's Howto triclinic).
  return (xhi - std::max({0.0, xy, xz, xy + xz})) - (xlo - std::min({0.0, xy, xz, xy + xz}));
}
double DumpBox::Ly() const {
  if (!triclinic) return yhi - ylo;
  return (yhi - std::max(0.0, yz)) - (ylo - std::min(0.0, yz));
}
double DumpBox::CentreX() const {
  if (!triclinic) return 0.5 * (xlo + xhi);
  const double lo = xlo - std::min({0.0, xy, xz, xy + xz});
  return lo + 0.5 * Lx() + 0.5 * xy;
}
double DumpBox::CentreY() const {
  if (!triclinic) return 0.5 * (ylo + yhi);
  return ylo - std::min(0.0, yz) + 0.5 * Ly();
}

int DumpSnapshot::Column(const std::string& name) const {
  for (size_t i = 0; i < columns.size(); ++i)
    if (columns[i] == name) return static_cast<int>(i);
  return -1;
}

std::string DumpSnapshot::Where(const std::string& path) const {
  return path + ": snapshot " + std::to_string(index) + " (timestep " + std::to_string(timestep) +
         ", line " + std::to_string(line) + ")";
}

struct DumpReader::Gz {
  gzFile file = nullptr;
  ~Gz() {
    if (file) gzclose(file);
  }
};

DumpReader::DumpReader(const std::string& path) : path_(path), gz_(std::make_unique<Gz>()) {
  gz_->file = gzopen(path.c_str(), "rb");
  if (!gz_->file) {
    throw std::runtime_error(path + ": cannot open (" + std::strerror(errno) + ")");
  }
  gzbuffer(gz_->file, 1 << 18);
  buffer_.resize(kChunk);
}

DumpReader::~DumpReader() = default;

void DumpReader::Fail(const std::string& what) const {
  throw std::runtime_error(path_ + ": snapshot " + std::to_string(snapshots_) + ", line " +
                           std::to_string(line_) + ": " + what);
}

bool DumpReader::Line(std::string_view* line) {
  carry_.clear();
  for (;;) {
    if (begin_ < end_) {
      const char* start = buffer_.data() + begin_;
      const void* nl = std::memchr(start, '\n', end_ - begin_);
      if (nl) {
        const size_t n = static_cast<const char*>(nl) - start;
        begin_ += n + 1;
        ++line_;
        if (carry_.empty()) {
          *line = std::string_view(start, n);
        } else {
          carry_.append(start, n);
          *line = carry_;
        }
        if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
        return true;
      }
      carry_.append(start, end_ - begin_);
      begin_ = end_;
    }
    if (eof_) {
      if (carry_.empty()) return false;
      ++line_;  // a last line without '\n'
      unterminated_ = true;
      *line = carry_;
      if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
      eof_ = true;
      begin_ = end_ = 0;
      return true;
    }
    const int n = gzread(gz_->file, buffer_.data(), static_cast<unsigned>(buffer_.size()));
    if (n < 0) {
      int code = 0;
      const char* message = gzerror(gz_->file, &code);
      Fail(std::string("read error (") + (message ? message : "?") + ")");
    }
    begin_ = 0;
    end_ = static_cast<size_t>(n);
    if (n == 0) {
      // gzread returns 0 at the end; a truncated gzip stream is reported by gzerror.
      int code = 0;
      const char* message = gzerror(gz_->file, &code);
      if (code != Z_OK && code != Z_STREAM_END && code != Z_BUF_ERROR) {
        Fail(std::string("corrupt compressed data (") + (message ? message : "?") + ")");
      }
      if (code == Z_BUF_ERROR) Fail("compressed stream ends early (truncated .gz)");
      eof_ = true;
    }
  }
}

bool DumpReader::Next(const std::string& kind,
                      DumpSnapshot* out,
                      const std::vector<std::string>* wanted) {
  std::string_view line;
  // Skips blank lines between snapshots and at the end.
  for (;;) {
    if (!Line(&line)) return false;
    if (!Trim(line).empty()) break;
  }
  out->index = snapshots_;
  out->line = line_;
  out->time.reset();
  out->box = DumpBox();
  if (Trim(line) != "ITEM: TIMESTEP") {
    Fail("expected 'ITEM: TIMESTEP', found '" + std::string(Trim(line).substr(0, 60)) + "'");
  }
  auto value_line = [&](const char* what) {
    if (!Line(&line)) Fail(std::string("file ends inside the snapshot, before ") + what);
    return Trim(line);
  };
  int64_t timestep = 0;
  if (!ParseInt(value_line("its timestep"), &timestep)) Fail("timestep is not an integer");
  out->timestep = timestep;
  int64_t count = -1;
  std::vector<std::string_view> fields;
  for (;;) {
    std::string_view item = value_line("its ATOMS/ENTRIES rows");
    if (item == "ITEM: TIME") {
      double t = 0.0;
      if (!ParseDouble(value_line("its time"), &t)) Fail("time is not a finite number");
      out->time = t;
    } else if (item == "ITEM: NUMBER OF ATOMS" || item == "ITEM: NUMBER OF ENTRIES") {
      const bool atoms = item == "ITEM: NUMBER OF ATOMS";
      if (atoms != (kind == "ATOMS")) {
        Fail(std::string("a ") + (atoms ? "dump custom (atoms)" : "dump local (entries)") +
             " snapshot where a " + (kind == "ATOMS" ? "dump custom" : "dump local") +
             " file was expected");
      }
      if (!ParseInt(value_line("its row count"), &count) || count < 0) {
        Fail("row count is not an integer >= 0");
      }
    } else if (item.substr(0, 16) == "ITEM: BOX BOUNDS") {
      Split(item.substr(16), &fields);
      bool triclinic = false;
      if (fields.size() == 6 && fields[0] == "xy" && fields[1] == "xz" && fields[2] == "yz") {
        triclinic = true;
        fields.erase(fields.begin(), fields.begin() + 3);
      }
      if (fields.size() == 3) {
        out->box.periodic_x = fields[0] == "pp";
        out->box.periodic_y = fields[1] == "pp";
      }
      out->box.triclinic = triclinic;
      double* lo[3] = {&out->box.xlo, &out->box.ylo, &out->box.zlo};
      double* hi[3] = {&out->box.xhi, &out->box.yhi, &out->box.zhi};
      double* tilt[3] = {&out->box.xy, &out->box.xz, &out->box.yz};
      const char* axis[3] = {"x", "y", "z"};
      for (int d = 0; d < 3; ++d) {
        Split(value_line("its box bounds"), &fields);
        if (fields.size() != (triclinic ? 3u : 2u) || !ParseDouble(fields[0], lo[d]) ||
            !ParseDouble(fields[1], hi[d]) || (triclinic && !ParseDouble(fields[2], tilt[d]))) {
          Fail(std::string("box bounds of ") + axis[d] + ": expected " +
               (triclinic ? "'lo hi tilt'" : "'lo hi'") + " as finite numbers");
        }
        if (!(*hi[d] >= *lo[d])) {
          Fail(std::string("box bounds of ") + axis[d] + ": hi < lo (a flipped box)");
        }
      }
    } else if (item.substr(0, 12) == "ITEM: ATOMS " || item.substr(0, 14) == "ITEM: ENTRIES ") {
      const bool atoms = item.substr(0, 12) == "ITEM: ATOMS ";
      if (atoms != (kind == "ATOMS")) {
        Fail(std::string("an ITEM: ") + (atoms ? "ATOMS" : "ENTRIES") +
             " header where ITEM: " + kind + " was expected");
      }
      if (count < 0) Fail("rows before 'ITEM: NUMBER OF ...'");
      Split(item.substr(atoms ? 12 : 14), &fields);
      if (fields.empty()) Fail("no column names after ITEM: " + kind);
      out->columns.assign(fields.begin(), fields.end());
      for (size_t i = 0; i < out->columns.size(); ++i)
        for (size_t j = 0; j < i; ++j)
          if (out->columns[i] == out->columns[j]) Fail("column '" + out->columns[i] + "' twice");
      break;
    } else {
      Fail("unknown item '" + std::string(item.substr(0, 60)) + "'");
    }
  }
  const size_t ncol = out->columns.size();
  parse_.assign(ncol, 1);
  if (wanted) {
    for (size_t c = 0; c < ncol; ++c)
      parse_[c] = std::find(wanted->begin(), wanted->end(), out->columns[c]) != wanted->end();
  }
  // The header's count does not size the values: a corrupt one allocated what no file holds
  // (2^40 rows), or, near 2^62, wrapped rows x columns to a small buffer that the rows then
  // overran (fuzz/regressions.md). The values grow as rows are read (capacity is reused).
  const size_t rows = static_cast<size_t>(count);
  out->rows = 0;
  out->values.clear();
  out->first_row_line = line_ + 1;
  for (size_t r = 0; r < rows; ++r) {
    if (!Line(&line)) {
      Fail("file ends after " + std::to_string(r) + " of " + std::to_string(count) +
           " rows (a truncated snapshot)");
    }
    // Fields parsed in place: no split vector on the hot path.
    auto truncated = [&] {
      if (unterminated_) {
        Fail("file ends inside row " + std::to_string(r + 1) + " of " + std::to_string(count) +
             " (a truncated snapshot)");
      }
    };
    out->values.resize((r + 1) * ncol);
    double* v = out->values.data() + r * ncol;
    size_t i = 0, c = 0;
    const size_t n = line.size();
    while (true) {
      while (i < n && IsSpace(line[i])) ++i;
      if (i >= n) break;
      const size_t start = i;
      while (i < n && !IsSpace(line[i])) ++i;
      if (c >= ncol) Fail("row has more than the header's " + std::to_string(ncol) + " fields");
      if (!parse_[c]) {
        v[c] = std::numeric_limits<double>::quiet_NaN();
      } else if (!ParseDouble(line.substr(start, i - start), v + c)) {
        truncated();
        if (line.substr(0, 5) == "ITEM:") {
          Fail("snapshot has " + std::to_string(r) + " rows, its header says " +
               std::to_string(count));
        }
        Fail("column '" + out->columns[c] + "': '" + std::string(line.substr(start, i - start)) +
             "' is not a finite number");
      }
      ++c;
    }
    if (c != ncol) {
      truncated();
      Fail("row has " + std::to_string(c) + " fields, the header names " + std::to_string(ncol));
    }
  }
  out->rows = rows;
  ++snapshots_;
  return true;
}

}  // namespace fringe
