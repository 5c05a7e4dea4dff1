// Linear-quadratic regulator designs: continuous (lqr / lqi), discrete (dlqr), ZOH
// discretisation of plant and weights (c2d, lqrd) and Bryson's rule.
//
// Continuous:  minimise  J = int_0^inf z'Q z + u'R u + 2 z'N u dt  for  z' = A z + B u,  u = -K z.
//   K = R^-1 (B'X + N'), X the stabilising solution of the CARE
//   A'X + XA - (XB + N) R^-1 (B'X + N') + Q = 0.
// Discrete:    minimise  J = sum_k z'Q z + u'R u + 2 z'N u  for  z+ = A z + B u,  u = -K z.
//   K = (R + B'XB)^-1 (B'XA + N'), X the stabilising solution of the DARE
//   A'XA - X - (A'XB + N)(R + B'XB)^-1 (B'XA + N') + Q = 0   (MATLAB dlqr convention).
// Dimensions: A n x n, B n x m, Q n x n, R m x m, N n x m (or empty 0 x 0 meaning 0).
//
// Method: diagonal symplectic balancing (powers of two), then the stable invariant subspace of
// the Hamiltonian matrix (continuous) or of the Cayley transform of the symplectic pencil
// (discrete) from an ordered complex Schur form, then Newton-Kleinman (continuous) / Hewer
// (discrete) refinement steps with the Riccati residual evaluated in extended precision
// (long double) until the residual stops decreasing.
//
// Throws std::invalid_argument for bad input (sizes, non-finite entries, R not positive
// definite, [Q N; N' R] not positive semidefinite, (A, B) not stabilisable, (Q, A) not
// detectable), naming the function, the matrix or mode and the rule; std::runtime_error when
// the problem is numerically singular (Hamiltonian eigenvalues on the imaginary axis, symplectic
// eigenvalues on the unit circle).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Dense>

namespace gaintune::design {

struct LqrOptions {
  // Scale the state by powers of two to balance the Hamiltonian before solving (exact, and the
  // only defence against SI-unit plants whose entries span many decades).
  bool balance = true;
  // Upper bound on Newton-Kleinman / Hewer refinement steps; refinement also stops as soon as
  // the extended-precision residual stops decreasing. 0 disables refinement. Range >= 0.
  int max_refinement_steps = 20;
  // Detectability PBH test: a singular value of [A' - lambda I, C'] (C' columns scaled to ||A||)
  // counts towards the rank when above rank_tolerance times the largest one. Range (0, 1).
  // Stabilisability has no option: it is linalg::CheckStabilisability, the rule the problem
  // loader uses, so that the two cannot disagree (its inconclusive verdict is a warning).
  double rank_tolerance = 1e-10;
  // A mode counts as not asymptotically stable (needs to be observable) when
  // Re(lambda) >= -stability_tolerance * max(1, ||A||) (continuous) or
  // |lambda| >= 1 - stability_tolerance (discrete), computed on the balanced matrices. (0, 1).
  double stability_tolerance = 1e-9;
  // Positive semidefiniteness of [Q N; N' R]: smallest eigenvalue >= -psd_tolerance * largest
  // |eigenvalue|. An indefinite weight is not refused: it is solved when a stabilising solution
  // exists (no Hamiltonian eigenvalue on the imaginary axis, no pencil eigenvalue on the unit
  // circle, a stable loop), with a warning, and refused with the reason when none exists (as
  // SciPy's solve_continuous_are / solve_discrete_are and Octave's care / dare accept it).
  // Also the symmetry tolerance for Q and R (relative, Frobenius). Range [0, 1).
  double psd_tolerance = 1e-12;
  // Require every mode of A - B R^-1 N' with Re >= 0 (|.| >= 1 discrete) to be observable from
  // Q - N R^-1 N' (detectability). When false only modes on the stability boundary are
  // rejected: unstable unobservable modes are then mirrored (minimum-energy stabilisation).
  bool require_detectable = true;
  // Hamiltonian (Cayley-transformed) eigenvalues with |Re| below this times their scale are
  // treated as lying on the imaginary axis: no stabilising solution exists. Range (0, 1).
  double boundary_tolerance = 1e-12;

