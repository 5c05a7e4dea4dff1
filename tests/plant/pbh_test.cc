// plant::UncontrollableModes (the loader's stabilisability check) on closed forms.
#include <gtest/gtest.h>

#include <cmath>

#include "gaintune/plant/state_space.h"

namespace gaintune::plant {
namespace {

TEST(Pbh, FindsEveryUncontrollableModeAndOnlyThoseInTheRegionAsked) {
  // x1' = -x1, x2' = 2 x2 + u, x3' = 3 x3: modes -1 and 3 are out of reach of u, 2 is not.
  Eigen::MatrixXd A = Eigen::Vector3d(-1, 2, 3).asDiagonal();
  Eigen::MatrixXd B(3, 1);
  B << 0, 1, 0;
  auto all = UncontrollableModes(A, B);
  ASSERT_EQ(all.size(), 2u);
  std::sort(all.begin(), all.end(), [](auto a, auto b) { return a.real() < b.real(); });
  EXPECT_NEAR(all[0].real(), -1, 1e-12);
  EXPECT_NEAR(all[1].real(), 3, 1e-12);
  // Stabilisability looks at the unstable ones only: the stable uncontrollable -1 is fine.
  const auto unstable = UncontrollableModes(A, B, 1e-9, [](std::complex<double> z) { return z.real() >= 0; });
  ASSERT_EQ(unstable.size(), 1u);
  EXPECT_NEAR(unstable[0].real(), 3, 1e-12);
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
  EXPECT_TRUE(UncontrollableModes(A, B, 1e-9, [](std::complex<double> z) { return z.real() >= 0; }).empty());
}

}  // namespace
}  // namespace gaintune::plant
