// CVODE (from CVODES, SUNDIALS 6.4) engine: BDF, dense direct solver with the analytic Jacobian.
// The input pieces are integrated one at a time (tstop at each breakpoint, CVodeReInit after it,
// because the right-hand side jumps there). With actuator limits each actuator is in a mode
// (free, at +limit, at -limit); the right-hand side of a mode is linear and smooth, and the
// switches are located by CVODE's root finding on u_lin -/+ limit, followed by CVodeReInit.
// The plant's force elements (LoopElement: tyre contact, bump stops) have modes the same way
// (free, at hi, at lo), with roots on v - hi and v - lo. A hydraulic actuator's pressure has a
// genuinely nonlinear right-hand side (LoopHydraulic: the valve's square-root flow), with its
// Jacobian at the current state and a root (and restart) where its spool crosses its centre.
// CVODE steps on its own (CV_ONE_STEP); the output grid is read off its interpolating
// polynomial after each step.
#include <chrono>
#include <cmath>
#include <sstream>
#include <vector>

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "gaintune/sim/simulator.h"

namespace gaintune::sim {

struct CvodeSimulator::Impl {
  SUNContext ctx = nullptr;
  void* mem = nullptr;
  N_Vector y = nullptr;
  SUNMatrix J = nullptr;
  SUNLinearSolver LS = nullptr;
  int N = -1;
  int nroots = -1;

  // Per call.
  const LoopModel* model = nullptr;
  const road::SignalPiece* piece = nullptr;
  const road::SignalPiece* piece2 = nullptr;  // the second input's (two-input loops), else null
  std::vector<int> mode;   // 0 free, +1 at +limit, -1 at -limit
  std::vector<int> emode;  // per force element: 0 free, +1 at hi, -1 at lo
  std::vector<double> clipped_since, clipped_time;  // per element: start of its bound mode, total
  bool missed = false;     // a grid sample of a free element lies beyond its bound
  Eigen::VectorXd u, f;
  Eigen::RowVectorXd grad;  // Jacobian row of an element's v
  Eigen::MatrixXd Jm;
  std::vector<N_Vector> dky;  // derivatives of the interpolating polynomial at a step's end

  ~Impl() { Free(); }
  void Free() {
    for (N_Vector v : dky) N_VDestroy(v);
    dky.clear();
    if (mem) CVodeFree(&mem);
    if (LS) SUNLinSolFree(LS);
    if (J) SUNMatDestroy(J);
    if (y) N_VDestroy(y);
    if (ctx) SUNContext_Free(&ctx);
    mem = nullptr; LS = nullptr; J = nullptr; y = nullptr; ctx = nullptr;
    N = -1;
    nroots = -1;
  }

  double Input(double t) const { return road::PieceValue(*piece, t); }
  double InputRate(double t) const { return road::PieceDerivative(*piece, t); }
  double Input2(double t) const { return piece2 ? road::PieceValue(*piece2, t) : 0.0; }
  double InputRate2(double t) const { return piece2 ? road::PieceDerivative(*piece2, t) : 0.0; }
  // The linear control of actuator i at (x, t), before its limit.
  double LinearControl(int i, const Eigen::Map<const Eigen::VectorXd>& xv, double t) const {
    const LoopModel& L = *model;
    double ulin = L.Cu.row(i).dot(xv) + L.du(i) * Input(t);
    if (piece2) ulin += L.du_2(i) * Input2(t);
    return ulin;
  }

  // The inputs at t: s, s', and the second input's s2, s2' (0 with one input).
  struct Inputs {
    double s, ds, s2, ds2;
  };
  Inputs InputsAt(double t) const { return {Input(t), InputRate(t), Input2(t), InputRate2(t)}; }

  // Linear value v of element j at (x, t), with u = Control(x, t) already computed.
  double ElementValue(int j, const Eigen::Map<const Eigen::VectorXd>& xv, const Inputs& in) const {
    const LoopElement& e = model->elements[j];
    double v = e.c.dot(xv) + e.d * in.s + e.d1 * in.ds;
    if (piece2) v += e.d_2 * in.s2 + e.d1_2 * in.ds2;
    if (e.eu.size()) v += e.eu.dot(u);
    return v;
  }

