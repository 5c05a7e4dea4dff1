#include "gaintune/design/pole_placement.h"
#include "gaintune/core/dense.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "gaintune/core/linalg.h"

namespace gaintune::design {
namespace {

using cd = std::complex<double>;

// An uncontrollable mode may stay where it is if one of the requested poles is within this
// (relative) distance: its computed value carries the error of an eigenvalue of A.
constexpr double kUncontrollableMatch = 1e-6;

void Fail(const std::string& what) { throw std::invalid_argument("PlacePoles: " + what); }

bool Same(cd a, cd b, double tol) { return std::abs(a - b) <= tol * std::max(1.0, std::abs(a)); }

// One requested eigenvalue (a complex one stands for its conjugate pair too) with an
// orthonormal basis Qb of its eigenvector subspace S and the map Zm: eigenvector coordinates ->
// input direction z = -K v.
struct Target {
  cd pole;
  bool complex_pair = false;
  Eigen::MatrixXcd Qb;  // n x d, orthonormal
  Eigen::MatrixXcd Zm;  // r x d
  Eigen::VectorXcd v;   // current eigenvector (unit norm), in span(Qb)
  int copy = 0;         // index among equal poles (repeated pole), picks the start vector
};

// Null space of [A - lambda I, B]: basis of S and the matching input directions.
// Numerical rank of [A - p I, B] (n x (n + r)) from its singular values. Its null space, of
// dimension n + r - rank, holds the closed-loop eigenvector directions of p; a rank below r (the
// null space would have more directions than there are states) or a singular value that is not
// finite is a numerical failure of finite but extreme data (B negligible against A - p I), which
// the placement cannot go on from. (A rank below n at an uncontrollable mode is legitimate: the
// mode may stay where it is.)
int SubspaceRank(const Eigen::VectorXd& sv, double rank_tolerance, Eigen::Index n, Eigen::Index r, cd pole) {
  int rank = 0;
  for (Eigen::Index i = 0; i < sv.size(); ++i) {
    if (!std::isfinite(sv(i))) throw std::runtime_error("PlacePoles: the SVD of [A - p I, B] is not finite");
    if (sv(i) > rank_tolerance * sv(0)) ++rank;
  }
  if (rank < r) {
    std::ostringstream os;
    os << "PlacePoles: [A - p I, B] has numerical rank " << rank << " at p = " << pole << ", below the "
       << r << " input(s): B is negligible there to working precision (n = " << n << ")";
    throw std::runtime_error(os.str());
  }
  return rank;
}

void EigenvectorSubspace(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, Target& t,
                         double rank_tolerance) {
  const Eigen::Index n = A.rows(), r = B.cols();
  Eigen::MatrixXcd null;
  if (!t.complex_pair) {
    // Real pole: a real basis, so that the eigenvector and K stay real.
    Eigen::MatrixXd M(n, n + r);
    M.leftCols(n) = A - t.pole.real() * Eigen::MatrixXd::Identity(n, n);
    M.rightCols(r) = B;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(M, Eigen::ComputeFullV);
    const int rank = SubspaceRank(svd.singularValues(), rank_tolerance, n, r, t.pole);
    null = svd.matrixV().rightCols(n + r - rank).cast<cd>();
  } else {
    Eigen::MatrixXcd M(n, n + r);
    M.leftCols(n) = A.cast<cd>() - t.pole * Eigen::MatrixXcd::Identity(n, n);
    M.rightCols(r) = B.cast<cd>();
    Eigen::JacobiSVD<Eigen::MatrixXcd> svd(M, Eigen::ComputeFullV);
    const int rank = SubspaceRank(svd.singularValues(), rank_tolerance, n, r, t.pole);
    null = svd.matrixV().rightCols(n + r - rank);
  }
  const Eigen::Index d = null.cols();
  // [A - lambda I, B][U; Z] = 0 with U = Qb Rb: v = Qb c has input direction Z Rb^-1 c.
  Eigen::HouseholderQR<Eigen::MatrixXcd> qr(null.topRows(n));
  t.Qb = qr.householderQ() * Eigen::MatrixXcd::Identity(n, d);
  const Eigen::MatrixXcd Rb = qr.matrixQR().topRows(d).triangularView<Eigen::Upper>();
  t.Zm = Rb.transpose().triangularView<Eigen::Lower>().solve(null.bottomRows(r).transpose()).transpose();
}

// Real eigenvector matrix (v for a real pole, [Re v, Im v] for a pair) and input directions.
void Assemble(const std::vector<Target>& ts, Eigen::Index n, Eigen::Index r, Eigen::MatrixXd& V,
              Eigen::MatrixXd& Z) {
  V.resize(n, n);
  Z.resize(r, n);
  Eigen::Index col = 0;
  for (const Target& t : ts) {
    const Eigen::VectorXcd z = t.Zm * (t.Qb.adjoint() * t.v);
    if (!t.complex_pair) {
      V.col(col) = t.v.real();
      Z.col(col) = z.real();
      ++col;
    } else {
      V.col(col) = t.v.real();
      V.col(col + 1) = t.v.imag();
      Z.col(col) = z.real();
      Z.col(col + 1) = z.imag();
      col += 2;
    }
  }
}

// log |det V| with unit columns: the quantity KNV method 0 increases.
double LogAbsDetUnit(const Eigen::MatrixXd& V) {
  Eigen::MatrixXd U = V;
  for (Eigen::Index j = 0; j < U.cols(); ++j) {
    const double nj = U.col(j).norm();
    if (nj > 0) U.col(j) /= nj;
  }
  Eigen::PartialPivLU<Eigen::MatrixXd> lu(U);
  return lu.matrixLU().diagonal().cwiseAbs().array().log().sum();
}

double UnitColumnCondition(Eigen::MatrixXcd V) {
  for (Eigen::Index j = 0; j < V.cols(); ++j) V.col(j).normalize();
  Eigen::JacobiSVD<Eigen::MatrixXcd> svd(V);
  const Eigen::VectorXd& s = svd.singularValues();
  return s(s.size() - 1) > 0 ? s(0) / s(s.size() - 1) : std::numeric_limits<double>::infinity();
}

std::string PoleList(const Eigen::VectorXcd& p) {
  std::string s;
  for (Eigen::Index i = 0; i < p.size(); ++i) s += (i ? ", " : "") + linalg::FormatComplex(p(i));
  return s;
}

// Single input with a repeated pole: the gain is unique but the closed loop has a Jordan block,
// so there is no eigenvector basis to solve for. Orthogonal reduction to controller-Hessenberg
// form, T' A T = H upper Hessenberg and T' b = beta e1, then Ackermann's formula on that form:
// the controllability matrix of (H, beta e1) is upper triangular with last entry
// beta h21 h32 ... h(n,n-1), so k~ = e_n' p(H) / (beta prod h(i+1,i)) and K = k~ T'. The row
// e_n' p(H) is built factor by factor (H - lambda I, or H^2 - 2 Re(lambda) H + |lambda|^2 I for a
// pair), in real arithmetic; no controllability matrix and no characteristic polynomial is
// formed. A subdiagonal entry below rank_tolerance ||H|| ends the controllable part: the poles
// matching the remaining (uncontrollable) block's eigenvalues stay with it and the gain on it is 0.
Eigen::RowVectorXd SingleInputGain(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, const Eigen::VectorXcd& poles,
                                   double rank_tolerance, double pole_tolerance) {
  const Eigen::Index n = A.rows();
  Eigen::VectorXd v = b;  // Householder reflector P0 with P0 b = beta e1
  const double beta = (b(0) >= 0 ? -1.0 : 1.0) * b.norm();
  v(0) -= beta;
  Eigen::MatrixXd P0 = Eigen::MatrixXd::Identity(n, n);
  if (v.squaredNorm() > 0) P0 -= 2.0 * v * v.transpose() / v.squaredNorm();
  Eigen::HessenbergDecomposition<Eigen::MatrixXd> hd(P0 * A * P0);  // its Q leaves e1 fixed
  const Eigen::MatrixXd Qh = hd.matrixQ();
  const Eigen::MatrixXd T = P0 * Qh;
  Eigen::MatrixXd H = T.transpose() * A * T;
  Eigen::Index k = n;  // controllable part: leading k x k block
  const double hnorm = std::max(H.norm(), std::numeric_limits<double>::min());
  for (Eigen::Index i = 0; i + 1 < n; ++i) {
    if (std::abs(H(i + 1, i)) <= rank_tolerance * hnorm) {
      k = i + 1;
      break;
    }
  }
  // The poles for the controllable block: all but one match per uncontrollable eigenvalue.
  std::vector<bool> taken(poles.size(), false);
  if (k < n) {
    const Eigen::VectorXcd rest = Eigenvalues(H.bottomRightCorner(n - k, n - k));
    for (Eigen::Index j = 0; j < rest.size(); ++j) {
      Eigen::Index best = -1;
      for (Eigen::Index i = 0; i < poles.size(); ++i)
        if (!taken[i] && Same(poles(i), rest(j), kUncontrollableMatch) &&
            (best < 0 || std::abs(poles(i) - rest(j)) < std::abs(poles(best) - rest(j))))
          best = i;
      if (best < 0) Fail("mode " + linalg::FormatComplex(rest(j)) + " is uncontrollable and cannot be moved; asked " + PoleList(poles));
      taken[best] = true;
    }
  }
  const Eigen::MatrixXd H11 = H.topLeftCorner(k, k);
  Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(k);
  row(k - 1) = 1.0;
  std::vector<bool> done = taken;
  for (Eigen::Index i = 0; i < poles.size(); ++i) {
    if (done[i]) continue;
    done[i] = true;
    const cd z = poles(i);
    if (z.imag() == 0.0) {
      row = (row * H11 - z.real() * row).eval();
      continue;
    }
    for (Eigen::Index j = i + 1; j < poles.size(); ++j)
      if (!done[j] && Same(poles(j), std::conj(z), pole_tolerance)) {
        done[j] = true;
        break;
      }
    const Eigen::RowVectorXd r1 = row * H11;
    row = (r1 * H11 - 2.0 * z.real() * r1 + std::norm(z) * row).eval();
  }
  double denom = beta;
  for (Eigen::Index i = 0; i + 1 < k; ++i) denom *= H(i + 1, i);
  Eigen::RowVectorXd kt = Eigen::RowVectorXd::Zero(n);
  kt.head(k) = row / denom;
  return kt * T.transpose();
}

// Achieved poles matched to the requested ones (greedy on the globally closest pair), and the
// largest relative placement error.
void MatchPoles(const Eigen::VectorXcd& p, const Eigen::VectorXcd& got, PlacementResult& out) {
  const Eigen::Index n = p.size();
  out.achieved_poles.resize(n);
  out.relative_placement_error = 0;
  std::vector<bool> taken_req(n, false), taken_got(n, false);
  for (Eigen::Index k = 0; k < n; ++k) {
    double best = std::numeric_limits<double>::infinity();
    Eigen::Index bi = 0, bj = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (taken_req[i]) continue;
      for (Eigen::Index j = 0; j < n; ++j) {
        if (taken_got[j]) continue;
        const double dist = std::abs(p(i) - got(j));
        if (dist < best) {
          best = dist;
          bi = i;
          bj = j;
        }
      }
    }
    taken_req[bi] = taken_got[bj] = true;
    out.achieved_poles(bi) = got(bj);
    const double denom = std::abs(p(bi)) > 0 ? std::abs(p(bi)) : 1.0;
    out.relative_placement_error = std::max(out.relative_placement_error, best / denom);
  }
}

// Finite A, B and poles can still give a gain beyond double range (a mode reachable only
// through an input near the underflow limit): a numerical failure, not a gain.
void RequireFiniteGain(const Eigen::MatrixXd& K) {
  if (!K.allFinite()) throw std::runtime_error("PlacePoles: the gain overflows (not finite in double precision)");
}

PlacementResult PlaceSingleInputRepeated(const Eigen::MatrixXd& As, const Eigen::MatrixXd& Bs, const Eigen::MatrixXd& Wr,
                                         const Eigen::VectorXd& s, const Eigen::VectorXd& d, const Eigen::VectorXcd& p,
                                         int multiplicity, const PlacementOptions& options) {
  PlacementResult out;
  const Eigen::MatrixXd Ks = SingleInputGain(As, Bs.col(0), p, options.rank_tolerance, options.pole_tolerance);
  out.K = Wr * (s.asDiagonal() * Ks * d.cwiseInverse().asDiagonal());
  RequireFiniteGain(out.K);
  const Eigen::MatrixXd Acl = As - Bs * Ks;
  MatchPoles(p, Eigenvalues(Acl), out);
  // The computed eigenvectors of a Jordan block are nearly parallel: their condition number
  // (huge, or infinite) is the honest measure of how sensitive these poles are.
  Eigen::EigenSolver<Eigen::MatrixXd> es(Acl);
  const Eigen::MatrixXcd V = es.eigenvectors();
  out.eigenvector_condition_balanced = UnitColumnCondition(V);
  out.eigenvector_condition = UnitColumnCondition(d.cast<cd>().asDiagonal() * V);
  std::ostringstream w;
  w.precision(2);
  w << "a pole repeated " << multiplicity << " times with a single input: the closed loop has a " << multiplicity
    << " x " << multiplicity << " Jordan block (not diagonalisable), so a relative perturbation e of A - B K moves "
    << "those poles by about e^(1/" << multiplicity << ") (rounding, e = 1e-16: " << std::pow(1e-16, 1.0 / multiplicity)
    << " relative; placement error here " << out.relative_placement_error << ")";
  out.warnings.push_back(w.str());
  std::ostringstream method;
  method << "single-input Ackermann on the controller-Hessenberg form (" << (options.balance ? "balanced, " : "")
         << "rank(B) = 1, repeated poles)";
  out.method = method.str();
  return out;
}

// ---------------------------------------------------------------------------------------------
// Eigenvector refinement (MIMO): KNV method 0 maximises |det V| one column at a time and stops in
// a local optimum that can be several times worse conditioned than Tits-Yang's. The measure to
// lower is the one stated, kappa_2 of D V with unit columns (D the balancing scaling, so the
// original coordinates). Each eigenvector v_t = Qb_t c_t / ||c_t|| moves in its subspace (Qb_t an
// orthonormal basis of D S_t; V complex, a pair contributing v and conj v). Descent on
// f_p = log ||V||_p + log ||V^-1||_p, Schatten p-norms: p = 2 is the Frobenius condition (KNV's
// robustness measure, smooth), and continuation p = 2, 4, ..., 64 approaches log kappa_2 (p -> inf)
// while each stage stays smooth. With V = U S R^H, df_p = 2 Re tr(G^H dV) for
// G = (U S^(p-1) R^H / sum s^p - U S^-(p+1) R^H / sum s^-p) / 2. Projected gradient with
// Barzilai-Borwein steps and Armijo backtracking, from KNV's vectors and seeded random starts; the
// vectors of smallest kappa_2 are kept (never worse than KNV's).

Eigen::MatrixXcd ComplexEigenvectors(const std::vector<Target>& ts, Eigen::Index n) {
  Eigen::MatrixXcd Vc(n, n);
  Eigen::Index col = 0;
  for (const Target& t : ts) {
    Vc.col(col++) = t.v;
    if (t.complex_pair) Vc.col(col++) = t.v.conjugate();
  }
  return Vc;
}

// f_p and its gradient with respect to each target's coefficients c_t (||c_t|| = 1, v_t = Qb_t c_t).
double SchattenCondition(const std::vector<Target>& ts, Eigen::Index n, double p,
                         std::vector<Eigen::VectorXcd>* grad) {
  const Eigen::MatrixXcd V = ComplexEigenvectors(ts, n);
  Eigen::JacobiSVD<Eigen::MatrixXcd> svd(V, grad ? Eigen::ComputeFullU | Eigen::ComputeFullV : 0);
  const Eigen::VectorXd& s = svd.singularValues();
  const double smax = s(0), smin = s(n - 1);
  if (!(smin > 0) || !std::isfinite(smax)) return std::numeric_limits<double>::infinity();
  // Scaled sums: sum (s/smax)^p and sum (smin/s)^p, so that no power overflows.
  Eigen::VectorXd a(n), b(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    a(i) = std::pow(s(i) / smax, p);
    b(i) = std::pow(smin / s(i), p);
  }
  const double sa = a.sum(), sb = b.sum();
  const double f = std::log(smax / smin) + (std::log(sa) + std::log(sb)) / p;
  if (!grad) return f;
  // U diag(w) R^H with w_i = (a_i / s_i / sa - b_i / s_i / sb) / 2 (the powers rescaled).
  Eigen::VectorXd w(n);
  for (Eigen::Index i = 0; i < n; ++i) w(i) = 0.5 * (a(i) / sa - b(i) / sb) / s(i);
  const Eigen::MatrixXcd G = svd.matrixU() * w.cast<cd>().asDiagonal() * svd.matrixV().adjoint();
  grad->resize(ts.size());
  Eigen::Index col = 0;
  for (size_t i = 0; i < ts.size(); ++i) {
    const Target& t = ts[i];
    Eigen::VectorXcd g = G.col(col);
    if (t.complex_pair) g += G.col(col + 1).conjugate();
    g -= t.v * (t.v.adjoint() * g);  // tangent to the unit sphere
    Eigen::VectorXcd gc = t.Qb.adjoint() * g;
    if (!t.complex_pair) gc = gc.real().cast<cd>();  // a real pole keeps a real eigenvector
    (*grad)[i] = gc;
    col += t.complex_pair ? 2 : 1;
  }
  return f;
}

std::vector<Eigen::VectorXcd> Coefficients(const std::vector<Target>& ts) {
  std::vector<Eigen::VectorXcd> c;
  for (const Target& t : ts) c.push_back(t.Qb.adjoint() * t.v);
  return c;
}

void SetCoefficients(std::vector<Target>& ts, const std::vector<Eigen::VectorXcd>& c) {
  for (size_t i = 0; i < ts.size(); ++i) {
    Eigen::VectorXcd v = ts[i].Qb * c[i];
    if (!ts[i].complex_pair) v = v.real().cast<cd>();
    ts[i].v = v / v.norm();
  }
}

int Descend(std::vector<Target>& ts, Eigen::Index n, double p, int max_iterations) {
  std::vector<Eigen::VectorXcd> c = Coefficients(ts), g, c_new, g_new;
  double f = SchattenCondition(ts, n, p, &g);
  if (!std::isfinite(f)) return 0;
  double step = 1.0;
  int it = 0;
  for (; it < max_iterations; ++it) {
    double gg = 0;
    for (const auto& x : g) gg += x.squaredNorm();
    if (gg <= 1e-30) break;
    // Armijo backtracking along -g (then renormalised to unit coefficients).
    double f_new = INFINITY;
    std::vector<Target> trial = ts;
    for (int bt = 0; bt < 40; ++bt) {
      c_new = c;
      for (size_t i = 0; i < c.size(); ++i) {
        c_new[i] -= step * g[i];
        c_new[i] /= c_new[i].norm();
      }
      SetCoefficients(trial, c_new);
      f_new = SchattenCondition(trial, n, p, &g_new);
      if (f_new <= f - 1e-4 * step * gg) break;
      step *= 0.5;
    }
    if (!(f_new < f)) break;
    const double drop = f - f_new;
    // Barzilai-Borwein step for the next iteration: <s, s> / <s, y>.
    double ss = 0, sy = 0;
    for (size_t i = 0; i < c.size(); ++i) {
      const Eigen::VectorXcd si = c_new[i] - c[i], yi = g_new[i] - g[i];
      ss += si.squaredNorm();
      sy += (si.adjoint() * yi)(0).real();
    }
    step = sy > 0 ? std::min(ss / sy, 1e6) : 2 * step;
    ts = std::move(trial);
    c = c_new;
    g = g_new;
    f = f_new;
    if (drop < 1e-13 * std::max(1.0, std::abs(f))) break;
  }
  return it;
}

// ts in balanced coordinates; d the balancing scaling (x = D x~).
void RefineEigenvectors(std::vector<Target>& ts, const Eigen::VectorXd& d, const PlacementOptions& options,
                        int* iterations) {
  const Eigen::Index n = d.size();
  // The subspaces in the original coordinates, orthonormalised (a real pole's basis stays real).
  std::vector<Target> orig = ts;
  for (Target& t : orig) {
    const Eigen::MatrixXcd X = d.cast<cd>().asDiagonal() * t.Qb;
    if (t.complex_pair) {
      t.Qb = Eigen::HouseholderQR<Eigen::MatrixXcd>(X).householderQ() * Eigen::MatrixXcd::Identity(n, X.cols());
    } else {
      const Eigen::MatrixXd Xr = X.real();
      t.Qb = (Eigen::HouseholderQR<Eigen::MatrixXd>(Xr).householderQ() * Eigen::MatrixXd::Identity(n, X.cols()))
                 .cast<cd>();
    }
    t.v = d.cast<cd>().asDiagonal() * t.v;
    t.v.normalize();
  }
  double best = UnitColumnCondition(ComplexEigenvectors(orig, n));
  std::vector<Target> best_ts = orig;
  std::mt19937_64 rng(0x5eed19);
  std::normal_distribution<double> normal;
  for (int start = -1; start < options.refinement_random_starts; ++start) {
    std::vector<Target> trial = orig;  // start -1: from KNV's vectors
    if (start >= 0) {
      std::vector<Eigen::VectorXcd> c;
      for (const Target& t : trial) {
        Eigen::VectorXcd x(t.Qb.cols());
        for (Eigen::Index k = 0; k < x.size(); ++k) x(k) = t.complex_pair ? cd(normal(rng), normal(rng)) : cd(normal(rng), 0);
        c.push_back(x / x.norm());
      }
      SetCoefficients(trial, c);
    }
    for (double p = 2; p <= 64; p *= 2) *iterations += Descend(trial, n, p, options.refinement_max_iterations);
    const double cond = UnitColumnCondition(ComplexEigenvectors(trial, n));
    if (cond < best) {
      best = cond;
      best_ts = trial;
    }
  }
  // Back to the balanced coordinates: v~ = D^-1 v, in span of the balanced subspace.
  for (size_t i = 0; i < ts.size(); ++i) {
    Eigen::VectorXcd v = d.cwiseInverse().cast<cd>().asDiagonal() * best_ts[i].v;
    if (!ts[i].complex_pair) v = v.real().cast<cd>();
    ts[i].v = v / v.norm();
  }
}

}  // namespace

