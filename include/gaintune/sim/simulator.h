// Simulation engines for a LoopModel driven by a Signal, on a uniform output grid.
//   exact: matrix exponential over each piece of the input (linear loops; the input's
//          polynomial and sinusoidal parts are integrated in closed form);
//   cvode: SUNDIALS CVODE BDF with the analytic Jacobian, tstop at every input discontinuity,
//          actuator-saturation switches located by root finding (nonlinear loops too);
//   discrete-time loops are stepped by their recursion (engine "discrete").
// Engines keep their work memory between calls: a second call of the same size allocates nothing.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/road/signal.h"
#include "gaintune/sim/closed_loop.h"

namespace gaintune::sim {

enum class Engine { kAuto, kExact, kCvode };
const char* ToString(Engine e);
Engine EngineFromString(const std::string& s);  // throws std::invalid_argument

struct SimulationOptions {
  double horizon_s = 10;        // > 0; the grid is t_k = k output_step_s up to horizon_s
  double output_step_s = 1e-3;  // > 0, <= horizon_s
  Engine engine = Engine::kAuto;
  double rtol = 1e-10;          // CVODE relative tolerance, in (0, 1e-2]
  double atol = 1e-14;          // CVODE absolute tolerance per unit of input amplitude, > 0
  long max_steps = 500000;      // CVODE internal steps per call to CVode, > 0
  // Work bounds of one whole simulation (every piece, restart and saturation switch): reaching
  // one ends the run with a failed status whose work_bound_reached is set (never a hang).
  //   CVODE internal steps over the run: at most
  //     max_total_steps + max_steps_per_breakpoint x (input breakpoints within the horizon),
  //     because CVODE restarts at every breakpoint (order 1, a small first step). A smooth 10 s
  //     scenario needs a few thousand steps; the kubota ISO 8608 field road (30 s, a breakpoint
  //     per profile sample) about 1.3e6; 1e6 steps of a small loop take one to two seconds. The
  //     exact and discrete engines take one step per grid sample (bounded by the grid).
  //   max_wall_time_s: wall time of the run, every engine (checked every few hundred steps).
  long max_total_steps = 1000000;      // > 0
  long max_steps_per_breakpoint = 100;  // >= 0
  double max_wall_time_s = 60;         // > 0
  void Validate() const;        // throws "SimulationOptions::rtol = -1e-06 must be > 0"
};

// Samples on the grid: xi (internal states), Y (rows of LoopModel::C0), U (actuator forces),
// s and its derivative. Columns are time.
// A selective simulation (OutputSelection) fills t, Y with the selected rows only (Y row i is
// C0 row rows[i]) and U only when asked; xi, s and ds may then be empty.
struct Trajectory {
  Eigen::VectorXd t;
  Eigen::MatrixXd xi, Y, U;
  Eigen::VectorXd s, ds;
  Eigen::VectorXd s2, ds2;  // a loop's second input (LoopModel::two_inputs), else empty
  std::vector<int> rows;  // empty: Y holds every row of C0
  int num_samples() const { return static_cast<int>(t.size()); }
  // Row of Y that holds C0 row `row`, or -1 when it was not sampled.
  int RowIndex(int row) const;
};

// The outputs a caller needs (a tuning objective): only these are computed, which is what makes
// a candidate evaluation cheap (the exact engine then costs about Na multiply-adds per selected
// row and sample, Na = states + input-generator states, instead of N Na for the state).
struct OutputSelection {
  std::vector<int> rows;  // rows of LoopModel::C0, distinct, in the order Y stores them
  bool control = false;   // also U (always computed when the loop has an actuator limit)
  void Validate(const LoopModel& model) const;  // throws std::invalid_argument
};

struct SimulationStatus {
  bool ok = true;
  std::string engine;     // "exact", "cvode" or "discrete"
  std::string message;    // failure: what failed, e.g. "CVode returned -4 (CV_CONV_FAILURE)"
  double failed_at_s = 0; // failure: time reached
  int flag = 0;           // failure: the library's return flag
  long steps = 0;         // CVODE internal steps, or exact-engine propagation steps
  int saturation_switches = 0;  // CVODE restarts at an actuator-limit switch
  int element_switches = 0;     // ... at a force element's switch (lift-off, touch-down, stop)
  int spool_reversals = 0;      // ... where a hydraulic actuator's spool crosses its centre
  // Per LoopElement: the time it spent at a bound, between the located switches (exact engine:
  // 0, it runs only while no element reaches its bound); empty without elements.
  std::vector<double> element_clipped_time_s;
  // CVODE ran twice: the first run stepped over an element's excursion beyond its bound that
  // the output grid shows, the second bounded its steps by a quarter of the output step.
  bool rerun_for_switches = false;
  // Failure: the run stopped at its step bound (SimulationOptions::max_total_steps and
  // max_steps_per_breakpoint) or at max_wall_time_s: the loop's dynamics are too fast for the
  // engine over the horizon.
  bool work_bound_reached = false;
};

// The CVODE step bound of one run: max_total_steps + max_steps_per_breakpoint x the input's
// breakpoints within (0, horizon) (both inputs' of a loop with two).
long CvodeStepBound(const road::Signal& input, const SimulationOptions& options,
                    const road::Signal* second = nullptr);

// A lower estimate of the CVODE steps a linear continuous loop needs over the horizon, assuming
// every mode is excited: BDF must resolve every oscillation while it lasts, at no fewer than one
// step per radian (h w <= 1; at rtol 1e-10 it takes tens per radian). A mode s = -a + i w lasts
// min(horizon, ln(1 / rtol) / a) (until it decays below the tolerance); a sinusoidal input piece
// of frequency w costs w times its duration within the horizon (CVODE resolves the forcing even
// when the response is below its tolerance). Real modes (however stiff) add nothing: BDF steps
// over their transients. Measured: the A21 = -1e8 oscillator (w = 1e4, 10 s, estimate 1e5)
// takes about 1.45e6 steps at rtol 1e-10. Returns steps (may be inf).
double CvodeStepEstimate(const LoopModel& model, const road::Signal& input, const SimulationOptions& options);

// The output grid of every engine: t_k = min(k dt, horizon), k = 0..K-1 with
// K = OutputGridSize(horizon, dt) = ceil(horizon / dt - 1e-9) + 1 (a horizon within 1e-9 steps
// of a grid point ends there; otherwise the last step is short and ends at the horizon).
long OutputGridSize(double horizon_s, double dt);
void OutputGrid(double horizon_s, double dt, Eigen::VectorXd* t);

// Fills Y and U from xi, s and ds; shared by every engine so all produce the same rows
// (selection: only the selected rows, and U when asked or the loop saturates).
void FillOutputs(const LoopModel& model, Trajectory* traj, const OutputSelection* selection = nullptr);

// The exact engine's state over one input piece: w = [xi; p; c1] (p the piece's polynomial part
// as a ramp generator) and, for a sinusoidal part of angular frequency omega, [a sin; a cos]
// appended, so that w' = G w and w(t + h) = e^(G h) w(t). InputGeneratorStep writes G h (size
// AugmentedInputSize(N, sinusoid)); the exact engine and the Ipopt sensitivities both use it.
int AugmentedInputSize(int num_states, bool sinusoid);
void InputGeneratorStep(const Eigen::MatrixXd& Acl, const Eigen::VectorXd& bcl, double h, bool sinusoid, double omega,
                        Eigen::MatrixXd* M);

class ExactSimulator {
 public:
  // Linear continuous or discrete loops. A saturating continuous loop is simulated without its
  // limit: the caller (Simulate) checks U afterwards and switches to CVODE.
  SimulationStatus Simulate(const LoopModel& model, const road::Signal& input,
                            const SimulationOptions& options, Trajectory* traj,
                            const OutputSelection* selection = nullptr);
 private:
  // The selective path: only the selected rows, straight from stacked output rows.
  SimulationStatus SimulateRows(const LoopModel& model, const road::Signal& input,
                                const SimulationOptions& options, const OutputSelection& selection,
                                Trajectory* traj);
  struct Cache;
  std::shared_ptr<Cache> cache_;
};

// A loop with two inputs (LoopModel::two_inputs) takes its second input as `second`; its
// breakpoints are merged with the first's. A two-input loop without `second` (or `second`
// given to a one-input loop) is a failed status.
class CvodeSimulator {
 public:
  CvodeSimulator();
  ~CvodeSimulator();
  CvodeSimulator(const CvodeSimulator&) = delete;
  CvodeSimulator& operator=(const CvodeSimulator&) = delete;
  SimulationStatus Simulate(const LoopModel& model, const road::Signal& input,
                            const SimulationOptions& options, Trajectory* traj,
                            const OutputSelection* selection = nullptr, const road::Signal* second = nullptr);
 private:
  SimulationStatus Run(const LoopModel& model, const road::Signal& input, const road::Signal* second,
                       const SimulationOptions& options, Trajectory* traj, const OutputSelection* selection,
                       double max_step);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Engine choice: kExact and kCvode as asked (kExact on a loop whose limit is reached reports a
// failed status); kAuto runs the exact engine and falls back to CVODE when an actuator limit is
// reached. Discrete loops always use their recursion. A loop with two inputs or a hydraulic
// actuator runs on CVODE (kAuto or kCvode; kExact is a failed status), its second input `second`.
class Simulator {
 public:
  SimulationStatus Simulate(const LoopModel& model, const road::Signal& input,
                            const SimulationOptions& options, Trajectory* traj,
                            const OutputSelection* selection = nullptr, const road::Signal* second = nullptr);
  ExactSimulator& exact() { return exact_; }
  CvodeSimulator& cvode() { return cvode_; }
 private:
  ExactSimulator exact_;
  CvodeSimulator cvode_;
};

}  // namespace gaintune::sim
