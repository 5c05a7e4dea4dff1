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
// The rows of Y are the plant outputs, then the gain coordinates z, then the linear values of
// the plant's force elements (LoopElement), then (optionally) the ISO 2631 Wk-weighted body
// acceleration.
#pragma once

#include <cmath>
#include <complex>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/plant/state_space.h"

namespace gaintune::sim {

// Actuator dynamics (continuous plants): actuator i with time constant tau_i > 0 is a first-order
// lag between the limited command and the force on the plant,
//   F_i' = g((sat(u_i) - F_i) / tau_i),   g = clip to [-max_rate_i, max_rate_i] (none: identity),
// with F_i a loop state after the integrators (not fed back: K acts on z only). The plant's
// input u_i is then F_i; the limit max_force applies to the command. A rate limit needs a lag.
//
// Electro-hydraulic actuators instead (every actuator one, the same parameters): the model of
// Alleyne and Hedrick as in Lin and Kanellakopoulos (IEEE Control Systems 17(3), 1997), with a
// proportional force loop and a velocity feed-forward on its spool:
//   F = A PL,   PL' = -beta PL - alpha A v + gamma xv sgn(D) sqrt(|D|),   D = pS - sgn(xv) PL,
//   xv' = (kf (sat(u) - F) + kv v - xv) / tau,
// v the actuator's relative velocity (body minus wheel: the plant output velocity_outputs[i]),
// PL the load pressure, xv the spool position. kv = alpha A / (gamma sqrt(pS)) cancels the
// pressure the piston's own motion builds at small pressure (0: no feed-forward). PL and xv are
// loop states after the integrators; the loop's linear part holds the pressure term linearised
// at the spool's centre (gamma sqrt(pS) xv), and CVODE adds the rest.
struct HydraulicActuator {
  double piston_area_m2 = 0;          // A > 0
  double supply_pressure_Pa = 0;      // pS > 0
  double alpha_Pa_per_m3 = 0;         // alpha > 0 (4 bulk modulus / total volume)
  double beta_per_s = 0;              // beta >= 0 (leakage)
  double gamma = 0;                   // gamma > 0, the valve's flow gain [Pa / (s m sqrt(Pa))]
  double spool_time_constant_s = 0;   // tau > 0
  double force_gain_m_per_N = 0;      // kf > 0
  double velocity_gain_s = 0;         // kv >= 0 [m of spool per m/s of the piston]
  // alpha A / (gamma sqrt(pS)), the default velocity_gain_s.
  double FeedForwardGain() const;
  void Validate() const;  // throws std::invalid_argument "HydraulicActuator::gamma = -1 must be > 0"
};

struct ControllerStructure {
  std::vector<int> integral_outputs;  // plant output indices integrated into q (sign +y)
  Eigen::VectorXd max_force;          // m entries (> 0), or empty: no actuator limit
  Eigen::VectorXd actuator_time_constant_s;  // m entries (>= 0; 0: ideal), or empty: ideal
  Eigen::VectorXd max_force_rate_N_per_s;    // m entries (> 0, inf: none), or empty: none
  std::optional<HydraulicActuator> hydraulic;  // every actuator hydraulic (no lag, no rate limit)
  std::vector<int> velocity_outputs;           // with hydraulic: per actuator, its relative velocity output
  bool has_actuator_dynamics() const {
    return hydraulic.has_value() ||
           (actuator_time_constant_s.size() > 0 && (actuator_time_constant_s.array() > 0).any());
  }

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

// A plant's force element (plant::ClipElement) on the loop's state xi: its linear value
//   v = c xi + eu u + d s + d1 s'   (u the limited actuator forces),
// clipped to g(v) = min(max(v, lo), hi), corrects the loop by
//   xi' += Bw.col(j) (g(v) - v),   Y += Dw.col(j) (g(v) - v).
// Row `row` of Y is v itself (its name "element:<name>"). While every v is within its bounds the
// loop is its linear model. A road jump (an ideal step) keeps the linear model's state jump
// through the tyre damper whatever the elements' modes.
struct LoopElement {
  plant::ElementKind kind = plant::ElementKind::kTyreContact;
  std::string name;
  Eigen::RowVectorXd c, eu;
  double d = 0, d1 = 0;
  double d_2 = 0, d1_2 = 0;  // on the loop's second input s2 (LoopModel::two_inputs), as d, d1 on s
  double lo = -INFINITY, hi = INFINITY;
  int row = -1;
};

// A hydraulic actuator in the loop (ControllerStructure::hydraulic): the states of its load
// pressure and spool; the loop's right-hand side adds
//   xi'[pressure] += gamma (xv sgn(D) sqrt(|D|) - sqrt(pS) xv),   D = pS - sgn(xv) PL,
// to its linear part (which holds gamma sqrt(pS) xv).
struct LoopHydraulic {
  int actuator = 0;
  int pressure_state = -1, spool_state = -1;
  double gamma = 0, supply_pressure_Pa = 0;
  // The correction above and its partial derivatives (d/dxv, d/dPL).
  double Correction(double xv, double PL) const;
  void CorrectionGradient(double xv, double PL, double* d_xv, double* d_PL) const;
};

struct LoopModel {
  Eigen::MatrixXd A0, Bu, Cu, C0, Du;
  Eigen::VectorXd b0, du, d0, d1;
  Eigen::VectorXd umax;           // empty: no actuator limit
  std::vector<LoopElement> elements;  // empty: no force elements
  std::vector<LoopHydraulic> hydraulics;  // empty: no hydraulic actuator
  Eigen::MatrixXd Bw, Dw;         // N x elements, rows x elements
  bool discrete = false;
  double sample_time_s = 0;
  int num_plant_outputs = 0;      // rows of Y that are plant outputs
  int num_coordinates = 0;        // rows of Y after them that are the gain coordinates z
  int weighted_acceleration_row = -1;  // row of Y holding the Wk-weighted acceleration, or -1
  int seat_acceleration_row = -1;           // row of Y holding the seat-pan acceleration (BuildLoop), or -1
  int seat_weighted_acceleration_row = -1;  // its Wk-weighted row, or -1
  std::vector<std::string> row_names;  // names of the rows of Y
  // A second input s2 (a half car's rear road: the scenario's input delayed), on which the loop
  // is as linear as on s: xi' += b0_2 s2, u += du_2 s2, Y += d0_2 s2 + d1_2 s2' (and each
  // element's v += d_2 s2 + d1_2 s2'). Empty: one input. Only CVODE runs a loop with two inputs
  // (AddSecondInput); a linear loop's two responses can be added instead.
  Eigen::VectorXd b0_2, du_2, d0_2, d1_2;

