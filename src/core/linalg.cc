#include "gaintune/core/linalg.h"
#include "gaintune/core/dense.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace gaintune::linalg {
namespace {

using cd = std::complex<double>;

// Balancing uses radix 2 so the scaled matrices are exact (LAPACK dgebal).
constexpr double kRadix = 2.0;
// A sweep that improves the row + column mass by less than 5 % stops (LAPACK dgebal).
constexpr double kBalanceImprovement = 0.95;
constexpr int kMaxBalanceSweeps = 100;
// Singularity test of the triangular Sylvester / Stein systems: a pivot below this times the
// scale of the problem means A and -B (or 1/A) share an eigenvalue to working precision.
constexpr double kSingularPivot = 1e3 * std::numeric_limits<double>::epsilon();
// Hager / Higham estimator: five iterations are what LAPACK dlacon uses.
constexpr int kMaxEstimatorIterations = 5;

void RequireSquare(const char* fn, const char* name, Eigen::Index rows, Eigen::Index cols) {
  if (rows != cols) {
    std::ostringstream msg;
    msg << fn << ": " << name << " must be square, got " << rows << " x " << cols;
    throw std::invalid_argument(msg.str());
  }
}

// Eigen's Schur and QR iterations index out of bounds on a NaN or infinite entry (the deflation
// test never passes), so every solver built on them refuses such input first. A runtime_error:
// a non-finite iterate is a numerical failure of the caller's iteration, not a programming error.
template <typename Derived>
void RequireFinite(const char* fn, const char* name, const Eigen::MatrixBase<Derived>& M) {
  if (!M.allFinite()) {
    throw std::runtime_error(std::string(fn) + ": " + name + " has a NaN or infinite entry");
  }
}

struct SchurForm {
  Eigen::MatrixXcd T, U;  // M = U T U^H, T upper triangular
};

// M * 2^k in two exact halves (2^k alone overflows for k beyond 1023).
Eigen::MatrixXcd ScaleByPowerOfTwo(const Eigen::MatrixXcd& M, int k) {
  return (M * std::ldexp(1.0, k / 2)) * std::ldexp(1.0, k - k / 2);
}

// Complex Schur form through Eigen, on M scaled by a power of two to unit magnitude (exact) and
// scaled back. Eigen 3.4's ComplexSchur reads outside T when a 2 x 2 block has not converged
// after 10 iterations (its exceptional shift uses T(iu-1, iu-2) with iu = 1), which happens when
// products of the entries underflow (entries near 1e-225, found by fuzz/design_fuzz.cc); at unit
// scale the 2 x 2 iteration converges in a step or two.
SchurForm ComplexSchurForm(const char* fn, const char* name, const Eigen::MatrixXcd& M) {
  RequireFinite(fn, name, M);
  SchurForm out;
  if (M.size() == 0) {
    out.T = M;
    out.U = M;
    return out;
  }
  const double m = M.cwiseAbs().maxCoeff();
  int e = 0;
  if (m > 0.0) std::frexp(m, &e);
  Eigen::ComplexSchur<Eigen::MatrixXcd> schur(ScaleByPowerOfTwo(M, -e), true);
  if (schur.info() != Eigen::Success) {
    throw std::runtime_error(std::string(fn) + ": the QR algorithm did not converge on " + name);
  }
  out.T = ScaleByPowerOfTwo(schur.matrixT(), e);
  out.U = schur.matrixU();
  return out;
}

}  // namespace

