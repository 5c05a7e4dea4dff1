// Internal: the few dense kernels of the hot paths (the exact engine's stacked products, the
// step metrics' reductions), with a runtime-selected AVX2 version on x86-64.
//
// Same numbers on every machine: the AVX2 product adds each entry's terms in the order Eigen's
// SSE2 kernel (the baseline x86-64 build's) adds them, with separate multiplies and adds (no
// fused multiply-add), so its results are Eigen's bit for bit (tests/core/kernels_test.cc
// checks it). A build whose Eigen already vectorises wider (-mavx, -mfma) uses Eigen only.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace gaintune::kernels {

// The instruction set the kernels run on: kAuto picks AVX2 when the processor and the OS have it.
enum class Isa { kAuto, kPortable, kAvx2 };

// True when this build has the AVX2 kernels and the machine runs them.
bool Avx2Available();

// dst = lhs rhs (accumulate: dst += lhs rhs), the value Eigen's dst.noalias() = (+=) lhs * rhs
// gives. dst must not alias lhs or rhs.
void Product(const Eigen::Ref<const Eigen::MatrixXd>& lhs, const Eigen::Ref<const Eigen::MatrixXd>& rhs,
             Eigen::Ref<Eigen::MatrixXd> dst, bool accumulate = false, Isa isa = Isa::kAuto);

// The same product for a block lower-triangular lhs: row i has zeros beyond its first
// depth_per_block * (i / rows_per_block + 1) columns. Those terms are skipped; each adds an exact
// zero, so with a finite rhs the value is Product's bit for bit.
void ProductBlockLower(const Eigen::Ref<const Eigen::MatrixXd>& lhs, const Eigen::Ref<const Eigen::MatrixXd>& rhs,
                       Eigen::Ref<Eigen::MatrixXd> dst, bool accumulate, Eigen::Index rows_per_block,
                       Eigen::Index depth_per_block, Isa isa = Isa::kAuto);

// y = A x (y of A.rows(), x of A.cols(), neither aliasing the other), the value Eigen's
// y.noalias() = A * x gives: small products in plain loops, without Eigen's dispatch.
void MatVec(const Eigen::Ref<const Eigen::MatrixXd>& A, const double* x, double* y);

// Largest and smallest of y[0..n) and whether every one is finite (min and max are those of the
// finite values only when it is).
struct Extrema {
  double max = -INFINITY, min = INFINITY;
  bool finite = true;
};
Extrema FindExtrema(const double* y, Eigen::Index n, Isa isa = Isa::kAuto);

// The smallest of y[0], y[stride], ..., y[(n - 1) stride] (n >= 1, no NaN): four chains.
double StridedMin(const double* y, Eigen::Index n, Eigen::Index stride);

}  // namespace gaintune::kernels
