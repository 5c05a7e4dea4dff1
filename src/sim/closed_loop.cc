#include "gaintune/sim/closed_loop.h"
#include "gaintune/core/dense.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace gaintune::sim {

std::vector<std::string> ControllerStructure::CoordinateNames(const plant::StateSpace& plant) const {
  std::vector<std::string> names = plant.state_names;
  for (int i : integral_outputs) names.push_back("integral_" + plant.output_names.at(i));
  return names;
}

std::vector<std::string> ControllerStructure::CoordinateUnits(const plant::StateSpace& plant) const {
  std::vector<std::string> units = plant.state_units;
  for (int i : integral_outputs) {
    const std::string& u = plant.output_units.at(i);
    units.push_back(u.empty() ? "" : u + " s");
  }
  return units;
}

void LoopModel::Linear(Eigen::MatrixXd* Acl, Eigen::VectorXd* bcl, Eigen::MatrixXd* Ccl,
                       Eigen::VectorXd* dcl) const {
  if (Acl) { *Acl = A0; Acl->noalias() += Bu * Cu; }
  if (bcl) { *bcl = b0; bcl->noalias() += Bu * du; }
  if (Ccl) { *Ccl = C0; Ccl->noalias() += Du * Cu; }
  if (dcl) { *dcl = d0; dcl->noalias() += Du * du; }
}

double HydraulicActuator::FeedForwardGain() const {
  return alpha_Pa_per_m3 * piston_area_m2 / (gamma * std::sqrt(supply_pressure_Pa));
}

void HydraulicActuator::Validate() const {
  auto require = [](bool ok, const char* field, double v, const char* rule) {
    if (ok) return;
    std::ostringstream os;
    os << "HydraulicActuator::" << field << " = " << v << " must be " << rule;
    throw std::invalid_argument(os.str());
  };
  require(std::isfinite(piston_area_m2) && piston_area_m2 > 0, "piston_area_m2", piston_area_m2, "> 0");
  require(std::isfinite(supply_pressure_Pa) && supply_pressure_Pa > 0, "supply_pressure_Pa", supply_pressure_Pa, "> 0");
  require(std::isfinite(alpha_Pa_per_m3) && alpha_Pa_per_m3 > 0, "alpha_Pa_per_m3", alpha_Pa_per_m3, "> 0");
  require(std::isfinite(beta_per_s) && beta_per_s >= 0, "beta_per_s", beta_per_s, ">= 0");
  require(std::isfinite(gamma) && gamma > 0, "gamma", gamma, "> 0");
  require(std::isfinite(spool_time_constant_s) && spool_time_constant_s > 0, "spool_time_constant_s",
          spool_time_constant_s, "> 0");
  require(std::isfinite(force_gain_m_per_N) && force_gain_m_per_N > 0, "force_gain_m_per_N", force_gain_m_per_N, "> 0");
  require(std::isfinite(velocity_gain_s) && velocity_gain_s >= 0, "velocity_gain_s", velocity_gain_s, ">= 0");
}

double LoopHydraulic::Correction(double xv, double PL) const {
  const double D = xv >= 0 ? supply_pressure_Pa - PL : supply_pressure_Pa + PL;
  const double root = D >= 0 ? std::sqrt(D) : -std::sqrt(-D);
  return gamma * xv * (root - std::sqrt(supply_pressure_Pa));
}

void LoopHydraulic::CorrectionGradient(double xv, double PL, double* d_xv, double* d_PL) const {
  const double sign = xv >= 0 ? 1.0 : -1.0;
  const double D = supply_pressure_Pa - sign * PL;
  const double root = D >= 0 ? std::sqrt(D) : -std::sqrt(-D);
  *d_xv = gamma * (root - std::sqrt(supply_pressure_Pa));
  // d/dPL of gamma xv sgn(D) sqrt|D| = -gamma |xv| / (2 sqrt|D|): infinite where D = 0 (the load
  // pressure at the supply pressure); the Jacobian is only Newton's, so |D| is kept off 0.
  const double floor = 1e-12 * supply_pressure_Pa;
  *d_PL = -gamma * std::abs(xv) / (2 * std::sqrt(std::max(std::abs(D), floor)));
}

