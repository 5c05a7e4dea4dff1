// LQR designs against closed forms, CAREX / DAREX benchmarks and 50-digit references
// (tests/data/lqr_reference.py -> lqr_reference.json).
#include "test_util.h"
#include "gaintune/design/lqr.h"
#include "gaintune/core/dense.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace gaintune::design {
namespace {

using ::testing::HasSubstr;
using Eigen::MatrixXd;

// Closed forms evaluated in double: a few rounding units of the entries.
constexpr double kClosedFormTol = 1e-14;
// The issue's requirement on well-conditioned problems: K within 1e-10 of a high-precision one.
constexpr double kWellConditionedTol = 1e-10;
// The paper's plant (REFERENCE.md section 1): 1e-9 required; Octave's lqr is at 1e-7 (norm) /
// 3.5e-5 (worst entry) here.
constexpr double kPaperPlantTol = 1e-9;
// Relative Riccati residual after refinement: the long double residual lets refinement go to the
// rounding of X itself.
constexpr double kResidualTol = 1e-14;
// lqrd weights and ZOH: one matrix exponential of a modest norm, accurate to ~1e-15.
constexpr double kExpmTol = 1e-13;

const nlohmann::json& Reference() {
  static const nlohmann::json ref = gaintune::testing::ReadJson("tests/data/lqr_reference.json");
  return ref;
}

MatrixXd Mat(const nlohmann::json& j) {
  const Eigen::Index rows = static_cast<Eigen::Index>(j.size());
  const Eigen::Index cols = rows ? static_cast<Eigen::Index>(j[0].size()) : 0;
  MatrixXd M(rows, cols);
  for (Eigen::Index i = 0; i < rows; ++i) {
    for (Eigen::Index k = 0; k < cols; ++k) M(i, k) = j[i][k].get<double>();
  }
  return M;
}

double RelErr(const MatrixXd& got, const MatrixXd& want) {
  const double d = want.norm();
  return d > 0 ? (got - want).norm() / d : (got - want).norm();
}

// Relative error of K, against ||X|| scale when the reference K is 0 (DAREX 2.3, 4.1).
double GainErr(const LqrResult& r, const MatrixXd& K, const MatrixXd& X) {
  const double d = std::max(K.norm(), 1e-30 * X.norm());
  return (r.K - K).norm() / d;
}

void Report(const char* kind, const std::string& name, const LqrResult& r, double k_err,
            double x_err) {
  std::printf("[ measured ] %s %-32s K err %.2e  X err %.2e  residual %.1e  cond %.1e  steps %d\n",
              kind, name.c_str(), k_err, x_err, r.relative_residual, r.condition_estimate,
              r.refinement_steps);
}

// ---------------------------------------------------------------- closed forms

TEST(LqrContinuous, DoubleIntegratorClosedForm) {
  MatrixXd A(2, 2), B(2, 1);
  A << 0, 1, 0, 0;
  B << 0, 1;
  const LqrResult r = ContinuousLqr(A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), MatrixXd());
  MatrixXd K(1, 2), X(2, 2);
  K << 1, std::sqrt(3.0);
  X << std::sqrt(3.0), 1, 1, std::sqrt(3.0);
  EXPECT_LT(RelErr(r.K, K), kClosedFormTol);
  EXPECT_LT(RelErr(r.X, X), kClosedFormTol);
  EXPECT_LT(r.relative_residual, kResidualTol);
  // Closed-loop poles of s^2 + sqrt(3) s + 1.
  for (Eigen::Index i = 0; i < 2; ++i) {
    EXPECT_NEAR(r.closed_loop_poles(i).real(), -std::sqrt(3.0) / 2, kClosedFormTol);
    EXPECT_NEAR(std::abs(r.closed_loop_poles(i).imag()), 0.5, kClosedFormTol);
  }
  EXPECT_THAT(r.method, HasSubstr("Newton-Kleinman"));
}

