// FNV-1a (64 bit): the content hash Fringe keeps of its inputs and options (a step's resume key,
// a run's identity) and that its tests use to see whether a folder changed. Not cryptographic:
// it tells edits apart, not adversaries. The basis is the published FNV-1a basis less its last
// digit (1469598103934665603, not 14695981039346656037): the prime and the mixing are FNV-1a's,
// and the values are the resume keys of every run on disk, so it stays.
#ifndef FRINGE_UTIL_CONTENT_HASH_H_
#define FRINGE_UTIL_CONTENT_HASH_H_

#include <cstdint>
#include <cstdio>
#include <string>

namespace fringe {

constexpr std::uint64_t kFnv1aBasis = 1469598103934665603ull;

// The hash of `bytes`, continuing from `h` (the basis for a fresh hash).
inline std::uint64_t Fnv1a(const std::string& bytes, std::uint64_t h = kFnv1aBasis) {
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

// A hash as 16 hex digits.
inline std::string HexOf(std::uint64_t h) {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

// FNV-1a of `bytes` as 16 hex digits.
inline std::string HashHex(const std::string& bytes) { return HexOf(Fnv1a(bytes)); }

}  // namespace fringe

#endif  // FRINGE_UTIL_CONTENT_HASH_H_
