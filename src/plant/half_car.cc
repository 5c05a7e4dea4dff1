#include "gaintune/plant/half_car.h"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace gaintune::plant {
namespace {
void Require(bool ok, const std::string& field, double value, const char* rule) {
  if (ok) return;
  std::ostringstream os;
  os << "HalfCarParams::" << field << " = " << value << " must be " << rule;
  throw std::invalid_argument(os.str());
}
void RequireAxle(const AxleParams& p, const std::string& axle) {
  Require(std::isfinite(p.unsprung_mass_kg) && p.unsprung_mass_kg > 0, axle + ".unsprung_mass_kg",
          p.unsprung_mass_kg, "> 0");
  Require(std::isfinite(p.suspension_stiffness_N_per_m) && p.suspension_stiffness_N_per_m > 0,
          axle + ".suspension_stiffness_N_per_m", p.suspension_stiffness_N_per_m, "> 0");
  Require(std::isfinite(p.suspension_damping_Ns_per_m) && p.suspension_damping_Ns_per_m >= 0,
          axle + ".suspension_damping_Ns_per_m", p.suspension_damping_Ns_per_m, ">= 0");
  Require(std::isfinite(p.tyre_stiffness_N_per_m) && p.tyre_stiffness_N_per_m > 0,
          axle + ".tyre_stiffness_N_per_m", p.tyre_stiffness_N_per_m, "> 0");
  Require(std::isfinite(p.tyre_damping_Ns_per_m) && p.tyre_damping_Ns_per_m >= 0,
          axle + ".tyre_damping_Ns_per_m", p.tyre_damping_Ns_per_m, ">= 0");
  Require(std::isfinite(p.bump_stop_stiffness_N_per_m) && p.bump_stop_stiffness_N_per_m >= 0,
          axle + ".bump_stop_stiffness_N_per_m", p.bump_stop_stiffness_N_per_m, ">= 0");
  Require(p.bump_stop_compression_m > 0, axle + ".bump_stop_compression_m", p.bump_stop_compression_m, "> 0");
  Require(p.bump_stop_extension_m > 0, axle + ".bump_stop_extension_m", p.bump_stop_extension_m, "> 0");
  if (p.bump_stop_stiffness_N_per_m > 0)
    Require(std::isfinite(p.bump_stop_compression_m) || std::isfinite(p.bump_stop_extension_m),
            axle + ".bump_stop_compression_m", p.bump_stop_compression_m, "finite (or the extension) for a bump stop");
}
}  // namespace

void HalfCarParams::Validate() const {
  Require(std::isfinite(body_mass_kg) && body_mass_kg > 0, "body_mass_kg", body_mass_kg, "> 0");
  Require(std::isfinite(pitch_inertia_kg_m2) && pitch_inertia_kg_m2 > 0, "pitch_inertia_kg_m2",
          pitch_inertia_kg_m2, "> 0");
  Require(std::isfinite(front_axle_to_cg_m) && front_axle_to_cg_m > 0, "front_axle_to_cg_m", front_axle_to_cg_m, "> 0");
  Require(std::isfinite(rear_axle_to_cg_m) && rear_axle_to_cg_m > 0, "rear_axle_to_cg_m", rear_axle_to_cg_m, "> 0");
  RequireAxle(front, "front");
  RequireAxle(rear, "rear");
  Require(std::isfinite(travel_speed_m_per_s) && travel_speed_m_per_s >= 0, "travel_speed_m_per_s",
          travel_speed_m_per_s, ">= 0");
  Require(std::isfinite(gravity_m_per_s2) && gravity_m_per_s2 > 0, "gravity_m_per_s2", gravity_m_per_s2, "> 0");
  Require(std::isfinite(seat_position_m), "seat_position_m", seat_position_m, "finite");
  if (seat) seat->Validate();
}

namespace {
// The seat and driver's mass and its share on the front axle (lever rule about the rear axle).
double SeatMass(const HalfCarParams& p) { return p.seat ? p.seat->seat_mass_kg + p.seat->driver_mass_kg : 0.0; }
double SeatFrontShare(const HalfCarParams& p) { return (p.rear_axle_to_cg_m + p.seat_position_m) / p.wheelbase_m(); }
}  // namespace