  // Element j enters mode md at time t: the time it spends at a bound is summed between the
  // located switches (root finding), not between samples.
  void SetElementMode(int j, int md, double t) {
    if (md == emode[j]) return;
    if (emode[j] != 0) clipped_time[j] += t - clipped_since[j];
    if (md != 0) clipped_since[j] = t;
    emode[j] = md;
  }

  void Control(const double* x, double t) {
    const LoopModel& L = *model;
    Eigen::Map<const Eigen::VectorXd> xv(x, L.num_states());
    u.noalias() = L.Cu * xv;
    u += L.du * Input(t);
    if (piece2) u += L.du_2 * Input2(t);
    for (int i = 0; i < L.num_inputs(); ++i)
      if (mode[i] != 0) u(i) = mode[i] * L.umax(i);
  }

  static int Rhs(sunrealtype t, N_Vector yv, N_Vector ydot, void* data) {
    auto* self = static_cast<Impl*>(data);
    const LoopModel& L = *self->model;
    const double* x = N_VGetArrayPointer(yv);
    self->Control(x, t);
    Eigen::Map<const Eigen::VectorXd> xv(x, L.num_states());
    Eigen::Map<Eigen::VectorXd> dv(N_VGetArrayPointer(ydot), L.num_states());
    dv.noalias() = L.A0 * xv;
    dv.noalias() += L.Bu * self->u;
    dv += L.b0 * self->Input(t);
    if (self->piece2) dv += L.b0_2 * self->Input2(t);
    for (const LoopHydraulic& h : L.hydraulics)
      dv(h.pressure_state) += h.Correction(x[h.spool_state], x[h.pressure_state]);
    if (L.has_elements()) {
      const Inputs in = self->InputsAt(t);
      for (int j = 0; j < static_cast<int>(L.elements.size()); ++j) {
        const int md = self->emode[j];
        if (md == 0) continue;
        const double v = self->ElementValue(j, xv, in);
        const double bound = md > 0 ? L.elements[j].hi : L.elements[j].lo;
        dv += L.Bw.col(j) * (bound - v);
      }
    }
    return 0;
  }

  static int Jac(sunrealtype, N_Vector yv, N_Vector, SUNMatrix Jmat, void* data, N_Vector, N_Vector,
                 N_Vector) {
    auto* self = static_cast<Impl*>(data);
    const LoopModel& L = *self->model;
    const int n = L.num_states();
    Eigen::Map<Eigen::MatrixXd> Jv(SUNDenseMatrix_Data(Jmat), n, n);
    Jv = L.A0;
    const double* x = N_VGetArrayPointer(yv);
    for (const LoopHydraulic& h : L.hydraulics) {
      double d_xv = 0, d_PL = 0;
      h.CorrectionGradient(x[h.spool_state], x[h.pressure_state], &d_xv, &d_PL);
      Jv(h.pressure_state, h.spool_state) += d_xv;
      Jv(h.pressure_state, h.pressure_state) += d_PL;
    }
    for (int i = 0; i < L.num_inputs(); ++i)
      if (self->mode[i] == 0) Jv.noalias() += L.Bu.col(i) * L.Cu.row(i);
    // An element at a bound: xi' += Bw_j (bound - v), so J -= Bw_j dv/dxi with
    // dv/dxi = c + eu du/dxi (du/dxi = Cu rows of the free actuators).
    for (int j = 0; j < static_cast<int>(L.elements.size()); ++j) {
      if (self->emode[j] == 0) continue;
      const LoopElement& e = L.elements[j];
      self->grad = e.c;
      for (int i = 0; i < L.num_inputs(); ++i)
        if (self->mode[i] == 0 && e.eu(i) != 0) self->grad += e.eu(i) * L.Cu.row(i);
      Jv.noalias() -= L.Bw.col(j) * self->grad;
    }
    return 0;
  }