Eigen::VectorXd BalancingScaling(const Eigen::MatrixXd& A, const Eigen::MatrixXd& G,
                                 const Eigen::MatrixXd& Q) {
  RequireSquare("BalancingScaling", "A", A.rows(), A.cols());
  const Eigen::Index n = A.rows();
  const bool has_g = G.size() > 0, has_q = Q.size() > 0;
  if ((has_g && (G.rows() != n || G.cols() != n)) || (has_q && (Q.rows() != n || Q.cols() != n))) {
    throw std::invalid_argument("BalancingScaling: G and Q must be n x n or empty");
  }
  // The diagonal of A is left out of the masses by zeroing it, not by subtracting it from the
  // row and column sums: (1 + 1e-20) - 1 = 0 would hide an off-diagonal 1e-20 entirely.
  Eigen::MatrixXd a = A.cwiseAbs(), g, q;
  a.diagonal().setZero();
  if (has_g) g = G.cwiseAbs();
  if (has_q) q = Q.cwiseAbs();
  Eigen::VectorXd d = Eigen::VectorXd::Ones(n);
  // Each scale factor stays within 2^+-kMaxScalingExponent (no overflow, no runaway on reducible
  // matrices, where Parlett-Reinsch need not converge).
  const double d_max = std::ldexp(1.0, kMaxScalingExponent), d_min = 1.0 / d_max;
  for (int sweep = 0; sweep < kMaxBalanceSweeps; ++sweep) {
    bool converged = true;
    for (Eigen::Index i = 0; i < n; ++i) {
      // Mass multiplied by f when d_i *= f: column i of A and row/column i of Q; divided by f:
      // row i of A and row/column i of G.
      double c = a.col(i).sum();
      double r = a.row(i).sum();
      if (has_q) c += q.col(i).sum();
      if (has_g) r += g.row(i).sum();
      if (c == 0.0 || r == 0.0 || !std::isfinite(c) || !std::isfinite(r)) continue;
      const double s = c + r, c0 = c;
      double f = 1.0;
      double g_lo = r / kRadix;
      while (c < g_lo) {
        f *= kRadix;
        c *= kRadix * kRadix;
      }
      double g_hi = r * kRadix;
      while (c >= g_hi) {
        f /= kRadix;
        c /= kRadix * kRadix;
      }
      if (d(i) * f > d_max) f = d_max / d(i);
      if (d(i) * f < d_min) f = d_min / d(i);
      c = c0 * f * f;  // the loops above track c f^2
      if (f != 1.0 && (c + r) / f < kBalanceImprovement * s) {
        converged = false;
        d(i) *= f;
        a.col(i) *= f;
        a.row(i) /= f;
        if (has_q) {
          q.col(i) *= f;
          q.row(i) *= f;
        }
        if (has_g) {
          g.col(i) /= f;
          g.row(i) /= f;
        }
      }
    }
    if (converged) break;
  }
  return d;
}

OrderedSchur OrderedComplexSchur(const Eigen::MatrixXcd& M,
                                 const std::function<bool(std::complex<double>)>& select) {
  RequireSquare("OrderedComplexSchur", "M", M.rows(), M.cols());
  const Eigen::Index n = M.rows();
  SchurForm schur = ComplexSchurForm("OrderedComplexSchur", "M", M);
  OrderedSchur out;
  out.T = std::move(schur.T);
  out.U = std::move(schur.U);
  // Selection is decided once, on the computed eigenvalues, so that swaps (which perturb the
  // diagonal by rounding) cannot change it.
  std::vector<char> selected(n);
  for (Eigen::Index i = 0; i < n; ++i) selected[i] = select(out.T(i, i));
  Eigen::Index next = 0;  // first position not yet holding a selected eigenvalue
  for (Eigen::Index j = 0; j < n; ++j) {
    if (!selected[j]) continue;
    // Bubble the eigenvalue at j up to `next` with adjacent swaps.
    for (Eigen::Index k = j - 1; k >= next; --k) {
      const cd a = out.T(k, k), b = out.T(k + 1, k + 1), t = out.T(k, k + 1);
      // Unitary G = [v w] with v the eigenvector of [a t; 0 b] for b: G^H T G = [b *; 0 a].
      cd v0 = t, v1 = b - a;
      const double nv = std::hypot(std::abs(v0), std::abs(v1));
      if (nv == 0.0) {
        std::swap(selected[k], selected[k + 1]);
        continue;  // equal eigenvalues and t = 0: already diagonal, a swap is a no-op
      }
      v0 /= nv;
      v1 /= nv;
      Eigen::Matrix2cd G;
      G << v0, -std::conj(v1), v1, std::conj(v0);
      out.T.middleRows(k, 2) = G.adjoint() * out.T.middleRows(k, 2);
      out.T.middleCols(k, 2) = out.T.middleCols(k, 2) * G;
      out.U.middleCols(k, 2) = out.U.middleCols(k, 2) * G;
      out.T(k + 1, k) = 0.0;
      std::swap(selected[k], selected[k + 1]);
    }
    ++next;
  }
  out.num_selected = static_cast<int>(next);
  return out;
}

