#include "tracking/tables.h"

#include <unistd.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "util/atomic_file.h"

namespace fringe {
namespace {

void Number(double v, std::string* out) { AppendNumber(v, out); }

void Integer(long long v, std::string* out) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out->append(buf, r.ptr);
}

void Optional(const std::optional<double>& v, std::string* out) {
  if (v) Number(*v, out);
}

void Comma(std::string* out) { out->push_back(','); }

// The 10 significant digits of |v| and its decimal exponent (|v| = d.ddddddddd x 10^e), exactly
// as the correctly rounded conversion gives them: |v| x 10^(9 - e), by an exact power of ten
// (10^22 at most) in one rounding, is within 2^-53 x 10^10 < 1.2e-6 of the true scaled value, so
// rounding it to an integer is exact unless its fraction lies within 1e-5 of one half: then, and
// outside the exact powers' range, false (the caller converts exactly).
bool TenDigits(double v, char digits[10], int* exponent) {
  static constexpr double kPow10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                        1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                        1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
  const double a = std::fabs(v);
  if (!(a >= 1e-13 && a < 1e31)) return false;
  uint64_t bits = 0;
  std::memcpy(&bits, &v, sizeof(bits));
  const int binary = static_cast<int>((bits >> 52) & 0x7ff) - 1022;  // frexp's exponent
  // floor(log10(2) x (binary - 1)), a lower bound of the decimal exponent (within one).
  int e = ((binary - 1) * 78913) >> 18;
  double scaled = 0.0;
  for (int tries = 0; tries < 3; ++tries) {
    const int k = 9 - e;
    if (k > 22 || k < -22) return false;
    scaled = k >= 0 ? a * kPow10[k] : a / kPow10[-k];
    if (scaled < 1e9) {
      --e;
    } else if (scaled >= 1e10) {
      ++e;
    } else {
      break;
    }
  }
  if (!(scaled >= 1e9 && scaled < 1e10)) return false;
  int64_t m = static_cast<int64_t>(scaled);  // scaled > 0: truncation is the floor
  const double fraction = scaled - static_cast<double>(m);
  if (std::fabs(fraction - 0.5) < 1e-5) return false;
  m += fraction > 0.5 ? 1 : 0;
  if (m == 10000000000LL) {
    m = 1000000000LL;
    ++e;
  }
  for (int i = 9; i >= 0; --i) {
    digits[i] = static_cast<char>('0' + m % 10);
    m /= 10;
  }
  *exponent = e;
  return true;
}

}  // namespace

void AppendNumber(double v, std::string* out) {
  char buf[40];
  if (!std::isfinite(v)) {
    // Never produced from validated input; an empty field keeps the table readable.
    return;
  }
  char digits[20];
  int n = 0, exponent = 0;
  bool negative = std::signbit(v);
  if (!TenDigits(v, digits, &exponent)) {
    // The shortest round-trip digits (Ryu) rounded to 10 significant digits are the exact
    // value's 10 digits, except when the 11th of exactly 11 digits is a 5: the exact value may
    // then lie on either side of the tie, and the exact (slower) conversion decides.
    const auto s = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::scientific);
    const char* p = buf;
    if (*p == '-') ++p;
    while (p < s.ptr && *p != 'e') {
      if (*p != '.') digits[n++] = *p;
      ++p;
    }
    std::from_chars(p + 1 + (p[1] == '+'), s.ptr, exponent);
    if ((n == 11 && digits[10] == '5') || (v != 0.0 && std::abs(v) < 2.2250738585072014e-308)) {
      // (Subnormals too: their few bits leave the shortest digits wider than 10 digits.)
      const auto r = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::general, 10);
      out->append(buf, r.ptr);
      return;
    }
    if (n > 10) {
      const bool up = digits[10] >= '5';
      n = 10;
      if (up) {
        int i = 9;
        while (i >= 0 && digits[i] == '9') digits[i--] = '0';
        if (i >= 0) {
          ++digits[i];
        } else {
          digits[0] = '1';  // 9.999999999|5 -> 10.00000000
          ++exponent;
        }
      }
    }
  } else {
    n = 10;
  }
  while (n > 1 && digits[n - 1] == '0') --n;
  if (negative) out->push_back('-');
  if (exponent < -4 || exponent >= 10) {
    out->push_back(digits[0]);
    if (n > 1) {
      out->push_back('.');
      out->append(digits + 1, n - 1);
    }
    out->push_back('e');
    out->push_back(exponent < 0 ? '-' : '+');
    const int e = std::abs(exponent);
    if (e < 10) out->push_back('0');
    char ebuf[8];
    const auto r = std::to_chars(ebuf, ebuf + sizeof(ebuf), e);
    out->append(ebuf, r.ptr);
  } else if (exponent >= 0) {
    const int integer = exponent + 1;
    if (n <= integer) {
      out->append(digits, n);
      out->append(static_cast<size_t>(integer - n), '0');
    } else {
      out->append(digits, integer);
      out->push_back('.');
      out->append(digits + integer, n - integer);
    }
  } else {
    out->append("0.");
    out->append(static_cast<size_t>(-exponent - 1), '0');
    out->append(digits, n);
  }
}

