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

namespace {

// The key's column names that a dump's snapshots are parsed for (the others are skipped).
std::vector<std::string> ColumnsToParse(const std::map<std::string, std::string>& keys,
                                        const std::map<std::string, std::string>& given) {
  std::vector<std::string> out;
  for (const auto& [key, name] : keys) {
    const auto g = given.find(key);
    const std::string& n = g != given.end() ? g->second : name;
    if (!n.empty()) out.push_back(n);
  }
  return out;
}

// The dumps of a run, their current snapshots and the column each key resolved to. The contacts
// dump is read on a second thread while this one reads the atoms: `contact_next` is declared
// last, so that it is waited for before anything that thread uses goes away.
struct DemDumps {
  explicit DemDumps(const DemImportOptions& options)
      : apath(options.atoms_path),
        cpath(options.contacts_path),
        wpath(options.wall_contacts_path),
        atoms(options.atoms_path),
        atom_names(ColumnsToParse(DemAtomKeys(), options.atom_columns)),
        contact_names(ColumnsToParse(DemContactKeys(), options.contact_columns)),
        wall_names(ColumnsToParse(DemWallKeys(), options.wall_columns)) {
    if (!options.contacts_path.empty()) contacts.emplace(options.contacts_path);
    if (!options.wall_contacts_path.empty()) walls.emplace(options.wall_contacts_path);
  }
  // Starts reading the contacts dump's next snapshot into csnap (when there is a contacts dump).
  void ReadNextContacts() {
    if (contacts) {
      contact_next = std::async(std::launch::async,
                                [&] { return contacts->Next("ENTRIES", &csnap, &contact_names); });
    }
  }

  const std::string& apath;  // atoms, contacts, wall contacts
  const std::string& cpath;
  const std::string& wpath;
  DumpReader atoms;
  std::optional<DumpReader> contacts, walls;
  std::vector<std::string> atom_names, contact_names, wall_names;
  DumpSnapshot snap, csnap, wsnap;  // atoms, contacts, wall contacts
  Columns acol, ccol, wcol;
  std::future<bool> contact_next;
};

// The tables being written. Formatting the rows costs about as much as parsing the dumps: a
// writer thread formats and writes step k while this thread reads step k + 1 (one step in
// flight, in order). Step 0 is held until step 1 gives its direction.
class DemTableWriter {
 public:
  DemTableWriter(const std::string& out_dir, double px_per_mm)
      : out_dir_(out_dir), files_(out_dir), px_per_mm_(px_per_mm) {}

  // Snapshot k's tables and its energy.csv row.
  void Add(int k, StepTables tables, std::string energy_row) {
    if (k == 1) FlushHeld(tables.step.direction);
    if (k == 0) {
      held_ = std::move(tables);
      held_energy_ = energy_row;
    } else {
      if (k == 1) {
        energy_csv_ += held_energy_;
      }
      Write(std::move(tables));
      energy_csv_ += energy_row;
    }
  }
  // After the last snapshot: a run of one snapshot goes forward.
  void Finish() {
    if (held_) {
      FlushHeld(1);
      energy_csv_ += held_energy_;
    }
  }
  // Writes energy.csv and import.json, then renames every file into place.
  void Commit(const std::string& summary_json) {
    PendingFile energy_file((std::filesystem::path(out_dir_) / "energy.csv").string(), energy_csv_);
    PendingFile summary_file((std::filesystem::path(out_dir_) / "import.json").string(),
                             summary_json);
    if (writing_.valid()) writing_.get();
    files_.Commit();
    energy_file.Commit();
    summary_file.Commit();
  }

 private:
  // This thread formats the contacts and the step, the writer the tracks (the most numbers).
  void Write(StepTables tables) {
    std::string contact_rows, step_row;
    AppendContactsCsv(tables.contacts, &contact_rows);
    AppendStepsCsv(tables.step, &step_row);
    if (writing_.valid()) writing_.get();
    writing_ =
        std::async(std::launch::async, [this, ppm = px_per_mm_, t = std::move(tables),
                                        c = std::move(contact_rows), r = std::move(step_row)] {
          std::string track_rows;
          AppendTracksCsv(t.tracks, ppm, &track_rows);
          files_.WriteRows(track_rows, c, r);
        });
  }
  void FlushHeld(int direction) {
    held_->step.direction = direction;
    Write(std::move(*held_));
    held_.reset();
  }

