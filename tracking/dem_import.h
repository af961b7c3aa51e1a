// A DEM run (LAMMPS / LIGGGHTS dumps, tracking/dem_dump.h) as the tables `fringe track` writes
// (tracks.csv, contacts.csv, steps.csv: tracking/tables.h) plus energy.csv, so `fringe
// avalanches` runs on a simulation unchanged (docs/simulations.md). One snapshot is one
// shear step; grain ids are the atom ids.
#ifndef FRINGE_TRACKING_DEM_IMPORT_H_
#define FRINGE_TRACKING_DEM_IMPORT_H_

#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace fringe {

struct DemImportOptions {
  std::string atoms_path;     // dump custom, one snapshot per shear step (required)
  std::string contacts_path;  // dump local of the same snapshots (optional)
  // dump local of grain-wall contacts with mesh walls (LIGGGHTS compute wall/gran/local), the
  // same snapshots (optional): one row per contact, the grain's atom id and the force on it.
  std::string wall_contacts_path;
  // Key -> dump column name, over the defaults (DemAtomKeys / DemContactKeys / DemWallKeys).
  std::map<std::string, std::string> atom_columns, contact_columns, wall_columns;
  double length_scale_mm = 1.0;  // mm per simulation length unit (1000 for SI metres), > 0
  double force_scale_N = 1.0;    // N per simulation force unit, > 0
  double pressure_scale = 1.0;   // multiplies the grain pressures (simulation units), > 0
  double px_per_mm = 1.0;        // the px columns (x, y, radius, dx, ...) = mm x px_per_mm, > 0
  // Simulation time per timestep, to integrate omegaz when the dump has no ITEM: TIME (> 0).
  std::optional<double> timestep;
  std::vector<int> wall_types;  // atoms of these types are walls, not grains

  void Check() const;  // throws std::invalid_argument naming the option and its bound
};

// The keys and their default column names: LAMMPS's own names where it has them.
const std::map<std::string, std::string>& DemAtomKeys();
const std::map<std::string, std::string>& DemContactKeys();
const std::map<std::string, std::string>& DemWallKeys();
// "K=NAME,K=NAME" -> map; throws std::invalid_argument naming `flag` and the bad entry or an
// unknown key (listing the keys).
std::map<std::string, std::string> ParseDemColumns(const std::string& text,
                                                   const std::string& flag,
                                                   const std::map<std::string, std::string>& keys);

struct DemImportSummary {
  int snapshots = 0;
  int grains = 0, wall_atoms = 0;
  long long pair_contacts = 0, wall_contacts = 0;
  long long rows_read = 0, contact_rows_read = 0, contact_rows_open = 0;  // open: fn <= 0
  long long duplicate_pairs = 0;  // a pair listed twice in one snapshot (kept once)
  double z_mean = 0.0;            // over snapshots with a Z
  int z_snapshots = 0;
  std::string positions;  // "xu yu", "x y + image flags", "x y unwrapped by continuity"
  std::string rotation;   // "theta", "omegaz integrated (trapezoid)", "none"
  std::string pressure;   // "per-atom stress", "contact forces (Love-Weber)", "none"
  double seconds = 0.0;
  nlohmann::json ToJson(const DemImportOptions& options) const;
};

// Reads the dumps and writes DIR/tracks.csv, contacts.csv, steps.csv, energy.csv and
// import.json, all or nothing (temporary files renamed at the end; an error leaves none). DIR
// must exist. Errors (std::runtime_error) name the file, the snapshot and the line.
DemImportSummary ImportDem(const DemImportOptions& options, const std::string& out_dir);

}  // namespace fringe

#endif  // FRINGE_TRACKING_DEM_IMPORT_H_