namespace {

void CheckGain(const plant::StateSpace& plant, const ControllerStructure& s, const Eigen::MatrixXd& K) {
  const int nz = plant.num_states() + s.num_integrators();
  if (K.rows() != plant.num_inputs() || K.cols() != nz) {
    std::ostringstream os;
    os << "K is " << K.rows() << " x " << K.cols() << ", must be " << plant.num_inputs() << " x "
       << nz << " (inputs x gain coordinates)";
    throw std::invalid_argument(os.str());
  }
  if (!K.allFinite()) throw std::invalid_argument("K has a non-finite entry");
  for (int i : s.integral_outputs)
    if (i < 0 || i >= plant.num_outputs())
      throw std::invalid_argument("ControllerStructure: integral output index out of range");
}

// Appends `extra` states after the loop's own (zero rows and columns of A0, Bu, b0, C0, Cu, the
// elements' c and Bw, and the second input's b0_2).
void AppendStates(LoopModel* L, int extra) {
  const int N0 = L->num_states(), N = N0 + extra;
  const bool two = L->two_inputs();
  L->A0.conservativeResizeLike(Eigen::MatrixXd::Zero(N, N));
  L->Bu.conservativeResizeLike(Eigen::MatrixXd::Zero(N, L->num_inputs()));
  L->b0.conservativeResizeLike(Eigen::VectorXd::Zero(N));
  if (two) L->b0_2.conservativeResizeLike(Eigen::VectorXd::Zero(N));
  L->C0.conservativeResizeLike(Eigen::MatrixXd::Zero(L->num_rows(), N));
  L->Cu.conservativeResizeLike(Eigen::MatrixXd::Zero(L->num_inputs(), N));
  for (LoopElement& e : L->elements) e.c.conservativeResizeLike(Eigen::RowVectorXd::Zero(N));
  if (L->has_elements()) L->Bw.conservativeResizeLike(Eigen::MatrixXd::Zero(N, L->Bw.cols()));
}

// Appends a zero output row named `name` (C0, Du, d0, d1, Dw and the second input's d0_2, d1_2);
// returns its index.
int AppendRow(LoopModel* L, const std::string& name) {
  const int R = L->num_rows();
  const bool two = L->two_inputs();
  L->C0.conservativeResizeLike(Eigen::MatrixXd::Zero(R + 1, L->num_states()));
  L->Du.conservativeResizeLike(Eigen::MatrixXd::Zero(R + 1, L->num_inputs()));
  L->d0.conservativeResizeLike(Eigen::VectorXd::Zero(R + 1));
  L->d1.conservativeResizeLike(Eigen::VectorXd::Zero(R + 1));
  if (L->has_elements()) L->Dw.conservativeResizeLike(Eigen::MatrixXd::Zero(R + 1, L->Dw.cols()));
  if (two) {
    L->d0_2.conservativeResizeLike(Eigen::VectorXd::Zero(R + 1));
    L->d1_2.conservativeResizeLike(Eigen::VectorXd::Zero(R + 1));
  }
  L->row_names.push_back(name);
  return R;
}

// What the first N0 state rows, the outputs and the elements took from input i (Bu, Du, eu) they
// take from state `col` times `scale` instead (the actuator's force is a state now).
void MoveInputToState(LoopModel* L, int N0, int i, int col, double scale) {
  L->A0.block(0, col, N0, 1) = scale * L->Bu.col(i).head(N0);
  L->Bu.col(i).head(N0).setZero();
  L->C0.col(col) = scale * L->Du.col(i);
  L->Du.col(i).setZero();
  for (LoopElement& e : L->elements) {
    e.c(col) = scale * e.eu(i);
    e.eu(i) = 0;
  }
  // The elements' rows of Y hold their v: refresh them after the change of columns.
  for (const LoopElement& e : L->elements) {
    L->C0.row(e.row) = e.c;
    L->Du.row(e.row) = e.eu;
  }
}

// Appends the lagged actuators' force states: what the plant and integrator rows, the outputs
// and the elements took from u (Bu, Du, eu) they now take from F; F' = (sat(u) - F) / tau, and a
// rate limit clips that rate (an element of its own).
void AddActuatorDynamics(const plant::StateSpace& plant, const ControllerStructure& s, LoopModel* L) {
  const int m = L->num_inputs(), N0 = L->num_states();
  std::vector<int> lagged;
  for (int i = 0; i < m; ++i)
    if (s.actuator_time_constant_s(i) > 0) lagged.push_back(i);
  const int nl = static_cast<int>(lagged.size()), N = N0 + nl;
  AppendStates(L, nl);
  for (int a = 0; a < nl; ++a) {
    const int i = lagged[a], col = N0 + a;
    const double tau = s.actuator_time_constant_s(i);
    MoveInputToState(L, N0, i, col, 1.0);
    L->A0(col, col) = -1 / tau;
    L->Bu(col, i) = 1 / tau;
  }
  for (int a = 0; a < nl; ++a) {
    const int i = lagged[a], col = N0 + a;
    const double rate = s.max_force_rate_N_per_s.size() ? s.max_force_rate_N_per_s(i) : INFINITY;
    if (!std::isfinite(rate)) continue;
    const double tau = s.actuator_time_constant_s(i);
    LoopElement e;
    e.kind = plant::ElementKind::kActuatorRate;
    e.name = "actuator_rate:" + plant.input_names[i];
    e.c = Eigen::RowVectorXd::Zero(N);
    e.c(col) = -1 / tau;
    e.eu = Eigen::RowVectorXd::Zero(m);
    e.eu(i) = 1 / tau;
    e.lo = -rate;
    e.hi = rate;
    const int R = L->num_rows();
    e.row = R;
    L->C0.conservativeResize(R + 1, Eigen::NoChange);
    L->C0.row(R) = e.c;
    L->Du.conservativeResize(R + 1, Eigen::NoChange);
    L->Du.row(R) = e.eu;
    L->d0.conservativeResize(R + 1);
    L->d0(R) = 0;
    L->d1.conservativeResize(R + 1);
    L->d1(R) = 0;
    const int ne = static_cast<int>(L->elements.size());
    Eigen::MatrixXd Bw = Eigen::MatrixXd::Zero(N, ne + 1), Dw = Eigen::MatrixXd::Zero(R + 1, ne + 1);
    if (ne) {
      Bw.leftCols(ne) = L->Bw;
      Dw.topLeftCorner(R, ne) = L->Dw;
    }
    Bw(col, ne) = 1;
    L->Bw = std::move(Bw);
    L->Dw = std::move(Dw);
    L->row_names.push_back("element:" + e.name);
    L->elements.push_back(std::move(e));
  }
}

// Appends each hydraulic actuator's load pressure PL and spool xv (ControllerStructure::
// hydraulic): what the plant and integrator rows, the outputs and the elements took from u (Bu,
// Du, eu) they now take from F = A PL; the pressure row holds the linear part of its dynamics,
//   PL' = -beta PL - alpha A v + gamma sqrt(pS) xv   (+ LoopHydraulic::Correction),
// and the spool row xv' = (kf (sat(u) - A PL) + kv v - xv) / tau, with v (the actuator's relative
// velocity) the loop's row of the plant output velocity_outputs[i].
void AddHydraulicActuators(const plant::StateSpace& plant, const ControllerStructure& s, LoopModel* L) {
  const HydraulicActuator& h = *s.hydraulic;
  h.Validate();
  const int m = L->num_inputs(), N0 = L->num_states();
  if (static_cast<int>(s.velocity_outputs.size()) != m)
    throw std::invalid_argument("ControllerStructure::velocity_outputs must name one output per hydraulic actuator");
  const double A = h.piston_area_m2, tau = h.spool_time_constant_s, kf = h.force_gain_m_per_N, kv = h.velocity_gain_s;
  for (int i = 0; i < m; ++i) {
    const int v = s.velocity_outputs[i];
    if (v < 0 || v >= L->num_plant_outputs)
      throw std::invalid_argument("ControllerStructure::velocity_outputs: output index out of range");
    if (L->Du.row(v).cwiseAbs().maxCoeff() != 0 || L->d1(v) != 0 ||
        (L->has_elements() && L->Dw.row(v).cwiseAbs().maxCoeff() != 0))
      throw std::invalid_argument("BuildLoop: a hydraulic actuator's velocity output '" + plant.output_names[v] +
                                  "' must be a plain function of the state and the road");
  }
  AppendStates(L, 2 * m);
  for (int i = 0; i < m; ++i) {
    const int P = N0 + 2 * i, X = P + 1, v = s.velocity_outputs[i];
    MoveInputToState(L, N0, i, P, A);  // F = A PL where u acted
    // v = C0(v) xi + d0(v) s over the first N0 states (its row has no PL or xv).
    const Eigen::RowVectorXd vel = L->C0.row(v).head(N0);
    // Pressure: -beta PL - alpha A v + gamma sqrt(pS) xv.
    L->A0(P, P) = -h.beta_per_s;
    L->A0(P, X) = h.gamma * std::sqrt(h.supply_pressure_Pa);
    L->A0.block(P, 0, 1, N0) -= h.alpha_Pa_per_m3 * A * vel;
    L->b0(P) = -h.alpha_Pa_per_m3 * A * L->d0(v);
    // Spool: (kf (sat(u) - A PL) + kv v - xv) / tau.
    L->A0(X, X) = -1 / tau;
    L->A0(X, P) = -kf * A / tau;
    L->A0.block(X, 0, 1, N0) += (kv / tau) * vel;
    L->b0(X) = (kv / tau) * L->d0(v);
    L->Bu(X, i) = kf / tau;
    LoopHydraulic lh;
    lh.actuator = i;
    lh.pressure_state = P;
    lh.spool_state = X;
    lh.gamma = h.gamma;
    lh.supply_pressure_Pa = h.supply_pressure_Pa;
    L->hydraulics.push_back(lh);
  }
}

// Appends the seat (plant::SeatAttachment) after every other state: w = [p, p', r, r'] relative
// to the body, driven by the body acceleration a (the loop's row of it, elements included), and
// its force F_seat = g w on the body, which also enters a itself and the integrators of a.
// The last row of Y becomes the seat-pan acceleration.
void AddSeat(const plant::StateSpace& plant, const std::vector<int>& integrated_rows, double h, LoopModel* L) {
  const plant::SeatAttachment& at = *plant.seat;
  const plant::SeatFilter f = plant::SeatModel(at.params);
  const int acc = at.body_acceleration, n = plant.num_states();
  if (L->discrete) throw std::invalid_argument("BuildLoop: a seat needs a continuous-time plant");
  if (acc < 0 || acc >= L->num_plant_outputs || at.body_force.size() != n || !(at.body_mass_kg > 0))
    throw std::invalid_argument("BuildLoop: the plant's seat attachment is inconsistent");
  if (L->d1(acc) != 0)
    throw std::invalid_argument("BuildLoop: a seat needs a body acceleration that does not follow the input's derivative");
  const int N0 = L->num_states();
  const Eigen::RowVector4d g(at.params.seat_stiffness_N_per_m, at.params.seat_damping_Ns_per_m, 0, 0);  // F_seat = g w
  const Eigen::RowVector4d ga = g / at.body_mass_kg;  // F_seat's share of a
  // F_seat's share of the other rows it moves (at.output_force), and of their integrators.
  auto share = [&](int row) -> Eigen::RowVector4d {
    if (row == acc) return ga;
    if (at.output_force.size() > row && at.output_force(row) != 0) return at.output_force(row) * g;
    return Eigen::RowVector4d::Zero();
  };
  if (at.output_force.size() != 0 && at.output_force.size() != L->num_plant_outputs)
    throw std::invalid_argument("BuildLoop: the seat attachment's output_force must have one entry per plant output");
  // a = C0(acc) xi + ga w + Du(acc) u + d0(acc) s + Dw(acc) (g(v) - v);  w' = A_s w + B_s a.
  const Eigen::RowVectorXd c_acc = L->C0.row(acc);
  AppendStates(L, 4);
  const int R0 = AppendRow(L, "seat_acceleration");
  L->A0.block(0, N0, n, 4) = at.body_force * g;
  for (size_t a = 0; a < integrated_rows.size(); ++a)
    if (integrated_rows[a] == acc || at.output_force.size()) L->A0.block(n + a, N0, 1, 4) = h * share(integrated_rows[a]);
  L->A0.block(N0, 0, 4, N0) = f.B * c_acc;
  L->A0.bottomRightCorner(4, 4) = f.A + f.B * ga;
  L->Bu.bottomRows(4) = f.B * L->Du.row(acc);
  L->b0.tail(4) = f.B * L->d0(acc);
  if (L->has_elements()) L->Bw.bottomRows(4) = f.B * L->Dw.row(acc);
  L->C0.block(acc, N0, 1, 4) = ga;
  for (int i = 0; i < at.output_force.size(); ++i)
    if (i != acc && at.output_force(i) != 0) L->C0.block(i, N0, 1, 4) = at.output_force(i) * g;
  L->C0.block(R0, N0, 1, 4) = f.C;
  L->seat_acceleration_row = R0;
}

void CheckActuators(const plant::StateSpace& plant, const ControllerStructure& s) {
  const int m = plant.num_inputs();
  const auto& tau = s.actuator_time_constant_s;
  const auto& rate = s.max_force_rate_N_per_s;
  if (tau.size() != 0 && tau.size() != m)
    throw std::invalid_argument("ControllerStructure::actuator_time_constant_s must have one entry per input");
  if (rate.size() != 0 && rate.size() != m)
    throw std::invalid_argument("ControllerStructure::max_force_rate_N_per_s must have one entry per input");
  for (int i = 0; i < tau.size(); ++i)
    if (!(std::isfinite(tau(i)) && tau(i) >= 0))
      throw std::invalid_argument("ControllerStructure::actuator_time_constant_s must be finite and >= 0");
  for (int i = 0; i < rate.size(); ++i) {
    if (!(rate(i) > 0)) throw std::invalid_argument("ControllerStructure::max_force_rate_N_per_s must be > 0");
    if (std::isfinite(rate(i)) && !(tau.size() && tau(i) > 0))
      throw std::invalid_argument("ControllerStructure: a force rate limit needs an actuator time constant > 0");
  }
  if (s.has_actuator_dynamics() && plant.is_discrete())
    throw std::invalid_argument("ControllerStructure: actuator dynamics need a continuous-time plant");
  if (s.hydraulic && ((tau.size() && (tau.array() > 0).any()) || (rate.size() && rate.array().isFinite().any())))
    throw std::invalid_argument("ControllerStructure: a hydraulic actuator has its own dynamics: no lag, no rate limit");
}

}  // namespace

