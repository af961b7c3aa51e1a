// What every options struct shares: the "Options.field = value: must be bound" error of its
// Check(), numbers formatted for such messages, and name tables for enums that appear in JSON
// or on the command line (each enum has ToString; FromString goes through EnumFromName).
#ifndef FRINGE_UTIL_OPTION_UTIL_H_
#define FRINGE_UTIL_OPTION_UTIL_H_

#include <initializer_list>
#include <stdexcept>
#include <string>

namespace fringe {

// A number as it reads in an error message ("%.6g": 0.8, 1e-06, 5184).
std::string FormatValue(double value);

// Throws std::invalid_argument("<options_type>.<field> = <value>: must be <bound>").
[[noreturn]] void ThrowOptionError(const std::string& options_type,
                                   const std::string& field,
                                   const std::string& value,
                                   const std::string& bound);

// The enum value whose ToString is `name`; otherwise std::invalid_argument
// "unknown <what> '<name>' (known: a, b, c)".
template <typename Range>
auto EnumFromName(const std::string& name, const Range& values, const char* what) {
  std::string known;
  for (auto v : values) {
    if (ToString(v) == name) return v;
    known += (known.empty() ? "" : ", ") + ToString(v);
  }
  throw std::invalid_argument("unknown " + std::string(what) + " '" + name + "' (known: " + known +
                              ")");
}
template <typename Enum>
Enum EnumFromName(const std::string& name, std::initializer_list<Enum> values, const char* what) {
  return EnumFromName<std::initializer_list<Enum>>(name, values, what);
}

}  // namespace fringe

#endif  // FRINGE_UTIL_OPTION_UTIL_H_
