// Strict reading of JSON documents (scenes, options, manifests): every key must be known, every
// value of the right type and within its bounds, and every failure names the source file, the
// JSON path (RFC 6901 pointer) and the violated bound.
#ifndef FRINGE_UTIL_JSON_READER_H_
#define FRINGE_UTIL_JSON_READER_H_

#include <cstddef>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace fringe {

// A closed or open interval a number must lie in.
struct Bounds {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false;
  bool hi_open = false;

  static Bounds Any() { return {}; }
  static Bounds Positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
  static Bounds AtLeast(double lo) { return {lo, std::numeric_limits<double>::infinity()}; }
  static Bounds Closed(double lo, double hi) { return {lo, hi}; }
  static Bounds LeftOpen(double lo, double hi) { return {lo, hi, true, false}; }

  bool Contains(double value) const;
  std::string Describe() const;  // e.g. "in (0, 1]", "> 0", ">= 3"
};

// The bounds every JSON document is parsed within, checked before any value is built, so that no
// file can exhaust the stack (nesting) or the memory (a DOM is ~10x its text) before a reader
// sees it. Far above any file Fringe writes: a grains.json of 10^4 grains holds ~2 x 10^5 values.
constexpr int kMaxJsonDepth = 256;                       // nested arrays and objects
constexpr size_t kMaxJsonArraySize = 1000000;            // elements of one array
constexpr size_t kMaxJsonValues = 5000000;               // values in the whole document
constexpr std::uintmax_t kMaxJsonFileBytes = 256 << 20;  // LoadJsonFile: 256 MiB

// Parses text as JSON. Throws std::runtime_error naming `source` on a syntax error (with
// line:column), a duplicate key in an object (which nlohmann would silently drop), a number out
// of the range of a double, or a bound above (each with the JSON pointer where it happens).
nlohmann::json ParseJson(const std::string& text, const std::string& source);
// Reads and parses a JSON file (errors name the path); a file above kMaxJsonFileBytes is
// refused before it is read.
nlohmann::json LoadJsonFile(const std::string& path);

// Reads one JSON object. Each accessor marks its key as used; Finish() throws on any key that
// was not read, so misspelt keys never pass silently. Errors read
// "<source>: <pointer>: <what>", e.g. "scene.json: /grains/3/radius = -1: must be > 0".
class JsonObjectReader {
 public:
  // Throws if `value` is not an object.
  JsonObjectReader(const nlohmann::json& value, std::string pointer, std::string source);

  bool Has(const std::string& key) const;
  // The raw value, or nullptr if absent; marks the key used.
  const nlohmann::json* Get(const std::string& key);
  const nlohmann::json& Required(const std::string& key);

  double Number(const std::string& key, double default_value, const Bounds& bounds);
  double RequiredNumber(const std::string& key, const Bounds& bounds);
  // Absent or null: std::nullopt.
  std::optional<double> OptionalNumber(const std::string& key, const Bounds& bounds);
  int Integer(const std::string& key, int default_value, int lo, int hi);
  int RequiredInteger(const std::string& key, int lo, int hi);
  unsigned long long Unsigned(const std::string& key, unsigned long long default_value);
  bool Bool(const std::string& key, bool default_value);
  std::string String(const std::string& key, const std::string& default_value);
  std::string RequiredString(const std::string& key);
  // A string that must be one of `choices`.
  std::string Choice(const std::string& key,
                     const std::string& default_value,
                     const std::vector<std::string>& choices);
  // An array of numbers, each within `bounds`, with a size in [min_size, max_size].
  std::vector<double> Numbers(const std::string& key,
                              const std::vector<double>& default_value,
                              const Bounds& bounds,
                              size_t min_size,
                              size_t max_size);
  // The object under `key` (which must be an object); absent: std::nullopt.
  std::optional<JsonObjectReader> Object(const std::string& key);

  // Throws naming the first key that no accessor read.
  void Finish() const;

  std::string PointerOf(const std::string& key) const;
  const std::string& pointer() const { return pointer_; }
  const std::string& source() const { return source_; }
  [[noreturn]] void Fail(const std::string& key, const std::string& message) const;

 private:
  const nlohmann::json& value_;
  std::string pointer_;
  std::string source_;
  std::set<std::string> used_;
};

// "<source>: <pointer>: <message>" as a std::runtime_error.
[[noreturn]] void ThrowJsonError(const std::string& source,
                                 const std::string& pointer,
                                 const std::string& message);
// Escapes a key for use in a JSON pointer (~ -> ~0, / -> ~1).
std::string JsonPointerEscape(const std::string& key);

}  // namespace fringe

#endif  // FRINGE_UTIL_JSON_READER_H_
