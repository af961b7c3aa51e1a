#include "tracking/dem_import.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <future>
#include <limits>
#include <stdexcept>
#include <unordered_map>

#include "tracking/coordination.h"
#include "tracking/dem_dump.h"
#include "tracking/tables.h"
#include "tracking/tracker.h"
#include "util/atomic_file.h"

namespace fringe {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string Fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

// The resolved column of every key of one dump (-1: not read).
struct Columns {
  std::map<std::string, int> index;
  int operator[](const std::string& key) const {
    const auto it = index.find(key);
    return it == index.end() ? -1 : it->second;
  }
};

std::string ColumnList(const DumpSnapshot& s) {
  std::string out;
  for (const std::string& c : s.columns) out += (out.empty() ? "" : " ") + c;
  return out;
}

// On the first snapshot: every key whose column is there (given names must be); later snapshots
// must have the same columns.
Columns Resolve(const DumpSnapshot& s,
                const std::string& path,
                const std::map<std::string, std::string>& defaults,
                const std::map<std::string, std::string>& given,
                const Columns* first) {
  Columns out;
  for (const auto& [key, default_name] : defaults) {
    const auto g = given.find(key);
    const std::string name = g != given.end() ? g->second : default_name;
    if (name.empty()) continue;
    const int c = s.Column(name);
    const bool wanted = g != given.end() || (first && (*first)[key] >= 0);
    if (c < 0 && wanted) {
      throw std::runtime_error(s.Where(path) + ": no column '" + name + "' for key " + key +
                               " (columns: " + ColumnList(s) + ")");
    }
    if (c >= 0 && (!first || (*first)[key] >= 0)) out.index[key] = c;
  }
  return out;
}

// Minimal-image separation b - a in a periodic box (triclinic tilt xy included).
void MinimalImage(const DumpBox& box, double* dx, double* dy) {
  if (box.periodic_y) {
    const double ny = std::round(*dy / box.Ly());
    *dy -= ny * box.Ly();
    *dx -= ny * box.xy;
  }
  if (box.periodic_x) *dx -= box.Lx() * std::round(*dx / box.Lx());
}

// The box's affine map from `from` to `to` about the box centres: H_to H_from^-1, H = [[Lx, xy],
// [0, Ly]].
struct BoxMap {
  double a = 1, b = 0, c = 0, d = 1;  // [[a, b], [c, d]]
  double cx0 = 0, cy0 = 0, cx1 = 0, cy1 = 0;
  BoxMap(const DumpBox& from, const DumpBox& to) {
    const double lx0 = from.Lx(), ly0 = from.Ly(), t0 = from.triclinic ? from.xy : 0.0;
    const double lx1 = to.Lx(), ly1 = to.Ly(), t1 = to.triclinic ? to.xy : 0.0;
    // H0^-1 = [[1/lx0, -t0/(lx0 ly0)], [0, 1/ly0]]
    a = lx1 / lx0;
    b = -lx1 * t0 / (lx0 * ly0) + t1 / ly0;
    c = 0.0;
    d = ly1 / ly0;
    cx0 = from.CentreX();
    cy0 = from.CentreY();
    cx1 = to.CentreX();
    cy1 = to.CentreY();
  }
  void Apply(double x, double y, double* ox, double* oy) const {
    const double u = x - cx0, v = y - cy0;
    *ox = cx1 + a * u + b * v;
    *oy = cy1 + c * u + d * v;
  }
};

WallSide NearestWall(const DumpBox& box, double x, double y) {
  const double d[4] = {x - box.xlo, box.xhi - x, y - box.ylo, box.yhi - y};
  const WallSide side[4] = {WallSide::kXLeft, WallSide::kXRight, WallSide::kYTop,
                            WallSide::kYBottom};
  return side[std::min_element(d, d + 4) - d];
}

// A temporary file beside `path`, renamed into place by Commit(), removed otherwise.
class PendingFile {
 public:
  PendingFile(std::string path, const std::string& bytes)
      : path_(std::move(path)), temporary_(TemporaryPathFor(path_)) {
    std::ofstream f(temporary_, std::ios::binary | std::ios::trunc);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    f.close();
    if (!f) {
      const std::string reason = std::strerror(errno);
      std::remove(temporary_.c_str());
      throw std::runtime_error(path_ + ": cannot write: write failed: " + reason);
    }
  }
  ~PendingFile() {
    if (!temporary_.empty()) std::remove(temporary_.c_str());
  }
  void Commit() {
    if (std::rename(temporary_.c_str(), path_.c_str()) != 0) {
      throw std::runtime_error(path_ + ": cannot write: rename failed: " + std::strerror(errno));
    }
    temporary_.clear();
  }

 private:
  std::string path_, temporary_;
};

struct ContactCandidate {
  int a = 0, b = -1;   // grain indices (b = -1: wall)
  int wall_atom = -1;  // slot of the wall atom
  WallSide wall = WallSide::kNone;
  double gap = 0.0;  // simulation units
  double dist = 0.0;
  std::optional<double> fn, ft;  // simulation force units; ft along a's (-sin, cos)
};

}  // namespace

