// Internal helpers of the avalanche library: the "Options.field = value: must be bound" message
// every Check() throws (the same text as imaging/option_util.h, which this library cannot link),
// and number formatting for messages.
#ifndef FRINGE_AVALANCHE_CHECK_H_
#define FRINGE_AVALANCHE_CHECK_H_

#include <cstdio>
#include <stdexcept>
#include <string>

namespace fringe {
namespace avalanche_internal {

// A number as it reads in an error message ("%.6g").
inline std::string Num(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.6g", value);
  return buffer;
}

// Throws std::invalid_argument("<type>.<field> = <value>: must be <bound>").
[[noreturn]] inline void OptionFail(const std::string& type,
                                    const std::string& field,
                                    const std::string& value,
                                    const std::string& bound) {
  throw std::invalid_argument(type + "." + field + " = " + value + ": must be " + bound);
}

}  // namespace avalanche_internal
}  // namespace fringe

#endif  // FRINGE_AVALANCHE_CHECK_H_
