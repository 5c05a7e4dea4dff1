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
  long max_steps = 500000;      // CVODE internal steps per call, > 0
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
  int saturation_switches = 0;
};

// Fills Y and U from xi, s and ds; shared by every engine so all produce the same rows
// (selection: only the selected rows, and U when asked or the loop saturates).
void FillOutputs(const LoopModel& model, Trajectory* traj, const OutputSelection* selection = nullptr);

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

class CvodeSimulator {
 public:
  CvodeSimulator();
  ~CvodeSimulator();
  CvodeSimulator(const CvodeSimulator&) = delete;
  CvodeSimulator& operator=(const CvodeSimulator&) = delete;
  SimulationStatus Simulate(const LoopModel& model, const road::Signal& input,
                            const SimulationOptions& options, Trajectory* traj,
                            const OutputSelection* selection = nullptr);
 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Engine choice: kExact and kCvode as asked (kExact on a loop whose limit is reached reports a
// failed status); kAuto runs the exact engine and falls back to CVODE when an actuator limit is
// reached. Discrete loops always use their recursion.
class Simulator {
 public:
  SimulationStatus Simulate(const LoopModel& model, const road::Signal& input,
                            const SimulationOptions& options, Trajectory* traj,
                            const OutputSelection* selection = nullptr);
  ExactSimulator& exact() { return exact_; }
  CvodeSimulator& cvode() { return cvode_; }
 private:
  ExactSimulator exact_;
  CvodeSimulator cvode_;
};

}  // namespace gaintune::sim
