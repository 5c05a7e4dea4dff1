// Tuning a gain with Ipopt (interior point, L-BFGS Hessian) on smooth surrogates of the
// requirements, with exact gradients (issue 4, "Ipopt").
//
// Variables and bounds: those of RunTuner (tuner.h), x_ij = ln(K_ij / K0_ij) over the non-zero
// entries of K0, |x_ij| <= ln(bound_factor). The NLP is
//   min f~(x)  s.t.  g~_j(x) <= 0,
// f~ and g~ the surrogates of src/tune/smooth_objective.h: ISTSE (int t^2 e^2 dt) for settling /
// overshoot / rebound terms, the rms itself for rms terms, KS aggregates (<= 1 % above the sampled maximum)
// for peak force, suspension travel and tyre load, the Lyapunov H2 norm for the stationary
// ISO 2631 comfort and the rightmost eigenvalue for the spectral abscissa. Gradients are exact:
// forward sensitivities of the exact engine's matrix-exponential recursion (Frechet derivatives
// of e^{G h}) and the Lyapunov adjoint. Settling / overshoot / rebound constraints have no
// surrogate: they are checked by the re-evaluation only.
//
// Every point Ipopt evaluates is also evaluated with the TRUE metrics (Objective::Evaluate):
// evaluations, history and the reported gain are those of the true metrics. The reported gain is
// the best point by RunTuner's ranking (any feasible point beats any infeasible one; then the
// objective, or the violation); the status says whether that is Ipopt's final iterate.
// Status: Ipopt's return status name ("Solve_Succeeded", "Maximum_Iterations_Exceeded",
// "User_Requested_Stop", ...), "max_evaluations reached", "max_wall_time_s reached",
// "interrupted", or "failed: ..." (ok = false) when the problem has no smooth form. Never throws
// for an optimiser failure. Deterministic: the same problem and start give bit-identical results.
#pragma once

#include <atomic>

#include <Eigen/Dense>

#include "gaintune/core/problem.h"
#include "gaintune/tune/objective.h"
#include "gaintune/tune/tuner.h"

namespace gaintune::tune {

// Ipopt's convergence tolerance (its "tol") on the scaled NLP: f~(K0) = O(1), g~ in units of
// each bound, x in log-gain units.
inline constexpr double kIpoptTolerance = 1e-7;

// spec: max_evaluations bounds the true evaluations (checked at every Ipopt iteration),
// max_wall_time_s the wall time, bound_factor the gain bounds. stop (may be null) is polled at
// every iteration. resume (may be null): as RunTuner's; Ipopt starts from the checkpoint's point
// (the surrogate's weights still come from K0, which counts as one evaluation).
TuneResult RunIpopt(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0,
                    const ProgressFn& progress = {}, const std::atomic<bool>* stop = nullptr,
                    const TunerCheckpoint* resume = nullptr);

}  // namespace gaintune::tune
