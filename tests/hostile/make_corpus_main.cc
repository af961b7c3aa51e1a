// fringe_hostile_corpus DIR: writes the hostile image corpus (tests/hostile/image_corpus.h) into
// DIR, for fuzzers (seed them from DIR/images/) and for people trying a build by hand, and lists
// its cases: name, expected outcome, file, what it is.
#include <cstdio>
#include <exception>
#include <string>

#include "tests/hostile/image_corpus.h"

int main(int argc, char** argv) {
  if (argc != 2 || std::string(argv[1]) == "--help") {
    std::fprintf(stderr, "usage: %s DIR (writes DIR/images/ and DIR/special/)\n", argv[0]);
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
    std::printf("%zu cases in %s\n", cases.size(), argv[1]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", argv[0], e.what());
    return 1;
  }
  return 0;
}
