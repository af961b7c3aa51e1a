// The target: `fringe import dem` of 8000 snapshots x 1000 atoms in at most 30 s. The dumps are
// written once per size into the temp folder (not timed): a LAMMPS-like run with the sample's
// columns (12 per atom at %.15g, ~2 contacts per atom with 6 columns), a square lattice in a
// periodic box sheared by 0.25 % per snapshot, with jitter, rotations and stresses. Baseline in
// the same process: reading the same bytes and finding their lines (zlib's gzread + memchr), the
// floor any parser stands on. The figure is import time / read time.
#include <benchmark/benchmark.h>
#include <zlib.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "tracking/dem_import.h"

namespace fringe {
namespace {

void Put(double v, std::string* out) {
  char buf[32];
  const int n = std::snprintf(buf, sizeof(buf), "%.15g", v);
  out->append(buf, static_cast<size_t>(n));
  out->push_back(' ');
}

struct DumpFiles {
  std::string dir, atoms, contacts;
  size_t bytes = 0;
};

// The dumps of `snapshots` x `atoms`, made once.
const DumpFiles& Files(int snapshots, int atoms) {
  static std::vector<std::pair<std::pair<int, int>, DumpFiles>> made;
  for (const auto& [key, files] : made)
    if (key == std::make_pair(snapshots, atoms)) return files;
  DumpFiles f;
  f.dir = (std::filesystem::temp_directory_path() /
           ("fringe_dem_bench_" + std::to_string(snapshots) + "x" + std::to_string(atoms)))
              .string();
  std::filesystem::create_directories(f.dir);
  f.atoms = f.dir + "/atoms.dump";
  f.contacts = f.dir + "/contacts.dump";
  if (!std::filesystem::exists(f.contacts)) {
    const int side = static_cast<int>(std::ceil(std::sqrt(atoms)));
    const double r = 0.00635, a = 2 * r * 0.999, l0 = side * a;
    std::mt19937 rng(1);
    std::normal_distribution<double> jitter(0.0, 1e-5);
    std::ofstream fa(f.atoms + ".tmp"), fc(f.contacts + ".tmp");
    std::string buf;
    for (int k = 0; k < snapshots; ++k) {
      const double g = 0.0025 * (k % 80 < 40 ? k % 80 : 80 - k % 80);
      const double lx = l0 * std::exp(g), ly = l0 * std::exp(-g);
      auto header = [&](const char* kind, size_t rows, const char* columns) {
        buf += "ITEM: TIMESTEP\n" + std::to_string(6000 * k) + "\nITEM: NUMBER OF " + kind + "\n" +
               std::to_string(rows) + "\nITEM: BOX BOUNDS pp pp pp\n";
        Put(0.5 * (l0 - lx), &buf);
        Put(0.5 * (l0 + lx), &buf);
        buf += "\n";
        Put(0.5 * (l0 - ly), &buf);
        Put(0.5 * (l0 + ly), &buf);
        buf += "\n-0.00635 0.00635\nITEM: ";
        buf += kind[0] == 'A' ? "ATOMS " : "ENTRIES ";
        buf += columns;
        buf += "\n";
      };
      buf.clear();
      header("ATOMS", static_cast<size_t>(atoms),
             "id type radius x y ix iy omegaz v_theta c_sa[1] c_sa[2] c_sa[4]");
      for (int i = 0; i < atoms; ++i) {
        const double u = (i % side + 0.5) * a - 0.5 * l0, v = (i / side + 0.5) * a - 0.5 * l0;
        buf += std::to_string(i + 1) + " 1 0.00635 ";
        Put(0.5 * l0 + u * std::exp(g) + jitter(rng), &buf);
        Put(0.5 * l0 + v * std::exp(-g) + jitter(rng), &buf);
        buf += "0 0 ";
        Put(jitter(rng), &buf);
        Put(1e-3 * k * jitter(rng) * 1e5, &buf);
        Put(-0.004 + jitter(rng), &buf);
        Put(-0.002 + jitter(rng), &buf);
        Put(jitter(rng), &buf);
        buf.back() = '\n';
      }
      fa << buf;
      buf.clear();
      header("ENTRIES", static_cast<size_t>(2 * atoms),
             "c_pl[1] c_pl[2] c_pf[1] c_pf[2] c_pf[3] c_pf[4]");
      for (int i = 0; i < atoms; ++i) {
        for (int e = 0; e < 2; ++e) {
          int j = e == 0 ? i + 1 : i + side;
          if (e == 0 && (i + 1) % side == 0) j = i + 1 - side;
          if (j >= atoms) j = i % side;
          buf += std::to_string(i + 1) + " " + std::to_string(j + 1) + " ";
          Put(a + jitter(rng), &buf);
          Put(0.3 + 100 * jitter(rng), &buf);
          Put(jitter(rng), &buf);
          Put(jitter(rng), &buf);
          buf.back() = '\n';
        }
      }
      fc << buf;
    }
    fa.close();
    fc.close();
    std::filesystem::rename(f.atoms + ".tmp", f.atoms);
    std::filesystem::rename(f.contacts + ".tmp", f.contacts);
  }
  f.bytes = std::filesystem::file_size(f.atoms) + std::filesystem::file_size(f.contacts);
  made.push_back({{snapshots, atoms}, f});
  return made.back().second;
}

DemImportOptions Options(const DumpFiles& f) {
  DemImportOptions o;
  o.atoms_path = f.atoms;
  o.contacts_path = f.contacts;
  o.atom_columns = {
      {"theta", "v_theta"}, {"sxx", "c_sa[1]"}, {"syy", "c_sa[2]"}, {"sxy", "c_sa[4]"}};
  o.contact_columns = {{"a", "c_pl[1]"},  {"b", "c_pl[2]"},   {"dist", "c_pf[1]"},
                       {"fn", "c_pf[2]"}, {"ftx", "c_pf[3]"}, {"fty", "c_pf[4]"}};
  o.length_scale_mm = 1000;
  return o;
}

void BM_ImportDem(benchmark::State& state) {
  const DumpFiles& f = Files(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  const std::string out = f.dir + "/out";
  std::filesystem::create_directories(out);
  for (auto _ : state) {
    const DemImportSummary s = ImportDem(Options(f), out);
    benchmark::DoNotOptimize(s.rows_read);
  }
  state.counters["MB"] = static_cast<double>(f.bytes) / 1e6;
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * f.bytes));
}

// The floor: the same bytes read through zlib and split into lines.
void BM_ReadDumpBytes(benchmark::State& state) {
  const DumpFiles& f = Files(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  std::vector<char> buffer(1 << 20);
  for (auto _ : state) {
    size_t lines = 0;
    for (const std::string& path : {f.atoms, f.contacts}) {
      gzFile g = gzopen(path.c_str(), "rb");
      int n = 0;
      while ((n = gzread(g, buffer.data(), static_cast<unsigned>(buffer.size()))) > 0) {
        const char* p = buffer.data();
        const char* end = p + n;
        while ((p = static_cast<const char*>(std::memchr(p, '\n', end - p)))) {
          ++lines;
          ++p;
        }
      }
      gzclose(g);
    }
    benchmark::DoNotOptimize(lines);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * f.bytes));
}

BENCHMARK(BM_ReadDumpBytes)
    ->Args({800, 1000})
    ->Args({8000, 1000})
    ->Unit(benchmark::kSecond)
    ->Iterations(1);
BENCHMARK(BM_ImportDem)
    ->Args({800, 1000})
    ->Args({8000, 1000})
    ->Unit(benchmark::kSecond)
    ->Iterations(1);

}  // namespace
}  // namespace fringe
