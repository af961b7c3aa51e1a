#include "tests/hostile/text_corpus.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "avalanche/models.h"
#include "calibration/calibration.h"
#include "util/numeric_table.h"

namespace fringe {
namespace testing {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

void Write(const std::string& path, const std::string& bytes) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream out(path, std::ios::binary);
  out << bytes;
  if (!out) throw std::runtime_error(path + ": cannot write the corpus file");
}

json ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot read the corpus base");
  return json::parse(in);
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  if (at == std::string::npos) throw std::logic_error("corpus: '" + from + "' not in the base");
  return text.replace(at, from.size(), to);
}

// `doc` as text with `raw` (any text, JSON or not) as the value at `pointer`.
std::string WithRaw(json doc, const std::string& pointer, const std::string& raw) {
  doc[json::json_pointer(pointer)] = "@@HOSTILE@@";
  return Replace(doc.dump(1), "\"@@HOSTILE@@\"", raw);
}

// `doc` as text with the key at `pointer` given twice (first `raw`, then its own value).
std::string WithDuplicate(json doc, const std::string& pointer, const std::string& raw) {
  const json::json_pointer p(pointer);
  doc[p.parent_pointer()]["@@DUP@@"] = 0;  // '@' sorts before letters: the duplicate comes first
  return Replace(doc.dump(1), "\"@@DUP@@\": 0", "\"" + p.back() + "\": " + raw);
}

json Without(json doc, const std::string& pointer) {
  const json::json_pointer p(pointer);
  doc[p.parent_pointer()].erase(p.back());
  return doc;
}

// A JSON loader and the places in a valid document of its where each break goes.
struct JsonLoader {
  std::string name;        // folder under json/
  json base;               // a valid document
  std::string command;     // "{file}" the document, "{out}" the output folder
  std::string number;      // a number field (1e400, "NaN")
  std::string wrong_type;  // a field to give the wrong type...
  std::string wrong_raw;   // ...this one
  std::string unknown;     // a key the reader does not know ("" when it keeps any: a record)
  std::string duplicate;   // a key to give twice
  std::string required;    // a required key to leave out ("" when none is)
  bool schema = false;     // has a "schema" to get wrong
  // fringe report reads DIR/import.json: each case is a folder with the tables beside it.
  bool folder = false;
  // A sub-object read by a reader of its own, whose errors point from inside it and name it in
  // the source ("c.json (forces): /sampling"): the names drop it from the pointers.
  std::string section;
};

// One case per break for `loader`.
void AddJsonCases(const JsonLoader& l,
                  const std::string& dir,
                  const std::string& support,
                  std::vector<TextCase>* cases) {
  auto add = [&](const std::string& name, const std::string& what, const std::string& text,
                 std::vector<std::string> names) {
    TextCase c;
    c.name = l.name + "/" + name;
    if (l.folder) {
      const std::string folder = dir + "/json/" + l.name + "/" + name;
      c.file = folder + "/import.json";
      for (const char* table : {"tracks.csv", "contacts.csv", "steps.csv"}) {
        fs::create_directories(folder);
        fs::copy_file(support + "/" + table, folder + "/" + table,
                      fs::copy_options::overwrite_existing);
      }
      c.command = Replace(l.command, "{dir}", folder);
      c.out_dir = folder;
    } else {
      c.file = dir + "/json/" + l.name + "/" + name + ".json";
      c.command = Replace(l.command, "{file}", c.file);
    }
    Write(c.file, text);
    c.what = what;
    for (std::string& n : names) {
      if (!l.section.empty() && n.rfind(l.section + "/", 0) == 0) n = n.substr(l.section.size());
    }
    names.insert(names.begin(), c.file);
    c.names = names;
    cases->push_back(c);
  };
  add("not_json", "not JSON: a line of text", "this is not JSON\n", {"invalid JSON", ":1:"});
  const std::string dumped = l.base.dump(1);
  add("truncated", "valid JSON cut off halfway", dumped.substr(0, dumped.size() / 2),
      {"invalid JSON"});
  add("number_1e400", "a number beyond a double", WithRaw(l.base, l.number, "1e400"),
      {l.number, "1e400", "out of the range of a double"});
  add("nan_string", "\"NaN\" where a number is expected", WithRaw(l.base, l.number, "\"NaN\""),
      {l.number});
  add("wrong_type", "a value of the wrong type", WithRaw(l.base, l.wrong_type, l.wrong_raw),
      {l.wrong_type});
  if (!l.unknown.empty()) {
    add("unknown_key", "a key the reader does not know", WithRaw(l.base, l.unknown, "1"),
        {l.unknown, "unknown key"});
  }
  add("duplicate_key", "a key given twice (nlohmann would keep the last)",
      WithDuplicate(l.base, l.duplicate, "1"), {l.duplicate, "duplicate key"});
  if (!l.required.empty()) {
    const std::string key = json::json_pointer(l.required).back();
    add("missing_key", "a required key left out", Without(l.base, l.required).dump(1),
        {"\"" + key + "\""});
  }
  if (l.schema) {
    add("wrong_schema", "another schema", WithRaw(l.base, "/schema", "\"fringe.other/9\""),
        {"/schema", "fringe.other/9"});
  }
  // The one wrong byte of a valid file: a trailing comma.
  add("trailing_comma", "a comma after the last member", Replace(dumped, "\n}", ",\n}"),
      {"invalid JSON"});
}

