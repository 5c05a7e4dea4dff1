#include "core/kernels.h"

#include <algorithm>

#if defined(__x86_64__) && defined(__SSE2__)
#include <immintrin.h>
#endif

// The AVX2 product replicates the summation order of Eigen 3.4's SSE2 kernel; with a wider Eigen
// build (AVX, FMA) there is nothing to replicate and Eigen runs.
#if defined(__x86_64__) && defined(__SSE2__) && !defined(__AVX__) && !defined(__FMA__) && \
    (defined(__GNUC__) || defined(__clang__)) && EIGEN_VERSION_AT_LEAST(3, 4, 0) && !EIGEN_VERSION_AT_LEAST(3, 4, 90)
#define GAINTUNE_AVX2_KERNELS 1
#else
#define GAINTUNE_AVX2_KERNELS 0
#endif

namespace gaintune::kernels {
namespace {

#if GAINTUNE_AVX2_KERNELS
// C(i, j) for 4 R rows and C columns: acc = +0, then acc = acc + A(i, k) B(k, j) for k = 0 ..
// depth-1 with a rounded multiply and a rounded add, as Eigen's gebp_kernel does it for rows in
// its two-packet panels (every row when rows % 4 == 0) with one accumulator per entry. The store
// is acc (Eigen: 0 + 1 acc) or C + acc (Eigen: C + 1 acc).
template <int R, int NC>
__attribute__((target("avx2"))) inline void Micro(const double* A, Eigen::Index lda, const double* B, Eigen::Index ldb,
                                                   double* C, Eigen::Index ldc, Eigen::Index depth, bool accumulate) {
  __m256d acc[R][NC];
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < NC; ++c) acc[r][c] = _mm256_setzero_pd();
  for (Eigen::Index k = 0; k < depth; ++k) {
    __m256d a[R];
    for (int r = 0; r < R; ++r) a[r] = _mm256_loadu_pd(A + k * lda + 4 * r);
    for (int c = 0; c < NC; ++c) {
      const __m256d b = _mm256_broadcast_sd(B + c * ldb + k);
      for (int r = 0; r < R; ++r) acc[r][c] = _mm256_add_pd(acc[r][c], _mm256_mul_pd(a[r], b));
    }
  }
  for (int c = 0; c < NC; ++c)
    for (int r = 0; r < R; ++r) {
      double* out = C + c * ldc + 4 * r;
      _mm256_storeu_pd(out, accumulate ? _mm256_add_pd(_mm256_loadu_pd(out), acc[r][c]) : acc[r][c]);
    }
}

// Row blocks of rows_per_block rows (0: one block) whose depth grows by depth_per_block a block.
struct Triangle {
  Eigen::Index rows_per_block = 0, depth_per_block = 0;
  Eigen::Index Depth(Eigen::Index last_row, Eigen::Index depth) const {
    if (rows_per_block <= 0) return depth;
    return std::min(depth, depth_per_block * (last_row / rows_per_block + 1));
  }
};

// The last rows when rows % 4 >= 2: Eigen's one-packet panel (2 rows, SSE2). For its groups of
// four columns (Split) the terms of the first depth & ~7 steps go to two accumulators, even k
// and odd k, added together before the remaining steps; single columns have one accumulator.
template <int NC, bool Split>
__attribute__((target("avx2"))) inline void Micro2(const double* A, Eigen::Index lda, const double* B,
                                                    Eigen::Index ldb, double* C, Eigen::Index ldc, Eigen::Index depth,
                                                    bool accumulate) {
  __m128d acc[NC], odd[NC];
  for (int c = 0; c < NC; ++c) acc[c] = odd[c] = _mm_setzero_pd();
  Eigen::Index k = 0;
  if (Split) {
    const Eigen::Index peeled = depth & ~Eigen::Index(7);
    for (; k < peeled; k += 2) {
      const __m128d a0 = _mm_loadu_pd(A + k * lda), a1 = _mm_loadu_pd(A + (k + 1) * lda);
      for (int c = 0; c < NC; ++c) {
        acc[c] = _mm_add_pd(acc[c], _mm_mul_pd(a0, _mm_set1_pd(B[c * ldb + k])));
        odd[c] = _mm_add_pd(odd[c], _mm_mul_pd(a1, _mm_set1_pd(B[c * ldb + k + 1])));
      }
    }
    for (int c = 0; c < NC; ++c) acc[c] = _mm_add_pd(acc[c], odd[c]);
  }
  for (; k < depth; ++k) {
    const __m128d a = _mm_loadu_pd(A + k * lda);
    for (int c = 0; c < NC; ++c) acc[c] = _mm_add_pd(acc[c], _mm_mul_pd(a, _mm_set1_pd(B[c * ldb + k])));
  }
  for (int c = 0; c < NC; ++c) {
    double* out = C + c * ldc;
    _mm_storeu_pd(out, accumulate ? _mm_add_pd(_mm_loadu_pd(out), acc[c]) : acc[c]);
  }
}

// The last row when rows is odd: Eigen's scalar path, one accumulator per entry.
template <int NC>
inline void Micro1(const double* A, Eigen::Index lda, const double* B, Eigen::Index ldb, double* C, Eigen::Index ldc,
                   Eigen::Index depth, bool accumulate) {
  double acc[NC];
  for (int c = 0; c < NC; ++c) acc[c] = 0;
  for (Eigen::Index k = 0; k < depth; ++k) {
    const double a = A[k * lda];
    for (int c = 0; c < NC; ++c) acc[c] += a * B[c * ldb + k];
  }
  for (int c = 0; c < NC; ++c) C[c * ldc] = accumulate ? C[c * ldc] + acc[c] : acc[c];
}

template <int NC>
__attribute__((target("avx2"))) void Columns(const double* A, Eigen::Index lda, const double* B, Eigen::Index ldb,
                                              double* C, Eigen::Index ldc, Eigen::Index M, Eigen::Index depth,
                                              bool accumulate, Triangle tri) {
  Eigen::Index i = 0;
  for (; i + 8 <= M; i += 8) Micro<2, NC>(A + i, lda, B, ldb, C + i, ldc, tri.Depth(i + 7, depth), accumulate);
  if (i + 4 <= M) {
    Micro<1, NC>(A + i, lda, B, ldb, C + i, ldc, tri.Depth(i + 3, depth), accumulate);
    i += 4;
  }
  // Rows beyond the last multiple of 4 (never with a triangle: ProductBlockLower takes rows % 4 == 0).
  if (i + 2 <= M) {
    Micro2<NC, NC == 4>(A + i, lda, B, ldb, C + i, ldc, depth, accumulate);
    i += 2;
  }
  if (i < M) Micro1<NC>(A + i, lda, B, ldb, C + i, ldc, depth, accumulate);
}

__attribute__((target("avx2"))) void ProductAvx2(const double* A, Eigen::Index lda, const double* B, Eigen::Index ldb,
                                                 double* C, Eigen::Index ldc, Eigen::Index M, Eigen::Index depth,
                                                 Eigen::Index N, bool accumulate, Triangle tri = {}) {
  Eigen::Index j = 0;
  for (; j + 4 <= N; j += 4) Columns<4>(A, lda, B + j * ldb, ldb, C + j * ldc, ldc, M, depth, accumulate, tri);
  for (; j < N; ++j) Columns<1>(A, lda, B + j * ldb, ldb, C + j * ldc, ldc, M, depth, accumulate, tri);
}

// Four independent accumulators per reduction (one max/min chain is latency-bound); NaN is
// flagged by an unordered compare, an infinity shows in the max or min.
__attribute__((target("avx2"))) Extrema FindExtremaAvx2(const double* y, Eigen::Index n) {
  Extrema r;
  Eigen::Index k = 0;
  if (n >= 16) {
    __m256d mx[4], mn[4], nan[4];
    for (int i = 0; i < 4; ++i) {
      mx[i] = _mm256_set1_pd(-INFINITY);
      mn[i] = _mm256_set1_pd(INFINITY);
      nan[i] = _mm256_setzero_pd();
    }
    for (; k + 16 <= n; k += 16)
      for (int i = 0; i < 4; ++i) {
        const __m256d a = _mm256_loadu_pd(y + k + 4 * i);
        mx[i] = _mm256_max_pd(mx[i], a);
        mn[i] = _mm256_min_pd(mn[i], a);
        nan[i] = _mm256_or_pd(nan[i], _mm256_cmp_pd(a, a, _CMP_UNORD_Q));
      }
    const __m256d m = _mm256_max_pd(_mm256_max_pd(mx[0], mx[1]), _mm256_max_pd(mx[2], mx[3]));
    const __m256d l = _mm256_min_pd(_mm256_min_pd(mn[0], mn[1]), _mm256_min_pd(mn[2], mn[3]));
    const __m256d u = _mm256_or_pd(_mm256_or_pd(nan[0], nan[1]), _mm256_or_pd(nan[2], nan[3]));
    alignas(32) double mv[4], lv[4];
    _mm256_store_pd(mv, m);
    _mm256_store_pd(lv, l);
    for (int i = 0; i < 4; ++i) {
      r.max = std::max(r.max, mv[i]);
      r.min = std::min(r.min, lv[i]);
    }
    if (_mm256_movemask_pd(u) != 0) r.finite = false;
  }
  for (; k < n; ++k) {
    if (y[k] != y[k]) r.finite = false;
    r.max = std::max(r.max, y[k]);
    r.min = std::min(r.min, y[k]);
  }
  if (!(r.max < INFINITY && r.min > -INFINITY) && n > 0) r.finite = false;
  return r;
}
#endif

// The largest depth Eigen's gebp takes in one block on this machine (its kc bound from the L1
// size it reads from the processor: (l1 - mr nr 8) / ((mr + nr) 8), a multiple of 8).
Eigen::Index OneDepthBlock() {
  static const Eigen::Index kc = std::max<Eigen::Index>(((Eigen::l1CacheSize() - 4 * 4 * 8) / ((4 + 4) * 8)) & ~7, 1);
  return kc;
}

bool ReplicaApplies(Eigen::Index M, Eigen::Index depth, Eigen::Index N) {
  // Eigen's path for these shapes: gebp (not the coefficient-based product of tiny sizes, not
  // GEMV for one row or column), in one depth block. Its row panels are multiples of 4 (mr) but
  // the last, so the rows beyond the last multiple of 4 are the matrix's last rows, in its
  // one-packet and scalar paths.
  return M >= 2 && N >= 2 && depth >= 1 && depth <= OneDepthBlock() && M + depth + N >= 20;
}

}  // namespace

