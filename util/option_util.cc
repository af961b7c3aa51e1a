#include "util/option_util.h"

#include <cstdio>

namespace fringe {

std::string FormatValue(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.6g", value);
  return buffer;
}

void ThrowOptionError(const std::string& options_type,
                      const std::string& field,
                      const std::string& value,
                      const std::string& bound) {
  throw std::invalid_argument(options_type + "." + field + " = " + value + ": must be " + bound);
}

}  // namespace fringe