  static int Roots(sunrealtype t, N_Vector yv, sunrealtype* g, void* data) {
    auto* self = static_cast<Impl*>(data);
    const LoopModel& L = *self->model;
    Eigen::Map<const Eigen::VectorXd> xv(N_VGetArrayPointer(yv), L.num_states());
    const int nsat = L.saturates() ? L.num_inputs() : 0;
    for (int i = 0; i < nsat; ++i) {
      const double ulin = self->LinearControl(i, xv, t);
      g[2 * i] = ulin - L.umax(i);
      g[2 * i + 1] = ulin + L.umax(i);
    }
    if (L.has_elements()) {
      self->Control(N_VGetArrayPointer(yv), t);
      const Inputs in = self->InputsAt(t);
      for (int j = 0; j < static_cast<int>(L.elements.size()); ++j) {
        const LoopElement& e = L.elements[j];
        const double v = self->ElementValue(j, xv, in);
        // An infinite bound is never reached: a constant root function.
        g[2 * nsat + 2 * j] = std::isfinite(e.hi) ? v - e.hi : -1.0;
        g[2 * nsat + 2 * j + 1] = std::isfinite(e.lo) ? v - e.lo : 1.0;
      }
    }
    // A hydraulic spool through its centre: the pressure's right-hand side has a kink there.
    const int base = 2 * nsat + 2 * static_cast<int>(L.elements.size());
    for (size_t k = 0; k < L.hydraulics.size(); ++k) g[base + static_cast<int>(k)] = xv(L.hydraulics[k].spool_state);
    return 0;
  }

  static void Silent(int, const char*, const char*, char*, void*) {}

  // Mode from the unsaturated control at (t, x): used at the start and after every jump.
  // Returns whether a force element's mode changed (a switch at an input breakpoint: the wheel
  // lifts off when the road's slope drops, not at a root).
  bool ModesFromState(double t) {
    bool changed = false;
    const LoopModel& L = *model;
    Eigen::Map<const Eigen::VectorXd> xv(N_VGetArrayPointer(y), L.num_states());
    if (L.saturates())
      for (int i = 0; i < L.num_inputs(); ++i) {
        const double ulin = LinearControl(i, xv, t);
        mode[i] = ulin > L.umax(i) ? 1 : (ulin < -L.umax(i) ? -1 : 0);
      }
    if (L.has_elements()) {
      Control(N_VGetArrayPointer(y), t);
      const Inputs in = InputsAt(t);
      for (int j = 0; j < static_cast<int>(L.elements.size()); ++j) {
        const double v = ElementValue(j, xv, in);
        const int md = v > L.elements[j].hi ? 1 : (v < L.elements[j].lo ? -1 : 0);
        changed = changed || md != emode[j];
        SetElementMode(j, md, t);
      }
    }
    return changed;
  }

