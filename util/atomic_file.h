// Atomic writes: every file Fringe writes goes to a temporary name beside its destination and is
// renamed into place only once complete, so an interrupted or failed write never leaves a partial
// file and never clobbers the previous one.
#ifndef FRINGE_UTIL_ATOMIC_FILE_H_
#define FRINGE_UTIL_ATOMIC_FILE_H_

#include <fstream>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace fringe {

// Writes `bytes` to `path` atomically. Throws std::runtime_error naming the path on failure.
void WriteFileAtomic(const std::string& path, const std::string& bytes);

// Calls `write(temporary_path)`, which must create the complete file there, then renames it onto
// `path`. If `write` throws, or the rename fails, the temporary is removed, `path` is untouched,
// and the exception propagates.
void WriteAtomically(const std::string& path,
                     const std::function<void(const std::string& temporary_path)>& write);

// The temporary name beside `path` this process uses for its next write:
// "<stem>.tmp.<host>.<pid>.<n><extension>" in path's folder (the extension kept, so writers that
// choose a format by it still can). Never a name a real output has.
std::string TemporaryPathFor(const std::string& path);

// Whether `file_name` (no folder) is one of those temporary names, and whose: its host and pid.
bool ParseTemporaryName(const std::string& file_name, std::string* host, long* pid);

// Removes, under `dir` (recursively), the temporaries that processes of this host left when they
// were killed (kill -9, power loss): their pid no longer runs. Returns how many it removed.
// Temporaries of running processes and of other hosts are left alone.
int RemoveStaleTemporaries(const std::string& dir);

// Several files that must appear together or not at all (an image set and its truth, a table
// set): each is written to its temporary (path()), and Commit() renames them all into place; a
// PendingFiles destroyed before Commit() removes every temporary.
class PendingFiles {
 public:
  PendingFiles() = default;
  PendingFiles(const PendingFiles&) = delete;
  PendingFiles& operator=(const PendingFiles&) = delete;
  ~PendingFiles();

  // The temporary to write `path`'s content to.
  std::string Add(const std::string& path);
  // Writes `bytes` as `path`'s content (to its temporary). Throws naming `path` on failure.
  void AddBytes(const std::string& path, const std::string& bytes);
  // Renames every temporary onto its path. Throws naming the path on failure.
  void Commit();

 private:
  std::vector<std::pair<std::string, std::string>> files_;  // temporary, final
};

// Opens a file for reading (binary). Throws std::runtime_error naming the path if it does not
// exist, is a folder or cannot be opened.
std::ifstream OpenFileForReading(const std::string& path);
// Reads a whole file. Throws std::runtime_error naming the path if it cannot be read.
std::string ReadFileToString(const std::string& path);

}  // namespace fringe

#endif  // FRINGE_UTIL_ATOMIC_FILE_H_
