#include "imaging/json_reader.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "imaging/atomic_file.h"

namespace fringe {
namespace {

std::string FormatNumber(double v) {
  std::ostringstream ss;
  ss.precision(10);
  ss << v;
  return ss.str();
}

std::string TypeName(const nlohmann::json& v) { return v.type_name(); }

}  // namespace

bool Bounds::Contains(double value) const {
  if (!std::isfinite(value)) return false;
  if (lo_open ? !(value > lo) : !(value >= lo)) return false;
  if (hi_open ? !(value < hi) : !(value <= hi)) return false;
  return true;
}

std::string Bounds::Describe() const {
  const bool has_lo = std::isfinite(lo);
  const bool has_hi = std::isfinite(hi);
  if (has_lo && has_hi) {
    return std::string("in ") + (lo_open ? "(" : "[") + FormatNumber(lo) + ", " + FormatNumber(hi) +
           (hi_open ? ")" : "]");
  }
  if (has_lo) return std::string(lo_open ? "> " : ">= ") + FormatNumber(lo);
  if (has_hi) return std::string(hi_open ? "< " : "<= ") + FormatNumber(hi);
  return "finite";
}

namespace {

// Deeper nesting is refused before parsing: nlohmann's copy and dump recurse once per level, so a
// document 10^5 levels deep overflowed the stack in the loaders (fuzz/regressions.md). Fringe's
// own documents are less than 10 levels deep.
constexpr int kMaxJsonDepth = 512;

// "<source>:<line>:<column>" of the 1-based byte `byte` of `text`.
std::string Position(const std::string& text, const std::string& source, size_t byte) {
  size_t line = 1, column = 1;
  for (size_t i = 0; i + 1 < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  return source + ":" + std::to_string(line) + ":" + std::to_string(column);
}

// Throws at the first bracket that opens level kMaxJsonDepth + 1 (outside strings); malformed
// text is left to the parser.
void CheckDepth(const std::string& text, const std::string& source) {
  int depth = 0;
  bool in_string = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') {
        ++i;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth) {
        throw std::runtime_error(Position(text, source, i + 1) +
                                 ": invalid JSON: nested deeper than " +
                                 std::to_string(kMaxJsonDepth) + " levels");
      }
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
}

}  // namespace

nlohmann::json ParseJson(const std::string& text, const std::string& source) {
  CheckDepth(text, source);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // The byte offset as line:column for people.
    std::string what = e.what();
    const size_t pos = what.find("syntax error");
    if (pos != std::string::npos) what = what.substr(pos);
    throw std::runtime_error(Position(text, source, e.byte) + ": invalid JSON: " + what);
  } catch (const nlohmann::json::out_of_range& e) {
    // A number beyond a double (1e400): nlohmann reports it as out_of_range 406, with no offset.
    std::string what = e.what();
    const size_t pos = what.find("number overflow");
    if (pos != std::string::npos) what = what.substr(pos);
    throw std::runtime_error(source + ": invalid JSON: " + what +
                             " (beyond the range of a double)");
  }
}

nlohmann::json LoadJsonFile(const std::string& path) {
  return ParseJson(ReadFileToString(path), path);
}

void ThrowJsonError(const std::string& source,
                    const std::string& pointer,
                    const std::string& message) {
  // "path = value: bound" reads better than "path: = value: bound".
  const char* separator = message.rfind("= ", 0) == 0 ? " " : ": ";
  throw std::runtime_error(source + ": " + (pointer.empty() ? "/" : pointer) + separator + message);
}

