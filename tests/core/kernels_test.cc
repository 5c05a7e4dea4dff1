// The hot-path kernels (src/core/kernels.h): the AVX2 product gives Eigen's product bit for bit
// (so that results do not depend on the machine), and both are the exact product on integers.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "core/kernels.h"

namespace gaintune::kernels {
namespace {

bool SameBits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<size_t>(a.size())) == 0;
}

TEST(Kernels, ProductIsEigensProductBitForBit) {
  if (!Avx2Available()) GTEST_SKIP() << "no AVX2 kernels on this build or machine";
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g;
  const int rows[] = {2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 20, 63, 64, 66, 128, 192, 1027};
  const int depths[] = {1, 2, 7, 8, 9, 10, 16, 17, 33, 40};
  const int cols[] = {1, 2, 3, 4, 5, 9, 156, 157, 301};
  int compared = 0, replica = 0;
  for (int M : rows)
    for (int D : depths)
      for (int N : cols)
        for (int acc = 0; acc < 2; ++acc) {
          // Entries over many magnitudes, so that a different order of the sums shows.
          Eigen::MatrixXd A(M, D), B(D, N), C0(M, N);
          for (Eigen::Index i = 0; i < A.size(); ++i) A.data()[i] = g(rng) * std::exp2(g(rng) * 8);
          for (Eigen::Index i = 0; i < B.size(); ++i) B.data()[i] = g(rng) * std::exp2(g(rng) * 8);
          for (Eigen::Index i = 0; i < C0.size(); ++i) C0.data()[i] = g(rng);
          Eigen::MatrixXd fast = C0, eigen = C0;
          Product(A, B, fast, acc == 1, Isa::kAvx2);
          Product(A, B, eigen, acc == 1, Isa::kPortable);
          EXPECT_TRUE(SameBits(fast, eigen)) << M << " x " << D << " times " << D << " x " << N << (acc ? " (+=)" : "");
          ++compared;
          replica += M >= 2 && N >= 2 && M + D + N >= 20;
        }
  EXPECT_GT(replica, 2500) << "shapes the AVX2 kernel takes: " << replica << " of " << compared;
}

TEST(Kernels, BlockLowerProductSkipsOnlyZeros) {
  // The exact engine's sampled-road Toeplitz matrix: r rows a block, two columns a step.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g;
  for (int r : {1, 2, 3, 4, 5, 8})
    for (int acc = 0; acc < 2; ++acc) {
      const int B = 16, n = 37;
      Eigen::MatrixXd T = Eigen::MatrixXd::Zero(B * r, 2 * B), U(2 * B, n), C0(B * r, n);
      for (int j = 1; j <= B; ++j)
        for (int i = 0; i < 2 * j; ++i)
          for (int q = 0; q < r; ++q) T((j - 1) * r + q, i) = g(rng) * std::exp2(g(rng) * 8);
      for (Eigen::Index i = 0; i < U.size(); ++i) U.data()[i] = g(rng) * std::exp2(g(rng) * 8);
      for (Eigen::Index i = 0; i < C0.size(); ++i) C0.data()[i] = g(rng);
      Eigen::MatrixXd fast = C0, full = C0;
      ProductBlockLower(T, U, fast, acc == 1, r, 2);
      Product(T, U, full, acc == 1, Isa::kPortable);
      EXPECT_TRUE(SameBits(fast, full)) << "r = " << r << (acc ? " (+=)" : "");
      // A nonzero above the stated triangle is not read: the result shows it.
      if (r == 4 && Avx2Available()) {
        Eigen::MatrixXd T2 = T;
        T2(0, 2 * B - 1) = 1.0;
        Eigen::MatrixXd skipped = C0;
        ProductBlockLower(T2, U, skipped, acc == 1, r, 2);
        EXPECT_TRUE(SameBits(skipped, fast));
      }
    }
}

TEST(Kernels, ProductOfIntegersIsExactOnBlocksOfLargerMatrices) {
  // Small integers: every partial sum is exact, so any correct product equals the triple loop.
  // Blocks of larger matrices exercise the leading dimensions.
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> u(-9, 9);
  for (const Isa isa : {Isa::kAuto, Isa::kPortable}) {
    Eigen::MatrixXd A(70, 12), B(15, 40), Cbig(80, 45);
    for (Eigen::Index i = 0; i < A.size(); ++i) A.data()[i] = u(rng);
    for (Eigen::Index i = 0; i < B.size(); ++i) B.data()[i] = u(rng);
    for (Eigen::Index i = 0; i < Cbig.size(); ++i) Cbig.data()[i] = u(rng);
    const Eigen::MatrixXd before = Cbig;
    auto a = A.block(3, 1, 64, 9);
    auto b = B.block(2, 3, 9, 33);
    auto c = Cbig.block(5, 7, 64, 33);
    Product(a, b, c, true, isa);
    for (int i = 0; i < 64; ++i)
      for (int j = 0; j < 33; ++j) {
        double s = before(5 + i, 7 + j);
        for (int k = 0; k < 9; ++k) s += a(i, k) * b(k, j);
        ASSERT_EQ(Cbig(5 + i, 7 + j), s) << i << ", " << j;
      }
    // Outside the block nothing changed.
    EXPECT_EQ(Cbig.topRows(5), before.topRows(5));
    EXPECT_EQ(Cbig.leftCols(7), before.leftCols(7));
    EXPECT_EQ(Cbig.rightCols(5), before.rightCols(5));
    EXPECT_EQ(Cbig.bottomRows(11), before.bottomRows(11));
  }
}

TEST(Kernels, ExtremaAndFiniteness) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g;
  for (const Isa isa : {Isa::kAuto, Isa::kPortable, Isa::kAvx2}) {
    if (isa == Isa::kAvx2 && !Avx2Available()) continue;
    for (int n : {0, 1, 3, 15, 16, 17, 31, 64, 1001, 10001}) {
      std::vector<double> y(n);
      for (double& v : y) v = g(rng);
      double mx = -INFINITY, mn = INFINITY;
      for (double v : y) {
        mx = std::max(mx, v);
        mn = std::min(mn, v);
      }
      const Extrema e = FindExtrema(y.data(), n, isa);
      EXPECT_TRUE(e.finite) << n;
      EXPECT_EQ(e.max, mx) << n;
      EXPECT_EQ(e.min, mn) << n;
      // One NaN or infinity anywhere, the last sample included, makes it not finite.
      for (double bad : {NAN, INFINITY, -INFINITY})
        for (int at : {0, n / 2, n - 1}) {
          if (n == 0) continue;
          std::vector<double> z = y;
          z[at] = bad;
          EXPECT_FALSE(FindExtrema(z.data(), n, isa).finite) << n << " at " << at << ": " << bad;
        }
    }
  }
}

}  // namespace
}  // namespace gaintune::kernels
