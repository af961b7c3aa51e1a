// fringe_hostile_corpus DIR: writes the hostile corpus into DIR, for fuzzers (seed them from
// DIR/images/, DIR/json/<loader>/, DIR/csv/<reader>/) and for people trying a build by hand, and
// lists its cases: the images (tests/hostile/image_corpus.h) with their expected outcome, then the
// JSON and CSV files (tests/hostile/text_corpus.h) with the command that reads each.
#include <cstdio>
#include <exception>
#include <string>

#include "tests/hostile/image_corpus.h"
#include "tests/hostile/text_corpus.h"

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "--help") {
    std::fprintf(
        stderr,
        "usage: %s DIR (writes DIR/images/, DIR/special/, DIR/json/, DIR/csv/, DIR/support/)\n",
        argv[0]);
    return 2;
  }
  try {
    const auto cases = fringe::testing::WriteImageCorpus(argv[1]);
    for (const auto& c : cases) {
      const std::string outcome = c.read ? "read " + std::to_string(c.width) + "x" +
                                               std::to_string(c.height) + "x" +
                                               std::to_string(c.channels)
                                         : "refused";
      std::printf("%-24s %-12s %-10s %s (%s)\n", c.name.c_str(), outcome.c_str(), c.role.c_str(),
                  c.reference.c_str(), c.what.c_str());
    }
    const auto text = fringe::testing::WriteTextCorpus(argv[1]);
    for (const auto& c : text) {
      std::printf("%-40s exit %d  %s (%s)\n", c.name.c_str(), c.exit_code, c.file.c_str(),
                  c.what.c_str());
    }
    std::printf("%zu image cases, %zu text cases in %s\n", cases.size(), text.size(), argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", argv[0], e.what());
    return 1;
  }
  return 0;
}
