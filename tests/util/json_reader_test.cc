#include "util/json_reader.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace fringe {
namespace {

TEST(Bounds, DescribesAndContains) {
  EXPECT_EQ(Bounds::Positive().Describe(), "> 0");
  EXPECT_EQ(Bounds::Closed(0, 1).Describe(), "in [0, 1]");
  EXPECT_EQ(Bounds::LeftOpen(0, 1).Describe(), "in (0, 1]");
  EXPECT_EQ(Bounds::AtLeast(3).Describe(), ">= 3");
  EXPECT_FALSE(Bounds::Positive().Contains(0.0));
  EXPECT_TRUE(Bounds::Closed(0, 1).Contains(1.0));
  EXPECT_FALSE(Bounds::Any().Contains(std::numeric_limits<double>::infinity()));
  EXPECT_FALSE(Bounds::Any().Contains(std::nan("")));
}

TEST(JsonObjectReader, ReadsDefaultsAndFlagsUnreadKeys) {
  const nlohmann::json j = {{"a", 2.5}, {"n", 3}, {"s", "x"}, {"extra", true}};
  JsonObjectReader r(j, "/opts", "o.json");
  EXPECT_DOUBLE_EQ(r.Number("a", 0, Bounds::Positive()), 2.5);
  EXPECT_DOUBLE_EQ(r.Number("missing", 7, Bounds::Positive()), 7);
  EXPECT_EQ(r.Integer("n", 0, 0, 10), 3);
  EXPECT_EQ(r.Choice("s", "y", {"x", "y"}), "x");
  try {
    r.Finish();
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "o.json: /opts/extra: unknown key");
  }
}

TEST(JsonObjectReader, TypeAndRangeErrors) {
  const nlohmann::json j = {{"n", 2.5}, {"v", {1, 2, "x"}}, {"o", 3}};
  JsonObjectReader r(j, "", "o.json");
  EXPECT_THROW(r.Integer("n", 0, 0, 10), std::runtime_error);
  try {
    r.Numbers("v", {}, Bounds::Any(), 1, 5);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "o.json: /v/2: expected a number, got string");
  }
  EXPECT_THROW(r.Object("o"), std::runtime_error);
  EXPECT_THROW(JsonObjectReader(nlohmann::json::array(), "/x", "o.json"), std::runtime_error);
}

// The message ParseJson throws for `text` ("" when it parses).
std::string ParseError(const std::string& text) {
  try {
    ParseJson(text, "d.json");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(ParseJson, RefusesDuplicateKeysNamingThePointer) {
  EXPECT_EQ(ParseError(R"({"a": {"b": 1, "c": [{"k": 1, "k": 2}]}})"),
            "d.json: /a/c/0/k: duplicate key \"k\" (a key may appear once in an object)");
  EXPECT_EQ(ParseError(R"({"a": 1, "b": {"a": 2}})"), "");  // the same key in two objects
}

TEST(ParseJson, NamesTheFieldOfANumberBeyondADouble) {
  const std::string e = ParseError("{\"x\": [1, -1e400]}");
  EXPECT_EQ(e.rfind("d.json:1:", 0), 0u) << e;
  EXPECT_NE(e.find(": /x/1 = -1e400: out of the range of a double"), std::string::npos) << e;
  EXPECT_EQ(ParseError("{\"x\": 1e308}"), "");
}

TEST(ParseJson, BoundsTheNestingAndTheArrays) {
  const std::string deep_ok = std::string(kMaxJsonDepth, '[') + std::string(kMaxJsonDepth, ']');
  EXPECT_EQ(ParseError(deep_ok), "");
  const std::string deep = "[" + deep_ok + "]";
  EXPECT_NE(ParseError(deep).find("d.json: nested deeper than 256 levels"), std::string::npos)
      << ParseError(deep);
  std::string wide = "{\"a\": [0";
  for (size_t i = 1; i <= kMaxJsonArraySize; ++i) wide += ",0";
  EXPECT_EQ(ParseError(wide + "]}"),
            "d.json: /a: more than 1000000 elements: the bound on a JSON array "
            "(kMaxJsonArraySize)");
}

TEST(ParseJson, SyntaxErrorsGiveLineAndColumn) {
  EXPECT_NE(ParseError("{\n  \"a\": 1,\n}").find("d.json:3:1: invalid JSON: syntax error"),
            std::string::npos)
      << ParseError("{\n  \"a\": 1,\n}");
}

TEST(JsonObjectReader, EscapesPointerTokens) { EXPECT_EQ(JsonPointerEscape("a/b~c"), "a~1b~0c"); }

// fuzz found both (fuzz/regressions.md): a number beyond a double escaped ParseJson as
// nlohmann's out_of_range instead of an error naming the file, and a document nested 10^5 deep
// overflowed the stack when a loader copied or printed it.
TEST(ParseJson, NumberOverflowAndDeepNestingAreClearErrors) {
  try {
    ParseJson("{\"width\": 1e400}", "scene.json");
    FAIL() << "1e400 was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "scene.json:1:15: /width = 1e400: out of the range of a double");
  }
  const std::string deep =
      "{\"metadata\": " + std::string(100000, '[') + std::string(100000, ']') + "}";
  try {
    ParseJson(deep, "experiment.json");
    FAIL() << "10^5 levels were accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("experiment.json: nested deeper than 256 levels", 0), 0u)
        << e.what();
  }
  // 256 levels, and brackets inside strings, are fine.
  EXPECT_NO_THROW(ParseJson(std::string(256, '[') + std::string(256, ']'), "ok.json"));
  EXPECT_NO_THROW(ParseJson("\"" + std::string(1000, '[') + "\\\"\"", "ok.json"));
}

}  // namespace
}  // namespace fringe