  std::string out_dir_;
  TrackTableFiles files_;
  double px_per_mm_;
  std::future<void> writing_;  // after files_, which the writer thread uses
  std::string energy_csv_ =
      "step,timestep,strain,strain_signed,energy,pressure,reversal,z,box_xlo,box_ylo,box_lx,"
      "box_ly,box_xy\n";
  std::optional<StepTables> held_;  // step 0, until the next step gives its direction
  std::string held_energy_;
};

// The atoms by slot (sorted by id): their identity, from the first snapshot, and this and the
// previous snapshot's state, in simulation units.
struct AtomSlots {
  std::vector<int64_t> ids;
  std::unordered_map<int64_t, int> slot_of;
  std::vector<char> is_wall, seen;
  std::vector<int> type;
  std::vector<int> grain_of;           // slot -> grain index, -1 for walls
  std::vector<int> slot_of_grain;      // grain index -> slot
  std::vector<double> distinct_radii;  // of the grains, ascending (from the first snapshot)
  // Wrapped (w) and unwrapped (u) positions, radius, rotation, spin, pressure; p: the one before.
  std::vector<double> xw, yw, xu, yu, rad, theta, omega, pressure;
  std::vector<double> pxw, pyw, pxu, pyu, ptheta, pomega, ppressure;
};

// The box and the clock of the snapshots before.
struct ShearHistory {
  std::optional<DumpBox> box0, pbox;  // the first and the previous snapshot's
  std::optional<double> ptime;
  int64_t ptimestep = 0;
  double strain_prev = 0.0, strain_acc = 0.0;
  int direction_prev = 1;
};

// Everything the import carries from snapshot to snapshot.
struct DemRun {
  DemRun(const DemImportOptions& o, const std::string& out_dir)
      : options(o), dumps(o), out(out_dir, o.px_per_mm) {}