LoopModel BuildLoop(const plant::StateSpace& plant, const ControllerStructure& s,
                    const Eigen::MatrixXd& K, const InputChannel& channel) {
  CheckGain(plant, s, K);
  CheckActuators(plant, s);
  const int n = plant.num_states(), m = plant.num_inputs(), q = plant.num_outputs();
  // Integrators with a zero gain column do not act on the loop: leave them out.
  std::vector<int> active;
  for (int j = 0; j < s.num_integrators(); ++j)
    if (K.col(n + j).cwiseAbs().maxCoeff() != 0) active.push_back(j);
  const int ni = static_cast<int>(active.size());
  const int N = n + ni;
  const bool discrete = plant.is_discrete();
  const double Ts = discrete ? *plant.sample_time_s : 0;

  Eigen::VectorXd e = Eigen::VectorXd::Zero(n), e1 = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd f = Eigen::VectorXd::Zero(q), f1 = Eigen::VectorXd::Zero(q);
  Eigen::VectorXd inj = Eigen::VectorXd::Zero(m);
  if (channel.kind == ChannelKind::kDisturbance) {
    if (channel.index < 0 || channel.index >= plant.num_disturbances())
      throw std::invalid_argument("BuildLoop: disturbance channel out of range");
    e = plant.E.col(channel.index);
    e1 = plant.E1.col(channel.index);
    f = plant.F.col(channel.index);
    f1 = plant.F1.col(channel.index);
  } else {
    if (channel.index < 0 || channel.index >= m)
      throw std::invalid_argument("BuildLoop: actuator channel out of range");
    inj(channel.index) = 1;
  }

  LoopModel L;
  L.discrete = discrete;
  L.sample_time_s = Ts;
  L.A0 = Eigen::MatrixXd::Zero(N, N);
  L.Bu = Eigen::MatrixXd::Zero(N, m);
  L.b0 = Eigen::VectorXd::Zero(N);
  // Plant rows in xi = x - e1 s:  xi' = A xi + B u + (e + A e1) s.
  L.A0.topLeftCorner(n, n) = plant.A;
  L.Bu.topRows(n) = plant.B;
  L.b0.head(n) = e + plant.A * e1;
  // Integrator rows: q' = C_I x + D_I u + F_I s (scaled by Ts and added to q in discrete time).
  const double h = discrete ? Ts : 1.0;
  for (int a = 0; a < ni; ++a) {
    const int row = s.integral_outputs[active[a]];
    if (f1(row) != 0)
      throw std::invalid_argument("BuildLoop: output '" + plant.output_names[row] +
                                  "' depends on the input's derivative and cannot be integrated");
    L.A0.block(n + a, 0, 1, n) = h * plant.C.row(row);
    if (discrete) L.A0(n + a, n + a) = 1;
    L.Bu.row(n + a) = h * plant.D.row(row);
    L.b0(n + a) = h * (f(row) + plant.C.row(row).dot(e1));
  }
  // u = -K z + inj s with z = [xi + e1 s; q].
  Eigen::MatrixXd Kact(m, N);
  Kact.leftCols(n) = K.leftCols(n);
  for (int a = 0; a < ni; ++a) Kact.col(n + a) = K.col(n + active[a]);
  L.Cu = -Kact;
  L.du = inj - K.leftCols(n) * e1;
  L.umax = s.max_force;
  if (L.umax.size() != 0 && L.umax.size() != m)
    throw std::invalid_argument("ControllerStructure::max_force must have one entry per input");

  // Rows: plant outputs, then the gain coordinates z (inactive integrators read as 0).
  const int nz = n + s.num_integrators();
  L.num_plant_outputs = q;
  L.num_coordinates = nz;
  L.C0 = Eigen::MatrixXd::Zero(q + nz, N);
  L.Du = Eigen::MatrixXd::Zero(q + nz, m);
  L.d0 = Eigen::VectorXd::Zero(q + nz);
  L.d1 = Eigen::VectorXd::Zero(q + nz);
  L.C0.topLeftCorner(q, n) = plant.C;
  L.Du.topRows(q) = plant.D;
  L.d0.head(q) = f + plant.C * e1;
  L.d1.head(q) = f1;
  L.C0.block(q, 0, n, n).setIdentity();
  L.d0.segment(q, n) = e1;
  for (int a = 0; a < ni; ++a) L.C0(q + n + active[a], n + a) = 1;
  L.row_names = plant.output_names;
  for (const auto& name : s.CoordinateNames(plant)) L.row_names.push_back("z:" + name);

  // Force elements: v from the plant output row (in xi: x = xi + e1 s), corrections into the
  // plant rows, the integrators of the outputs they change, and the plant outputs.
  const int ne = static_cast<int>(plant.elements.size());
  if (ne > 0) {
    const int R = q + nz;
    L.C0.conservativeResize(R + ne, Eigen::NoChange);
    L.Du.conservativeResize(R + ne, Eigen::NoChange);
    L.d0.conservativeResize(R + ne);
    L.d1.conservativeResize(R + ne);
    L.Bw = Eigen::MatrixXd::Zero(N, ne);
    L.Dw = Eigen::MatrixXd::Zero(R + ne, ne);
    for (int j = 0; j < ne; ++j) {
      const plant::ClipElement& pe = plant.elements[j];
      LoopElement e;
      e.kind = pe.kind;
      e.name = pe.name;
      e.c = Eigen::RowVectorXd::Zero(N);
      e.c.head(n) = plant.C.row(pe.output);
      e.eu = plant.D.row(pe.output);
      e.d = f(pe.output) + plant.C.row(pe.output).dot(e1);
      e.d1 = f1(pe.output);
      e.lo = pe.lo;
      e.hi = pe.hi;
      e.row = R + j;
      L.C0.row(R + j) = e.c;
      L.Du.row(R + j) = e.eu;
      L.d0(R + j) = e.d;
      L.d1(R + j) = e.d1;
      L.Bw.col(j).head(n) = pe.b;
      for (int a = 0; a < ni; ++a) L.Bw(n + a, j) = h * pe.f(s.integral_outputs[active[a]]);
      L.Dw.col(j).head(q) = pe.f;
      L.row_names.push_back("element:" + pe.name);
      L.elements.push_back(std::move(e));
    }
  }
  if (s.hydraulic) AddHydraulicActuators(plant, s, &L);
  else if (s.has_actuator_dynamics()) AddActuatorDynamics(plant, s, &L);
  if (plant.seat) {
    std::vector<int> integrated_rows;
    for (int a = 0; a < ni; ++a) integrated_rows.push_back(s.integral_outputs[active[a]]);
    AddSeat(plant, integrated_rows, h, &L);
  }
  return L;
}

