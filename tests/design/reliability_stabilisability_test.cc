// Issue 18 item 9: the stabilisability test (linalg::CheckStabilisability, shared by the loader and
// the LQR designs) is invariant under state scaling and says "inconclusive" instead of refusing
// when it cannot decide. Before the fix a quarter car with tyre stiffness 1e10 N/m or a sprung mass
// of 0.01 kg, and a 2-state plant with A21 = 1e-20, were "not stabilisable (PBH)".
#include "gaintune/core/linalg.h"
#include "gaintune/design/lqr.h"
#include "gaintune/plant/quarter_car.h"

#include <cmath>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace gaintune::design {
namespace {

using ::testing::HasSubstr;
using Eigen::MatrixXd;

// The paper's quarter car with the integral of the suspension deflection appended, as the loader
// and ComputeDesign see it: z = [xs, xs', y, y', int y].
void QuarterCarWithIntegral(double sprung_kg, double tyre_N_per_m, MatrixXd* A, MatrixXd* B) {
  plant::QuarterCarParams p;
  p.sprung_mass_kg = sprung_kg;
  p.unsprung_mass_kg = 90;
  p.suspension_stiffness_N_per_m = 62000;
  p.suspension_damping_Ns_per_m = 500;
  p.tyre_stiffness_N_per_m = tyre_N_per_m;
  p.tyre_damping_Ns_per_m = 22500;
  const plant::StateSpace s = plant::QuarterCarModel(p);
  *A = MatrixXd::Zero(5, 5);
  A->topLeftCorner(4, 4) = s.A;
  (*A)(4, 2) = 1.0;  // d/dt int y = y (state 2 is the suspension deflection)
  *B = MatrixXd::Zero(5, 1);
  B->topRows(4) = s.B;
}

LqrResult BrysonLqr(const MatrixXd& A, const MatrixXd& B) {
  Eigen::VectorXd xmax(5), umax(1);
  xmax << 0.25, 1.0, 0.05, 2.0, 0.05;
  umax << 20000;
  const LqrWeights w = BrysonWeights(xmax, umax);
  return ContinuousLqr(A, B, w.Q, w.R, MatrixXd());
}

struct QuarterCarCase {
  const char* name;
  double sprung_kg, tyre_N_per_m;
};

class ScaledQuarterCar : public ::testing::TestWithParam<QuarterCarCase> {};

TEST_P(ScaledQuarterCar, IsStabilisableAndLqrDesigns) {
  MatrixXd A, B;
  QuarterCarWithIntegral(GetParam().sprung_kg, GetParam().tyre_N_per_m, &A, &B);
  const linalg::StabilisabilityVerdict v = linalg::CheckStabilisability(A, B, /*discrete=*/false);
  EXPECT_EQ(v.kind, linalg::StabilisabilityVerdict::kStabilisable) << v.message;
  EXPECT_TRUE(linalg::UnstabilisableModes(A, B, false).empty());
  LqrResult r;
  ASSERT_NO_THROW(r = BrysonLqr(A, B));
  EXPECT_TRUE(r.warnings.empty());
  for (Eigen::Index i = 0; i < r.closed_loop_poles.size(); ++i) EXPECT_LT(r.closed_loop_poles(i).real(), 0.0);
}

INSTANTIATE_TEST_SUITE_P(Issue18, ScaledQuarterCar,
                         ::testing::Values(QuarterCarCase{"paper", 700, 570000},
                                           QuarterCarCase{"tyre_1e9", 700, 1e9},
                                           QuarterCarCase{"tyre_1e10", 700, 1e10},
                                           QuarterCarCase{"tyre_1e14", 700, 1e14},
                                           QuarterCarCase{"sprung_0_01kg", 0.01, 570000}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Stabilisability, TinyCouplingA21IsControllable) {
  // x1' = -x1 + u, x2' = 1e-20 x1 + x2: the unstable x2 is reached only through A21 = 1e-20, which
  // a state scaling makes O(1); rank [A - I, B] = 2 exactly.
  MatrixXd A(2, 2), B(2, 1);
  A << -1, 0, 1e-20, 1;
  B << 1, 0;
  const linalg::StabilisabilityVerdict v = linalg::CheckStabilisability(A, B, false);
  EXPECT_EQ(v.kind, linalg::StabilisabilityVerdict::kStabilisable) << v.message;
  // The other reading of "a 2-state plant with A21 = 1e-20": x1' = x2 + u, x2' = 1e-20 x1.
  MatrixXd A2(2, 2);
  A2 << 0, 1, 1e-20, 0;
  EXPECT_EQ(linalg::CheckStabilisability(A2, B, false).kind, linalg::StabilisabilityVerdict::kStabilisable);
  // LQR no longer refuses it as unstabilisable. Its Riccati equation (gain ~1e20, X ~1e40) is
  // beyond the Hamiltonian solver: a numerical failure (runtime_error), not bad input.
  try {
    ContinuousLqr(A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), MatrixXd());
  } catch (const std::invalid_argument& e) {
    ADD_FAILURE() << e.what();
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), ::testing::Not(HasSubstr("stabilisable")));
  }
  // With A21 = 1e-8 the same design is computed.
  A(1, 0) = 1e-8;
  EXPECT_NO_THROW(ContinuousLqr(A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), MatrixXd()));
}

