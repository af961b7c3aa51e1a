// Shared plumbing for the fringe subcommands: CLI11 parsing with Fringe's exit codes, and the
// single place where exceptions become one line on stderr.
#ifndef FRINGE_APPS_COMMAND_UTIL_H_
#define FRINGE_APPS_COMMAND_UTIL_H_

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

#include "util/output_folder.h"  // CreateOutputFolder, for the commands that write a folder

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

}  // namespace fringe

#endif  // FRINGE_APPS_COMMAND_UTIL_H_
