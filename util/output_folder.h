// The output folder of a command or a library run: created when missing, refused when it is a
// file or cannot be written into, with a message naming the option (or field) that gave it.
#ifndef FRINGE_UTIL_OUTPUT_FOLDER_H_
#define FRINGE_UTIL_OUTPUT_FOLDER_H_

#include <string>

namespace fringe {

// Creates the output folder `dir`, given by `option` ("--out"), if it is missing. Throws
// std::runtime_error naming the option and the folder when it exists as something else (a file),
// cannot be created, or cannot be written into (a read-only file system, no permission).
void CreateOutputFolder(const std::string& option, const std::string& dir);

}  // namespace fringe

#endif  // FRINGE_UTIL_OUTPUT_FOLDER_H_
