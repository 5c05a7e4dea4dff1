#include "gaintune/sim/simulator.h"
#include "gaintune/core/dense.h"

#include <cmath>
#include <complex>
#include <sstream>
#include <stdexcept>

#include "gaintune/core/vocabulary.h"
#include "core/kernels.h"

namespace gaintune {

template <>
const std::vector<VocabularyEntry<sim::Engine>>& VocabularyTable<sim::Engine>() {
  static const std::vector<VocabularyEntry<sim::Engine>> t = {
      {sim::Engine::kAuto, "auto", "exact for a linear loop, CVODE once an actuator limit is reached"},
      {sim::Engine::kExact, "exact", "matrix exponential over each input piece (linear loops)"},
      {sim::Engine::kCvode, "cvode", "SUNDIALS CVODE BDF with the analytic Jacobian and root finding"},
  };
  return t;
}
template <>
const char* VocabularyKind<sim::Engine>() {
  return "simulation engine";
}

}  // namespace gaintune

namespace gaintune::sim {

const char* ToString(Engine e) { return gaintune::ToString(e).data(); }  // the table's literals

Engine EngineFromString(const std::string& s) { return Parse<Engine>(s); }

void SimulationOptions::Validate() const {
  auto fail = [](const char* field, double v, const char* rule) {
    std::ostringstream os;
    os << "SimulationOptions::" << field << " = " << v << " must be " << rule;
    throw std::invalid_argument(os.str());
  };
  if (!(std::isfinite(horizon_s) && horizon_s > 0)) fail("horizon_s", horizon_s, "> 0");
  if (!(std::isfinite(output_step_s) && output_step_s > 0)) fail("output_step_s", output_step_s, "> 0");
  if (output_step_s > horizon_s) fail("output_step_s", output_step_s, "<= horizon_s");
  if (!(rtol > 0 && rtol <= 1e-2)) fail("rtol", rtol, "in (0, 1e-2]");
  if (!(std::isfinite(atol) && atol > 0)) fail("atol", atol, "> 0");
  if (max_steps <= 0) fail("max_steps", static_cast<double>(max_steps), "> 0");
  if (max_total_steps <= 0) fail("max_total_steps", static_cast<double>(max_total_steps), "> 0");
  if (max_steps_per_breakpoint < 0) fail("max_steps_per_breakpoint", static_cast<double>(max_steps_per_breakpoint), ">= 0");
  if (!(max_wall_time_s > 0)) fail("max_wall_time_s", max_wall_time_s, "> 0");
}

long CvodeStepBound(const road::Signal& input, const SimulationOptions& options, const road::Signal* second) {
  long breakpoints = 0;
  for (const auto& p : input.pieces())
    if (p.start_s > 0 && p.start_s < options.horizon_s) ++breakpoints;
  if (second)
    for (const auto& p : second->pieces())
      if (p.start_s > 0 && p.start_s < options.horizon_s) ++breakpoints;
  const double bound = static_cast<double>(options.max_total_steps) +
                       static_cast<double>(options.max_steps_per_breakpoint) * static_cast<double>(breakpoints);
  return bound >= 9e18 ? static_cast<long>(9e18) : static_cast<long>(bound);
}

double CvodeStepEstimate(const LoopModel& model, const road::Signal& input, const SimulationOptions& options) {
  if (model.discrete || model.num_states() == 0) return 0;
  Eigen::MatrixXd Acl;
  Eigen::VectorXd bcl;
  model.Linear(&Acl, &bcl, nullptr, nullptr);
  if (!Acl.allFinite() || !bcl.allFinite()) return INFINITY;
  const double T = options.horizon_s;
  const double decades = std::log(1 / options.rtol);  // e-folds a mode lasts above the tolerance
  double steps = 0;
  bool converged = false;
  const Eigen::VectorXcd eigenvalues = Eigenvalues(Acl, &converged);
  if (!converged) return 0;  // no estimate: the run's own bounds apply
  for (Eigen::Index i = 0; i < Acl.rows(); ++i) {
    const std::complex<double> z = eigenvalues(i);
    const double lasts = z.real() < 0 ? std::min(T, decades / -z.real()) : T;
    steps = std::max(steps, std::abs(z.imag()) * lasts);
  }
  // Sinusoidal input pieces: the right-hand side oscillates with them, and CVODE resolves them
  // whatever the size of the response (a 1e15 Hz sine whose response is below atol still takes
  // its steps).
  const auto& pieces = input.pieces();
  double forced = 0;  // pieces are disjoint in time: their steps add up
  for (size_t p = 0; p < pieces.size(); ++p) {
    const road::SignalPiece& pc = pieces[p];
    if (pc.amplitude == 0 || pc.omega == 0 || pc.start_s >= T) continue;
    const double end = p + 1 < pieces.size() ? std::min(pieces[p + 1].start_s, T) : T;
    forced += std::abs(pc.omega) * (end - pc.start_s);
  }
  return std::max(steps, forced);
}

int Trajectory::RowIndex(int row) const {
  if (rows.empty()) return row >= 0 && row < Y.rows() ? row : -1;
  for (size_t i = 0; i < rows.size(); ++i)
    if (rows[i] == row) return static_cast<int>(i);
  return -1;
}

void OutputSelection::Validate(const LoopModel& model) const {
  for (size_t i = 0; i < rows.size(); ++i) {
    if (rows[i] < 0 || rows[i] >= model.num_rows())
      throw std::invalid_argument("OutputSelection::rows[" + std::to_string(i) + "] = " + std::to_string(rows[i]) +
                                  " must be a row of the loop (0.." + std::to_string(model.num_rows() - 1) + ")");
    for (size_t j = 0; j < i; ++j)
      if (rows[j] == rows[i])
        throw std::invalid_argument("OutputSelection::rows[" + std::to_string(i) + "] = " + std::to_string(rows[i]) +
                                    " must not repeat rows[" + std::to_string(j) + "]");
  }
}

namespace {

// X += v r^T as plain column loops: Eigen's outer product on dynamic sizes costs several times
// these few multiply-adds.
void AddRank1(Eigen::MatrixXd* X, const Eigen::VectorXd& v, const Eigen::VectorXd& r) {
  if (v.size() == 0 || (v.array() == 0).all()) return;
  const Eigen::Index n = X->rows(), K = X->cols();
  double* x = X->data();
  const double* vv = v.data();
  for (Eigen::Index k = 0; k < K; ++k, x += n) {
    const double rk = r(k);
    for (Eigen::Index i = 0; i < n; ++i) x[i] += vv[i] * rk;
  }
}

// X += v r' + w q' in one pass: x = (x + v_i r_k) + w_i q_k, the two AddRank1 calls' value
// (a term whose vector is zero is left out, as AddRank1 leaves it).
void AddRank2(Eigen::MatrixXd* X, const Eigen::VectorXd& v, const Eigen::VectorXd& r, const Eigen::VectorXd& w,
              const Eigen::VectorXd& q) {
  const bool use_v = v.size() != 0 && !(v.array() == 0).all(), use_w = w.size() != 0 && !(w.array() == 0).all();
  if (!use_v || !use_w) {
    AddRank1(X, v, r);
    AddRank1(X, w, q);
    return;
  }
  const Eigen::Index n = X->rows(), K = X->cols();
  double* x = X->data();
  const double *vv = v.data(), *ww = w.data();
  for (Eigen::Index k = 0; k < K; ++k, x += n) {
    const double rk = r(k), qk = q(k);
    for (Eigen::Index i = 0; i < n; ++i) {
      const double a = x[i] + vv[i] * rk;
      x[i] = a + ww[i] * qk;
    }
  }
}

Eigen::MatrixXd SelectRows(const Eigen::MatrixXd& M, const std::vector<int>& rows) {
  Eigen::MatrixXd out(static_cast<Eigen::Index>(rows.size()), M.cols());
  for (size_t i = 0; i < rows.size(); ++i) out.row(static_cast<Eigen::Index>(i)) = M.row(rows[i]);
  return out;
}

Eigen::VectorXd SelectEntries(const Eigen::VectorXd& v, const std::vector<int>& rows) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(rows.size()));
  for (size_t i = 0; i < rows.size(); ++i) out(static_cast<Eigen::Index>(i)) = v(rows[i]);
  return out;
}