TextCase CsvCase(const std::string& dir,
                 const std::string& reader,
                 const std::string& name,
                 const std::string& what,
                 const std::string& text,
                 const std::string& command,
                 std::vector<std::string> names,
                 int exit_code = 1) {
  TextCase c;
  c.name = reader + "/" + name;
  c.file = dir + "/csv/" + reader + "/" + name + (reader == "dem" ? ".dump" : ".csv");
  Write(c.file, text);
  c.what = what;
  c.command = Replace(command, "{file}", c.file);
  c.exit_code = exit_code;
  names.insert(names.begin(), c.file);
  c.names = names;
  return c;
}

std::string Crlf(const std::string& text) {
  std::string out;
  for (char ch : text) {
    if (ch == '\n') out += '\r';
    out += ch;
  }
  return out;
}

// The common breaks of a CSV table whose base is `base` (a header and rows); `number_column`
// is a numeric column of the base that the reader reads, `required_column` a column it needs.
void AddCsvCases(const std::string& dir,
                 const std::string& reader,
                 const std::string& base,
                 const std::string& command,
                 const std::string& number_column,
                 const std::string& required_column,
                 bool header_only_refused,
                 bool accepts_variants,
                 bool empty_is_missing,
                 std::vector<TextCase>* cases) {
  const std::string header = base.substr(0, base.find('\n') + 1);
  // The base's first data row with `number_column` replaced by `value` (line 2).
  auto with_value = [&](const std::string& value) {
    std::vector<std::string> names;
    size_t pos = 0;
    while (true) {
      const size_t comma = header.find_first_of(",\n", pos);
      names.push_back(header.substr(pos, comma - pos));
      if (header[comma] == '\n') break;
      pos = comma + 1;
    }
    const size_t column = std::find(names.begin(), names.end(), number_column) - names.begin();
    const size_t row_start = header.size();
    const size_t row_end = base.find('\n', row_start);
    std::string row = base.substr(row_start, row_end - row_start);
    size_t start = 0;
    for (size_t k = 0; k < column; ++k) start = row.find(',', start) + 1;
    const size_t end = std::min(row.find(',', start), row.size());
    row.replace(start, end - start, value);
    return header + row + base.substr(row_end);
  };
  // The base with the header's `required_column` named `name`.
  auto renamed = [&](const std::string& name) {
    const std::string h = "," + header;
    size_t at = h.find("," + required_column + ",");
    if (at == std::string::npos) at = h.find("," + required_column + "\n");
    return header.substr(0, at) + name + base.substr(at + required_column.size());
  };
  cases->push_back(CsvCase(dir, reader, "empty", "an empty file", "", command, {}));
  if (header_only_refused) {
    cases->push_back(
        CsvCase(dir, reader, "header_only", "a header and no rows", header, command, {}));
  }
  cases->push_back(CsvCase(dir, reader, "renamed_column", "a required column renamed",
                           renamed(required_column + "_renamed"), command,
                           {"'" + required_column + "'"}));
  for (const auto& [name, value] : std::vector<std::pair<std::string, std::string>>{
           {"nan", "nan"}, {"inf", "inf"}, {"text", "abc"}, {"empty_field", ""}}) {
    if (empty_is_missing && value.empty()) continue;  // a missing value, by design
    cases->push_back(CsvCase(dir, reader, name + "_in_number", "'" + value + "' as a number",
                             with_value(value), command, {"line 2", "'" + number_column + "'"}));
  }
  cases->push_back(CsvCase(dir, reader, "quoted_fields", "the header's names in quotes",
                           Replace(base, required_column, "\"" + required_column + "\""), command,
                           {"line 1", "quoted"}));
  {
    const size_t row_end = base.find('\n', header.size());
    const std::string row = base.substr(header.size(), row_end - header.size());
    cases->push_back(CsvCase(dir, reader, "short_row", "a row with a field too few",
                             header + row.substr(0, row.rfind(',')) + base.substr(row_end), command,
                             {"line 2"}));
  }
  if (accepts_variants) {
    cases->push_back(
        CsvCase(dir, reader, "crlf", "CRLF line ends (accepted)", Crlf(base), command, {}, 0));
    cases->push_back(CsvCase(dir, reader, "utf8_bom", "a UTF-8 byte-order mark (accepted)",
                             "\xEF\xBB\xBF" + base, command, {}, 0));
  }
}

