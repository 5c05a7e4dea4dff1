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

// The gain K of `design` in a result document's text (result.json / simulation.json), e.g. one a
// job store holds; `where` names the document in messages. Throws std::invalid_argument (not
// JSON, no such design with the list of those there, a malformed K).
Eigen::MatrixXd GainOfResultText(const std::string& result_json_text, const std::string& design,
                                 const std::string& where);

}  // namespace gaintune::io
