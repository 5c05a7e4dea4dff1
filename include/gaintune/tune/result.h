// What a tuner returns: the value of a candidate, its history, its checkpoint and its result.
// Plain data (Eigen and the standard library), so that the result types above the tuners
// (DesignResult in core/evaluation.h, the job layer) hold the tuner's own result, not a copy.
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace gaintune::tune {

struct CandidateValue {
  double objective = 0;                     // penalised, always finite
  std::vector<double> term_values;          // each objective metric (raw, NaN if undefined)
  std::vector<double> constraint_values;    // each constrained metric (raw, NaN if undefined)
  std::vector<double> constraint_bounds;    // resolved bounds
  std::vector<double> violations;           // (value - bound) / scale (min: (bound - value) / scale), <= 0 holds; penalised if undefined
  bool stable = false;
  bool simulation_failed = false;
  std::string failure;                      // why, when a simulation failed
  double spectral_abscissa = 0;
  bool feasible = false;                    // stable, simulated, every violation <= tolerance
  std::string engines;                      // engines that ran, e.g. "exact" or "exact+cvode"
  int simulations = 0;
  // Requirements over plant variants: each variant's own value (nominal first, in
  // Objective::VariantNames order) and the one that decides the objective (worst: the largest;
  // mean: -1) or, when some constraint is violated, the one violating most.
  std::vector<CandidateValue> variants;
  int binding_variant = -1;
  double max_violation() const;
};

struct HistoryPoint {
  long evaluation = 0;      // 1-based evaluation count
  double best_objective = 0;  // best feasible objective so far (or best penalised if none yet)
  bool feasible = false;
};

// Where a tuner run stood: enough to continue it with its remaining budget. x holds the scaled
// variables of the best point (x_ij = ln(K_ij / K0_ij) over the free entries of the start gain
// K0), so a resumed run evaluates exactly the same gain again.
struct TunerCheckpoint {
  std::vector<double> x;        // best point so far, scaled variables
  Eigen::MatrixXd K;            // its gain (for reports; x is what a resume reads)
  long evaluations = 0;         // evaluations used up to the checkpoint
  double wall_time_s = 0;       // wall time used up to the checkpoint
  int start_index = 0;          // multi-start: the start (0-based) that was running
  std::uint64_t seed = 1;       // the run's seed (a resume must use the same)
  double best_objective = NAN;  // objective of the best point
  bool feasible = false;
  // The run had ended on its own when the checkpoint was taken (it was not interrupted): a resume
  // then optimises nothing more and reports the run as it ended, from these (so a job resumed
  // after a crash does not tune its finished designs again).
  bool finished = false;
  std::string status;                     // its stop reason
  std::string algorithm;                  // as run, e.g. "AUGLAG(LN_BOBYQA)"
  long simulations = 0;
  std::vector<std::string> engines_used;
};

struct TuneResult {
  std::string algorithm;          // as run, e.g. "AUGLAG(LN_BOBYQA)"
  std::string status;             // "xtol_rel reached", "max_evaluations reached", ..., "failed: ..."
  bool ok = true;                 // false: the optimiser failed (the best point is still reported)
  bool interrupted = false;       // stopped by a signal or the caller's flag
  Eigen::MatrixXd K;              // the best feasible gain (or the least violating one)
  CandidateValue value;           // its objective and constraints (the true metrics)
  bool feasible = false;
  long evaluations = 0;
  long simulations = 0;
  double wall_time_s = 0;
  int starts = 1;
  std::vector<HistoryPoint> history;  // one point per evaluation
  std::vector<std::string> engines_used;
  std::vector<double> best_x;     // scaled variables of K (empty when the start gain is zero)
  int start_index = 0;            // multi-start: the start running at the last evaluation
  std::optional<TunerCheckpoint> resumed_from;  // set when the run continued a checkpoint

  // The checkpoint of this run as it stands (best point, evaluations, wall time, start, seed).
  // `ended`: the run has returned (not a progress report during it); its checkpoint is then
  // `finished` unless the run was interrupted.
  TunerCheckpoint Checkpoint(std::uint64_t seed, bool ended) const;
};

}  // namespace gaintune::tune
