#include "util/json_reader.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <unordered_set>
#include <vector>

#include "util/atomic_file.h"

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

// Turns a byte offset into "line:column" for people.
std::string LineColumn(const std::string& text, size_t byte) {
  size_t line = 1, column = 1;
  for (size_t i = 0; i + 1 < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  return std::to_string(line) + ":" + std::to_string(column);
}

// A SAX pass that builds nothing: it checks the bounds, duplicate keys and number overflow
// before the DOM is built, and knows the JSON pointer of the value it is at, so that every
// error says where.
class StrictJsonCheck {
 public:
  using json = nlohmann::json;

  // `locate` turns a byte offset of the input into "source:line:column".
  StrictJsonCheck(std::function<std::string(size_t)> locate, const std::string& source)
      : locate_(std::move(locate)), source_(source) {}

  bool null() { return Scalar(); }
  bool boolean(bool) { return Scalar(); }
  bool number_integer(json::number_integer_t) { return Scalar(); }
  bool number_unsigned(json::number_unsigned_t) { return Scalar(); }
  bool number_float(json::number_float_t, const json::string_t&) { return Scalar(); }
  bool string(json::string_t&) { return Scalar(); }
  bool binary(json::binary_t&) { return Scalar(); }
  bool start_object(std::size_t) { return Open(true); }
  bool start_array(std::size_t) { return Open(false); }
  bool end_object() { return Close(); }
  bool end_array() { return Close(); }

  bool key(json::string_t& key) {
    Frame& f = frames_.back();
    if (!f.keys.insert(key).second) {
      ThrowJsonError(source_, Pointer(frames_.size() - 1) + "/" + JsonPointerEscape(key),
                     "duplicate key \"" + key + "\" (a key may appear once in an object)");
    }
    f.key = key;
    f.has_key = true;
    return true;
  }

  bool parse_error(std::size_t byte, const std::string& token, const json::exception& e) {
    const std::string where = locate_(byte);
    if (e.id == 406) {  // out_of_range.406: a number beyond a double
      throw std::runtime_error(where + ": " + (frames_.empty() ? "/" : Pointer()) + " = " + token +
                               ": out of the range of a double");
    }
    std::string what = e.what();
    const size_t pos = what.find("syntax error");
    if (pos != std::string::npos) what = what.substr(pos);
    throw std::runtime_error(where + ": invalid JSON: " + what);
  }

 private:
  struct Frame {
    bool object = false;
    size_t index = 0;  // arrays: the element being read
    std::string key;   // objects: the member being read
    bool has_key = false;
    std::unordered_set<std::string> keys;
  };

  // A value begins at the current position.
  void Enter() {
    if (++values_ > kMaxJsonValues) {
      ThrowJsonError(source_, Pointer(),
                     "more than " + std::to_string(kMaxJsonValues) +
                         " values: the bound on a JSON document (kMaxJsonValues)");
    }
    if (!frames_.empty() && !frames_.back().object && frames_.back().index >= kMaxJsonArraySize) {
      ThrowJsonError(source_, Pointer(frames_.size() - 1),
                     "more than " + std::to_string(kMaxJsonArraySize) +
                         " elements: the bound on a JSON array (kMaxJsonArraySize)");
    }
  }
  // The value at the current position ended.
  void Leave() {
    if (!frames_.empty() && !frames_.back().object) ++frames_.back().index;
  }
  bool Scalar() {
    Enter();
    Leave();
    return true;
  }
  bool Open(bool object) {
    Enter();
    if (frames_.size() >= static_cast<size_t>(kMaxJsonDepth)) {
      std::string at = Pointer();
      if (at.size() > 40) at = at.substr(0, 40) + "...";
      throw std::runtime_error(source_ + ": nested deeper than " + std::to_string(kMaxJsonDepth) +
                               " levels, the bound on JSON nesting (kMaxJsonDepth), at " + at);
    }
    frames_.emplace_back();
    frames_.back().object = object;
    return true;
  }
  bool Close() {
    frames_.pop_back();
    Leave();
    return true;
  }
  // The pointer of the current value, from the outermost `depth` frames.
  std::string Pointer(size_t depth) const {
    std::string p;
    for (size_t i = 0; i < depth; ++i) {
      const Frame& f = frames_[i];
      if (!f.object) {
        p += "/" + std::to_string(f.index);
      } else if (f.has_key) {
        p += "/" + JsonPointerEscape(f.key);
      }
    }
    return p;
  }
  std::string Pointer() const { return Pointer(frames_.size()); }

  std::function<std::string(size_t)> locate_;
  const std::string& source_;
  std::vector<Frame> frames_;
  size_t values_ = 0;
};

// An input iterator over a stream buffer that keeps every character it steps over, so that the
// strict pass reads a file once, stops reading where a bound is broken, and hands the text it
// read to the DOM parse when nothing was.
class RecordingIterator {
 public:
  using iterator_category = std::input_iterator_tag;
  using value_type = char;
  using difference_type = std::ptrdiff_t;
  using pointer = const char*;
  using reference = char;

  RecordingIterator() = default;  // the end
  RecordingIterator(std::streambuf* buffer, std::string* text) : buffer_(buffer), text_(text) {}

  char operator*() const { return std::char_traits<char>::to_char_type(buffer_->sgetc()); }
  RecordingIterator& operator++() {
    text_->push_back(std::char_traits<char>::to_char_type(buffer_->sbumpc()));
    return *this;
  }
  bool operator==(const RecordingIterator& other) const { return AtEnd() == other.AtEnd(); }
  bool operator!=(const RecordingIterator& other) const { return !(*this == other); }

 private:
  bool AtEnd() const {
    return buffer_ == nullptr ||
           std::char_traits<char>::eq_int_type(buffer_->sgetc(), std::char_traits<char>::eof());
  }
  std::streambuf* buffer_ = nullptr;
  std::string* text_ = nullptr;
};

}  // namespace

nlohmann::json ParseJson(const std::string& text, const std::string& source) {
  StrictJsonCheck check([&](size_t byte) { return source + ":" + LineColumn(text, byte); }, source);
  nlohmann::json::sax_parse(text, &check);
  // The text is known good and within the bounds: the parse below cannot fail.
  return nlohmann::json::parse(text);
}

nlohmann::json LoadJsonFile(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const bool regular = fs::is_regular_file(path, ec);
  const std::uintmax_t bytes = regular ? fs::file_size(path, ec) : 0;
  if (regular && !ec && bytes > kMaxJsonFileBytes) {
    throw std::runtime_error(path + ": " + std::to_string(bytes) + " bytes: larger than the " +
                             std::to_string(kMaxJsonFileBytes) +
                             "-byte bound on a JSON file (kMaxJsonFileBytes)");
  }
  std::ifstream in = OpenFileForReading(path);
  // The strict pass streams the file: a bound broken early (10^7 grains) stops the reading there.
  std::string text;
  if (regular && !ec) text.reserve(bytes);
  StrictJsonCheck check(
      [&](size_t byte) {
        // Only the text read so far is needed: the error is within it.
        return path + ":" + LineColumn(text, byte);
      },
      path);
  nlohmann::json::sax_parse(RecordingIterator(in.rdbuf(), &text), RecordingIterator(), &check);
  if (regular && !ec && text.size() != bytes) {
    throw std::runtime_error(path + ": read failed after " + std::to_string(text.size()) + " of " +
                             std::to_string(bytes) + " bytes");
  }
  return nlohmann::json::parse(text);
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
