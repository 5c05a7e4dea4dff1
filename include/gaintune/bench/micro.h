// In-process micro-benchmarks of the kernels a tuner calls (issue 6): one scenario simulation on
// each engine, one candidate evaluation, LQR, pole placement and the Lyapunov comfort metric.
// The same kernels back bench/micro_bench.cc (Google Benchmark) and `gaintune bench` (bench.json
// "micro"), so both time exactly the same calls. Timings are reported, never asserted.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/core/evaluation.h"
#include "gaintune/core/problem.h"
#include "gaintune/sim/closed_loop.h"
#include "gaintune/sim/simulator.h"
#include "gaintune/tune/objective.h"

namespace gaintune::bench {

struct MicroOptions {
  std::string scenario = "road_step";  // scenario simulated and evaluated; "" = the first one
  std::string design = "paper";        // design whose K is used; "" or absent = first non-zero K
  // Actuator limit for simulate_cvode_saturated [N], > 0 (the paper K reaches 12.5 kN at t = 0+
  // of the 0.25 m road step, so 5 kN saturates).
  double saturated_max_force_N = 5000;
  // LQR weights on z = [x; integral states]; empty = diag(1e4, 1e2, 1e4, 1, 1e5) when z has 5
  // entries (REFERENCE.md section 1), else the identity. R empty = 1e-6 I.
  Eigen::MatrixXd Q, R;
  // Poles for place; empty = -3 +/- 3i, -6, -10, -40 when z has 5 entries, else -2, -4, ..., -2n.
  Eigen::VectorXcd poles;
  int repetitions = 9;             // timed repetitions per kernel, >= 1 (median over them)
  double min_repetition_s = 0.05;  // each repetition runs the kernel until this much time passed
  void Validate() const;           // throws std::invalid_argument naming the field
};

struct MicroResult {
  std::string name;          // e.g. "simulate_exact_road_step"
  double median_s = 0;       // median over repetitions of the mean time of one call [s]
  double min_s = 0, max_s = 0;
  int repetitions = 0;
  long iterations = 0;       // calls per repetition
  std::string description;   // what one call does
};

// Everything prepared once (problem, loops, simulators, evaluator); each kernel is one call.
class MicroKernels {
 public:
  // Throws std::invalid_argument when the scenario or design does not exist or the plant is
  // discrete-time.
  MicroKernels(const Problem& problem, const MicroOptions& options = {});

  // Simulations of options.scenario with the design's K, same loop every call (the engines may
  // reuse cached exponentials):
  //   SimulateExact:          plant loop, the selective path sampling the suspension deflection
  //                           only (what a tuning objective on y needs; the peers' objective);
  //   SimulateExactFullState: plant loop, every state and row (what the peers' kernel returns);
  //   SimulateExactAllRows:   the loop as the Evaluator simulates it for a result file (Wk filter
  //                           appended when the plant has a body acceleration, all rows);
  //   SimulateCvode:          CVODE, plant loop, suspension deflection, default tolerances;
  //   SimulateCvodeAllRows:   CVODE, the Evaluator's loop, all rows.
  void SimulateExact();
  void SimulateExactFullState();
  void SimulateExactAllRows();
  void SimulateCvode();
  void SimulateCvodeAllRows();
  // As SimulateCvodeAllRows with |u| <= saturated_max_force_N (root finding, engine auto).
  void SimulateCvodeSaturated();
  void SimulateCvodePlantAllRows();  // CVODE on the plant loop with its elements, every row
  // SimulateExact on a new gain every call (K alternates by 1 ppm): the expm and the stacked
  // rows are recomputed, as in a tuning loop.
  void SimulateExactNewGain();
  // One candidate as a tuner evaluates it: tune::Objective::Evaluate on the problem's
  // requirements (poles, the scenarios and rows they read, metrics, constraints), K alternating
  // by 1 ppm. Without requirements: EvaluateScenarioAllMetrics.
  void EvaluateCandidate();
  // Evaluator::EvaluateScenario on the scenario (loop build, Wk filter, full simulation, every
  // metric), K alternating.
  void EvaluateScenarioAllMetrics();
  // Evaluator::Evaluate over all scenarios of the problem (poles, simulations, stationary).
  void EvaluateAllScenarios();
  void Lqr();
  void Place();
  // StationaryRoadResponse of the paper loop, Wk filter on body acceleration, ISO 8608 class C
  // at 10 km/h (or the problem's first random-road scenario).
  void ComfortLyapunov();

  // Named kernels in the order RunMicroBenchmarks reports them; the first six are issue 6's
  // contract names (simulate_*_road_step time options.scenario, whatever its name).
  struct Kernel {
    std::string name, description;
    std::function<void()> run;
  };
  std::vector<Kernel> Kernels();

  const sim::LoopModel& loop() const { return loop_; }
  const Eigen::MatrixXd& A_augmented() const { return Az_; }
  const Eigen::MatrixXd& B_augmented() const { return Bz_; }
  double checksum() const { return checksum_; }  // keeps results observable
  // Status of the last simulate_* call (engine, internal steps, saturation switches).
  const sim::SimulationStatus& last_status() const { return last_status_; }

 private:
  // One simulation of the scenario on `L` (CVODE or exact), status and checksum kept.
  void Run(bool cvode, const sim::LoopModel& L, const sim::OutputSelection* selection);
  const Problem& problem_;
  MicroOptions options_;
  const Scenario* scenario_ = nullptr;
  Eigen::MatrixXd K_, K_alt_;
  sim::LoopModel loop_, loop_plant_, loop_saturated_, loop_alt_[2];
  sim::OutputSelection deflection_;  // the suspension deflection row (or output 0)
  std::unique_ptr<tune::Objective> objective_;
  sim::SimulationOptions exact_opts_, cvode_opts_, auto_opts_;
  sim::Simulator simulator_;
  sim::Trajectory traj_;
  Evaluator evaluator_;
  EvaluationOptions eval_opts_;
  ScenarioResult scenario_result_;
  Eigen::MatrixXd Az_, Bz_, Q_, R_, N_;
  Eigen::VectorXcd poles_;
  Eigen::MatrixXd Acl_, Ccl_;
  Eigen::VectorXd bcl_, dcl_, d1_;
  double W_ = 0;
  int acceleration_row_ = -1;
  sim::SimulationStatus last_status_;
  long calls_ = 0;
  double checksum_ = 0;
};

// Times a callable: `repetitions` repetitions of at least min_repetition_s each (after one
// warm-up call); per repetition the mean time of one call; median, min and max over them.
MicroResult TimeKernel(const std::string& name, const std::function<void()>& run,
                       int repetitions, double min_repetition_s);

// Runs MicroKernels::Kernels() and returns their medians [s]. `names` empty = all kernels.
std::vector<MicroResult> RunMicroBenchmarks(const Problem& problem, const MicroOptions& options = {},
                                            const std::vector<std::string>& names = {});

}  // namespace gaintune::bench
