// Shared plumbing for the fringe subcommands: CLI11 parsing with Fringe's exit codes, and the
// single place where exceptions become one line on stderr.
#ifndef FRINGE_APPS_COMMAND_UTIL_H_
#define FRINGE_APPS_COMMAND_UTIL_H_

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace fringe {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;  // runtime failure: bad input file, I/O error, ...
constexpr int kExitUsage = 2;    // bad command line

// Parses argv into `app` and runs `body`. Help and version print to stdout and return 0; a usage
// error prints one line (and a hint to --help) to stderr and returns kExitUsage; an exception from
// `body` prints "fringe <command>: error: <what>" and returns kExitFailure.
int RunCommand(CLI::App& app, int argc, char** argv, const std::function<void()>& body);

// The command's name as shown in messages, e.g. "fringe synth render".
std::string CommandName(const CLI::App& app);

// Creates the output folder `dir`, given by `option` ("--out"), if it is missing. Throws
// std::runtime_error naming the option and the folder when it exists as something else (a file),
// cannot be created, or cannot be written into (a read-only file system, no permission).
void CreateOutputFolder(const std::string& option, const std::string& dir);

}  // namespace fringe

#endif  // FRINGE_APPS_COMMAND_UTIL_H_