bool Avx2Available() {
#if GAINTUNE_AVX2_KERNELS
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
#else
  return false;
#endif
}

void Product(const Eigen::Ref<const Eigen::MatrixXd>& lhs, const Eigen::Ref<const Eigen::MatrixXd>& rhs,
             Eigen::Ref<Eigen::MatrixXd> dst, bool accumulate, Isa isa) {
  eigen_assert(lhs.cols() == rhs.rows() && dst.rows() == lhs.rows() && dst.cols() == rhs.cols());
#if GAINTUNE_AVX2_KERNELS
  const bool avx2 = isa == Isa::kAvx2 || (isa == Isa::kAuto && Avx2Available());
  if (avx2 && ReplicaApplies(lhs.rows(), lhs.cols(), rhs.cols())) {
    ProductAvx2(lhs.data(), lhs.outerStride(), rhs.data(), rhs.outerStride(), dst.data(), dst.outerStride(),
                lhs.rows(), lhs.cols(), rhs.cols(), accumulate);
    return;
  }
#else
  (void)isa;
#endif
  if (accumulate) dst.noalias() += lhs * rhs;
  else dst.noalias() = lhs * rhs;
}

void MatVec(const Eigen::Ref<const Eigen::MatrixXd>& A, const double* x, double* y) {
  const Eigen::Index M = A.rows(), N = A.cols(), ld = A.outerStride();
#if GAINTUNE_AVX2_KERNELS
  // Eigen's column-major GEMV (one column block below 128 columns): y_i = 0 + A_i0 x_0 + A_i1 x_1
  // + ..., in that order, a rounded multiply and a rounded add each; the loop over i is
  // vectorised by the compiler without changing any y_i's order.
  if (N < 128 && M * N <= 4096) {
    // Four rows at a time in registers (independent chains), then the rest one by one.
    const double* a = A.data();
    Eigen::Index i = 0;
    for (; i + 4 <= M; i += 4) {
      double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
      for (Eigen::Index j = 0; j < N; ++j) {
        const double xj = x[j];
        const double* c = a + j * ld + i;
        s0 += c[0] * xj;
        s1 += c[1] * xj;
        s2 += c[2] * xj;
        s3 += c[3] * xj;
      }
      y[i] = s0;
      y[i + 1] = s1;
      y[i + 2] = s2;
      y[i + 3] = s3;
    }
    for (; i < M; ++i) {
      double s0 = 0;
      for (Eigen::Index j = 0; j < N; ++j) s0 += a[j * ld + i] * x[j];
      y[i] = s0;
    }
    return;
  }
#endif
  Eigen::Map<Eigen::VectorXd>(y, M).noalias() = A * Eigen::Map<const Eigen::VectorXd>(x, N);
}

