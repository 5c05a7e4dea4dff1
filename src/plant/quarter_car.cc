#include "gaintune/plant/quarter_car.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace gaintune::plant {
namespace {
void Require(bool ok, const char* field, double value, const char* rule) {
  if (ok) return;
  std::ostringstream os;
  os << "QuarterCarParams::" << field << " = " << value << " must be " << rule;
  throw std::invalid_argument(os.str());
}
}  // namespace

void QuarterCarParams::Validate() const {
  Require(std::isfinite(sprung_mass_kg) && sprung_mass_kg > 0, "sprung_mass_kg", sprung_mass_kg, "> 0");
  Require(std::isfinite(unsprung_mass_kg) && unsprung_mass_kg > 0, "unsprung_mass_kg", unsprung_mass_kg, "> 0");
  Require(std::isfinite(suspension_stiffness_N_per_m) && suspension_stiffness_N_per_m > 0,
          "suspension_stiffness_N_per_m", suspension_stiffness_N_per_m, "> 0");
  Require(std::isfinite(suspension_damping_Ns_per_m) && suspension_damping_Ns_per_m >= 0,
          "suspension_damping_Ns_per_m", suspension_damping_Ns_per_m, ">= 0");
  Require(std::isfinite(tyre_stiffness_N_per_m) && tyre_stiffness_N_per_m > 0,
          "tyre_stiffness_N_per_m", tyre_stiffness_N_per_m, "> 0");
  Require(std::isfinite(tyre_damping_Ns_per_m) && tyre_damping_Ns_per_m >= 0,
          "tyre_damping_Ns_per_m", tyre_damping_Ns_per_m, ">= 0");
  Require(std::isfinite(gravity_m_per_s2) && gravity_m_per_s2 > 0, "gravity_m_per_s2", gravity_m_per_s2, "> 0");
  Require(std::isfinite(bump_stop_stiffness_N_per_m) && bump_stop_stiffness_N_per_m >= 0,
          "bump_stop_stiffness_N_per_m", bump_stop_stiffness_N_per_m, ">= 0");
  Require(bump_stop_compression_m > 0, "bump_stop_compression_m", bump_stop_compression_m, "> 0");
  Require(bump_stop_extension_m > 0, "bump_stop_extension_m", bump_stop_extension_m, "> 0");
  Require(bump_stop_stiffness_N_per_m == 0 || std::isfinite(bump_stop_compression_m) || std::isfinite(bump_stop_extension_m),
          "bump_stop_stiffness_N_per_m", bump_stop_stiffness_N_per_m, "0 unless a finite bump-stop travel is given");
  if (seat) seat->Validate();
}

namespace {
double CarriedMass(const QuarterCarParams& p) {
  return p.sprung_mass_kg + p.unsprung_mass_kg + (p.seat ? p.seat->seat_mass_kg + p.seat->driver_mass_kg : 0.0);
}
}  // namespace

