// Reading back a result file (result.json / simulation.json): the problem it was made from and a
// design's gain, for export and for resuming a tune.
#pragma once

#include <string>

#include <Eigen/Dense>

#include "gaintune/core/problem.h"

namespace gaintune::io {

struct ResultDesign {
  Problem problem;    // the problem file the result names, checked against its recorded sha256
  Eigen::MatrixXd K;  // the design's gain, m x nz
};

// The problem is the result's "problem.file" as given when the result was written (relative to
// the working directory then), else relative to the result's folder; its sha256 must match the
// one recorded. Throws std::invalid_argument naming the file, the JSON path and the rule (not a
// result file, no such design, a changed problem file, a malformed K), ProblemError for a
// problem file that no longer loads, std::runtime_error for an unreadable file.
ResultDesign LoadResultDesign(const std::string& result_path, const std::string& design);

}  // namespace gaintune::io
