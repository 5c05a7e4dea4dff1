#include "gaintune/design/lqr.h"
#include "gaintune/core/dense.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>


#include "gaintune/core/linalg.h"

namespace gaintune::design {
namespace {

using cd = std::complex<double>;
using MatL = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;

constexpr double kEps = std::numeric_limits<double>::epsilon();
// R counts as singular when its smallest eigenvalue is below this many rounding units of its
// largest: the Riccati equation then needs R^-1 to more digits than double holds.
constexpr double kSingularRUnits = 10.0;
// U11 of the stable subspace basis [U11; U21] with reciprocal condition below this is singular:
// the subspace is not a graph [I; X] (no stabilising solution, or it is lost in rounding).
constexpr double kMinBasisRcond = 1e3 * kEps;
// Refinement accepts a step only when it lowers the residual; it stops once a step gains less
// than this factor (the residual has reached its rounding floor).
constexpr double kRefinementMinGain = 0.5;

// The problem in one set of coordinates. N is always n x m (zero when not given).
struct Problem {
  Eigen::MatrixXd A, B, Q, R, N;
  std::string indefinite;  // non-empty: "[Q N; N' R] is not positive semidefinite (...)"
};


std::string Dims(const Eigen::MatrixXd& M) {
  std::ostringstream os;
  os << M.rows() << " x " << M.cols();
  return os.str();
}

void Fail(const char* fn, const std::string& what) {
  throw std::invalid_argument(std::string(fn) + ": " + what);
}

// No stabilising solution. With an indefinite weight that is the user's data (a refusal naming
// Q, std::invalid_argument); with a semidefinite one a numerical failure (std::runtime_error).
[[noreturn]] void NoSolution(const char* fn, const Problem& p, const std::string& why) {
  if (!p.indefinite.empty()) Fail(fn, p.indefinite + " and no stabilising solution exists: " + why);
  throw std::runtime_error(std::string(fn) + ": " + why);
}

void RequireFinite(const char* fn, const char* name, const Eigen::MatrixXd& M) {
  if (!M.allFinite()) Fail(fn, std::string(name) + " has non-finite entries");
}

void RequireSymmetric(const char* fn, const char* name, const Eigen::MatrixXd& M, double tol) {
  const double asym = (M - M.transpose()).norm();
  if (asym > std::max(tol, 1e2 * kEps) * M.norm()) {
    std::ostringstream os;
    os << name << " is not symmetric (||" << name << " - " << name << "'||_F = " << asym << ")";
    Fail(fn, os.str());
  }
}

double MinEigenvalue(const Eigen::MatrixXd& S, double* max_abs) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (S + S.transpose()),
                                                     Eigen::EigenvaluesOnly);
  const Eigen::VectorXd& w = eig.eigenvalues();
  if (max_abs) *max_abs = w.cwiseAbs().maxCoeff();
  return w.minCoeff();
}