Eigen::MatrixXcd SolveSylvester(const Eigen::MatrixXcd& A, const Eigen::MatrixXcd& B,
                                const Eigen::MatrixXcd& C) {
  RequireSquare("SolveSylvester", "A", A.rows(), A.cols());
  RequireSquare("SolveSylvester", "B", B.rows(), B.cols());
  if (C.rows() != A.rows() || C.cols() != B.rows()) {
    throw std::invalid_argument("SolveSylvester: C must be rows(A) x rows(B)");
  }
  RequireFinite("SolveSylvester", "C", C);
  const Eigen::Index n = A.rows(), m = B.rows();
  const SchurForm sa = ComplexSchurForm("SolveSylvester", "A", A);
  const SchurForm sb = ComplexSchurForm("SolveSylvester", "B", B);
  const Eigen::MatrixXcd& Ta = sa.T;
  const Eigen::MatrixXcd& Tb = sb.T;
  // Ta Y + Y Tb = F with Y = Ua^H X Ub; column j needs columns < j, row i needs rows > i.
  Eigen::MatrixXcd Y = sa.U.adjoint() * C * sb.U;
  const double scale = std::max({A.cwiseAbs().maxCoeff(), B.cwiseAbs().maxCoeff(),
                                 std::numeric_limits<double>::min()});
  for (Eigen::Index j = 0; j < m; ++j) {
    if (j > 0) Y.col(j) -= Y.leftCols(j) * Tb.col(j).head(j);
    // (Ta + Tb(j,j) I) y = rhs, upper triangular.
    for (Eigen::Index i = n - 1; i >= 0; --i) {
      cd rhs = Y(i, j);
      if (i + 1 < n) {
        rhs -= Ta.row(i).tail(n - i - 1).transpose().cwiseProduct(Y.col(j).tail(n - i - 1)).sum();
      }
      const cd pivot = Ta(i, i) + Tb(j, j);
      if (std::abs(pivot) <= kSingularPivot * scale) {
        throw std::runtime_error(
            "SolveSylvester: A and -B have a common eigenvalue; the equation is singular");
      }
      Y(i, j) = rhs / pivot;
    }
  }
  return sa.U * Y * sb.U.adjoint();
}

