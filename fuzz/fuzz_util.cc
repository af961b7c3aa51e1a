#include "fuzz/fuzz_util.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <system_error>

namespace fringe::fuzz {
namespace {

namespace fs = std::filesystem;

std::string MakeScratchDir() {
  std::error_code error;
  std::string parent = "/dev/shm";
  if (!fs::is_directory(parent, error) || access(parent.c_str(), W_OK) != 0) {
    const char* tmp = std::getenv("TMPDIR");
    parent = tmp != nullptr && *tmp != '\0' ? tmp : "/tmp";
  }
  std::string pattern = parent + "/fringe-fuzz-XXXXXX";
  if (mkdtemp(pattern.data()) == nullptr) {
    std::perror(("fuzz: cannot create a folder " + pattern).c_str());
    std::abort();
  }
  return pattern;
}

}  // namespace

const std::string& ScratchDir() {
  // Never destroyed: the exit handler that removes the folder runs after the destructors of
  // statics constructed before it was registered, so it must not use a destroyed string.
  static const std::string* const dir = [] {
    auto* made = new std::string(MakeScratchDir());
    std::atexit([] {
      std::error_code ignored;
      fs::remove_all(ScratchDir(), ignored);
    });
    return made;
  }();
  return *dir;
}

ScratchFile::ScratchFile(const std::string& name) : path_(ScratchDir() + "/" + name) {}

const std::string& ScratchFile::Write(const uint8_t* data, size_t size) {
  std::ofstream out(path_, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) Fail("scratch", "cannot write " + path_);
  return path_;
}

void NoteEscapedJsonException(const char* target, const nlohmann::json::exception& error) {
  const char* strict = std::getenv("FRINGE_FUZZ_STRICT_JSON");
  if (strict != nullptr && std::string(strict) == "1") {
    Fail(target, std::string("nlohmann::json exception escaped the reader: ") + error.what());
  }
  static std::mutex mutex;
  static std::set<int> seen;
  const std::lock_guard<std::mutex> lock(mutex);
  if (seen.insert(error.id).second) {
    std::fprintf(stderr, "fuzz: %s: nlohmann::json exception escaped the reader: %s\n", target,
                 error.what());
  }
}

void NoteClearError(const char* target, const std::exception& error) {
  static const bool verbose = [] {
    const char* value = std::getenv("FRINGE_FUZZ_VERBOSE");
    return value != nullptr && std::string(value) == "1";
  }();
  if (verbose) std::fprintf(stderr, "fuzz: %s: clear error: %s\n", target, error.what());
}

void Fail(const char* target, const std::string& what) {
  std::fprintf(stderr, "fuzz: %s: %s\n", target, what.c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace fringe::fuzz
