#include "util/output_folder.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace fringe {

void CreateOutputFolder(const std::string& option, const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(dir, ec);
  if (fs::exists(st) && !fs::is_directory(st)) {
    throw std::runtime_error(option + " " + dir + ": exists and is not a folder");
  }
  fs::create_directories(dir, ec);
  if (ec)
    throw std::runtime_error(option + " " + dir + ": cannot create the folder: " + ec.message());
  if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    throw std::runtime_error(option + " " + dir +
                             ": cannot write into the folder: " + std::strerror(errno));
  }
}

}  // namespace fringe