// Sizes, finiteness, symmetry, R > 0 and [Q N; N' R] >= 0. Returns the problem with N filled.
Problem CheckWeights(const char* fn, const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                     const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                     const Eigen::MatrixXd& N, const LqrOptions& options) {
  const Eigen::Index n = A.rows(), m = B.cols();
  if (A.cols() != n) Fail(fn, "A must be square, got " + Dims(A));
  if (n == 0) Fail(fn, "A is empty");
  if (B.rows() != n || m == 0) Fail(fn, "B must be " + std::to_string(n) + " x m with m >= 1, got " + Dims(B));
  if (Q.rows() != n || Q.cols() != n) Fail(fn, "Q must be " + Dims(A) + ", got " + Dims(Q));
  if (R.rows() != m || R.cols() != m) {
    Fail(fn, "R must be " + std::to_string(m) + " x " + std::to_string(m) + ", got " + Dims(R));
  }
  const bool has_n = N.size() > 0;
  if (has_n && (N.rows() != n || N.cols() != m)) Fail(fn, "N must be " + Dims(B) + " or empty, got " + Dims(N));
  RequireFinite(fn, "A", A);
  RequireFinite(fn, "B", B);
  RequireFinite(fn, "Q", Q);
  RequireFinite(fn, "R", R);
  if (has_n) RequireFinite(fn, "N", N);
  RequireSymmetric(fn, "Q", Q, options.psd_tolerance);
  RequireSymmetric(fn, "R", R, options.psd_tolerance);

  double r_max = 0.0;
  const double r_min = MinEigenvalue(R, &r_max);
  if (!(r_min > kSingularRUnits * kEps * r_max)) {
    std::ostringstream os;
    os << "R is not positive definite (min eigenvalue " << r_min << ")";
    Fail(fn, os.str());
  }
  const Eigen::MatrixXd Nf = has_n ? N : Eigen::MatrixXd::Zero(n, m);
  Eigen::MatrixXd W(n + m, n + m);
  W << Q, Nf, Nf.transpose(), R;
  double w_max = 0.0;
  const double w_min = MinEigenvalue(W, &w_max);
  Problem p{A, B, 0.5 * (Q + Q.transpose()), 0.5 * (R + R.transpose()), Nf, {}};
  if (w_min < -options.psd_tolerance * w_max) {
    // Not refused (SciPy's solve_*_are and Octave's care/dare solve it too): the Riccati equation
    // may still have a stabilising solution, which the Hamiltonian / pencil test decides.
    std::ostringstream os;
    os << (has_n ? "[Q N; N' R]" : "Q") << " is not positive semidefinite (min eigenvalue "
       << w_min << ")";
    p.indefinite = os.str();
  }
  return p;
}

// Powers of two: state scaling d (z = D z~) and input scaling s (u = S u~).
struct Scaling {
  Eigen::VectorXd d, s;
};

Problem Scale(const Problem& p, const Scaling& sc) {
  const Eigen::VectorXd di = sc.d.cwiseInverse();
  Problem q;
  q.A = di.asDiagonal() * p.A * sc.d.asDiagonal();
  q.B = di.asDiagonal() * p.B * sc.s.asDiagonal();
  q.Q = sc.d.asDiagonal() * p.Q * sc.d.asDiagonal();
  q.R = sc.s.asDiagonal() * p.R * sc.s.asDiagonal();
  q.N = sc.d.asDiagonal() * p.N * sc.s.asDiagonal();
  q.indefinite = p.indefinite;
  return q;
}

// The cross term eliminated: A - B R^-1 N', Q - N R^-1 N', G = B R^-1 B'.
struct Reduced {
  Eigen::MatrixXd A, Q, G;
};

Reduced Reduce(const Problem& p) {
  Eigen::LLT<Eigen::MatrixXd> llt(p.R);
  Reduced r;
  const Eigen::MatrixXd RiNt = llt.solve(p.N.transpose());
  r.A = p.A - p.B * RiNt;
  r.Q = p.Q - p.N * RiNt;
  r.Q = 0.5 * (r.Q + r.Q.transpose()).eval();
  r.G = p.B * llt.solve(p.B.transpose());
  r.G = 0.5 * (r.G + r.G.transpose()).eval();
  return r;
}

Scaling ChooseScaling(const Problem& p, bool balance) {
  Scaling sc;
  const Eigen::Index m = p.B.cols();
  sc.s.resize(m);
  // Unit diagonal of R (to within a factor 2): K~ = R~^-1 (...) is then computed on a
  // well-scaled R whatever the units of the inputs.
  for (Eigen::Index j = 0; j < m; ++j) sc.s(j) = std::exp2(std::round(-0.5 * std::log2(p.R(j, j))));
  if (balance) {
    const Reduced r = Reduce(p);
    sc.d = linalg::BalancingScaling(r.A, r.G, r.Q);
  } else {
    sc.d = Eigen::VectorXd::Ones(p.A.rows());
  }
  return sc;
}

template <typename M>
MatL ToL(const M& x) {
  return x.template cast<long double>();
}

struct Residual {
  MatL res;            // Riccati residual
  double denominator;  // normalisation of relative_residual
  Eigen::MatrixXd K;   // gain from X
};