void ProductBlockLower(const Eigen::Ref<const Eigen::MatrixXd>& lhs, const Eigen::Ref<const Eigen::MatrixXd>& rhs,
                       Eigen::Ref<Eigen::MatrixXd> dst, bool accumulate, Eigen::Index rows_per_block,
                       Eigen::Index depth_per_block, Isa isa) {
  eigen_assert(lhs.cols() == rhs.rows() && dst.rows() == lhs.rows() && dst.cols() == rhs.cols());
  eigen_assert(rows_per_block > 0 && depth_per_block > 0);
#if GAINTUNE_AVX2_KERNELS
  const bool avx2 = isa == Isa::kAvx2 || (isa == Isa::kAuto && Avx2Available());
  if (avx2 && lhs.rows() % 4 == 0 && ReplicaApplies(lhs.rows(), lhs.cols(), rhs.cols())) {
    ProductAvx2(lhs.data(), lhs.outerStride(), rhs.data(), rhs.outerStride(), dst.data(), dst.outerStride(),
                lhs.rows(), lhs.cols(), rhs.cols(), accumulate, Triangle{rows_per_block, depth_per_block});
    return;
  }
#else
  (void)isa;
  (void)rows_per_block;
  (void)depth_per_block;
#endif
  Product(lhs, rhs, dst, accumulate, Isa::kPortable);
}

