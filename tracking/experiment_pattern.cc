#include "tracking/experiment_pattern.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>

#include "util/csv_table.h"
#include "util/option_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;

constexpr const char* kRoles[] = {"white", "polarized", "uv"};
constexpr int kMaxListedWarnings = 10;

[[noreturn]] void BadPattern(const std::string& pattern, const std::string& what) {
  throw std::invalid_argument("pattern '" + pattern + "': " + what);
}

// The image path as the manifest stores it: relative to the manifest's folder when there is one.
std::string ManifestPath(const fs::path& file, const std::string& manifest_dir) {
  const fs::path absolute = fs::absolute(file).lexically_normal();
  if (manifest_dir.empty()) return absolute.generic_string();
  const fs::path base = fs::absolute(manifest_dir).lexically_normal();
  const fs::path relative = absolute.lexically_relative(base);
  return relative.empty() ? absolute.generic_string() : relative.generic_string();
}

struct CsvStep {
  int index = 0;
  std::optional<double> strain;
  std::optional<int> direction;
  std::optional<Walls> walls;
};

std::vector<CsvStep> ReadStepsCsv(const std::string& path) {
  const CsvTable t = CsvTable::Load(path);
  const int step_col = t.RequiredColumn("step");
  const int strain_col = t.Column("strain");
  const int direction_col = t.Column("direction");
  const char* wall_names[] = {"x_left", "x_right", "y_top", "y_bottom"};
  int wall_cols[4];
  int walls_found = 0;
  for (int k = 0; k < 4; ++k) {
    wall_cols[k] = t.Column(wall_names[k]);
    walls_found += wall_cols[k] >= 0;
  }
  if (walls_found != 0 && walls_found != 4) {
    throw std::runtime_error(path + ": has " + std::to_string(walls_found) +
                             " of the four wall columns x_left, x_right, y_top, y_bottom: give "
                             "all four or none");
  }
  if (walls_found == 0 && strain_col < 0) {
    throw std::runtime_error(path +
                             ": needs a 'strain' column or the wall columns x_left, x_right, "
                             "y_top, y_bottom (to derive the strain from)");
  }
  if (t.rows() == 0) throw std::runtime_error(path + ": no steps (the table has no rows)");
  std::vector<CsvStep> steps;
  for (size_t row = 0; row < t.rows(); ++row) {
    CsvStep s;
    const double index = t.Number(row, step_col);
    if (!(index >= 0 && index <= 1e9 && index == std::floor(index))) {
      t.Fail(row, step_col, "must be an integer in [0, 10^9]");
    }
    s.index = static_cast<int>(index);
    if (!steps.empty() && s.index <= steps.back().index) {
      t.Fail(row, step_col,
             "must be greater than the previous row's step " + std::to_string(steps.back().index));
    }
    if (strain_col >= 0) s.strain = t.Number(row, strain_col);
    if (direction_col >= 0) {
      if (const std::optional<double> d = t.OptionalNumber(row, direction_col)) {
        if (*d != 1.0 && *d != -1.0) t.Fail(row, direction_col, "must be +1 or -1");
        s.direction = static_cast<int>(*d);
      }
    }
    if (walls_found == 4) {
      Walls w;
      w.x_left = t.Number(row, wall_cols[0]);
      w.x_right = t.Number(row, wall_cols[1]);
      w.y_top = t.Number(row, wall_cols[2]);
      w.y_bottom = t.Number(row, wall_cols[3]);
      if (!(w.x_right > w.x_left)) {
        t.Fail(row, wall_cols[1], "must be greater than x_left = " + FormatValue(w.x_left));
      }
      if (!(w.y_bottom > w.y_top)) {
        t.Fail(row, wall_cols[3], "must be greater than y_top = " + FormatValue(w.y_top));
      }
      s.walls = w;
    }
    steps.push_back(s);
  }
  return steps;
}

}  // namespace

std::string ImagePattern::Format(int index, int role) const {
  char digits[32];
  std::snprintf(digits, sizeof digits, zero_padded ? "%0*d" : "%*d", index_width, index);
  std::string out;
  for (const Token& t : tokens) {
    out += t.part == Part::kLiteral ? t.text : t.part == Part::kIndex ? digits : words[role];
  }
  return out;
}

namespace {

// Backtracking match of tokens[k..] against name[pos..] (one index and at most one word group:
// the search is tiny).
bool MatchFrom(const ImagePattern& p,
               size_t k,
               const std::string& name,
               size_t pos,
               std::string* digits,
               int* role) {
  if (k == p.tokens.size()) return pos == name.size();
  const ImagePattern::Token& t = p.tokens[k];
  switch (t.part) {
    case ImagePattern::Part::kLiteral:
      return name.compare(pos, t.text.size(), t.text) == 0 &&
             MatchFrom(p, k + 1, name, pos + t.text.size(), digits, role);
    case ImagePattern::Part::kIndex: {
      size_t end = pos;
      while (end < name.size() && std::isdigit(static_cast<unsigned char>(name[end]))) ++end;
      for (size_t stop = end; stop > pos; --stop) {
        if (MatchFrom(p, k + 1, name, stop, digits, role)) {
          *digits = name.substr(pos, stop - pos);
          return true;
        }
      }
      return false;
    }
    case ImagePattern::Part::kWord:
      for (size_t w = 0; w < p.words.size(); ++w) {
        if (name.compare(pos, p.words[w].size(), p.words[w]) == 0 &&
            MatchFrom(p, k + 1, name, pos + p.words[w].size(), digits, role)) {
          *role = static_cast<int>(w);
          return true;
        }
      }
      return false;
  }
  return false;
}

}  // namespace

