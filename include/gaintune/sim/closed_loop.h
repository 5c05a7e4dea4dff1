// The closed loop of a plant under full-state feedback with optional integral action:
//   z = [x; q],  q' = y_I (the integrated plant outputs; q[k+1] = q[k] + Ts y_I[k] in discrete
//   time),  u = sat(-K z + u_ext),  |u_i| <= max_force_i when a limit is given.
// x are the plant's own state coordinates (for the quarter car [xs, xs', y, y']); K is m x (n+ni).
//
// For one scenario the loop sees one scalar input s(t) on one channel (a disturbance such as the
// road, or an actuator force added to u). Internally the state is xi = [x - E1 w; q], which turns
// a road step through a tyre damper into the exact state jump of x at the step:
//   xi' = A0 xi + Bu u + b0 s,   u = sat(Cu xi + du s),
//   Y   = C0 xi + Du u + d0 s + d1 s'      (the impulse of s' at a jump is not sampled)
// The rows of Y are the plant outputs, then the gain coordinates z, then (optionally) the
// ISO 2631 Wk-weighted body acceleration.
#pragma once

#include <complex>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/plant/state_space.h"

namespace gaintune::sim {

struct ControllerStructure {
  std::vector<int> integral_outputs;  // plant output indices integrated into q (sign +y)
  Eigen::VectorXd max_force;          // m entries (> 0), or empty: no actuator limit

  int num_integrators() const { return static_cast<int>(integral_outputs.size()); }
  // Names and units of the gain coordinates z: the plant's states then "integral_<output>".
  std::vector<std::string> CoordinateNames(const plant::StateSpace& plant) const;
  std::vector<std::string> CoordinateUnits(const plant::StateSpace& plant) const;
};

enum class ChannelKind { kDisturbance, kActuator };
struct InputChannel {
  ChannelKind kind = ChannelKind::kDisturbance;
  int index = 0;  // disturbance or actuator index
};

struct LoopModel {
  Eigen::MatrixXd A0, Bu, Cu, C0, Du;
  Eigen::VectorXd b0, du, d0, d1;
  Eigen::VectorXd umax;           // empty: linear loop
  bool discrete = false;
  double sample_time_s = 0;
  int num_plant_outputs = 0;      // rows of Y that are plant outputs
  int num_coordinates = 0;        // rows of Y after them that are the gain coordinates z
  int weighted_acceleration_row = -1;  // row of Y holding the Wk-weighted acceleration, or -1
  std::vector<std::string> row_names;  // names of the rows of Y

  int num_states() const { return static_cast<int>(A0.rows()); }
  int num_inputs() const { return static_cast<int>(Bu.cols()); }
  int num_rows() const { return static_cast<int>(C0.rows()); }
  bool saturates() const { return umax.size() > 0; }
  // The linear (unsaturated) loop: xi' = Acl xi + bcl s, Y = Ccl xi + dcl s + d1 s'.
  void Linear(Eigen::MatrixXd* Acl, Eigen::VectorXd* bcl, Eigen::MatrixXd* Ccl,
              Eigen::VectorXd* dcl) const;
};

// Builds the loop for one channel. Integral states whose gain column is zero are left out: they
// would not change anything but add a pole at 0 (the passive design K = 0 is the plant).
// Throws std::invalid_argument when K has the wrong size or is not finite.
LoopModel BuildLoop(const plant::StateSpace& plant, const ControllerStructure& structure,
                    const Eigen::MatrixXd& K, const InputChannel& channel);

// Appends a SISO filter (A, B, C, no feed-through) driven by row `row` of Y as a new last row
// named `name` (used for the ISO 2631 Wk weighting of body acceleration).
void AppendOutputFilter(LoopModel* loop, int row, const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                        const Eigen::MatrixXd& C, const std::string& name);

// Asymptotic stability with a margin, one rule for every caller (the problem loader's
// stabilisability test uses the same 1e-12): a continuous pole s is stable when
//   Re(s) < -kStabilityMargin max(1, |s|),
// a discrete pole z when |z| < 1 - kStabilityMargin. A pole on the imaginary axis (or the unit
// circle) to within rounding, e.g. an undamped oscillator whose eigenvalues come out as
// -1e-17 +/- 2i, is not stable: its response never settles and it has no final value.
constexpr double kStabilityMargin = 1e-12;
bool StablePole(std::complex<double> pole, bool discrete);

// Poles of the linear closed loop A - B K on z (discrete: eigenvalues of the update matrix);
// integrators with a zero gain column are left out, as in BuildLoop.
struct PoleReport {
  std::vector<std::complex<double>> poles;
  std::vector<double> damping_ratios;          // -Re(s)/|s|; discrete poles via s = ln(z)/Ts
  std::vector<double> natural_frequencies_rad_s;
  double spectral_abscissa = 0;                // max Re(s) (continuous) / of ln(z)/Ts (discrete)
  double spectral_radius = 0;                  // discrete: max |z|
  bool stable = false;                         // every pole StablePole (with the margin above)
};
PoleReport ClosedLoopPoles(const plant::StateSpace& plant, const ControllerStructure& structure,
                           const Eigen::MatrixXd& K);

// The open loop on the gain coordinates z = [x; q] (every integrator kept):
//   continuous z' = A z + B u with A = [A_p 0; C_I 0], B = [B_p; D_I];
//   discrete   z[k+1] = A z + B u with A = [A_p 0; Ts C_I I], B = [B_p; Ts D_I].
void AugmentedPlant(const plant::StateSpace& plant, const ControllerStructure& structure,
                    Eigen::MatrixXd* A, Eigen::MatrixXd* B);

// The closed-loop state matrix on the coordinates z (inactive integrators left out).
Eigen::MatrixXd ClosedLoopMatrix(const plant::StateSpace& plant, const ControllerStructure& structure,
                                 const Eigen::MatrixXd& K);

}  // namespace gaintune::sim