  bool two_inputs() const { return b0_2.size() > 0; }
  int num_states() const { return static_cast<int>(A0.rows()); }
  int num_inputs() const { return static_cast<int>(Bu.cols()); }
  int num_rows() const { return static_cast<int>(C0.rows()); }
  bool saturates() const { return umax.size() > 0; }
  bool has_elements() const { return !elements.empty(); }
  bool has_hydraulics() const { return !hydraulics.empty(); }
  bool nonlinear() const { return saturates() || has_elements() || has_hydraulics(); }
  // Index of the element of that kind, or -1.
  int ElementIndex(plant::ElementKind kind) const;
  // The linear (unsaturated) loop: xi' = Acl xi + bcl s, Y = Ccl xi + dcl s + d1 s'.
  void Linear(Eigen::MatrixXd* Acl, Eigen::VectorXd* bcl, Eigen::MatrixXd* Ccl,
              Eigen::VectorXd* dcl) const;
};

// Builds the loop for one channel. Integral states whose gain column is zero are left out: they
// would not change anything but add a pole at 0 (the passive design K = 0 is the plant). The
// state is [plant; active integrators; actuator forces of the lagged actuators (or the pressure
// and spool of each hydraulic actuator); seat]; a rate
// limit is a LoopElement of kind kActuatorRate named "actuator_rate:<input>" (v = (sat(u) - F) /
// tau). A plant with a seat (plant::StateSpace::seat) gets its 4 states, coupled both ways, and
// the row "seat_acceleration" last (seat_acceleration_row); K does not act on the seat.
// Throws std::invalid_argument when K has the wrong size or is not finite.
LoopModel BuildLoop(const plant::StateSpace& plant, const ControllerStructure& structure,
                    const Eigen::MatrixXd& K, const InputChannel& channel);

// Makes `other`'s input the second input of *loop: `other` is the loop of the same plant,
// structure and K (and the same output filters) built on the second channel, so that both have
// the same A0, Bu, Cu, C0, Du and elements and differ only in their input columns (the state
// xi = x - E1_1 s - E1_2 s2 takes both road steps through the tyre dampers). Throws
// std::invalid_argument when the two loops do not have the same size.
void AddSecondInput(LoopModel* loop, const LoopModel& other);

// Appends a SISO filter (A, B, C, no feed-through) driven by row `row` of Y as a new last row
// named `name` and returns its index (the ISO 2631 Wk weighting of body acceleration, the seat
// driven by the body's acceleration). Filters can be chained: `row` may be an earlier filter's.
int AppendOutputFilter(LoopModel* loop, int row, const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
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
