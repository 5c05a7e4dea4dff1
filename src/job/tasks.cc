// The exact JSON form of a task's result (job/tasks.h).
#include "gaintune/job/tasks.h"

#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "gaintune/job/job.h"

namespace gaintune::job {
namespace {

using Json = nlohmann::json;

// A double that reads back to the same bits: nlohmann writes the shortest round-trip decimal;
// NaN and infinities (undefined metrics) as strings.
Json D(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return v;
}
double ReadD(const Json& j) {
  if (j.is_number()) return j.get<double>();
  const std::string s = j.get<std::string>();
  if (s == "nan") return std::numeric_limits<double>::quiet_NaN();
  if (s == "inf") return INFINITY;
  if (s == "-inf") return -INFINITY;
  throw std::invalid_argument("'" + s + "' is not a number");
}
Json Ds(const std::vector<double>& v) {
  Json a = Json::array();
  for (double x : v) a.push_back(D(x));
  return a;
}
std::vector<double> ReadDs(const Json& j) {
  std::vector<double> v;
  for (const auto& x : j) v.push_back(ReadD(x));
  return v;
}
Json Matrix(const Eigen::MatrixXd& M) {
  Json rows = Json::array();
  for (Eigen::Index r = 0; r < M.rows(); ++r) {
    Json row = Json::array();
    for (Eigen::Index c = 0; c < M.cols(); ++c) row.push_back(D(M(r, c)));
    rows.push_back(row);
  }
  return {{"rows", M.rows()}, {"cols", M.cols()}, {"data", rows}};
}
Eigen::MatrixXd ReadMatrix(const Json& j) {
  Eigen::MatrixXd M(j.at("rows").get<Eigen::Index>(), j.at("cols").get<Eigen::Index>());
  const Json& data = j.at("data");
  if (static_cast<Eigen::Index>(data.size()) != M.rows()) throw std::invalid_argument("matrix rows");
  for (Eigen::Index r = 0; r < M.rows(); ++r) {
    if (static_cast<Eigen::Index>(data[r].size()) != M.cols()) throw std::invalid_argument("matrix columns");
    for (Eigen::Index c = 0; c < M.cols(); ++c) M(r, c) = ReadD(data[r][c]);
  }
  return M;
}

Json CheckpointJson(const tune::TunerCheckpoint& c) {
  return {{"x", Ds(c.x)},           {"K", Matrix(c.K)},
          {"evaluations", c.evaluations}, {"wall_time_s", D(c.wall_time_s)},
          {"start_index", c.start_index}, {"seed", c.seed},
          {"best_objective", D(c.best_objective)}, {"feasible", c.feasible},
          {"finished", c.finished}, {"status", c.status},
          {"algorithm", c.algorithm}, {"simulations", c.simulations},
          {"engines_used", c.engines_used}};
}
tune::TunerCheckpoint ReadCheckpoint(const Json& j) {
  tune::TunerCheckpoint c;
  c.x = ReadDs(j.at("x"));
  c.K = ReadMatrix(j.at("K"));
  c.evaluations = j.at("evaluations").get<long>();
  c.wall_time_s = ReadD(j.at("wall_time_s"));
  c.start_index = j.at("start_index").get<int>();
  c.seed = j.at("seed").get<std::uint64_t>();
  c.best_objective = ReadD(j.at("best_objective"));
  c.feasible = j.at("feasible").get<bool>();
  c.finished = j.at("finished").get<bool>();
  c.status = j.at("status").get<std::string>();
  c.algorithm = j.at("algorithm").get<std::string>();
  c.simulations = j.at("simulations").get<long>();
  c.engines_used = j.at("engines_used").get<std::vector<std::string>>();
  return c;
}

Json ValueJson(const tune::CandidateValue& v) {
  Json value = {{"objective", D(v.objective)},
                {"term_values", Ds(v.term_values)},
                {"constraint_values", Ds(v.constraint_values)},
                {"constraint_bounds", Ds(v.constraint_bounds)},
                {"violations", Ds(v.violations)},
                {"stable", v.stable},
                {"simulation_failed", v.simulation_failed},
                {"failure", v.failure},
                {"spectral_abscissa", D(v.spectral_abscissa)},
                {"feasible", v.feasible},
                {"engines", v.engines},
                {"simulations", v.simulations}};
  if (!v.variants.empty()) {
    Json parts = Json::array();
    for (const auto& part : v.variants) parts.push_back(ValueJson(part));
    value["variants"] = parts;
    value["binding_variant"] = v.binding_variant;
  }
  return value;
}
tune::CandidateValue ReadValue(const Json& v) {
  tune::CandidateValue out;
  out.objective = ReadD(v.at("objective"));
  out.term_values = ReadDs(v.at("term_values"));
  out.constraint_values = ReadDs(v.at("constraint_values"));
  out.constraint_bounds = ReadDs(v.at("constraint_bounds"));
  out.violations = ReadDs(v.at("violations"));
  out.stable = v.at("stable").get<bool>();
  out.simulation_failed = v.at("simulation_failed").get<bool>();
  out.failure = v.at("failure").get<std::string>();
  out.spectral_abscissa = ReadD(v.at("spectral_abscissa"));
  out.feasible = v.at("feasible").get<bool>();
  out.engines = v.at("engines").get<std::string>();
  out.simulations = v.at("simulations").get<int>();
  if (v.contains("variants")) {
    for (const auto& part : v.at("variants")) out.variants.push_back(ReadValue(part));
    out.binding_variant = v.at("binding_variant").get<int>();
  }
  return out;
}

// Parses a task result document of `format`, turning any reading error into a JobInputError.
template <typename F>
auto ReadDocument(const std::string& text, const char* format, F&& read) {
  try {
    const Json j = Json::parse(text);
    if (j.at("format") != format) throw std::invalid_argument(std::string("format is not ") + format);
    return read(j);
  } catch (const JobInputError&) {
    throw;
  } catch (const std::exception& e) {
    throw JobInputError(std::string("a task result that cannot be read: ") + e.what());
  }
}

}  // namespace

std::string ParetoFrontToJson(const tune::ParetoFront& f) {
  Json points = Json::array();
  for (const auto& p : f.points) points.push_back({{"K", Matrix(p.K)}, {"f", Ds(p.f)}, {"value", ValueJson(p.value)}});
  return Json{{"format", "gaintune.pareto_front.v1"},
              {"algorithm", std::string(ToString(f.algorithm))},
              {"metrics", f.metrics},
              {"constraints", f.constraints},
              {"points", points},
              {"reference_point", Ds(f.reference_point)},
              {"hypervolume", D(f.hypervolume)},
              {"chosen", f.chosen},
              {"evaluations", f.evaluations},
              {"feasible_evaluations", f.feasible_evaluations},
              {"wall_time_s", D(f.wall_time_s)},
              {"status", f.status},
              {"ok", f.ok},
              {"interrupted", f.interrupted}}
      .dump();
}

tune::ParetoFront ParetoFrontFromJson(const std::string& text) {
  return ReadDocument(text, "gaintune.pareto_front.v1", [](const Json& j) {
    tune::ParetoFront f;
    f.algorithm = Parse<ParetoAlgorithm>(j.at("algorithm").get<std::string>());
    f.metrics = j.at("metrics").get<std::vector<std::string>>();
    f.constraints = j.at("constraints").get<std::vector<std::string>>();
    for (const auto& p : j.at("points")) f.points.push_back({ReadMatrix(p.at("K")), ReadDs(p.at("f")), ReadValue(p.at("value"))});
    f.reference_point = ReadDs(j.at("reference_point"));
    f.hypervolume = ReadD(j.at("hypervolume"));
    f.chosen = j.at("chosen").get<int>();
    f.evaluations = j.at("evaluations").get<long>();
    f.feasible_evaluations = j.at("feasible_evaluations").get<long>();
    f.wall_time_s = ReadD(j.at("wall_time_s"));
    f.status = j.at("status").get<std::string>();
    f.ok = j.at("ok").get<bool>();
    f.interrupted = j.at("interrupted").get<bool>();
    return f;
  });
}

std::string SampleValuesToJson(const std::vector<tune::CandidateValue>& values) {
  Json a = Json::array();
  for (const auto& v : values) a.push_back(ValueJson(v));
  return Json{{"format", "gaintune.sample_values.v1"}, {"values", a}}.dump();
}

std::vector<tune::CandidateValue> SampleValuesFromJson(const std::string& text) {
  return ReadDocument(text, "gaintune.sample_values.v1", [](const Json& j) {
    std::vector<tune::CandidateValue> out;
    for (const auto& v : j.at("values")) out.push_back(ReadValue(v));
    return out;
  });
}

std::string TuneResultToJson(const tune::TuneResult& r) {
  const Json value = ValueJson(r.value);
  Json history = Json::array();
  for (const auto& h : r.history) history.push_back({h.evaluation, D(h.best_objective), h.feasible});
  Json j = {{"format", "gaintune.tune_result.v1"},
            {"algorithm", r.algorithm},
            {"status", r.status},
            {"ok", r.ok},
            {"interrupted", r.interrupted},
            {"K", Matrix(r.K)},
            {"value", value},
            {"feasible", r.feasible},
            {"evaluations", r.evaluations},
            {"simulations", r.simulations},
            {"wall_time_s", D(r.wall_time_s)},
            {"starts", r.starts},
            {"history", history},
            {"engines_used", r.engines_used},
            {"best_x", Ds(r.best_x)},
            {"start_index", r.start_index}};
  if (r.resumed_from) j["resumed_from"] = CheckpointJson(*r.resumed_from);
  return j.dump();
}

tune::TuneResult TuneResultFromJson(const std::string& text) {
  try {
    const Json j = Json::parse(text);
    if (j.at("format") != "gaintune.tune_result.v1") throw std::invalid_argument("format is not gaintune.tune_result.v1");
    tune::TuneResult r;
    r.algorithm = j.at("algorithm").get<std::string>();
    r.status = j.at("status").get<std::string>();
    r.ok = j.at("ok").get<bool>();
    r.interrupted = j.at("interrupted").get<bool>();
    r.K = ReadMatrix(j.at("K"));
    r.value = ReadValue(j.at("value"));
    r.feasible = j.at("feasible").get<bool>();
    r.evaluations = j.at("evaluations").get<long>();
    r.simulations = j.at("simulations").get<long>();
    r.wall_time_s = ReadD(j.at("wall_time_s"));
    r.starts = j.at("starts").get<int>();
    for (const auto& h : j.at("history")) r.history.push_back({h.at(0).get<long>(), ReadD(h.at(1)), h.at(2).get<bool>()});
    r.engines_used = j.at("engines_used").get<std::vector<std::string>>();
    r.best_x = ReadDs(j.at("best_x"));
    r.start_index = j.at("start_index").get<int>();
    if (j.contains("resumed_from")) r.resumed_from = ReadCheckpoint(j.at("resumed_from"));
    return r;
  } catch (const JobInputError&) {
    throw;
  } catch (const std::exception& e) {
    throw JobInputError(std::string("a task result that cannot be read: ") + e.what());
  }
}

}  // namespace gaintune::job