  const DemImportOptions& options;
  DemImportSummary sum;
  DemDumps dumps;  // opened before the output files: a missing dump is the first error
  DemTableWriter out;
  AtomSlots atoms;
  ShearHistory shear;
  std::vector<ContactCandidate> cands;  // this snapshot's contacts (storage reused)
  int k = 0;                            // this snapshot's index
  std::string where;                    // "<atoms dump>: snapshot K (timestep T, line L)"
  double z_sum = 0.0;                   // of Z over the snapshots that have one
};

// One snapshot's step, stage by stage.
struct DemStep {
  std::optional<double> time;
  double strain = 0.0;
  int direction = 1;
  Coordination coordination;
  bool have_pressure = false, have_forces = false;
  std::vector<double> force_sum, force_pressure;  // per grain, N and N/m
  double energy_total = 0.0, pressure_area = 0.0;
  StepTables tables;
};

bool HaveRotation(const Columns& acol) { return acol["theta"] >= 0 || acol["omegaz"] >= 0; }

// ---------------------------------------------------------------- read: dumps and snapshots

// The first snapshot's columns: ids, radii and positions, and what the options ask of them.
void CheckAtomColumns(const DumpSnapshot& snap,
                      const Columns& acol,
                      const DemImportOptions& options,
                      const std::string& where) {
  for (const char* key : {"id", "radius"}) {
    if (acol[key] < 0) {
      throw std::runtime_error(
          where + ": no column for key " + std::string(key) + " ('" +
          (options.atom_columns.count(key) ? options.atom_columns.at(key) : DemAtomKeys().at(key)) +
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
}

// Where positions, rotations and pressures come from, for import.json.
void DescribeSources(const Columns& acol, bool side_dumps, DemImportSummary* sum) {
  sum->positions = acol["xu"] >= 0 && acol["yu"] >= 0 ? "xu yu"
                   : acol["ix"] >= 0 && acol["iy"] >= 0
                       ? "x y + image flags"
                       : "x y unwrapped by continuity across periodic boundaries";
  sum->rotation = acol["theta"] >= 0    ? "theta"
                  : acol["omegaz"] >= 0 ? "omegaz integrated (trapezoid between snapshots)"
                                        : "none";
  sum->pressure = acol["sxx"] >= 0 ? "per-atom stress: -(sxx + syy) / (2 pi R^2)"
                  : side_dumps     ? "contact forces (Love-Weber): sum F_n l / (2 pi R^2), l = "
                                     "R - overlap / 2"
                                   : "none";
}

// Identities from the first snapshot: slots in id order, walls by type, grains numbered.
void ReadIdentities(DemRun* run) {
  const DumpSnapshot& snap = run->dumps.snap;
  const std::string& apath = run->dumps.apath;
  const std::vector<int>& wall_types = run->options.wall_types;
  AtomSlots& a = run->atoms;
  const int cid = run->dumps.acol["id"], ctype = run->dumps.acol["type"];
  a.ids.resize(snap.rows);
  for (size_t r = 0; r < snap.rows; ++r) {
    const double v = snap.At(r, cid);
    if (v != std::floor(v) || std::abs(v) > 9e15) {
      throw std::runtime_error(apath + ": snapshot 0, line " +
                               std::to_string(snap.first_row_line + r) + ": id " + Fmt(v) +
                               " is not an integer");
    }
    a.ids[r] = static_cast<int64_t>(v);
  }
  std::vector<int64_t> sorted = a.ids;
  std::sort(sorted.begin(), sorted.end());
  for (size_t i = 1; i < sorted.size(); ++i) {
    if (sorted[i] == sorted[i - 1]) {
      const size_t r = std::find(a.ids.begin(), a.ids.end(), sorted[i]) - a.ids.begin();
      const size_t r2 = std::find(a.ids.begin() + r + 1, a.ids.end(), sorted[i]) - a.ids.begin();
      throw std::runtime_error(apath + ": snapshot 0: atom id " + std::to_string(sorted[i]) +
                               " twice (lines " + std::to_string(snap.first_row_line + r) +
                               " and " + std::to_string(snap.first_row_line + r2) + ")");
    }
  }
  a.ids = sorted;
  const size_t n = a.ids.size();
  for (size_t s = 0; s < n; ++s) a.slot_of[a.ids[s]] = static_cast<int>(s);
  a.is_wall.assign(n, 0);
  a.type.assign(n, 0);
  if (ctype >= 0) {
    for (size_t r = 0; r < snap.rows; ++r) {
      const int s = a.slot_of[static_cast<int64_t>(snap.At(r, cid))];
      a.type[s] = static_cast<int>(snap.At(r, ctype));
      a.is_wall[s] = std::find(wall_types.begin(), wall_types.end(), a.type[s]) != wall_types.end();
    }
  }
  a.grain_of.assign(n, -1);
  for (size_t s = 0; s < n; ++s) {
    if (a.is_wall[s]) {
      ++run->sum.wall_atoms;
    } else {
      a.grain_of[s] = static_cast<int>(a.slot_of_grain.size());
      a.slot_of_grain.push_back(static_cast<int>(s));
    }
  }
  run->sum.grains = static_cast<int>(a.slot_of_grain.size());
  if (run->sum.grains == 0) {
    throw std::runtime_error(run->where + ": no grains (every atom is a wall)");
  }
  for (auto* v : {&a.xw, &a.yw, &a.xu, &a.yu, &a.rad, &a.theta, &a.omega, &a.pressure}) {
    v->assign(n, 0.0);
  }
}

// The atoms snapshot just read: its columns, on the first one the identities, and that it holds
// the same atoms in a box of the same kind as the snapshot before.
void ReadAtomsSnapshot(DemRun* run) {
  DemDumps& d = run->dumps;
  const DumpSnapshot& snap = d.snap;
  run->sum.rows_read += static_cast<long long>(snap.rows);
  run->where = snap.Where(d.apath);
  const std::string& where = run->where;
  d.acol = Resolve(snap, d.apath, DemAtomKeys(), run->options.atom_columns,
                   run->k == 0 ? nullptr : &d.acol);
  if (run->k == 0) {
    CheckAtomColumns(snap, d.acol, run->options, where);
    DescribeSources(d.acol, d.contacts || d.walls, &run->sum);
    ReadIdentities(run);
  } else if (snap.rows != run->atoms.ids.size()) {
    throw std::runtime_error(where + ": " + std::to_string(snap.rows) + " atoms, snapshot 0 had " +
                             std::to_string(run->atoms.ids.size()) +
                             " (atoms lost or inserted: every snapshot must hold the same atoms)");
  }
  if (!(snap.box.Lx() > 0.0 && snap.box.Ly() > 0.0)) {
    throw std::runtime_error(where + ": box of zero width or height");
  }
  const std::optional<DumpBox>& pbox = run->shear.pbox;
  if (pbox && (pbox->triclinic != snap.box.triclinic)) {
    throw std::runtime_error(where + ": box changes between orthogonal and triclinic");
  }
}

// ---------------------------------------------------------------- unwrap: periodic images

// Atoms of this snapshot into their slots: radius, the position unwrapped (given, from image
// flags, or by continuity across the periodic boundaries), rotation, spin and per-atom stress.
void ReadAtoms(DemRun* run) {
  const DumpSnapshot& snap = run->dumps.snap;
  const Columns& acol = run->dumps.acol;
  const std::string& apath = run->dumps.apath;
  const int k = run->k;
  AtomSlots& a = run->atoms;
  a.seen.assign(a.ids.size(), 0);
  const int cid = acol["id"], crad = acol["radius"];
  const bool have_u = acol["xu"] >= 0 && acol["yu"] >= 0;
  const int cx = have_u ? acol["xu"] : acol["x"], cy = have_u ? acol["yu"] : acol["y"];
  const int cix = acol["ix"], ciy = acol["iy"], cth = acol["theta"], com = acol["omegaz"];
  const int csxx = acol["sxx"], csyy = acol["syy"];
  for (size_t r = 0; r < snap.rows; ++r) {
    const double idv = snap.At(r, cid);
    const auto it = a.slot_of.find(static_cast<int64_t>(idv));
    if (idv != std::floor(idv) || it == a.slot_of.end()) {
      throw std::runtime_error(apath + ": snapshot " + std::to_string(k) + ", line " +
                               std::to_string(snap.first_row_line + r) + ": atom id " + Fmt(idv) +
                               " is not in snapshot 0");
    }
    const int s = it->second;
    if (a.seen[s]) {
      throw std::runtime_error(apath + ": snapshot " + std::to_string(k) + ", line " +
                               std::to_string(snap.first_row_line + r) + ": atom id " +
                               std::to_string(a.ids[s]) + " twice");
    }
    a.seen[s] = 1;
    const double radius = snap.At(r, crad);
    if (!(radius > 0.0)) {
      throw std::runtime_error(apath + ": snapshot " + std::to_string(k) + ", line " +
                               std::to_string(snap.first_row_line + r) + ": radius " + Fmt(radius) +
                               " must be > 0");
    }
    a.rad[s] = radius;
    const double x = snap.At(r, cx), y = snap.At(r, cy);
    a.xw[s] = x;
    a.yw[s] = y;
    if (have_u) {
      a.xu[s] = x;
      a.yu[s] = y;
    } else if (cix >= 0 && ciy >= 0) {
      const double ix = snap.At(r, cix), iy = snap.At(r, ciy);
      a.xu[s] = x + ix * snap.box.Lx() + iy * (snap.box.triclinic ? snap.box.xy : 0.0);
      a.yu[s] = y + iy * snap.box.Ly();
    } else if (k > 0) {
      double dx = x - a.pxw[s], dy = y - a.pyw[s];
      MinimalImage(snap.box, &dx, &dy);
      a.xu[s] = a.pxu[s] + dx;
      a.yu[s] = a.pyu[s] + dy;
    } else {
      a.xu[s] = x;
      a.yu[s] = y;
    }
    if (cth >= 0) a.theta[s] = snap.At(r, cth);
    if (com >= 0) a.omega[s] = snap.At(r, com);
    if (csxx >= 0) {
      a.pressure[s] = -(snap.At(r, csxx) + snap.At(r, csyy)) / (2.0 * kPi * radius * radius) *
                      run->options.pressure_scale;
    }
  }
}

// The snapshot's time (written, or timestep x --timestep), the rotation integrated from omegaz
// when the dump has no angle, and that the timestep increases.
std::optional<double> TimeAndRotation(DemRun* run) {
  const DumpSnapshot& snap = run->dumps.snap;
  const Columns& acol = run->dumps.acol;
  const std::string& where = run->where;
  const ShearHistory& shear = run->shear;
  AtomSlots& a = run->atoms;
  std::optional<double> time;
  if (snap.time) {
    time = *snap.time;
  } else if (run->options.timestep) {
    time = static_cast<double>(snap.timestep) * *run->options.timestep;
  }
  if (acol["theta"] < 0 && acol["omegaz"] >= 0) {
    if (!time) throw std::runtime_error(where + ": no ITEM: TIME and no --timestep");
    if (run->k == 0) {
      std::fill(a.theta.begin(), a.theta.end(), 0.0);
    } else {
      const double dt = *time - *shear.ptime;
      if (!(dt > 0.0)) throw std::runtime_error(where + ": time does not increase");
      for (size_t s = 0; s < a.ids.size(); ++s)
        a.theta[s] = a.ptheta[s] + 0.5 * dt * (a.pomega[s] + a.omega[s]);
    }
  }
  if (run->k > 0 && !(snap.timestep > shear.ptimestep)) {
    throw std::runtime_error(where + ": timestep does not increase (the snapshot before is " +
                             std::to_string(shear.ptimestep) + ")");
  }
  return time;
}

// The strain of the box against the first snapshot's, its direction (a step without change keeps
// the one before) and the accumulated strain.
void AdvanceShear(const DumpBox& box, int k, ShearHistory* shear, DemStep* step) {
  if (k == 0) shear->box0 = box;
  const double strain =
      0.5 * (std::log(box.Lx() / shear->box0->Lx()) - std::log(box.Ly() / shear->box0->Ly()));
  int direction = shear->direction_prev;
  if (k > 0) {
    if (strain > shear->strain_prev) direction = 1;
    if (strain < shear->strain_prev) direction = -1;
    shear->strain_acc += std::abs(strain - shear->strain_prev);
  }
  step->strain = strain;
  step->direction = direction;
}

// After the first snapshot, each grain's displacement in px, measured and affine (the box's map
// from the snapshot before to this one), and its changes of angle, pressure and energy.
void Displacements(const DemRun& run, DemStep* step) {
  if (run.k == 0) return;
  const double L = run.options.length_scale_mm, ppm = run.options.px_per_mm;
  const AtomSlots& a = run.atoms;
  const bool have_rotation = HaveRotation(run.dumps.acol);
  const BoxMap map(*run.shear.pbox, run.dumps.snap.box);
  for (int g = 0; g < run.sum.grains; ++g) {
    const int s = a.slot_of_grain[g];
    TrackRow& row = step->tables.tracks[g];
    row.has_previous = true;
    row.dx_px = (a.xu[s] - a.pxu[s]) * L * ppm;
    row.dy_px = (a.yu[s] - a.pyu[s]) * L * ppm;
    double ax = 0.0, ay = 0.0;
    map.Apply(a.pxu[s], a.pyu[s], &ax, &ay);
    row.dx_affine_px = (ax - a.pxu[s]) * L * ppm;
    row.dy_affine_px = (ay - a.pyu[s]) * L * ppm;
    if (have_rotation) {
      row.dtheta_signed = a.theta[s] - a.ptheta[s];
      row.dtheta = std::abs(*row.dtheta_signed);
    }
    if (step->have_pressure) {
      row.dpressure = a.pressure[s] - a.ppressure[s];
      row.denergy = a.pressure[s] * a.pressure[s] - a.ppressure[s] * a.ppressure[s];
    }
  }
}

// This snapshot becomes the one before.
void KeepAsPrevious(const DumpSnapshot& snap, const DemStep& step, DemRun* run) {
  AtomSlots& a = run->atoms;
  ShearHistory& shear = run->shear;
  a.pxw = a.xw;
  a.pyw = a.yw;
  a.pxu = a.xu;
  a.pyu = a.yu;
  a.ptheta = a.theta;
  a.pomega = a.omega;
  a.ppressure = a.pressure;
  shear.pbox = snap.box;
  shear.ptime = step.time;
  shear.ptimestep = snap.timestep;
  shear.strain_prev = step.strain;
  shear.direction_prev = step.direction;
}

// ---------------------------------------------------------------- contacts: forces, pressure, Z

// A side dump (contacts, walls) must have this snapshot, at the same timestep.
void CheckSideSnapshot(const DemRun& run,
                       bool read,
                       const DumpSnapshot& side,
                       const std::string& path) {
  const DumpSnapshot& snap = run.dumps.snap;
  if (!read) {
    throw std::runtime_error(path + ": ends after " + std::to_string(run.k) + " snapshots; " +
                             run.dumps.apath + " has more (" + run.where + ")");
  }
  if (side.timestep != snap.timestep) {
    throw std::runtime_error(side.Where(path) + ": timestep " + std::to_string(side.timestep) +
                             ", but " + run.where + " is timestep " +
                             std::to_string(snap.timestep));
  }
}

// The contacts dump's rows of this snapshot: pairs of atoms, closed ones (fn > 0, or overlapping
// without a force column) as candidates.
void ReadPairContacts(DemRun* run) {
  DemDumps& d = run->dumps;
  const DumpSnapshot& csnap = d.csnap;
  const std::string& cpath = d.cpath;
  const AtomSlots& a = run->atoms;
  const int k = run->k;
  CheckSideSnapshot(*run, d.contact_next.get(), csnap, cpath);
  const std::string cwhere = csnap.Where(cpath);
  run->sum.contact_rows_read += static_cast<long long>(csnap.rows);
  d.ccol = Resolve(csnap, cpath, DemContactKeys(), run->options.contact_columns,
                   k == 0 ? nullptr : &d.ccol);
  const Columns& ccol = d.ccol;
  if (ccol["a"] < 0 || ccol["b"] < 0) {
    throw std::runtime_error(
        cwhere + ": needs columns for keys a and b (atom ids; columns: " + ColumnList(csnap) + ")");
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
      const auto it = a.slot_of.find(static_cast<int64_t>(idv));
      if (idv != std::floor(idv) || it == a.slot_of.end()) {
        throw std::runtime_error(cpath + ": snapshot " + std::to_string(k) + ", line " +
                                 std::to_string(csnap.first_row_line + r) + ": atom id " +
                                 Fmt(idv) + " is not in " + d.apath);
      }
      (e == 0 ? sa : sb) = it->second;
    }
    if (sa == sb) {
      throw std::runtime_error(cpath + ": snapshot " + std::to_string(k) + ", line " +
                               std::to_string(csnap.first_row_line + r) + ": atom " +
                               std::to_string(a.ids[sa]) + " in contact with itself");
    }
    if (a.is_wall[sa] && a.is_wall[sb]) continue;
    double dx = a.xw[sb] - a.xw[sa], dy = a.yw[sb] - a.yw[sa];
    MinimalImage(d.snap.box, &dx, &dy);
    const double sep = std::sqrt(dx * dx + dy * dy);
    ContactCandidate c;
    c.dist = cdist >= 0 ? csnap.At(r, cdist) : sep;
    c.gap = c.dist - a.rad[sa] - a.rad[sb];
    if (cfn >= 0) {
      c.fn = csnap.At(r, cfn);
    } else if (vec_n) {
      const double fx = csnap.At(r, cfnx), fy = csnap.At(r, cfny);
      // The force on a; repulsive (compressive, > 0) when it points away from b.
      c.fn = (fx * dx + fy * dy > 0.0 ? -1.0 : 1.0) * std::sqrt(fx * fx + fy * fy);
    }
    const bool open = c.fn ? !(*c.fn > 0.0) : !(c.gap < 0.0);
    if (open) {
      ++run->sum.contact_rows_open;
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
    if (a.is_wall[sa]) std::swap(sa, sb);
    if (a.is_wall[sb]) {
      c.a = a.grain_of[sa];
      c.b = -1;
      c.wall_atom = sb;
      c.wall = NearestWall(d.snap.box, a.xw[sb], a.yw[sb]);
    } else {
      c.a = std::min(a.grain_of[sa], a.grain_of[sb]);
      c.b = std::max(a.grain_of[sa], a.grain_of[sb]);
    }
    run->cands.push_back(c);
  }
}

// Mesh walls: the grain and the force on it; the wall's side from the normal force's direction
// (it pushes the grain away from the wall), or the nearest box edge.
void ReadWallContacts(DemRun* run) {
  DemDumps& d = run->dumps;
  const DumpSnapshot& wsnap = d.wsnap;
  const std::string& wpath = d.wpath;
  const AtomSlots& a = run->atoms;
  const int k = run->k;
  CheckSideSnapshot(*run, d.walls->Next("ENTRIES", &d.wsnap, &d.wall_names), wsnap, wpath);
  const std::string wwhere = wsnap.Where(wpath);
  d.wcol =
      Resolve(wsnap, wpath, DemWallKeys(), run->options.wall_columns, k == 0 ? nullptr : &d.wcol);
  const Columns& wcol = d.wcol;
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
    const auto it = a.slot_of.find(static_cast<int64_t>(idv));
    if (idv != std::floor(idv) || it == a.slot_of.end() || a.is_wall[it->second]) {
      throw std::runtime_error(wpath + ": snapshot " + std::to_string(k) + ", line " +
                               std::to_string(wsnap.first_row_line + r) + ": atom id " + Fmt(idv) +
                               " is not a grain of " + d.apath);
    }
    const int s = it->second;
    ContactCandidate c;
    c.a = a.grain_of[s];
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
      ++run->sum.contact_rows_open;
      continue;
    }
    if (nx == 0.0 && ny == 0.0) {
      c.wall = NearestWall(d.snap.box, a.xw[s], a.yw[s]);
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
    run->cands.push_back(c);
  }
}

// Sorted by pair (walls by wall atom or side), each pair once.
void DedupeContacts(std::vector<ContactCandidate>* cands, DemImportSummary* sum) {
  auto key = [](const ContactCandidate& c) {
    return std::make_tuple(c.a, c.b, c.b < 0 ? c.wall_atom : 0);
  };
  std::sort(cands->begin(), cands->end(),
            [&](const ContactCandidate& p, const ContactCandidate& q) { return key(p) < key(q); });
  const size_t before = cands->size();
  cands->erase(std::unique(cands->begin(), cands->end(),
                           [&](const ContactCandidate& p, const ContactCandidate& q) {
                             return key(p) == key(q);
                           }),
               cands->end());
  sum->duplicate_pairs += static_cast<long long>(before - cands->size());
}

// Pressure from the contact forces when the dump has no stress (Love-Weber).
void PressureFromContacts(DemRun* run) {
  const DemDumps& d = run->dumps;
  if (!(d.acol["sxx"] < 0 && (d.contacts || d.walls))) return;
  AtomSlots& a = run->atoms;
  for (int g = 0; g < run->sum.grains; ++g) a.pressure[a.slot_of_grain[g]] = 0.0;
  for (const ContactCandidate& c : run->cands) {
    if (!c.fn) continue;
    const double overlap = -c.gap;
    for (int e = 0; e < 2; ++e) {
      const int g = e == 0 ? c.a : c.b;
      if (g < 0) continue;
      const int s = a.slot_of_grain[g];
      const double l = a.rad[s] - 0.5 * overlap;
      a.pressure[s] += *c.fn * l / (2.0 * kPi * a.rad[s] * a.rad[s]) * run->options.pressure_scale;
    }
  }
}

// The step row: strain, direction, reversal, Z and the contact counts.
void FillStepRow(DemRun* run, DemStep* step) {
  const DemImportOptions& o = run->options;
  const int k = run->k, ng = run->sum.grains;
  std::vector<GrainContact> gcs;
  gcs.reserve(run->cands.size());
  for (const ContactCandidate& c : run->cands) {
    GrainContact gc;
    gc.a = c.a;
    gc.b = c.b;
    gc.wall = c.wall;
    gc.gap_px = c.gap * o.length_scale_mm * o.px_per_mm;
    gcs.push_back(gc);
  }
  step->coordination = ComputeCoordination(ng, gcs);
  const Coordination& coordination = step->coordination;

  StepRow& st = step->tables.step;
  st.step = k;
  st.strain = step->strain;
  st.strain_accumulated = run->shear.strain_acc;
  st.direction = step->direction;
  st.reversal = k > 1 && step->direction != run->shear.direction_prev;
  st.z = coordination.z;
  st.grains = ng;
  st.matched = k > 0 ? ng : 0;
  st.new_tracks = k > 0 ? 0 : ng;
  st.rattlers = coordination.rattlers;
  st.affine_source = k > 0 ? AffineSource::kBox : AffineSource::kNone;
  for (const ContactCandidate& c : run->cands) {
    (c.b >= 0 ? st.pair_contacts : st.wall_contacts)++;
  }
  run->sum.pair_contacts += st.pair_contacts;
  run->sum.wall_contacts += st.wall_contacts;
  if (coordination.z) {
    run->z_sum += *coordination.z;
    ++run->sum.z_snapshots;
  }
}

// The contact rows in N and px, and per grain the sum of the force magnitudes and the
// force-based pressure sum F_n / (2 pi R).
void ContactRowsAndForces(const DemRun& run, DemStep* step) {
  const DemImportOptions& o = run.options;
  const double L = o.length_scale_mm, ppm = o.px_per_mm;
  const AtomSlots& a = run.atoms;
  const Columns& ccol = run.dumps.ccol;
  const int ng = run.sum.grains;
  step->have_forces =
      (run.dumps.contacts && (ccol["fn"] >= 0 || (ccol["fnx"] >= 0 && ccol["fny"] >= 0))) ||
      run.dumps.walls.has_value();
  step->force_sum.assign(ng, 0.0);
  step->force_pressure.assign(ng, 0.0);
  std::vector<ContactRow>& rows = step->tables.contacts;
  rows.reserve(run.cands.size());
  for (const ContactCandidate& c : run.cands) {
    ContactRow row;
    row.step = run.k;
    row.grain_a = static_cast<int>(a.ids[a.slot_of_grain[c.a]]);
    row.grain_b = c.b >= 0 ? static_cast<int>(a.ids[a.slot_of_grain[c.b]]) : -1;
    row.wall = c.wall;
    row.gap_px = c.gap * L * ppm;
    if (c.fn) row.normal_N = *c.fn * o.force_scale_N;
    if (c.ft) row.tangential_N = *c.ft * o.force_scale_N;
    rows.push_back(row);
    if (c.fn) {
      const double f = std::hypot(*c.fn, c.ft.value_or(0.0)) * o.force_scale_N;
      for (int g : {c.a, c.b}) {
        if (g < 0) continue;
        const double r_m = a.rad[a.slot_of_grain[g]] * L * 1e-3;
        step->force_sum[g] += f;
        step->force_pressure[g] += *c.fn * o.force_scale_N / (2.0 * kPi * r_m);
      }
    }
  }
  // Contact rows by track id: atom ids sort as grain indices do (both in id order).
}

// ---------------------------------------------------------------- write: tables and energy.csv

// The grains' distinct radii (within 1e-6 relative), ascending: their size classes.
std::vector<double> DistinctRadii(const AtomSlots& a, int grains) {
  std::vector<double> distinct;
  for (int g = 0; g < grains; ++g) {
    const double r = a.rad[a.slot_of_grain[g]];
    if (std::find_if(distinct.begin(), distinct.end(),
                     [&](double v) { return std::abs(v - r) <= 1e-6 * r; }) == distinct.end()) {
      distinct.push_back(r);
    }
  }
  std::sort(distinct.begin(), distinct.end());
  return distinct;
}

// The track rows in px: positions, size class, angle, pressure and energy, contacts and forces
// (the displacements: Displacements).
void TrackRows(const DemRun& run, DemStep* step) {
  const DemImportOptions& o = run.options;
  const double L = o.length_scale_mm, ppm = o.px_per_mm;
  const AtomSlots& a = run.atoms;
  const std::vector<double>& distinct_radii = a.distinct_radii;
  const Coordination& coordination = step->coordination;
  const bool have_rotation = HaveRotation(run.dumps.acol);
  const int k = run.k, ng = run.sum.grains;
  std::vector<TrackRow>& tracks = step->tables.tracks;
  tracks.resize(ng);
  for (int g = 0; g < ng; ++g) {
    const int s = a.slot_of_grain[g];
    TrackRow& row = tracks[g];
    row.step = k;
    row.grain_id = static_cast<int>(a.ids[s]);
    GrainRecord& gr = row.grain;
    gr.id = static_cast<int>(a.ids[s]);
    gr.x_px = a.xu[s] * L * ppm;
    gr.y_px = a.yu[s] * L * ppm;
    gr.radius_px = a.rad[s] * L * ppm;
    gr.size_class = 0;
    if (distinct_radii.size() <= 4) {
      for (size_t i = 0; i < distinct_radii.size(); ++i)
        if (std::abs(distinct_radii[i] - a.rad[s]) <= 1e-6 * a.rad[s])
          gr.size_class = static_cast<int>(i);
    } else {
      gr.size_class = a.rad[s] > 0.5 * (distinct_radii.front() + distinct_radii.back()) ? 1 : 0;
    }
    if (have_rotation) {
      double th = std::fmod(a.theta[s], kPi);
      if (th < 0.0) th += kPi;
      gr.theta_rad = th;
    }
    if (step->have_pressure) {
      gr.pressure = a.pressure[s];
      gr.energy = a.pressure[s] * a.pressure[s];
      step->energy_total += *gr.energy;
      step->pressure_area += a.pressure[s] * kPi * a.rad[s] * a.rad[s];
    }
    row.contacts = coordination.contacts[g];
    row.rattler = coordination.contacts[g] < 2;
    if (step->have_forces) {
      row.force_sum_N = step->force_sum[g];
      row.force_pressure_N_per_m = step->force_pressure[g];
    }
  }
}

// The snapshot's energy.csv row: strain, energy and mean pressure, reversal, Z, and the box's own
// origin and edges in mm (x_mm = simulation x x length scale), so a snapshot can be drawn
// (fringe synth scene --from-dem).
std::string EnergyRow(const DemRun& run, const DemStep& step) {
  const DumpSnapshot& snap = run.dumps.snap;
  const double L = run.options.length_scale_mm;
  const std::optional<double>& z = step.coordination.z;
  std::string energy_row = std::to_string(run.k) + "," + std::to_string(snap.timestep) + "," +
                           Fmt(run.shear.strain_acc) + "," + Fmt(step.strain) + ",";
  if (step.have_pressure) {
    energy_row +=
        Fmt(step.energy_total) + "," + Fmt(step.pressure_area / (snap.box.Lx() * snap.box.Ly()));
  } else {
    energy_row += ",";
  }
  const double xlo =
      snap.box.CentreX() - 0.5 * snap.box.Lx() - (snap.box.triclinic ? 0.5 * snap.box.xy : 0.0);
  const double ylo = snap.box.CentreY() - 0.5 * snap.box.Ly();
  energy_row += std::string(",") + (step.tables.step.reversal ? "1" : "0") + "," +
                (z ? Fmt(*z) : "") + "," + Fmt(xlo * L) + "," + Fmt(ylo * L) + "," +
                Fmt(snap.box.Lx() * L) + "," + Fmt(snap.box.Ly() * L) + "," +
                Fmt((snap.box.triclinic ? snap.box.xy : 0.0) * L) + "\n";
  return energy_row;
}

// ---------------------------------------------------------------- the stages, per snapshot

// The atoms snapshot just read, with its contacts, as one step of the tables.
void ImportSnapshot(DemRun* run) {
  DemDumps& d = run->dumps;
  // Read and unwrap.
  ReadAtomsSnapshot(run);
  ReadAtoms(run);
  DemStep step;
  step.time = TimeAndRotation(run);

  // Contacts of this snapshot.
  run->cands.clear();
  if (d.contacts) ReadPairContacts(run);
  if (d.walls) ReadWallContacts(run);
  DedupeContacts(&run->cands, &run->sum);
  PressureFromContacts(run);
  step.have_pressure = d.acol["sxx"] >= 0 || d.contacts.has_value() || d.walls.has_value();
  d.ReadNextContacts();  // the next snapshot's, while this one is written

  // The step.
  AdvanceShear(d.snap.box, run->k, &run->shear, &step);
  FillStepRow(run, &step);
  ContactRowsAndForces(*run, &step);
  if (run->k == 0) run->atoms.distinct_radii = DistinctRadii(run->atoms, run->sum.grains);
  TrackRows(*run, &step);
  Displacements(*run, &step);
  std::string energy_row = EnergyRow(*run, step);
  run->out.Add(run->k, std::move(step.tables), std::move(energy_row));
  KeepAsPrevious(d.snap, step, run);
}

}  // namespace

DemImportSummary ImportDem(const DemImportOptions& options, const std::string& out_dir) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  DemRun run(options, out_dir);
  DemDumps& d = run.dumps;
  DemImportSummary& sum = run.sum;
  d.ReadNextContacts();
  for (; d.atoms.Next("ATOMS", &d.snap, &d.atom_names); ++run.k) ImportSnapshot(&run);
  const int k = run.k;
  if (k == 0) throw std::runtime_error(d.apath + ": no snapshot (an empty dump)");
  run.out.Finish();
  if (d.walls && d.walls->Next("ENTRIES", &d.wsnap, &d.wall_names)) {
    throw std::runtime_error(d.wsnap.Where(d.wpath) + ": more snapshots than " + d.apath + " (" +
                             std::to_string(k) + ")");
  }
  if (d.contacts && d.contact_next.get()) {
    throw std::runtime_error(d.csnap.Where(d.cpath) + ": more snapshots than " + d.apath + " (" +
                             std::to_string(k) + ")");
  }
  sum.snapshots = k;
  if (sum.z_snapshots > 0) sum.z_mean = run.z_sum / sum.z_snapshots;
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  run.out.Commit(sum.ToJson(options).dump(1) + "\n");
  return sum;
}

}  // namespace fringe
