#include "gaintune/io/result_reader.h"

#include <filesystem>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "gaintune/io/problem_file.h"

namespace gaintune::io {
namespace {

namespace fs = std::filesystem;

Problem ProblemOfResult(const nlohmann::json& result, const std::string& result_path) {
  if (!result.is_object() || !result.contains("problem") || !result["problem"].is_object() ||
      !result["problem"].contains("file") || !result["problem"]["file"].is_string())
    throw std::invalid_argument(result_path + ": /problem/file: is required (not a gaintune result file?)");
  const std::string file = result["problem"]["file"];
  std::string path = file;
  std::error_code ec;
  if (!fs::exists(path, ec) && fs::path(file).is_relative()) {
    const fs::path alt = fs::path(result_path).parent_path() / file;
    if (fs::exists(alt, ec)) path = alt.string();
  }
  if (!fs::exists(path, ec))
    throw std::invalid_argument(result_path + ": /problem/file = " + file + ": cannot read the problem file");
  Problem pr;
  try {
    pr = LoadProblemFile(path);
  } catch (const ProblemError& e) {
    throw std::invalid_argument(path + e.what());
  }
  if (result["problem"].contains("sha256") && result["problem"]["sha256"].is_string() &&
      result["problem"]["sha256"] != pr.source_sha256)
    throw std::invalid_argument(result_path + ": problem file " + path + " has changed since the result was written (sha256 " +
                                pr.source_sha256 + ", result records " + result["problem"]["sha256"].get<std::string>() + ")");
  return pr;
}

// A design's entry, or a point of a pareto design's front ("<design>/<index>").
const nlohmann::json* FindGainEntry(const nlohmann::json& result, const std::string& name, std::string* list) {
  if (!result.contains("designs") || !result["designs"].is_array()) return nullptr;
  for (const auto& d : result["designs"]) {
    if (!d.is_object() || !d.contains("name") || !d["name"].is_string()) continue;
    if (d["name"] == name) return &d;
    *list += (list->empty() ? "" : ", ") + d["name"].get<std::string>();
    if (d.contains("pareto") && d["pareto"].is_object() && d["pareto"].contains("points") &&
        d["pareto"]["points"].is_array()) {
      const auto& pts = d["pareto"]["points"];
      for (const auto& p : pts)
        if (p.is_object() && p.contains("name") && p["name"] == name) return &p;
      if (!pts.empty()) *list += " (front points " + d["name"].get<std::string>() + "/0 .. /" + std::to_string(pts.size() - 1) + ")";
    }
  }
  return nullptr;
}

Eigen::MatrixXd GainOfResult(const nlohmann::json& result, const std::string& result_path, const std::string& name) {
  std::string list;
  const nlohmann::json* found = FindGainEntry(result, name, &list);
  if (!found)
    throw std::invalid_argument("--design " + name + ": no such design in " + result_path + " (designs: " + list + ")");
  const auto& d = *found;
  if (!d.contains("K") || !d["K"].is_array() || d["K"].empty() || !d["K"][0].is_array())
    throw std::invalid_argument(result_path + ": design " + name + " has no gain K");
  const auto& K = d["K"];
  Eigen::MatrixXd M(K.size(), K[0].size());
  for (size_t r = 0; r < K.size(); ++r) {
    if (!K[r].is_array() || K[r].size() != K[0].size())
      throw std::invalid_argument(result_path + ": design " + name + ": K is not a rectangular list of rows");
    for (size_t j = 0; j < K[r].size(); ++j) {
      if (!K[r][j].is_number())
        throw std::invalid_argument(result_path + ": design " + name + ": K has a non-number");
      M(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(j)) = K[r][j].get<double>();
    }
  }
  return M;
}

}  // namespace

Eigen::MatrixXd GainOfResultText(const std::string& result_json_text, const std::string& design,
                                 const std::string& where) {
  nlohmann::json result;
  try {
    result = nlohmann::json::parse(result_json_text);
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(where + ": not JSON: " + e.what());
  }
  return GainOfResult(result, where, design);
}

ResultDesign LoadResultDesign(const std::string& result_path, const std::string& design) {
  const std::string text = ReadTextFileGuarded(result_path, "result file", kMaxResultFileBytes);
  nlohmann::json result;
  try {
    result = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(result_path + ": not JSON: " + e.what());
  }
  ResultDesign out;
  out.problem = ProblemOfResult(result, result_path);
  out.K = GainOfResult(result, result_path, design);
  return out;
}

}  // namespace gaintune::io
