// problems/schema.json against the loader and the shipped problems, without a schema library
// (Debian 12 has no C++ JSON Schema validator). A small validator of the keywords the schema uses
// checks the problems and the bad-input corpus; its verdicts are compared with those of an
// independent implementation (python3-jsonschema, tests/data/check_schema.py, output kept in
// tests/data/check_schema.txt), and the keys of every ExpectObject list in the loader must be
// properties in the schema, so the two cannot drift apart silently.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "test_util.h"

namespace gaintune {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

// The subset of JSON Schema 2020-12 that problems/schema.json uses. Unknown keywords fail the
// test (KnownKeywordsOnly), so the subset cannot silently fall behind the schema.
const std::set<std::string> kAssertions = {
    "$ref", "type", "properties", "additionalProperties", "required", "items", "oneOf", "anyOf",
    "not", "enum", "const", "minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum",
    "pattern", "minItems", "maxItems", "minProperties", "uniqueItems"};
const std::set<std::string> kAnnotations = {"$schema", "$id", "$defs", "title", "description", "default"};

class MiniValidator {
 public:
  explicit MiniValidator(Json schema) : root_(std::move(schema)) {}

  // "" when valid, else the JSON pointer of the first failure and the keyword.
  std::string Check(const Json& x) const { return Check(root_, x, ""); }

 private:
  const Json& Resolve(const Json& s) const {
    const std::string ref = s.at("$ref").get<std::string>();
    return root_.at(Json::json_pointer(ref.substr(1)));  // "#/$defs/name"
  }
  static bool IsType(const Json& x, const std::string& t) {
    if (t == "object") return x.is_object();
    if (t == "array") return x.is_array();
    if (t == "string") return x.is_string();
    if (t == "boolean") return x.is_boolean();
    if (t == "number") return x.is_number();
    if (t == "integer") return x.is_number_integer() || (x.is_number_float() && std::floor(x.get<double>()) == x.get<double>());
    return false;
  }
  std::string Check(const Json& s, const Json& x, const std::string& at) const {
    auto fail = [&](const std::string& what) { return (at.empty() ? "/" : at) + ": " + what; };
    if (s.contains("$ref")) {
      const std::string r = Check(Resolve(s), x, at);
      if (!r.empty()) return r;
    }
    if (s.contains("type") && !IsType(x, s["type"].get<std::string>())) return fail("type " + s["type"].get<std::string>());
    if (s.contains("enum") && std::find(s["enum"].begin(), s["enum"].end(), x) == s["enum"].end()) return fail("enum");
    if (s.contains("const") && s["const"] != x) return fail("const");
    if (x.is_number()) {
      const double v = x.get<double>();
      if (s.contains("minimum") && !(v >= s["minimum"].get<double>())) return fail("minimum");
      if (s.contains("maximum") && !(v <= s["maximum"].get<double>())) return fail("maximum");
      if (s.contains("exclusiveMinimum") && !(v > s["exclusiveMinimum"].get<double>())) return fail("exclusiveMinimum");
      if (s.contains("exclusiveMaximum") && !(v < s["exclusiveMaximum"].get<double>())) return fail("exclusiveMaximum");
    }
    if (x.is_string() && s.contains("pattern") &&
        !std::regex_search(x.get<std::string>(), std::regex(s["pattern"].get<std::string>())))
      return fail("pattern");
    if (x.is_array()) {
      if (s.contains("minItems") && x.size() < s["minItems"].get<size_t>()) return fail("minItems");
      if (s.contains("maxItems") && x.size() > s["maxItems"].get<size_t>()) return fail("maxItems");
      if (s.value("uniqueItems", false))
        for (size_t i = 0; i < x.size(); ++i)
          for (size_t j = 0; j < i; ++j)
            if (x[i] == x[j]) return fail("uniqueItems");
      if (s.contains("items"))
        for (size_t i = 0; i < x.size(); ++i) {
          const std::string r = Check(s["items"], x[i], at + "/" + std::to_string(i));
          if (!r.empty()) return r;
        }
    }
    if (x.is_object()) {
      if (s.contains("minProperties") && x.size() < s["minProperties"].get<size_t>()) return fail("minProperties");
      if (s.contains("required"))
        for (const auto& k : s["required"])
          if (!x.contains(k.get<std::string>())) return fail("required " + k.get<std::string>());
      for (auto it = x.begin(); it != x.end(); ++it) {
        const std::string child = at + "/" + it.key();
        if (s.contains("properties") && s["properties"].contains(it.key())) {
          const std::string r = Check(s["properties"][it.key()], it.value(), child);
          if (!r.empty()) return r;
        } else if (s.contains("additionalProperties")) {
          const Json& ap = s["additionalProperties"];
          if (ap.is_boolean() && !ap.get<bool>()) return fail("additionalProperties " + it.key());
          if (ap.is_object()) {
            const std::string r = Check(ap, it.value(), child);
            if (!r.empty()) return r;
          }
        }
      }
    }
    if (s.contains("anyOf")) {
      bool any = false;
      for (const auto& b : s["anyOf"]) any = any || Check(b, x, at).empty();
      if (!any) return fail("anyOf");
    }
    if (s.contains("oneOf")) {
      int n = 0;
      for (const auto& b : s["oneOf"]) n += Check(b, x, at).empty();
      if (n != 1) return fail("oneOf (" + std::to_string(n) + " branches match)");
    }
    if (s.contains("not") && Check(s["not"], x, at).empty()) return fail("not");
    return "";
  }