double HalfCarParams::front_static_load_N() const {
  return (body_mass_kg * rear_axle_to_cg_m / wheelbase_m() + front.unsprung_mass_kg +
          SeatMass(*this) * SeatFrontShare(*this)) * gravity_m_per_s2;
}
double HalfCarParams::rear_static_load_N() const {
  return (body_mass_kg * front_axle_to_cg_m / wheelbase_m() + rear.unsprung_mass_kg +
          SeatMass(*this) * (1 - SeatFrontShare(*this))) * gravity_m_per_s2;
}

StateSpace HalfCarModel(const HalfCarParams& p) {
  p.Validate();
  const double M = p.body_mass_kg, I = p.pitch_inertia_kg_m2, a = p.front_axle_to_cg_m, b = p.rear_axle_to_cg_m;
  const AxleParams& f = p.front;
  const AxleParams& r = p.rear;
  // Physical coordinates q = [z, z', theta, theta', zw_f, zw_f', zw_r, zw_r'], then x = T q.
  // Body point velocities and positions: zb_f = z + a theta, zb_r = z - b theta.
  using Row8 = Eigen::Matrix<double, 1, 8>;
  Row8 zbf = Row8::Zero(), zbr = Row8::Zero(), vbf = Row8::Zero(), vbr = Row8::Zero();
  zbf(0) = 1; zbf(2) = a;
  zbr(0) = 1; zbr(2) = -b;
  vbf(1) = 1; vbf(3) = a;
  vbr(1) = 1; vbr(3) = -b;
  Row8 zwf = Row8::Zero(), zwr = Row8::Zero(), vwf = Row8::Zero(), vwr = Row8::Zero();
  zwf(4) = 1; vwf(5) = 1; zwr(6) = 1; vwr(7) = 1;
  // Suspension forces on the body (up), over q; u_i adds 1 to F_i.
  const Row8 Ff = f.suspension_stiffness_N_per_m * (zwf - zbf) + f.suspension_damping_Ns_per_m * (vwf - vbf);
  const Row8 Fr = r.suspension_stiffness_N_per_m * (zwr - zbr) + r.suspension_damping_Ns_per_m * (vwr - vbr);
  // Tyre forces on the wheels (up): kt (r - zw) + ct (r' - zw').
  const Row8 Tf = -f.tyre_stiffness_N_per_m * zwf - f.tyre_damping_Ns_per_m * vwf;
  const Row8 Tr = -r.tyre_stiffness_N_per_m * zwr - r.tyre_damping_Ns_per_m * vwr;

  Eigen::Matrix<double, 8, 8> Aq = Eigen::Matrix<double, 8, 8>::Zero();
  Eigen::Matrix<double, 8, 2> Bq = Eigen::Matrix<double, 8, 2>::Zero();
  Eigen::Matrix<double, 8, 2> Eq = Eigen::Matrix<double, 8, 2>::Zero(), E1q = Eigen::Matrix<double, 8, 2>::Zero();
  Aq(0, 1) = 1;
  Aq.row(1) = (Ff + Fr) / M;
  Bq.row(1) << 1 / M, 1 / M;
  Aq(2, 3) = 1;
  Aq.row(3) = (a * Ff - b * Fr) / I;
  Bq.row(3) << a / I, -b / I;
  Aq(4, 5) = 1;
  Aq.row(5) = (Tf - Ff) / f.unsprung_mass_kg;
  Bq(5, 0) = -1 / f.unsprung_mass_kg;
  Eq(5, 0) = f.tyre_stiffness_N_per_m / f.unsprung_mass_kg;
  E1q(5, 0) = f.tyre_damping_Ns_per_m / f.unsprung_mass_kg;
  Aq(6, 7) = 1;
  Aq.row(7) = (Tr - Fr) / r.unsprung_mass_kg;
  Bq(7, 1) = -1 / r.unsprung_mass_kg;
  Eq(7, 1) = r.tyre_stiffness_N_per_m / r.unsprung_mass_kg;
  E1q(7, 1) = r.tyre_damping_Ns_per_m / r.unsprung_mass_kg;

  // x = [z, z', theta, theta', y_f, y_f', y_r, y_r'] = T q.
  Eigen::Matrix<double, 8, 8> T = Eigen::Matrix<double, 8, 8>::Zero();
  T(0, 0) = T(1, 1) = T(2, 2) = T(3, 3) = 1;
  T.row(4) = zbf - zwf;
  T.row(5) = vbf - vwf;
  T.row(6) = zbr - zwr;
  T.row(7) = vbr - vwr;
  const Eigen::Matrix<double, 8, 8> Ti = T.inverse();

  StateSpace s;
  s.A = T * Aq * Ti;
  s.B = T * Bq;
  s.E = T * Eq;
  s.E1 = T * E1q;
  s.state_names = {"body_displacement", "body_velocity", "pitch_angle", "pitch_rate",
                   "front_suspension_deflection", "front_suspension_velocity",
                   "rear_suspension_deflection", "rear_suspension_velocity"};
  s.state_units = {"m", "m/s", "rad", "rad/s", "m", "m/s", "m", "m/s"};
  s.input_names = {"front_control_force", "rear_control_force"};
  s.disturbance_names = {"front_road", "rear_road"};

  // Outputs over q, with their feed-through of u (D), r (F) and r' (F1); mapped with Ti.
  struct Row {
    const char* name;
    const char* unit;
    Row8 c;
    Eigen::RowVector2d d, f, f1;
  };
  const Eigen::RowVector2d none(0, 0), first(1, 0), second(0, 1);
  const Row rows[] = {
      {"front_suspension_deflection", "m", zbf - zwf, none, none, none},
      {"rear_suspension_deflection", "m", zbr - zwr, none, none, none},
      {"front_suspension_velocity", "m/s", vbf - vwf, none, none, none},
      {"rear_suspension_velocity", "m/s", vbr - vwr, none, none, none},
      {"body_displacement", "m", Row8::Unit(0), none, none, none},
      {"body_velocity", "m/s", Row8::Unit(1), none, none, none},
      {"body_acceleration", "m/s^2", Aq.row(1), Bq.row(1), none, none},
      {"pitch_angle", "rad", Row8::Unit(2), none, none, none},
      {"pitch_rate", "rad/s", Row8::Unit(3), none, none, none},
      {"pitch_acceleration", "rad/s^2", Aq.row(3), Bq.row(3), none, none},
      {"front_wheel_displacement", "m", zwf, none, none, none},
      {"rear_wheel_displacement", "m", zwr, none, none, none},
      {"front_tyre_deflection", "m", zwf, none, -first, none},
      {"rear_tyre_deflection", "m", zwr, none, -second, none},
      {"front_dynamic_tyre_force", "N", Tf, none, f.tyre_stiffness_N_per_m * first, f.tyre_damping_Ns_per_m * first},
      {"rear_dynamic_tyre_force", "N", Tr, none, r.tyre_stiffness_N_per_m * second, r.tyre_damping_Ns_per_m * second},
      {"front_control_force", "N", Row8::Zero(), first, none, none},
      {"rear_control_force", "N", Row8::Zero(), second, none, none},
  };
  std::vector<Row> all(std::begin(rows), std::end(rows));
  const double xs = p.seat_position_m;
  if (p.seat) all.push_back({"seat_floor_acceleration", "m/s^2", Aq.row(1) + xs * Aq.row(3), Bq.row(1) + xs * Bq.row(3), none, none});
  const int q = static_cast<int>(all.size());
  s.C.resize(q, 8);
  s.D.resize(q, 2);
  s.F.resize(q, 2);
  s.F1.resize(q, 2);
  for (int i = 0; i < q; ++i) {
    s.C.row(i) = all[i].c * Ti;
    s.D.row(i) = all[i].d;
    s.F.row(i) = all[i].f;
    s.F1.row(i) = all[i].f1;
    s.output_names.push_back(all[i].name);
    s.output_units.push_back(all[i].unit);
  }
  if (p.seat) {
    // F_seat acts on the body at x_s: heave F / M, pitch x_s F / I; the floor there accelerates
    // by F (1 / M + x_s^2 / I).
    SeatAttachment at;
    at.params = *p.seat;
    Eigen::Matrix<double, 8, 1> fq = Eigen::Matrix<double, 8, 1>::Zero();
    fq(1) = 1 / M;
    fq(3) = xs / I;
    at.body_force = T * fq;
    at.body_acceleration = q - 1;
    at.body_mass_kg = 1 / (1 / M + xs * xs / I);
    at.output_force = Eigen::VectorXd::Zero(q);
    at.output_force(s.OutputIndex("body_acceleration")) = 1 / M;
    at.output_force(s.OutputIndex("pitch_acceleration")) = xs / I;
    s.seat = at;
  }
  // Force elements, per axle i (0 front, 1 rear).
  const char* axle_names[2] = {"front", "rear"};
  const AxleParams* axles[2] = {&f, &r};
  const double static_loads[2] = {p.front_static_load_N(), p.rear_static_load_N()};
  if (p.tyre_lift_off)
    for (int i = 0; i < 2; ++i) {
      ClipElement e;
      e.kind = ElementKind::kTyreContact;
      e.name = std::string(axle_names[i]) + "_tyre_contact";
      e.output = s.OutputIndex(std::string(axle_names[i]) + "_dynamic_tyre_force");
      Eigen::Matrix<double, 8, 1> wq = Eigen::Matrix<double, 8, 1>::Zero();
      wq(i == 0 ? 5 : 7) = 1 / axles[i]->unsprung_mass_kg;  // the tyre force acts on the wheel
      e.b = T * wq;
      e.f = Eigen::VectorXd::Zero(q);
      e.f(e.output) = 1;
      e.lo = -static_loads[i];
      s.elements.push_back(e);
    }
  for (int i = 0; i < 2; ++i) {
    const AxleParams& ax = *axles[i];
    if (!(ax.bump_stop_stiffness_N_per_m > 0)) continue;
    ClipElement e;
    e.kind = ElementKind::kBumpStop;
    e.name = std::string(axle_names[i]) + "_bump_stop";
    e.output = s.OutputIndex(std::string(axle_names[i]) + "_suspension_deflection");
    const double ks = ax.bump_stop_stiffness_N_per_m;
    e.b = ks * s.B.col(i);  // a body-wheel force at the axle, as its actuator's
    e.f = ks * s.D.col(i);
    e.f(s.OutputIndex(std::string(axle_names[i]) + "_control_force")) = 0;  // not the actuator's force
    e.lo = -ax.bump_stop_compression_m;
    e.hi = ax.bump_stop_extension_m;
    s.elements.push_back(e);
  }
  s.Complete();
  return s;
}

SuspensionRoles HalfCarRoles(const HalfCarParams& p, const StateSpace& model) {
  SuspensionRoles r;
  r.body_acceleration = model.OutputIndex("body_acceleration");
  r.suspension_deflection = model.OutputIndex("front_suspension_deflection");
  r.dynamic_tyre_force = model.OutputIndex("front_dynamic_tyre_force");
  r.static_tyre_load_N = p.front_static_load_N();
  r.rear_suspension_deflection = model.OutputIndex("rear_suspension_deflection");
  r.rear_dynamic_tyre_force = model.OutputIndex("rear_dynamic_tyre_force");
  r.rear_static_tyre_load_N = p.rear_static_load_N();
  for (size_t j = 0; j < model.elements.size(); ++j) {
    const std::string& name = model.elements[j].name;
    const int at = static_cast<int>(j);
    if (name == "front_tyre_contact") r.tyre_contact_element = at;
    if (name == "rear_tyre_contact") r.rear_tyre_contact_element = at;
    if (name == "front_bump_stop") r.bump_stop_element = at;
    if (name == "rear_bump_stop") r.rear_bump_stop_element = at;
  }
  return r;
}

}  // namespace gaintune::plant
