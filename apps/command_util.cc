#include "apps/command_util.h"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <exception>
#include <filesystem>
#include <iostream>

namespace fringe {

std::string CommandName(const CLI::App& app) { return app.get_name(); }

int RunCommand(CLI::App& app, int argc, char** argv, const std::function<void()>& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return kExitOk;
  } catch (const CLI::CallForAllHelp&) {
    std::cout << app.help("", CLI::AppFormatMode::All);
    return kExitOk;
  } catch (const CLI::CallForVersion&) {
    std::cout << app.version() << "\n";
    return kExitOk;
  } catch (const CLI::ParseError& e) {
    std::cerr << CommandName(app) << ": usage error: " << e.what() << " (see --help)\n";
    return kExitUsage;
  }
  try {
    body();
  } catch (const std::exception& e) {
    std::cerr << CommandName(app) << ": error: " << e.what() << "\n";
    return kExitFailure;
  }
  return kExitOk;
}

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