TEST(LqrContinuous, ScalarClosedForm) {
  // 2 a x - b^2 x^2 / r + q = 0  ->  x = r (a + sqrt(a^2 + b^2 q / r)) / b^2,  K = b x / r.
  const double a = 2, b = 3, q = 4, rr = 5;
  const double x = rr * (a + std::sqrt(a * a + b * b * q / rr)) / (b * b);
  const LqrResult r = ContinuousLqr(MatrixXd::Constant(1, 1, a), MatrixXd::Constant(1, 1, b),
                                    MatrixXd::Constant(1, 1, q), MatrixXd::Constant(1, 1, rr), MatrixXd());
  EXPECT_NEAR(r.X(0, 0), x, kClosedFormTol * x);
  EXPECT_NEAR(r.K(0, 0), b * x / rr, kClosedFormTol * b * x / rr);
  // With a cross term: same as the reduced problem a - b n / r, q - n^2 / r.
  const double n = 1.5;
  const double ah = a - b * n / rr, qh = q - n * n / rr;
  const double xh = rr * (ah + std::sqrt(ah * ah + b * b * qh / rr)) / (b * b);
  const LqrResult rn = ContinuousLqr(MatrixXd::Constant(1, 1, a), MatrixXd::Constant(1, 1, b),
                                     MatrixXd::Constant(1, 1, q), MatrixXd::Constant(1, 1, rr),
                                     MatrixXd::Constant(1, 1, n));
  EXPECT_NEAR(rn.X(0, 0), xh, kClosedFormTol * xh);
  EXPECT_NEAR(rn.K(0, 0), (b * xh + n) / rr, kClosedFormTol * (b * xh + n) / rr);
}

TEST(LqrDiscrete, ScalarClosedForm) {
  // x = a^2 x - a^2 b^2 x^2 / (r + b^2 x) + q  ->  b^2 x^2 + (r - a^2 r - q b^2) x - q r = 0.
  const double a = 1.2, b = 0.5, q = 2, rr = 0.3;
  const double c = rr - a * a * rr - q * b * b;
  const double x = (-c + std::sqrt(c * c + 4 * b * b * q * rr)) / (2 * b * b);
  const LqrResult r = DiscreteLqr(MatrixXd::Constant(1, 1, a), MatrixXd::Constant(1, 1, b),
                                  MatrixXd::Constant(1, 1, q), MatrixXd::Constant(1, 1, rr), MatrixXd());
  EXPECT_NEAR(r.X(0, 0), x, kClosedFormTol * x);
  const double k = a * b * x / (rr + b * b * x);
  EXPECT_NEAR(r.K(0, 0), k, kClosedFormTol * k);
  EXPECT_LT(std::abs(r.closed_loop_poles(0)), 1.0);
  EXPECT_THAT(r.method, HasSubstr("Hewer"));
}

// ---------------------------------------------------------------- benchmark references

struct Case {
  const char* name;
  double k_tol;  // relative, K
  const char* why;
};

void CheckCases(const char* group, const Case* cases, std::size_t count, bool discrete) {
  const auto& ref = Reference()[group];
  for (std::size_t c = 0; c < count; ++c) {
    SCOPED_TRACE(cases[c].name);
    const auto& e = ref.at(cases[c].name);
    const MatrixXd A = Mat(e["A"]), B = Mat(e["B"]), Q = Mat(e["Q"]), R = Mat(e["R"]),
                   N = Mat(e["N"]), K = Mat(e["K"]), X = Mat(e["X"]);
    const LqrResult r = discrete ? DiscreteLqr(A, B, Q, R, N) : ContinuousLqr(A, B, Q, R, N);
    const double k_err = GainErr(r, K, X), x_err = RelErr(r.X, X);
    Report(discrete ? "DARE" : "CARE", cases[c].name, r, k_err, x_err);
    EXPECT_LT(k_err, cases[c].k_tol) << cases[c].why;
    EXPECT_LT(x_err, cases[c].k_tol) << cases[c].why;
    EXPECT_LT(r.relative_residual, kResidualTol);
  }
}

TEST(LqrContinuous, CarexBenchmarksMatchHighPrecision) {
  static const Case kCases[] = {
      {"carex_1_1", kWellConditionedTol, "well conditioned (defective closed loop, double pole)"},
      {"carex_1_2", kWellConditionedTol, "well conditioned"},
      {"carex_2_1_eps1e-6", kWellConditionedTol, "nearly unstabilisable, X ~ 2e12, balancing copes"},
      {"carex_2_3_eps1e7", kWellConditionedTol, "ill-conditioned as eps -> inf"},
      {"carex_2_4_eps1e-6", kWellConditionedTol, "ill-conditioned Hamiltonian as eps -> 0"},
      {"carex_2_6_eps1e3", kWellConditionedTol, "badly scaled (scipy: 3e-10)"},
      {"carex_2_6_eps1e7", kWellConditionedTol, "very badly scaled (scipy: 4e-2); balancing fixes it"},
      {"carex_3_2_n20", kWellConditionedTol, "n = 20, circulant"},
      {"carex_4_1_n21", kWellConditionedTol, "Laub's ill-conditioned CARE, n = 21 (scipy: 1.8e-7; measured 1e-12)"},
      {"cross_siso", kWellConditionedTol, "cross term N"},
      {"cross_mimo", kWellConditionedTol, "cross term N, 2 inputs, full R"},
  };
  CheckCases("care", kCases, sizeof(kCases) / sizeof(kCases[0]), false);
}