  Json root_;
};

Json Schema() { return testing::ReadJson("problems/schema.json"); }

// Every subschema, visited with its location.
template <typename F>
void ForEachSubschema(const Json& s, const std::string& at, const F& f) {
  if (!s.is_object()) return;
  f(s, at);
  for (const char* k : {"properties", "$defs"})
    if (s.contains(k))
      for (auto it = s[k].begin(); it != s[k].end(); ++it) ForEachSubschema(it.value(), at + "/" + k + "/" + it.key(), f);
  for (const char* k : {"items", "not", "additionalProperties"})
    if (s.contains(k)) ForEachSubschema(s[k], at + "/" + k, f);
  for (const char* k : {"oneOf", "anyOf"})
    if (s.contains(k))
      for (size_t i = 0; i < s[k].size(); ++i) ForEachSubschema(s[k][i], at + "/" + k + "/" + std::to_string(i), f);
}

TEST(Schema, IsDraft202012AndUsesOnlyKnownKeywords) {
  const Json s = Schema();
  EXPECT_EQ(s.at("$schema"), "https://json-schema.org/draft/2020-12/schema");
  ForEachSubschema(s, "", [](const Json& sub, const std::string& at) {
    for (auto it = sub.begin(); it != sub.end(); ++it)
      EXPECT_TRUE(kAssertions.count(it.key()) || kAnnotations.count(it.key()))
          << at << ": keyword " << it.key() << " is not checked by this test's validator";
    if (sub.contains("$ref")) {
      const std::string ref = sub["$ref"].get<std::string>();
      ASSERT_EQ(ref.rfind("#/$defs/", 0), 0u) << at << ": " << ref;
    }
  });
}

TEST(Schema, EveryObjectTypeRejectsUnknownKeys) {
  // The loader rejects unknown keys everywhere; so must the schema: additionalProperties false on
  // every schema with properties, or (a dispatcher on "type" / "method") on every oneOf branch.
  const Json s = Schema();
  auto closed = [&](const Json& sub) {
    const Json& t = sub.contains("$ref") ? s.at(Json::json_pointer(sub["$ref"].get<std::string>().substr(1))) : sub;
    return t.contains("additionalProperties") && t["additionalProperties"] == false;
  };
  ForEachSubschema(s, "", [&](const Json& sub, const std::string& at) {
    if (!sub.contains("properties")) return;
    if (closed(sub)) return;
    ASSERT_TRUE(sub.contains("oneOf")) << at << ": has properties but no additionalProperties false";
    for (const auto& b : sub["oneOf"]) EXPECT_TRUE(closed(b)) << at << ": a oneOf branch is open";
  });
  // The one deliberate map: bryson max_coordinates, {coordinate name: maximum}.
}

std::set<std::string> SchemaPropertyNames() {
  std::set<std::string> names;
  ForEachSubschema(Schema(), "", [&](const Json& sub, const std::string&) {
    if (sub.contains("properties"))
      for (auto it = sub["properties"].begin(); it != sub["properties"].end(); ++it) names.insert(it.key());
  });
  return names;
}

void CollectKeys(const Json& j, std::set<std::string>* keys, bool skip_values_of_map = false) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (!skip_values_of_map) keys->insert(it.key());
      CollectKeys(it.value(), keys, it.key() == "max_coordinates");
    }
  } else if (j.is_array()) {
    for (const auto& e : j) CollectKeys(e, keys);
  }
}

