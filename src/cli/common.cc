#include "cli/common.h"

#include "gaintune/core/designs.h"
#include "gaintune/io/problem_file.h"

namespace gaintune::cli {

Problem LoadOrThrow(const std::string& path) {
  try {
    return io::LoadProblemFile(path);
  } catch (const io::ProblemError& e) {
    throw BadInput(path + e.what());
  } catch (const std::runtime_error& e) {
    throw BadInput(e.what());
  }
}

DesignOutcome ComputeDesignOrThrow(const Problem& pr, const DesignSpec& d, const std::string& file) {
  try {
    return ComputeDesign(pr, d);
  } catch (const std::invalid_argument& e) {
    // The JSON path of the design, and of the field the message is about when it names one.
    std::string path;
    const auto i = &d - pr.designs.data();
    if (i >= 0 && static_cast<size_t>(i) < pr.designs.size()) {
      path = "/designs/" + std::to_string(i);
      const std::string msg = e.what();
      const std::string head = "design " + d.name + ": ";
      std::string rest = msg.rfind(head, 0) == 0 ? msg.substr(head.size()) : msg;
      const auto colon = rest.find(": ");
      if (colon != std::string::npos && rest.substr(0, colon).find(' ') == std::string::npos)
        rest = rest.substr(colon + 2);  // after "ContinuousLqr: ", "DiscreteLqr: ", "PlacePoles: "
      if (d.method == "place") path += "/poles";
      else if (rest.rfind("R ", 0) == 0) path += "/R";
      else if (rest.rfind("Q ", 0) == 0 || rest.rfind("[Q N; N' R]", 0) == 0) path += "/Q";
      else if (rest.rfind("N ", 0) == 0) path += "/N";
    }
    throw BadInput(file + path + ": " + e.what());
  }
}

std::vector<const DesignSpec*> SelectDesigns(const Problem& pr, const std::vector<std::string>& names) {
  std::vector<const DesignSpec*> out;
  if (names.empty()) {
    for (const auto& d : pr.designs) out.push_back(&d);
    return out;
  }
  for (const auto& n : names) {
    const auto* d = pr.FindDesign(n);
    if (!d) {
      std::string list;
      for (const auto& x : pr.designs) list += (list.empty() ? "" : ", ") + x.name;
      throw BadInput("--design " + n + ": no such design in the problem (designs: " + list + ")");
    }
    out.push_back(d);
  }
  return out;
}

std::vector<DesignResult> ComputeAndEvaluate(const Problem& pr, const std::vector<const DesignSpec*>& designs,
                                             const EvaluationOptions& options) {
  std::vector<DesignOutcome> outcomes;
  for (const auto* d : designs) {
    outcomes.push_back(ComputeDesignOrThrow(pr, *d, pr.source_path));
  }
  Evaluator ev(pr);
  std::vector<DesignResult> results;
  for (size_t i = 0; i < designs.size(); ++i) {
    auto r = ev.Evaluate(designs[i]->name, designs[i]->method, outcomes[i].K, options);
    r.description = designs[i]->description;
    if (designs[i]->method != "given") r.outcome = outcomes[i];
    results.push_back(std::move(r));
  }
  return results;
}

}  // namespace gaintune::cli
