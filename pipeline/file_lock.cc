#include "pipeline/file_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace fringe {

FileLock FileLock::Lock(const std::string& path, Mode mode, bool wait) {
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    throw std::runtime_error(path + ": cannot open the lock file: " + std::strerror(errno));
  }
  const int op = (mode == Mode::kShared ? LOCK_SH : LOCK_EX) | (wait ? 0 : LOCK_NB);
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
  FileLock lock;
  lock.fd_ = fd;
  return lock;
}

FileLock FileLock::Wait(const std::string& path, Mode mode) { return Lock(path, mode, true); }
FileLock FileLock::Try(const std::string& path, Mode mode) { return Lock(path, mode, false); }

FileLock::FileLock(FileLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }

FileLock& FileLock::operator=(FileLock&& other) noexcept {
  if (this != &other) {
    Release();
    fd_ = other.fd_;
    other.fd_ = -1;
  }
  return *this;
}

FileLock::~FileLock() { Release(); }

void FileLock::Release() {
  if (fd_ >= 0) {
    ::close(fd_);  // releases the flock
    fd_ = -1;
  }
}

}  // namespace fringe