TEST(Schema, EveryKeyOfTheShippedProblemsIsInTheSchema) {
  const auto names = SchemaPropertyNames();
  for (const char* p : {"problems/kubota-m110x.json", "problems/kubota-m110x-robust.json", "problems/kubota-m110x-realistic.json",
                        "problems/kubota-m110x-half-car.json", "problems/ctms-bus.json"}) {
    std::set<std::string> keys;
    CollectKeys(testing::ReadJson(p), &keys);
    for (const auto& k : keys) EXPECT_TRUE(names.count(k)) << p << ": key " << k << " is not in the schema";
    EXPECT_EQ(testing::ReadJson(p).at("$schema"), "schema.json") << p;
  }
}

TEST(Schema, EveryKeyTheLoaderAllowsIsInTheSchema) {
  // The allowed-key lists of src/io/problem_file.cc (ExpectObject({...})) are the format.
  const std::string src = ReadText(testing::SourcePath("src/io/problem_file.cc"));
  const std::regex call(R"(ExpectObject\(\{([^}]*)\}\))");
  const std::regex key(R"re("([^"]+)")re");
  const auto names = SchemaPropertyNames();
  int lists = 0;
  for (auto it = std::sregex_iterator(src.begin(), src.end(), call); it != std::sregex_iterator(); ++it, ++lists) {
    const std::string list = (*it)[1];
    for (auto k = std::sregex_iterator(list.begin(), list.end(), key); k != std::sregex_iterator(); ++k)
      EXPECT_TRUE(names.count((*k)[1])) << "the loader allows \"" << (*k)[1] << "\", the schema does not know it";
  }
  EXPECT_GT(lists, 15) << "the ExpectObject pattern no longer matches the loader";
}

TEST(Schema, ShippedProblemsAreValid) {
  const MiniValidator v(Schema());
  for (const char* p : {"problems/kubota-m110x.json", "problems/kubota-m110x-robust.json", "problems/kubota-m110x-realistic.json",
                        "problems/kubota-m110x-half-car.json", "problems/ctms-bus.json"})
    EXPECT_EQ(v.Check(testing::ReadJson(p)), "") << p;
}

// The verdicts of tests/data/check_schema.txt: file -> valid.
std::map<std::string, bool> PythonVerdicts() {
  std::map<std::string, bool> out;
  std::istringstream in(ReadText(testing::SourcePath("tests/data/check_schema.txt")));
  std::string line;
  while (std::getline(in, line)) {
    const auto colon = line.find(": ");
    if (colon == std::string::npos) continue;
    out[line.substr(0, colon)] = line.compare(colon + 2, 5, "valid") == 0;
  }
  return out;
}

TEST(Schema, CorpusVerdictsAgreeWithPythonJsonschemaAndTheLoader) {
  const MiniValidator v(Schema());
  const auto python = PythonVerdicts();
  const Json expected = testing::ReadJson("tests/bad_inputs/expected.json");
  ASSERT_GT(python.size(), 10u);
  int checked = 0;
  for (const auto& [name, e] : expected.items()) {
    const std::string rel = "tests/bad_inputs/" + name;
    bool valid = false;
    try {
      valid = v.Check(Json::parse(ReadText(testing::SourcePath(rel)))).empty();
    } catch (const Json::exception&) {
      valid = false;  // not JSON (or a number beyond the double range)
    }
    ASSERT_TRUE(python.count(rel)) << rel << " is not in tests/data/check_schema.txt: rerun check_schema.py";
    EXPECT_EQ(valid, python.at(rel)) << rel << ": this validator and python3-jsonschema disagree";
    // The schema is never stricter than the loader: what it rejects, the loader rejects.
    if (!valid) {
      EXPECT_EQ(e.at("exit_code"), 2) << rel << " is schema-invalid but accepted";
    }
    if (e.at("exit_code") == 0) {
      EXPECT_TRUE(valid) << rel << " is accepted but schema-invalid";
    }
    ++checked;
  }
  EXPECT_EQ(checked, static_cast<int>(expected.size()));
}

}  // namespace
}  // namespace gaintune
