// Dense linear-algebra kernels shared by the closed-form designs (LQR, pole placement), the
// stationary metrics and the problem loader:
// diagonal balancing, ordered complex Schur form, Sylvester / Lyapunov / Stein solvers,
// a 1-norm estimator for their inverses, and PBH controllability tests.
//
// All routines are O(n^3) and meant for the small dense systems of controller design (n up to a
// few hundred). Dimensions are checked with std::invalid_argument.
#pragma once

#include <complex>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace gaintune::linalg {

// Diagonal scaling d (powers of two, so scaling is exact) that balances the Hamiltonian-type
// triple (A, G, Q) under the congruence  A -> D^-1 A D,  G -> D^-1 G D^-1,  Q -> D Q D,
// D = diag(d): the similarity diag(D^-1, D) applied to [A G; Q -A'] keeps it Hamiltonian.
// Parlett-Reinsch iteration on the 1-norms of the rows (A off-diagonal + G) and columns
// (A off-diagonal + Q) of each index. With G = Q = 0 (pass empty 0x0 matrices) this is ordinary
// balancing of A (LAPACK dgebal without permutations).
// A: n x n; G, Q: n x n or 0 x 0. Returns d (n).
Eigen::VectorXd BalancingScaling(const Eigen::MatrixXd& A, const Eigen::MatrixXd& G,
                                 const Eigen::MatrixXd& Q);

// Complex Schur form M = U T U^H with the eigenvalues for which `select` is true moved to the
// leading block (in their original relative order), using unitary Givens swaps of adjacent
// diagonal entries (LAPACK ztrexc). M: N x N.
struct OrderedSchur {
  Eigen::MatrixXcd U;    // N x N unitary
  Eigen::MatrixXcd T;    // N x N upper triangular
  int num_selected = 0;  // size of the leading block
};
OrderedSchur OrderedComplexSchur(const Eigen::MatrixXcd& M,
                                 const std::function<bool(std::complex<double>)>& select);

// Solves A X + X B = C (Bartels-Stewart on complex Schur forms). A: n x n, B: m x m, C: n x m.
// Throws std::runtime_error when A and -B share an eigenvalue (to working precision).
Eigen::MatrixXcd SolveSylvester(const Eigen::MatrixXcd& A, const Eigen::MatrixXcd& B,
                                const Eigen::MatrixXcd& C);

// Solves the continuous Lyapunov equation  A' X + X A + Q = 0  (A, Q real n x n; Q need not be
// symmetric; the result is symmetrised when Q is). Throws std::runtime_error when singular.
// The one Lyapunov kernel: metrics::SolveContinuousLyapunov (A P + P A' + Q = 0, balanced and
// checked) calls it with A'. eigenvalues (when given): those of A, from its Schur form.
Eigen::MatrixXd SolveContinuousLyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q,
                                        Eigen::VectorXcd* eigenvalues = nullptr);

// Solves the discrete Lyapunov (Stein) equation  A' X A - X + Q = 0  (A, Q real n x n).
// Throws std::runtime_error when some product of two eigenvalues of A is 1.
Eigen::MatrixXd SolveDiscreteLyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q);

// Estimate of ||L^-1||_1 for a linear operator on n x n real matrices given by its inverse and
// the inverse of its adjoint (Hager / Higham 1-norm estimator on the n^2 x n^2 matrix; usually
// exact, never larger than the true norm).
double EstimateInverseOneNorm(int n,
                              const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& inverse,
                              const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& adjoint_inverse);

// One mode found by a PBH test: an eigenvalue of A where rank [A - lambda I, B] < n.
struct PbhDefect {
  std::complex<double> eigenvalue;
  int rank = 0;  // numerical rank of [A - lambda I, B] (< n)
};

// PBH test on every eigenvalue of A for which `in_region` is true. Columns of B are scaled to
// the norm of A first (rank is scale invariant, the tolerance is not); a singular value counts
// when it exceeds rank_tolerance times the largest one. A: n x n, B: n x m.
std::vector<PbhDefect> UncontrollableModes(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                           const std::function<bool(std::complex<double>)>& in_region,
                                           double rank_tolerance);

