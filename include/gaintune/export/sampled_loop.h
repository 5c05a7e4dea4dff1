// Simulation of the sampled loop (the firmware controller on the continuous plant) and the check
// that the design still does at Ts what it did in continuous time.
//
// Plant: continuous, propagated exactly between sub-steps of Ts / substeps with u held over the
// whole sample (zero-order hold) and the road interpolated linearly inside each sub-step
// (first-order hold; sub-steps are split at the road's breakpoints, so steps and ramps are exact
// and only curved pieces such as a half-sine bump carry an O(h^2) error). Internal coordinates
// xi = x - E1 w make the tyre-damper impulse of a road step the exact state jump of x.
// The plant is the one the continuous loop has: with the controller's actuator lags (the command
// held, the force lagging) and a seat, as sim::BuildLoop appends them; its force elements (tyre
// lift-off, bump stops, the actuator's rate limit) are not simulated here: a design that reaches
// them is compared with a continuous loop that has them.
// Sample k at t_k = k Ts reads x(t_k) as the right limit: a road step at t = 0 is already seen.
// The sensors read meas[k] = x(t_k) (full state) or Cm x(t_k) (observer) without noise.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/core/evaluation.h"
#include "gaintune/core/problem.h"
#include "gaintune/export/discrete_controller.h"

namespace gaintune::exporting {

struct SampledSimulationOptions {
  double horizon_s = 0;          // > 0; 0: the scenario's horizon
  double max_substep_s = 1e-4;   // plant sub-step bound (the fine output grid) [s], > 0
};

struct SampledTrajectory {
  // Per sample k (columns), k = 0 .. N-1:
  Eigen::VectorXd t;        // t_k [s]
  Eigen::MatrixXd meas;     // nm x N, sensor values [measurement units]
  Eigen::MatrixXd u;        // nu x N, actuator command held over [t_k, t_k+1) [N]
  Eigen::MatrixXd v;        // nu x N, command before saturation
  Eigen::MatrixXd q;        // ni x N, integral states at t_k (before the update)
  Eigen::MatrixXd xhat;     // n x N, estimate at t_k
  Eigen::MatrixXd x;        // n x N, true plant state at t_k
  Eigen::MatrixXd xpred;    // n x N, a priori estimate entering sample k
  // Fine grid (every sub-step, for metrics): time, plant outputs (rows as the plant's), u.
  Eigen::VectorXd t_fine;
  Eigen::MatrixXd Y_fine;
  Eigen::MatrixXd U_fine;
  int num_samples() const { return static_cast<int>(t.size()); }
};

// Bounds of the sampled simulation (issue 18), checked before anything is allocated: the horizon
// (the scenario's, or SampledSimulationOptions::horizon_s) must hold
//   at least kMinSampledIntervals sample periods:   horizon / Ts >= 10   (Ts <= horizon / 10),
//   at most kMaxSampledSamples samples:             horizon / Ts + 1 <= 5e6,
//   at most kMaxSampledSamples plant sub-steps:     horizon / min(Ts, max_substep_s) + 1 <= 5e6
//                                                   (a horizon of at most 500 s at 1e-4 s),
// the loader's per-scenario limit (io::LoaderLimits::max_samples).
constexpr long kMinSampledIntervals = 10;
constexpr long kMaxSampledSamples = 5000000;

// Throws std::invalid_argument naming the scenario, the values and the rule when the sample time
// does not fit the bounds above (or is not > 0 and finite).
void CheckSampleTime(const Scenario& scenario, double sample_time_s,
                     const SampledSimulationOptions& options = {});

// Throws std::invalid_argument for bad options, a sample time outside the bounds above
// (CheckSampleTime) or a scenario whose channel is not a disturbance or actuator of the plant.
SampledTrajectory SimulateSampled(const Problem& problem, const DiscreteController& c,
                                  const Scenario& scenario, const SampledSimulationOptions& options);

// Limits of the check (each a warning when broken).
struct SampledCheckOptions {
  // Fastest continuous closed-loop pole: |s| Ts <= max_pole_sample_product (0.5: the sample
  // rate is >= 4 pi times the fastest pole, about 12 samples per time constant x 2 pi).
  double max_pole_sample_product = 0.5;
  // Sampled vs continuous: peak force, peak of each checked output, and settling time may grow
  // by at most this fraction; settling times also by at most settling_slack_samples Ts more.
  double relative_tolerance = 0.10;
  double settling_slack_samples = 2;
  // Overshoot / rebound [percent] may grow by at most this many percentage points.
  double overshoot_tolerance_points = 5;
  // Spectral radius of the sampled loop must be below this (1: merely stable).
  double max_spectral_radius = 1.0;
};

struct MetricComparison {
  std::string name;        // e.g. "peak control_force N", "suspension_deflection settling s"
  double continuous = 0;   // NaN when undefined (not settled: +inf)
  double sampled = 0;
  bool ok = true;
};

struct SampledCheck {
  double sample_time_s = 0;
  std::string scenario;
  SampledPoles poles;
  double fastest_continuous_pole = 0;   // max |s| of the continuous closed loop [1/s]
  double pole_sample_product = 0;       // fastest_continuous_pole * Ts
  double continuous_spectral_abscissa = 0;
  std::vector<MetricComparison> metrics;
  std::vector<std::string> warnings;    // each with the numbers
  bool ok() const { return warnings.empty(); }
};

// Runs the continuous evaluation (Evaluator) and the sampled simulation of one scenario and
// compares them: stability (spectral radius), pole/sample-rate product, and for the problem's
// integrated outputs (or, without integrators, every output with a settling time) peak,
// peak-relative settling time and overshoot (or rebound when the output returns to 0), plus the
// peak actuator force and, when the problem has a force limit, whether it is respected.
SampledCheck CheckSampledLoop(const Problem& problem, const DiscreteController& c,
                              const Eigen::MatrixXd& K, const Scenario& scenario,
                              const SampledTrajectory& sampled, const SampledCheckOptions& options);

// The scenario to export test vectors for: the named one, else "road_step", else the first.
// Throws std::invalid_argument naming the scenario when it is unknown.
const Scenario& ChooseScenario(const Problem& problem, const std::string& name);
// The same, and the sample time checked against the chosen scenario (CheckSampleTime with default
// SampledSimulationOptions): what a caller runs before SimulateSampled so that a bad --sample-time
// is refused as bad input before any large allocation.
const Scenario& ChooseScenario(const Problem& problem, const std::string& name, double sample_time_s);

}  // namespace gaintune::exporting
