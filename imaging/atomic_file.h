// Atomic writes: every file Fringe writes goes to a temporary name beside its destination and is
// renamed into place only once complete, so an interrupted or failed write never leaves a partial
// file and never clobbers the previous one.
#ifndef FRINGE_IMAGING_ATOMIC_FILE_H_
#define FRINGE_IMAGING_ATOMIC_FILE_H_

#include <functional>
#include <string>

namespace fringe {

// Writes `bytes` to `path` atomically. Throws std::runtime_error naming the path on failure.
void WriteFileAtomic(const std::string& path, const std::string& bytes);

// Calls `write(temporary_path)`, which must create the complete file there, then renames it onto
// `path`. If `write` throws, or the rename fails, the temporary is removed, `path` is untouched,
// and the exception propagates.
void WriteAtomically(const std::string& path,
                     const std::function<void(const std::string& temporary_path)>& write);

// Reads a whole file. Throws std::runtime_error naming the path if it cannot be read.
std::string ReadFileToString(const std::string& path);

}  // namespace fringe

#endif  // FRINGE_IMAGING_ATOMIC_FILE_H_
