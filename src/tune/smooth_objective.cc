#include "tune/smooth_objective.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <stdexcept>


#include "gaintune/metrics/iso2631.h"
#include "gaintune/core/dense.h"
#include "gaintune/metrics/stationary.h"
#include "gaintune/road/iso8608.h"
#include "gaintune/sim/closed_loop.h"
#include "gaintune/sim/simulator.h"
#include "gaintune/tune/tuner.h"
#include "sim/grid_walk.h"

namespace gaintune::tune {
namespace {

using Quantity = SmoothObjective::Quantity;
using Kind = Quantity::Kind;

// A violation scale for bounds near zero, as Objective::Evaluate uses.
constexpr double kMinBoundScale = 1e-3;

bool IsStepShapeMetric(Metric m) {
  return m == Metric::kSettlingTime || m == Metric::kSettlingTimeStepRelative || m == Metric::kSettlingTimeAbsolute ||
         m == Metric::kOvershootPercent || m == Metric::kReboundPercent || m == Metric::kUndershootPercent ||
         m == Metric::kRiseTime || m == Metric::kSettlingMin || m == Metric::kSettlingMax;
}

// The derivative of the loop's feedback maps u = Cu xi + du s along each scaled variable:
// K_ij = K0_ij e^{x}, so dK/dx = K_ij e_i e_j'; Cu = -K on the active coordinates (integrators
// with a zero gain column left out, as BuildLoop does) and du = inj - K_x E1.
struct LoopDirections {
  std::vector<Eigen::MatrixXd> dCu;  // m x N each
  std::vector<Eigen::VectorXd> ddu;  // m each
};

LoopDirections Directions(const Problem& pb, const Eigen::MatrixXd& K, const std::vector<int>& free_index,
                          const sim::InputChannel& channel, int N) {
  const auto& plant = pb.plant;
  const int n = plant.num_states(), m = plant.num_inputs(), ni = pb.controller.num_integrators();
  std::vector<int> position(ni, -1);
  int active = 0;
  for (int j = 0; j < ni; ++j)
    if (K.col(n + j).cwiseAbs().maxCoeff() != 0) position[j] = active++;
  if (n + active != N) std::abort();  // BuildLoop's coordinates changed: an internal invariant
  Eigen::VectorXd e1 = Eigen::VectorXd::Zero(n);
  if (channel.kind == sim::ChannelKind::kDisturbance) e1 = plant.E1.col(channel.index);
  LoopDirections d;
  for (int idx : free_index) {
    const int i = idx % m, j = idx / m;
    const double f = K(i, j);
    Eigen::MatrixXd dCu = Eigen::MatrixXd::Zero(m, N);
    Eigen::VectorXd ddu = Eigen::VectorXd::Zero(m);
    if (j < n) {
      dCu(i, j) = -f;
      ddu(i) = -f * e1(j);
    } else {
      dCu(i, n + position[j - n]) = -f;
    }
    d.dCu.push_back(std::move(dCu));
    d.ddu.push_back(std::move(ddu));
  }
  return d;
}

// Nominal and sensitivity trajectories of one scenario on the output grid.
struct Sensitivities {
  Eigen::VectorXd t, s, ds;
  Eigen::MatrixXd xi;   // N x K
  Eigen::MatrixXd dxi;  // (N P) x K: column k holds d xi_k / dx_p for p = 0..P-1, stacked
};

// One step of length h: e^{G h} (xi rows, N x Na) and its derivatives (P N x Na, stacked).
struct StepExponential {
  double h = 0, omega = 0;
  bool sinusoid = false;
  Eigen::MatrixXd T, dT;
};

// The exact engine's recursion (src/sim/exact_simulator.cc) step by step, with forward
// sensitivities. Returns false when the state is not finite.
bool Propagate(const sim::LoopModel& L, const std::vector<Eigen::MatrixXd>& dAcl,
               const std::vector<Eigen::VectorXd>& dbcl, const road::Signal& input,
               const sim::SimulationOptions& o, bool gradients, Sensitivities* S) {
  Eigen::MatrixXd Acl;
  Eigen::VectorXd bcl;
  L.Linear(&Acl, &bcl, nullptr, nullptr);
  const int N = static_cast<int>(Acl.rows());
  const int P = gradients ? static_cast<int>(dAcl.size()) : 0;
  const double dt = o.output_step_s;
  sim::OutputGrid(o.horizon_s, dt, &S->t);
  const int K = static_cast<int>(S->t.size());
  S->s.resize(K);
  S->ds.resize(K);
  for (int k = 0; k < K; ++k) {
    S->s(k) = input.pieces().empty() ? 0.0 : input.Value(S->t(k));
    S->ds(k) = input.pieces().empty() ? 0.0 : input.Derivative(S->t(k));
  }
  S->xi.setZero(N, K);
  S->dxi.setZero(static_cast<Eigen::Index>(N) * P, K);

  std::vector<StepExponential> cache;
  auto exponential = [&](double h, bool sinusoid, double omega) -> const StepExponential& {
    for (const auto& e : cache)
      if (e.h == h && e.sinusoid == sinusoid && e.omega == omega) return e;
    const int Na = sim::AugmentedInputSize(N, sinusoid);
    // The exact engine's generator: w = [xi; p; c1; a sin; a cos].
    Eigen::MatrixXd M;
    sim::InputGeneratorStep(Acl, bcl, h, sinusoid, omega, &M);
    StepExponential e;
    e.h = h;
    e.omega = omega;
    e.sinusoid = sinusoid;
    e.T = MatrixExponential(M).topRows(N);
    e.dT.resize(static_cast<Eigen::Index>(N) * P, Na);
    // Frechet derivative of exp at M in the direction dM: the top-right block of the
    // exponential of the block upper-triangular [[M, dM], [0, M]] (Van Loan 1978).
    Eigen::MatrixXd Z = Eigen::MatrixXd::Zero(2 * Na, 2 * Na);
    Z.topLeftCorner(Na, Na) = M;
    Z.bottomRightCorner(Na, Na) = M;
    for (int p = 0; p < P; ++p) {
      Z.topRightCorner(Na, Na).setZero();
      Z.block(0, Na, N, N) = dAcl[p] * h;
      Z.block(0, Na + N, N, 1) = dbcl[p] * h;
      if (sinusoid) Z.block(0, Na + N + 2, N, 1) = dbcl[p] * h;
      const Eigen::MatrixXd EZ = MatrixExponential(Z);
      e.dT.middleRows(static_cast<Eigen::Index>(p) * N, N) = EZ.block(0, Na, N, Na);
    }
    cache.push_back(std::move(e));
    return cache.back();
  };

  const auto& pieces = sim::walk::PiecesOrZero(input);
  Eigen::VectorXd xi = Eigen::VectorXd::Zero(N), w, dTw;
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(N, P), Dn(N, P);

  auto step = [&](double t, double h, int piece) {
    const road::SignalPiece& p = pieces[piece];
    const bool sinusoid = p.amplitude != 0;
    const StepExponential& e = exponential(h, sinusoid, sinusoid ? p.omega : 0.0);
    sim::walk::Augment(p, t, sinusoid, xi, &w);
    if (P > 0) {
      // d xi_{k+1} = E_xi d xi_k + dE w_k (the input states of w do not depend on K).
      dTw.noalias() = e.dT * w;
      Dn.noalias() = e.T.leftCols(N) * D;
      D = Dn + Eigen::Map<const Eigen::MatrixXd>(dTw.data(), N, P);
    }
    xi = e.T * w;
  };
  auto reached = [&](int k) {
    S->xi.col(k) = xi;
    if (P > 0) S->dxi.col(k) = Eigen::Map<const Eigen::VectorXd>(D.data(), static_cast<Eigen::Index>(N) * P);
    return true;
  };
  // The exact engine's steps (sim/grid_walk.h), here one grid step at a time.
  auto run = [&](int k, int L, int piece) {
    for (int j = k; j < k + L; ++j) {
      step(S->t(j), dt, piece);
      reached(j + 1);
    }
    return true;
  };
  sim::walk::WalkGrid(S->t, dt, pieces, input.pieces().empty() ? 0 : input.PieceAt(0), [](int) { return false; },
                      run, step, reached);
  return S->xi.allFinite() && S->dxi.allFinite();
}

// y_k = c xi_k + d s_k + d1 s'_k of one row and dy (P x K).
struct RowSignal {
  Eigen::RowVectorXd c;
  double d = 0, d1 = 0;
  std::vector<Eigen::RowVectorXd> dc;
  std::vector<double> dd;
};

void RowValues(const RowSignal& r, const Sensitivities& S, bool gradients, Eigen::VectorXd* y, Eigen::MatrixXd* dy) {
  const int K = static_cast<int>(S.t.size());
  const int N = static_cast<int>(S.xi.rows());
  *y = (r.c * S.xi).transpose() + r.d * S.s + r.d1 * S.ds;
  if (!gradients) return;
  const int P = static_cast<int>(r.dc.size());
  Eigen::MatrixXd DC(P, N), Cbig = Eigen::MatrixXd::Zero(P, static_cast<Eigen::Index>(N) * P);
  Eigen::VectorXd dd(P);
  for (int p = 0; p < P; ++p) {
    DC.row(p) = r.dc[p];
    Cbig.block(p, static_cast<Eigen::Index>(p) * N, 1, N) = r.c;
    dd(p) = r.dd[p];
  }
  dy->resize(P, K);
  dy->noalias() = DC * S.xi;
  dy->noalias() += Cbig * S.dxi;
  for (int k = 0; k < K; ++k) dy->col(k) += dd * S.s(k);
}

// Trapezoid weights of the grid: int f dt ~ sum_k c_k f_k.
Eigen::VectorXd TrapezoidWeights(const Eigen::VectorXd& t) {
  const Eigen::Index K = t.size();
  Eigen::VectorXd c = Eigen::VectorXd::Zero(K);
  for (Eigen::Index k = 0; k + 1 < K; ++k) {
    const double h = t(k + 1) - t(k);
    c(k) += 0.5 * h;
    c(k + 1) += 0.5 * h;
  }
  return c;
}

// KS over the samples +-v of several signals (rows of V, each K long; dV[r] is P x K).
double KreisselmeierSteinhauser(const std::vector<Eigen::VectorXd>& V, const std::vector<Eigen::MatrixXd>& dV,
                                bool gradients, Eigen::VectorXd* grad) {
  double vmax = 0;
  long count = 0;
  for (const auto& v : V) {
    vmax = std::max(vmax, v.cwiseAbs().maxCoeff());
    count += 2 * v.size();
  }
  // KS - max <= ln(count) / rho = kKsOverestimate (every sample at the max is the worst case).
  const double rho = std::log(static_cast<double>(count)) / kKsOverestimate;
  double Z = 0;
  for (const auto& v : V)
    for (Eigen::Index k = 0; k < v.size(); ++k)
      Z += std::exp(rho * (v(k) - vmax)) + std::exp(rho * (-v(k) - vmax));
  if (gradients) {
    grad->setZero(dV.empty() ? 0 : dV[0].rows());
    for (size_t r = 0; r < V.size(); ++r)
      for (Eigen::Index k = 0; k < V[r].size(); ++k) {
        const double wk = (std::exp(rho * (V[r](k) - vmax)) - std::exp(rho * (-V[r](k) - vmax))) / Z;
        if (wk != 0) *grad += wk * dV[r].col(k);
      }
  }
  return vmax + std::log(Z) / rho;
}

}  // namespace

int SmoothObjective::AddQuantity(const Quantity& q) {
  for (size_t i = 0; i < quantities_.size(); ++i)
    if (quantities_[i] == q) return static_cast<int>(i);
  quantities_.push_back(q);
  return static_cast<int>(quantities_.size()) - 1;
}

std::vector<std::string> SmoothObjective::ConstraintLabels() const {
  std::vector<std::string> out;
  for (int j : constraint_sources_) out.push_back(problem_.requirements.constraints[j].ref.Label());
  return out;
}

SmoothObjective::SmoothObjective(const Problem& problem, const Eigen::MatrixXd& K0, const std::vector<double>& bounds,
                                 const CandidateValue& at_K0)
    : problem_(problem), K0_(K0), free_index_(FreeGainEntries(K0)) {
  const auto& rq = problem.requirements;
  const auto& roles = problem.roles;
  if (rq.minmax)
    throw std::invalid_argument("RunIpopt: min-max objectives are not smooth; use an NLopt algorithm");
  auto scenario = [&](const std::string& name) {
    for (size_t i = 0; i < problem.scenarios.size(); ++i)
      if (problem.scenarios[i].name == name) return static_cast<int>(i);
    return -1;
  };
  // The surrogate of a metric, or false when there is none. scale: the KS scale.
  auto surrogate = [&](const MetricRef& ref, bool constraint, double scale, Quantity* q) {
    q->scenario = scenario(ref.scenario);
    q->control = false;
    q->scale = 1;
    const bool continuous = !problem.plant.is_discrete();
    if (!continuous) return false;
    const Metric m = ref.metric;
    if (m == Metric::kSpectralAbscissa) {
      q->kind = Kind::kAbscissa;
      q->scenario = -1;
      return true;
    }
    if (q->scenario < 0) return false;
    const Scenario& sc = problem.scenarios[q->scenario];
    if (m == Metric::kStationaryComfortAw) {
      q->kind = Kind::kComfort;
      return sc.random_road.has_value() && sc.channel.kind == sim::ChannelKind::kDisturbance &&
             roles.body_acceleration >= 0;
    }
    if (!ref.output.empty()) {
      q->row = problem.plant.OutputIndex(ref.output);
      if (IsStepShapeMetric(m)) {
        // ISTSE = int t^2 e^2 dt: small when the response dies out early and without late
        // oscillation. It does not bound a settling time or a rebound: as constraints those are
        // re-evaluated only.
        q->kind = Kind::kTimeWeightedIse;
        return !constraint;
      }
      if (m == Metric::kRms) { q->kind = Kind::kRms; return true; }
      if (m == Metric::kPeak) { q->kind = Kind::kKs; q->scale = scale; return true; }
      if (m == Metric::kPeakOverInput && sc.input_amplitude > 0 && std::isfinite(sc.input_amplitude)) {
        // KS of |y| / (scale amplitude): the peak over the input amplitude, as a KS aggregate.
        q->kind = Kind::kKs;
        q->scale = scale * sc.input_amplitude;
        return true;
      }
      return false;
    }
    const int nu = problem.plant.num_inputs();
    if (m == Metric::kPeakControl) { q->kind = Kind::kKs; q->control = true; q->row = -1; q->scale = scale; return true; }
    if (m == Metric::kRmsControl && nu == 1) { q->kind = Kind::kRms; q->control = true; q->row = 0; return true; }
    if (m == Metric::kRmsBodyAcceleration && roles.body_acceleration >= 0) {
      q->kind = Kind::kRms;
      q->row = roles.body_acceleration;
      return true;
    }
    if (m == Metric::kMaxSuspensionTravel && roles.suspension_deflection >= 0) {
      q->kind = Kind::kKs;
      q->row = roles.suspension_deflection;
      q->scale = scale;
      return true;
    }
    if (m == Metric::kMaxTyreLoadRatio && roles.dynamic_tyre_force >= 0 && roles.static_tyre_load_N > 0) {
      q->kind = Kind::kKs;
      q->row = roles.dynamic_tyre_force;
      q->scale = scale * roles.static_tyre_load_N;
      return true;
    }
    return false;
  };

  for (size_t j = 0; j < rq.objective.size(); ++j) {
    const double m0 = j < at_K0.term_values.size() ? at_K0.term_values[j] : NAN;
    const double scale = std::isfinite(m0) && m0 > 0 ? m0 : 1.0;
    Quantity q;
    if (!surrogate(rq.objective[j].ref, false, scale, &q))
      throw std::invalid_argument("RunIpopt: objective term " + rq.objective[j].ref.Label() +
                                  " has no smooth surrogate; use an NLopt algorithm");
    terms_.push_back({AddQuantity(q), 1.0});
  }
  for (size_t j = 0; j < rq.constraints.size(); ++j) {
    const auto& c = rq.constraints[j];
    const double bound = bounds.at(j);
    Quantity q;
    const bool abscissa = c.ref.metric == Metric::kSpectralAbscissa;
    // A lower bound on a surrogate that approximates its metric from above (KS, ISTSE) would not
    // hold the metric: only the exact spectral abscissa takes one.
    if (c.at_least && !abscissa) {
      unsupported_.push_back(static_cast<int>(j));
      continue;
    }
    if (!abscissa && !(bound > 0)) {
      unsupported_.push_back(static_cast<int>(j));  // a non-positive bound on a magnitude
      continue;
    }
    if (!surrogate(c.ref, true, bound, &q)) {
      unsupported_.push_back(static_cast<int>(j));
      continue;
    }
    constraints_.push_back({AddQuantity(q), bound, abscissa, c.at_least});
    constraint_sources_.push_back(static_cast<int>(j));
  }

  // Term coefficients from the surrogates at K0: c_j = w_j m_j(K0) / S_j(K0) / F0.
  SmoothValue v;
  std::vector<double> x0(free_index_.size(), 0.0);
  std::vector<Term> unit = terms_;
  Evaluate(x0.data(), false, &v);
  if (!v.ok) throw std::invalid_argument("RunIpopt: the surrogates are undefined at the start gain: " + v.failure);
  // Evaluate with unit coefficients gave each S_j(K0) through single-term sums.
  std::vector<double> S0(terms_.size());
  for (size_t j = 0; j < terms_.size(); ++j) {
    terms_ = unit;
    for (size_t i = 0; i < terms_.size(); ++i) terms_[i].coefficient = i == j ? 1.0 : 0.0;
    SmoothValue vj;
    Evaluate(x0.data(), false, &vj);
    S0[j] = vj.f;
  }
  terms_ = unit;
  double F0 = 0;
  std::vector<double> ratio(terms_.size());
  for (size_t j = 0; j < terms_.size(); ++j) {
    const double m0 = j < at_K0.term_values.size() ? at_K0.term_values[j] : NAN;
    ratio[j] = std::isfinite(m0) && S0[j] != 0 ? m0 / S0[j] : (S0[j] != 0 ? 1 / std::abs(S0[j]) : 1.0);
    F0 += std::abs(rq.objective[j].weight * ratio[j] * S0[j]);
  }
  if (!(F0 > 0) || !std::isfinite(F0)) F0 = 1;
  for (size_t j = 0; j < terms_.size(); ++j) terms_[j].coefficient = rq.objective[j].weight * ratio[j] / F0;
}

void SmoothObjective::Evaluate(const double* x, bool gradients, SmoothValue* out) {
  const auto& pb = problem_;
  const int n = num_variables();
  const int P = gradients ? n : 0;
  const Eigen::MatrixXd K = GainFromScaled(K0_, free_index_, x);
  out->ok = false;
  out->failure.clear();
  const int nq = static_cast<int>(quantities_.size());
  std::vector<double> qv(nq, NAN);
  Eigen::MatrixXd qg = Eigen::MatrixXd::Zero(nq, n);

  // The closed-loop matrix (channel independent) and its eigen-decomposition.
  const sim::InputChannel actuator{sim::ChannelKind::kActuator, 0};
  sim::LoopModel L0;
  try {
    L0 = sim::BuildLoop(pb.plant, pb.controller, K, actuator);
  } catch (const std::exception& e) {
    out->failure = e.what();
    return;
  }
  Eigen::MatrixXd Acl;
  L0.Linear(&Acl, nullptr, nullptr, nullptr);
  const int N = static_cast<int>(Acl.rows());
  const LoopDirections dir0 = Directions(pb, K, free_index_, actuator, N);
  std::vector<Eigen::MatrixXd> dAcl(n);
  for (int p = 0; p < n; ++p) dAcl[p] = L0.Bu * dir0.dCu[p];
  Eigen::EigenSolver<Eigen::MatrixXd> eig(Acl, true);
  if (eig.info() != Eigen::Success) {
    out->failure = "eigen-decomposition of the closed loop failed";
    return;
  }
  Eigen::Index right = 0;
  for (Eigen::Index i = 1; i < N; ++i)
    if (eig.eigenvalues()(i).real() > eig.eigenvalues()(right).real()) right = i;
  const double alpha = eig.eigenvalues()(right).real();
  if (!(alpha < 0)) {
    out->failure = "unstable closed loop (spectral abscissa " + std::to_string(alpha) + ")";
    return;
  }

  // Trajectory quantities, one propagation per scenario.
  std::vector<bool> done(nq, false);
  for (int iq = 0; iq < nq; ++iq) {
    const Quantity& q0 = quantities_[iq];
    if (done[iq]) continue;
    if (q0.kind == Kind::kAbscissa) {
      qv[iq] = alpha;
      if (gradients) {
        // d lambda = w' dA v with w' the row of V^-1 (W A V = Lambda): Re of it for alpha.
        const Eigen::MatrixXcd V = eig.eigenvectors();
        const Eigen::RowVectorXcd wl = V.partialPivLu().inverse().row(right);
        for (int p = 0; p < n; ++p)
          qg(iq, p) = (wl * dAcl[p].cast<std::complex<double>>() * V.col(right))(0).real();
      }
      done[iq] = true;
      continue;
    }
    const Scenario& sc = pb.scenarios[q0.scenario];
    sim::LoopModel L;
    try {
      L = sim::BuildLoop(pb.plant, pb.controller, K, sc.channel);
    } catch (const std::exception& e) {
      out->failure = e.what();
      return;
    }
    Eigen::MatrixXd A, Ccl;
    Eigen::VectorXd b, dcl;
    L.Linear(&A, &b, &Ccl, &dcl);
    const LoopDirections dir = Directions(pb, K, free_index_, sc.channel, N);
    std::vector<Eigen::VectorXd> dbcl(n);
    for (int p = 0; p < n; ++p) dbcl[p] = L.Bu * dir.ddu[p];

    if (q0.kind == Kind::kComfort) {
      // a_w^2 = W c_a P c_a',  A_a P + P A_a' + W b_a b_a' = 0  (StationaryRoadResponse), with
      // A_a = [A 0; Bf C_r Af], b_a = [-s; Bf d1_r], s = -A^-1 b, c_a = [0 Cf].
      // Adjoint: A_a' Lam + Lam A_a + c_a' c_a = 0, so a_w^2 = W b_a' Lam b_a as well and
      //   d(a_w^2) = tr(Lam (dA_a P + P dA_a' + W (db_a b_a' + b_a db_a'))).
      const int r = pb.roles.body_acceleration;
      const double W = road::RoadVelocityWhiteIntensity(road::RoadClassFromString(sc.random_road->road_class),
                                                        sc.random_road->speed_m_per_s);
      const metrics::LinearFilter wk = metrics::WkFilter();
      const int nf = static_cast<int>(wk.A.rows());
      const Eigen::PartialPivLU<Eigen::MatrixXd> lu(A);
      Eigen::VectorXd s = lu.solve(-b);
      s += lu.solve(-b - A * s);
      Eigen::MatrixXd Aa = Eigen::MatrixXd::Zero(N + nf, N + nf);
      Aa.topLeftCorner(N, N) = A;
      Aa.bottomLeftCorner(nf, N) = wk.B * Ccl.row(r);
      Aa.bottomRightCorner(nf, nf) = wk.A;
      Eigen::VectorXd ba(N + nf);
      ba << -s, wk.B.col(0) * L.d1(r);
      Eigen::RowVectorXd ca = Eigen::RowVectorXd::Zero(N + nf);
      ca.tail(nf) = wk.C.row(0);
      Eigen::MatrixXd Pa, Lam;
      try {
        Pa = metrics::SolveContinuousLyapunov(Aa, W * ba * ba.transpose());
        if (gradients) Lam = metrics::SolveContinuousLyapunov(Aa.transpose(), ca.transpose() * ca);
      } catch (const std::exception& e) {
        out->failure = std::string("stationary comfort: ") + e.what();
        return;
      }
      const double J = ca * Pa * ca.transpose();
      const double aw = std::sqrt(std::max(J, 0.0));
      for (int jq = iq; jq < nq; ++jq)
        if (quantities_[jq].kind == Kind::kComfort && quantities_[jq].scenario == q0.scenario) {
          qv[jq] = aw;
          done[jq] = true;
          if (gradients && aw > 0)
            for (int p = 0; p < n; ++p) {
              const Eigen::VectorXd ds = lu.solve(-(dAcl[p] * s + dbcl[p]));
              Eigen::MatrixXd dAa = Eigen::MatrixXd::Zero(N + nf, N + nf);
              dAa.topLeftCorner(N, N) = dAcl[p];
              dAa.bottomLeftCorner(nf, N) = wk.B * (L.Du.row(r) * dir.dCu[p]);
              Eigen::VectorXd dba = Eigen::VectorXd::Zero(N + nf);
              dba.head(N) = -ds;
              // Pa already carries W: d(J) = 2 tr(Lam dA_a Pa) + 2 W b_a' Lam db_a.
              const double dJ = 2 * Lam.cwiseProduct(dAa * Pa).sum() + 2 * W * ba.dot(Lam * dba);
              qg(jq, p) = dJ / (2 * aw);
            }
        }
      continue;
    }

    Sensitivities S;
    if (!Propagate(L, dAcl, dbcl, sc.input, sc.simulation, gradients, &S)) {
      out->failure = sc.name + ": the trajectory is not finite";
      return;
    }
    const Eigen::VectorXd cw = TrapezoidWeights(S.t);
    const double T = S.t(S.t.size() - 1) - S.t(0);
    auto row_signal = [&](bool control, int row) {
      RowSignal rs;
      if (control) {
        rs.c = L.Cu.row(row);
        rs.d = L.du(row);
      } else {
        rs.c = Ccl.row(row);
        rs.d = dcl(row);
        rs.d1 = L.d1(row);
      }
      for (int p = 0; p < P; ++p) {
        if (control) {
          rs.dc.push_back(dir.dCu[p].row(row));
          rs.dd.push_back(dir.ddu[p](row));
        } else {
          rs.dc.push_back(L.Du.row(row) * dir.dCu[p]);
          rs.dd.push_back(L.Du.row(row).dot(dir.ddu[p]));
        }
      }
      return rs;
    };
    for (int jq = iq; jq < nq; ++jq) {
      const Quantity& q = quantities_[jq];
      if (done[jq] || q.scenario != q0.scenario || q.kind == Kind::kComfort || q.kind == Kind::kAbscissa) continue;
      done[jq] = true;
      std::vector<int> rows;
      if (q.control && q.row < 0) {
        for (int i = 0; i < L.num_inputs(); ++i) rows.push_back(i);
      } else {
        rows.push_back(q.row);
      }
      std::vector<Eigen::VectorXd> Y(rows.size());
      std::vector<Eigen::MatrixXd> dY(rows.size());
      std::vector<RowSignal> rs;
      for (size_t i = 0; i < rows.size(); ++i) {
        rs.push_back(row_signal(q.control, rows[i]));
        RowValues(rs.back(), S, gradients, &Y[i], &dY[i]);
      }
      Eigen::VectorXd grad = Eigen::VectorXd::Zero(n);
      if (q.kind == Kind::kTimeWeightedIse) {
        // ISTSE with e = y - y_final, y_final = c xi_ss + d s_f with xi_ss = -A^-1 b s_f (constant final input).
        double yf = 0;
        Eigen::VectorXd dyf = Eigen::VectorXd::Zero(n);
        if (const auto sf = sc.input.FinalValue()) {
          const Eigen::PartialPivLU<Eigen::MatrixXd> lu(A);
          const Eigen::VectorXd xs = lu.solve(-b * *sf);
          yf = rs[0].c.dot(xs) + rs[0].d * *sf;
          for (int p = 0; p < P; ++p) {
            const Eigen::VectorXd dxs = lu.solve(-(dAcl[p] * xs + dbcl[p] * *sf));
            dyf(p) = rs[0].dc[p].dot(xs) + rs[0].c.dot(dxs) + rs[0].dd[p] * *sf;
          }
        }
        const Eigen::VectorXd e = Y[0].array() - yf;
        const Eigen::VectorXd wt = cw.cwiseProduct(S.t.array().pow(kTimeWeightPower).matrix());
        qv[jq] = wt.dot(e.cwiseProduct(e));
        if (gradients) {
          const Eigen::VectorXd we = 2 * wt.cwiseProduct(e);
          grad = dY[0] * we - dyf * we.sum();
        }
      } else if (q.kind == Kind::kRms) {
        const double I = cw.dot(Y[0].cwiseProduct(Y[0]));
        qv[jq] = std::sqrt(I / T);
        if (gradients && qv[jq] > 0) grad = dY[0] * cw.cwiseProduct(Y[0]) / (T * qv[jq]);
      } else {  // kKs
        std::vector<Eigen::VectorXd> V(rows.size());
        std::vector<Eigen::MatrixXd> dV(rows.size());
        for (size_t i = 0; i < rows.size(); ++i) {
          V[i] = Y[i] / q.scale;
          if (gradients) dV[i] = dY[i] / q.scale;
        }
        qv[jq] = KreisselmeierSteinhauser(V, dV, gradients, &grad);
      }
      if (gradients) qg.row(jq) = grad.transpose();
    }
  }

  for (int iq = 0; iq < nq; ++iq)
    if (!std::isfinite(qv[iq]) || !qg.row(iq).allFinite()) {
      out->failure = "a surrogate is not finite";
      return;
    }
  out->f = 0;
  if (gradients) out->grad_f.setZero(n); else out->grad_f.resize(0);
  for (const Term& t : terms_) {
    out->f += t.coefficient * qv[t.quantity];
    if (gradients) out->grad_f += t.coefficient * qg.row(t.quantity).transpose();
  }
  const int m = num_constraints();
  out->g.resize(m);
  out->constraint_surrogates.resize(m);
  if (gradients) out->jac_g.setZero(m, n); else out->jac_g.resize(0, 0);
  for (int j = 0; j < m; ++j) {
    const Constraint& c = constraints_[j];
    const Quantity& q = quantities_[c.quantity];
    const double v = qv[c.quantity];
    if (c.abscissa) {
      const double scale = (c.at_least ? -1 : 1) * std::max(std::abs(c.bound), kMinBoundScale);
      out->g(j) = (v - c.bound) / scale;  // <= 0 holds, for either sense
      out->constraint_surrogates(j) = v;
      if (gradients) out->jac_g.row(j) = qg.row(c.quantity) / scale;
    } else if (q.kind == Kind::kKs) {
      // KS of v / bound: the surrogate of the metric is KS * bound (in the metric's unit).
      out->g(j) = v - 1;
      out->constraint_surrogates(j) = v * c.bound;
      if (gradients) out->jac_g.row(j) = qg.row(c.quantity);
    } else {
      out->g(j) = v / c.bound - 1;
      out->constraint_surrogates(j) = v;
      if (gradients) out->jac_g.row(j) = qg.row(c.quantity) / c.bound;
    }
  }
  out->ok = true;
}

}  // namespace gaintune::tune
