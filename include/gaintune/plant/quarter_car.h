// Quarter-car suspension with an actuator between body and wheel (the paper's equations (1)-(2),
// as corrected in REFERENCE.md section 1):
//   M1 xs'' = b1 (xw' - xs') + k1 (xw - xs) + u
//   M2 xw'' = b1 (xs' - xw') + k1 (xs - xw) + b2 (r' - xw') + k2 (r - xw) - u
// States x = [xs, xs', y, y'] with y = xs - xw (the paper's coordinates); input u [N];
// disturbance r, the road height [m]. Positions are deviations from static equilibrium.
#pragma once

#include <cmath>

#include "gaintune/plant/state_space.h"

namespace gaintune::plant {

struct QuarterCarParams {
  double sprung_mass_kg = 0;                 // M1 > 0
  double unsprung_mass_kg = 0;               // M2 > 0
  double suspension_stiffness_N_per_m = 0;   // k1 > 0
  double suspension_damping_Ns_per_m = 0;    // b1 >= 0
  double tyre_stiffness_N_per_m = 0;         // k2 > 0
  double tyre_damping_Ns_per_m = 0;          // b2 >= 0
  double gravity_m_per_s2 = 9.80665;         // for the static tyre load (M1 + M2) g
  // Nonlinear elements (plant::ClipElement), off by default (the linear model):
  //   tyre_lift_off: the tyre force k2 (r - xw) + b2 (r' - xw') + (M1 + M2) g cannot go below
  //     zero (the wheel leaves the ground; a point contact that does not pull);
  //   bump stop: beyond the free travel -bump_stop_compression_m <= y <= bump_stop_extension_m
  //     (y = xs - xw) a stop of stiffness bump_stop_stiffness_N_per_m acts between body and
  //     wheel (a linear spring, no damping; on when the stiffness is > 0).
  bool tyre_lift_off = false;
  double bump_stop_compression_m = INFINITY;   // > 0 (inf: no stop on that side)
  double bump_stop_extension_m = INFINITY;     // > 0
  double bump_stop_stiffness_N_per_m = 0;      // >= 0; 0: no bump stop
  // A suspended seat with its driver on the body (plant/seat.h), on top of M1: the static tyre
  // load is then (M1 + M2 + m_s + m_d) g, and StateSpace::seat says how the loop couples it.
  std::optional<SeatParams> seat;

  // Throws std::invalid_argument "QuarterCarParams::sprung_mass_kg = -700 must be > 0".
  void Validate() const;
};

// Outputs: suspension_deflection [m] (y), suspension_velocity [m/s], body_displacement [m],
// body_velocity [m/s], body_acceleration [m/s^2], wheel_displacement [m],
// tyre_deflection [m] (xw - r), dynamic_tyre_force [N] (k2 (r - xw) + b2 (r' - xw')),
// control_force [N] (u). With tyre_lift_off the dynamic_tyre_force row is the contact force
// minus the static load (>= -static load); with a bump stop body_acceleration includes the
// stop's force. The elements are StateSpace::elements "tyre_contact" and "bump_stop".
StateSpace QuarterCarModel(const QuarterCarParams& params);

SuspensionRoles QuarterCarRoles(const QuarterCarParams& params, const StateSpace& model);

}  // namespace gaintune::plant
