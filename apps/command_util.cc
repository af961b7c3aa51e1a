#include "apps/command_util.h"

#include <exception>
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

}  // namespace fringe