std::string Support(const std::string& dir) { return dir + "/support"; }

}  // namespace

std::string WithOut(const std::string& command, const std::string& out) {
  std::string s = command;
  for (size_t at = s.find("{out}"); at != std::string::npos; at = s.find("{out}")) {
    s.replace(at, 5, out);
  }
  return s;
}

std::vector<TextCase> WriteTextCorpus(const std::string& dir) {
  const std::string support = Support(dir);
  fs::create_directories(support + "/frames");
  // The valid files the commands read besides the broken one.
  const json grains =
      ReadJson(std::string(FRINGE_SAMPLES_DIR) + "/experiment_small/step_00000/grains.json");
  Write(support + "/grains.json", grains.dump(1));
  const json scene = ReadJson(std::string(FRINGE_SAMPLES_DIR) + "/scene_small.json");
  Write(support + "/scene.json", scene.dump(1));
  const json manifest = {
      {"schema", "fringe.experiment/1"},
      {"px_per_mm", 6.5},
      {"steps",
       {{{"index", 0}, {"strain", 0.0}, {"direction", 1}, {"grains", "../../support/grains.json"}},
        {{"index", 1},
         {"strain", 0.0025},
         {"direction", 1},
         {"grains", "../../support/grains.json"}}}}};
  json support_manifest = manifest;
  for (json& s : support_manifest["steps"]) s["grains"] = "grains.json";
  Write(support + "/experiment.json", support_manifest.dump(1));
  SyntheticRunOptions run_options;  // a small run (seed 3): 5 x 5 grains, 60 steps
  run_options.steps = 60;
  run_options.grains_x = run_options.grains_y = 5;
  run_options.half_cycle_steps = 20;
  run_options.seed = 3;
  const SyntheticRun run = MakeSyntheticRun(run_options);
  const std::string tracks = TableToCsv(run.tracks), contacts = TableToCsv(run.contacts),
                    steps = TableToCsv(run.steps);
  Write(support + "/tracks.csv", tracks);
  Write(support + "/contacts.csv", contacts);
  Write(support + "/steps.csv", steps);
  std::vector<CalibrationPoint> points;
  for (int i = 1; i <= 20; ++i) points.push_back({0.1 * i, 3.0 * 0.1 * i, std::nullopt, ""});
  CalibrationOptions fit;
  fit.model = CalibrationModel::kLinear;
  const json calibration = CalibrationToJson(FitCalibration(points, fit));
  const json import = {
      {"schema", "fringe.dem_import/1"},
      {"source", "simulation"},
      {"inputs", {{"atoms", "atoms.dump"}, {"contacts", ""}, {"wall_contacts", ""}}},
      {"units",
       {{"length_scale_mm", 1.0},
        {"force_scale_N", 1.0},
        {"pressure_scale", 1.0},
        {"px_per_mm", 10.0},
        {"pressure", "simulation 2D pressure"},
        {"energy", "pressure^2"}}},
      {"snapshots", 60},
      {"grains", 25},
      {"wall_atoms", 0},
      {"pair_contacts", 0},
      {"wall_contacts", 0},
      {"positions", "x, y"},
      {"rotation", "theta"},
      {"pressure", "sum |f|"}};

  std::vector<TextCase> cases;
  const std::string tables = " --tracks " + support + "/tracks.csv --contacts " + support +
                             "/contacts.csv --steps " + support + "/steps.csv";
  const std::vector<JsonLoader> loaders = {
      {"scene", scene, "synth render {file} --out {out}", "/image/px_per_mm", "/image/width",
       "\"800\"", "/grains/0/colour", "/image/width", "/image/height", true, false, ""},
      {"process_config", json{{"overlays", 2}, {"detect", {{"px_per_mm", 6.5}}}},
       "process " + support + "/experiment.json --config {file} --out {out}", "/overlays",
       "/overlays", "true", "/overlay", "/overlays", "", false, false, ""},
      {"detect_config", json{{"px_per_mm", 6.5}, {"radii_px", json::array({40.0})}},
       "detect --positions " + support + "/grains.json --config {file} --out {out}/grains.json",
       "/px_per_mm", "/radii_px", "\"40\"", "/radius_px", "/px_per_mm", "", false, false, ""},
      {"avalanches_config", json{{"global", {{"threshold", 1.0}}}},
       "avalanches" + tables + " --config {file} --out {out}", "/global/threshold", "/global", "3",
       "/global/threshhold", "/global/threshold", "", false, false, ""},
      {"forces_config", json{{"forces", {{"sampling", 2}, {"rim_pad_px", 1.0}}}},
       "forces --polarized " + support + "/none.tiff --scene " + support +
           "/scene.json --config {file} --out {out}/forces.json",
       "/forces/rim_pad_px", "/forces/tangential", "\"yes\"", "/forces/samplings",
       "/forces/sampling", "/forces", false, false, "/forces"},
      {"manifest", manifest, "process {file} --out {out}", "/px_per_mm", "/steps/0/index", "\"0\"",
       "/steps/0/walls_px", "/px_per_mm", "/steps/0/direction", true, false, ""},
      {"calibration", calibration,
       "process " + support + "/experiment.json --calibration {file} --out {out}", "/scatter_sigma",
       "/model", "3", "/colour", "/model", "/parameters", true, false, ""},
      {"grains", grains, "detect --positions {file} --out {out}/grains.json", "/grains/0/x",
       "/grains/0/id", "1.5", "/grains/0/colour", "/grains/0/x", "/grains/0/radius", true, false,
       ""},
      // import.json is a provenance record that fringe report shows: it keeps any other key.
      {"import", import, "report {dir}", "/snapshots", "/inputs/atoms", "3", "", "/grains",
       "/units", true, true, ""},
  };
  for (const JsonLoader& l : loaders) AddJsonCases(l, dir, support, &cases);

  // Loader-specific cases.
  auto json_case = [&](const std::string& loader, const std::string& name, const std::string& what,
                       const json& doc, const std::string& command,
                       std::vector<std::string> names) {
    TextCase c;
    c.name = loader + "/" + name;
    c.file = dir + "/json/" + loader + "/" + name + ".json";
    Write(c.file, doc.dump(1));
    c.what = what;
    c.command = Replace(command, "{file}", c.file);
    names.insert(names.begin(), c.file);
    c.names = names;
    cases.push_back(c);
  };
  {
    json twice = manifest;
    twice["steps"][1]["index"] = 0;
    json_case("manifest", "same_step_twice", "step 0 listed twice", twice,
              "process {file} --out {out}", {"/steps/1/index", "previous step"});
    json order = manifest;
    order["steps"][0]["index"] = 5;
    order["steps"][1]["index"] = 2;
    json_case("manifest", "steps_out_of_order", "step 5 before step 2", order,
              "process {file} --out {out}", {"/steps/1/index", "previous step"});
    // A missing image fails its step, which fringe process lists in failed_steps.json while the
    // rest goes on (exit 3, docs/process.md): a lab's 10^4-step run is not lost to one file.
    json missing = manifest;
    missing["steps"][1].erase("grains");
    missing["steps"][1]["images"] = {{"white", "missing_white.tiff"}};
    json_case("manifest", "missing_image", "a step's image does not exist", missing,
              "process {file} --out {out}", {"step 1", "missing_white.tiff"});
    cases.back().exit_code = 3;
    json huge = scene;
    huge["image"]["width"] = 40000;
    huge["image"]["height"] = 25000;
    json_case("scene", "image_1e9_px", "a 40000 x 25000 px (10^9 px) image", huge,
              "synth render {file} --out {out}", {"/image", "1000000000", "4e8"});
  }

  // CSV readers.
  std::string pairs = "g2,pressure\n";
  for (int i = 1; i <= 20; ++i) {
    pairs += std::to_string(0.1 * i) + "," + std::to_string(0.3 * i) + "\n";
  }
  AddCsvCases(dir, "pairs", pairs, "calibrate --pairs {file} --out {out}/calibration.json",
              "pressure", "g2", true, true, false, &cases);
  const std::string walls =
      "step,x_left,x_right,y_top,y_bottom\n0,10,790,10,590\n1,11,789,11,589\n";
  AddCsvCases(dir, "walls", walls,
              "process " + support +
                  "/frames --pattern 'step_%05d.tiff' --walls {file} --px-per-mm 6.5 --out {out}",
              "x_left", "step", true, false, false, &cases);
  const std::string with_tracks =
      " --contacts " + support + "/contacts.csv --steps " + support + "/steps.csv --out {out}";
  AddCsvCases(dir, "tracks", tracks, "avalanches --tracks {file}" + with_tracks, "x", "grain_id",
              true, true, true, &cases);
  AddCsvCases(dir, "contacts", contacts,
              "avalanches --tracks " + support + "/tracks.csv --contacts {file} --steps " +
                  support + "/steps.csv --out {out}",
              "grain_a", "grain_b", false, true, false, &cases);
  AddCsvCases(dir, "steps", steps,
              "avalanches --tracks " + support + "/tracks.csv --contacts " + support +
                  "/contacts.csv --steps {file} --out {out}",
              "strain", "step", true, true, true, &cases);
  // fringe report DIR: a broken tracks.csv refuses the report; DIR is unchanged.
  {
    const std::string folder = dir + "/csv/report/text_in_tracks";
    fs::create_directories(folder);
    for (const char* table : {"contacts.csv", "steps.csv"}) {
      fs::copy_file(support + "/" + table, folder + "/" + table,
                    fs::copy_options::overwrite_existing);
    }
    const std::string header = tracks.substr(0, tracks.find('\n') + 1);
    TextCase c;
    c.name = "report/text_in_tracks";
    c.file = folder + "/tracks.csv";
    Write(c.file, header + "abc" + tracks.substr(tracks.find(',', header.size())));
    c.what = "text in tracks.csv's step column, read by fringe report";
    c.command = "report " + folder;
    c.out_dir = folder;
    c.names = {c.file, "line 2", "'step'"};
    cases.push_back(c);
  }

  // LAMMPS dumps (fringe import dem --atoms).
  const std::string dump_header =
      "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS pp pp pp\n0 10\n0 10\n"
      "-0.5 0.5\nITEM: ATOMS id type radius x y ix iy d_theta\n";
  auto dump = [&](const std::string& n, const std::string& rows) {
    return Replace(dump_header, "{n}", n) + rows;
  };
  const std::string rows = "1 1 1 2 5 0 0 0\n2 1 1 4.1 5 0 0 0\n";
  const std::string import_cmd = "import dem --atoms {file} --out {out}";
  cases.push_back(CsvCase(dir, "dem", "empty", "an empty dump", "", import_cmd, {}));
  cases.push_back(CsvCase(dir, "dem", "not_a_dump", "a line of text", "hello\n", import_cmd,
                          {"line 1", "ITEM: TIMESTEP"}));
  cases.push_back(CsvCase(dir, "dem", "truncated", "the dump cut in its second row",
                          dump("2", rows.substr(0, 20)), import_cmd, {"truncated"}));
  cases.push_back(CsvCase(dir, "dem", "text_in_number", "text in column x",
                          dump("2", Replace(rows, "4.1", "abc")), import_cmd, {"'x'", "'abc'"}));
  cases.push_back(CsvCase(dir, "dem", "nan_in_number", "nan in column x",
                          dump("2", Replace(rows, "4.1", "nan")), import_cmd, {"'x'", "'nan'"}));
  cases.push_back(CsvCase(dir, "dem", "count_1e12", "a snapshot claiming 10^12 atoms",
                          dump("1000000000000", rows), import_cmd,
                          {"1000000000000", "kMaxDumpRows"}));
  cases.push_back(CsvCase(dir, "dem", "count_lies", "a snapshot claiming 10^7 atoms, holding 2",
                          dump("10000000", rows), import_cmd, {"after 2 of 10000000 rows"}));
  return cases;
}

