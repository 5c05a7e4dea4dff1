// Linear plant models: x' = A x + B u + E w + E1 w',  y = C x + D u + F w + F1 w'.
//
// x: n states, u: m actuator inputs, w: p disturbance inputs (road height), y: q outputs.
// E1 and F1 carry the derivative of a disturbance (a road step through a tyre damper makes w' an
// impulse); they are zero for a plain state-space plant. With sample_time_s set, A and B are the
// discrete-time matrices x[k+1] = A x[k] + B u[k] + E w[k] (E1, F1 must then be zero).
#pragma once

#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/plant/seat.h"

namespace gaintune::plant {

// A piecewise-linear force element of a plant (tyre lift-off, a bump stop): the linear model
// holds the force as if the element were linear, and the element corrects it by
//   x' += b (g(v) - v),   y += f (g(v) - v),   g(v) = min(max(v, lo), hi),
// where v is the plant output row `output` (its linear value, u the limited actuator force). So a
// plant whose elements are all within [lo, hi] is exactly its linear model.
//   tyre lift-off: v = dynamic tyre force, lo = -static load, hi = inf, b and f the force's own
//                  columns (the tyre cannot pull the wheel down);
//   bump stop:     v = suspension deflection, [lo, hi] = the free travel, b and f the columns of
//                  a body-wheel force times the stop stiffness (k_stop (g(v) - v) pushes back).
// kActuatorRate is the loop's own element (sim::BuildLoop): an actuator's force rate limit.
enum class ElementKind { kTyreContact, kBumpStop, kActuatorRate };
struct ClipElement {
  ElementKind kind = ElementKind::kTyreContact;
  std::string name;          // e.g. "tyre_contact", "bump_stop"
  int output = -1;           // the row v of y
  Eigen::VectorXd b;         // n: effect on x' per unit of g(v) - v
  Eigen::VectorXd f;         // q: effect on y per unit of g(v) - v
  double lo = -INFINITY, hi = INFINITY;  // lo < hi, at least one finite
};

struct StateSpace {
  Eigen::MatrixXd A;   // n x n
  Eigen::MatrixXd B;   // n x m
  Eigen::MatrixXd E;   // n x p
  Eigen::MatrixXd E1;  // n x p, derivative of the disturbance
  Eigen::MatrixXd C;   // q x n
  Eigen::MatrixXd D;   // q x m
  Eigen::MatrixXd F;   // q x p
  Eigen::MatrixXd F1;  // q x p, derivative of the disturbance
  std::vector<std::string> state_names;        // n
  std::vector<std::string> state_units;        // n ("" when unknown)
  std::vector<std::string> input_names;        // m
  std::vector<std::string> disturbance_names;  // p
  std::vector<std::string> output_names;       // q
  std::vector<std::string> output_units;       // q
  std::optional<double> sample_time_s;         // present: discrete time
  std::vector<ClipElement> elements;           // empty: the plant is linear (continuous only)
  std::optional<SeatAttachment> seat;          // a seat and driver on the body (continuous only)

  int num_states() const { return static_cast<int>(A.rows()); }
  int num_inputs() const { return static_cast<int>(B.cols()); }
  int num_disturbances() const { return static_cast<int>(E.cols()); }
  int num_outputs() const { return static_cast<int>(C.rows()); }
  bool is_discrete() const { return sample_time_s.has_value(); }

  // Index of a named output / state / input / disturbance, or -1.
  int OutputIndex(const std::string& name) const;
  int StateIndex(const std::string& name) const;
  int InputIndex(const std::string& name) const;
  int DisturbanceIndex(const std::string& name) const;

  // Fills empty optional matrices with zeros of the right size and default names
  // (x1.., u1.., w1.., y1..). Throws std::invalid_argument naming the matrix and the rule when
  // dimensions disagree, a number is not finite, a name repeats or the sample time is not > 0.
  void Complete();
};

// Roles that suspension metrics look for in a plant (output indices, -1 when absent).
struct SuspensionRoles {
  int body_acceleration = -1;      // m/s^2, for RMS and ISO 2631 comfort
  int suspension_deflection = -1;  // m, for suspension travel
  int dynamic_tyre_force = -1;     // N, for tyre load
  double static_tyre_load_N = 0;   // N, > 0 when known: dynamic load is reported over it
  // A second axle (the half car's rear; -1 and 0: none). The summaries (suspension travel, tyre
  // load, lift-off) are then the worst of the two axles.
  int rear_suspension_deflection = -1;
  int rear_dynamic_tyre_force = -1;
  double rear_static_tyre_load_N = 0;
  // The force elements of each axle: indices into StateSpace::elements (which sim::BuildLoop
  // keeps as the first loop elements, in order), -1 when the plant has none.
  int tyre_contact_element = -1, bump_stop_element = -1;
  int rear_tyre_contact_element = -1, rear_bump_stop_element = -1;
};

}  // namespace gaintune::plant
