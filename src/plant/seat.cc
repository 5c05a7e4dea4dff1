#include "gaintune/plant/seat.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace gaintune::plant {
namespace {
void Require(bool ok, const char* field, double value, const char* rule) {
  if (ok) return;
  std::ostringstream os;
  os << "SeatParams::" << field << " = " << value << " must be " << rule;
  throw std::invalid_argument(os.str());
}
}  // namespace

void SeatParams::Validate() const {
  Require(std::isfinite(seat_mass_kg) && seat_mass_kg > 0, "seat_mass_kg", seat_mass_kg, "> 0");
  Require(std::isfinite(seat_stiffness_N_per_m) && seat_stiffness_N_per_m > 0, "seat_stiffness_N_per_m",
          seat_stiffness_N_per_m, "> 0");
  Require(std::isfinite(seat_damping_Ns_per_m) && seat_damping_Ns_per_m >= 0, "seat_damping_Ns_per_m",
          seat_damping_Ns_per_m, ">= 0");
  Require(std::isfinite(driver_mass_kg) && driver_mass_kg > 0, "driver_mass_kg", driver_mass_kg, "> 0");
  Require(std::isfinite(driver_natural_frequency_Hz) && driver_natural_frequency_Hz > 0,
          "driver_natural_frequency_Hz", driver_natural_frequency_Hz, "> 0");
  Require(std::isfinite(driver_damping_ratio) && driver_damping_ratio >= 0, "driver_damping_ratio",
          driver_damping_ratio, ">= 0");
}

SeatFilter SeatModel(const SeatParams& p) {
  p.Validate();
  const double ms = p.seat_mass_kg, ks = p.seat_stiffness_N_per_m, cs = p.seat_damping_Ns_per_m;
  const double md = p.driver_mass_kg, wd = 2 * M_PI * p.driver_natural_frequency_Hz;
  const double kd = md * wd * wd, cd = 2 * p.driver_damping_ratio * md * wd;
  // Absolute accelerations in the relative coordinates w = [p, p', r, r']:
  //   z_s'' = (-ks p - cs p' + kd (r - p) + cd (r' - p')) / ms,  z_d'' = (-kd (r - p) - cd (r' - p')) / md,
  // and p'' = z_s'' - a, r'' = z_d'' - a.
  SeatFilter f;
  f.C << -(ks + kd) / ms, -(cs + cd) / ms, kd / ms, cd / ms;
  f.C_driver << kd / md, cd / md, -kd / md, -cd / md;
  f.A << 0, 1, 0, 0,
         f.C,
         0, 0, 0, 1,
         f.C_driver;
  f.B << 0, -1, 0, -1;
  return f;
}

}  // namespace gaintune::plant
