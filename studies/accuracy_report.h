// What `fringe bench accuracy` writes from a sweep's result (studies/accuracy_sweep.h): the plot of
// time against error and every file with its bytes, in the order they are written. The command
// writes them and prints each stage's front from the result's rows.
#ifndef FRINGE_STUDIES_ACCURACY_REPORT_H_
#define FRINGE_STUDIES_ACCURACY_REPORT_H_

#include <string>
#include <vector>

#include "pipeline/plot.h"
#include "studies/accuracy_sweep.h"

namespace fringe {

// Time against error per stage (log-log), the Pareto front joined, presets and baselines marked.
// Rows with error 0 (the renderers' references) cannot sit on a log axis and are left out; a
// stage with no other row has no panel.
plot::Figure AccuracyFigure(const AccuracySweepResult& result);

// A file of an output folder: its name there and its bytes.
struct OutputFile {
  std::string name;
  std::string bytes;
};

// accuracy_<stage>.md for every stage that ran (AccuracyStages() order), accuracy.md,
// accuracy.json, then accuracy.svg and accuracy.png when the figure has a panel. Throws
// std::runtime_error when the PNG cannot be encoded.
std::vector<OutputFile> AccuracyFiles(const AccuracySweepResult& result);

}  // namespace fringe

#endif  // FRINGE_STUDIES_ACCURACY_REPORT_H_