// CARE residual and gain, in long double (iterative refinement needs a residual more accurate
// than the working precision of the correction equation).
Residual CareResidual(const Problem& p, const Eigen::MatrixXd& X) {
  const MatL A = ToL(p.A), B = ToL(p.B), Q = ToL(p.Q), R = ToL(p.R), N = ToL(p.N), Xl = ToL(X);
  const MatL XBN = Xl * B + N;
  const MatL K = Eigen::LLT<MatL>(R).solve(XBN.transpose());
  const MatL AtX = A.transpose() * Xl;
  const MatL quad = XBN * K;
  Residual r;
  r.res = AtX + AtX.transpose() - quad + Q;
  r.denominator = static_cast<double>(Q.norm() + 2 * AtX.norm() + quad.norm());
  r.K = K.cast<double>();
  return r;
}

Residual DareResidual(const Problem& p, const Eigen::MatrixXd& X) {
  const MatL A = ToL(p.A), B = ToL(p.B), Q = ToL(p.Q), R = ToL(p.R), N = ToL(p.N), Xl = ToL(X);
  const MatL XA = Xl * A, XB = Xl * B;
  const MatL AtXBN = A.transpose() * XB + N;
  const MatL S = R + B.transpose() * XB;
  const MatL K = Eigen::LDLT<MatL>(S).solve(AtXBN.transpose());
  const MatL AtXA = A.transpose() * XA;
  const MatL quad = AtXBN * K;
  Residual r;
  r.res = AtXA - Xl - quad + Q;
  r.denominator = static_cast<double>(Q.norm() + Xl.norm() + AtXA.norm() + quad.norm());
  r.K = K.cast<double>();
  return r;
}

double RelativeResidual(const Residual& r) {
  return r.denominator > 0 ? static_cast<double>(r.res.norm()) / r.denominator : 0.0;
}

// X = U21 U11^-1 from a basis [U11; U21] of the stable subspace.
Eigen::MatrixXd GraphSolution(const char* fn, const Problem& p, const linalg::OrderedSchur& s, Eigen::Index n) {
  const Eigen::MatrixXcd U11 = s.U.topLeftCorner(n, n);
  const Eigen::MatrixXcd U21 = s.U.bottomLeftCorner(n, n);
  Eigen::PartialPivLU<Eigen::MatrixXcd> lu(U11.transpose());
  if (!(lu.rcond() > kMinBasisRcond)) {
    NoSolution(fn, p, "the stable invariant subspace is not the graph of a solution (U11 singular, rcond " +
                          std::to_string(lu.rcond()) + ")");
  }
  Eigen::MatrixXd X = lu.solve(U21.transpose()).transpose().real();
  return 0.5 * (X + X.transpose());
}

std::string PbhMessage(const linalg::PbhDefect& d, Eigen::Index n) {
  std::ostringstream os;
  os << "mode " << linalg::FormatComplex(d.eigenvalue) << " is %s (PBH rank " << d.rank << " < " << n << ")";
  return os.str();
}

std::string Replace(std::string s, const std::string& what) {
  const auto pos = s.find("%s");
  return s.replace(pos, 2, what);
}

