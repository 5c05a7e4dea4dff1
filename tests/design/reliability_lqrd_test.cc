// Issue 18 item 10: the lqrd weights (design::LqrdWeights) over long samples. One Van Loan
// exponential over Ts = 20 s cancelled to an indefinite [Qd Nd; Nd' Rd] (min eigenvalue -6.7, the
// design refused) and to non-finite entries at 1000 s. Reference: 40-digit quadrature of
// e^{F't} W e^{Ft} and an mpmath-polished DARE (tests/data/r18_design_lqrd_reference.py ->
// r18_design_lqrd_reference.json; the test needs only the JSON).
#include "test_util.h"
#include "gaintune/design/lqr.h"

#include <cmath>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace gaintune::design {
namespace {

using ::testing::HasSubstr;
using Eigen::MatrixXd;

// Weights: a few dozen rounding units through the doubling (<= 30 steps here).
constexpr double kWeightTol = 1e-12;
// ZOH plant e^{F Ts}: ||F Ts||_1 reaches 2e4 at Ts = 20 s; Eigen's scaled and squared Pade loses
// about log2 of that in rounding units (measured 3.6e-12).
constexpr double kZohTol = 1e-11;
// The dlqr gain on the SI-scaled plant: limited by the DARE's conditioning (condition_estimate
// ~1e8 here; the rounding of Ad, Bd alone moves K by ~1e-8), not by the weights.
constexpr double kGainTol = 5e-8;

MatrixXd FromJson(const nlohmann::json& j) {
  MatrixXd M(static_cast<Eigen::Index>(j.size()), static_cast<Eigen::Index>(j.at(0).size()));
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    for (Eigen::Index k = 0; k < M.cols(); ++k) M(i, k) = j.at(i).at(k).get<double>();
  return M;
}

double RelErr(const MatrixXd& got, const MatrixXd& want) {
  return (got - want).norm() / std::max(want.norm(), 1e-300);
}

double MinEigenvalue(const DiscreteWeights& w) {
  const Eigen::Index n = w.Qd.rows(), m = w.Rd.rows();
  MatrixXd W(n + m, n + m);
  W << w.Qd, w.Nd, w.Nd.transpose(), w.Rd;
  return Eigen::SelfAdjointEigenSolver<MatrixXd>(W, Eigen::EigenvaluesOnly).eigenvalues().minCoeff();
}

const nlohmann::json& Reference() {
  static const nlohmann::json ref =
      gaintune::testing::ReadJson("tests/data/r18_design_lqrd_reference.json");
  return ref;
}

TEST(LqrdReference, WeightsAndGainMatchQuadrature) {
  const MatrixXd A = FromJson(Reference().at("A")), B = FromJson(Reference().at("B"));
  const MatrixXd Q = FromJson(Reference().at("Q")), R = FromJson(Reference().at("R"));
  ASSERT_EQ(Reference().at("cases").size(), 3u);
  for (const auto& c : Reference().at("cases")) {
    const double Ts = c.at("sample_time_s").get<double>();
    SCOPED_TRACE("Ts = " + std::to_string(Ts));
    ASSERT_LT(c.at("quadrature_error").get<double>(), 1e-14);
    const DiscreteWeights w = LqrdWeights(A, B, Q, R, MatrixXd(), Ts);
    EXPECT_LT(RelErr(w.Ad, FromJson(c.at("Ad"))), kZohTol);
    EXPECT_LT(RelErr(w.Bd, FromJson(c.at("Bd"))), kZohTol);
    EXPECT_LT(RelErr(w.Qd, FromJson(c.at("Qd"))), kWeightTol);
    EXPECT_LT(RelErr(w.Nd, FromJson(c.at("Nd"))), kWeightTol);
    EXPECT_LT(RelErr(w.Rd, FromJson(c.at("Rd"))), kWeightTol);
    const double wmin = c.at("min_eigenvalue_weights").get<double>();
    EXPECT_GT(wmin, 0.0);  // the exact discretised weights are positive definite here
    EXPECT_GE(MinEigenvalue(w), -1e-14 * w.Qd.norm());
    LqrResult r;
    ASSERT_NO_THROW(r = DiscreteLqr(w.Ad, w.Bd, w.Qd, w.Rd, w.Nd));
    EXPECT_LT(RelErr(r.K, FromJson(c.at("K"))), kGainTol) << r.K << "\ncondition " << r.condition_estimate;
    for (Eigen::Index i = 0; i < r.closed_loop_poles.size(); ++i) EXPECT_LT(std::abs(r.closed_loop_poles(i)), 1.0);
  }
}

TEST(LqrdReference, ThousandSecondsIsFiniteAndPositiveSemidefinite) {
  const MatrixXd A = FromJson(Reference().at("A")), B = FromJson(Reference().at("B"));
  const MatrixXd Q = FromJson(Reference().at("Q")), R = FromJson(Reference().at("R"));
  const DiscreteWeights w = LqrdWeights(A, B, Q, R, MatrixXd(), 1000.0);
  ASSERT_TRUE(w.Qd.allFinite() && w.Nd.allFinite() && w.Rd.allFinite());
  EXPECT_GE(MinEigenvalue(w), -1e-14 * w.Qd.norm());
  // Rd = int_0^Ts (R + Bd(t)' Q Bd(t)) dt >= R Ts.
  EXPECT_GE(w.Rd(0, 0), 1000.0 * (1 - 1e-12));
}

TEST(LqrdReference, UnstablePlantOverflowIsRefusedWithTheReason) {
  // e^{1000 t}: the cost over one sample exceeds the double range. Not "not positive
  // semidefinite" and not non-finite weights.
  const MatrixXd A = MatrixXd::Constant(1, 1, 1.0), B = MatrixXd::Constant(1, 1, 1.0);
  try {
    LqrdWeights(A, B, MatrixXd::Identity(1, 1), MatrixXd::Identity(1, 1), MatrixXd(), 1000.0);
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("LqrdWeights: the discretised weights overflow"));
    EXPECT_THAT(e.what(), HasSubstr("spectral abscissa"));
  }
  // A moderately unstable plant over a moderate sample is fine and PSD.
  const DiscreteWeights w = LqrdWeights(A, B, MatrixXd::Identity(1, 1), MatrixXd::Identity(1, 1), MatrixXd(), 20.0);
  EXPECT_TRUE(w.Qd.allFinite());
  EXPECT_GE(MinEigenvalue(w), -1e-14 * w.Qd.norm());
}