Eigen::MatrixXd SolveContinuousLyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q,
                                        Eigen::VectorXcd* eigenvalues) {
  RequireSquare("SolveContinuousLyapunov", "A", A.rows(), A.cols());
  if (Q.rows() != A.rows() || Q.cols() != A.rows()) {
    throw std::invalid_argument("SolveContinuousLyapunov: Q must be n x n");
  }
  RequireFinite("SolveContinuousLyapunov", "Q", Q);
  const Eigen::Index n = A.rows();
  const SchurForm s = ComplexSchurForm("SolveContinuousLyapunov", "A", A.cast<cd>());
  const Eigen::MatrixXcd& T = s.T;
  const Eigen::MatrixXcd& U = s.U;
  if (eigenvalues) *eigenvalues = T.diagonal();
  // T^H Y + Y T = -F, F = U^H Q U: entry (i, j) needs rows < i of column j and columns < j of
  // row i, so sweep columns left to right and rows top to bottom.
  Eigen::MatrixXcd Y = -(U.adjoint() * Q.cast<cd>() * U);
  const double scale = std::max(A.cwiseAbs().maxCoeff(), std::numeric_limits<double>::min());
  for (Eigen::Index j = 0; j < n; ++j) {
    if (j > 0) Y.col(j) -= Y.leftCols(j) * T.col(j).head(j);
    for (Eigen::Index i = 0; i < n; ++i) {
      cd rhs = Y(i, j);
      // sum_{k<i} conj(T(k,i)) Y(k,j)
      if (i > 0) rhs -= T.col(i).head(i).dot(Y.col(j).head(i));
      const cd pivot = std::conj(T(i, i)) + T(j, j);
      if (std::abs(pivot) <= kSingularPivot * scale) {
        throw std::runtime_error(
            "SolveContinuousLyapunov: A has eigenvalues lambda, mu with lambda + conj(mu) = 0");
      }
      Y(i, j) = rhs / pivot;
    }
  }
  Eigen::MatrixXd X = (U * Y * U.adjoint()).real();
  if (Q.isApprox(Q.transpose(), 0.0)) X = 0.5 * (X + X.transpose()).eval();
  return X;
}

Eigen::MatrixXd SolveDiscreteLyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q) {
  RequireSquare("SolveDiscreteLyapunov", "A", A.rows(), A.cols());
  if (Q.rows() != A.rows() || Q.cols() != A.rows()) {
    throw std::invalid_argument("SolveDiscreteLyapunov: Q must be n x n");
  }
  RequireFinite("SolveDiscreteLyapunov", "Q", Q);
  const Eigen::Index n = A.rows();
  const SchurForm s = ComplexSchurForm("SolveDiscreteLyapunov", "A", A.cast<cd>());
  const Eigen::MatrixXcd& T = s.T;
  const Eigen::MatrixXcd& U = s.U;
  const Eigen::MatrixXcd Th = T.adjoint();  // lower triangular
  // T^H Y T - Y = -F. Column j: (T(j,j) T^H - I) y_j = -f_j - T^H sum_{l<j} y_l T(l,j).
  Eigen::MatrixXcd Y = -(U.adjoint() * Q.cast<cd>() * U);
  const double scale = std::max(1.0, A.cwiseAbs().maxCoeff() * A.cwiseAbs().maxCoeff());
  for (Eigen::Index j = 0; j < n; ++j) {
    Eigen::VectorXcd rhs = Y.col(j);
    if (j > 0) rhs -= Th * (Y.leftCols(j) * T.col(j).head(j));
    // Forward substitution with the lower-triangular (T(j,j) T^H - I).
    for (Eigen::Index i = 0; i < n; ++i) {
      cd r = rhs(i);
      if (i > 0) r -= T(j, j) * Th.row(i).head(i).transpose().cwiseProduct(Y.col(j).head(i)).sum();
      const cd pivot = T(j, j) * Th(i, i) - 1.0;
      if (std::abs(pivot) <= kSingularPivot * scale) {
        throw std::runtime_error(
            "SolveDiscreteLyapunov: A has eigenvalues lambda, mu with conj(lambda) mu = 1");
      }
      Y(i, j) = r / pivot;
    }
  }
  Eigen::MatrixXd X = (U * Y * U.adjoint()).real();
  if (Q.isApprox(Q.transpose(), 0.0)) X = 0.5 * (X + X.transpose()).eval();
  return X;
}