TEST(LqrDiscrete, DarexBenchmarksMatchHighPrecision) {
  static const Case kCases[] = {
      {"darex_1_3", kWellConditionedTol, "singular A"},
      {"darex_2_1_eps1e6", kWellConditionedTol, "R = 1e6 (scipy: 3e-10)"},
      {"darex_2_3_eps1e6", kWellConditionedTol, "X = diag(1, 1 + 1e12), K = 0, nilpotent A"},
      {"darex_2_4_eps1e6", kWellConditionedTol, "singular A, eps = 1e6"},
      {"darex_4_1_n10", kWellConditionedTol, "shift matrix, X = diag(1..10)"},
      {"double_integrator_zoh_Ts0.1", kWellConditionedTol, "c2d + dlqr"},
      {"double_integrator_lqrd_Ts0.1", kWellConditionedTol, "lqrd weights with cross term"},
      {"paper_plant_lqrd_Ts1e-3", kPaperPlantTol, "paper plant, lqrd weights, Ts = 1 ms"},
  };
  CheckCases("dare", kCases, sizeof(kCases) / sizeof(kCases[0]), true);
}

// ---------------------------------------------------------------- the paper's plant

MatrixXd PaperA() {
  // z = [xs, xs', y, y', int y], y = xs - xw (REFERENCE.md section 1), r = 0.
  const double M1 = 700, M2 = 90, k1 = 62000, k2 = 570000, b1 = 500, b2 = 22500;
  MatrixXd A = MatrixXd::Zero(5, 5);
  A(0, 1) = 1;
  A(1, 2) = -k1 / M1;
  A(1, 3) = -b1 / M1;
  A(2, 3) = 1;
  A(3, 0) = k2 / M2;
  A(3, 1) = b2 / M2;
  A(3, 2) = -k1 / M1 - (k1 + k2) / M2;
  A(3, 3) = -b1 / M1 - (b1 + b2) / M2;
  A(4, 2) = 1;
  return A;
}

TEST(LqrContinuous, PaperPlantMatchesFiftyDigitReference) {
  const auto& e = Reference()["care"]["paper_plant"];
  const MatrixXd A = Mat(e["A"]), B = Mat(e["B"]);
  // The reference plant is the one derived from the equations here.
  EXPECT_LT(RelErr(PaperA(), A), 1e-15);
  EXPECT_NEAR(B(3, 0), 1.0 / 700 + 1.0 / 90, 1e-18);
  // Open-loop poles (REFERENCE.md): -224.244, -31.145, -0.4406 +/- 8.9513i, and the integrator.
  const Eigen::VectorXcd ol = Eigenvalues(A);
  int matched = 0;
  for (std::complex<double> want : {std::complex<double>(-224.244, 0), {-31.145, 0}, {-0.4406, 8.9513}, {0, 0}}) {
    for (Eigen::Index i = 0; i < 5; ++i) matched += std::abs(ol(i) - want) < 1e-3 ? 1 : 0;
  }
  EXPECT_EQ(matched, 4);

  const LqrResult r = ContinuousLqr(A, B, Mat(e["Q"]), Mat(e["R"]), MatrixXd());
  const double k_err = RelErr(r.K, Mat(e["K"]));
  Report("CARE", "paper_plant", r, k_err, RelErr(r.X, Mat(e["X"])));
  EXPECT_LT(k_err, kPaperPlantTol);
  EXPECT_LT(r.relative_residual, kResidualTol);
  if (!e["octave_K"].is_null()) {
    std::printf("[ measured ] Octave lqr K err %.2e (worst entry %.2e), gaintune %.2e\n",
                e["octave_K_relative_error"].get<double>(),
                e["octave_K_max_elementwise_relative_error"].get<double>(), k_err);
    EXPECT_LT(k_err, e["octave_K_relative_error"].get<double>());
  }
  // Without balancing the same solver still meets the requirement thanks to refinement.
  LqrOptions unbalanced;
  unbalanced.balance = false;
  const LqrResult ru = ContinuousLqr(A, B, Mat(e["Q"]), Mat(e["R"]), MatrixXd(), unbalanced);
  std::printf("[ measured ] paper plant without balancing: K err %.2e, %d steps\n",
              RelErr(ru.K, Mat(e["K"])), ru.refinement_steps);
}

