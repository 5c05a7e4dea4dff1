// One vocabulary (issue 11): the names problems/schema.json allows are exactly the names of the
// library's tables (core/vocabulary.h), so the schema, the loader and --help cannot disagree.
#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "gaintune/core/vocabulary.h"
#include "test_util.h"

namespace gaintune {
namespace {

template <typename E>
std::set<std::string> Names() {
  std::set<std::string> out;
  for (const auto& e : VocabularyTable<E>()) out.insert(e.name);
  return out;
}

std::set<std::string> Enum(const nlohmann::json& schema, const std::string& pointer) {
  std::set<std::string> out;
  for (const auto& v : schema.at(nlohmann::json::json_pointer(pointer))) out.insert(v.get<std::string>());
  return out;
}

TEST(VocabularySchema, TheSchemaEnumsAreTheTables) {
  const auto schema = testing::ReadJson("problems/schema.json");
  EXPECT_EQ(Enum(schema, "/properties/plant/properties/type/enum"), Names<PlantType>());
  EXPECT_EQ(Enum(schema, "/properties/designs/items/properties/method/enum"), Names<DesignMethod>());
  EXPECT_EQ(Enum(schema, "/$defs/tune_design/properties/algorithm/enum"), Names<Algorithm>());
  EXPECT_EQ(Enum(schema, "/properties/requirements/properties/objective/items/properties/metric/enum"), Names<Metric>());
  EXPECT_EQ(Enum(schema, "/properties/requirements/properties/constraints/items/properties/metric/enum"),
            Names<Metric>());
  std::set<std::string> local;
  for (Algorithm a : AllAlgorithms())
    if (Traits(a).local_subsidiary) local.insert(std::string(ToString(a)));
  EXPECT_EQ(Enum(schema, "/$defs/tune_design/properties/local_algorithm/enum"), local);
}

TEST(VocabularySchema, EveryEntryHasADescription) {
  for (const auto& e : VocabularyTable<Metric>()) EXPECT_GT(std::string(e.description).size(), 10u) << e.name;
  for (const auto& e : VocabularyTable<Algorithm>()) EXPECT_GT(std::string(e.description).size(), 10u) << e.name;
  for (const auto& e : VocabularyTable<DesignMethod>()) EXPECT_GT(std::string(e.description).size(), 10u) << e.name;
}

}  // namespace
}  // namespace gaintune
