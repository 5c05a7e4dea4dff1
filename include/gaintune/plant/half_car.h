// Half car (pitch plane): a rigid body on a front and a rear axle, an actuator at each axle
// between body and wheel, and the road under each tyre.
//   body:   M z'' = F_f + F_r,   I theta'' = a F_f - b F_r
//   wheels: m_i zw_i'' = -F_i + kt_i (r_i - zw_i) + ct_i (r_i' - zw_i'),   i = f, r
//   F_i = k_i (zw_i - zb_i) + c_i (zw_i' - zb_i') + u_i,   zb_f = z + a theta,  zb_r = z - b theta
// z is the heave of the body's centre of gravity (up), theta its pitch (nose up), a and b the
// horizontal distances from the centre of gravity to the front and rear axles. Positions are
// deviations from static equilibrium. States (the gain coordinates, as the quarter car's):
//   x = [z, z', theta, theta', y_f, y_f', y_r, y_r'],  y_i = zb_i - zw_i (suspension deflection).
// Inputs u = [front_control_force, rear_control_force] [N]; disturbances [front_road, rear_road]
// [m]. On a road the rear tyre meets what the front met (a + b) / v later (v the travel speed):
// a scenario on the channel "road" drives front_road with its input s(t) and rear_road with
// s(t - (a + b) / v) (Scenario::delayed).
#pragma once

#include <optional>

#include "gaintune/plant/seat.h"
#include "gaintune/plant/state_space.h"

namespace gaintune::plant {

struct AxleParams {
  double unsprung_mass_kg = 0;                // m_i > 0 (both wheels of the axle in this plane)
  double suspension_stiffness_N_per_m = 0;    // k_i > 0
  double suspension_damping_Ns_per_m = 0;     // c_i >= 0
  double tyre_stiffness_N_per_m = 0;          // kt_i > 0
  double tyre_damping_Ns_per_m = 0;           // ct_i >= 0
  // A bump stop beyond the axle's free travel -bump_stop_compression_m <= y_i <=
  // bump_stop_extension_m: a linear spring of bump_stop_stiffness_N_per_m between body and wheel,
  // as the quarter car's (plant/quarter_car.h); on when the stiffness is > 0.
  double bump_stop_compression_m = INFINITY;  // > 0 (inf: no stop on that side)
  double bump_stop_extension_m = INFINITY;    // > 0
  double bump_stop_stiffness_N_per_m = 0;     // >= 0
};

struct HalfCarParams {
  double body_mass_kg = 0;                 // M > 0
  double pitch_inertia_kg_m2 = 0;          // I > 0, about the centre of gravity
  double front_axle_to_cg_m = 0;           // a > 0
  double rear_axle_to_cg_m = 0;            // b > 0
  AxleParams front, rear;
  double travel_speed_m_per_s = 0;         // v >= 0: the wheelbase delay (a + b) / v; 0: none given
  double gravity_m_per_s2 = 9.80665;       // for the static tyre loads
  // Each tyre cannot pull its wheel down: its force kt_i (r_i - zw_i) + ct_i (r_i' - zw_i') +
  // static load_i is clipped at zero (plant::ClipElement "front_tyre_contact",
  // "rear_tyre_contact"), as the quarter car's tyre_lift_off.
  bool tyre_lift_off = false;
  // A suspended seat with its driver (plant/seat.h) on the body at seat_position_m ahead of the
  // centre of gravity (negative: behind it), on top of body_mass_kg: it rides on the floor's
  // vertical acceleration z'' + x_s theta'' and pushes back on heave and pitch.
  std::optional<SeatParams> seat;
  double seat_position_m = 0;
  // Throws std::invalid_argument "HalfCarParams::front.unsprung_mass_kg = -1 must be > 0".
  void Validate() const;
  double wheelbase_m() const { return front_axle_to_cg_m + rear_axle_to_cg_m; }
  // Static loads on the tyres: M g b / (a + b) + m_f g and M g a / (a + b) + m_r g.
  double front_static_load_N() const;
  double rear_static_load_N() const;
};

// Outputs: front_suspension_deflection, rear_suspension_deflection [m] (y_f, y_r),
// front_suspension_velocity, rear_suspension_velocity [m/s], body_displacement [m] (z),
// body_velocity [m/s], body_acceleration [m/s^2] (z'', at the centre of gravity), pitch_angle
// [rad], pitch_rate [rad/s], pitch_acceleration [rad/s^2], front_wheel_displacement,
// rear_wheel_displacement [m], front_tyre_deflection, rear_tyre_deflection [m] (zw - r),
// front_dynamic_tyre_force, rear_dynamic_tyre_force [N] (kt (r - zw) + ct (r' - zw')),
// front_control_force, rear_control_force [N]; with a seat also seat_floor_acceleration [m/s^2]
// (z'' + x_s theta'', what the seat rides on), and StateSpace::seat attaches it there.
// Elements (StateSpace::elements, in this order, those that are on): front_tyre_contact,
// rear_tyre_contact (v the axle's dynamic tyre force, lo = - its static load), front_bump_stop,
// rear_bump_stop (v the axle's suspension deflection, a body-wheel force at the axle as its
// actuator's, which moves heave, pitch, the wheel and the body and seat-floor accelerations).
StateSpace HalfCarModel(const HalfCarParams& params);
// body_acceleration, the front axle as the first axle and the rear as the second, with their
// static loads.
SuspensionRoles HalfCarRoles(const HalfCarParams& params, const StateSpace& model);

}  // namespace gaintune::plant
