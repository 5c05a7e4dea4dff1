#include "service/job_request.h"

#include <set>

#include "gaintune/io/output_sink.h"
#include "gaintune/io/problem_file.h"

namespace gaintune::service {
namespace {

using nlohmann::json;

[[noreturn]] void Bad(const std::string& path, const std::string& rule) { throw ApiError(400, path + ": " + rule, path); }

void OnlyKeys(const json& o, const std::string& at, const std::set<std::string>& keys) {
  for (const auto& [k, v] : o.items())
    if (!keys.count(k)) {
      std::string list;
      for (const auto& x : keys) list += (list.empty() ? "" : ", ") + x;
      Bad(at + "/" + k, "unknown key (valid: " + (list.empty() ? std::string("none") : list) + ")");
    }
}

template <typename T>
T Get(const json& o, const std::string& key, const std::string& at, T fallback) {
  if (!o.contains(key)) return fallback;
  try {
    return o.at(key).get<T>();
  } catch (const json::exception&) {
    Bad(at + "/" + key, "has the wrong type");
  }
}

// Relative and absolute file paths inside a submitted problem would read the server's files:
// CSV road profiles are refused (the shipped problems use none).
void RefuseFiles(const json& j, const std::string& at) {
  if (j.is_object()) {
    if (j.contains("type") && j["type"] == "csv")
      Bad(at + "/file", "CSV road profiles are not accepted by the service (it reads no files named in a request); "
                        "use an inline input type");
    for (const auto& [k, v] : j.items()) RefuseFiles(v, at + "/" + k);
  } else if (j.is_array()) {
    for (size_t i = 0; i < j.size(); ++i) RefuseFiles(j[i], at + "/" + std::to_string(i));
  }
}

// Begin() of this sink ends RunJob after all its checks and before any work.
struct ChecksPassed {};
class ProbeSink : public io::OutputSink {
 public:
  void Begin() override { throw ChecksPassed{}; }
  void Put(const std::string&, const std::string&) override {}
  std::string ScratchPath(const std::string&) override { return ""; }
  void PutFile(const std::string&, const std::string&) override {}
  std::vector<std::string> Commit() override { return {}; }
  void Abort() override {}
  std::string Describe() const override { return "probe"; }
};

Eigen::MatrixXd ReadMatrix(const json& j, const std::string& at) {
  if (!j.is_array() || j.empty() || !j[0].is_array() || j[0].empty()) Bad(at, "must be a non-empty array of rows");
  Eigen::MatrixXd K(static_cast<Eigen::Index>(j.size()), static_cast<Eigen::Index>(j[0].size()));
  for (size_t r = 0; r < j.size(); ++r) {
    if (!j[r].is_array() || j[r].size() != j[0].size()) Bad(at + "/" + std::to_string(r), "rows must have one length");
    for (size_t c = 0; c < j[r].size(); ++c) {
      if (!j[r][c].is_number()) Bad(at + "/" + std::to_string(r) + "/" + std::to_string(c), "must be a number");
      K(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = j[r][c].get<double>();
    }
  }
  return K;
}

void ReadOptions(const json& o, JobRequest& rq, const RequestLimits& limits) {
  const std::string at = "/options";
  if (!o.is_object()) Bad(at, "must be an object");
  switch (rq.spec.kind) {
    case job::JobKind::kSimulate:
    case job::JobKind::kTune: OnlyKeys(o, at, {}); break;
    case job::JobKind::kBench: {
      OnlyKeys(o, at, {"methods", "seeds", "budget", "start", "micro", "micro_repetitions"});
      auto& b = rq.spec.bench;
      for (const auto& m : Get<std::vector<std::string>>(o, "methods", at, {})) {
        const auto alg = TryParse<Algorithm>(m);
        if (!alg) Bad(at + "/methods", "unknown method '" + m + "' (valid: " + ValidNames<Algorithm>() + ")");
        b.methods.push_back(*alg);
      }
      b.seeds = Get<int>(o, "seeds", at, b.seeds);
      b.budget = Get<long>(o, "budget", at, b.budget);
      b.start = Get<std::string>(o, "start", at, b.start);
      b.micro = Get<bool>(o, "micro", at, b.micro);
      b.micro_repetitions = Get<int>(o, "micro_repetitions", at, b.micro_repetitions);
      if (b.budget > limits.max_evaluations)
        Bad(at + "/budget", std::to_string(b.budget) + " is more than the server's cap of " +
                                std::to_string(limits.max_evaluations) + " evaluations");
      break;
    }
    case job::JobKind::kExport: {
      OnlyKeys(o, at, {"design", "target", "sample_time_s", "observer", "measure", "observer_speed", "fixed_point",
                       "scenario", "prefix", "max_vector_samples", "strict", "K"});
      auto& x = rq.spec.export_options;
      x.design = Get<std::string>(o, "design", at, "");
      if (x.design.empty()) Bad(at + "/design", "is required");
      x.target = Get<std::string>(o, "target", at, x.target);
      if (x.target != "c") Bad(at + "/target", "'" + x.target + "': only 'c' is supported");
      x.sample_time_s = Get<double>(o, "sample_time_s", at, 0);
      try {
        x.observer = exporting::ObserverKindFromString(Get<std::string>(o, "observer", at, "none"));
      } catch (const std::invalid_argument& e) {
        Bad(at + "/observer", e.what());
      }
      try {
        x.fixed_point = exporting::FixedPointFormatFromString(Get<std::string>(o, "fixed_point", at, "none"));
      } catch (const std::invalid_argument& e) {
        Bad(at + "/fixed_point", e.what());
      }
      x.measure = Get<std::vector<std::string>>(o, "measure", at, {});
      x.observer_speed = Get<double>(o, "observer_speed", at, x.observer_speed);
      x.scenario = Get<std::string>(o, "scenario", at, "");
      x.prefix = Get<std::string>(o, "prefix", at, "");
      x.max_vector_samples = Get<long>(o, "max_vector_samples", at, x.max_vector_samples);
      x.strict = Get<bool>(o, "strict", at, false);
      if (o.contains("K")) x.K = ReadMatrix(o["K"], at + "/K");
      break;
    }
  }
}

}  // namespace

JobRequest ParseJobRequest(const json& body, const std::string& scratch_dir, const RequestLimits& limits) {
  if (!body.is_object()) throw ApiError(400, "the request body must be a JSON object", "");
  // from_job: the previous job an export's design came from (Api::ResolveFromJob filled in its
  // problem and the gain); kept in the stored request as the export's provenance.
  OnlyKeys(body, "", {"problem", "problem_file", "command", "designs", "options", "from_job"});
  JobRequest rq;
  rq.command = Get<std::string>(body, "command", "", "tune");
  const auto kind = TryParse<job::JobKind>(rq.command);
  if (!kind) Bad("/command", "unknown command '" + rq.command + "' (valid: " + ValidNames<job::JobKind>() + ")");
  rq.spec.kind = *kind;
  if (!body.contains("problem")) Bad("/problem", "is required");
  const json& p = body["problem"];
  std::string text;
  json problem_json;
  if (p.is_string()) {
    text = p.get<std::string>();
    try {
      problem_json = json::parse(text);
    } catch (const json::exception& e) {
      Bad("/problem", std::string("the problem file text is not JSON: ") + e.what());
    }
  } else if (p.is_object()) {
    problem_json = p;
    text = p.dump(2);
  } else {
    Bad("/problem", "must be a problem file's object or its text");
  }
  RefuseFiles(problem_json, "/problem");
  try {
    rq.problem = io::ParseProblem(text, scratch_dir);
  } catch (const io::ProblemError& e) {
    // The loader's message starts with the path inside the problem file.
    throw ApiError(400, e.what(), e.path());
  } catch (const std::exception& e) {
    throw ApiError(400, std::string("/problem: ") + e.what(), "/problem");
  }
  rq.problem.source_path = Get<std::string>(body, "problem_file", "", "");
  rq.problem.source_sha256 = io::Sha256Hex(text);
  for (size_t i = 0; i < rq.problem.designs.size(); ++i) {
    const auto& d = rq.problem.designs[i];
    if (d.tune && d.tune->max_evaluations > limits.max_evaluations)
      throw ApiError(400,
                     "/designs/" + std::to_string(i) + "/max_evaluations = " + std::to_string(d.tune->max_evaluations) +
                         ": is more than the server's cap of " + std::to_string(limits.max_evaluations),
                     "/designs/" + std::to_string(i) + "/max_evaluations");
  }
  rq.spec.designs = Get<std::vector<std::string>>(body, "designs", "", {});
  if (body.contains("options")) ReadOptions(body["options"], rq, limits);
  else if (rq.spec.kind == job::JobKind::kExport) Bad("/options", "an export needs options (design, sample_time_s)");
  // The job layer's own checks, exactly those of the CLI, stopped before any work.
  ProbeSink probe;
  try {
    job::RunJob(rq.problem, rq.spec, probe);
  } catch (const ChecksPassed&) {
    return rq;
  } catch (const job::JobInputError& e) {
    throw ApiError(400, e.what(), e.path());
  } catch (const std::invalid_argument& e) {
    throw ApiError(400, e.what(), "");
  }
  throw ApiError(500, "the job's checks did not reach the output sink");
}

json InitialProgress(const JobRequest& rq) {
  json designs = json::array();
  if (rq.spec.kind == job::JobKind::kTune) {
    for (const auto& d : rq.problem.designs) {
      if (!d.tune) continue;
      if (!rq.spec.designs.empty() &&
          std::find(rq.spec.designs.begin(), rq.spec.designs.end(), d.name) == rq.spec.designs.end())
        continue;
      designs.push_back({{"name", d.name}, {"evaluations", 0}, {"budget", d.tune->max_evaluations},
                         {"best_objective", nullptr}, {"feasible", false}});
    }
  }
  return {{"designs", designs}};
}

}  // namespace gaintune::service
