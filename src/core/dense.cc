#include "gaintune/core/dense.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>

namespace gaintune {

namespace {
void Balance(const Eigen::MatrixXd& M, Eigen::VectorXd* d, Eigen::MatrixXd* balanced);
}  // namespace

Eigen::VectorXcd Eigenvalues(const Eigen::MatrixXd& A, bool* converged) {
  // Eigen's QR iteration is not safe on NaN or infinite entries: such a matrix has no computed
  // spectrum, reported as NaN eigenvalues and converged = false.
  if (!A.allFinite()) {
    if (converged) *converged = false;
    return Eigen::VectorXcd::Constant(A.rows(), std::complex<double>(std::nan(""), std::nan("")));
  }
  // A badly scaled matrix (a hydraulic actuator's pressure in Pa next to positions in m: entries
  // from 1e-10 to 5e12) is balanced first, as LAPACK's dgeev does (an exact similarity by powers
  // of two), when that reduces its norm by more than 2^10; a well-scaled matrix keeps its
  // unbalanced eigenvalues bit for bit.
  Eigen::VectorXd d;
  Eigen::MatrixXd B;
  Balance(A, &d, &B);
  const bool balance = !(d.array() == 1).all() &&
                       A.cwiseAbs().colwise().sum().maxCoeff() > 1024 * B.cwiseAbs().colwise().sum().maxCoeff();
  const Eigen::EigenSolver<Eigen::MatrixXd> eig(balance ? B : A, false);
  if (converged) *converged = eig.info() == Eigen::Success;
  return eig.eigenvalues();
}

Eigen::MatrixXd MatrixExponential(const Eigen::MatrixXd& M) { return M.exp(); }

void MatrixExponential(const Eigen::MatrixXd& M, Eigen::MatrixXd& out) { out = M.exp(); }

namespace {
// d and the balanced B = D^-1 M D (scaled in place, exactly: powers of two).
void Balance(const Eigen::MatrixXd& M, Eigen::VectorXd* d, Eigen::MatrixXd* balanced) {
  // Parlett and Reinsch (1969) as LAPACK's dgebal does it, with the 1-norms of the off-diagonal
  // parts of each row and column and the 0.95 acceptance test; factors are powers of two.
  const Eigen::Index n = M.rows();
  d->setOnes(n);
  Eigen::MatrixXd& B = *balanced;
  B = M;
  if (!M.allFinite()) return;
  bool changed = true;
  for (int sweep = 0; changed && sweep < 100; ++sweep) {
    changed = false;
    for (Eigen::Index i = 0; i < n; ++i) {
      double c = B.col(i).cwiseAbs().sum() - std::abs(B(i, i));
      double r = B.row(i).cwiseAbs().sum() - std::abs(B(i, i));
      if (c == 0 || r == 0) continue;
      const double s = c + r;
      double f = 1, g = r / 2;
      for (int k = 0; c < g && k < 1000; ++k) { f *= 2; c *= 2; r /= 2; g /= 2; }
      g = c / 2;
      for (int k = 0; g >= r && k < 1000; ++k) { f /= 2; c /= 2; g /= 2; r *= 2; }
      if (c + r < 0.95 * s) {
        (*d)(i) *= f;
        B.col(i) *= f;
        B.row(i) /= f;
        changed = true;
      }
    }
  }
}
}  // namespace

void BalancingScale(const Eigen::MatrixXd& M, Eigen::VectorXd* d) {
  Eigen::MatrixXd balanced;
  Balance(M, d, &balanced);
}

void BalancedMatrixExponential(const Eigen::MatrixXd& M, Eigen::MatrixXd& out) {
  Eigen::VectorXd d;
  Eigen::MatrixXd B;  // D^-1 M D; e^M = D e^B D^-1
  Balance(M, &d, &B);
  if ((d.array() == 1).all()) {
    out = M.exp();
    return;
  }
  // Worth it only when the norm drops by more than 2^10: below that Pade loses at most about
  // three digits (2e-13 relative) in the small entries, less than any engine here resolves, and
  // a well-scaled loop keeps MatrixExponential's result bit for bit.
  if (M.cwiseAbs().colwise().sum().maxCoeff() <= 1024 * B.cwiseAbs().colwise().sum().maxCoeff()) {
    out = M.exp();
    return;
  }
  out = B.exp();
  out = d.asDiagonal() * out * d.cwiseInverse().asDiagonal();
}

}  // namespace gaintune
