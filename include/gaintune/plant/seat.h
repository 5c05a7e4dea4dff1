#pragma once
// A suspended seat with a seated driver on a vehicle body, for ISO 2631-1 comfort at the seat.
//
// The seat rides on the body (the floor, vertical motion x_b) and pushes back on it:
//   m_s z_s'' = -k_s (z_s - x_b) - c_s (z_s' - x_b') + k_d (z_d - z_s) + c_d (z_d' - z_s')
//   m_d z_d'' = -k_d (z_d - z_s) - c_d (z_d' - z_s')
//   the body feels F_seat = k_s (z_s - x_b) + c_s (z_s' - x_b') on top of its own forces.
// with the driver a one-mass model on the cushion: k_d = m_d (2 pi f_d)^2, c_d = 2 zeta_d m_d 2 pi f_d
// (Fairley and Griffin 1989: f_d = 5 Hz, zeta_d = 0.475; REFERENCE.md section 9). The seat
// acceleration z_s'' is that of the seat pan, where ISO 2631-1 measures a_w.
#include <vector>

#include <Eigen/Dense>

namespace gaintune::plant {

struct SeatParams {
  double seat_mass_kg = 0;                  // m_s > 0: the suspended seat top
  double seat_stiffness_N_per_m = 0;        // k_s > 0
  double seat_damping_Ns_per_m = 0;         // c_s >= 0
  double driver_mass_kg = 0;                // m_d > 0
  double driver_natural_frequency_Hz = 5;   // f_d > 0
  double driver_damping_ratio = 0.475;      // zeta_d >= 0

  // Throws std::invalid_argument "SeatParams::seat_mass_kg = -1 must be > 0".
  void Validate() const;
};

// The seat as a filter driven by the floor acceleration a = x_b'': state w = [p, p', r, r'] with
// p = z_s - x_b and r = z_d - x_b (relative to the floor, so the filter needs a only:
// p'' = z_s'' - a), output the seat-pan acceleration z_s'' = C w (no feed-through). The driver's
// acceleration z_d'' = C_driver w. Transmissibility z_s''/a is 1 at DC.
struct SeatFilter {
  Eigen::Matrix4d A;
  Eigen::Vector4d B;
  Eigen::RowVector4d C;         // seat-pan acceleration [m/s^2]
  Eigen::RowVector4d C_driver;  // driver acceleration [m/s^2]
};
SeatFilter SeatModel(const SeatParams& params);

// How a seat sits on a plant (plant::StateSpace::seat): the closed loop (sim::BuildLoop) appends
// its 4 states w after the controller's, adds F_seat = k_s p + c_s p' (w = [p, p', r, r']) to the body through
// body_force, and drives the seat by the body acceleration (output row body_acceleration, which
// gains F_seat / body_mass_kg). The seat's states are not gain coordinates: K does not see them.
struct SeatAttachment {
  SeatParams params;
  Eigen::VectorXd body_force;            // n: x' per newton on the body
  int body_acceleration = -1;            // output row of the body (floor) acceleration [m/s^2]
  double body_mass_kg = 0;               // the mass that F_seat accelerates
  // Other output rows that F_seat moves directly (y per newton; empty or 0: none): a half car's
  // heave and pitch accelerations when the seat is off the centre of gravity.
  Eigen::VectorXd output_force;
};

}  // namespace gaintune::plant
