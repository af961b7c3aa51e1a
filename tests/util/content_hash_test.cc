// The content hash: FNV-1a evaluated byte by byte, and its continuation property.
#include "util/content_hash.h"

#include <gtest/gtest.h>

#include <string>

namespace fringe {
namespace {

// The published FNV-1a offset basis is 14695981039346656037; Fringe's has lost its last digit.
// The prime and the xor-then-multiply order are FNV-1a's, so the hash mixes as well, and its
// values are the resume keys of every run already on disk: it stays as it is, and this test
// pins the algorithm (an independent byte-by-byte evaluation), not the published vectors.
TEST(ContentHash, IsFnv1aWithFringesBasis) {
  EXPECT_EQ(kFnv1aBasis, 1469598103934665603ull);
  EXPECT_EQ(Fnv1a(""), kFnv1aBasis);
  constexpr std::uint64_t kPrime = 1099511628211ull;
  std::uint64_t h = kFnv1aBasis;
  for (unsigned char c : std::string("foobar")) h = (h ^ c) * kPrime;
  EXPECT_EQ(Fnv1a("foobar"), h);
  EXPECT_EQ(HashHex(""), "14650fb0739d0383");
}

TEST(ContentHash, ContinuesAcrossPieces) {
  EXPECT_EQ(Fnv1a("bar", Fnv1a("foo")), Fnv1a("foobar"));
  EXPECT_NE(HashHex("step 1"), HashHex("step 2"));
}

}  // namespace
}  // namespace fringe