TEST(LqrdReference, ScalarClosedForm) {
  // x' = a x + b u, Q = q, R = r: Qd = q (e^{2aT} - 1) / (2a), Nd = q b (e^{aT} - 1)^2 / (2 a^2),
  // Rd = r T + q b^2 / a^2 (T - 2 (e^{aT} - 1)/a + (e^{2aT} - 1)/(2a)).
  const double a = -50, b = 3, q = 2, r = 0.5;
  for (double T : {1e-3, 0.1, 20.0, 1000.0}) {
    const DiscreteWeights w = LqrdWeights(MatrixXd::Constant(1, 1, a), MatrixXd::Constant(1, 1, b),
                                          MatrixXd::Constant(1, 1, q), MatrixXd::Constant(1, 1, r),
                                          MatrixXd(), T);
    const double e1 = std::expm1(a * T), e2 = std::expm1(2 * a * T);
    EXPECT_NEAR(w.Qd(0, 0), q * e2 / (2 * a), 1e-13 * std::abs(q * e2 / (2 * a))) << T;
    EXPECT_NEAR(w.Nd(0, 0), q * b * e1 * e1 / (2 * a * a), 1e-12 * q * b * e1 * e1 / (2 * a * a)) << T;
    const double rd = r * T + q * b * b / (a * a) * (T - 2 * e1 / a + e2 / (2 * a));
    EXPECT_NEAR(w.Rd(0, 0), rd, 1e-12 * rd) << T;
  }
}

}  // namespace
}  // namespace gaintune::design
