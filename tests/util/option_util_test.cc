// The option error every Check() throws, its number format, and enum names.
#include "util/option_util.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace fringe {
namespace {

enum class Colour { kRed, kGreen };
std::string ToString(Colour c) { return c == Colour::kRed ? "red" : "green"; }

TEST(OptionUtil, ErrorNamesTypeFieldValueAndBound) {
  try {
    ThrowOptionError("DetectOptions", "threshold_block_px", FormatValue(4), "odd and >= 3");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "DetectOptions.threshold_block_px = 4: must be odd and >= 3");
  }
}

TEST(OptionUtil, NumbersReadAsInMessages) {
  EXPECT_EQ(FormatValue(0.8), "0.8");
  EXPECT_EQ(FormatValue(1e-6), "1e-06");
  EXPECT_EQ(FormatValue(5184), "5184");
  EXPECT_EQ(FormatValue(1.0 / 3.0), "0.333333");
}

TEST(OptionUtil, EnumFromNameListsTheKnownNames) {
  EXPECT_EQ(EnumFromName("green", {Colour::kRed, Colour::kGreen}, "colour"), Colour::kGreen);
  try {
    EnumFromName("blue", {Colour::kRed, Colour::kGreen}, "colour");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "unknown colour 'blue' (known: red, green)");
  }
}

}  // namespace
}  // namespace fringe