double EstimateInverseOneNorm(
    int n, const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& inverse,
    const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& adjoint_inverse) {
  if (n <= 0) return 0.0;
  const Eigen::Index N = static_cast<Eigen::Index>(n) * n;
  auto as_matrix = [n](const Eigen::VectorXd& v) {
    return Eigen::Map<const Eigen::MatrixXd>(v.data(), n, n).eval();
  };
  auto as_vector = [N](const Eigen::MatrixXd& M) {
    return Eigen::Map<const Eigen::VectorXd>(M.data(), N).eval();
  };
  Eigen::VectorXd x = Eigen::VectorXd::Constant(N, 1.0 / static_cast<double>(N));
  double estimate = 0.0;
  Eigen::Index last_j = -1;
  for (int it = 0; it < kMaxEstimatorIterations; ++it) {
    const Eigen::VectorXd y = as_vector(inverse(as_matrix(x)));
    const double norm_y = y.lpNorm<1>();
    if (it > 0 && norm_y <= estimate) break;
    estimate = norm_y;
    Eigen::VectorXd xi = y.unaryExpr([](double v) { return v >= 0.0 ? 1.0 : -1.0; });
    const Eigen::VectorXd z = as_vector(adjoint_inverse(as_matrix(xi)));
    Eigen::Index j = 0;
    const double zmax = z.cwiseAbs().maxCoeff(&j);
    if (zmax <= z.dot(x) || j == last_j) break;
    last_j = j;
    x.setZero();
    x(j) = 1.0;
  }
  return estimate;
}

int NumericalRank(const Eigen::MatrixXd& M, double tolerance) {
  if (M.size() == 0) return 0;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(M);
  const Eigen::VectorXd& s = svd.singularValues();
  int rank = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    if (s(i) > tolerance * s(0)) ++rank;
  }
  return rank;
}

std::vector<PbhDefect> UncontrollableModes(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                           const std::function<bool(std::complex<double>)>& in_region,
                                           double rank_tolerance) {
  RequireSquare("UncontrollableModes", "A", A.rows(), A.cols());
  const Eigen::Index n = A.rows(), m = B.cols();
  if (B.rows() != n) throw std::invalid_argument("UncontrollableModes: B must have rows(A) rows");
  std::vector<PbhDefect> defects;
  if (n == 0) return defects;
  const double norm_a = std::max(A.norm(), std::numeric_limits<double>::min());
  Eigen::MatrixXcd Bs = B.cast<cd>();
  for (Eigen::Index j = 0; j < m; ++j) {
    const double nb = B.col(j).norm();
    if (nb > 0.0) Bs.col(j) *= norm_a / nb;
  }
  bool converged = false;
  const Eigen::VectorXcd lambda = Eigenvalues(A, &converged);
  if (!converged) {
    throw std::runtime_error("UncontrollableModes: eigenvalue computation did not converge");
  }
  for (Eigen::Index k = 0; k < n; ++k) {
    if (!in_region(lambda(k))) continue;
    Eigen::MatrixXcd M(n, n + m);
    M.leftCols(n) = A.cast<cd>() - lambda(k) * Eigen::MatrixXcd::Identity(n, n);
    M.rightCols(m) = Bs;
    Eigen::JacobiSVD<Eigen::MatrixXcd> svd(M);
    const Eigen::VectorXd& s = svd.singularValues();
    int rank = 0;
    for (Eigen::Index i = 0; i < s.size(); ++i) {
      if (s(i) > rank_tolerance * std::max(s(0), norm_a)) ++rank;
    }
    if (rank < n) defects.push_back({lambda(k), rank});
  }
  return defects;
}

double UncontrollableRho(Eigen::Index n) {
  return 1e3 * static_cast<double>(std::max<Eigen::Index>(n, 1)) *
         std::numeric_limits<double>::epsilon();
}