std::string TracksCsvHeader() {
  return "step,grain_id,x,y,radius,x_mm,y_mm,theta,g2,g2_sum,g4,pressure,energy,dx,dy,dx_affine,"
         "dy_affine,dx_na,dy_na,dna_mm,dtheta,dtheta_signed,dg2,dg2_sum,dg4,dpressure,denergy,edge,"
         "bridged,source_id,size_class,contacts,rattler,pressure_sigma,out_of_range,force_sum_N,"
         "force_pressure_N_per_m\n";
}

std::string ContactsCsvHeader() {
  return "step,grain_a,grain_b,wall,confirmed,gap_px,normal_N,tangential_N,normal_se_N,"
         "tangential_se_N\n";
}

std::string StepsCsvHeader() {
  return "step,strain,strain_accumulated,direction,reversal,z,matched,new,lost,max_residual_px,"
         "grains,bridged,ended,pair_contacts,wall_contacts,rattlers,rms_residual_px,affine_source,"
         "gate_px,confirmed_contacts,z_confirmed,poor_detection\n";
}

void AppendTracksCsv(const std::vector<TrackRow>& rows, double px_per_mm, std::string* out) {
  for (const TrackRow& r : rows) {
    const GrainRecord& g = r.grain;
    Integer(r.step, out);
    Comma(out);
    Integer(r.grain_id, out);
    Comma(out);
    Number(g.x_px, out);
    Comma(out);
    Number(g.y_px, out);
    Comma(out);
    Number(g.radius_px, out);
    Comma(out);
    Number(g.x_px / px_per_mm, out);
    Comma(out);
    Number(g.y_px / px_per_mm, out);
    Comma(out);
    Optional(g.theta_rad, out);
    Comma(out);
    Optional(g.g2, out);
    Comma(out);
    Optional(g.g2_sum, out);
    Comma(out);
    if (g.g2) Number(*g.g2 * *g.g2, out);
    Comma(out);
    Optional(g.pressure, out);
    Comma(out);
    Optional(g.energy, out);
    Comma(out);
    if (r.has_previous) {
      const double dx_na = r.dx_px - r.dx_affine_px, dy_na = r.dy_px - r.dy_affine_px;
      Number(r.dx_px, out);
      Comma(out);
      Number(r.dy_px, out);
      Comma(out);
      Number(r.dx_affine_px, out);
      Comma(out);
      Number(r.dy_affine_px, out);
      Comma(out);
      Number(dx_na, out);
      Comma(out);
      Number(dy_na, out);
      Comma(out);
      Number(std::hypot(dx_na, dy_na) / px_per_mm, out);
      Comma(out);
    } else {
      out->append(",,,,,,,");
    }
    Optional(r.dtheta, out);
    Comma(out);
    Optional(r.dtheta_signed, out);
    Comma(out);
    Optional(r.dg2, out);
    Comma(out);
    Optional(r.dg2_sum, out);
    Comma(out);
    Optional(r.dg4, out);
    Comma(out);
    Optional(r.dpressure, out);
    Comma(out);
    Optional(r.denergy, out);
    Comma(out);
    out->push_back(g.edge ? '1' : '0');
    Comma(out);
    out->push_back(r.bridged ? '1' : '0');
    Comma(out);
    Integer(g.id, out);
    Comma(out);
    Integer(g.size_class, out);
    Comma(out);
    Integer(r.contacts, out);
    Comma(out);
    out->push_back(r.rattler ? '1' : '0');
    Comma(out);
    Optional(g.pressure_sigma, out);
    Comma(out);
    out->push_back(g.out_of_range ? '1' : '0');
    Comma(out);
    Optional(r.force_sum_N, out);
    Comma(out);
    Optional(r.force_pressure_N_per_m, out);
    out->push_back('\n');
  }
}

