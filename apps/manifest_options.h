// The command-line options of a pattern scan (fringe manifest, fringe process FOLDER --pattern).
#ifndef FRINGE_APPS_MANIFEST_OPTIONS_H_
#define FRINGE_APPS_MANIFEST_OPTIONS_H_

#include <CLI/CLI.hpp>

#include "tracking/experiment_pattern.h"

namespace fringe {

// Adds --pattern, --walls and --px-per-mm to `app`, storing into `scan`.
inline void AddPatternOptions(CLI::App& app, PatternScanOptions* scan, bool required) {
  CLI::Option* pattern = app.add_option(
      "--pattern", scan->pattern,
      "image names, e.g. 'step_%05d_{white,polarized,uv}.tiff' (%0Nd the step; the braces name "
      "the white, polarized and uv images; none: one RGB frame, red = particles, green = fringes)");
  CLI::Option* walls = app.add_option(
      "--walls", scan->steps_csv,
      "CSV of the steps: step, and x_left,x_right,y_top,y_bottom (px) and/or strain; optional "
      "direction");
  CLI::Option* scale = app.add_option("--px-per-mm", scan->px_per_mm, "camera scale, px/mm")
                           ->check(CLI::PositiveNumber);
  if (required) {
    pattern->required();
    walls->required();
    scale->required();
  } else {
    pattern->needs(walls)->needs(scale);
    walls->needs(pattern);
    scale->needs(pattern);
  }
}

}  // namespace fringe

#endif  // FRINGE_APPS_MANIFEST_OPTIONS_H_