// ---------------------------------------------------------------- stabilisability (one rule)
//
// The stabilisability test shared by the problem loader and the LQR designs, so that the two
// cannot disagree. Rank is invariant under a diagonal similarity of the state and a scaling of
// the inputs, so the test is made invariant under them too:
//  1. ControllabilityScaling: a state scaling d (powers of two, so exact; each |log2 d_i| <=
//     kMaxScalingExponent) by Parlett-Reinsch balancing of A's off-diagonal masses on the states
//     that are not isolated, then the isolated ones (zero off-diagonal row or column among the
//     others: a chain, an integrator, A21 = 1e-20 alone) scaled so their one-sided mass equals
//     the similarity-invariant size of A (max |A_ii|, max sqrt|A_ij A_ji|). A similarity leaves
//     the diagonal, where the eigenvalue error sits, untouched: no rounding is amplified.
//  2. The eigenvalues of the balanced A; for each one in the region, M = [A~ - lambda I, B~ S],
//     B~'s columns scaled to ||A~||_F (powers of two), and rho = sigma_min(M) / sigma_max(M).
//  3. rho > kControllableRho: controllable. rho <= kUncontrollableRho(n) = 1e3 n eps (rank lost
//     to working precision): uncontrollable. In between: numerically inconclusive (a warning,
//     never a refusal).
enum class ModeVerdict { kControllable, kInconclusive, kUncontrollable };

struct ModeTest {
  std::complex<double> eigenvalue;  // of A (computed on the balanced matrix)
  ModeVerdict verdict = ModeVerdict::kControllable;
  double rho = 0.0;                 // sigma_min / sigma_max of the balanced [A - lambda I, B]
  int rank = 0;                     // singular values above kControllableRho * sigma_max
};

constexpr double kControllableRho = 1e-9;
constexpr int kMaxScalingExponent = 100;
double UncontrollableRho(Eigen::Index n);  // 1e3 n eps

// The scaling of step 1 (A: n x n). Returns d (n); A~ = D^-1 A D, B~ = D^-1 B.
Eigen::VectorXd ControllabilityScaling(const Eigen::MatrixXd& A);

// Steps 1-3 for every eigenvalue with in_region(lambda) true (empty function: all).
// A: n x n, B: n x m, finite. Throws std::invalid_argument for sizes / non-finite entries.
std::vector<ModeTest> ClassifyModes(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                    const std::function<bool(std::complex<double>)>& in_region = {});

// The region of stabilisability: a mode that is not asymptotically stable with the loader's
// margin, Re(lambda) >= -1e-12 max(1, |lambda|) (continuous) or |lambda| >= 1 - 1e-12 (discrete).
bool NeedsControl(std::complex<double> lambda, bool discrete);

struct StabilisabilityVerdict {
  enum Kind { kStabilisable, kInconclusive, kNotStabilisable };
  Kind kind = kStabilisable;
  std::vector<ModeTest> uncontrollable;  // clearly uncontrollable modes in the region
  std::vector<ModeTest> inconclusive;    // modes the test cannot decide (warn, do not refuse)
  // "" when stabilisable; otherwise e.g. "mode 0.5+0i is uncontrollable (PBH rank 3 < 4)" or
  // "numerically inconclusive: mode ... (sigma_min / sigma_max = 3e-11 on the balanced
  // [A - lambda I, B])".
  std::string message;
};
StabilisabilityVerdict CheckStabilisability(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                                            bool discrete);

// The clearly uncontrollable modes of CheckStabilisability (what the loader refuses).
std::vector<std::complex<double>> UnstabilisableModes(const Eigen::MatrixXd& A,
                                                      const Eigen::MatrixXd& B, bool discrete);

// Numerical rank of M: singular values above tolerance * largest.
int NumericalRank(const Eigen::MatrixXd& M, double tolerance);

// "0.5+0i", "-0.44-8.95i": the format of eigenvalues in error messages (6 significant digits).
std::string FormatComplex(std::complex<double> z);

}  // namespace gaintune::linalg