std::vector<TextCase> WriteNestedJsonCorpus(const std::string& dir) {
  const std::string support = Support(dir);
  std::vector<TextCase> cases;
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  const std::string tables = " --tracks " + support + "/tracks.csv --contacts " + support +
                             "/contacts.csv --steps " + support + "/steps.csv";
  const std::vector<std::pair<std::string, std::string>> loaders = {
      {"scene", "synth render {file} --out {out}"},
      {"process_config", "process " + support + "/experiment.json --config {file} --out {out}"},
      {"detect_config",
       "detect --positions " + support + "/grains.json --config {file} --out {out}/g.json"},
      {"avalanches_config", "avalanches" + tables + " --config {file} --out {out}"},
      {"forces_config", "forces --polarized " + support + "/none.tiff --scene " + support +
                            "/scene.json --config {file} --out {out}/forces.json"},
      {"manifest", "process {file} --out {out}"},
      {"calibration", "process " + support + "/experiment.json --calibration {file} --out {out}"},
      {"grains", "detect --positions {file} --out {out}/grains.json"},
  };
  for (const auto& [loader, command] : loaders) {
    TextCase c;
    c.name = loader + "/nested_1e5";
    c.file = dir + "/json/" + loader + "/nested_1e5.json";
    Write(c.file, deep);
    c.what = "arrays nested 10^5 deep";
    c.command = Replace(command, "{file}", c.file);
    c.names = {c.file, "256", "kMaxJsonDepth"};
    cases.push_back(c);
  }
  return cases;
}

