// The Schur-based solvers of core/linalg (Lyapunov, Stein, Sylvester, ordered Schur) at the ends
// of the double range and on non-finite input. Closed forms: scaling A by s scales the
// continuous Lyapunov solution by 1/s and the spectrum by s; a discrete Lyapunov (Stein) equation
// with A ~ 1e-225 has X = Q to working precision (A' X A underflows).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "gaintune/core/dense.h"
#include "gaintune/core/linalg.h"

namespace gaintune::linalg {
namespace {

// The matrix fuzz/design_fuzz.cc found in the Newton refinement of DiscreteLqr (the closed loop
// of a plant with entries near 1e-225): Eigen 3.4's ComplexSchur read outside its matrix on it.
Eigen::MatrixXd TinyClosedLoop() {
  Eigen::MatrixXd A(2, 2);
  A << -1.5286816000882745e-233, -4.3774689267798947e-225, -7.6434453680330051e-232,
      -2.1887665383085312e-223;
  return A;
}

TEST(LinalgSchur, SteinEquationWithUnderflowingProductsIsQ) {
  const Eigen::MatrixXd A = TinyClosedLoop();
  const Eigen::MatrixXd Q = (Eigen::MatrixXd(2, 2) << 2.0, 0.5, 0.5, 1.0).finished();
  // A' X A - X + Q = 0 with A' X A ~ 1e-446: X = Q up to the rounding of the unitary Schur
  // transformation U (U^H Q U) U^H.
  const Eigen::MatrixXd X = SolveDiscreteLyapunov(A, Q);
  EXPECT_LE((X - Q).cwiseAbs().maxCoeff(), 4 * std::numeric_limits<double>::epsilon() * 2.0);
}

TEST(LinalgSchur, ContinuousLyapunovScalesInverselyWithA) {
  Eigen::MatrixXd A0(2, 2);
  A0 << -1.0, 2.0, 0.0, -3.0;
  const Eigen::MatrixXd Q = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::MatrixXd X0 = SolveContinuousLyapunov(A0, Q);
  for (double s : {1e-225, 1e-300, 1e200}) {
    const Eigen::MatrixXd X = SolveContinuousLyapunov(s * A0, Q);
    EXPECT_LT((s * X - X0).norm() / X0.norm(), 1e-14) << "s = " << s;
  }
  // Closed form: A0' X + X A0 + I = 0 gives X = [1/2 1/4; 1/4 1/3] (entries (1,1), (1,2), (2,2)
  // of the equation in turn).
  const Eigen::MatrixXd exact = (Eigen::MatrixXd(2, 2) << 0.5, 0.25, 0.25, 1.0 / 3.0).finished();
  EXPECT_LT((X0 - exact).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(LinalgSchur, OrderedSchurSpectrumOfTinyMatrixIsScaledSpectrum) {
  const Eigen::MatrixXd A = TinyClosedLoop();
  const OrderedSchur s = OrderedComplexSchur(A.cast<std::complex<double>>(),
                                             [](std::complex<double> z) { return z.real() < -1e-224; });
  // The eigenvalues of the 2 x 2 sum to its trace (-2.19e-223); their product, the determinant
  // (~1e-456), is far below the trace squared, so one eigenvalue is the trace to working
  // precision and the other is below 1e-224 in magnitude: the selection takes exactly one.
  const double trace = A.trace();
  const std::complex<double> sum = s.T(0, 0) + s.T(1, 1);
  EXPECT_LT(std::abs(sum - trace), 1e-15 * std::abs(trace));
  EXPECT_EQ(s.num_selected, 1);
  EXPECT_NEAR(s.T(0, 0).real(), trace, 1e-13 * std::abs(trace));
  // U T U^H = A (max-abs entries: the 2-norm of numbers near 1e-223 underflows).
  const Eigen::MatrixXcd R = s.U * s.T * s.U.adjoint() - A.cast<std::complex<double>>();
  EXPECT_LT(R.cwiseAbs().maxCoeff(), 1e-14 * A.cwiseAbs().maxCoeff());
  EXPECT_LT((s.U.adjoint() * s.U - Eigen::MatrixXcd::Identity(2, 2)).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(LinalgSchur, NonFiniteInputIsARuntimeErrorNotACrash) {
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(3, 3) * -1.0;
  A(1, 2) = std::numeric_limits<double>::quiet_NaN();
  const Eigen::MatrixXd Q = Eigen::MatrixXd::Identity(3, 3);
  EXPECT_THROW(SolveContinuousLyapunov(A, Q), std::runtime_error);
  EXPECT_THROW(SolveDiscreteLyapunov(A, Q), std::runtime_error);
  EXPECT_THROW(SolveSylvester(A.cast<std::complex<double>>(), Q.cast<std::complex<double>>(),
                              Q.cast<std::complex<double>>()),
               std::runtime_error);
  A(1, 2) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(OrderedComplexSchur(A.cast<std::complex<double>>(), [](std::complex<double>) { return true; }),
               std::runtime_error);
  bool converged = true;
  const Eigen::VectorXcd ev = Eigenvalues(A, &converged);
  EXPECT_FALSE(converged);
  EXPECT_EQ(ev.size(), 3);
  EXPECT_TRUE(std::isnan(ev(0).real()));
}

}  // namespace
}  // namespace gaintune::linalg
