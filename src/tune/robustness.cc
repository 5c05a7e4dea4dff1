#include "gaintune/tune/robustness.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "core/parallel.h"
#include "gaintune/core/variants.h"
#include "gaintune/tune/objective.h"

namespace gaintune::tune {
namespace {

MetricSummary Summarise(const std::string& label, const std::vector<double>& values) {
  MetricSummary s;
  s.label = label;
  std::vector<double> v;
  for (double x : values)
    if (std::isfinite(x)) v.push_back(x);
  s.defined = static_cast<long>(v.size());
  if (v.empty()) return s;
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  s.min = *std::min_element(v.begin(), v.end());
  s.max = *std::max_element(v.begin(), v.end());
  s.p05 = Percentile(v, 5);
  s.p50 = Percentile(v, 50);
  s.p95 = Percentile(v, 95);
  return s;
}

}  // namespace

RobustnessReport MonteCarloReport(const Problem& problem, const Eigen::MatrixXd& K, unsigned threads,
                                  const std::function<bool()>& cancelled) {
  if (!problem.uncertainty || !problem.quarter_car)
    throw std::invalid_argument("MonteCarloReport: the problem has no uncertain parameters");
  return MonteCarloReport(problem, K, SampleParams(*problem.quarter_car, *problem.uncertainty), threads, cancelled);
}

std::vector<CandidateValue> EvaluateSamples(const Problem& problem, const Eigen::MatrixXd& K,
                                            const std::vector<plant::QuarterCarParams>& samples, size_t begin,
                                            size_t end, unsigned threads, const std::function<bool()>& cancelled) {
  if (problem.requirements.objective.empty())
    throw std::invalid_argument("MonteCarloReport: the problem has no requirements to judge the samples by");
  end = std::min(end, samples.size());
  begin = std::min(begin, end);
  std::vector<CandidateValue> values(end - begin);
  std::vector<char> done(values.size(), 0);
  std::atomic<bool> stop{false};
  ParallelFor(values.size(), threads, [&](size_t k) {
    if (stop.load() || (cancelled && cancelled())) {
      stop = true;
      return;
    }
    try {
      const Problem sp = ProblemWithParams(problem, samples[begin + k]);
      Objective objective(sp);
      values[k] = objective.Evaluate(K);
    } catch (const std::exception& e) {
      // A sample that cannot be judged (its reference design has no value for a relative bound,
      // invalid parameters): counted as failed, never a crash of the report.
      CandidateValue v;
      v.simulation_failed = true;
      v.failure = e.what();
      v.objective = kUnstablePenalty;
      v.term_values.assign(problem.requirements.objective.size(), NAN);
      v.constraint_values.assign(problem.requirements.constraints.size(), NAN);
      v.constraint_bounds.assign(problem.requirements.constraints.size(), NAN);
      v.violations.assign(problem.requirements.constraints.size(), INFINITY);
      values[k] = std::move(v);
    }
    done[k] = 1;
  });
  // A cancelled run keeps the draws evaluated before the first one that was not.
  size_t n = 0;
  while (n < done.size() && done[n]) ++n;
  values.resize(n);
  return values;
}

RobustnessReport SummariseSamples(const Problem& problem, const std::vector<plant::QuarterCarParams>& samples,
                                  const std::vector<CandidateValue>& values) {
  RobustnessReport r;
  r.cancelled = values.size() < samples.size();
  if (problem.uncertainty) {
    r.seed = problem.uncertainty->seed;
    for (const auto& up : problem.uncertainty->parameters) r.parameter_names.emplace_back(ToString(up.param));
  }
  const size_t nt = problem.requirements.objective.size(), nc = problem.requirements.constraints.size();
  std::vector<double> objective;
  std::vector<std::vector<double>> terms(nt), constraints(nc);
  std::vector<long> holds(nc, 0);
  double worst_key = -INFINITY;
  bool worst_infeasible = false;
  for (size_t i = 0; i < values.size() && i < samples.size(); ++i) {
    const CandidateValue& v = values[i];
    ++r.samples;
    if (!v.stable && !v.simulation_failed) ++r.unstable;
    if (v.simulation_failed) ++r.failed;
    if (v.feasible) ++r.feasible;
    objective.push_back(v.objective);
    r.sample_objectives.push_back(v.objective);
    for (size_t t = 0; t < nt; ++t) terms[t].push_back(t < v.term_values.size() ? v.term_values[t] : NAN);
    for (size_t j = 0; j < nc; ++j) {
      constraints[j].push_back(j < v.constraint_values.size() ? v.constraint_values[j] : NAN);
      if (j < v.violations.size() && v.violations[j] <= kConstraintTolerance) ++holds[j];
    }
    // Worst: any infeasible sample outranks every feasible one; among infeasible ones the
    // largest violation, among feasible ones the largest objective.
    const bool infeasible = !v.feasible;
    const double key = infeasible ? v.max_violation() : v.objective;
    if ((infeasible && !worst_infeasible) || (infeasible == worst_infeasible && key > worst_key)) {
      worst_infeasible = infeasible;
      worst_key = key;
      r.worst_sample = static_cast<int>(i);
      r.worst_objective = v.objective;
      r.worst_max_violation = v.max_violation();
    }
  }
  if (r.worst_sample >= 0 && problem.uncertainty)
    for (const auto& up : problem.uncertainty->parameters)
      r.worst_parameters.push_back(ParamValue(samples[r.worst_sample], up.param));
  r.yield = r.samples ? static_cast<double>(r.feasible) / r.samples : 0.0;
  std::tie(r.yield_low, r.yield_high) = WilsonInterval(r.feasible, r.samples);
  r.objective = Summarise("objective", objective);
  r.sample_terms = terms;
  for (size_t t = 0; t < nt; ++t) r.terms.push_back(Summarise(problem.requirements.objective[t].ref.Label(), terms[t]));
  for (size_t j = 0; j < nc; ++j) {
    r.constraints.push_back(Summarise(problem.requirements.constraints[j].ref.Label(), constraints[j]));
    r.constraint_hold_rate.push_back(r.samples ? static_cast<double>(holds[j]) / r.samples : 0.0);
  }
  return r;
}

RobustnessReport MonteCarloReport(const Problem& problem, const Eigen::MatrixXd& K,
                                  const std::vector<plant::QuarterCarParams>& samples, unsigned threads,
                                  const std::function<bool()>& cancelled) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<CandidateValue> values = EvaluateSamples(problem, K, samples, 0, samples.size(), threads, cancelled);
  RobustnessReport r = SummariseSamples(problem, samples, values);
  r.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace gaintune::tune