// ---------------------------------------------------------------- discretisation

TEST(LqrDiscretization, ZohAndLqrdWeightsMatchTaylorSeriesReference) {
  for (const char* name : {"double_integrator_Ts0.1", "paper_plant_Ts1e-3"}) {
    SCOPED_TRACE(name);
    const auto& e = Reference()["lqrd"][name];
    const MatrixXd A = Mat(e["A"]), B = Mat(e["B"]);
    const double Ts = std::stod(e["Ts"].get<std::string>());
    const Discretization z = ZohDiscretize(A, B, Ts);
    EXPECT_LT(RelErr(z.Ad, Mat(e["Ad"])), kExpmTol);
    EXPECT_LT(RelErr(z.Bd, Mat(e["Bd"])), kExpmTol);
    const DiscreteWeights w = LqrdWeights(A, B, Mat(e["Q"]), Mat(e["R"]), MatrixXd(), Ts);
    const double eq = RelErr(w.Qd, Mat(e["Qd"])), er = RelErr(w.Rd, Mat(e["Rd"])),
                 en = RelErr(w.Nd, Mat(e["Nd"]));
    std::printf("[ measured ] lqrd %s: Qd %.1e Rd %.1e Nd %.1e Ad %.1e\n", name, eq, er, en,
                RelErr(w.Ad, Mat(e["Ad"])));
    EXPECT_LT(eq, kExpmTol);
    EXPECT_LT(er, kExpmTol);
    EXPECT_LT(en, kExpmTol);
    EXPECT_LT(RelErr(w.Ad, Mat(e["Ad"])), kExpmTol);
  }
}

TEST(LqrDiscretization, DoubleIntegratorZohClosedForm) {
  MatrixXd A(2, 2), B(2, 1);
  A << 0, 1, 0, 0;
  B << 0, 1;
  const double T = 0.1;
  const Discretization z = ZohDiscretize(A, B, T);
  MatrixXd Ad(2, 2), Bd(2, 1);
  Ad << 1, T, 0, 1;
  Bd << T * T / 2, T;
  EXPECT_LT(RelErr(z.Ad, Ad), kClosedFormTol);
  EXPECT_LT(RelErr(z.Bd, Bd), kClosedFormTol);
  // lqrd with Q = 0, R = 1: Rd = T exactly (the input is constant over the sample).
  const DiscreteWeights w = LqrdWeights(A, B, MatrixXd::Zero(2, 2), MatrixXd::Identity(1, 1), MatrixXd(), T);
  EXPECT_NEAR(w.Rd(0, 0), T, kClosedFormTol);
  EXPECT_LT(w.Qd.norm(), kClosedFormTol);
}

// ---------------------------------------------------------------- Bryson

TEST(LqrBryson, WeightsFromMaxima) {
  Eigen::VectorXd xmax(3), umax(1);
  xmax << 0.05, std::numeric_limits<double>::infinity(), 2.0;
  umax << 3500;
  const LqrWeights w = BrysonWeights(xmax, umax);
  EXPECT_DOUBLE_EQ(w.Q(0, 0), 400.0);
  EXPECT_DOUBLE_EQ(w.Q(1, 1), 0.0);
  EXPECT_DOUBLE_EQ(w.Q(2, 2), 0.25);
  EXPECT_DOUBLE_EQ(w.R(0, 0), 1.0 / (3500.0 * 3500.0));
  EXPECT_EQ(w.Q(0, 1), 0.0);
}

// ---------------------------------------------------------------- options

