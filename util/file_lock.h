// Advisory locks on a lock file (flock), so that processes sharing an output folder never do the
// same work twice or write the same file at once: a run's folder (fringe process holds it
// exclusively, its shards hold it shared) and each step's folder (held while the step is read,
// computed and written). The lock goes with the process: a killed process leaves no stale lock.
// The lock file goes with its last holder (Release), so a finished or refused run leaves none.
// On NFS, Linux emulates flock with POSIX byte-range locks (lockd / NFSv4): they hold across
// machines there; on a file system without locking the lock is per machine (docs/cluster.md).
#ifndef FRINGE_UTIL_FILE_LOCK_H_
#define FRINGE_UTIL_FILE_LOCK_H_

#include <string>

namespace fringe {

class FileLock {
 public:
  enum class Mode { kShared, kExclusive };

  // Opens (creating) `path` and locks it, waiting for other holders. Throws std::runtime_error
  // naming the path when it cannot be opened or locked.
  static FileLock Wait(const std::string& path, Mode mode);
  // As Wait, but returns an unlocked FileLock (held() false) at once when another process holds
  // it in a conflicting mode.
  static FileLock Try(const std::string& path, Mode mode);

  FileLock() = default;
  FileLock(FileLock&& other) noexcept;
  FileLock& operator=(FileLock&& other) noexcept;
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;
  ~FileLock();

  bool held() const { return fd_ >= 0; }
  void Release();

 private:
  static FileLock Lock(const std::string& path, Mode mode, bool wait);
  int fd_ = -1;
  std::string path_;
};

}  // namespace fringe

#endif  // FRINGE_UTIL_FILE_LOCK_H_