// Stabilisability of (A, B) by the shared rule (CheckStabilisability, the loader's too, on the
// original A and B so both see the same numbers), detectability of (Qh, Ah) on the balanced
// problem. Returns the warnings (a numerically inconclusive stabilisability test).
std::vector<std::string> CheckModes(const char* fn, const Problem& orig, const Problem& p,
                                    const Reduced& r, const LqrOptions& options, bool discrete,
                                    bool has_n) {
  const Eigen::Index n = p.A.rows();
  const double scale = std::max(1.0, p.A.norm());
  const double tol = options.stability_tolerance;
  auto not_stable = [&](cd z) {
    return discrete ? std::abs(z) >= 1.0 - tol : z.real() >= -tol * scale;
  };
  auto on_boundary = [&](cd z) {
    return discrete ? std::abs(std::abs(z) - 1.0) <= tol : std::abs(z.real()) <= tol * scale;
  };
  std::vector<std::string> warnings;
  const linalg::StabilisabilityVerdict stab = linalg::CheckStabilisability(orig.A, orig.B, discrete);
  if (stab.kind == linalg::StabilisabilityVerdict::kNotStabilisable) {
    Fail(fn, "(A, B) is not stabilisable: " + stab.message);
  }
  if (stab.kind == linalg::StabilisabilityVerdict::kInconclusive) warnings.push_back(stab.message);
  if (!p.indefinite.empty()) {
    // Detectability from Q means nothing for an indefinite weight: the Hamiltonian (pencil) test
    // and the closed-loop check after the solve decide whether a stabilising solution exists.
    warnings.push_back(p.indefinite + ": solved as an indefinite Riccati equation (as SciPy and Octave do); "
                       "its stabilising solution exists, but the cost is not a sum of squares and X need not "
                       "be positive semidefinite");
    return warnings;
  }
  // Detectability of (C, Ah) with Qh = C'C: the square-root factor, not Qh itself, or a weight
  // spanning many decades (CAREX 2.6) squares its dynamic range into the rank test.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> qeig(r.Q);
  const Eigen::MatrixXd Ct =
      qeig.eigenvectors() * qeig.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
  const auto unobs = linalg::UncontrollableModes(r.A.transpose(), Ct,
                                         options.require_detectable
                                             ? std::function<bool(cd)>(not_stable)
                                             : std::function<bool(cd)>(on_boundary),
                                         options.rank_tolerance);
  if (!unobs.empty()) {
    const std::string pair = has_n ? "(Q - N R^-1 N', A - B R^-1 N')" : "(Q, A)";
    const std::string what = options.require_detectable ? "is not detectable"
                                                        : "has an unobservable mode on the stability boundary";
    Fail(fn, pair + " " + what + ": " + Replace(PbhMessage(unobs.front(), n), "unobservable from Q"));
  }
  return warnings;
}

double OneNorm(const Eigen::MatrixXd& M) { return M.cwiseAbs().colwise().sum().maxCoeff(); }

// Refinement loop shared by CARE and DARE: X += correction(X, residual) while the residual drops.
template <typename ResidualFn, typename CorrectionFn>
int Refine(Eigen::MatrixXd& X, int max_steps, ResidualFn residual, CorrectionFn correction) {
  Residual r = residual(X);
  double norm = static_cast<double>(r.res.norm());
  int steps = 0;
  for (int k = 0; k < max_steps && norm > 0.0 && std::isfinite(norm); ++k) {
    Eigen::MatrixXd Xn;
    try {
      Xn = X + correction(X, r);
    } catch (const std::runtime_error&) {
      break;  // singular correction equation: keep the last good X
    }
    Xn = 0.5 * (Xn + Xn.transpose()).eval();
    Residual rn = residual(Xn);
    const double norm_n = static_cast<double>(rn.res.norm());
    if (!(norm_n < norm)) break;
    X = Xn;
    r = rn;
    ++steps;
    const bool small_gain = norm_n > kRefinementMinGain * norm;
    norm = norm_n;
    if (small_gain) break;
  }
  return steps;
}

