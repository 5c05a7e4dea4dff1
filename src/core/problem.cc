#include "gaintune/core/problem.h"

namespace gaintune {

std::string MetricRef::Label() const {
  std::string s(ToString(metric));
  if (!output.empty()) s += "(" + output + ")";
  if (!scenario.empty()) s += "@" + scenario;
  return s;
}

const DesignSpec* Problem::FindDesign(const std::string& name) const {
  for (const auto& d : designs)
    if (d.name == name) return &d;
  return nullptr;
}

const Scenario* Problem::FindScenario(const std::string& name) const {
  for (const auto& s : scenarios)
    if (s.name == name) return &s;
  return nullptr;
}

}  // namespace gaintune