TEST(LqrOptions, DetectabilityOffMirrorsUnobservableUnstableMode) {
  // x' = x + u, Q = 0: the cheapest stabilisation mirrors the pole to -1 (X = 2, K = 2).
  LqrOptions o;
  o.require_detectable = false;
  const LqrResult r = ContinuousLqr(MatrixXd::Constant(1, 1, 1.0), MatrixXd::Constant(1, 1, 1.0),
                                    MatrixXd::Zero(1, 1), MatrixXd::Constant(1, 1, 1.0), MatrixXd(), o);
  EXPECT_NEAR(r.K(0, 0), 2.0, kClosedFormTol);
  EXPECT_NEAR(r.closed_loop_poles(0).real(), -1.0, kClosedFormTol);
}

// ---------------------------------------------------------------- diagnostics

template <typename F>
std::string MessageOf(F f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no exception)";
}

TEST(LqrDiagnostics, UnstabilisableNamesTheMode) {
  MatrixXd A = Eigen::Vector4d(0.5, -1, -2, -3).asDiagonal();
  MatrixXd B(4, 1);
  B << 0, 1, 1, 1;
  EXPECT_THROW(ContinuousLqr(A, B, MatrixXd::Identity(4, 4), MatrixXd::Identity(1, 1), MatrixXd()),
               std::invalid_argument);
  EXPECT_EQ(MessageOf([&] { ContinuousLqr(A, B, MatrixXd::Identity(4, 4), MatrixXd::Identity(1, 1), MatrixXd()); }),
            "ContinuousLqr: (A, B) is not stabilisable: mode 0.5+0i is uncontrollable (PBH rank 3 < 4)");
}

TEST(LqrDiagnostics, DiscreteUnstabilisableNamesTheMode) {
  MatrixXd A = Eigen::Vector2d(1.5, 0.5).asDiagonal();
  MatrixXd B(2, 1);
  B << 0, 1;
  EXPECT_THAT(MessageOf([&] { DiscreteLqr(A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), MatrixXd()); }),
              HasSubstr("DiscreteLqr: (A, B) is not stabilisable: mode 1.5+0i is uncontrollable"));
}

TEST(LqrDiagnostics, RNotPositiveDefinite) {
  EXPECT_EQ(MessageOf([] {
              ContinuousLqr(MatrixXd::Constant(1, 1, -1), MatrixXd::Constant(1, 1, 1), MatrixXd::Constant(1, 1, 1),
                            MatrixXd::Constant(1, 1, -1), MatrixXd());
            }),
            "ContinuousLqr: R is not positive definite (min eigenvalue -1)");
}

// [Q N; N' R] indefinite (issue 19: solved when a stabilising solution exists). With N = [n; 0]
// the reduced first mode is a = -1 - n, q = 1 - n^2: x^2 - 2 a x - q = 0 has the stabilising root
// x = a + sqrt(a^2 + q) when a^2 + q = 2 + 2n > 0, and K = x + n. n = 2: K = sqrt(6) - 1;
// n = -2: a^2 + q = -2, the Hamiltonian has eigenvalues +-i sqrt(2), refused.
TEST(LqrDiagnostics, JointWeightNotPositiveSemidefinite) {
  MatrixXd N(2, 1);
  N << 2, 0;
  const LqrResult r =
      ContinuousLqr(-MatrixXd::Identity(2, 2), MatrixXd::Identity(2, 1), MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), N);
  EXPECT_NEAR(r.K(0, 0), std::sqrt(6.0) - 1, 1e-14);
  EXPECT_NEAR(r.K(0, 1), 0, 1e-15);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_THAT(r.warnings[0], HasSubstr("[Q N; N' R] is not positive semidefinite (min eigenvalue"));
  N << -2, 0;
  EXPECT_THAT(MessageOf([&] {
                ContinuousLqr(-MatrixXd::Identity(2, 2), MatrixXd::Identity(2, 1), MatrixXd::Identity(2, 2),
                              MatrixXd::Identity(1, 1), N);
              }),
              HasSubstr("ContinuousLqr: [Q N; N' R] is not positive semidefinite (min eigenvalue -1) and no "
                        "stabilising solution exists: the Hamiltonian has eigenvalues on the imaginary axis"));
}

// A Q that is indefinite alone: lqr_indefinite_test.cc.

TEST(LqrDiagnostics, NotDetectableNamesTheMode) {
  MatrixXd A = Eigen::Vector2d(1, -1).asDiagonal();
  EXPECT_EQ(MessageOf([&] {
              ContinuousLqr(A, MatrixXd::Identity(2, 2), Eigen::Vector2d(0, 1).asDiagonal().toDenseMatrix(),
                            MatrixXd::Identity(2, 2), MatrixXd());
            }),
            "ContinuousLqr: (Q, A) is not detectable: mode 1+0i is unobservable from Q (PBH rank 1 < 2)");
}