void AppendContactsCsv(const std::vector<ContactRow>& rows, std::string* out) {
  for (const ContactRow& r : rows) {
    Integer(r.step, out);
    Comma(out);
    Integer(r.grain_a, out);
    Comma(out);
    Integer(r.grain_b, out);
    Comma(out);
    out->append(ToString(r.wall));
    Comma(out);
    if (r.confirmed) out->push_back(*r.confirmed ? '1' : '0');
    Comma(out);
    Number(r.gap_px, out);
    Comma(out);
    Optional(r.normal_N, out);
    Comma(out);
    Optional(r.tangential_N, out);
    Comma(out);
    Optional(r.normal_se_N, out);
    Comma(out);
    Optional(r.tangential_se_N, out);
    out->push_back('\n');
  }
}

void AppendStepsCsv(const StepRow& r, std::string* out) {
  Integer(r.step, out);
  Comma(out);
  Number(r.strain, out);
  Comma(out);
  Number(r.strain_accumulated, out);
  Comma(out);
  Integer(r.direction, out);
  Comma(out);
  out->push_back(r.reversal ? '1' : '0');
  Comma(out);
  Optional(r.z, out);
  Comma(out);
  Integer(r.matched, out);
  Comma(out);
  Integer(r.new_tracks, out);
  Comma(out);
  Integer(r.lost, out);
  Comma(out);
  Optional(r.max_residual_px, out);
  Comma(out);
  Integer(r.grains, out);
  Comma(out);
  Integer(r.bridged, out);
  Comma(out);
  Integer(r.ended, out);
  Comma(out);
  Integer(r.pair_contacts, out);
  Comma(out);
  Integer(r.wall_contacts, out);
  Comma(out);
  Integer(r.rattlers, out);
  Comma(out);
  Optional(r.rms_residual_px, out);
  Comma(out);
  out->append(ToString(r.affine_source));
  Comma(out);
  Number(r.gate_px, out);
  Comma(out);
  if (r.confirmed_contacts) Integer(*r.confirmed_contacts, out);
  Comma(out);
  Optional(r.z_confirmed, out);
  Comma(out);
  out->push_back(r.poor_detection ? '1' : '0');
  out->push_back('\n');
}

TrackTableFiles::TrackTableFiles(const std::string& dir) {
  if (!std::filesystem::is_directory(dir)) {
    throw std::runtime_error(dir + ": cannot write the tables: the folder does not exist");
  }
  const char* names[3] = {"tracks.csv", "contacts.csv", "steps.csv"};
  const std::string headers[3] = {TracksCsvHeader(), ContactsCsvHeader(), StepsCsvHeader()};
  for (int i = 0; i < 3; ++i) {
    File& f = files_[i];
    f.path = (std::filesystem::path(dir) / names[i]).string();
    f.temporary = TemporaryPathFor(f.path);
    f.stream.open(f.temporary, std::ios::binary | std::ios::trunc);
    if (!f.stream) {
      const std::string reason = std::strerror(errno);
      for (int j = 0; j <= i; ++j) std::remove(files_[j].temporary.c_str());
      throw std::runtime_error(f.path + ": cannot write: " + reason);
    }
    Put(&f, headers[i]);
  }
}

TrackTableFiles::~TrackTableFiles() {
  if (committed_) return;
  for (File& f : files_) {
    if (f.stream.is_open()) f.stream.close();
    if (!f.temporary.empty()) std::remove(f.temporary.c_str());
  }
}

void TrackTableFiles::Put(File* file, const std::string& bytes) {
  file->stream.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!file->stream) {
    throw std::runtime_error(file->path + ": cannot write: write failed: " + std::strerror(errno));
  }
}

void TrackTableFiles::Write(const StepTables& tables, double px_per_mm) {
  buffer_.clear();
  AppendTracksCsv(tables.tracks, px_per_mm, &buffer_);
  Put(&files_[0], buffer_);
  buffer_.clear();
  AppendContactsCsv(tables.contacts, &buffer_);
  Put(&files_[1], buffer_);
  buffer_.clear();
  AppendStepsCsv(tables.step, &buffer_);
  Put(&files_[2], buffer_);
}

void TrackTableFiles::WriteRows(const std::string& tracks,
                                const std::string& contacts,
                                const std::string& steps) {
  Put(&files_[0], tracks);
  Put(&files_[1], contacts);
  Put(&files_[2], steps);
}

void TrackTableFiles::Commit() {
  for (File& f : files_) {
    f.stream.close();
    if (!f.stream) {
      throw std::runtime_error(f.path + ": cannot write: write failed: " + std::strerror(errno));
    }
  }
  for (File& f : files_) {
    if (std::rename(f.temporary.c_str(), f.path.c_str()) != 0) {
      throw std::runtime_error(f.path + ": cannot write: rename failed: " + std::strerror(errno));
    }
    f.temporary.clear();
  }
  committed_ = true;
}

std::vector<std::string> TrackTableFiles::paths() const {
  return {files_[0].path, files_[1].path, files_[2].path};
}

}  // namespace fringe