Eigen::VectorXd ControllabilityScaling(const Eigen::MatrixXd& A) {
  RequireSquare("ControllabilityScaling", "A", A.rows(), A.cols());
  const Eigen::Index n = A.rows();
  Eigen::VectorXi e = Eigen::VectorXi::Zero(n);  // d_i = 2^e_i
  if (n == 0) return Eigen::VectorXd();
  Eigen::MatrixXd a = A.cwiseAbs();
  const Eigen::VectorXd diag = a.diagonal();
  a.diagonal().setZero();
  // The similarity-invariant size of A: its diagonal and the geometric means of the pairs.
  double size = diag.maxCoeff();
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = 0; j < i; ++j) size = std::max(size, std::sqrt(a(i, j) * a(j, i)));
  if (!(size > 0.0)) size = a.maxCoeff() > 0.0 ? a.maxCoeff() : 1.0;
  // Isolated states (dgebal would permute them out): no off-diagonal mass to or from the rest.
  std::vector<char> isolated(n, 0);
  for (bool changed = true; changed;) {
    changed = false;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (isolated[i]) continue;
      double c = 0.0, r = 0.0;
      for (Eigen::Index j = 0; j < n; ++j) {
        if (isolated[j]) continue;
        c += a(j, i);
        r += a(i, j);
      }
      if (c == 0.0 || r == 0.0) {
        isolated[i] = 1;
        changed = true;
      }
    }
  }
  for (int phase = 0; phase < 2; ++phase) {
    for (int sweep = 0; sweep < kMaxBalanceSweeps; ++sweep) {
      bool converged = true;
      for (Eigen::Index i = 0; i < n; ++i) {
        if (static_cast<bool>(isolated[i]) != (phase == 1)) continue;
        double c = 0.0, r = 0.0;
        for (Eigen::Index j = 0; j < n; ++j) {
          if (phase == 0 && isolated[j]) continue;
          c += a(j, i);
          r += a(i, j);
        }
        if ((c == 0.0 && r == 0.0) || !std::isfinite(c) || !std::isfinite(r)) continue;
        int k;
        if (c == 0.0) {
          k = static_cast<int>(std::lround(std::log2(r / size)));  // row mass / f = size
        } else if (r == 0.0) {
          k = static_cast<int>(std::lround(std::log2(size / c)));  // column mass * f = size
        } else {
          k = static_cast<int>(std::lround(0.5 * std::log2(r / c)));  // c f = r / f
        }
        const int target = std::clamp(e(i) + k, -kMaxScalingExponent, kMaxScalingExponent);
        k = target - e(i);
        if (k == 0) continue;
        const double f = std::ldexp(1.0, k);
        if (c > 0.0 && r > 0.0 && c * f + r / f >= kBalanceImprovement * (c + r)) continue;
        converged = false;
        e(i) = target;
        a.col(i) *= f;
        a.row(i) /= f;
      }
      if (converged) break;
    }
  }
  Eigen::VectorXd d(n);
  for (Eigen::Index i = 0; i < n; ++i) d(i) = std::ldexp(1.0, e(i));
  return d;
}