LqrResult Finish(const char* fn, const Problem& orig, const Problem& sp, const Scaling& sc,
                 const Eigen::MatrixXd& Xs, bool discrete) {
  const Eigen::Index n = orig.A.rows();
  LqrResult out;
  const Residual rs = discrete ? DareResidual(sp, Xs) : CareResidual(sp, Xs);
  const Eigen::VectorXd di = sc.d.cwiseInverse();
  out.K = sc.s.asDiagonal() * rs.K * di.asDiagonal();
  out.X = di.asDiagonal() * Xs * di.asDiagonal();
  out.X = 0.5 * (out.X + out.X.transpose()).eval();
  // A finite problem whose solution overflows (a mode reachable only through an input gain near
  // the underflow limit) has no solution to working precision; SciPy's solve_continuous_are
  // refuses it too ("Failed to find a finite solution").
  if (!Xs.allFinite() || !out.K.allFinite() || !out.X.allFinite()) {
    NoSolution(fn, sp, "the Riccati solution or the gain overflows (not finite in double precision)");
  }
  const Eigen::MatrixXd Acl = sp.A - sp.B * rs.K;
  out.closed_loop_poles = Eigenvalues(Acl);
  const Residual ro = discrete ? DareResidual(orig, out.X) : CareResidual(orig, out.X);
  out.relative_residual = RelativeResidual(ro);

  // Conditioning of the balanced problem.
  try {
    if (discrete) {
      out.lyapunov_inverse_norm = linalg::EstimateInverseOneNorm(
          static_cast<int>(n),
          [&](const Eigen::MatrixXd& E) { return linalg::SolveDiscreteLyapunov(Acl, -E); },
          [&](const Eigen::MatrixXd& E) { return linalg::SolveDiscreteLyapunov(Acl.transpose(), -E); });
      const Eigen::MatrixXd S = sp.R + sp.B.transpose() * Xs * sp.B;
      const double num = OneNorm(sp.Q) + OneNorm(sp.A.transpose() * Xs * sp.A) +
                         OneNorm(rs.K.transpose() * S * rs.K);
      out.condition_estimate = out.lyapunov_inverse_norm * num / OneNorm(Xs);
    } else {
      out.lyapunov_inverse_norm = linalg::EstimateInverseOneNorm(
          static_cast<int>(n),
          [&](const Eigen::MatrixXd& E) { return linalg::SolveContinuousLyapunov(Acl, -E); },
          [&](const Eigen::MatrixXd& E) { return linalg::SolveContinuousLyapunov(Acl.transpose(), -E); });
      const Eigen::MatrixXd G = sp.B * Eigen::LLT<Eigen::MatrixXd>(sp.R).solve(sp.B.transpose());
      const double nx = OneNorm(Xs);
      const double num = OneNorm(sp.Q) + 2 * OneNorm(sp.A) * nx + OneNorm(G) * nx * nx;
      out.condition_estimate = out.lyapunov_inverse_norm * num / nx;
    }
  } catch (const std::runtime_error&) {
    out.lyapunov_inverse_norm = std::numeric_limits<double>::infinity();
    out.condition_estimate = std::numeric_limits<double>::infinity();
  }
  if (OneNorm(Xs) == 0.0) out.condition_estimate = 0.0;  // X = 0 (Q = 0, stable A) is exact
  return out;
}

// The solution's loop must be stable; with a semidefinite weight this follows from the subspace
// chosen, with an indefinite one it is checked (a wrong-signed basis would pass the graph test).
void RequireStableLoop(const char* fn, const Problem& p, const Eigen::VectorXcd& poles, bool discrete) {
  if (p.indefinite.empty()) return;
  for (Eigen::Index i = 0; i < poles.size(); ++i) {
    const cd z = poles(i);
    if (discrete ? std::abs(z) < 1.0 : z.real() < 0.0) continue;
    NoSolution(fn, p, "the Riccati solution found does not stabilise the loop (closed-loop pole " + linalg::FormatComplex(z) +
                          ")");
  }
}

std::string MethodString(const char* base, bool balance, int steps, const char* step_name) {
  std::ostringstream os;
  os << (balance ? "balanced " : "") << base << " + " << steps << " " << step_name
     << (steps == 1 ? " step" : " steps") << " (long double residual)";
  return os.str();
}

}  // namespace

void LqrOptions::Validate() const {
  auto bad = [](const char* field, double value, const char* rule) {
    std::ostringstream os;
    os << "LqrOptions::" << field << " = " << value << " must be " << rule;
    throw std::invalid_argument(os.str());
  };
  if (max_refinement_steps < 0) bad("max_refinement_steps", max_refinement_steps, ">= 0");
  if (!(rank_tolerance > 0 && rank_tolerance < 1)) bad("rank_tolerance", rank_tolerance, "in (0, 1)");
  if (!(stability_tolerance > 0 && stability_tolerance < 1)) {
    bad("stability_tolerance", stability_tolerance, "in (0, 1)");
  }
  if (!(psd_tolerance >= 0 && psd_tolerance < 1)) bad("psd_tolerance", psd_tolerance, "in [0, 1)");
  if (!(boundary_tolerance > 0 && boundary_tolerance < 1)) {
    bad("boundary_tolerance", boundary_tolerance, "in (0, 1)");
  }
}