  // Throws std::invalid_argument naming the field, its value and the rule.
  void Validate() const;
};

struct LqrResult {
  Eigen::MatrixXd K;                    // m x n gain, u = -K z
  Eigen::MatrixXd X;                    // n x n stabilising Riccati solution (symmetric)
  Eigen::VectorXcd closed_loop_poles;   // n eigenvalues of A - B K
  // Continuous: ||A'X + XA - (XB+N)R^-1(B'X+N') + Q||_F /
  //             (||Q||_F + 2 ||A'X||_F + ||(XB+N)R^-1(B'X+N')||_F).
  // Discrete:   ||A'XA - X - (A'XB+N)(R+B'XB)^-1(B'XA+N') + Q||_F /
  //             (||Q||_F + ||X||_F + ||A'XA||_F + ||(A'XB+N)(R+B'XB)^-1(B'XA+N')||_F).
  // Evaluated in long double on the returned (double) X, original coordinates.
  double relative_residual = 0.0;
  // ||L^-1||_1 of the closed-loop Lyapunov operator L(Y) = Acl'Y + Y Acl (continuous) or
  // Stein operator L(Y) = Acl'Y Acl - Y (discrete), i.e. 1/sep, on the balanced problem,
  // estimated with the Hager-Higham 1-norm estimator.
  double lyapunov_inverse_norm = 0.0;
  // First-order relative condition estimate of X on the balanced problem (what limits this
  // solver's accuracy):
  //   continuous: ||L^-1||_1 (||Q||_1 + 2 ||A||_1 ||X||_1 + ||G||_1 ||X||_1^2) / ||X||_1,
  //               G = B R^-1 B';
  //   discrete:   ||L^-1||_1 (||Q||_1 + ||A'XA||_1 + ||K'(R + B'XB)K||_1) / ||X||_1.
  // Relative errors in K and X of about condition_estimate * 1e-16 are to be expected.
  double condition_estimate = 0.0;
  int refinement_steps = 0;  // accepted Newton-Kleinman / Hewer steps
  // Non-fatal diagnostics, e.g. a numerically inconclusive stabilisability test
  // (linalg::CheckStabilisability): the design is computed, the caller should pass them on.
  std::vector<std::string> warnings;
  std::string method;        // e.g. "balanced Hamiltonian ordered Schur + 2 Newton-Kleinman steps"
};

// Continuous-time LQR (MATLAB lqr(A, B, Q, R, N); lqi is this on the plant augmented with the
// integral states). N may be empty (0 x 0).
LqrResult ContinuousLqr(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                        const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                        const Eigen::MatrixXd& N, const LqrOptions& options = {});

// Discrete-time LQR on z+ = Ad z + Bd u (MATLAB dlqr(Ad, Bd, Q, R, N)). N may be empty.
LqrResult DiscreteLqr(const Eigen::MatrixXd& Ad, const Eigen::MatrixXd& Bd,
                      const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                      const Eigen::MatrixXd& N, const LqrOptions& options = {});

// Zero-order-hold discretisation (MATLAB c2d(..., 'zoh')):  Ad = e^{A Ts},
// Bd = int_0^Ts e^{A s} ds B, both from one matrix exponential of [A B; 0 0] Ts.
struct Discretization {
  Eigen::MatrixXd Ad;          // n x n
  Eigen::MatrixXd Bd;          // n x m
  double sample_time_s = 0.0;  // Ts
};
// Throws std::invalid_argument for bad sizes, non-finite entries or Ts <= 0 (not finite).
Discretization ZohDiscretize(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                             double sample_time_s);

// Discrete weights equivalent to the continuous cost over one sample with a ZOH input
// (MATLAB lqrd): with F = [A B; 0 0] and W = [Q N; N' R],
//   [Qd Nd; Nd' Rd] = int_0^Ts e^{F't} W e^{Ft} dt, computed as Van Loan's exponential of size
//   2(n+m) over Ts / 2^s (||F Ts / 2^s||_1 <= 1/2) and s doublings G(2h) = G(h) + Phi(h)' G(h) Phi(h):
//   sums of PSD terms, no cancellation however long Ts (a single Van Loan exponential over
//   Ts = 20 s cancelled to an indefinite result). Symmetrised.
// The discrete design is then DiscreteLqr(Ad, Bd, Qd, Rd, Nd).
struct DiscreteWeights {
  Eigen::MatrixXd Ad, Bd;      // the ZOH plant, n x n and n x m
  Eigen::MatrixXd Qd, Rd, Nd;  // n x n, m x m, n x m
  double sample_time_s = 0.0;
};
// N may be empty. Throws std::invalid_argument like ZohDiscretize, for weight sizes, and when the
// weights overflow the double range (an unstable plant over a long sample), naming its growth.
DiscreteWeights LqrdWeights(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B,
                            const Eigen::MatrixXd& Q, const Eigen::MatrixXd& R,
                            const Eigen::MatrixXd& N, double sample_time_s);

// Bryson's rule: Q = diag(1 / max_state_i^2), R = diag(1 / max_input_j^2), in the units of the
// states and inputs. A max_state entry of +inf means "not penalised" (weight 0). Throws
// std::invalid_argument for entries that are <= 0, NaN, or (for inputs) infinite.
struct LqrWeights {
  Eigen::MatrixXd Q;  // n x n diagonal
  Eigen::MatrixXd R;  // m x m diagonal
};
LqrWeights BrysonWeights(const Eigen::VectorXd& max_state, const Eigen::VectorXd& max_input);

}  // namespace gaintune::design
