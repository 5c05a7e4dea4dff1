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