// Whether the exact engine's linear run reached an actuator limit: the selective path leaves U
// unclamped (the linear force), the full path has xi.
bool ActuatorLimitReached(const LoopModel& model, const Trajectory& traj, bool selective) {
  if (!model.saturates()) return false;
  for (int i = 0; i < model.num_inputs(); ++i) {
    const double peak = selective ? traj.U.row(i).cwiseAbs().maxCoeff()
                                  : (model.Cu.row(i) * traj.xi + model.du(i) * traj.s.transpose()).cwiseAbs().maxCoeff();
    if (peak > model.umax(i)) return true;
  }
  return false;
}

}  // namespace

void FillOutputs(const LoopModel& model, Trajectory* traj, const OutputSelection* selection) {
  const int K = traj->num_samples();
  const int m = model.num_inputs();
  const bool all = selection == nullptr;
  const bool control = all || selection->control || model.nonlinear();
  traj->rows = all ? std::vector<int>{} : selection->rows;
  // The selected rows (copies only when selecting; the full path uses the model's own).
  Eigen::MatrixXd C0s, Dus;
  Eigen::VectorXd d0s, d1s, d0s_2, d1s_2;
  const bool two = model.two_inputs();
  if (two && (traj->s2.size() != K || traj->ds2.size() != K))
    throw std::invalid_argument("FillOutputs: a loop with two inputs needs Trajectory::s2 and ds2");
  if (!all) {
    C0s = SelectRows(model.C0, selection->rows);
    Dus = SelectRows(model.Du, selection->rows);
    d0s = SelectEntries(model.d0, selection->rows);
    d1s = SelectEntries(model.d1, selection->rows);
    if (two) {
      d0s_2 = SelectEntries(model.d0_2, selection->rows);
      d1s_2 = SelectEntries(model.d1_2, selection->rows);
    }
  }
  Eigen::MatrixXd Dws;
  if (!all && model.has_elements()) Dws = SelectRows(model.Dw, selection->rows);
  const Eigen::MatrixXd& Dw = all ? model.Dw : Dws;
  const Eigen::MatrixXd& C0 = all ? model.C0 : C0s;
  const Eigen::MatrixXd& Du = all ? model.Du : Dus;
  const Eigen::VectorXd& d0 = all ? model.d0 : d0s;
  const Eigen::VectorXd& d1 = all ? model.d1 : d1s;
  const Eigen::VectorXd& d0_2 = all ? model.d0_2 : d0s_2;
  const Eigen::VectorXd& d1_2 = all ? model.d1_2 : d1s_2;
  if (control) {
    traj->U.resize(m, K);
    traj->U.noalias() = model.Cu * traj->xi;
    AddRank1(&traj->U, model.du, traj->s);
    if (two) AddRank1(&traj->U, model.du_2, traj->s2);
  } else {
    traj->U.resize(0, 0);
  }
  traj->Y.resize(C0.rows(), K);
  if (model.nonlinear()) {
    if (model.saturates())
      for (int i = 0; i < m; ++i)
        traj->U.row(i) = traj->U.row(i).cwiseMax(-model.umax(i)).cwiseMin(model.umax(i));
    kernels::Product(C0, traj->xi, traj->Y);
    kernels::Product(Du, traj->U, traj->Y, true);
    AddRank1(&traj->Y, d0, traj->s);
    if (two) AddRank1(&traj->Y, d0_2, traj->s2);
    // Force elements: Y += Dw (g(v) - v), v from the state, the limited force and the input.
    for (int j = 0; j < static_cast<int>(model.elements.size()); ++j) {
      const LoopElement& e = model.elements[j];
      Eigen::RowVectorXd v = e.c * traj->xi;
      v.noalias() += e.eu * traj->U;
      v += e.d * traj->s.transpose() + e.d1 * traj->ds.transpose();
      if (two) v += e.d_2 * traj->s2.transpose() + e.d1_2 * traj->ds2.transpose();
      const Eigen::RowVectorXd corr = v.cwiseMax(e.lo).cwiseMin(e.hi) - v;
      if ((corr.array() != 0).any()) traj->Y.noalias() += Dw.col(j) * corr;
    }
  } else {
    // Linear: Y = (C0 + Du Cu) xi + (d0 + Du du) s + d1 s', one product over the samples.
    const Eigen::MatrixXd Ccl = C0 + Du * model.Cu;
    const Eigen::VectorXd dcl = d0 + Du * model.du;
    kernels::Product(Ccl, traj->xi, traj->Y);
    if (two) {
      AddRank1(&traj->Y, dcl, traj->s);
      const Eigen::VectorXd dcl_2 = d0_2 + Du * model.du_2;
      AddRank1(&traj->Y, dcl_2, traj->s2);
    } else {
      AddRank2(&traj->Y, dcl, traj->s, d1, traj->ds);  // the d1 s' term below, in the same pass
      return;
    }
  }
  AddRank1(&traj->Y, d1, traj->ds);
  if (two) AddRank1(&traj->Y, d1_2, traj->ds2);
}

