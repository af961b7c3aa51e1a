// What every fuzz target shares: a scratch file for the readers that take only a
// path, and the rule that decides which outcomes of a reader are expected. A reader given any
// bytes must return a result or throw its documented clear error (std::runtime_error or
// std::invalid_argument); anything else — a crash, a sanitizer report, std::bad_alloc from a huge
// allocation, another exception, a timeout — is left to surface, and libFuzzer reports it.
#ifndef FRINGE_FUZZ_FUZZ_UTIL_H_
#define FRINGE_FUZZ_FUZZ_UTIL_H_

#include <cstddef>
#include <cstdint>
#include <exception>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace fringe::fuzz {

// A folder private to this process, in /dev/shm (memory: the fuzzer writes a file per input)
// or, without /dev/shm, in $TMPDIR or /tmp. Created on first use, removed at exit.
const std::string& ScratchDir();

// A file in ScratchDir(), rewritten for every input.
class ScratchFile {
 public:
  explicit ScratchFile(const std::string& name);  // e.g. "input.tif"
  // Replaces the file's contents with `size` bytes; returns its path.
  const std::string& Write(const uint8_t* data, size_t size);
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// The input as a string (the in-memory parsers take text).
inline std::string Text(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

// A nlohmann::json exception that a reader let through instead of wrapping it in its own
// message: printed to stderr the first time each kind (its id) is seen, so that a run says which
// escape. With FRINGE_FUZZ_STRICT_JSON=1 in the environment it aborts instead (to find and
// minimise the input that lets it through).
void NoteEscapedJsonException(const char* target, const nlohmann::json::exception& error);

// With FRINGE_FUZZ_VERBOSE=1 in the environment, prints an expected error's message to stderr
// (to check what the seeds reach; off while fuzzing).
void NoteClearError(const char* target, const std::exception& error);

// Prints "fuzz: <target>: <what>" and aborts: a broken promise of the reader (a result it
// documents not to return, a round trip that fails). libFuzzer reports the abort as a crash.
[[noreturn]] void Fail(const char* target, const std::string& what);

// Runs `read()`; returns normally when it returns or throws an expected error (see the file
// comment). Every other exception propagates out of LLVMFuzzerTestOneInput and aborts.
template <typename Read>
void ExpectClearError(const char* target, Read&& read) {
  try {
    read();
  } catch (const nlohmann::json::exception& error) {
    NoteEscapedJsonException(target, error);
  } catch (const std::runtime_error& error) {
    NoteClearError(target, error);
  } catch (const std::invalid_argument& error) {
    NoteClearError(target, error);
  }
}

// Runs `step()`, which must not throw at all (e.g. reading back what a writer made of an
// accepted input); any exception is Fail() naming `what`.
template <typename Step>
void ExpectNoError(const char* target, const char* what, Step&& step) {
  try {
    step();
  } catch (const std::exception& error) {
    Fail(target, std::string(what) + " threw: " + error.what());
  }
}

}  // namespace fringe::fuzz

#define FRINGE_FUZZ_CHECK(target, condition) \
  ((condition) ? (void)0 : ::fringe::fuzz::Fail(target, "check failed: " #condition))

#endif  // FRINGE_FUZZ_FUZZ_UTIL_H_
