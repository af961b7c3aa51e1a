// An experiment manifest from a folder of images named by a pattern, and a CSV of the steps' wall
// positions (and, optionally, strains): what a lab has before Fringe has written anything.
//
// The pattern is a path relative to the folder (it may contain '/'), with
//   %d or %0Nd   the step index, printed exactly so ("%05d": step 42 is "00042");
//   {a,b[,c]}    the words that name the white, polarized and UV images, in that order (two
//                words: white and polarized only). Without braces each file is one RGB frame:
//                white = its red channel (the particles), polarized = its green (the fringes).
// e.g. 'step_%05d_{white,polarized,uv}.tiff', 'run3/%d/{pos,pol,uv}.tif', 'frame_%04d.png'.
//
// The steps CSV has a `step` column and either `strain` or the four wall columns `x_left,
// x_right, y_top, y_bottom` (px), or both; an optional `direction` (+1/-1). Without `strain`, the
// strain is the Hencky strain of pure shear from the walls, ln(Lx / Lx0) with Lx = x_right -
// x_left and Lx0 that of the first row. Without `direction`, each step takes the sign of the
// strain change that led to it (a zero change keeps the previous one; the first step the sign of
// the first change). The CSV lists every step of the experiment: a step whose images are missing
// stays in the manifest (fringe process fails only that step), but an image whose step is not in
// the CSV, or a pattern that matches nothing, is an error.
#ifndef FRINGE_TRACKING_EXPERIMENT_PATTERN_H_
#define FRINGE_TRACKING_EXPERIMENT_PATTERN_H_

#include <string>
#include <vector>

#include "tracking/experiment.h"

namespace fringe {

struct ImagePattern {
  enum class Part { kLiteral, kIndex, kWord };
  struct Token {
    Part part = Part::kLiteral;
    std::string text;  // kLiteral: the characters
  };
  std::vector<Token> tokens;       // the pattern, split
  std::vector<std::string> words;  // brace words (white, polarized, uv order); empty = RGB frame
  int index_width = 0;             // N of %0Nd (0 for %d)
  bool zero_padded = false;
  std::string text;  // the pattern as given
  // The file name of `role` (0 white, 1 polarized, 2 uv) at step `index`.
  std::string Format(int index, int role) const;
  // True if `name` has the pattern's shape; then the index's digits and the word's role (0 when
  // there are no braces). The digits are not checked against the index format here.
  bool Match(const std::string& name, std::string* digits, int* role) const;
};

// Parses a pattern; throws std::invalid_argument naming what is wrong ("pattern 'x': ...").
ImagePattern ParseImagePattern(const std::string& pattern);

struct PatternScanOptions {
  std::string folder;     // the images' folder
  std::string pattern;    // see the file comment
  std::string steps_csv;  // see the file comment
  double px_per_mm = 0.0;
  // Folder the manifest will be written to: its image paths are made relative to it.
  std::string manifest_dir;
};

struct PatternScan {
  Experiment experiment;
  int files_matched = 0;
  std::vector<std::string> warnings;  // e.g. "step 17: no uv image (step_00017_uv.tiff)"
};

// Scans `folder` (recursively when the pattern has '/') and builds the manifest. Throws
// std::runtime_error naming the file, line and column of a bad CSV row, or the first image whose
// step the CSV lacks.
PatternScan ExperimentFromPattern(const PatternScanOptions& options);

}  // namespace fringe

#endif  // FRINGE_TRACKING_EXPERIMENT_PATTERN_H_
