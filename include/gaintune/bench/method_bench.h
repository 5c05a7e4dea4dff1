// Benchmark of tuning methods on one problem (issue 6): every method gets the same evaluation
// budget from the same start, stochastic ones several seeds; closed-form designs are reference
// rows. Results are data (bench.json, bench.md); nothing here asserts a speed.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include <atomic>
#include <functional>

#include "gaintune/core/problem.h"
#include "gaintune/core/vocabulary.h"
#include "gaintune/tune/pareto.h"
#include "gaintune/tune/tuner.h"

namespace gaintune::bench {

struct MethodBenchOptions {
  std::vector<Algorithm> methods;    // empty: every algorithm (AllAlgorithms())
  int seeds = 3;                     // runs of each stochastic method (seeds 1..seeds), >= 1
  long budget = 500;                 // evaluations per run, >= 1
  double max_wall_time_s = 600;      // per run
  std::string start;                 // start design; empty: the first tuner's start, else "lqr"
  // Called after each evaluation of each run (method, seed, the run so far); may be empty.
  std::function<void(Algorithm, std::uint64_t, const tune::TuneResult&)> progress;
  const std::atomic<bool>* stop = nullptr;  // polled at every evaluation; ends the bench early
  // Runs made elsewhere (tasks of a distributed job), by BenchRunKey: used instead of running
  // them. A run is independent of the others (its own objective, start and seed), so the
  // bench's result is the same wherever its runs were made.
  std::map<std::string, tune::TuneResult> done;
  void Validate() const;
};

struct MethodRun {
  Algorithm method = Algorithm::kLnCobyla;
  std::uint64_t seed = 0;
  tune::TuneResult result;
  std::optional<long> evaluations_to_1_percent;  // of the best objective found by any run
  // Of the answer, evaluated in full: the 2 % peak-relative settling time, overshoot (NaN when the
  // final value is 0) and rebound of the first objective term's output on its scenario; a_w
  // (Lyapunov on the first ISO 8608 road, else simulated on that scenario).
  double settling_time_s = NAN, overshoot_percent = NAN, rebound_percent = NAN, comfort_aw = NAN;
};

struct MethodSummary {
  Algorithm method = Algorithm::kLnCobyla;
  bool stochastic = false;
  int runs = 0, feasible_runs = 0;
  double median_objective = NAN, min_objective = NAN, max_objective = NAN;  // feasible runs
  std::optional<double> median_evaluations_to_1_percent;
  double median_wall_time_s = 0;
  double median_settling_time_s = NAN, median_overshoot_percent = NAN, median_rebound_percent = NAN,
         median_comfort_aw = NAN;
  int median_run = -1;  // index into runs of the run with the median objective (for plots)
};

struct ReferenceRow {
  std::string design;
  DesignMethod method = DesignMethod::kGiven;
  tune::CandidateValue value;
};

// Fronts compared (the problem's pareto designs): each design's front by NSGA-II (seeds 1..seeds,
// generations = budget / population - 1, so about `budget` evaluations) and, for two metrics, by
// the epsilon-constraint sweep (max_evaluations = budget / (points + 2) per tuner run), every
// front's hypervolume against one reference point per design: the design's reference_point, or
// the nadir of all the runs' fronts plus a tenth of their range.
struct FrontRun {
  std::string design;
  ParetoAlgorithm algorithm = ParetoAlgorithm::kNsga2;
  std::uint64_t seed = 1;
  tune::ParetoFront front;
  double hypervolume = NAN;  // against the design's common reference point
};

struct FrontSummary {
  std::string design;
  ParetoAlgorithm algorithm = ParetoAlgorithm::kNsga2;
  int runs = 0;
  double median_hypervolume = NAN, min_hypervolume = NAN, max_hypervolume = NAN;
  double median_points = NAN, median_evaluations = NAN, median_wall_time_s = NAN;
};

struct MethodBenchResult {
  std::string start_design;
  Eigen::MatrixXd start_K;
  double best_objective = NAN;  // best feasible objective of any run
  std::vector<MethodRun> runs;
  std::vector<MethodSummary> summary;
  std::vector<ReferenceRow> references;
  std::vector<std::string> term_labels, constraint_labels;
  std::vector<FrontRun> front_runs;
  std::vector<FrontSummary> front_summary;
  std::map<std::string, std::vector<double>> front_reference_points;  // by design
};

// The fronts part of the bench (filled into result by RunMethodBench; empty without pareto
// designs).
void RunFrontBench(const Problem& problem, const MethodBenchOptions& options, MethodBenchResult* result);

MethodBenchResult RunMethodBench(const Problem& problem, const MethodBenchOptions& options);

// The bench's runs one by one (for workers): every method, each stochastic one with seeds
// 1..seeds, in RunMethodBench's order; the start design it resolves (throws std::invalid_argument
// as RunMethodBench); one run on its own, exactly as RunMethodBench makes it.
struct BenchRun {
  Algorithm method = Algorithm::kLnCobyla;
  std::uint64_t seed = 1;
};
std::vector<BenchRun> BenchRuns(const MethodBenchOptions& options);
std::string BenchRunKey(const BenchRun& run);  // "<METHOD>/<seed>"
std::string BenchStartDesign(const Problem& problem, const MethodBenchOptions& options);
tune::TuneResult RunBenchRun(const Problem& problem, const MethodBenchOptions& options, const BenchRun& run,
                             const tune::ProgressFn& progress = {}, const std::atomic<bool>* stop = nullptr);

// Throws std::invalid_argument when the problem has no requirements or no usable start, and
// when the run was stopped through options.stop (the runs so far are then not a benchmark).

}  // namespace gaintune::bench