bool ImagePattern::Match(const std::string& name, std::string* digits, int* role) const {
  *role = 0;
  return MatchFrom(*this, 0, name, 0, digits, role);
}

ImagePattern ParseImagePattern(const std::string& pattern) {
  ImagePattern p;
  p.text = pattern;
  if (pattern.empty()) BadPattern(pattern, "is empty");
  if (pattern.front() == '/') BadPattern(pattern, "must be relative to the folder");
  int indices = 0, braces = 0;
  auto literal = [&](char c) {
    if (p.tokens.empty() || p.tokens.back().part != ImagePattern::Part::kLiteral) {
      p.tokens.push_back({ImagePattern::Part::kLiteral, ""});
    }
    p.tokens.back().text += c;
  };
  for (size_t i = 0; i < pattern.size(); ++i) {
    const char c = pattern[i];
    if (c == '%') {
      if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
        literal('%');
        ++i;
        continue;
      }
      size_t j = i + 1;
      const bool zero = j < pattern.size() && pattern[j] == '0';
      size_t digits_start = j;
      while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j]))) ++j;
      if (j >= pattern.size() || pattern[j] != 'd') {
        BadPattern(pattern,
                   "'%' must start %d, %0Nd or %% (at character " + std::to_string(i + 1) + ")");
      }
      const std::string width = pattern.substr(digits_start, j - digits_start);
      p.index_width = width.empty() ? 0 : std::stoi(width);
      if (p.index_width > 9) BadPattern(pattern, "the index width must be at most 9");
      p.zero_padded = zero;
      p.tokens.push_back({ImagePattern::Part::kIndex, ""});
      ++indices;
      i = j;
    } else if (c == '{') {
      const size_t close = pattern.find('}', i);
      if (close == std::string::npos) BadPattern(pattern, "'{' without '}'");
      const std::string body = pattern.substr(i + 1, close - i - 1);
      std::vector<std::string> words;
      size_t start = 0;
      while (true) {
        const size_t comma = body.find(',', start);
        words.push_back(body.substr(start, comma == std::string::npos ? comma : comma - start));
        if (comma == std::string::npos) break;
        start = comma + 1;
      }
      if (words.size() < 2 || words.size() > 3) {
        BadPattern(pattern, "{" + body +
                                "} must list 2 or 3 words (the white, polarized and uv "
                                "images, in that order)");
      }
      std::set<std::string> unique;
      for (const std::string& w : words) {
        if (w.empty()) BadPattern(pattern, "{" + body + "} has an empty word");
        if (w.find_first_of("/%{") != std::string::npos) {
          BadPattern(pattern, "{" + body + "}: word '" + w + "' may not contain '/', '%' or '{'");
        }
        if (!unique.insert(w).second) BadPattern(pattern, "{" + body + "} repeats '" + w + "'");
      }
      p.words = words;
      p.tokens.push_back({ImagePattern::Part::kWord, ""});
      ++braces;
      i = close;
    } else if (c == '}') {
      BadPattern(pattern, "'}' without '{'");
    } else {
      literal(c);
    }
  }
  if (indices != 1) {
    BadPattern(pattern, "must contain the step index exactly once (%d or %0Nd), found " +
                            std::to_string(indices));
  }
  if (braces > 1) BadPattern(pattern, "may contain at most one {white,polarized,uv} group");
  return p;
}

