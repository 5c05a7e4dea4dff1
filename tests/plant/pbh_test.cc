// The PBH rule the loader and the LQR designs share (linalg::ClassifyModes, CheckStabilisability;
// the loader's earlier copy with its own balancing and tolerance is gone) on closed forms.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "gaintune/core/linalg.h"

namespace gaintune::design {
namespace {

TEST(Pbh, FindsEveryUncontrollableModeAndOnlyThoseInTheRegionAsked) {
  // x1' = -x1, x2' = 2 x2 + u, x3' = 3 x3: modes -1 and 3 are out of reach of u, 2 is not.
  Eigen::MatrixXd A = Eigen::Vector3d(-1, 2, 3).asDiagonal();
  Eigen::MatrixXd B(3, 1);
  B << 0, 1, 0;
  std::vector<linalg::ModeTest> all = linalg::ClassifyModes(A, B);
  ASSERT_EQ(all.size(), 3u);
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.eigenvalue.real() < b.eigenvalue.real(); });
  EXPECT_EQ(all[0].verdict, linalg::ModeVerdict::kUncontrollable);
  EXPECT_EQ(all[1].verdict, linalg::ModeVerdict::kControllable);
  EXPECT_EQ(all[2].verdict, linalg::ModeVerdict::kUncontrollable);
  EXPECT_NEAR(all[0].eigenvalue.real(), -1, 1e-12);
  EXPECT_NEAR(all[2].eigenvalue.real(), 3, 1e-12);
  EXPECT_EQ(all[0].rho, 0.0);  // an exact zero row of [A + I, B]
  EXPECT_EQ(all[0].rank, 2);
  // Stabilisability looks at the unstable ones only: the stable uncontrollable -1 is fine.
  const auto unstable = linalg::UnstabilisableModes(A, B, /*discrete=*/false);
  ASSERT_EQ(unstable.size(), 1u);
  EXPECT_NEAR(unstable[0].real(), 3, 1e-12);
  const linalg::StabilisabilityVerdict v = linalg::CheckStabilisability(A, B, false);
  EXPECT_EQ(v.kind, linalg::StabilisabilityVerdict::kNotStabilisable);
  EXPECT_NE(v.message.find("mode 3"), std::string::npos) << v.message;
  // Discrete time: |z| >= 1 needs control, so -1 (on the unit circle) and 3 are both refused.
  EXPECT_EQ(linalg::UnstabilisableModes(A, B, /*discrete=*/true).size(), 2u);
}

TEST(Pbh, LargeStableChainHasNoUnstableUncontrollableMode) {
  // 100 masses (200 states), one actuator on the first: every mode is stable, so the
  // stabilisability test has nothing to check (and needs no SVD).
  const int n = 100;
  const double m = 100, k = 1e4, c = 100;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  for (int i = 0; i < n; ++i) {
    A(2 * i, 2 * i + 1) = 1;
    A(2 * i + 1, 2 * i) = -2 * k / m;
    A(2 * i + 1, 2 * i + 1) = -2 * c / m;
    if (i > 0) { A(2 * i + 1, 2 * i - 2) = k / m; A(2 * i + 1, 2 * i - 1) = c / m; }
    if (i + 1 < n) { A(2 * i + 1, 2 * i + 2) = k / m; A(2 * i + 1, 2 * i + 3) = c / m; }
  }
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(2 * n, 1);
  B(1, 0) = 1 / m;
  EXPECT_TRUE(linalg::UnstabilisableModes(A, B, false).empty());
  EXPECT_EQ(linalg::CheckStabilisability(A, B, false).kind, linalg::StabilisabilityVerdict::kStabilisable);
}

}  // namespace
}  // namespace gaintune::design