int LoopModel::ElementIndex(plant::ElementKind kind) const {
  for (size_t j = 0; j < elements.size(); ++j)
    if (elements[j].kind == kind) return static_cast<int>(j);
  return -1;
}

int AppendOutputFilter(LoopModel* L, int row, const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                       const Eigen::MatrixXd& C, const std::string& name) {
  if (L->discrete) throw std::invalid_argument("AppendOutputFilter: continuous-time loops only");
  if (row < 0 || row >= L->num_rows()) throw std::invalid_argument("AppendOutputFilter: row out of range");
  if (L->d1(row) != 0)
    throw std::invalid_argument("AppendOutputFilter: row '" + L->row_names[row] +
                                "' depends on the input's derivative");
  if (L->two_inputs() && L->d1_2(row) != 0)
    throw std::invalid_argument("AppendOutputFilter: row '" + L->row_names[row] +
                                "' depends on the second input's derivative");
  const int N = L->num_states(), nf = static_cast<int>(A.rows());
  // The filter's input is the row: y = C0 xi + Du u + d0 s (+ d0_2 s_2) + Dw (g(v) - v).
  const Eigen::RowVectorXd c = L->C0.row(row), du = L->Du.row(row);
  const Eigen::RowVectorXd dw = L->has_elements() ? Eigen::RowVectorXd(L->Dw.row(row)) : Eigen::RowVectorXd();
  const double d0 = L->d0(row), d0_2 = L->two_inputs() ? L->d0_2(row) : 0.0;
  AppendStates(L, nf);
  const int R = AppendRow(L, name);
  L->A0.block(N, 0, nf, N) = B * c;
  L->A0.bottomRightCorner(nf, nf) = A;
  L->Bu.bottomRows(nf) = B * du;
  L->b0.tail(nf) = B.col(0) * d0;
  if (L->two_inputs()) L->b0_2.tail(nf) = B.col(0) * d0_2;
  if (L->has_elements()) L->Bw.bottomRows(nf) = B * dw;
  L->C0.block(R, N, 1, nf) = C;
  return R;
}