std::vector<TextCase> WriteHugeTextCorpus(const std::string& dir) {
  const std::string support = Support(dir);
  std::vector<TextCase> cases;
  {
    // A scene of 10^7 grains: refused by the array bound after ~10^6 of them are parsed.
    TextCase c;
    c.name = "scene/grains_1e7";
    c.file = dir + "/json/scene/grains_1e7.json";
    fs::create_directories(fs::path(c.file).parent_path());
    std::ofstream out(c.file, std::ios::binary);
    out << "{\"schema\": \"fringe.scene/1\", \"image\": {\"width\": 800, \"height\": 600, "
           "\"px_per_mm\": 6.5}, \"grains\": [";
    std::string chunk;
    for (int i = 0; i < 10000000; ++i) {
      chunk += i ? ",{\"x\":1,\"y\":1,\"radius\":1}" : "{\"x\":1,\"y\":1,\"radius\":1}";
      if (chunk.size() > (1 << 20)) {
        out << chunk;
        chunk.clear();
      }
    }
    out << chunk << "]}\n";
    if (!out) throw std::runtime_error(c.file + ": cannot write");
    c.what = "a scene of 10^7 grains";
    c.command = "synth render " + c.file + " --out {out}";
    c.names = {c.file, "/grains", "1000000", "kMaxJsonArraySize"};
    cases.push_back(c);
  }
  {
    // tracks.csv of 10^7 rows: refused by the row bound before a row is held.
    TextCase c;
    c.name = "tracks/rows_1e7";
    c.file = dir + "/csv/tracks/rows_1e7.csv";
    fs::create_directories(fs::path(c.file).parent_path());
    std::ofstream out(c.file, std::ios::binary);
    out << "step,grain_id,x,y,g4\n";
    std::string chunk;
    for (int step = 0; step < 1000; ++step) {
      const std::string s = std::to_string(step) + ",";
      for (int grain = 0; grain < 10000; ++grain) {
        chunk += s + std::to_string(grain) + ",1,1,1\n";
      }
      out << chunk;
      chunk.clear();
    }
    if (!out) throw std::runtime_error(c.file + ": cannot write");
    c.what = "a tracks.csv of 10^7 rows";
    c.command = "avalanches --tracks " + c.file + " --contacts " + support +
                "/contacts.csv --steps " + support + "/steps.csv --out {out}";
    c.names = {c.file, "10000001 lines", "kMaxCsvRows"};
    cases.push_back(c);
  }
  return cases;
}

}  // namespace testing
}  // namespace fringe