PatternScan ExperimentFromPattern(const PatternScanOptions& options) {
  const ImagePattern pattern = ParseImagePattern(options.pattern);
  if (!(options.px_per_mm > 0 && std::isfinite(options.px_per_mm))) {
    throw std::invalid_argument("px_per_mm = " + FormatValue(options.px_per_mm) + ": must be > 0");
  }
  std::error_code ec;
  if (!fs::is_directory(options.folder, ec)) {
    throw std::runtime_error(options.folder + ": not a folder (the images' folder)");
  }
  const std::vector<CsvStep> csv = ReadStepsCsv(options.steps_csv);
  std::map<int, size_t> row_of;
  for (size_t k = 0; k < csv.size(); ++k) row_of[csv[k].index] = k;

  // Match every file under the folder against the pattern.
  const bool recursive = options.pattern.find('/') != std::string::npos;
  const size_t roles = pattern.words.empty() ? 1 : pattern.words.size();
  std::vector<std::vector<std::string>> found(csv.size(), std::vector<std::string>(roles));
  std::vector<bool> role_used(roles, false);
  PatternScan scan;
  std::vector<std::string> misformatted;
  auto visit = [&](const fs::directory_entry& entry) {
    if (!entry.is_regular_file()) return;
    const std::string relative = entry.path().lexically_relative(options.folder).generic_string();
    std::string digits;
    int role = 0;
    if (!pattern.Match(relative, &digits, &role)) return;
    if (digits.size() > 9) {
      misformatted.push_back(relative);
      return;
    }
    const int index = std::stoi(digits);
    if (pattern.Format(index, role) != relative) {  // e.g. "7" for %05d, or "007" for %d
      misformatted.push_back(relative);
      return;
    }
    const auto row = row_of.find(index);
    if (row == row_of.end()) {
      throw std::runtime_error((fs::path(options.folder) / relative).string() +
                               " matches the pattern but " + options.steps_csv +
                               " has no row for step " + std::to_string(index) +
                               " (the CSV must list every step, with its walls or strain)");
    }
    found[row->second][role] = (fs::path(options.folder) / relative).string();
    role_used[role] = true;
    ++scan.files_matched;
  };
  if (recursive) {
    for (const auto& e : fs::recursive_directory_iterator(options.folder)) visit(e);
  } else {
    for (const auto& e : fs::directory_iterator(options.folder)) visit(e);
  }
  if (scan.files_matched == 0) {
    throw std::runtime_error("no file in " + options.folder + " matches the pattern '" +
                             options.pattern + "' (e.g. " + pattern.Format(csv.front().index, 0) +
                             " for step " + std::to_string(csv.front().index) + ")");
  }
  if (!misformatted.empty()) {
    std::sort(misformatted.begin(), misformatted.end());
    scan.warnings.push_back(std::to_string(misformatted.size()) +
                            " file(s) match the pattern except for the index's format and were "
                            "left out, e.g. " +
                            misformatted.front());
  }
  if (!role_used[0]) {
    throw std::runtime_error("no " + std::string(pattern.words.empty() ? "frame" : "white image") +
                             " in " + options.folder + " matches the pattern '" + options.pattern +
                             "': the white image gives the centres");
  }

  // The steps, in the CSV's order.
  Experiment& e = scan.experiment;
  e.px_per_mm = options.px_per_mm;
  e.base_dir = options.manifest_dir;
  e.metadata = {{"generator", "fringe manifest"},
                {"folder", options.folder},
                {"pattern", options.pattern},
                {"steps_csv", options.steps_csv}};
  int missing = 0;
  const double lx0 = csv.front().walls ? csv.front().walls->x_right - csv.front().walls->x_left : 0;
  for (size_t k = 0; k < csv.size(); ++k) {
    ExperimentStep s;
    s.index = csv[k].index;
    s.walls = csv[k].walls;
    s.strain =
        csv[k].strain ? *csv[k].strain : std::log((s.walls->x_right - s.walls->x_left) / lx0);
    StepImageRefs refs;
    for (size_t role = 0; role < roles; ++role) {
      if (!role_used[role]) continue;
      std::string file = found[k][role];
      if (file.empty()) {
        file =
            (fs::path(options.folder) / pattern.Format(s.index, static_cast<int>(role))).string();
        if (++missing <= kMaxListedWarnings) {
          scan.warnings.push_back("step " + std::to_string(s.index) + ": no " +
                                  (pattern.words.empty() ? "frame" : kRoles[role]) + " image (" +
                                  file + "); fringe process will fail this step");
        }
      }
      const std::string path = ManifestPath(file, options.manifest_dir);
      if (pattern.words.empty()) {
        refs.white = path + ":red";
        refs.polarized = path + ":green";
      } else if (role == 0) {
        refs.white = path;
      } else if (role == 1) {
        refs.polarized = path;
      } else {
        refs.uv = path;
      }
    }
    s.images = refs;
    e.steps.push_back(s);
  }
  if (missing > kMaxListedWarnings) {
    scan.warnings.push_back("... and " + std::to_string(missing - kMaxListedWarnings) +
                            " more missing images");
  }
  // Directions: given, or the sign of the strain change that led to the step.
  int previous = 0;
  for (size_t k = 0; k < e.steps.size(); ++k) {
    if (csv[k].direction) {
      e.steps[k].direction = *csv[k].direction;
    } else if (k > 0 && e.steps[k].strain != e.steps[k - 1].strain) {
      e.steps[k].direction = e.steps[k].strain > e.steps[k - 1].strain ? 1 : -1;
    } else {
      e.steps[k].direction = previous;  // 0 until a change is seen: filled below
    }
    previous = e.steps[k].direction;
  }
  int first = 1;
  for (size_t k = 1; k < e.steps.size(); ++k) {
    if (e.steps[k].direction != 0) {
      first = e.steps[k].direction;
      break;
    }
  }
  for (ExperimentStep& s : e.steps) {
    if (s.direction != 0) break;
    s.direction = first;
  }
  DeriveReversals(&e.steps);
  try {
    ExperimentToJson(e);  // the manifest reader's checks (e.g. strain against direction)
  } catch (const std::invalid_argument& error) {
    // /steps/K in the message is the K-th row of the CSV (0-based).
    throw std::runtime_error(options.steps_csv +
                             ": the steps make an invalid manifest: " + error.what());
  }
  return scan;
}

}  // namespace fringe