void DemImportOptions::Check() const {
  auto positive = [](double v, const char* name) {
    if (!(v > 0.0) || !std::isfinite(v)) {
      throw std::invalid_argument(std::string(name) + " = " + Fmt(v) + ": must be > 0");
    }
  };
  if (atoms_path.empty()) throw std::invalid_argument("--atoms: an atoms dump is required");
  positive(length_scale_mm, "--length-scale");
  positive(force_scale_N, "--force-scale");
  positive(pressure_scale, "--pressure-scale");
  positive(px_per_mm, "--px-per-mm");
  if (timestep) positive(*timestep, "--timestep");
  for (const auto& [key, name] : atom_columns) {
    if (!DemAtomKeys().count(key))
      throw std::invalid_argument("--atom-columns: unknown key " + key);
  }
  for (const auto& [key, name] : contact_columns) {
    if (!DemContactKeys().count(key))
      throw std::invalid_argument("--contact-columns: unknown key " + key);
  }
  if (!contact_columns.empty() && contacts_path.empty()) {
    throw std::invalid_argument("--contact-columns given without --contacts");
  }
  for (const auto& [key, name] : wall_columns) {
    if (!DemWallKeys().count(key))
      throw std::invalid_argument("--wall-columns: unknown key " + key);
  }
  if (!wall_columns.empty() && wall_contacts_path.empty()) {
    throw std::invalid_argument("--wall-columns given without --wall-contacts");
  }
}

const std::map<std::string, std::string>& DemAtomKeys() {
  static const std::map<std::string, std::string> kKeys = {
      {"id", "id"},         {"type", "type"}, {"radius", "radius"}, {"x", "x"},   {"y", "y"},
      {"xu", "xu"},         {"yu", "yu"},     {"ix", "ix"},         {"iy", "iy"}, {"theta", ""},
      {"omegaz", "omegaz"}, {"sxx", ""},      {"syy", ""},          {"sxy", ""}};
  return kKeys;
}

const std::map<std::string, std::string>& DemWallKeys() {
  static const std::map<std::string, std::string> kKeys = {
      {"atom", "atom"}, {"fn", "fn"},   {"fnx", "fnx"}, {"fny", "fny"},
      {"ft", "ft"},     {"ftx", "ftx"}, {"fty", "fty"}, {"overlap", "overlap"}};
  return kKeys;
}

const std::map<std::string, std::string>& DemContactKeys() {
  static const std::map<std::string, std::string> kKeys = {
      {"a", "a"},     {"b", "b"},     {"fn", "fn"},   {"ft", "ft"},    {"fnx", "fnx"},
      {"fny", "fny"}, {"ftx", "ftx"}, {"fty", "fty"}, {"dist", "dist"}};
  return kKeys;
}

std::map<std::string, std::string> ParseDemColumns(const std::string& text,
                                                   const std::string& flag,
                                                   const std::map<std::string, std::string>& keys) {
  std::map<std::string, std::string> out;
  size_t start = 0;
  while (start <= text.size() && !text.empty()) {
    size_t end = text.find(',', start);
    if (end == std::string::npos) end = text.size();
    const std::string entry = text.substr(start, end - start);
    const size_t eq = entry.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == entry.size()) {
      throw std::invalid_argument(flag + ": '" + entry + "' is not KEY=COLUMN");
    }
    const std::string key = entry.substr(0, eq);
    if (!keys.count(key)) {
      std::string list;
      for (const auto& [k, v] : keys) list += (list.empty() ? "" : " ") + k;
      throw std::invalid_argument(flag + ": unknown key '" + key + "' (keys: " + list + ")");
    }
    if (out.count(key)) throw std::invalid_argument(flag + ": key '" + key + "' given twice");
    out[key] = entry.substr(eq + 1);
    start = end + 1;
  }
  return out;
}

nlohmann::json DemImportSummary::ToJson(const DemImportOptions& o) const {
  nlohmann::json j;
  j["schema"] = "fringe.dem_import/1";
  j["source"] = "simulation";
  j["inputs"] = {{"atoms", o.atoms_path},
                 {"contacts", o.contacts_path},
                 {"wall_contacts", o.wall_contacts_path}};
  j["columns"] = {
      {"atoms", o.atom_columns}, {"contacts", o.contact_columns}, {"walls", o.wall_columns}};
  j["units"] = {{"length_scale_mm", o.length_scale_mm},
                {"force_scale_N", o.force_scale_N},
                {"pressure_scale", o.pressure_scale},
                {"px_per_mm", o.px_per_mm},
                {"pressure", "simulation 2D pressure (force / length) x pressure_scale"},
                {"energy", "pressure^2"},
                {"forces", "N"},
                {"lengths", "mm (x_mm, y_mm, dna_mm); px = mm x px_per_mm"}};
  if (o.timestep) j["units"]["timestep"] = *o.timestep;
  j["wall_types"] = o.wall_types;
  j["snapshots"] = snapshots;
  j["grains"] = grains;
  j["wall_atoms"] = wall_atoms;
  j["pair_contacts"] = pair_contacts;
  j["wall_contacts"] = wall_contacts;
  j["rows_read"] = rows_read;
  j["contact_rows_read"] = contact_rows_read;
  j["contact_rows_open"] = contact_rows_open;
  j["duplicate_pairs"] = duplicate_pairs;
  if (z_snapshots > 0) j["z_mean"] = z_mean;
  j["positions"] = positions;
  j["rotation"] = rotation;
  j["pressure"] = pressure;
  j["time_s"] = seconds;
  j["files"] = {"tracks.csv", "contacts.csv", "steps.csv", "energy.csv"};
  return j;
}