SimulationStatus Simulator::Simulate(const LoopModel& model, const road::Signal& input,
                                     const SimulationOptions& options, Trajectory* traj,
                                     const OutputSelection* selection, const road::Signal* second) {
  if (selection) selection->Validate(model);
  if (model.two_inputs() || second || model.has_hydraulics()) {
    // Two inputs (a half car's two roads in one run), or a hydraulic actuator: CVODE only (the
    // exact engine refuses such a loop with its reason).
    if (options.engine == Engine::kExact && !model.discrete) return exact_.Simulate(model, input, options, traj, selection);
    return cvode_.Simulate(model, input, options, traj, selection, second);
  }
  if (model.has_elements() && !model.discrete) {
    // Force elements: the exact engine's linear run is the answer while every element stays
    // within its bounds and no actuator limit is reached; it runs on the whole state (its
    // selective path has no element values), then the selection is read off.
    if (options.engine == Engine::kCvode) return cvode_.Simulate(model, input, options, traj, selection);
    SimulationStatus st = exact_.Simulate(model, input, options, traj, nullptr);
    if (!st.ok) return st;
    std::string reached;
    if (ActuatorLimitReached(model, *traj, /*selective=*/false)) reached = "the actuator limit";
    for (const LoopElement& e : model.elements) {
      if (!reached.empty()) break;
      const Eigen::RowVectorXd v = traj->Y.row(e.row);  // Y holds v on an element's own row
      if (v.maxCoeff() > e.hi || v.minCoeff() < e.lo) reached = "the bound of force element " + e.name;
    }
    if (reached.empty()) {
      if (selection) FillOutputs(model, traj, selection);
      st.element_clipped_time_s.assign(model.elements.size(), 0.0);
      return st;
    }
    if (options.engine == Engine::kExact) {
      st.ok = false;
      st.message = reached + " is reached: the loop is nonlinear and needs engine cvode";
      return st;
    }
    return cvode_.Simulate(model, input, options, traj, selection);
  }
  if (model.discrete || options.engine == Engine::kExact || !model.saturates()) {
    if (options.engine == Engine::kCvode && !model.discrete)
      return cvode_.Simulate(model, input, options, traj, selection);
    SimulationStatus st = exact_.Simulate(model, input, options, traj, selection);
    if (!st.ok || model.discrete || !model.saturates()) return st;
    // Exact engine on a loop with a limit: valid only when the limit is never reached.
    if (!ActuatorLimitReached(model, *traj, selection != nullptr)) return st;
    if (options.engine == Engine::kExact) {
      st.ok = false;
      st.message = "the actuator limit is reached: the loop is nonlinear and needs engine cvode";
      return st;
    }
  }
  return cvode_.Simulate(model, input, options, traj, selection);
}

}  // namespace gaintune::sim
