#include "gaintune/core/dense.h"

#include <Eigen/Eigenvalues>
#include <unsupported/Eigen/MatrixFunctions>

namespace gaintune {

Eigen::VectorXcd Eigenvalues(const Eigen::MatrixXd& A, bool* converged) {
  const Eigen::EigenSolver<Eigen::MatrixXd> eig(A, false);
  if (converged) *converged = eig.info() == Eigen::Success;
  return eig.eigenvalues();
}

Eigen::MatrixXd MatrixExponential(const Eigen::MatrixXd& M) { return M.exp(); }

void MatrixExponential(const Eigen::MatrixXd& M, Eigen::MatrixXd& out) { out = M.exp(); }

}  // namespace gaintune
