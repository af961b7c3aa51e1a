// fringe import dem --atoms atoms.dump [--contacts contacts.dump] ... --out DIR: a LAMMPS or
// LIGGGHTS run as the tables fringe track writes, plus energy.csv (tracking/dem_import.h,
// docs/simulations.md).
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <string>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "tracking/dem_import.h"

namespace fringe {

int RunImportDem(int argc, char** argv) {
  CLI::App app(
      "Read a LAMMPS / LIGGGHTS run (text dumps, gzip too: dump custom for atoms, dump local for "
      "contacts, one snapshot a shear step) and write the tables fringe track writes "
      "(tracks.csv, contacts.csv, steps.csv), energy.csv and import.json (docs/simulations.md).",
      argv[0]);
  DemImportOptions o;
  std::string out, atom_columns, contact_columns, wall_columns, wall_types;
  double timestep = 0.0;
  bool quiet = false;
  app.add_option("--atoms", o.atoms_path, "dump custom of the atoms (ITEM: ATOMS)")->required();
  app.add_option("--contacts", o.contacts_path, "dump local of the contacts (ITEM: ENTRIES)");
  app.add_option("--wall-contacts", o.wall_contacts_path,
                 "dump local of grain-wall contacts with mesh walls (LIGGGHTS compute "
                 "wall/gran/local): the grain's atom id and the force on it");
  app.add_option("--wall-columns", wall_columns,
                 "KEY=COLUMN,... for atom (the grain) fn or fnx fny, ft or ftx fty (forces on the "
                 "grain) overlap");
  app.add_option("--atom-columns", atom_columns,
                 "KEY=COLUMN,... over the defaults: id type radius x y xu yu ix iy omegaz "
                 "(LAMMPS's names), theta sxx syy sxy (no default), e.g. sxx=c_sa[1]");
  app.add_option("--contact-columns", contact_columns,
                 "KEY=COLUMN,... for a b (atom ids) fn ft (normal, tangential) fnx fny ftx fty "
                 "(force vectors on a) dist (centre distance), e.g. a=c_pl[1]");
  app.add_option("--length-scale", o.length_scale_mm,
                 "mm per simulation length unit (1000 for SI metres; default 1)");
  app.add_option("--force-scale", o.force_scale_N, "N per simulation force unit (default 1)");
  app.add_option("--pressure-scale", o.pressure_scale,
                 "factor on the grain pressures, simulation units (default 1)");
  app.add_option("--px-per-mm", o.px_per_mm,
                 "scale of the px columns (x, y, radius, dx, ...); default 1: px = mm");
  app.add_option("--timestep", timestep,
                 "simulation time per timestep, to integrate omegaz when the dump has no TIME");
  app.add_option("--wall-types", wall_types, "atom types that are walls, e.g. 3 or 3,4");
  app.add_option("--out", out, "folder for the tables (created if missing)")->required();
  app.add_flag("--quiet", quiet, "print only the summary");
  return RunCommand(app, argc, argv, [&] {
    o.atom_columns = ParseDemColumns(atom_columns, "--atom-columns", DemAtomKeys());
    o.contact_columns = ParseDemColumns(contact_columns, "--contact-columns", DemContactKeys());
    o.wall_columns = ParseDemColumns(wall_columns, "--wall-columns", DemWallKeys());
    if (app.count("--timestep")) o.timestep = timestep;
    if (!wall_types.empty()) {
      std::stringstream ss(wall_types);
      std::string item;
      while (std::getline(ss, item, ',')) {
        size_t used = 0;
        int t = 0;
        try {
          t = std::stoi(item, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != item.size()) {
          throw std::invalid_argument("--wall-types: '" + item + "' is not an integer type");
        }
        o.wall_types.push_back(t);
      }
    }
    o.Check();
    const bool created = !std::filesystem::exists(out);
    std::error_code error;
    std::filesystem::create_directories(out, error);
    if (error) throw std::runtime_error(out + ": cannot create the folder: " + error.message());
    try {
      const DemImportSummary s = ImportDem(o, out);
      std::printf("snapshots  %d (shear steps), %d grains, %d wall atoms, %lld atom rows\n",
                  s.snapshots, s.grains, s.wall_atoms, s.rows_read);
      std::printf("contacts   %lld pairs, %lld walls over all steps (%lld open rows dropped)",
                  s.pair_contacts, s.wall_contacts, s.contact_rows_open);
      if (s.z_snapshots > 0) {
        std::printf("; mean Z %.3f\n", s.z_mean);
      } else {
        std::printf("; no force-bearing grains\n");
      }
      if (!quiet) {
        std::printf("positions  %s\nrotation   %s\npressure   %s\n", s.positions.c_str(),
                    s.rotation.c_str(), s.pressure.c_str());
      }
      std::printf("wrote      %s/{tracks,contacts,steps,energy}.csv, import.json\n", out.c_str());
      std::printf("time       %.3f s\n", s.seconds);
    } catch (...) {
      if (created) std::filesystem::remove(out, error);  // only if still empty
      throw;
    }
  });
}

}  // namespace fringe
