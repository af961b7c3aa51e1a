#include "util/atomic_file.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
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

std::string WriteError(const std::string& path, const std::string& what) {
  return path + ": cannot write: " + what + ": " + std::strerror(errno);
}

}  // namespace

std::string TemporaryPathFor(const std::string& path) {
  static std::atomic<unsigned long> counter{0};
  const std::filesystem::path p(path);
  const std::string name = p.stem().string() + ".tmp." + Host() + "." + std::to_string(::getpid()) +
                           "." + std::to_string(counter++) + p.extension().string();
  return (p.parent_path() / name).string();
}

bool ParseTemporaryName(const std::string& file_name, std::string* host, long* pid) {
  // <stem>.tmp.<host>.<pid>.<n>[.<ext>]: from the right, an optional extension without digits
  // only, then n and pid (digits), then the host back to the last ".tmp.".
  std::string rest = file_name;
  const size_t last_dot = rest.rfind('.');
  if (last_dot != std::string::npos &&
      rest.find_first_not_of("0123456789", last_dot + 1) != std::string::npos) {
    rest = rest.substr(0, last_dot);
  }
  auto digits_after_last_dot = [](std::string* s) -> std::optional<long> {
    const size_t dot = s->rfind('.');
    if (dot == std::string::npos || dot + 1 == s->size() ||
        s->find_first_not_of("0123456789", dot + 1) != std::string::npos || s->size() - dot > 19) {
      return std::nullopt;
    }
    const long v = std::stol(s->substr(dot + 1));
    s->resize(dot);
    return v;
  };
  if (!digits_after_last_dot(&rest)) return false;  // n
  const std::optional<long> p = digits_after_last_dot(&rest);
  if (!p) return false;
  const size_t tmp = rest.rfind(".tmp.");
  if (tmp == std::string::npos || tmp + 5 >= rest.size()) return false;
  if (host != nullptr) *host = rest.substr(tmp + 5);
  if (pid != nullptr) *pid = *p;
  return true;
}

int RemoveStaleTemporaries(const std::string& dir) {
  int removed = 0;
  std::error_code ec;
  for (auto it = std::filesystem::recursive_directory_iterator(dir, ec);
       !ec && it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    std::string host;
    long pid = 0;
    if (!ParseTemporaryName(it->path().filename().string(), &host, &pid)) continue;
    if (host != Host() || pid <= 0) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // still running
    std::error_code rm;
    if (std::filesystem::remove(it->path(), rm)) ++removed;
  }
  return removed;
}

PendingFiles::~PendingFiles() {
  for (const auto& f : files_) std::remove(f.first.c_str());
}

std::string PendingFiles::Add(const std::string& path) {
  files_.emplace_back(TemporaryPathFor(path), path);
  return files_.back().first;
}

void PendingFiles::AddBytes(const std::string& path, const std::string& bytes) {
  const std::string tmp = Add(path);
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error(WriteError(path, "cannot create"));
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) throw std::runtime_error(WriteError(path, "write failed"));
}

void PendingFiles::Commit() {
  for (const auto& [tmp, path] : files_) {
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
      throw std::runtime_error(WriteError(path, "rename failed"));
    }
  }
  files_.clear();
}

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
    if (!out) throw std::runtime_error(WriteError(path, "cannot create"));
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw std::runtime_error(WriteError(path, "write failed"));
  });
}

std::ifstream OpenFileForReading(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error(path + ": file does not exist");
  if (std::filesystem::is_directory(path))
    throw std::runtime_error(path + ": is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
  return in;
}

std::string ReadFileToString(const std::string& path) {
  std::ifstream in = OpenFileForReading(path);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw std::runtime_error(path + ": read failed");
  return ss.str();
}

}  // namespace fringe
