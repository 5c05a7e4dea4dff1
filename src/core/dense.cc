#include "gaintune/core/dense.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>

namespace gaintune {

Eigen::VectorXcd Eigenvalues(const Eigen::MatrixXd& A, bool* converged) {
  // Eigen's QR iteration is not safe on NaN or infinite entries: such a matrix has no computed
  // spectrum, reported as NaN eigenvalues and converged = false.
  if (!A.allFinite()) {
    if (converged) *converged = false;
    return Eigen::VectorXcd::Constant(A.rows(), std::complex<double>(std::nan(""), std::nan("")));
  }
  const Eigen::EigenSolver<Eigen::MatrixXd> eig(A, false);
  if (converged) *converged = eig.info() == Eigen::Success;
  return eig.eigenvalues();
}

Eigen::MatrixXd MatrixExponential(const Eigen::MatrixXd& M) { return M.exp(); }

void MatrixExponential(const Eigen::MatrixXd& M, Eigen::MatrixXd& out) { out = M.exp(); }

}  // namespace gaintune