TEST(Stabilisability, UncontrollableUnstableModeIsRefused) {
  // tests/bad_inputs/uncontrollable_unstable_mode.json
  MatrixXd A(2, 2), B(2, 1);
  A << 1, 0, 0, -1;
  B << 0, 1;
  const linalg::StabilisabilityVerdict v = linalg::CheckStabilisability(A, B, false);
  EXPECT_EQ(v.kind, linalg::StabilisabilityVerdict::kNotStabilisable);
  EXPECT_EQ(v.message, "mode 1+0i is uncontrollable (PBH rank 1 < 2)");
  ASSERT_EQ(linalg::UnstabilisableModes(A, B, false).size(), 1u);
  // The same plant in badly scaled coordinates (x -> diag(1e-12, 1e12) x) and rotated: still refused.
  MatrixXd D = Eigen::Vector2d(1e-12, 1e12).asDiagonal();
  EXPECT_EQ(linalg::CheckStabilisability(D.inverse() * A * D, D.inverse() * B, false).kind,
            linalg::StabilisabilityVerdict::kNotStabilisable);
  const double c = std::cos(0.3), s = std::sin(0.3);
  MatrixXd T(2, 2);
  T << c, -s, s, c;
  EXPECT_EQ(linalg::CheckStabilisability(T.transpose() * A * T, T.transpose() * B, false).kind,
            linalg::StabilisabilityVerdict::kNotStabilisable);
  try {
    ContinuousLqr(A, B, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), MatrixXd());
    ADD_FAILURE() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("(A, B) is not stabilisable: mode 1+0i is uncontrollable"));
  }
}

TEST(Stabilisability, DiscreteUncontrollableRefused) {
  MatrixXd A = Eigen::Vector2d(1.5, 0.5).asDiagonal();
  MatrixXd B(2, 1);
  B << 0, 1;
  EXPECT_EQ(linalg::CheckStabilisability(A, B, true).kind, linalg::StabilisabilityVerdict::kNotStabilisable);
  EXPECT_EQ(linalg::CheckStabilisability(A, B, false).kind, linalg::StabilisabilityVerdict::kNotStabilisable);
  B << 1, 0;
  EXPECT_EQ(linalg::CheckStabilisability(A, B, true).kind, linalg::StabilisabilityVerdict::kStabilisable);
}

TEST(Stabilisability, InvariantUnderPowerOfTwoStateScaling) {
  MatrixXd A, B;
  QuarterCarWithIntegral(700, 1e10, &A, &B);
  const double rho = linalg::ClassifyModes(A, B, [](std::complex<double> z) { return linalg::NeedsControl(z, false); })
                         .front()
                         .rho;
  for (int k : {-60, -20, 20, 60}) {
    Eigen::VectorXd d(5);
    d << std::ldexp(1.0, k), 1, std::ldexp(1.0, -k), std::ldexp(1.0, k / 2), std::ldexp(1.0, -k / 3);
    const MatrixXd As = d.cwiseInverse().asDiagonal() * A * d.asDiagonal();
    const MatrixXd Bs = d.cwiseInverse().asDiagonal() * B * 1024.0;
    const auto modes = linalg::ClassifyModes(As, Bs, [](std::complex<double> z) { return linalg::NeedsControl(z, false); });
    ASSERT_EQ(modes.size(), 1u);
    EXPECT_EQ(modes.front().verdict, linalg::ModeVerdict::kControllable);
    EXPECT_NEAR(std::log2(modes.front().rho), std::log2(rho), 2.0) << "scaling 2^" << k;
  }
}

TEST(Stabilisability, NearlyUncontrollableIsInconclusiveNotRefused) {
  // Unstable mode 1 reached through 1e-11 in rotated coordinates: no diagonal scaling can show
  // it clearly, and it is not rank deficient to working precision either.
  MatrixXd A(2, 2), B(2, 1);
  A << 1, 0, 0, -1;
  B << 1e-11, 1;
  const double c = std::cos(0.7), s = std::sin(0.7);
  MatrixXd T(2, 2);
  T << c, -s, s, c;
  const MatrixXd Ar = T.transpose() * A * T, Br = T.transpose() * B;
  const linalg::StabilisabilityVerdict v = linalg::CheckStabilisability(Ar, Br, false);
  EXPECT_EQ(v.kind, linalg::StabilisabilityVerdict::kInconclusive);
  EXPECT_THAT(v.message, HasSubstr("numerically inconclusive: mode 1+0i"));
  EXPECT_TRUE(linalg::UnstabilisableModes(Ar, Br, false).empty());
  // The LQR design does not refuse it as unstabilisable; when it computes a gain it carries the
  // warning.
  try {
    const LqrResult r = ContinuousLqr(Ar, Br, MatrixXd::Identity(2, 2), MatrixXd::Identity(1, 1), MatrixXd());
    ASSERT_EQ(r.warnings.size(), 1u);
    EXPECT_THAT(r.warnings[0], HasSubstr("inconclusive"));
  } catch (const std::exception& e) {
    EXPECT_THAT(e.what(), ::testing::Not(HasSubstr("not stabilisable"))) << e.what();
  }
}

TEST(Stabilisability, ScalingIsCapped) {
  // A chain with a coupling at the bottom of the double range: the scaling stays within
  // 2^+-kMaxScalingExponent and the result is finite.
  MatrixXd A(3, 3);
  A << 1, 0, 0, 1e-300, 2, 0, 0, 1e-300, 3;
  const Eigen::VectorXd d = linalg::ControllabilityScaling(A);
  for (Eigen::Index i = 0; i < 3; ++i) {
    EXPECT_LE(std::abs(std::log2(d(i))), linalg::kMaxScalingExponent);
  }
  MatrixXd B(3, 1);
  B << 1, 0, 0;
  const auto modes = linalg::ClassifyModes(A, B);
  ASSERT_EQ(modes.size(), 3u);
  for (const auto& m : modes) EXPECT_TRUE(std::isfinite(m.rho));
}

}  // namespace
}  // namespace gaintune::design
