// The tuning objective and constraints of a problem's requirements, evaluated for one gain:
//   f(K) = sum_i w_i m_i(K)   (or max_i w_i m_i(K)),   g_j(K) = m_j(K) - bound_j <= 0.
// Each candidate: closed loop built, an unstable one rejected at once with a graded penalty,
// every scenario the requirements name simulated (engine as the problem asks), metrics taken.
// A metric a candidate does not have (a response not settled within the horizon) gets a graded
// penalty, never a silent number: see PenalisedMetric. Requirements::fixed_penalty replaces the
// graded penalties of the objective by one constant (the peers' convention).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/core/evaluation.h"
#include "gaintune/core/problem.h"
#include "gaintune/tune/result.h"

namespace gaintune::tune {

// Objective terms and constraints are feasible within this relative violation.
inline constexpr double kConstraintTolerance = 1e-6;
// Objective of an unstable candidate: this plus a term growing with the spectral abscissa, so
// that a local method is pulled back toward stability.
inline constexpr double kUnstablePenalty = 1e6;

// Requirements over plant variants (Requirements::over_variants worst or mean): every candidate
// is evaluated on the nominal plant and on each variant (its own Problem and evaluation state,
// its own relative_to bounds); the value's objective is the max or the mean of theirs, each
// constraint reports the variant where it is most violated, and CandidateValue::variants holds
// every variant's own value (binding_variant the one that decides).
class Objective {
 public:
  // Evaluates the "relative_to" reference designs once to resolve their bounds.
  // Throws std::invalid_argument when the problem has no objective terms.
  explicit Objective(const Problem& problem);
  ~Objective();

  CandidateValue Evaluate(const Eigen::MatrixXd& K);

  // Variants evaluated per candidate: "nominal" then the problem's variants (empty when the
  // requirements are on the nominal plant only).
  const std::vector<std::string>& VariantNames() const { return variant_names_; }

  const Problem& problem() const { return problem_; }
  int num_constraints() const { return static_cast<int>(problem_.requirements.constraints.size()); }
  const std::vector<double>& bounds() const { return bounds_; }
  long evaluations() const { return evaluations_; }
  long simulations() const { return simulations_; }
  std::vector<std::string> ConstraintLabels() const;
  std::vector<std::string> TermLabels() const;

 private:
  double Violation(size_t j, double value) const;  // constraint j's violation at this value
  double Metric(const MetricRef& ref, const Eigen::MatrixXd& K, const sim::PoleReport& poles,
                CandidateValue* v);
  // Simulates every needed scenario of K at once, one thread per scenario, each with its own
  // Evaluator (the simulators keep per-call memory); the results equal the serial ones.
  void SimulateInParallel(const Eigen::MatrixXd& K, CandidateValue* v);
  EvaluationOptions OptionsFor(const Scenario& sc) const;
  const Problem& problem_;
  Evaluator evaluator_;
  std::vector<std::unique_ptr<Evaluator>> parallel_evaluators_;  // one per scenario, when parallel
  std::vector<EvaluationOptions> options_;   // per scenario: what the requirements read from it
  std::vector<int> needed_;                  // scenario indices that are simulated
  std::vector<ScenarioResult> results_;      // per scenario, reused
  std::vector<bool> simulated_;              // in this evaluation
  std::vector<double> bounds_;
  // Over variants: one Objective per variant on a Problem it owns.
  CandidateValue EvaluateOverVariants(const Eigen::MatrixXd& K);
  std::vector<std::string> variant_names_;
  std::vector<std::unique_ptr<Problem>> variant_problems_;
  std::vector<std::unique_ptr<Objective>> variant_objectives_;
  long evaluations_ = 0;
  long simulations_ = 0;
};

// A metric's value or, when the candidate does not have it, a graded penalty: a settling time
// not reached within the horizon T is T (1 + ln(|e(T)| / band)), which grows with how far from
// settled the response ends; other undefined metrics are NaN (the caller penalises). With
// graded = false an unsettled response is NaN too (Requirements::fixed_penalty).
double PenalisedMetric(Metric metric, const metrics::OutputMetrics& m, double horizon_s,
                       bool graded = true);

}  // namespace gaintune::tune
