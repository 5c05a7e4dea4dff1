// A job request of the API (POST /api/v1/jobs): its JSON body checked once into the problem and
// the job spec the library runs, with every refusal an ApiError naming the JSON path.
#pragma once

#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "gaintune/core/problem.h"
#include "gaintune/job/job.h"

namespace gaintune::service {

// An error answer: HTTP status, message and (for bad input) the JSON path.
struct ApiError : std::runtime_error {
  ApiError(int status, const std::string& what, std::string path = "")
      : std::runtime_error(what), status(status), path(std::move(path)) {}
  int status;
  std::string path;
};

struct JobRequest {
  std::string command;   // the job kind's name
  Problem problem;
  job::JobSpec spec;
};

struct RequestLimits {
  long max_evaluations = 1000000;  // a tuner's max_evaluations may not exceed this
};

// Parses and checks the body {"problem": {...} or "<problem file text>", "problem_file": name
// (optional, recorded as the result's problem.file), "command", "designs", "options"}. Runs the
// job layer's own checks (RunJob up to its first write), so whatever the CLI refuses is refused
// here, with the same message. scratch_dir: an existing empty folder used as the problem's base
// folder (CSV road profiles are refused before it is read). Throws ApiError (400).
JobRequest ParseJobRequest(const nlohmann::json& body, const std::string& scratch_dir, const RequestLimits& limits);

// The "progress" object of a new job: every tuner design with its budget, 0 evaluations.
nlohmann::json InitialProgress(const JobRequest& request);

}  // namespace gaintune::service
