// Eigen's two heaviest dense routines, compiled once for the whole project (src/core/dense.cc):
// the eigenvalues of a general real matrix (EigenSolver: Hessenberg reduction and the Francis
// QR iteration) and the matrix exponential (MatrixFunctions: Pade approximation with scaling and
// squaring). Every file that called them directly instantiated them again, at 10 to 40 s of
// compile time each. These are the same Eigen routines on MatrixXd, so the results are bit for
// bit those of calling Eigen in place.
#pragma once

#include <Eigen/Dense>

namespace gaintune {

// The eigenvalues of A (n x n), in Eigen's order: EigenSolver<MatrixXd>(A, false).eigenvalues(),
// which is also what A.eigenvalues() computes. `converged` (when given): whether the QR iteration
// converged (the solver's info() is Success); when it did not, the values are Eigen's partial ones.
Eigen::VectorXcd Eigenvalues(const Eigen::MatrixXd& A, bool* converged = nullptr);

// e^M (n x n): M.exp() of Eigen's MatrixFunctions module. The second form writes into `out`,
// reusing its storage when it has the size.
Eigen::MatrixXd MatrixExponential(const Eigen::MatrixXd& M);
void MatrixExponential(const Eigen::MatrixXd& M, Eigen::MatrixXd& out);

// e^M after a diagonal similarity D^-1 M D that balances the 1-norms of M's rows and columns
// (powers of two, so the scaling itself rounds nothing; BalancingScale writes D's diagonal):
// e^M = D e^(D^-1 M D) D^-1. Pade with scaling and squaring errs relative to the norm of its
// argument, so a loop whose entries span many decades (an actuator lag: K / tau ~ 1e7 N/(m s)
// next to 1 / M ~ 1e-3) loses the small states' digits without it. When balancing reduces the
// 1-norm by 2^10 or less (a quarter car without a lag: 8 to 120), or M is balanced (D = I), the
// result is exactly MatrixExponential(M).
void BalancingScale(const Eigen::MatrixXd& M, Eigen::VectorXd* d);
void BalancedMatrixExponential(const Eigen::MatrixXd& M, Eigen::MatrixXd& out);

}  // namespace gaintune
