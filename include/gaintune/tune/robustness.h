// Monte Carlo robustness of one gain over a problem's uncertain parameters (Problem::uncertainty):
// every sample is the nominal problem on sampled plant parameters (ProblemWithParams), judged by
// the problem's requirements exactly as a tuner judges a candidate (tune::Objective: poles first,
// an unstable sample costs no simulation; relative_to bounds resolved on the sample's plant).
//   yield = (samples meeting every constraint, stable and simulated) / samples,
// with its Wilson 95 % interval; per objective term and constraint metric the mean, min, max and
// the 5th, 50th and 95th percentiles (NumPy's linear interpolation) over the samples where the
// metric is defined; the worst sample (the largest violation, or when every sample is feasible
// the largest objective) with its parameters.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/core/problem.h"
#include "gaintune/tune/result.h"

namespace gaintune::tune {

struct MetricSummary {
  std::string label;
  long defined = 0;  // samples where the metric has a value
  double mean = NAN, min = NAN, max = NAN, p05 = NAN, p50 = NAN, p95 = NAN;
};

struct RobustnessReport {
  int samples = 0;
  std::uint64_t seed = 0;
  std::vector<std::string> parameter_names;  // the uncertain parameters, in file order
  long feasible = 0, unstable = 0, failed = 0;  // failed: a simulation failed
  double yield = 0, yield_low = 0, yield_high = 0;
  MetricSummary objective;
  std::vector<MetricSummary> terms, constraints;
  std::vector<double> constraint_hold_rate;  // per constraint: share of samples where it holds
  int worst_sample = -1;                     // 0-based draw index
  std::vector<double> worst_parameters;      // its uncertain parameters
  double worst_objective = NAN, worst_max_violation = NAN;
  std::vector<double> sample_objectives;     // per sample (for the distribution plot)
  std::vector<std::vector<double>> sample_terms;  // per objective term, per sample (NaN: undefined)
  double wall_time_s = 0;
  bool cancelled = false;                    // stopped early: the counts cover fewer samples
};

// Draws per task when a report is split over workers (job/tasks.h).
inline constexpr int kSamplesPerTask = 50;

// The values of draws [begin, end) of `samples` (each judged on its own problem; a draw that
// cannot be judged is a failed value, never an exception).
std::vector<CandidateValue> EvaluateSamples(const Problem& problem, const Eigen::MatrixXd& K,
                                            const std::vector<plant::QuarterCarParams>& samples, size_t begin,
                                            size_t end, unsigned threads, const std::function<bool()>& cancelled = {});
// The report of values already evaluated (values[i] of samples[i]; fewer values than samples: a
// cancelled run, counted as such).
RobustnessReport SummariseSamples(const Problem& problem, const std::vector<plant::QuarterCarParams>& samples,
                                  const std::vector<CandidateValue>& values);

// Throws std::invalid_argument when the problem has no uncertainty or no requirements.
RobustnessReport MonteCarloReport(const Problem& problem, const Eigen::MatrixXd& K, unsigned threads,
                                  const std::function<bool()>& cancelled = {});

// The same for a list of already drawn parameter sets (tests, and a task split).
RobustnessReport MonteCarloReport(const Problem& problem, const Eigen::MatrixXd& K,
                                  const std::vector<plant::QuarterCarParams>& samples, unsigned threads,
                                  const std::function<bool()>& cancelled = {});

}  // namespace gaintune::tune