void AddSecondInput(LoopModel* L, const LoopModel& other) {
  if (other.num_states() != L->num_states() || other.num_rows() != L->num_rows() ||
      other.num_inputs() != L->num_inputs() || other.elements.size() != L->elements.size() ||
      other.discrete != L->discrete)
    throw std::invalid_argument("AddSecondInput: the two loops differ in size");
  if (other.two_inputs()) throw std::invalid_argument("AddSecondInput: the other loop already has two inputs");
  L->b0_2 = other.b0;
  L->du_2 = other.du;
  L->d0_2 = other.d0;
  L->d1_2 = other.d1;
  for (size_t j = 0; j < L->elements.size(); ++j) {
    L->elements[j].d_2 = other.elements[j].d;
    L->elements[j].d1_2 = other.elements[j].d1;
  }
}

void AugmentedPlant(const plant::StateSpace& plant, const ControllerStructure& s, Eigen::MatrixXd* A,
                    Eigen::MatrixXd* B) {
  const int n = plant.num_states(), ni = s.num_integrators();
  const bool discrete = plant.is_discrete();
  const double h = discrete ? *plant.sample_time_s : 1.0;
  *A = Eigen::MatrixXd::Zero(n + ni, n + ni);
  *B = Eigen::MatrixXd::Zero(n + ni, plant.num_inputs());
  A->topLeftCorner(n, n) = plant.A;
  B->topRows(n) = plant.B;
  for (int a = 0; a < ni; ++a) {
    A->block(n + a, 0, 1, n) = h * plant.C.row(s.integral_outputs[a]);
    if (discrete) (*A)(n + a, n + a) = 1;
    B->row(n + a) = h * plant.D.row(s.integral_outputs[a]);
  }
}

