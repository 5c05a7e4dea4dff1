// Pareto fronts of two or three metrics under a problem's constraints (a `pareto` design).
//
// Every candidate is judged as a tuner judges one (tune::Objective on the problem with the
// front's metrics as its objective terms): poles first, only the scenarios the metrics and
// constraints read. Its metric values are f_i; with requirements over_variants each f_i is
// that metric's worst (or mean) over the nominal plant and its variants, and every constraint
// holds on every plant. Only feasible candidates (stable, simulated, every constraint within
// tolerance, every f_i defined) enter the front: the non-dominated ones among all evaluated.
//   nsga2: pagmo 2's NSGA-II (Deb, Pratap, Agarwal, Meyarivan 2002) on the tuners' variables
//     x = ln(K / K0) over the non-zero entries of the start gain K0, |x| <= ln(bound_factor),
//     seeded (the first individual is K0 itself); an infeasible candidate's f_i are
//     kInfeasiblePenalty (1 + violation), so every feasible point dominates it.
//   epsilon_constraint (two metrics): anchors min f1 and min f2 (tuner runs from K0), then
//     min f1 subject to f2 <= eps for eps swept evenly between the anchors' f2, each run
//     warm-started from the previous point (same variables and bounds).
// Hypervolume (pagmo's exact algorithms) of the front against `reference_point`, by default
// the front's nadir plus a tenth of its range in each metric (state it when comparing runs).
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/core/problem.h"
#include "gaintune/tune/result.h"

namespace gaintune::tune {

inline constexpr double kInfeasiblePenalty = 1e9;

struct ParetoPoint {
  Eigen::MatrixXd K;
  std::vector<double> f;  // the front's metrics
  CandidateValue value;   // its evaluation (terms = the metrics; constraints)
};

struct ParetoFront {
  ParetoAlgorithm algorithm = ParetoAlgorithm::kNsga2;
  std::vector<std::string> metrics;  // labels of f
  std::vector<std::string> constraints;  // labels of each point's constraint values
  std::vector<ParetoPoint> points;   // non-dominated and feasible, sorted by f[0]
  std::vector<double> reference_point;
  double hypervolume = 0;
  int chosen = -1;                   // the design's gain: nearest the ideal point (range-normalised)
  long evaluations = 0;
  long feasible_evaluations = 0;
  double wall_time_s = 0;
  std::string status;                // "ok", or why the front is empty / incomplete
  bool ok = true;
  bool interrupted = false;
};

// Never throws for an optimiser failure (a status); throws std::invalid_argument for a spec the
// loader should have refused.
ParetoFront RunPareto(const Problem& problem, const ParetoSpec& spec, const Eigen::MatrixXd& K0,
                      const std::atomic<bool>* stop = nullptr);

// Indices of the non-dominated points (minimisation; equal points: the first kept).
std::vector<size_t> NonDominated(const std::vector<std::vector<double>>& f);

// Exact hypervolume of the points dominated by... the region between the points and `ref`
// (every point must be <= ref in every coordinate; points beyond it are clipped out).
double Hypervolume(const std::vector<std::vector<double>>& points, const std::vector<double>& ref);

}  // namespace gaintune::tune