StateSpace QuarterCarModel(const QuarterCarParams& p) {
  p.Validate();
  const double M1 = p.sprung_mass_kg, M2 = p.unsprung_mass_kg;
  const double k1 = p.suspension_stiffness_N_per_m, b1 = p.suspension_damping_Ns_per_m;
  const double k2 = p.tyre_stiffness_N_per_m, b2 = p.tyre_damping_Ns_per_m;
  // Physical coordinates q = [xs, xs', xw, xw'] first, then the similarity x = T q with
  // x = [xs, xs', xs - xw, xs' - xw'], so nothing is derived by hand twice.
  Eigen::Matrix4d Aq;
  Aq << 0, 1, 0, 0,
        -k1 / M1, -b1 / M1, k1 / M1, b1 / M1,
        0, 0, 0, 1,
        k1 / M2, b1 / M2, -(k1 + k2) / M2, -(b1 + b2) / M2;
  Eigen::Vector4d Bq(0, 1 / M1, 0, -1 / M2);
  Eigen::Vector4d Eq(0, 0, 0, k2 / M2);   // r
  Eigen::Vector4d E1q(0, 0, 0, b2 / M2);  // r'
  Eigen::Matrix4d T;
  T << 1, 0, 0, 0,
       0, 1, 0, 0,
       1, 0, -1, 0,
       0, 1, 0, -1;
  const Eigen::Matrix4d Ti = T.inverse();  // exact: T is its own inverse up to signs

  StateSpace s;
  s.A = T * Aq * Ti;
  s.B = T * Bq;
  s.E = T * Eq;
  s.E1 = T * E1q;
  s.state_names = {"body_displacement", "body_velocity", "suspension_deflection",
                   "suspension_velocity"};
  s.state_units = {"m", "m/s", "m", "m/s"};
  s.input_names = {"control_force"};
  s.disturbance_names = {"road"};

  // Outputs in physical coordinates: rows over q, then mapped with Ti.
  struct Row { const char* name; const char* unit; Eigen::RowVector4d c; double d, f, f1; };
  const Row rows[] = {
      {"suspension_deflection", "m", {1, 0, -1, 0}, 0, 0, 0},
      {"suspension_velocity", "m/s", {0, 1, 0, -1}, 0, 0, 0},
      {"body_displacement", "m", {1, 0, 0, 0}, 0, 0, 0},
      {"body_velocity", "m/s", {0, 1, 0, 0}, 0, 0, 0},
      {"body_acceleration", "m/s^2", Aq.row(1), Bq(1), 0, 0},
      {"wheel_displacement", "m", {0, 0, 1, 0}, 0, 0, 0},
      {"tyre_deflection", "m", {0, 0, 1, 0}, 0, -1, 0},
      {"dynamic_tyre_force", "N", {0, 0, -k2, -b2}, 0, k2, b2},
      {"control_force", "N", {0, 0, 0, 0}, 1, 0, 0},
  };
  const int q = sizeof(rows) / sizeof(rows[0]);
  s.C.resize(q, 4);
  s.D.resize(q, 1);
  s.F.resize(q, 1);
  s.F1.resize(q, 1);
  for (int i = 0; i < q; ++i) {
    s.C.row(i) = rows[i].c * Ti;
    s.D(i, 0) = rows[i].d;
    s.F(i, 0) = rows[i].f;
    s.F1(i, 0) = rows[i].f1;
    s.output_names.push_back(rows[i].name);
    s.output_units.push_back(rows[i].unit);
  }
  if (p.tyre_lift_off) {
    ClipElement e;
    e.kind = ElementKind::kTyreContact;
    e.name = "tyre_contact";
    e.output = s.OutputIndex("dynamic_tyre_force");
    e.b = T * Eigen::Vector4d(0, 0, 0, 1 / M2);  // the tyre force acts on the wheel
    e.f = Eigen::VectorXd::Zero(q);
    e.f(e.output) = 1;
    e.lo = -CarriedMass(p) * p.gravity_m_per_s2;
    s.elements.push_back(e);
  }
  if (p.bump_stop_stiffness_N_per_m > 0) {
    ClipElement e;
    e.kind = ElementKind::kBumpStop;
    e.name = "bump_stop";
    e.output = s.OutputIndex("suspension_deflection");
    const double ks = p.bump_stop_stiffness_N_per_m;
    e.b = ks * (T * Bq);  // a body-wheel force, as the actuator's
    e.f = Eigen::VectorXd::Zero(q);
    e.f(s.OutputIndex("body_acceleration")) = ks / M1;
    e.lo = -p.bump_stop_compression_m;
    e.hi = p.bump_stop_extension_m;
    s.elements.push_back(e);
  }
  if (p.seat) {
    SeatAttachment a;
    a.params = *p.seat;
    a.body_force = T * Eigen::Vector4d(0, 1 / M1, 0, 0);  // on the body only (xs'' and y'')
    a.body_acceleration = s.OutputIndex("body_acceleration");
    a.body_mass_kg = M1;
    s.seat = a;
  }
  s.Complete();
  return s;
}

SuspensionRoles QuarterCarRoles(const QuarterCarParams& p, const StateSpace& model) {
  SuspensionRoles r;
  r.body_acceleration = model.OutputIndex("body_acceleration");
  r.suspension_deflection = model.OutputIndex("suspension_deflection");
  r.dynamic_tyre_force = model.OutputIndex("dynamic_tyre_force");
  r.static_tyre_load_N = CarriedMass(p) * p.gravity_m_per_s2;
  for (size_t j = 0; j < model.elements.size(); ++j) {
    if (model.elements[j].kind == ElementKind::kTyreContact) r.tyre_contact_element = static_cast<int>(j);
    if (model.elements[j].kind == ElementKind::kBumpStop) r.bump_stop_element = static_cast<int>(j);
  }
  return r;
}

}  // namespace gaintune::plant