Eigen::MatrixXd ClosedLoopMatrix(const plant::StateSpace& plant, const ControllerStructure& s,
                                 const Eigen::MatrixXd& K) {
  // The loop's own state matrix (inactive integrators left out, as BuildLoop does).
  const LoopModel L = BuildLoop(plant, s, K, InputChannel{ChannelKind::kActuator, 0});
  Eigen::MatrixXd Acl;
  L.Linear(&Acl, nullptr, nullptr, nullptr);
  return Acl;
}

bool StablePole(std::complex<double> z, bool discrete) {
  if (!std::isfinite(z.real()) || !std::isfinite(z.imag())) return false;
  return discrete ? std::abs(z) < 1 - kStabilityMargin : z.real() < -kStabilityMargin * std::max(1.0, std::abs(z));
}

PoleReport ClosedLoopPoles(const plant::StateSpace& plant, const ControllerStructure& s,
                           const Eigen::MatrixXd& K) {
  const Eigen::MatrixXd Acl = ClosedLoopMatrix(plant, s, K);
  const Eigen::VectorXcd eigenvalues = Eigenvalues(Acl);
  PoleReport r;
  r.spectral_abscissa = -INFINITY;
  for (Eigen::Index i = 0; i < Acl.rows(); ++i) {
    const std::complex<double> z = eigenvalues(i);
    r.poles.push_back(z);
    const std::complex<double> sp = plant.is_discrete() ? std::log(z) / *plant.sample_time_s : z;
    const double wn = std::abs(sp);
    r.natural_frequencies_rad_s.push_back(wn);
    r.damping_ratios.push_back(wn > 0 ? -sp.real() / wn : 1.0);
    r.spectral_abscissa = std::max(r.spectral_abscissa, sp.real());
    r.spectral_radius = std::max(r.spectral_radius, std::abs(z));
  }
  // Sort: by real part, then imaginary part, so reports are reproducible.
  std::vector<size_t> idx(r.poles.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) {
    if (r.poles[a].real() != r.poles[b].real()) return r.poles[a].real() < r.poles[b].real();
    return r.poles[a].imag() > r.poles[b].imag();
  });
  PoleReport sorted = r;
  for (size_t i = 0; i < idx.size(); ++i) {
    sorted.poles[i] = r.poles[idx[i]];
    sorted.damping_ratios[i] = r.damping_ratios[idx[i]];
    sorted.natural_frequencies_rad_s[i] = r.natural_frequencies_rad_s[idx[i]];
  }
  sorted.stable = true;
  for (const auto& z : r.poles) sorted.stable = sorted.stable && StablePole(z, plant.is_discrete());
  return sorted;
}

}  // namespace gaintune::sim