std::string JsonPointerEscape(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

JsonObjectReader::JsonObjectReader(const nlohmann::json& value,
                                   std::string pointer,
                                   std::string source)
    : value_(value), pointer_(std::move(pointer)), source_(std::move(source)) {
  if (!value_.is_object()) {
    ThrowJsonError(source_, pointer_, "expected an object, got " + TypeName(value_));
  }
}

std::string JsonObjectReader::PointerOf(const std::string& key) const {
  return pointer_ + "/" + JsonPointerEscape(key);
}

void JsonObjectReader::Fail(const std::string& key, const std::string& message) const {
  ThrowJsonError(source_, key.empty() ? pointer_ : PointerOf(key), message);
}

bool JsonObjectReader::Has(const std::string& key) const { return value_.contains(key); }

const nlohmann::json* JsonObjectReader::Get(const std::string& key) {
  used_.insert(key);
  auto it = value_.find(key);
  return it == value_.end() ? nullptr : &*it;
}

const nlohmann::json& JsonObjectReader::Required(const std::string& key) {
  const nlohmann::json* v = Get(key);
  if (v == nullptr) ThrowJsonError(source_, pointer_, "missing required key \"" + key + "\"");
  return *v;
}

double JsonObjectReader::RequiredNumber(const std::string& key, const Bounds& bounds) {
  const nlohmann::json& v = Required(key);
  if (!v.is_number()) Fail(key, "expected a number, got " + TypeName(v));
  const double d = v.get<double>();
  if (!bounds.Contains(d)) Fail(key, "= " + FormatNumber(d) + ": must be " + bounds.Describe());
  return d;
}

double JsonObjectReader::Number(const std::string& key,
                                double default_value,
                                const Bounds& bounds) {
  if (!Has(key)) {
    used_.insert(key);
    return default_value;
  }
  return RequiredNumber(key, bounds);
}

std::optional<double> JsonObjectReader::OptionalNumber(const std::string& key,
                                                       const Bounds& bounds) {
  used_.insert(key);
  if (!Has(key) || value_.at(key).is_null()) return std::nullopt;
  return RequiredNumber(key, bounds);
}

int JsonObjectReader::RequiredInteger(const std::string& key, int lo, int hi) {
  const nlohmann::json& v = Required(key);
  if (!v.is_number_integer()) Fail(key, "expected an integer, got " + v.dump());
  const long long i = v.get<long long>();
  if (i < lo || i > hi) {
    Fail(key, "= " + std::to_string(i) + ": must be in [" + std::to_string(lo) + ", " +
                  std::to_string(hi) + "]");
  }
  return static_cast<int>(i);
}

int JsonObjectReader::Integer(const std::string& key, int default_value, int lo, int hi) {
  if (!Has(key)) {
    used_.insert(key);
    return default_value;
  }
  return RequiredInteger(key, lo, hi);
}

unsigned long long JsonObjectReader::Unsigned(const std::string& key,
                                              unsigned long long default_value) {
  const nlohmann::json* v = Get(key);
  if (v == nullptr) return default_value;
  if (!v->is_number_unsigned()) Fail(key, "expected a non-negative integer, got " + v->dump());
  return v->get<unsigned long long>();
}

bool JsonObjectReader::Bool(const std::string& key, bool default_value) {
  const nlohmann::json* v = Get(key);
  if (v == nullptr) return default_value;
  if (!v->is_boolean()) Fail(key, "expected true or false, got " + v->dump());
  return v->get<bool>();
}

std::string JsonObjectReader::RequiredString(const std::string& key) {
  const nlohmann::json& v = Required(key);
  if (!v.is_string()) Fail(key, "expected a string, got " + TypeName(v));
  return v.get<std::string>();
}

std::string JsonObjectReader::String(const std::string& key, const std::string& default_value) {
  if (!Has(key)) {
    used_.insert(key);
    return default_value;
  }
  return RequiredString(key);
}

std::string JsonObjectReader::Choice(const std::string& key,
                                     const std::string& default_value,
                                     const std::vector<std::string>& choices) {
  const std::string s = String(key, default_value);
  for (const auto& c : choices) {
    if (s == c) return s;
  }
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : ", ") + c;
  Fail(key, "= \"" + s + "\": must be one of " + list);
}

std::vector<double> JsonObjectReader::Numbers(const std::string& key,
                                              const std::vector<double>& default_value,
                                              const Bounds& bounds,
                                              size_t min_size,
                                              size_t max_size) {
  const nlohmann::json* v = Get(key);
  if (v == nullptr) return default_value;
  if (!v->is_array()) Fail(key, "expected an array of numbers, got " + TypeName(*v));
  if (v->size() < min_size || v->size() > max_size) {
    Fail(key,
         "has " + std::to_string(v->size()) + " values: must have " +
             (min_size == max_size ? std::to_string(min_size)
                                   : std::to_string(min_size) + " to " + std::to_string(max_size)));
  }
  std::vector<double> out;
  for (size_t i = 0; i < v->size(); ++i) {
    const auto& e = (*v)[i];
    const std::string p = PointerOf(key) + "/" + std::to_string(i);
    if (!e.is_number()) ThrowJsonError(source_, p, "expected a number, got " + TypeName(e));
    const double d = e.get<double>();
    if (!bounds.Contains(d)) {
      ThrowJsonError(source_, p, "= " + FormatNumber(d) + ": must be " + bounds.Describe());
    }
    out.push_back(d);
  }
  return out;
}

std::optional<JsonObjectReader> JsonObjectReader::Object(const std::string& key) {
  const nlohmann::json* v = Get(key);
  if (v == nullptr) return std::nullopt;
  return JsonObjectReader(*v, PointerOf(key), source_);
}

void JsonObjectReader::Finish() const {
  for (auto it = value_.begin(); it != value_.end(); ++it) {
    if (used_.count(it.key()) == 0) {
      ThrowJsonError(source_, PointerOf(it.key()), "unknown key");
    }
  }
}

}  // namespace fringe