void PlacementOptions::Validate() const {
  auto bad = [](const char* field, double value, const char* rule) {
    std::ostringstream os;
    os << "PlacementOptions::" << field << " = " << value << " must be " << rule;
    throw std::invalid_argument(os.str());
  };
  if (max_sweeps < 0) bad("max_sweeps", max_sweeps, ">= 0");
  if (!(convergence_tolerance > 0 && convergence_tolerance < 1)) {
    bad("convergence_tolerance", convergence_tolerance, "in (0, 1)");
  }
  if (!(rank_tolerance > 0 && rank_tolerance < 1)) bad("rank_tolerance", rank_tolerance, "in (0, 1)");
  if (!(pole_tolerance > 0 && pole_tolerance < 1)) bad("pole_tolerance", pole_tolerance, "in (0, 1)");
  if (refinement_random_starts < 0) bad("refinement_random_starts", refinement_random_starts, ">= 0");
  if (refinement_max_iterations < 0) bad("refinement_max_iterations", refinement_max_iterations, ">= 0");
}

PlacementResult PlacePoles(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                           const Eigen::VectorXcd& poles, const PlacementOptions& options) {
  options.Validate();
  const Eigen::Index n = A.rows(), m = B.cols();
  if (A.cols() != n || n == 0) Fail("A must be square and non-empty");
  if (B.rows() != n || m == 0) Fail("B must be " + std::to_string(n) + " x m with m >= 1");
  if (poles.size() != n) {
    Fail("asked for " + std::to_string(poles.size()) + " poles, the plant has " +
         std::to_string(n) + " states");
  }
  if (!A.allFinite() || !B.allFinite()) Fail("A and B must be finite");
  if (!poles.allFinite()) Fail("poles must be finite");
  const double tol = options.pole_tolerance;

  // Real poles exactly real; complex poles in exact conjugate pairs.
  Eigen::VectorXcd p = poles;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (std::abs(p(i).imag()) <= tol * std::max(1.0, std::abs(p(i)))) p(i) = p(i).real();
  }
  std::vector<bool> used(n, false);
  std::vector<Target> targets;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (used[i]) continue;
    used[i] = true;
    Target t;
    if (p(i).imag() == 0.0) {
      t.pole = p(i);
    } else {
      Eigen::Index partner = -1;
      for (Eigen::Index j = 0; j < n; ++j) {
        if (!used[j] && Same(p(j), std::conj(p(i)), tol)) {
          partner = j;
          break;
        }
      }
      if (partner < 0) Fail("complex pole " + linalg::FormatComplex(p(i)) + " given without its conjugate");
      used[partner] = true;
      t.pole = p(i).imag() > 0 ? p(i) : std::conj(p(i));
      t.complex_pair = true;
    }
    targets.push_back(t);
  }

  // Inputs reduced to full column rank r: B W_r = U_r S_r, u = W_r u_r.
  Eigen::JacobiSVD<Eigen::MatrixXd> bsvd(B, Eigen::ComputeThinU | Eigen::ComputeThinV);
  int r = 0;
  for (Eigen::Index i = 0; i < bsvd.singularValues().size(); ++i) {
    if (bsvd.singularValues()(i) > options.rank_tolerance * bsvd.singularValues()(0)) ++r;
  }
  if (r == 0) Fail("B is zero: no pole can be moved");
  int max_multiplicity = 1;
  for (std::size_t a = 0; a < targets.size(); ++a) {
    int count = 0;
    for (std::size_t b = 0; b < targets.size(); ++b) {
      if (Same(targets[b].pole, targets[a].pole, tol)) {
        if (b < a) ++targets[a].copy;
        ++count;
      }
    }
    max_multiplicity = std::max(max_multiplicity, count);
    if (count > r && r > 1) {
      // With r > 1 inputs the gain is not unique and KNV solves for r-dimensional eigenvector
      // freedom per pole: at most r eigenvectors can share an eigenvalue with the loop still
      // diagonalisable (MATLAB's place and SciPy's place_poles have the same rule). A single
      // input has a unique gain and is placed below, Jordan block and all.
      std::ostringstream os;
      os << "pole " << linalg::FormatComplex(targets[a].pole) << " repeated " << count << " times exceeds rank(B) = " << r
         << ": with " << r << " independent inputs at most " << r
         << " closed-loop eigenvectors can share one eigenvalue, the loop staying diagonalisable (the rule of "
            "MATLAB's place); give distinct poles (e.g. spread by 1 %)";
      Fail(os.str());
    }
  }
  const Eigen::MatrixXd Wr = bsvd.matrixV().leftCols(r);

  // Balanced coordinates x = D x~, input scaling u_r = S u~ (powers of two, exact).
  const Eigen::VectorXd d = options.balance ? linalg::BalancingScaling(A, Eigen::MatrixXd(), Eigen::MatrixXd())
                                            : Eigen::VectorXd::Ones(n);
  const Eigen::MatrixXd As = d.cwiseInverse().asDiagonal() * A * d.asDiagonal();
  Eigen::MatrixXd Bs = d.cwiseInverse().asDiagonal() * (B * Wr);
  Eigen::VectorXd s(r);
  const double norm_a = std::max(As.norm(), 1.0);
  for (Eigen::Index j = 0; j < r; ++j) {
    s(j) = std::exp2(std::round(std::log2(norm_a / Bs.col(j).norm())));
    Bs.col(j) *= s(j);
  }

  const auto unctrl = linalg::UncontrollableModes(As, Bs, [](cd) { return true; }, options.rank_tolerance);
  for (const linalg::PbhDefect& u : unctrl) {
    bool asked = false;
    for (Eigen::Index i = 0; i < n; ++i) asked = asked || Same(u.eigenvalue, p(i), kUncontrollableMatch);
    if (!asked) {
      Fail("mode " + linalg::FormatComplex(u.eigenvalue) + " is uncontrollable and cannot be moved; asked " +
           PoleList(p));
    }
  }

  PlacementResult out;
  if (r == 1 && max_multiplicity > 1) return PlaceSingleInputRepeated(As, Bs, Wr, s, d, p, max_multiplicity, options);

  for (Target& t : targets) {
    EigenvectorSubspace(As, Bs, t, options.rank_tolerance);
    const Eigen::Index dim = t.Qb.cols();
    if (dim == 0) Fail("no eigenvector for pole " + linalg::FormatComplex(t.pole) + " (subspace is empty)");
    t.v = t.Qb.col(t.copy % dim);
  }

  const bool siso = std::all_of(targets.begin(), targets.end(),
                                [](const Target& t) { return t.Qb.cols() == 1; });
  Eigen::MatrixXd V, Z;
  Assemble(targets, n, r, V, Z);
  if (!siso) {
    // KNV method 0: make each eigenvector orthogonal to the span of all the others, projected
    // onto its own subspace; for a pair, [Re v, Im v] is pushed towards an orthonormal pair.
    double logdet = LogAbsDetUnit(V);
    for (int sweep = 0; sweep < options.max_sweeps; ++sweep) {
      Eigen::Index col = 0;
      for (Target& t : targets) {
        const Eigen::Index w = t.complex_pair ? 2 : 1;
        if (t.Qb.cols() > 1) {
          Eigen::MatrixXd others(n, n - w);
          others << V.leftCols(col), V.rightCols(n - col - w);
          Eigen::HouseholderQR<Eigen::MatrixXd> qr(others);
          const Eigen::MatrixXd Qo = qr.householderQ();
          Eigen::VectorXcd v;
          if (t.complex_pair) {
            // The ideal pair direction q1 +/- i q2 spans the complement of the other columns;
            // the two orientations project differently onto S: keep the closer one.
            const Eigen::VectorXcd q1 = Qo.col(n - 2).cast<cd>(), q2 = Qo.col(n - 1).cast<cd>();
            const Eigen::VectorXcd vp = t.Qb * (t.Qb.adjoint() * (q1 + cd(0, 1) * q2));
            const Eigen::VectorXcd vm = t.Qb * (t.Qb.adjoint() * (q1 - cd(0, 1) * q2));
            v = vp.norm() >= vm.norm() ? vp : vm;
          } else {
            v = t.Qb * (t.Qb.adjoint() * Qo.col(n - 1).cast<cd>());
          }
          if (!t.complex_pair) v = v.real().cast<cd>();  // Qb is real for a real pole
          const double nv = v.norm();
          if (nv > 0) {
            t.v = v / nv;
            const Eigen::VectorXcd z = t.Zm * (t.Qb.adjoint() * t.v);
            V.col(col) = t.v.real();
            Z.col(col) = z.real();
            if (t.complex_pair) {
              V.col(col + 1) = t.v.imag();
              Z.col(col + 1) = z.imag();
            }
          }
        }
        col += w;
      }
      out.sweeps = sweep + 1;
      const double next = LogAbsDetUnit(V);
      const bool done = std::abs(next - logdet) <= options.convergence_tolerance * std::max(1.0, std::abs(logdet));
      logdet = next;
      if (done) break;
    }
    if (options.refine) {
      RefineEigenvectors(targets, d, options, &out.refinement_iterations);
      Assemble(targets, n, r, V, Z);
    }
  }

  // K~ V = -Z.
  Eigen::FullPivLU<Eigen::MatrixXd> lu(V.transpose());
  if (!lu.isInvertible()) Fail("the closed-loop eigenvector matrix is singular (poles " + PoleList(p) + ")");
  const Eigen::MatrixXd Ks = -lu.solve(Z.transpose()).transpose();
  out.K = Wr * (s.asDiagonal() * Ks * d.cwiseInverse().asDiagonal());
  RequireFiniteGain(out.K);

  // Achieved poles on the balanced closed loop (eigenvalues are invariant under the scaling).
  MatchPoles(p, Eigenvalues(As - Bs * Ks), out);

  // Eigenvector conditioning from the complex eigenvectors (v, conj v).
  Eigen::MatrixXcd Vc(n, n);
  Eigen::Index col = 0;
  for (const Target& t : targets) {
    Vc.col(col++) = t.v;
    if (t.complex_pair) Vc.col(col++) = t.v.conjugate();
  }
  out.eigenvector_condition_balanced = UnitColumnCondition(Vc);
  out.eigenvector_condition = UnitColumnCondition(d.cast<cd>().asDiagonal() * Vc);
  std::ostringstream method;
  method << (siso ? "SISO eigenvector method" : "KNV method 0") << " (" << (options.balance ? "balanced, " : "")
         << "rank(B) = " << r << (siso ? "" : ", " + std::to_string(out.sweeps) + " sweeps");
  if (!siso && options.refine)
    method << ", then descent on the Schatten-p condition (p = 2, 4, ..., 64) from KNV and " << options.refinement_random_starts << " seeded random starts, "
           << out.refinement_iterations << " iterations, best 2-norm condition kept";
  method << ")";
  out.method = method.str();
  return out;
}

}  // namespace gaintune::design