std::vector<ModeTest> ClassifyModes(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                    const std::function<bool(std::complex<double>)>& in_region) {
  RequireSquare("ClassifyModes", "A", A.rows(), A.cols());
  const Eigen::Index n = A.rows(), m = B.cols();
  if (B.rows() != n) throw std::invalid_argument("ClassifyModes: B must have rows(A) rows");
  if (!A.allFinite() || !B.allFinite()) {
    throw std::invalid_argument("ClassifyModes: A and B must be finite");
  }
  std::vector<ModeTest> out;
  if (n == 0) return out;
  const Eigen::VectorXd d = ControllabilityScaling(A);
  const Eigen::VectorXd di = d.cwiseInverse();
  const Eigen::MatrixXd As = di.asDiagonal() * A * d.asDiagonal();
  Eigen::MatrixXd Bs = di.asDiagonal() * B;
  const double norm_a = std::max(As.norm(), std::numeric_limits<double>::min());
  for (Eigen::Index j = 0; j < m; ++j) {
    const double nb = Bs.col(j).norm();
    if (nb > 0.0) Bs.col(j) *= std::exp2(std::round(std::log2(norm_a / nb)));
  }
  bool converged = false;
  const Eigen::VectorXcd lambda = Eigenvalues(As, &converged);
  if (!converged) {
    throw std::runtime_error("ClassifyModes: eigenvalue computation did not converge");
  }
  const double floor = UncontrollableRho(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    if (in_region && !in_region(lambda(k))) continue;
    Eigen::MatrixXcd M(n, n + m);
    M.leftCols(n) = As.cast<cd>();
    M.leftCols(n).diagonal().array() -= lambda(k);
    M.rightCols(m) = Bs.cast<cd>();
    Eigen::JacobiSVD<Eigen::MatrixXcd> svd(M);
    const Eigen::VectorXd& s = svd.singularValues();
    ModeTest t;
    t.eigenvalue = lambda(k);
    t.rho = s(0) > 0.0 && s.size() >= n ? s(n - 1) / s(0) : 0.0;
    for (Eigen::Index i = 0; i < s.size(); ++i) t.rank += s(i) > kControllableRho * s(0) ? 1 : 0;
    t.verdict = t.rho > kControllableRho ? ModeVerdict::kControllable
                : t.rho <= floor         ? ModeVerdict::kUncontrollable
                                         : ModeVerdict::kInconclusive;
    out.push_back(t);
  }
  return out;
}

bool NeedsControl(std::complex<double> z, bool discrete) {
  constexpr double kMargin = 1e-12;
  return discrete ? std::abs(z) >= 1.0 - kMargin : z.real() >= -kMargin * std::max(1.0, std::abs(z));
}

StabilisabilityVerdict CheckStabilisability(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                            bool discrete) {
  StabilisabilityVerdict v;
  const auto modes = ClassifyModes(A, B, [discrete](cd z) { return NeedsControl(z, discrete); });
  for (const ModeTest& t : modes) {
    if (t.verdict == ModeVerdict::kUncontrollable) v.uncontrollable.push_back(t);
    if (t.verdict == ModeVerdict::kInconclusive) v.inconclusive.push_back(t);
  }
  std::ostringstream os;
  if (!v.uncontrollable.empty()) {
    v.kind = StabilisabilityVerdict::kNotStabilisable;
    const ModeTest& t = v.uncontrollable.front();
    os << "mode " << FormatComplex(t.eigenvalue) << " is uncontrollable (PBH rank " << t.rank
       << " < " << A.rows() << ")";
  } else if (!v.inconclusive.empty()) {
    v.kind = StabilisabilityVerdict::kInconclusive;
    const ModeTest& t = v.inconclusive.front();
    os.precision(3);
    os << "stabilisability numerically inconclusive: mode " << FormatComplex(t.eigenvalue)
       << " has sigma_min / sigma_max = " << t.rho << " on the balanced [A - lambda I, B] (between "
       << UncontrollableRho(A.rows()) << " and " << kControllableRho << "); treated as controllable";
  }
  v.message = os.str();
  return v;
}

std::vector<std::complex<double>> UnstabilisableModes(const Eigen::MatrixXd& A,
                                                      const Eigen::MatrixXd& B, bool discrete) {
  std::vector<std::complex<double>> out;
  for (const ModeTest& t : CheckStabilisability(A, B, discrete).uncontrollable) out.push_back(t.eigenvalue);
  return out;
}

std::string FormatComplex(std::complex<double> z) {
  // Imaginary parts at rounding level of the modulus print as 0 (eigenvalues of real matrices).
  const double tiny = 1e-14 * std::abs(z);
  double re = std::abs(z.real()) <= tiny ? 0.0 : z.real();
  double im = std::abs(z.imag()) <= tiny ? 0.0 : z.imag();
  std::ostringstream os;
  os.precision(6);
  os << re << (im < 0.0 ? "-" : "+") << std::abs(im) << "i";
  return os.str();
}

}  // namespace gaintune::linalg