LqrResult ContinuousLqr(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                        const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                        const Eigen::MatrixXd& N, const LqrOptions& options) {
  constexpr const char* fn = "ContinuousLqr";
  options.Validate();
  const Problem orig = CheckWeights(fn, A, B, Q, R, N, options);
  const Eigen::Index n = A.rows();
  const Scaling sc = ChooseScaling(orig, options.balance);
  const Problem sp = Scale(orig, sc);
  const Reduced r = Reduce(sp);
  const std::vector<std::string> warnings =
      CheckModes(fn, orig, sp, r, options, /*discrete=*/false, N.size() > 0);

  // Hamiltonian [Ah -G; -Qh -Ah']: its stable invariant subspace is span [I; X].
  Eigen::MatrixXd H(2 * n, 2 * n);
  H << r.A, -r.G, -r.Q, -r.A.transpose();
  const double h_scale = std::max(OneNorm(H), std::numeric_limits<double>::min());
  const linalg::OrderedSchur s =
      linalg::OrderedComplexSchur(H.cast<cd>(), [](cd z) { return z.real() < 0.0; });
  for (Eigen::Index i = 0; i < 2 * n; ++i) {
    const cd z = s.T(i, i);
    if (std::abs(z.real()) <= options.boundary_tolerance * h_scale || s.num_selected != n) {
      NoSolution(fn, sp, "the Hamiltonian has eigenvalues on the imaginary axis (e.g. " + linalg::FormatComplex(z) +
                             "); no stabilising solution exists to working precision");
    }
  }
  Eigen::MatrixXd Xs = GraphSolution(fn, sp, s, n);

  // Newton-Kleinman in residual-correction form: (A - B K)' D + D (A - B K) + Res(X) = 0.
  const int steps = Refine(
      Xs, options.max_refinement_steps, [&](const Eigen::MatrixXd& X) { return CareResidual(sp, X); },
      [&](const Eigen::MatrixXd&, const Residual& res) {
        const Eigen::MatrixXd Acl = sp.A - sp.B * res.K;
        return linalg::SolveContinuousLyapunov(Acl, res.res.cast<double>());
      });
  LqrResult out = Finish(fn, orig, sp, sc, Xs, /*discrete=*/false);
  RequireStableLoop(fn, sp, out.closed_loop_poles, /*discrete=*/false);
  out.warnings = warnings;
  out.refinement_steps = steps;
  out.method = MethodString("Hamiltonian ordered Schur", options.balance, steps, "Newton-Kleinman");
  return out;
}

LqrResult DiscreteLqr(const Eigen::MatrixXd& Ad, const Eigen::MatrixXd& Bd,
                      const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                      const Eigen::MatrixXd& N, const LqrOptions& options) {
  constexpr const char* fn = "DiscreteLqr";
  options.Validate();
  const Problem orig = CheckWeights(fn, Ad, Bd, Q, R, N, options);
  const Eigen::Index n = Ad.rows();
  const Scaling sc = ChooseScaling(orig, options.balance);
  const Problem sp = Scale(orig, sc);
  const Reduced r = Reduce(sp);
  const std::vector<std::string> warnings =
      CheckModes(fn, orig, sp, r, options, /*discrete=*/true, N.size() > 0);

  // Symplectic pencil M - lambda L, M = [Ah 0; -Qh I], L = [I G; 0 Ah']: its deflating subspace
  // for |lambda| < 1 is span [I; X]. The Cayley transform W = (M + L)^-1 (M - L) maps it to the
  // invariant subspace of W for Re(mu) < 0, mu = (lambda - 1)/(lambda + 1); M + L is singular
  // only when -1 is a pencil eigenvalue, i.e. when there is no stabilising solution anyway.
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd M(2 * n, 2 * n), L(2 * n, 2 * n);
  M << r.A, Eigen::MatrixXd::Zero(n, n), -r.Q, I;
  L << I, r.G, Eigen::MatrixXd::Zero(n, n), r.A.transpose();
  Eigen::PartialPivLU<Eigen::MatrixXd> lu(M + L);
  if (!(lu.rcond() > kMinBasisRcond)) {
    NoSolution(fn, sp, "the symplectic pencil has an eigenvalue at -1 (on the unit circle); no stabilising "
                       "solution exists");
  }
  const Eigen::MatrixXd W = lu.solve(M - L);
  const linalg::OrderedSchur s = linalg::OrderedComplexSchur(W.cast<cd>(), [](cd z) { return z.real() < 0.0; });
  for (Eigen::Index i = 0; i < 2 * n; ++i) {
    const cd mu = s.T(i, i);
    if (std::abs(mu.real()) <= options.boundary_tolerance * std::max(1.0, std::abs(mu)) ||
        s.num_selected != n) {
      const cd lambda = (1.0 + mu) / (1.0 - mu);
      NoSolution(fn, sp, "the symplectic pencil has eigenvalues on the unit circle (e.g. " + linalg::FormatComplex(lambda) +
                             "); no stabilising solution exists to working precision");
    }
  }
  Eigen::MatrixXd Xs = GraphSolution(fn, sp, s, n);

  // Hewer (Newton) in residual-correction form: Acl' D Acl - D + Res(X) = 0.
  const int steps = Refine(
      Xs, options.max_refinement_steps, [&](const Eigen::MatrixXd& X) { return DareResidual(sp, X); },
      [&](const Eigen::MatrixXd&, const Residual& res) {
        const Eigen::MatrixXd Acl = sp.A - sp.B * res.K;
        return linalg::SolveDiscreteLyapunov(Acl, res.res.cast<double>());
      });
  LqrResult out = Finish(fn, orig, sp, sc, Xs, /*discrete=*/true);
  RequireStableLoop(fn, sp, out.closed_loop_poles, /*discrete=*/true);
  out.warnings = warnings;
  out.refinement_steps = steps;
  out.method = MethodString("Cayley-transformed symplectic pencil ordered Schur", options.balance,
                            steps, "Hewer");
  return out;
}