Extrema FindExtrema(const double* y, Eigen::Index n, Isa isa) {
#if GAINTUNE_AVX2_KERNELS
  const bool avx2 = isa == Isa::kAvx2 || (isa == Isa::kAuto && Avx2Available());
  if (avx2) {
    const Extrema r = FindExtremaAvx2(y, n);
    if (r.finite) return r;  // otherwise the portable pass (its max and min on NaN)
  }
#else
  (void)isa;
#endif
  Extrema r;
  Eigen::Index k = 0;
  bool nan = false;
#if defined(__SSE2__)
  __m128d mx[4], mn[4], un[4];
  for (int i = 0; i < 4; ++i) {
    mx[i] = _mm_set1_pd(-INFINITY);
    mn[i] = _mm_set1_pd(INFINITY);
    un[i] = _mm_setzero_pd();
  }
  for (; k + 8 <= n; k += 8)
    for (int i = 0; i < 4; ++i) {
      const __m128d a = _mm_loadu_pd(y + k + 2 * i);
      mx[i] = _mm_max_pd(mx[i], a);
      mn[i] = _mm_min_pd(mn[i], a);
      un[i] = _mm_or_pd(un[i], _mm_cmpunord_pd(a, a));
    }
  double mv[2], lv[2];
  _mm_storeu_pd(mv, _mm_max_pd(_mm_max_pd(mx[0], mx[1]), _mm_max_pd(mx[2], mx[3])));
  _mm_storeu_pd(lv, _mm_min_pd(_mm_min_pd(mn[0], mn[1]), _mm_min_pd(mn[2], mn[3])));
  r.max = std::max(mv[0], mv[1]);
  r.min = std::min(lv[0], lv[1]);
  nan = _mm_movemask_pd(_mm_or_pd(_mm_or_pd(un[0], un[1]), _mm_or_pd(un[2], un[3]))) != 0;
#endif
  for (; k < n; ++k) {
    if (y[k] != y[k]) nan = true;
    r.max = std::max(r.max, y[k]);
    r.min = std::min(r.min, y[k]);
  }
  r.finite = !nan && (n == 0 || (r.max < INFINITY && r.min > -INFINITY));
  return r;
}

double StridedMin(const double* y, Eigen::Index n, Eigen::Index stride) {
  if (stride == 1) return FindExtrema(y, n).min;
  double m[4] = {INFINITY, INFINITY, INFINITY, INFINITY};
  Eigen::Index k = 0;
  for (; k + 4 <= n; k += 4)
    for (int i = 0; i < 4; ++i) m[i] = std::min(m[i], y[(k + i) * stride]);
  for (; k < n; ++k) m[0] = std::min(m[0], y[k * stride]);
  return std::min(std::min(m[0], m[1]), std::min(m[2], m[3]));
}

}  // namespace gaintune::kernels
