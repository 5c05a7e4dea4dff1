// Evaluation of a gain on every scenario of a problem: closed loop, simulation, metrics.
// An Evaluator keeps its simulators (and their memory) for many candidates.
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "gaintune/core/designs.h"
#include "gaintune/core/problem.h"
#include "gaintune/metrics/iso2631.h"
#include "gaintune/metrics/step_metrics.h"
#include "gaintune/sim/closed_loop.h"
#include "gaintune/sim/simulator.h"
#include "gaintune/tune/pareto.h"
#include "gaintune/tune/result.h"
#include "gaintune/tune/robustness.h"

namespace gaintune {

struct ScenarioResult {
  std::string name;
  sim::SimulationStatus status;
  std::vector<std::string> output_names;           // plant outputs
  // One per plant output. A failed simulation has no metrics: every number is NaN (null in
  // result.json) and output_computed is false.
  std::vector<metrics::OutputMetrics> outputs;
  std::vector<bool> output_computed;               // false: left out by a selective evaluation
  Eigen::VectorXd peak_control_N, rms_control_N;   // per actuator (empty: not computed)
  std::optional<double> rms_body_acceleration;     // m/s^2
  std::optional<metrics::ComfortMetrics> comfort;  // ISO 2631-1 Wk-weighted
  // At the seat pan (a plant with a seat, plant::StateSpace::seat), Wk-weighted.
  std::optional<metrics::ComfortMetrics> seat_comfort;
  std::optional<double> max_suspension_travel_m;
  std::optional<double> max_dynamic_tyre_force_N;
  std::optional<double> max_tyre_load_ratio;       // max |F_dyn| / static load
  // On the linear model, W = static load: W + min F_dyn (< 0: the wheel would lift off), and the
  // time W + F_dyn < 0 with F_dyn linear between samples.
  std::optional<double> min_tyre_load_N, airborne_time_s;
  std::optional<double> time_on_stop_s;  // with a bump stop
  // With a force rate limit (controller.actuator.max_rate_N_per_s), over the actuators: the
  // largest |F'| (from the rate elements' rows, so full evaluations only) and the longest time at
  // the limit (located switches).
  std::optional<double> peak_force_rate_N_per_s, time_at_rate_limit_s;
  bool actuator_limit_reached = false;
  // Cross-check of a linear loop on the other engine: largest relative difference over all
  // numeric metrics (relative to max(|a|, |b|, floor)), and the engine it ran.
  std::optional<double> cross_check_max_rel_diff;
  std::string cross_check_engine;
  std::string cross_check_worst_metric;
  double cross_check_rtol = 0;  // the CVODE twin's relative tolerance (0: the twin was exact)
  // Why the cross-check has no difference (empty when it ran): "skipped: ..." when CVODE could
  // not finish within its work bounds (refused up front by sim::CvodeStepEstimate, or stopped at
  // SimulationOptions::max_total_steps / max_wall_time_s), "failed: ..." for another failure.
  std::string cross_check_note;
  sim::Trajectory trajectory;                      // kept when asked
  // Rows of the loop (sim::LoopModel) holding the Wk-weighted body acceleration, the seat-pan
  // acceleration and its Wk-weighted row (-1: not appended); Trajectory::RowIndex finds them in Y.
  int weighted_acceleration_row = -1, seat_acceleration_row = -1, seat_weighted_acceleration_row = -1;
};

struct StationaryComfort {
  std::string scenario;
  std::string road_class;
  double speed_m_per_s = 0;
  double road_velocity_intensity = 0;   // W [m^2/s]
  std::vector<std::string> output_names;
  Eigen::VectorXd output_rms;           // NaN for outputs that follow the road
  std::optional<double> weighted_rms;   // a_w
  std::optional<double> seat_weighted_rms;  // a_w at the seat pan (a plant with a seat)
  double relative_residual = 0;
};

// How a design fares against the problem's requirements (objective and constraints).
struct RequirementsReport {
  double objective = 0;
  bool feasible = false;
  std::vector<std::string> term_labels;
  std::vector<double> term_values;
  std::vector<std::string> constraint_labels;
  std::vector<double> constraint_values, constraint_bounds;
  std::vector<bool> constraint_at_least;  // true: value >= bound ("min"), else value <= bound
  std::vector<bool> constraint_holds;
  // Requirements over plant variants: each variant's own report (nominal first) and the one that
  // decides (Objective::Evaluate's binding_variant; -1: none, the mean).
  VariantAggregate over_variants = VariantAggregate::kNominal;
  std::vector<std::string> variant_names;
  std::vector<RequirementsReport> variants;
  int binding_variant = -1;
};

// How a tuner found its gain: the tuner's own result and what it was asked.
struct TuningReport {
  tune::TuneResult result;
  std::string start;              // the design it started from
  std::uint64_t seed = 0;
  long max_evaluations = 0;
};

struct DesignResult {
  std::string name, method, description;
  Eigen::MatrixXd K;
  sim::PoleReport poles;
  std::vector<ScenarioResult> scenarios;
  std::vector<StationaryComfort> stationary;  // one per ISO 8608 scenario (linear loops)
  std::string error;                          // non-empty: the design could not be evaluated
  std::optional<DesignOutcome> outcome;       // how a closed-form design was computed
  std::optional<RequirementsReport> requirements;
  std::optional<TuningReport> tuning;
  std::optional<tune::RobustnessReport> robustness;  // Monte Carlo over Problem::uncertainty
  std::optional<tune::ParetoFront> pareto;           // a pareto design's front (K: its chosen point)
};

struct EvaluationOptions {
  bool keep_trajectories = false;
  bool cross_check = false;  // also run the other engine on linear loops
  double cross_check_rtol = 1e-6;  // CVODE twin on a sampled road: max(scenario rtol, this) (Problem)
  bool comfort = true;       // append the Wk filter to body acceleration
  bool seat_comfort = true;  // with a seat: append the Wk filter to the seat-pan acceleration
  bool stationary = true;    // Lyapunov comfort for ISO 8608 scenarios
  // The fast path of tuning objectives: only the plant outputs listed get metrics (the others
  // are flagged in output_computed), actuator metrics only with `control`, and only those rows
  // are simulated (sim::OutputSelection). The suspension summaries (travel, tyre load, body
  // acceleration) follow their outputs.
  bool selective = false;
  std::vector<int> outputs;  // plant output indices
  bool control = true;
  // The caller has found the loop asymptotically stable (a tuner checks the poles first): the
  // steady state is then solved without a second eigenvalue decomposition.
  bool known_stable = false;
  bool rms = true;  // false (selective only): output and control rms are left NaN
};

class Evaluator {
 public:
  explicit Evaluator(const Problem& problem);
  DesignResult Evaluate(const std::string& name, const std::string& method, const Eigen::MatrixXd& K,
                        const EvaluationOptions& options);
  // One scenario of one gain, into *out (reuses its storage).
  void EvaluateScenario(const Eigen::MatrixXd& K, const Scenario& scenario,
                        const EvaluationOptions& options, ScenarioResult* out);
  // Stationary (Lyapunov) response to the ISO 8608 road of `scenario` (a random-road scenario on
  // a disturbance channel of a continuous plant, stable loop). Throws std::invalid_argument when
  // it does not apply, std::runtime_error when the Lyapunov solve fails.
  StationaryComfort Stationary(const Eigen::MatrixXd& K, const Scenario& scenario) const;

