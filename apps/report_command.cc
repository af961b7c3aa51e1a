// fringe report DIR: the avalanche analysis and report.html of a folder of tables, the same
// report code as fringe process. For a simulation (DIR/import.json from fringe import dem) it
// says so and gives the run's units; for fringe track's tables (DIR/summary.json) it gives the
// tracking summary.
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "pipeline/avalanche_stage.h"
#include "pipeline/html_report.h"
#include "util/json_reader.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

std::string Text(const json& j) { return j.is_string() ? j.get<std::string>() : j.dump(); }

std::string Number(const json& j, const char* format = "%.4g") {
  if (!j.is_number()) return "–";
  char buf[48];
  std::snprintf(buf, sizeof(buf), format, j.get<double>());
  return buf;
}

// import.json (fringe import dem) as the report reads it: its schema and the keys the summary
// shows, each present (a broken file is refused here, before anything is written, rather than
// met half-way through the report).
void CheckImportSummary(const json& meta, const std::string& path) {
  JsonObjectReader r(meta, "", path);
  const std::string schema = r.RequiredString("schema");
  if (schema != "fringe.dem_import/1") {
    r.Fail("schema", "= \"" + schema + "\": must be \"fringe.dem_import/1\"");
  }
  JsonObjectReader inputs(r.Required("inputs"), r.PointerOf("inputs"), path);
  inputs.RequiredString("atoms");
  inputs.RequiredString("contacts");
  for (const char* key : {"snapshots", "grains", "wall_atoms", "pair_contacts", "wall_contacts"}) {
    r.RequiredNumber(key, Bounds::AtLeast(0.0));
  }
  for (const char* key : {"positions", "rotation", "pressure"}) r.Required(key);
  JsonObjectReader units(r.Required("units"), r.PointerOf("units"), path);
  for (const char* key : {"length_scale_mm", "force_scale_N", "pressure_scale"}) {
    units.RequiredNumber(key, Bounds::Positive());
  }
  units.RequiredString("pressure");
  units.RequiredString("energy");
}

}  // namespace

int RunReport(int argc, char** argv) {
  CLI::App app(
      "The avalanche analysis and report.html of a folder of tables: a simulation imported by "
      "fringe import dem, or fringe track's output. Writes DIR/avalanches/ and DIR/report.html.",
      argv[0]);
  std::string dir, config_path, preset, out;
  app.add_option("dir", dir, "folder with tracks.csv, contacts.csv, steps.csv")->required();
  app.add_option("--config", config_path, "avalanche config JSON (fringe avalanches --config)");
  app.add_option("--preset", preset,
                 "avalanche preset: fringe (default), paper_experiment, paper_simulation");
  app.add_option("--out", out, "the report (default DIR/report.html)");
  return RunCommand(app, argc, argv, [&] {
    for (const char* name : {"tracks.csv", "contacts.csv", "steps.csv"}) {
      if (!fs::is_regular_file(fs::path(dir) / name)) {
        throw std::runtime_error(dir + ": no " + name +
                                 " (run fringe import dem or fringe track into it first)");
      }
    }
    json config = config_path.empty() ? json::object() : LoadJsonFile(config_path);
    if (!config.is_object()) throw std::runtime_error(config_path + ": not a JSON object");
    if (!preset.empty()) config["preset"] = preset;
    const std::string import_path = (fs::path(dir) / "import.json").string();
    const std::string summary_path = (fs::path(dir) / "summary.json").string();
    const bool simulation = fs::exists(import_path);
    const json meta = simulation                 ? LoadJsonFile(import_path)
                      : fs::exists(summary_path) ? LoadJsonFile(summary_path)
                                                 : json::object();
    if (simulation) CheckImportSummary(meta, import_path);
    if (!meta.is_object()) throw std::runtime_error(summary_path + ": not a JSON object");
    if (out.empty()) out = (fs::path(dir) / "report.html").string();

    // A table the analysis refuses refuses the report too, before anything is written.
    const AvalancheStageResult aval =
        RunAvalancheStage(dir + "/tracks.csv", dir + "/contacts.csv", dir + "/steps.csv", config,
                          config_path.empty() ? "--preset" : config_path, dir + "/avalanches");

    HtmlReport report(std::string("Fringe report: ") + (simulation ? "simulation " : "") + dir);
    report.Heading("Summary");
    std::vector<std::vector<std::string>> rows = {{"quantity", "value"}};
    if (simulation) {
      const json& u = meta["units"];
      rows.push_back({"source", "simulation: " + Text(meta["inputs"]["atoms"]) +
                                    (meta["inputs"]["contacts"].get<std::string>().empty()
                                         ? ""
                                         : " + " + Text(meta["inputs"]["contacts"])) +
                                    " (fringe import dem)"});
      rows.push_back({"shear steps (snapshots)", Text(meta["snapshots"])});
      rows.push_back(
          {"grains / wall atoms", Text(meta["grains"]) + " / " + Text(meta["wall_atoms"])});
      rows.push_back({"contacts (pairs / walls, all steps)",
                      Text(meta["pair_contacts"]) + " / " + Text(meta["wall_contacts"])});
      rows.push_back({"mean Z (force-bearing grains)", Number(meta.value("z_mean", json()))});
      rows.push_back({"positions", Text(meta["positions"])});
      rows.push_back({"rotation", Text(meta["rotation"])});
      rows.push_back({"pressure", Text(meta["pressure"])});
      rows.push_back(
          {"units", "lengths mm (" + Number(u["length_scale_mm"]) +
                        " mm per simulation unit), forces N (" + Number(u["force_scale_N"]) +
                        " N per unit), pressure = " + Text(u["pressure"]) + " (scale " +
                        Number(u["pressure_scale"]) + "), energy = " + Text(u["energy"])});
    } else {
      rows.push_back({"source", "images (fringe track)"});
      for (const char* key : {"steps", "tracks", "grain_rows"}) {
        if (meta.contains(key)) rows.push_back({key, Text(meta[key])});
      }
    }
    report.Table(rows);
    AddAvalancheSection(&report, aval, "");
    if (!meta.empty()) {
      report.Heading(simulation ? "Import" : "Tracking summary");
      report.Preformatted(meta.dump(1));
    }
    report.Write(out);
    std::printf("source     %s\n", simulation ? "simulation" : "images");
    std::printf("wrote      %s, %s/avalanches/\n", out.c_str(), dir.c_str());
  });
}

}  // namespace fringe
