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
#include "gaintune/tune/result.h"

namespace gaintune::tune {

// Called after each evaluation (for progress output); may be empty.
using ProgressFn = std::function<void(const TuneResult& so_far)>;

// Runs `spec` from K0. `stop` (may be null) is polled at every evaluation: set it to end the run
// cleanly (a cancelled job). Every stop criterion holds for every algorithm: max_evaluations
// (counting the checkpoint's), max_wall_time_s (checked at every evaluation, counting the
// checkpoint's wall time), xtol_rel / ftol_rel where the algorithm has them, and `stop`.
// `resume` (may be null): continue that checkpoint with the remaining budget: the checkpoint's
// point is evaluated first (so the run ends at least as good), K0 and the bounds are those of the
// first run. A one-start run continues from that point; a multi-start run continues at the
// checkpoint's start index, which runs again from its own seeded point with its own budget (the
// starts before it are represented by the checkpoint's best point and evaluations).
//
// Multi-start (spec.starts > 1): the starts are independent runs, each from its own point (start
// 0: K0; start s: the s-th seeded log-uniform perturbation of +- start_spread), with its own
// budget (StartBudget), wall time (StartWallTime) and NLopt seed (seed + s); RunTuner runs them
// in order and merges them (MergeStarts). A start run on its own (RunTunerStart, a task of a
// distributed job) gives the same result bit for bit, so a merge of the starts run anywhere
// equals RunTuner.
// A checkpoint of a run that had ended (finished) is not continued: its best point is evaluated
// once and the run reported as it ended (to tune further, start a new run from that gain).
// Never throws for an optimiser failure: that is a status.
TuneResult RunTuner(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0,
                    const ProgressFn& progress = {}, const std::atomic<bool>* stop = nullptr,
                    const TunerCheckpoint* resume = nullptr);

// Start `start` (0-based) of a multi-start run on its own. The Ipopt tuner has one start (0).
TuneResult RunTunerStart(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0, int start,
                         const ProgressFn& progress = {}, const std::atomic<bool>* stop = nullptr);
// A start's evaluation budget: max_evaluations split evenly over the starts, the first
// (max_evaluations mod starts) one more; and its wall time, max_wall_time_s / starts.
long StartBudget(const TuneSpec& spec, int start);
double StartWallTime(const TuneSpec& spec);
// The run of its starts' results, in start order: the best point by the tuner's ranking (any
// feasible point beats any infeasible one, then the lower objective; infeasible points by
// violation; a tie goes to the earlier start), evaluations, simulations and wall times summed,
// the histories joined (evaluations counted on, the best so far over all starts), the status of
// the last start (or of the first that failed) with "(last of N starts)".
TuneResult MergeStarts(const TuneSpec& spec, const std::vector<TuneResult>& parts, bool with_history = true);

// The gain of scaled variables x (the mapping above), for tests and the Ipopt tuner.
Eigen::MatrixXd GainFromScaled(const Eigen::MatrixXd& K0, const std::vector<int>& free_index,
                               const double* x);
std::vector<int> FreeGainEntries(const Eigen::MatrixXd& K0);  // column-major indices of K0 != 0

}  // namespace gaintune::tune
