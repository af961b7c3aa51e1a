// fringe avalanches: global and local avalanches and their statistics (docs/avalanches.md).
//   fringe avalanches --tracks T.csv --contacts C.csv --steps S.csv --out DIR [--config C.json]
//   fringe avalanches global --energy E.csv --out DIR [--threshold P | --threshold-quantile q]
//                            [--reversal-exclusion k] [--config C.json]
// Everything is computed before anything is written; each file is written atomically.
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "avalanche/analysis.h"
#include "pipeline/avalanche_stage.h"
#include "util/numeric_table.h"

namespace fringe {
namespace {

using nlohmann::json;

void PrintSummary(const AvalancheAnalysis& a, const std::string& dir, double seconds) {
  std::printf(
      "global     %zu avalanches (threshold %.6g; %d near reversals and %d at the end "
      "dropped)\n",
      a.global.avalanches.size(), a.global.threshold, a.global.excluded_reversal,
      a.global.censored);
  for (const DataSetStats& d : a.stats) {
    std::printf("%-22s %6zu", d.name.c_str(), d.avalanches);
    for (const QuantityStats& q : d.quantities) {
      if (q.fit.ok) {
        std::printf("  %s alpha %.3f +- %.3f (x_min %.4g, gof p %.2f)", q.name.c_str(),
                    q.fit.exponent, q.fit.exponent_se, q.fit.xmin, q.fit.gof_p);
        for (const std::string& flag : q.fit.flags) {
          if (flag == "small_tail") std::printf(" [small_tail: %zu points]", q.fit.n_tail);
        }
      } else {
        std::printf("  %s: %s", q.name.c_str(), q.fit.flags.empty() ? "-" : q.fit.flags[0].c_str());
      }
    }
    std::printf("\n");
  }
  std::printf("wrote      %s (%.2f s)\n", dir.c_str(), seconds);
}

CLI::Option* AddPresetOption(CLI::App& app, std::string& preset) {
  return app
      .add_option("--preset", preset,
                  "thresholds to start from: fringe (default; relative to the run's median "
                  "change), paper_experiment (the paper's, on G2), paper_simulation (the "
                  "paper's DEM ones); the config's keys override it")
      ->check(CLI::IsMember({"fringe", "paper_experiment", "paper_simulation"}));
}

}  // namespace

int RunAvalanches(int argc, char** argv) {
  CLI::App app(
      "Global and local avalanches of a run and their statistics (docs/avalanches.md). "
      "'fringe avalanches global --energy E.csv ...' analyses a plain energy signal.",
      argv[0]);
  std::string tracks, contacts, steps, out, config_path;
  app.add_option("--tracks", tracks, "tracks.csv (one row per grain per step)")->required();
  app.add_option("--contacts", contacts, "contacts.csv (grain pairs per step)")->required();
  app.add_option("--steps", steps, "steps.csv (strain, reversal, Z per step)")->required();
  app.add_option("--out", out, "output folder")->required();
  app.add_option("--config", config_path, "thresholds, columns, statistics (JSON)");
  std::string preset;
  auto* preset_option = AddPresetOption(app, preset);
  return RunCommand(app, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const AvalancheCommandConfig config = LoadAvalancheConfig(
        config_path, preset_option->count() ? std::optional<std::string>(preset) : std::nullopt);
    const size_t rows = static_cast<size_t>(config.max_table_rows);
    const Table t = ReadCsv(tracks, TrackColumnsNeeded(config.analysis), rows);
    const Table c = ReadCsv(contacts, {"step", "grain_a", "grain_b"}, rows);
    const Table s = ReadCsv(steps, {"step", "strain", "strain_accumulated", "reversal", "z"}, rows);
    const AvalancheAnalysis a = AnalyzeRun(t, c, s, config.analysis);
    const json inputs = {{"tracks", tracks}, {"contacts", contacts}, {"steps", steps}};
    WriteAvalancheOutputs(out, a, config, inputs);
    PrintSummary(a, out,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  });
}

int RunAvalanchesGlobal(int argc, char** argv) {
  CLI::App app(
      "Global avalanches of an energy signal: a CSV with strain (the monotone strain "
      "coordinate), energy, and optional reversal (1 on reversal steps) and z columns.",
      argv[0]);
  std::string energy, out, config_path;
  double threshold = 0.0, quantile = 0.0;
  int exclusion = 1;
  app.add_option("--energy", energy, "energy.csv: strain,energy[,reversal][,z]")->required();
  app.add_option("--out", out, "output folder")->required();
  auto* th = app.add_option("--threshold", threshold, "absolute power threshold P_th >= 0")
                 ->check(CLI::NonNegativeNumber);
  auto* q = app.add_option("--threshold-quantile", quantile,
                           "P_th as this quantile of the positive P samples, in [0, 1)")
                ->check(CLI::Range(0.0, 0.999999999));
  th->excludes(q);
  auto* k = app.add_option("--reversal-exclusion", exclusion,
                           "drop avalanches within k steps of a reversal (default 1)")
                ->check(CLI::Range(0, 1000000));
  app.add_option("--config", config_path, "thresholds and statistics (JSON); flags override it");
  std::string preset;
  auto* preset_option = AddPresetOption(app, preset);
  return RunCommand(app, argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    AvalancheCommandConfig config = LoadAvalancheConfig(
        config_path, preset_option->count() ? std::optional<std::string>(preset) : std::nullopt);
    if (th->count()) {
      config.analysis.global.threshold = threshold;
      config.analysis.global.threshold_quantile = -1.0;
    }
    if (q->count()) config.analysis.global.threshold_quantile = quantile;
    if (k->count()) config.analysis.global.reversal_exclusion_steps = exclusion;
    config.analysis.criteria.clear();  // a signal has no grains
    const Table e = ReadCsv(energy, {"strain", "energy", "reversal", "z"},
                            static_cast<size_t>(config.max_table_rows));
    const AvalancheAnalysis a = AnalyzeSignal(GlobalSignalFromTable(e), config.analysis);
    WriteAvalancheOutputs(out, a, config, json{{"energy", energy}});
    PrintSummary(a, out,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  });
}

}  // namespace fringe
