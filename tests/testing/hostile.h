// The hostile-input harness: runs one `fringe` command on a broken input and checks
// the promise every such case must keep. The command runs as a child of its own (fork + exec
// through /bin/sh), with a wall-clock limit, its peak resident memory read from wait4's rusage.
#ifndef FRINGE_TESTS_TESTING_HOSTILE_H_
#define FRINGE_TESTS_TESTING_HOSTILE_H_

#include <string>
#include <vector>

namespace fringe {
namespace testing {

struct HostileRun {
  int exit_code = -1;  // -1: killed by a signal (a crash) or by the time limit
  int signal = 0;      // the signal that ended it, if any
  bool timed_out = false;
  std::string out, err;
  double seconds = 0.0;
  double peak_mb = 0.0;  // the child's peak resident set (ru_maxrss)
};

// Runs `command_line` (a shell command line; stdin from /dev/null) and kills it (SIGKILL) after
// `timeout_s` seconds.
HostileRun RunHostile(const std::string& command_line, double timeout_s = 60.0);

// A digest of everything under `dir` (relative paths, file types, sizes and contents), "" when it
// does not exist: equal before and after means the run left the folder untouched.
std::string TreeDigest(const std::string& dir);

// One case of the table: the fringe arguments (the binary is prepended), the folder the command
// may write into (hashed before and after; it must be unchanged), the exit code expected (1 for
// bad input, 2 for usage), and the texts its single stderr line must contain (the file, and where
// it applies the field, row or bound).
struct HostileCase {
  std::string name;
  std::string args;
  std::string out_dir;
  int exit_code = 1;
  std::vector<std::string> names;
};

// Runs the case and checks, with gtest expectations: the exit code; exactly one line on stderr,
// containing every text of `names`; `out_dir` unchanged; peak memory below 1 GB; below 10 s.
HostileRun ExpectRefused(const std::string& fringe_binary, const HostileCase& c);

}  // namespace testing
}  // namespace fringe

#endif  // FRINGE_TESTS_TESTING_HOSTILE_H_
