// The routes of the service: a request (method, target, headers, body) in, a response out. No
// HTTP library here: http_server.cc reads and writes the bytes (Boost.Beast), this file decides.
#pragma once

#include <chrono>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "gaintune/service/server.h"
#include "gaintune/store/store.h"
#include "service/job_runner.h"
#include "service/metrics.h"

namespace gaintune::service {

struct ApiRequest {
  std::string method;                          // "GET", ...
  std::string target;                          // "/api/v1/jobs?limit=5"
  std::map<std::string, std::string> headers;  // names in lower case
  std::string body;
  // A long poll being repeated: when it ends (set from the first answer's poll_until).
  std::optional<std::chrono::steady_clock::time_point> poll_until;
};

struct ApiResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  // Long poll: nothing to say yet; ask Handle again (with poll_until set) until this time.
  bool poll = false;
  std::chrono::steady_clock::time_point poll_until;
};

class Api {
 public:
  Api(store::Store& store, JobRunner& runner, Metrics& metrics, const ServerOptions& options, std::string token,
      std::string scratch_root);
  // Never throws: every failure is a JSON error answer.
  ApiResponse Handle(const ApiRequest& request);

 private:
  ApiResponse Route(const ApiRequest& request, const std::string& path, const std::map<std::string, std::string>& query);
  ApiResponse SubmitJob(const ApiRequest& request);
  // An export of a design of a previous job (body "from_job"): the body with that job's problem
  // and the design's gain from its result document filled in. Throws ApiError.
  nlohmann::json ResolveFromJob(nlohmann::json body);
  ApiResponse ListJobs(const std::map<std::string, std::string>& query);
  ApiResponse Events(const ApiRequest& request, const std::string& id, const std::map<std::string, std::string>& query);
  bool Authorized(const ApiRequest& request) const;

  store::Store& store_;
  JobRunner& runner_;
  Metrics& metrics_;
  ServerOptions options_;
  std::string token_;
  std::string scratch_root_;
};

// Percent-decoding of a URL path or query component; false for a malformed escape.
bool PercentDecode(const std::string& in, std::string* out, bool plus_is_space);

}  // namespace gaintune::service