  // Modes after a root: the rising / falling crossing of each bound.
  static void Switch(const int* found, int* md) {
    const int up = found[0], lo = found[1];
    if (up > 0) *md = 1;
    else if (up < 0 && *md == 1) *md = 0;
    if (lo < 0) *md = -1;
    else if (lo > 0 && *md == -1) *md = 0;
  }
};

namespace {
std::string Call(const char* name, int flag) {
  std::ostringstream os;
  os << name << " returned " << flag << " (" << CVodeGetReturnFlagName(flag) << ")";
  return os.str();
}
}  // namespace

CvodeSimulator::CvodeSimulator() : impl_(std::make_unique<Impl>()) {}
CvodeSimulator::~CvodeSimulator() = default;

SimulationStatus CvodeSimulator::Simulate(const LoopModel& model, const road::Signal& input,
                                          const SimulationOptions& options, Trajectory* traj,
                                          const OutputSelection* selection, const road::Signal* second) {
  SimulationStatus st = Run(model, input, second, options, traj, selection, 0.0);
  // A switch CVODE stepped over (an excursion beyond a bound shorter than a step): run again
  // with steps no longer than a quarter of the output step, so that every switch the output
  // grid can show is located.
  if (st.ok && impl_->missed) {
    const long first = st.steps;
    st = Run(model, input, second, options, traj, selection, 0.25 * options.output_step_s);
    st.steps += first;
    st.rerun_for_switches = true;
  }
  return st;
}

SimulationStatus CvodeSimulator::Run(const LoopModel& model, const road::Signal& input, const road::Signal* second,
                                     const SimulationOptions& options, Trajectory* traj,
                                     const OutputSelection* selection, double max_step) {
  options.Validate();
  SimulationStatus st;
  st.engine = "cvode";
  Impl& im = *impl_;
  int K = 0;                // grid samples, once the grid is made
  int filled = 0;           // grid samples 0..filled are done
  bool grid_ready = false;
  // s, ds and the outputs on the grid (a failed run: NaN after the last sample reached, so the
  // trajectory a caller writes shows where the run stopped).
  auto finish = [&]() {
    traj->s.resize(K);
    traj->ds.resize(K);
    for (int k = 0; k < K; ++k) {
      traj->s(k) = input.Value(traj->t(k));
      traj->ds(k) = input.Derivative(traj->t(k));
    }
    if (second) {
      traj->s2.resize(K);
      traj->ds2.resize(K);
      for (int k = 0; k < K; ++k) {
        traj->s2(k) = second->Value(traj->t(k));
        traj->ds2(k) = second->Derivative(traj->t(k));
      }
    } else {
      traj->s2.resize(0);
      traj->ds2.resize(0);
    }
    FillOutputs(model, traj, selection);
  };
  auto fail = [&](const std::string& msg, int flag, double t) {
    st.ok = false;
    st.message = msg;
    st.flag = flag;
    st.failed_at_s = t;
    if (grid_ready) {
      traj->xi.rightCols(K - filled - 1).setConstant(NAN);
      finish();
    }
    return st;
  };
  if (model.discrete) return fail("CVODE integrates continuous-time loops only", 0, 0);
  if (model.two_inputs() != (second != nullptr))
    return fail(model.two_inputs() ? "a loop with two inputs needs its second input signal"
                                   : "a second input signal given to a loop with one input", 0, 0);
  const int N = model.num_states();
  const int nsat = model.saturates() ? model.num_inputs() : 0;
  const int nelem = static_cast<int>(model.elements.size());
  const int nhyd = static_cast<int>(model.hydraulics.size());
  const int nroots = 2 * nsat + 2 * nelem + nhyd;
  int flag = 0;

  if (im.N != N) {
    im.Free();
    if ((flag = SUNContext_Create(nullptr, &im.ctx)) != 0) return fail(Call("SUNContext_Create", flag), flag, 0);
    im.y = N_VNew_Serial(N, im.ctx);
    im.J = SUNDenseMatrix(N, N, im.ctx);
    if (!im.y || !im.J) return fail("N_VNew_Serial / SUNDenseMatrix failed", 0, 0);
    im.LS = SUNLinSol_Dense(im.y, im.J, im.ctx);
    im.mem = CVodeCreate(CV_BDF, im.ctx);
    if (!im.LS || !im.mem) return fail("SUNLinSol_Dense / CVodeCreate failed", 0, 0);
    N_VConst(0.0, im.y);
    if ((flag = CVodeInit(im.mem, Impl::Rhs, 0.0, im.y)) != CV_SUCCESS) return fail(Call("CVodeInit", flag), flag, 0);
    if ((flag = CVodeSetErrHandlerFn(im.mem, Impl::Silent, nullptr)) != CV_SUCCESS) return fail(Call("CVodeSetErrHandlerFn", flag), flag, 0);
    if ((flag = CVodeSetUserData(im.mem, &im)) != CV_SUCCESS) return fail(Call("CVodeSetUserData", flag), flag, 0);
    if ((flag = CVodeSetLinearSolver(im.mem, im.LS, im.J)) != CV_SUCCESS) return fail(Call("CVodeSetLinearSolver", flag), flag, 0);
    if ((flag = CVodeSetJacFn(im.mem, Impl::Jac)) != CV_SUCCESS) return fail(Call("CVodeSetJacFn", flag), flag, 0);
    im.N = N;
    im.nroots = -1;
  }
  im.model = &model;
  im.mode.assign(model.num_inputs(), 0);
  im.emode.assign(nelem, 0);
  im.clipped_since.assign(nelem, 0.0);
  im.clipped_time.assign(nelem, 0.0);
  im.missed = false;
  im.u.resize(model.num_inputs());

  const double scale = std::max(second ? std::max(input.MaxAbs(), second->MaxAbs()) : input.MaxAbs(), 1e-300);
  const double atol = options.atol * (std::isfinite(scale) ? scale : 1.0);
  const auto& pieces = input.pieces();
  const int P = static_cast<int>(pieces.size());
  int piece = input.PieceAt(0);
  im.piece = &pieces[piece];
  // The second input's pieces: its breakpoints are the run's too.
  const std::vector<road::SignalPiece>* pieces2 = second ? &second->pieces() : nullptr;
  const int P2 = second ? static_cast<int>(pieces2->size()) : 0;
  int piece2 = second ? second->PieceAt(0) : -1;
  im.piece2 = second ? &(*pieces2)[piece2] : nullptr;
  auto next_break = [&]() {
    double b = piece + 1 < P ? pieces[piece + 1].start_s : INFINITY;
    if (second && piece2 + 1 < P2) b = std::min(b, (*pieces2)[piece2 + 1].start_s);
    return b;
  };

  N_VConst(0.0, im.y);
  if ((flag = CVodeReInit(im.mem, 0.0, im.y)) != CV_SUCCESS) return fail(Call("CVodeReInit", flag), flag, 0);
  if ((flag = CVodeSStolerances(im.mem, options.rtol, atol)) != CV_SUCCESS) return fail(Call("CVodeSStolerances", flag), flag, 0);
  if ((flag = CVodeSetMaxNumSteps(im.mem, options.max_steps)) != CV_SUCCESS) return fail(Call("CVodeSetMaxNumSteps", flag), flag, 0);
  if ((flag = CVodeSetMaxStep(im.mem, max_step)) != CV_SUCCESS) return fail(Call("CVodeSetMaxStep", flag), flag, 0);
  if (im.nroots != nroots) {
    if ((flag = CVodeRootInit(im.mem, nroots, nroots ? Impl::Roots : nullptr)) != CV_SUCCESS)
      return fail(Call("CVodeRootInit", flag), flag, 0);
    im.nroots = nroots;
  }
  if (model.nonlinear()) im.ModesFromState(0.0);
  std::vector<int> rootsfound(std::max(nroots, 1));

  // Output grid, the same as the exact engine's.
  OutputGrid(options.horizon_s, options.output_step_s, &traj->t);
  K = static_cast<int>(traj->t.size());
  traj->xi.resize(N, K);
  traj->xi.col(0).setZero();
  grid_ready = true;
  const double eps = 1e-9 * options.output_step_s;

  double t = 0;
  // CVODE's step count starts again at every restart; st.steps sums it over restarts.
  long counted = 0;  // steps since the last restart already in st.steps
  auto add_steps = [&]() {
    long nst = 0;
    CVodeGetNumSteps(im.mem, &nst);
    st.steps += nst - counted;
    counted = nst;
  };
  auto restart = [&](double at) -> bool {
    counted = 0;
    if ((flag = CVodeReInit(im.mem, at, im.y)) != CV_SUCCESS) {
      fail(Call("CVodeReInit", flag), flag, at);
      return false;
    }
    return true;
  };
  // CVODE takes its own steps (CV_ONE_STEP); after each, the grid points it passed are read off
  // its interpolating polynomial. CVode(CV_NORMAL) per grid point would do the same
  // interpolation but cost a call with its checks per sample (about 0.2 us, more than a step of
  // a small loop when the grid is fine). The polynomial is evaluated from its derivatives at the
  // step's end, x(t) = sum_j x^(j)(t_n) (t - t_n)^j / j!, which is the same polynomial.
  std::vector<N_Vector>& dky = im.dky;
  auto fill_to = [&](double t_end) -> bool {
    if (filled + 1 >= K || traj->t(filled + 1) > t_end + eps) return true;
    int q = 0;
    if ((flag = CVodeGetLastOrder(im.mem, &q)) != CV_SUCCESS) {
      fail(Call("CVodeGetLastOrder", flag), flag, t_end);
      return false;
    }
    double tcur = t_end;
    CVodeGetCurrentTime(im.mem, &tcur);
    while (static_cast<int>(dky.size()) <= q) dky.push_back(N_VClone(im.y));
    for (int j = 0; j <= q; ++j)
      if ((flag = CVodeGetDky(im.mem, tcur, j, dky[j])) != CV_SUCCESS) {
        fail(Call("CVodeGetDky", flag), flag, t_end);
        return false;
      }
    while (filled + 1 < K && traj->t(filled + 1) <= t_end + eps) {
      ++filled;
      const double d = traj->t(filled) - tcur;
      double* x = traj->xi.col(filled).data();
      // Horner in d: (((c_q d / q + c_{q-1}) d / (q-1) + ...) d + c_0.
      const double* cq = N_VGetArrayPointer(dky[q]);
      for (int i = 0; i < N; ++i) x[i] = cq[i];
      for (int j = q - 1; j >= 0; --j) {
        const double* cj = N_VGetArrayPointer(dky[j]);
        const double f = d / (j + 1);
        for (int i = 0; i < N; ++i) x[i] = cj[i] + x[i] * f;
      }
      if (nelem > 0 && !im.missed) {
        // A free element beyond its bound at a sample: the excursion began and ended within one
        // step, so the root finding (signs at step ends) did not see it.
        Eigen::Map<const Eigen::VectorXd> xv(x, N);
        const double tk = traj->t(filled);
        im.Control(x, tk);
        const Impl::Inputs in = im.InputsAt(tk);
        for (int j = 0; j < nelem && !im.missed; ++j) {
          if (im.emode[j] != 0) continue;
          const LoopElement& e = model.elements[j];
          const double v = im.ElementValue(j, xv, in);
          // Strictly beyond, as FillOutputs clips the samples: dynamics and outputs agree.
          if (v > e.hi || v < e.lo) im.missed = true;
        }
      }
    }
    return true;
  };
  // The run's work bounds: every CVode call below takes one internal step (CV_ONE_STEP), so
  // counting calls counts steps over all pieces and restarts; the clock is read every 256.
  const auto started = std::chrono::steady_clock::now();
  long taken = 0;
  const long max_taken = CvodeStepBound(input, options, second);
  auto bound_reached = [&](double at) -> bool {
    std::string why;
    if (taken >= max_taken) {
      std::ostringstream os;
      os << "CVODE stopped at its work bound of " << max_taken
         << " steps (SimulationOptions::max_total_steps + max_steps_per_breakpoint x breakpoints) at t = " << at
         << " s of " << options.horizon_s << " s: the loop is too fast for CVODE over this horizon";
      why = os.str();
    } else if ((taken & 255) == 0 && taken > 0) {
      const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
      if (wall > options.max_wall_time_s) {
        std::ostringstream os;
        os << "CVODE stopped at its wall-time bound of " << options.max_wall_time_s
           << " s (SimulationOptions::max_wall_time_s) after " << taken << " steps at t = " << at << " s of "
           << options.horizon_s << " s";
        why = os.str();
      }
    }
    if (why.empty()) return false;
    st.steps = taken;
    st.work_bound_reached = true;
    fail(why, 0, at);
    return true;
  };
  // A linear loop glides over the knots of a piecewise-linear input where it is continuous and
  // sloped on both sides (a sampled road's): CVODE still stops there (tstop), but does not
  // restart, since the right-hand side is continuous and only its derivative jumps; the error
  // test cuts the step where the kink needs it. A restart begins again at order 1 with a tiny
  // step: a 1 ms sampled road cost about 10 steps per knot at rtol 1e-6 that way, gliding 6.
  // Every other knot restarts: next to a sinusoidal piece (a half-sine bump is 0 at both ends,
  // and a step grown long on the quiet road before it would pass over it), next to a constant
  // one (a step grown long on a quiet road, entering a ramp, fails its error test more often
  // than CVODE allows), and every knot of a nonlinear loop (a mode may change there).
  const bool glide = !model.nonlinear() && !second;
  auto continuous_at = [&](int i) {
    const road::SignalPiece &a = pieces[i - 1], &b = pieces[i];
    if (a.amplitude != 0 || b.amplitude != 0 || a.c1 == 0 || b.c1 == 0) return false;
    const double left = road::PieceValue(a, b.start_s), right = road::PieceValue(b, b.start_s);
    return std::abs(right - left) <= 1e-12 * scale;
  };
  // Enters the pieces that start at the breakpoint brk (of either input).
  auto enter = [&](double brk) {
    if (piece + 1 < P && pieces[piece + 1].start_s <= brk + eps) im.piece = &pieces[++piece];
    if (second && piece2 + 1 < P2 && (*pieces2)[piece2 + 1].start_s <= brk + eps) im.piece2 = &(*pieces2)[++piece2];
  };
  while (filled + 1 < K) {
    const double brk = next_break();
    if (brk <= t + eps) {
      // Cross a breakpoint: the input (and the mode) may jump.
      enter(brk);
      if (model.nonlinear() && im.ModesFromState(t)) ++st.element_switches;
      if (!(glide && continuous_at(piece)) && !restart(t)) return st;
      continue;
    }
    const double stop = std::min(brk, options.horizon_s);
    if ((flag = CVodeSetStopTime(im.mem, stop)) != CV_SUCCESS) return fail(Call("CVodeSetStopTime", flag), flag, t);
    double tret = t;
    if (bound_reached(t)) return st;
    ++taken;
    flag = CVode(im.mem, stop, im.y, &tret, CV_ONE_STEP);
    if (flag < 0) {
      add_steps();
      return fail(Call("CVode", flag), flag, tret);
    }
    if (flag == CV_ROOT_RETURN) {
      // Samples up to the switch come from the polynomial of the mode that was on.
      if (!fill_to(tret)) return st;
      if ((flag = CVodeGetRootInfo(im.mem, rootsfound.data())) != CV_SUCCESS) return fail(Call("CVodeGetRootInfo", flag), flag, tret);
      bool saturation = false, element = false;
      for (int i = 0; i < nsat; ++i) {
        if (rootsfound[2 * i] || rootsfound[2 * i + 1]) saturation = true;
        Impl::Switch(&rootsfound[2 * i], &im.mode[i]);
      }
      for (int j = 0; j < nelem; ++j) {
        if (rootsfound[2 * nsat + 2 * j] || rootsfound[2 * nsat + 2 * j + 1]) element = true;
        int md = im.emode[j];
        Impl::Switch(&rootsfound[2 * nsat + 2 * j], &md);
        im.SetElementMode(j, md, tret);
      }
      bool spool = false;
      for (int k = 0; k < nhyd; ++k)
        if (rootsfound[2 * nsat + 2 * nelem + k]) spool = true;
      if (saturation) ++st.saturation_switches;
      if (element) ++st.element_switches;
      if (spool) ++st.spool_reversals;
      add_steps();
      t = tret;
      if (!restart(t)) return st;
      continue;
    }
    if (!fill_to(tret)) return st;
    t = tret;
    if (std::abs(t - stop) <= eps) {
      add_steps();
      bool jump = true;
      if (stop == brk) {
        enter(brk);
        if (model.nonlinear() && im.ModesFromState(t)) ++st.element_switches;
        jump = !(glide && continuous_at(piece));
      }
      if (filled + 1 < K && jump && !restart(t)) return st;
    }
  }
  add_steps();  // since the last count (at the horizon stop: none)
  for (int j = 0; j < nelem; ++j) im.SetElementMode(j, 0, options.horizon_s);
  st.element_clipped_time_s = im.clipped_time;
  finish();
  return st;
}

}  // namespace gaintune::sim