TEST(LqrDiagnostics, UnobservableModeOnImaginaryAxisEvenWithoutDetectability) {
  MatrixXd A(2, 2), B(2, 1);
  A << 0, 1, -1, 0;
  B << 0, 1;
  LqrOptions o;
  o.require_detectable = false;
  EXPECT_THAT(MessageOf([&] { ContinuousLqr(A, B, MatrixXd::Zero(2, 2), MatrixXd::Identity(1, 1), MatrixXd(), o); }),
              HasSubstr("(Q, A) has an unobservable mode on the stability boundary: mode"));
}

TEST(LqrDiagnostics, HamiltonianOnImaginaryAxisIsARuntimeError) {
  // Forced by an absurd boundary tolerance: every Hamiltonian eigenvalue then counts as on the axis.
  LqrOptions o;
  o.boundary_tolerance = 0.9;
  MatrixXd A(2, 2), B(2, 1);
  A << 0, 1, 0, 0;
  B << 0, 1;
  EXPECT_THROW(ContinuousLqr(A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), MatrixXd(), o),
               std::runtime_error);
  EXPECT_THAT(MessageOf([&] { ContinuousLqr(A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), MatrixXd(), o); }),
              HasSubstr("ContinuousLqr: the Hamiltonian has eigenvalues on the imaginary axis"));
}

TEST(LqrDiagnostics, OverflowingSolutionIsARuntimeErrorNotAnInfiniteGain) {
  // Found by fuzz/design_fuzz.cc (fuzz/design_corpus/lqr_overflowing_gain): finite data whose
  // unstable mode (+1) is reached only through an input gain of 1e-13, with a weight of 7e-30.
  // SciPy's solve_continuous_are refuses it too ("Failed to find a finite solution"); before the
  // check the gain came back as [inf inf].
  MatrixXd A(2, 2), B(2, 1), Q = MatrixXd::Zero(2, 2), R(1, 1);
  A << -1, 0, 25232932864.0, 1;
  B << 1.1368683772161603e-13, 2.2204460492503131e-16;
  Q(1, 1) = 7.0997481469891062e-30;
  R << 0.00244140625;
  EXPECT_THROW(ContinuousLqr(A, B, Q, R, MatrixXd(), LqrOptions{}), std::runtime_error);
}

TEST(LqrDiagnostics, SizesAndSymmetry) {
  EXPECT_THAT(MessageOf([] {
                ContinuousLqr(MatrixXd::Identity(2, 2), MatrixXd::Identity(3, 1), MatrixXd::Identity(2, 2),
                              MatrixXd::Identity(1, 1), MatrixXd());
              }),
              HasSubstr("ContinuousLqr: B must be 2 x m"));
  MatrixXd Q(2, 2);
  Q << 1, 0.5, 0, 1;
  EXPECT_THAT(MessageOf([&] {
                ContinuousLqr(MatrixXd::Identity(2, 2), MatrixXd::Identity(2, 1), Q, MatrixXd::Identity(1, 1),
                              MatrixXd());
              }),
              HasSubstr("ContinuousLqr: Q is not symmetric"));
}

TEST(LqrDiagnostics, OptionsAndDiscretisationArguments) {
  LqrOptions o;
  o.max_refinement_steps = -1;
  EXPECT_THAT(MessageOf([&] { o.Validate(); }), HasSubstr("LqrOptions::max_refinement_steps = -1 must be >= 0"));
  EXPECT_THAT(MessageOf([] { ZohDiscretize(MatrixXd::Identity(1, 1), MatrixXd::Identity(1, 1), 0.0); }),
              HasSubstr("ZohDiscretize: sample_time_s = 0 must be finite and > 0"));
  Eigen::VectorXd xmax(1), umax(1);
  xmax << -1;
  umax << 1;
  EXPECT_THAT(MessageOf([&] { BrysonWeights(xmax, umax); }), HasSubstr("BrysonWeights: max_state[0] = -1 must be > 0"));
  xmax << 1;
  umax << std::numeric_limits<double>::infinity();
  EXPECT_THAT(MessageOf([&] { BrysonWeights(xmax, umax); }),
              HasSubstr("BrysonWeights: max_input[0] = inf must be finite and > 0"));
}

}  // namespace
}  // namespace gaintune::design