 private:
  // `delayed`: the loop of the scenario's delayed channel (Scenario::delayed), whose response is
  // already added into out->trajectory; its steady state is added to the first loop's.
  void ComputeScenarioMetrics(const sim::LoopModel& loop, const sim::LoopModel* delayed, const Scenario& scenario,
                              ScenarioResult* out, bool known_stable, bool rms) const;
  // Runs the delayed channel's loop on `engine` and adds its response into *traj (a failure
  // replaces *status).
  void AddDelayedResponse(sim::Simulator* engine, const sim::LoopModel& delayed, const Scenario& scenario,
                          const sim::SimulationOptions& options, const sim::OutputSelection* selection,
                          sim::SimulationStatus* status, sim::Trajectory* traj);
  const Problem& problem_;
  sim::Simulator simulator_;
  sim::Simulator checker_;
  // The delayed channel's own engines (their caches keyed by its loop, so that the first
  // channel's stay valid across scenarios) and its response before it is added.
  sim::Simulator delayed_simulator_;
  sim::Simulator delayed_checker_;
  sim::Trajectory delayed_trajectory_;
  sim::OutputSelection selection_;  // of the last selective evaluation
  metrics::LinearFilter wk_;
};

// The time a signal, linear between its samples v(t_k), is below zero.
double NegativeTime(const Eigen::VectorXd& t, const Eigen::VectorXd& v);

// The metrics of a ScenarioResult as (name, value) pairs, for the engines' cross-check and for
// objectives; undefined metrics are left out.
std::vector<std::pair<std::string, double>> FlattenMetrics(const ScenarioResult& r);

// The size below which a metric's relative difference is measured against this floor instead
// of its own value (the engines' cross-check): 1 percentage point for percentages (a rebound of
// 1e-6 % is zero), 1e-9 otherwise (SI values of every size).
double MetricComparisonFloor(const std::string& metric_name);

// Relative difference of two values of one metric: |a - b| / max(|a|, |b|, floor).
double MetricRelativeDifference(const std::string& metric_name, double a, double b);

}  // namespace gaintune