namespace {

void CheckPlant(const char* fn, const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, double Ts) {
  if (A.rows() != A.cols() || A.rows() == 0) Fail(fn, "A must be square and non-empty, got " + Dims(A));
  if (B.rows() != A.rows()) Fail(fn, "B must have " + std::to_string(A.rows()) + " rows, got " + Dims(B));
  RequireFinite(fn, "A", A);
  RequireFinite(fn, "B", B);
  if (!(std::isfinite(Ts) && Ts > 0)) {
    std::ostringstream os;
    os << "sample_time_s = " << Ts << " must be finite and > 0";
    Fail(fn, os.str());
  }
}

}  // namespace

Discretization ZohDiscretize(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                             double sample_time_s) {
  CheckPlant("ZohDiscretize", A, B, sample_time_s);
  const Eigen::Index n = A.rows(), m = B.cols();
  Eigen::MatrixXd F = Eigen::MatrixXd::Zero(n + m, n + m);
  F.topLeftCorner(n, n) = A * sample_time_s;
  F.topRightCorner(n, m) = B * sample_time_s;
  const Eigen::MatrixXd E = MatrixExponential(F);
  return {E.topLeftCorner(n, n), E.topRightCorner(n, m), sample_time_s};
}

DiscreteWeights LqrdWeights(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                            const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                            const Eigen::MatrixXd& N, double sample_time_s) {
  constexpr const char* fn = "LqrdWeights";
  CheckPlant(fn, A, B, sample_time_s);
  const Eigen::Index n = A.rows(), m = B.cols(), k = n + m;
  if (Q.rows() != n || Q.cols() != n) Fail(fn, "Q must be " + Dims(A) + ", got " + Dims(Q));
  if (R.rows() != m || R.cols() != m) Fail(fn, "R must be m x m, got " + Dims(R));
  if (N.size() > 0 && (N.rows() != n || N.cols() != m)) Fail(fn, "N must be " + Dims(B) + " or empty");
  RequireFinite(fn, "Q", Q);
  RequireFinite(fn, "R", R);
  Eigen::MatrixXd F = Eigen::MatrixXd::Zero(k, k), W(k, k);
  F.topLeftCorner(n, n) = A;
  F.topRightCorner(n, m) = B;
  const Eigen::MatrixXd Nf = N.size() > 0 ? N : Eigen::MatrixXd::Zero(n, m);
  W << Q, Nf, Nf.transpose(), R;
  W = 0.5 * (W + W.transpose()).eval();
  // G(h) = int_0^h e^{F't} W e^{Ft} dt. One Van Loan exponential over the whole sample,
  // exp([-F' W; 0 F] Ts), needs e^{-F'Ts}: for a stable plant it grows like e^{|lambda| Ts}
  // (e^4480 for the quarter car at Ts = 20 s) and the product Phi' E12 cancels to nothing (an
  // indefinite result, or inf - inf). Instead: Van Loan only over h = Ts / 2^s with
  // ||F h||_1 <= 1/2, where both blocks are tame, then doubling,
  //   G(2h) = G(h) + Phi(h)' G(h) Phi(h),   Phi(2h) = Phi(h)^2,
  // a sum of positive semidefinite terms when W is (no cancellation), symmetrised each step.
  const double f_norm = F.cwiseAbs().colwise().sum().maxCoeff() * sample_time_s;
  if (!std::isfinite(f_norm)) {
    std::ostringstream os;
    os << "||[A B]||_1 * sample_time_s overflows (sample_time_s = " << sample_time_s << ")";
    Fail(fn, os.str());
  }
  int doublings = 0;
  if (f_norm > 0.5) doublings = static_cast<int>(std::ceil(std::log2(f_norm / 0.5)));
  const double h = std::ldexp(sample_time_s, -doublings);
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(2 * k, 2 * k);
  C.topLeftCorner(k, k) = -F.transpose() * h;
  C.topRightCorner(k, k) = W * h;
  C.bottomRightCorner(k, k) = F * h;
  const Eigen::MatrixXd E = MatrixExponential(C);
  Eigen::MatrixXd Phi = E.bottomRightCorner(k, k);
  Eigen::MatrixXd Wd = Phi.transpose() * E.topRightCorner(k, k);
  Wd = 0.5 * (Wd + Wd.transpose()).eval();
  for (int i = 0; i < doublings; ++i) {
    Wd += Phi.transpose() * Wd * Phi;
    Wd = 0.5 * (Wd + Wd.transpose()).eval();
    Phi = (Phi * Phi).eval();
  }
  // The plant's own ZOH model, as ZohDiscretize gives it (Eigen's scaled and squared Pade).
  const Eigen::MatrixXd Ft = F * sample_time_s;
  Phi = MatrixExponential(Ft);
  if (!Wd.allFinite() || !Phi.allFinite()) {
    const Eigen::VectorXcd ev = Eigenvalues(A);
    double abscissa = -std::numeric_limits<double>::infinity();
    for (Eigen::Index i = 0; i < n; ++i) abscissa = std::max(abscissa, ev(i).real());
    std::ostringstream os;
    os << "the discretised weights overflow: the plant grows like e^(" << abscissa << " t) (its "
          "spectral abscissa) and over sample_time_s = "
       << sample_time_s << " s the cost integral int_0^Ts e^{F't} W e^{Ft} dt exceeds the double "
          "range; use a shorter sample time";
    Fail(fn, os.str());
  }
  DiscreteWeights out;
  out.Ad = Phi.topLeftCorner(n, n);
  out.Bd = Phi.topRightCorner(n, m);
  out.Qd = Wd.topLeftCorner(n, n);
  out.Nd = Wd.topRightCorner(n, m);
  out.Rd = Wd.bottomRightCorner(m, m);
  out.sample_time_s = sample_time_s;
  return out;
}

LqrWeights BrysonWeights(const Eigen::VectorXd& max_state, const Eigen::VectorXd& max_input) {
  auto bad = [](const char* name, Eigen::Index i, double v, const char* rule) {
    std::ostringstream os;
    os << "BrysonWeights: " << name << "[" << i << "] = " << v << " must be " << rule;
    throw std::invalid_argument(os.str());
  };
  LqrWeights w;
  w.Q = Eigen::MatrixXd::Zero(max_state.size(), max_state.size());
  w.R = Eigen::MatrixXd::Zero(max_input.size(), max_input.size());
  for (Eigen::Index i = 0; i < max_state.size(); ++i) {
    const double v = max_state(i);
    if (!(v > 0)) bad("max_state", i, v, "> 0 (+inf for an unweighted state)");
    w.Q(i, i) = std::isinf(v) ? 0.0 : 1.0 / (v * v);
  }
  for (Eigen::Index j = 0; j < max_input.size(); ++j) {
    const double v = max_input(j);
    if (!(v > 0 && std::isfinite(v))) bad("max_input", j, v, "finite and > 0 (R must be positive definite)");
    w.R(j, j) = 1.0 / (v * v);
  }
  return w;
}

}  // namespace gaintune::design
