#include "util/file_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace fringe {

FileLock FileLock::Lock(const std::string& path, Mode mode, bool wait) {
  const int op = (mode == Mode::kShared ? LOCK_SH : LOCK_EX) | (wait ? 0 : LOCK_NB);
  while (true) {
    int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0 && errno == ENOENT) {
      // The folder went with the last holder, which left nothing in it: make it again.
      std::error_code ec;
      std::filesystem::create_directories(std::filesystem::path(path).parent_path(), ec);
      fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    }
    if (fd < 0) {
      throw std::runtime_error(path + ": cannot open the lock file: " + std::strerror(errno));
    }
    int rc;
    do {
      rc = ::flock(fd, op);
    } while (rc != 0 && errno == EINTR);
    if (rc != 0) {
      const int err = errno;
      ::close(fd);
      if (err == EWOULDBLOCK && !wait) return FileLock();
      throw std::runtime_error(path + ": cannot lock: " + std::strerror(err));
    }
    // The holder before us removes the file as it lets go (Release): a lock on a file the path no
    // longer names guards nothing, so take the one it names now.
    struct stat held, named;
    if (::fstat(fd, &held) == 0 && ::stat(path.c_str(), &named) == 0 &&
        held.st_dev == named.st_dev && held.st_ino == named.st_ino) {
      FileLock lock;
      lock.fd_ = fd;
      lock.path_ = path;
      return lock;
    }
    ::close(fd);
  }
}

FileLock FileLock::Wait(const std::string& path, Mode mode) { return Lock(path, mode, true); }
FileLock FileLock::Try(const std::string& path, Mode mode) { return Lock(path, mode, false); }

FileLock::FileLock(FileLock&& other) noexcept : fd_(other.fd_), path_(std::move(other.path_)) {
  other.fd_ = -1;
}

FileLock& FileLock::operator=(FileLock&& other) noexcept {
  if (this != &other) {
    Release();
    fd_ = other.fd_;
    path_ = std::move(other.path_);
    other.fd_ = -1;
  }
  return *this;
}

FileLock::~FileLock() { Release(); }

void FileLock::Release() {
  if (fd_ >= 0) {
    // No lock file is left behind: when no other process holds the lock, the file goes before
    // the lock does (a process waiting on it then finds the path changed and locks afresh).
    if (::flock(fd_, LOCK_EX | LOCK_NB) == 0) ::unlink(path_.c_str());
    ::close(fd_);  // releases the flock
    fd_ = -1;
  }
}

}  // namespace fringe
