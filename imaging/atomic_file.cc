#include "imaging/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace fringe {
namespace {

// This machine's name, once: processes on several machines may write into one shared folder.
const std::string& Host() {
  static const std::string host = [] {
    char name[256] = {0};
    return ::gethostname(name, sizeof name - 1) == 0 ? std::string(name) : std::string("host");
  }();
  return host;
}

// A name unique to this machine, process and call: "<path>.tmp.<host>.<pid>.<n>", in the
// destination's folder so that the rename stays on one file system.
std::string TemporaryPathFor(const std::string& path) {
  static std::atomic<unsigned long> counter{0};
  return path + ".tmp." + Host() + "." + std::to_string(::getpid()) + "." +
         std::to_string(counter++);
}

}  // namespace

void WriteAtomically(const std::string& path,
                     const std::function<void(const std::string& temporary_path)>& write) {
  if (path.empty()) throw std::runtime_error("cannot write: empty output path");
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (!parent.empty() && !std::filesystem::is_directory(parent)) {
    throw std::runtime_error(path + ": cannot write: folder '" + parent.string() +
                             "' does not exist");
  }
  const std::string tmp = TemporaryPathFor(path);
  try {
    write(tmp);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string reason = std::strerror(errno);
    std::remove(tmp.c_str());
    throw std::runtime_error(path + ": cannot write: rename failed: " + reason);
  }
}

void WriteFileAtomic(const std::string& path, const std::string& bytes) {
  WriteAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(path + ": cannot write: " + std::strerror(errno));
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw std::runtime_error(path + ": cannot write: write failed (disk full?)");
  });
}

std::string ReadFileToString(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error(path + ": file does not exist");
  if (std::filesystem::is_directory(path))
    throw std::runtime_error(path + ": is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw std::runtime_error(path + ": read failed");
  return ss.str();
}

}  // namespace fringe
