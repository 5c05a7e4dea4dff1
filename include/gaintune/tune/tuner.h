// Tuning a gain by optimisation over simulated scenarios (issue 4).
//
// Variables: the logarithmic gain scaling x_ij = ln(K_ij / K0_ij) for every non-zero entry of the
// start gain K0 (zero entries stay zero, signs stay those of K0), bounded by
// |x_ij| <= ln(bound_factor): one step size fits gains that differ by orders of magnitude.
// NLopt: LN_COBYLA and GN_ISRES take the constraints natively; LN_BOBYQA, LN_SBPLX,
// LN_NELDERMEAD, GN_CRS2_LM, GN_DIRECT_L, GN_ESCH and G_MLSL_LDS (with a local method) run
// inside NLopt's AUGLAG. GT_NELDERMEAD is gaintune's own textbook Nelder-Mead (Lagarias et al.
// 1998, the variant SciPy uses; constraints as an extreme barrier), for like-for-like
// comparisons with the peers. The same problem, start and seed give bit-identical results.
#pragma once

#include <atomic>
#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/core/problem.h"
#include "gaintune/tune/objective.h"

namespace gaintune::tune {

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

// Called after each evaluation (for progress output); may be empty.
using ProgressFn = std::function<void(const TuneResult& so_far)>;

// Runs `spec` from K0. `stop` (may be null) is polled at every evaluation: set it to end the run
// cleanly (a cancelled job). Every stop criterion holds for every algorithm: max_evaluations
// (counting the checkpoint's), max_wall_time_s (checked at every evaluation, counting the
// checkpoint's wall time), xtol_rel / ftol_rel where the algorithm has them, and `stop`.
// `resume` (may be null): continue that checkpoint with the remaining budget: the checkpoint's
// point is evaluated first (so the run ends at least as good), the multi-start continues at its
// start index with the same seeded perturbations, K0 and the bounds are those of the first run.
// A checkpoint of a run that had ended (finished) is not continued: its best point is evaluated
// once and the run reported as it ended (to tune further, start a new run from that gain).
// Never throws for an optimiser failure: that is a status.
TuneResult RunTuner(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0,
                    const ProgressFn& progress = {}, const std::atomic<bool>* stop = nullptr,
                    const TunerCheckpoint* resume = nullptr);

// The gain of scaled variables x (the mapping above), for tests and the Ipopt tuner.
Eigen::MatrixXd GainFromScaled(const Eigen::MatrixXd& K0, const std::vector<int>& free_index,
                               const double* x);
std::vector<int> FreeGainEntries(const Eigen::MatrixXd& K0);  // column-major indices of K0 != 0

}  // namespace gaintune::tune