DemImportSummary ImportDem(const DemImportOptions& options, const std::string& out_dir) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const double L = options.length_scale_mm, ppm = options.px_per_mm;
  DemImportSummary sum;
  DumpReader atoms(options.atoms_path);
  std::optional<DumpReader> contacts, walls;
  if (!options.contacts_path.empty()) contacts.emplace(options.contacts_path);
  if (!options.wall_contacts_path.empty()) walls.emplace(options.wall_contacts_path);
  const std::string& wpath = options.wall_contacts_path;
  const std::string& apath = options.atoms_path;
  const std::string& cpath = options.contacts_path;

  TrackTableFiles files(out_dir);
  // Formatting the rows costs about as much as parsing the dumps: a writer thread formats and
  // writes step k while this thread reads step k + 1 (one step in flight, in order).
  std::future<void> writing;
  // This thread formats the contacts and the step, the writer the tracks (the most numbers).
  auto write = [&](StepTables tables) {
    std::string contact_rows, step_row;
    AppendContactsCsv(tables.contacts, &contact_rows);
    AppendStepsCsv(tables.step, &step_row);
    if (writing.valid()) writing.get();
    writing = std::async(
        std::launch::async,
        [&files, ppm, t = std::move(tables), c = std::move(contact_rows), r = std::move(step_row)] {
          std::string track_rows;
          AppendTracksCsv(t.tracks, ppm, &track_rows);
          files.WriteRows(track_rows, c, r);
        });
  };
  std::string energy_csv =
      "step,timestep,strain,strain_signed,energy,pressure,reversal,z,box_xlo,box_ylo,box_lx,"
      "box_ly,box_xy\n";

  DumpSnapshot snap, csnap, wsnap;
  Columns acol, ccol, wcol;
  // Per atom slot (atoms sorted by id): identity, and the previous snapshot's state.
  std::vector<int64_t> ids;
  std::unordered_map<int64_t, int> slot_of;
  std::vector<char> is_wall, seen;
  std::vector<int> grain_of;  // slot -> grain index, -1 for walls
  std::vector<int> slot_of_grain;
  std::vector<double> xw, yw, xu, yu, rad, theta, omega, pressure;
  std::vector<double> pxw, pyw, pxu, pyu, ptheta, pomega, ppressure;
  std::vector<int> type;
  std::vector<double> distinct_radii;
  std::optional<DumpBox> box0, pbox;
  std::optional<double> ptime;
  int64_t ptimestep = 0;
  double strain_prev = 0.0, strain_acc = 0.0;
  int direction_prev = 1;
  std::optional<StepTables> held;  // step 0, until the next step gives its direction
  std::string held_energy;
  std::vector<ContactCandidate> cands;
  int k = 0;
  double z_sum = 0.0;

  auto flush_held = [&](int direction) {
    held->step.direction = direction;
    write(std::move(*held));
    held.reset();
  };

  // Only the columns some key names are parsed.
  auto names = [](const std::map<std::string, std::string>& keys,
                  const std::map<std::string, std::string>& given) {
    std::vector<std::string> out;
    for (const auto& [key, name] : keys) {
      const auto g = given.find(key);
      const std::string& n = g != given.end() ? g->second : name;
      if (!n.empty()) out.push_back(n);
    }
    return out;
  };
  const std::vector<std::string> atom_names = names(DemAtomKeys(), options.atom_columns);
  const std::vector<std::string> contact_names = names(DemContactKeys(), options.contact_columns);
  const std::vector<std::string> wall_names = names(DemWallKeys(), options.wall_columns);
  // The contacts dump is read on a second thread while this one reads the atoms.
  std::future<bool> contact_next;
  auto read_contacts = [&] {
    if (contacts) {
      contact_next = std::async(std::launch::async,
                                [&] { return contacts->Next("ENTRIES", &csnap, &contact_names); });
    }
  };
  read_contacts();
  while (atoms.Next("ATOMS", &snap, &atom_names)) {
    sum.rows_read += static_cast<long long>(snap.rows);
    const std::string where = snap.Where(apath);
    acol = Resolve(snap, apath, DemAtomKeys(), options.atom_columns, k == 0 ? nullptr : &acol);
    if (k == 0) {
      for (const char* key : {"id", "radius"}) {
        if (acol[key] < 0) {
          throw std::runtime_error(where + ": no column for key " + std::string(key) + " ('" +
                                   (options.atom_columns.count(key) ? options.atom_columns.at(key)
                                                                    : DemAtomKeys().at(key)) +
                                   "'; columns: " + ColumnList(snap) + ")");
        }
      }
      if (!((acol["xu"] >= 0 && acol["yu"] >= 0) || (acol["x"] >= 0 && acol["y"] >= 0))) {
        throw std::runtime_error(where +
                                 ": no positions: needs columns for x and y, or xu and yu "
                                 "(columns: " +
                                 ColumnList(snap) + ")");
      }
      if (!options.wall_types.empty() && acol["type"] < 0) {
        throw std::runtime_error(where + ": --wall-types needs a type column");
      }
      if ((acol["sxx"] >= 0) != (acol["syy"] >= 0)) {
        throw std::runtime_error(where + ": the per-atom stress needs both sxx and syy");
      }
      if (acol["theta"] < 0 && acol["omegaz"] >= 0 && !snap.time && !options.timestep) {
        throw std::runtime_error(where +
                                 ": integrating omegaz needs the time: give --timestep or "
                                 "write it with dump_modify time yes");
      }
      sum.positions = acol["xu"] >= 0 && acol["yu"] >= 0 ? "xu yu"
                      : acol["ix"] >= 0 && acol["iy"] >= 0
                          ? "x y + image flags"
                          : "x y unwrapped by continuity across periodic boundaries";
      sum.rotation = acol["theta"] >= 0    ? "theta"
                     : acol["omegaz"] >= 0 ? "omegaz integrated (trapezoid between snapshots)"
                                           : "none";
      sum.pressure = acol["sxx"] >= 0 ? "per-atom stress: -(sxx + syy) / (2 pi R^2)"
                     : contacts || walls
                         ? "contact forces (Love-Weber): sum F_n l / (2 pi R^2), l = "
                           "R - overlap / 2"
                         : "none";
      // Identities from the first snapshot.
      const int cid = acol["id"], ctype = acol["type"];
      ids.resize(snap.rows);
      for (size_t r = 0; r < snap.rows; ++r) {
        const double v = snap.At(r, cid);
        if (v != std::floor(v) || std::abs(v) > 9e15) {
          throw std::runtime_error(apath + ": snapshot 0, line " +
                                   std::to_string(snap.first_row_line + r) + ": id " + Fmt(v) +
                                   " is not an integer");
        }
        ids[r] = static_cast<int64_t>(v);
      }
      std::vector<int64_t> sorted = ids;
      std::sort(sorted.begin(), sorted.end());
      for (size_t i = 1; i < sorted.size(); ++i) {
        if (sorted[i] == sorted[i - 1]) {
          const size_t r = std::find(ids.begin(), ids.end(), sorted[i]) - ids.begin();
          const size_t r2 = std::find(ids.begin() + r + 1, ids.end(), sorted[i]) - ids.begin();
          throw std::runtime_error(apath + ": snapshot 0: atom id " + std::to_string(sorted[i]) +
                                   " twice (lines " + std::to_string(snap.first_row_line + r) +
                                   " and " + std::to_string(snap.first_row_line + r2) + ")");
        }
      }
      ids = sorted;
      const size_t n = ids.size();
      for (size_t s = 0; s < n; ++s) slot_of[ids[s]] = static_cast<int>(s);
      is_wall.assign(n, 0);
      type.assign(n, 0);
      if (ctype >= 0) {
        for (size_t r = 0; r < snap.rows; ++r) {
          const int s = slot_of[static_cast<int64_t>(snap.At(r, cid))];
          type[s] = static_cast<int>(snap.At(r, ctype));
          is_wall[s] = std::find(options.wall_types.begin(), options.wall_types.end(), type[s]) !=
                       options.wall_types.end();
        }
      }
      grain_of.assign(n, -1);
      for (size_t s = 0; s < n; ++s) {
        if (is_wall[s]) {
          ++sum.wall_atoms;
        } else {
          grain_of[s] = static_cast<int>(slot_of_grain.size());
          slot_of_grain.push_back(static_cast<int>(s));
        }
      }
      sum.grains = static_cast<int>(slot_of_grain.size());
      if (sum.grains == 0) throw std::runtime_error(where + ": no grains (every atom is a wall)");
      for (auto* v : {&xw, &yw, &xu, &yu, &rad, &theta, &omega, &pressure}) v->assign(n, 0.0);
    } else if (snap.rows != ids.size()) {
      throw std::runtime_error(
          where + ": " + std::to_string(snap.rows) + " atoms, snapshot 0 had " +
          std::to_string(ids.size()) +
          " (atoms lost or inserted: every snapshot must hold the same atoms)");
    }
    if (!(snap.box.Lx() > 0.0 && snap.box.Ly() > 0.0)) {
      throw std::runtime_error(where + ": box of zero width or height");
    }
    if (pbox && (pbox->triclinic != snap.box.triclinic)) {
      throw std::runtime_error(where + ": box changes between orthogonal and triclinic");
    }

    // Atoms of this snapshot into their slots.
    seen.assign(ids.size(), 0);
    const int cid = acol["id"], crad = acol["radius"];
    const bool have_u = acol["xu"] >= 0 && acol["yu"] >= 0;
    const int cx = have_u ? acol["xu"] : acol["x"], cy = have_u ? acol["yu"] : acol["y"];
    const int cix = acol["ix"], ciy = acol["iy"], cth = acol["theta"], com = acol["omegaz"];
    const int csxx = acol["sxx"], csyy = acol["syy"];
    for (size_t r = 0; r < snap.rows; ++r) {
      const double idv = snap.At(r, cid);
      const auto it = slot_of.find(static_cast<int64_t>(idv));
      if (idv != std::floor(idv) || it == slot_of.end()) {
        throw std::runtime_error(apath + ": snapshot " + std::to_string(k) + ", line " +
                                 std::to_string(snap.first_row_line + r) + ": atom id " + Fmt(idv) +
                                 " is not in snapshot 0");
      }
      const int s = it->second;
      if (seen[s]) {
        throw std::runtime_error(apath + ": snapshot " + std::to_string(k) + ", line " +
                                 std::to_string(snap.first_row_line + r) + ": atom id " +
                                 std::to_string(ids[s]) + " twice");
      }
      seen[s] = 1;
      const double radius = snap.At(r, crad);
      if (!(radius > 0.0)) {
        throw std::runtime_error(apath + ": snapshot " + std::to_string(k) + ", line " +
                                 std::to_string(snap.first_row_line + r) + ": radius " +
                                 Fmt(radius) + " must be > 0");
      }
      rad[s] = radius;
      const double x = snap.At(r, cx), y = snap.At(r, cy);
      xw[s] = x;
      yw[s] = y;
      if (have_u) {
        xu[s] = x;
        yu[s] = y;
      } else if (cix >= 0 && ciy >= 0) {
        const double ix = snap.At(r, cix), iy = snap.At(r, ciy);
        xu[s] = x + ix * snap.box.Lx() + iy * (snap.box.triclinic ? snap.box.xy : 0.0);
        yu[s] = y + iy * snap.box.Ly();
      } else if (k > 0) {
        double dx = x - pxw[s], dy = y - pyw[s];
        MinimalImage(snap.box, &dx, &dy);
        xu[s] = pxu[s] + dx;
        yu[s] = pyu[s] + dy;
      } else {
        xu[s] = x;
        yu[s] = y;
      }
      if (cth >= 0) theta[s] = snap.At(r, cth);
      if (com >= 0) omega[s] = snap.At(r, com);
      if (csxx >= 0) {
        pressure[s] = -(snap.At(r, csxx) + snap.At(r, csyy)) / (2.0 * kPi * radius * radius) *
                      options.pressure_scale;
      }
    }
    // Time and rotation by integration.
    std::optional<double> time;
    if (snap.time) {
      time = *snap.time;
    } else if (options.timestep) {
      time = static_cast<double>(snap.timestep) * *options.timestep;
    }
    if (cth < 0 && com >= 0) {
      if (!time) throw std::runtime_error(where + ": no ITEM: TIME and no --timestep");
      if (k == 0) {
        std::fill(theta.begin(), theta.end(), 0.0);
      } else {
        const double dt = *time - *ptime;
        if (!(dt > 0.0)) throw std::runtime_error(where + ": time does not increase");
        for (size_t s = 0; s < ids.size(); ++s)
          theta[s] = ptheta[s] + 0.5 * dt * (pomega[s] + omega[s]);
      }
    }
    if (k > 0 && !(snap.timestep > ptimestep)) {
      throw std::runtime_error(where + ": timestep does not increase (the snapshot before is " +
                               std::to_string(ptimestep) + ")");
    }

    // Contacts of this snapshot. A side dump (contacts, walls) must have this snapshot, at the
    // same timestep.
    auto in_step = [&](bool read, const DumpSnapshot& side, const std::string& path) {
      if (!read) {
        throw std::runtime_error(path + ": ends after " + std::to_string(k) + " snapshots; " +
                                 apath + " has more (" + where + ")");
      }
      if (side.timestep != snap.timestep) {
        throw std::runtime_error(side.Where(path) + ": timestep " + std::to_string(side.timestep) +
                                 ", but " + where + " is timestep " +
                                 std::to_string(snap.timestep));
      }
    };
    cands.clear();
    if (contacts) {
      in_step(contact_next.get(), csnap, cpath);
      const std::string cwhere = csnap.Where(cpath);
      sum.contact_rows_read += static_cast<long long>(csnap.rows);
      ccol = Resolve(csnap, cpath, DemContactKeys(), options.contact_columns,
                     k == 0 ? nullptr : &ccol);
      if (ccol["a"] < 0 || ccol["b"] < 0) {
        throw std::runtime_error(cwhere + ": needs columns for keys a and b (atom ids; columns: " +
                                 ColumnList(csnap) + ")");
      }
      const bool vec_n = ccol["fnx"] >= 0 && ccol["fny"] >= 0;
      const bool vec_t = ccol["ftx"] >= 0 && ccol["fty"] >= 0;
      const int cfn = ccol["fn"], cft = ccol["ft"], cdist = ccol["dist"];
      const int ca = ccol["a"], cb = ccol["b"], cfnx = ccol["fnx"], cfny = ccol["fny"];
      const int cftx = ccol["ftx"], cfty = ccol["fty"];
      for (size_t r = 0; r < csnap.rows; ++r) {
        int sa = -1, sb = -1;
        for (int e = 0; e < 2; ++e) {
          const double idv = csnap.At(r, e == 0 ? ca : cb);
          const auto it = slot_of.find(static_cast<int64_t>(idv));
          if (idv != std::floor(idv) || it == slot_of.end()) {
            throw std::runtime_error(cpath + ": snapshot " + std::to_string(k) + ", line " +
                                     std::to_string(csnap.first_row_line + r) + ": atom id " +
                                     Fmt(idv) + " is not in " + apath);
          }
          (e == 0 ? sa : sb) = it->second;
        }
        if (sa == sb) {
          throw std::runtime_error(cpath + ": snapshot " + std::to_string(k) + ", line " +
                                   std::to_string(csnap.first_row_line + r) + ": atom " +
                                   std::to_string(ids[sa]) + " in contact with itself");
        }
        if (is_wall[sa] && is_wall[sb]) continue;
        double dx = xw[sb] - xw[sa], dy = yw[sb] - yw[sa];
        MinimalImage(snap.box, &dx, &dy);
        const double sep = std::sqrt(dx * dx + dy * dy);
        ContactCandidate c;
        c.dist = cdist >= 0 ? csnap.At(r, cdist) : sep;
        c.gap = c.dist - rad[sa] - rad[sb];
        if (cfn >= 0) {
          c.fn = csnap.At(r, cfn);
        } else if (vec_n) {
          const double fx = csnap.At(r, cfnx), fy = csnap.At(r, cfny);
          // The force on a; repulsive (compressive, > 0) when it points away from b.
          c.fn = (fx * dx + fy * dy > 0.0 ? -1.0 : 1.0) * std::sqrt(fx * fx + fy * fy);
        }
        const bool open = c.fn ? !(*c.fn > 0.0) : !(c.gap < 0.0);
        if (open) {
          ++sum.contact_rows_open;
          continue;
        }
        if (cft >= 0) {
          c.ft = csnap.At(r, cft);
        } else if (vec_t && sep > 0.0) {
          // Along a's (-sin alpha, cos alpha), alpha the direction a -> b.
          c.ft = (-csnap.At(r, cftx) * dy + csnap.At(r, cfty) * dx) / sep;
        }
        // The wall, or the pair in id order; the tangential component keeps its sign under
        // the swap (both the force and the direction turn round).
        if (is_wall[sa]) std::swap(sa, sb);
        if (is_wall[sb]) {
          c.a = grain_of[sa];
          c.b = -1;
          c.wall_atom = sb;
          c.wall = NearestWall(snap.box, xw[sb], yw[sb]);
        } else {
          c.a = std::min(grain_of[sa], grain_of[sb]);
          c.b = std::max(grain_of[sa], grain_of[sb]);
        }
        cands.push_back(c);
      }
    }
    if (walls) {
      // Mesh walls: the grain and the force on it; the wall's side from the normal force's
      // direction (it pushes the grain away from the wall), or the nearest box edge.
      in_step(walls->Next("ENTRIES", &wsnap, &wall_names), wsnap, wpath);
      const std::string wwhere = wsnap.Where(wpath);
      wcol = Resolve(wsnap, wpath, DemWallKeys(), options.wall_columns, k == 0 ? nullptr : &wcol);
      const int watom = wcol["atom"], wfn = wcol["fn"], wfnx = wcol["fnx"], wfny = wcol["fny"];
      const int wft = wcol["ft"], wftx = wcol["ftx"], wfty = wcol["fty"], wov = wcol["overlap"];
      if (watom < 0 || (wfn < 0 && (wfnx < 0 || wfny < 0))) {
        throw std::runtime_error(wwhere +
                                 ": needs columns for keys atom and fn (or fnx fny) "
                                 "(columns: " +
                                 ColumnList(wsnap) + ")");
      }
      for (size_t r = 0; r < wsnap.rows; ++r) {
        const double idv = wsnap.At(r, watom);
        const auto it = slot_of.find(static_cast<int64_t>(idv));
        if (idv != std::floor(idv) || it == slot_of.end() || is_wall[it->second]) {
          throw std::runtime_error(wpath + ": snapshot " + std::to_string(k) + ", line " +
                                   std::to_string(wsnap.first_row_line + r) + ": atom id " +
                                   Fmt(idv) + " is not a grain of " + apath);
        }
        const int s = it->second;
        ContactCandidate c;
        c.a = grain_of[s];
        c.b = -1;
        c.gap = wov >= 0 ? -wsnap.At(r, wov) : 0.0;
        double nx = 0, ny = 0;  // outward normal at the contact point (towards the wall)
        if (wfnx >= 0 && wfny >= 0) {
          const double fx = wsnap.At(r, wfnx), fy = wsnap.At(r, wfny);
          const double f = std::sqrt(fx * fx + fy * fy);
          c.fn = f;
          if (f > 0.0) nx = -fx / f, ny = -fy / f;
        } else {
          c.fn = wsnap.At(r, wfn);
        }
        if (!(*c.fn > 0.0)) {
          ++sum.contact_rows_open;
          continue;
        }
        if (nx == 0.0 && ny == 0.0) {
          c.wall = NearestWall(snap.box, xw[s], yw[s]);
          nx = c.wall == WallSide::kXLeft ? -1 : c.wall == WallSide::kXRight ? 1 : 0;
          ny = c.wall == WallSide::kYTop ? -1 : c.wall == WallSide::kYBottom ? 1 : 0;
        } else {
          c.wall = std::abs(nx) >= std::abs(ny) ? (nx < 0 ? WallSide::kXLeft : WallSide::kXRight)
                                                : (ny < 0 ? WallSide::kYTop : WallSide::kYBottom);
        }
        if (wft >= 0) {
          c.ft = wsnap.At(r, wft);
        } else if (wftx >= 0 && wfty >= 0) {
          c.ft = -wsnap.At(r, wftx) * ny + wsnap.At(r, wfty) * nx;  // along (-sin a, cos a)
        }
        c.wall_atom = -1 - static_cast<int>(c.wall);  // one contact per grain and wall side
        cands.push_back(c);
      }
    }
    {
      auto key = [](const ContactCandidate& c) {
        return std::make_tuple(c.a, c.b, c.b < 0 ? c.wall_atom : 0);
      };
      std::sort(
          cands.begin(), cands.end(),
          [&](const ContactCandidate& p, const ContactCandidate& q) { return key(p) < key(q); });
      const size_t before = cands.size();
      cands.erase(std::unique(cands.begin(), cands.end(),
                              [&](const ContactCandidate& p, const ContactCandidate& q) {
                                return key(p) == key(q);
                              }),
                  cands.end());
      sum.duplicate_pairs += static_cast<long long>(before - cands.size());
    }
    const int ng = sum.grains;
    // Pressure from the contact forces when the dump has no stress.
    if (csxx < 0 && (contacts || walls)) {
      for (int g = 0; g < ng; ++g) pressure[slot_of_grain[g]] = 0.0;
      for (const ContactCandidate& c : cands) {
        if (!c.fn) continue;
        const double overlap = -c.gap;
        for (int e = 0; e < 2; ++e) {
          const int g = e == 0 ? c.a : c.b;
          if (g < 0) continue;
          const int s = slot_of_grain[g];
          const double l = rad[s] - 0.5 * overlap;
          pressure[s] += *c.fn * l / (2.0 * kPi * rad[s] * rad[s]) * options.pressure_scale;
        }
      }
    }
    const bool have_pressure = csxx >= 0 || contacts.has_value() || walls.has_value();
    read_contacts();  // the next snapshot's, while this one is written

    // The step.
    if (k == 0) box0 = snap.box;
    const double strain =
        0.5 * (std::log(snap.box.Lx() / box0->Lx()) - std::log(snap.box.Ly() / box0->Ly()));
    int direction = direction_prev;
    if (k > 0) {
      if (strain > strain_prev) direction = 1;
      if (strain < strain_prev) direction = -1;
      strain_acc += std::abs(strain - strain_prev);
    }
    std::vector<GrainContact> gcs;
    gcs.reserve(cands.size());
    for (const ContactCandidate& c : cands) {
      GrainContact gc;
      gc.a = c.a;
      gc.b = c.b;
      gc.wall = c.wall;
      gc.gap_px = c.gap * L * ppm;
      gcs.push_back(gc);
    }
    const Coordination coordination = ComputeCoordination(ng, gcs);

    StepTables t;
    StepRow& st = t.step;
    st.step = k;
    st.strain = strain;
    st.strain_accumulated = strain_acc;
    st.direction = direction;
    st.reversal = k > 1 && direction != direction_prev;
    st.z = coordination.z;
    st.grains = ng;
    st.matched = k > 0 ? ng : 0;
    st.new_tracks = k > 0 ? 0 : ng;
    st.rattlers = coordination.rattlers;
    st.affine_source = k > 0 ? AffineSource::kBox : AffineSource::kNone;
    for (const ContactCandidate& c : cands) (c.b >= 0 ? st.pair_contacts : st.wall_contacts)++;
    sum.pair_contacts += st.pair_contacts;
    sum.wall_contacts += st.wall_contacts;
    if (coordination.z) {
      z_sum += *coordination.z;
      ++sum.z_snapshots;
    }

    const bool have_forces =
        (contacts && (ccol["fn"] >= 0 || (ccol["fnx"] >= 0 && ccol["fny"] >= 0))) ||
        walls.has_value();
    std::vector<double> force_sum(ng, 0.0), force_pressure(ng, 0.0);
    t.contacts.reserve(cands.size());
    for (const ContactCandidate& c : cands) {
      ContactRow row;
      row.step = k;
      row.grain_a = static_cast<int>(ids[slot_of_grain[c.a]]);
      row.grain_b = c.b >= 0 ? static_cast<int>(ids[slot_of_grain[c.b]]) : -1;
      row.wall = c.wall;
      row.gap_px = c.gap * L * ppm;
      if (c.fn) row.normal_N = *c.fn * options.force_scale_N;
      if (c.ft) row.tangential_N = *c.ft * options.force_scale_N;
      t.contacts.push_back(row);
      if (c.fn) {
        const double f = std::hypot(*c.fn, c.ft.value_or(0.0)) * options.force_scale_N;
        for (int g : {c.a, c.b}) {
          if (g < 0) continue;
          const double r_m = rad[slot_of_grain[g]] * L * 1e-3;
          force_sum[g] += f;
          force_pressure[g] += *c.fn * options.force_scale_N / (2.0 * kPi * r_m);
        }
      }
    }
    // Contact rows by track id: atom ids sort as grain indices do (both in id order).

    std::optional<BoxMap> map;
    if (k > 0) map.emplace(*pbox, snap.box);
    if (k == 0) {
      for (int g = 0; g < ng; ++g) {
        const double r = rad[slot_of_grain[g]];
        if (std::find_if(distinct_radii.begin(), distinct_radii.end(), [&](double v) {
              return std::abs(v - r) <= 1e-6 * r;
            }) == distinct_radii.end()) {
          distinct_radii.push_back(r);
        }
      }
      std::sort(distinct_radii.begin(), distinct_radii.end());
    }
    double energy_total = 0.0, pressure_area = 0.0;
    t.tracks.resize(ng);
    for (int g = 0; g < ng; ++g) {
      const int s = slot_of_grain[g];
      TrackRow& row = t.tracks[g];
      row.step = k;
      row.grain_id = static_cast<int>(ids[s]);
      GrainRecord& gr = row.grain;
      gr.id = static_cast<int>(ids[s]);
      gr.x_px = xu[s] * L * ppm;
      gr.y_px = yu[s] * L * ppm;
      gr.radius_px = rad[s] * L * ppm;
      gr.size_class = 0;
      if (distinct_radii.size() <= 4) {
        for (size_t i = 0; i < distinct_radii.size(); ++i)
          if (std::abs(distinct_radii[i] - rad[s]) <= 1e-6 * rad[s])
            gr.size_class = static_cast<int>(i);
      } else {
        gr.size_class = rad[s] > 0.5 * (distinct_radii.front() + distinct_radii.back()) ? 1 : 0;
      }
      if (cth >= 0 || com >= 0) {
        double th = std::fmod(theta[s], kPi);
        if (th < 0.0) th += kPi;
        gr.theta_rad = th;
      }
      if (have_pressure) {
        gr.pressure = pressure[s];
        gr.energy = pressure[s] * pressure[s];
        energy_total += *gr.energy;
        pressure_area += pressure[s] * kPi * rad[s] * rad[s];
      }
      row.contacts = coordination.contacts[g];
      row.rattler = coordination.contacts[g] < 2;
      if (have_forces) {
        row.force_sum_N = force_sum[g];
        row.force_pressure_N_per_m = force_pressure[g];
      }
      if (k == 0) continue;
      row.has_previous = true;
      row.dx_px = (xu[s] - pxu[s]) * L * ppm;
      row.dy_px = (yu[s] - pyu[s]) * L * ppm;
      double ax = 0.0, ay = 0.0;
      map->Apply(pxu[s], pyu[s], &ax, &ay);
      row.dx_affine_px = (ax - pxu[s]) * L * ppm;
      row.dy_affine_px = (ay - pyu[s]) * L * ppm;
      if (cth >= 0 || com >= 0) {
        row.dtheta_signed = theta[s] - ptheta[s];
        row.dtheta = std::abs(*row.dtheta_signed);
      }
      if (have_pressure) {
        row.dpressure = pressure[s] - ppressure[s];
        row.denergy = pressure[s] * pressure[s] - ppressure[s] * ppressure[s];
      }
    }

    std::string energy_row = std::to_string(k) + "," + std::to_string(snap.timestep) + "," +
                             Fmt(strain_acc) + "," + Fmt(strain) + ",";
    if (have_pressure) {
      energy_row += Fmt(energy_total) + "," + Fmt(pressure_area / (snap.box.Lx() * snap.box.Ly()));
    } else {
      energy_row += ",";
    }
    // The box's own origin and edges in mm (x_mm = simulation x x length scale), so a snapshot
    // can be drawn (fringe synth scene --from-dem).
    const double xlo =
        snap.box.CentreX() - 0.5 * snap.box.Lx() - (snap.box.triclinic ? 0.5 * snap.box.xy : 0.0);
    const double ylo = snap.box.CentreY() - 0.5 * snap.box.Ly();
    energy_row += std::string(",") + (st.reversal ? "1" : "0") + "," +
                  (coordination.z ? Fmt(*coordination.z) : "") + "," + Fmt(xlo * L) + "," +
                  Fmt(ylo * L) + "," + Fmt(snap.box.Lx() * L) + "," + Fmt(snap.box.Ly() * L) + "," +
                  Fmt((snap.box.triclinic ? snap.box.xy : 0.0) * L) + "\n";

    if (k == 1) flush_held(direction);
    if (k == 0) {
      held = std::move(t);
      held_energy = energy_row;
    } else {
      if (k == 1) {
        energy_csv += held_energy;
      }
      write(std::move(t));
      energy_csv += energy_row;
    }
    pxw = xw;
    pyw = yw;
    pxu = xu;
    pyu = yu;
    ptheta = theta;
    pomega = omega;
    ppressure = pressure;
    pbox = snap.box;
    ptime = time;
    ptimestep = snap.timestep;
    strain_prev = strain;
    direction_prev = direction;
    ++k;
  }
  if (k == 0) throw std::runtime_error(apath + ": no snapshot (an empty dump)");
  if (held) {
    flush_held(1);
    energy_csv += held_energy;
  }
  if (walls && walls->Next("ENTRIES", &wsnap, &wall_names)) {
    throw std::runtime_error(wsnap.Where(wpath) + ": more snapshots than " + apath + " (" +
                             std::to_string(k) + ")");
  }
  if (contacts && contact_next.get()) {
    throw std::runtime_error(csnap.Where(cpath) + ": more snapshots than " + apath + " (" +
                             std::to_string(k) + ")");
  }
  sum.snapshots = k;
  if (sum.z_snapshots > 0) sum.z_mean = z_sum / sum.z_snapshots;
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  PendingFile energy_file((std::filesystem::path(out_dir) / "energy.csv").string(), energy_csv);
  PendingFile summary_file((std::filesystem::path(out_dir) / "import.json").string(),
                           sum.ToJson(options).dump(1) + "\n");
  if (writing.valid()) writing.get();
  files.Commit();
  energy_file.Commit();
  summary_file.Commit();
  return sum;
}

}  // namespace fringe
