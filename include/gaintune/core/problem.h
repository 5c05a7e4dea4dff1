// The in-memory problem: what a problem file describes once it has been checked. Everything
// downstream (evaluation, designs, tuners, export) reads this, never the JSON.
#pragma once

#include <cmath>
#include <complex>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/core/vocabulary.h"
#include "gaintune/metrics/step_metrics.h"
#include "gaintune/plant/half_car.h"
#include "gaintune/plant/quarter_car.h"
#include "gaintune/plant/state_space.h"
#include "gaintune/road/signal.h"
#include "gaintune/sim/closed_loop.h"
#include "gaintune/sim/simulator.h"

namespace gaintune {

// Random-road parameters kept for the stationary (Lyapunov) comfort computation.
struct RandomRoadInfo {
  std::string road_class;   // "A".."H"
  double speed_m_per_s = 0;
};

// A second channel a scenario drives with its own input delayed: a half car's rear road, which
// the rear tyre meets wheelbase / travel speed after the front tyre. The loop is linear, so its
// response is the sum of the two channels' responses (the Evaluator runs both and adds them).
struct DelayedChannel {
  sim::InputChannel channel;
  std::string channel_name;  // e.g. "rear_road"
  double delay_s = 0;        // > 0
  road::Signal input;        // the scenario's input s(t - delay_s), 0 before
};

struct Scenario {
  std::string name;
  std::string description;
  InputType input_type = InputType::kStep;
  road::Signal input;
  sim::InputChannel channel;
  std::string channel_name;      // disturbance or input name
  std::string channel_unit;      // "m" for a road, "N" for an actuator
  double input_amplitude = 0;    // max |s(t)|, the "input amplitude" of peak / input
  sim::SimulationOptions simulation;
  metrics::StepMetricsOptions step_metrics;
  // Per output (empty: none given): the step's final and initial values for the step metrics
  // (MATLAB stepinfo's yfinal and yinit) instead of the model's steady state and 0.
  std::vector<std::optional<double>> y_final, y_init;
  std::optional<RandomRoadInfo> random_road;
  std::optional<DelayedChannel> delayed;  // a half car's rear road on the channel "road"
};

// LQR / LQI on the gain coordinates z: minimise int z'Qz + u'Ru + 2 z'Nu (continuous) or the
// sum of the same (discrete plant, or a continuous plant designed at sample_time_s).
struct LqrSpec {
  Eigen::MatrixXd Q;               // nz x nz, symmetric >= 0
  Eigen::MatrixXd R;               // m x m, > 0
  Eigen::MatrixXd N;               // nz x m, or empty
  std::string weights_source = "given";  // "given" or "bryson" (from allowed maxima)
  Eigen::VectorXd bryson_max_coordinates;  // nz, +inf = not weighted (Bryson only)
  Eigen::VectorXd bryson_max_inputs;       // m (Bryson only)
  std::optional<double> sample_time_s;     // continuous plant: discrete design at this Ts
  bool discretize_weights = true;          // true: MATLAB lqrd (Van Loan); false: c2d + dlqr
};

struct PlaceSpec {
  std::vector<std::complex<double>> poles;  // nz poles of the loop on z (conjugates paired)
};

// A metric named in requirements: per output ("settling_time_s" of "suspension_deflection" on
// "road_step"), per scenario ("peak_control_N" on "road_step"), the Lyapunov comfort of an
// ISO 8608 scenario ("stationary_comfort_aw"), or per design ("spectral_abscissa").
struct MetricRef {
  Metric metric = Metric::kSettlingTime;
  std::string scenario;  // empty for per-design metrics
  std::string output;    // empty unless a per-output metric
  std::string Label() const;
};

struct ObjectiveTerm {
  MetricRef ref;
  double weight = 1;
};

// metric <= bound ("max") or metric >= bound ("min"); with relative_to the bound is a factor of
// the same metric of that design.
struct ConstraintSpec {
  MetricRef ref;
  double bound = 0;
  bool at_least = false;    // true: a lower bound ("min")
  std::string relative_to;  // "" or a "given" design name (e.g. "passive")
};

struct Requirements {
  std::vector<ObjectiveTerm> objective;  // weighted sum (or max) of terms
  bool minmax = false;                   // true: max of the weighted terms
  // Over the nominal plant and Problem::variants: the objective's max or mean, the constraints
  // on every one (nominal: the nominal plant only).
  VariantAggregate over_variants = VariantAggregate::kNominal;
  std::vector<ConstraintSpec> constraints;
  // When set, an unstable candidate, a failed simulation or an undefined objective term (a
  // response not settled within the horizon) scores exactly this instead of the graded
  // penalties (the convention of the SciPy / Octave peers' objective, e.g. 1000).
  std::optional<double> fixed_penalty;
};

// A tuner design: an optimiser run from a start gain.
struct TuneSpec {
  std::string algorithm = "LN_COBYLA";   // NLopt name (LN_*, GN_*, G_MLSL_LDS) or "ipopt"
  std::string local_algorithm = "LN_BOBYQA";  // for G_MLSL_LDS and AUGLAG subsidiaries
  std::string start = "lqr";             // a design name, or "given" with start_K
  Eigen::MatrixXd start_K;
  long max_evaluations = 2000;           // > 0, candidate evaluations
  double max_wall_time_s = 300;          // > 0
  double xtol_rel = 1e-6;                // NLopt's xtol_rel on the scaled variables
  double ftol_rel = 1e-10;
  std::uint64_t seed = 1;                // NLopt's and the multi-start's random seed
  int starts = 1;                        // multi-start count (>= 1)
  double bound_factor = 100;             // each gain in [K0 / f, K0 f] (log scaling), f > 1
  double start_spread = 1.0;             // multi-start: log-uniform perturbation of +- this
  // Local methods' first step in the log-gain coordinates (NLopt's initial step; the simplex of
  // Nelder-Mead is p0 and p0 + initial_step e_i). Unset: min(0.5, ln(bound_factor) / 2).
  std::optional<double> initial_step;
};

// A pareto design: the front of `objectives` (each minimised) under the requirements'
// constraints (and over_variants: each metric's worst or mean over the plants).
struct ParetoSpec {
  std::vector<MetricRef> objectives;  // 2 or 3 (epsilon_constraint: 2)
  ParetoAlgorithm algorithm = ParetoAlgorithm::kNsga2;
  int population = 40;                // nsga2: a multiple of 4, >= 8
  int generations = 50;               // nsga2
  int points = 11;                    // epsilon_constraint: sweep points, anchors included (>= 3)
  // Start design, seed, bound_factor (both methods); epsilon_constraint: the tuner algorithm and
  // its max_evaluations per point.
  TuneSpec tune;
  std::vector<double> reference_point;  // hypervolume reference; empty: from the front
};

struct DesignSpec {
  std::string name;
  DesignMethod method = DesignMethod::kGiven;
  std::string description;
  Eigen::MatrixXd K;             // m x (n + ni) for "given"
  std::optional<LqrSpec> lqr;
  std::optional<PlaceSpec> place;
  std::optional<TuneSpec> tune;
  std::optional<ParetoSpec> pareto;
};

// A named variant of a quarter-car plant: the nominal parameters with some overridden (a rear
// implement adds sprung mass, a low tyre pressure lowers the tyre stiffness).
struct PlantVariant {
  std::string name;
  std::string description;
  std::string source;  // where its values come from, or the assumption made
  std::vector<std::pair<QuarterCarParam, double>> params;
};

// An uncertain quarter-car parameter for Monte Carlo sampling.
struct UncertainParameter {
  QuarterCarParam param = QuarterCarParam::kSprungMass;
  Distribution distribution = Distribution::kUniform;
  double min = -INFINITY, max = INFINITY;  // uniform: the range; normal: the truncation (or +-inf)
  double mean = 0, std = 0;                // normal only
  std::string source;
};

// Monte Carlo robustness report settings: `samples` draws of the uncertain parameters (seeded,
// reproducible on any machine) for every design.
struct Uncertainty {
  std::string description;
  std::vector<UncertainParameter> parameters;
  int samples = 200;
  std::uint64_t seed = 1;
};

struct Problem {
  std::string name;
  std::string description;
  std::string source_path;       // the file it was read from ("" when built in code)
  std::string source_sha256;     // of the file's bytes
  PlantType plant_type = PlantType::kStateSpace;
  std::optional<plant::QuarterCarParams> quarter_car;
  std::optional<plant::HalfCarParams> half_car;
  plant::StateSpace plant;
  plant::SuspensionRoles roles;
  sim::ControllerStructure controller;
  bool cross_check = true;       // run the other engine on linear loops and compare metrics
  // On a sampled road (input iso8608 or csv) the CVODE twin of an exact run integrates at
  // max(scenario rtol, this); on other inputs at the scenario's rtol. A sampled road has a kink
  // every sample, and CVODE's steps per kink fall slowly with the tolerance (the tractor's 30 s
  // field road with the Wk filter: about 25 at rtol 1e-8, 16 at 1e-7, 10 at 1e-6); at 1e-6 the
  // metrics of the two engines agree there to about 1e-5 relative, which shows they simulate
  // the same loop. The exact engine's own accuracy is tested against closed forms and SciPy.
  double cross_check_rtol = 1e-6;
  double csv_step_s = 0;         // CSV time series every this many seconds (0: every sample)
  bool parallel_scenarios = false;  // tuning: simulate a candidate's scenarios in parallel threads
  std::vector<Scenario> scenarios;
  std::vector<DesignSpec> designs;
  Requirements requirements;
  std::vector<PlantVariant> variants;      // quarter-car plants only; nominal is implicit
  std::optional<Uncertainty> uncertainty;  // quarter-car plants only

  const DesignSpec* FindDesign(const std::string& name) const;
  const Scenario* FindScenario(const std::string& name) const;
};

}  // namespace gaintune
