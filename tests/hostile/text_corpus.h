// The text half of the hostile-input corpus: JSON and CSV files broken one way each,
// generated (not kept), with the fringe command that reads each and what its error must name.
// The files go to DIR/json/<loader>/ and DIR/csv/<reader>/ (fuzzer seeds), the valid files the
// commands need beside them to DIR/support/.
#ifndef FRINGE_TESTS_HOSTILE_TEXT_CORPUS_H_
#define FRINGE_TESTS_HOSTILE_TEXT_CORPUS_H_

#include <string>
#include <vector>

namespace fringe {
namespace testing {

struct TextCase {
  std::string name;     // "<loader>/<case>", unique
  std::string file;     // the broken file
  std::string what;     // what is wrong with it
  std::string command;  // fringe arguments; "{out}" stands for an output folder of the test's
  // The folder the command writes into when it is not {out} (fringe report DIR writes into DIR).
  std::string out_dir;
  // 1 refused; 0 a variant the reader accepts (CRLF, a BOM); 3 a step of fringe process fails
  // (listed in failed_steps.json) and the rest goes on.
  int exit_code = 1;
  std::vector<std::string> names;  // texts the one stderr line must contain
};

// Writes the corpus under `dir` (created; a few MB) and returns its cases.
std::vector<TextCase> WriteTextCorpus(const std::string& dir);

// The cases too big for the default corpus (or for a fuzzer seed), written under `dir` by the
// test that runs them; both need WriteTextCorpus(dir) first (the support files).
// JSON nested 10^5 deep, one per loader (200 kB each):
std::vector<TextCase> WriteNestedJsonCorpus(const std::string& dir);
// A scene of 10^7 grains (~260 MB) and a tracks.csv of 10^7 rows (~120 MB):
std::vector<TextCase> WriteHugeTextCorpus(const std::string& dir);

// `command` with "{out}" replaced by `out`.
std::string WithOut(const std::string& command, const std::string& out);

}  // namespace testing
}  // namespace fringe

#endif  // FRINGE_TESTS_HOSTILE_TEXT_CORPUS_H_
