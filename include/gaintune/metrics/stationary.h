// Stationary RMS of a stable linear closed loop driven by an ISO 8608 random road, without
// simulation: continuous Lyapunov equation (REFERENCE.md section 4).
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Dense>

namespace gaintune::metrics {

// Solves A P + P A' + Q = 0 for P (n x n, symmetric) by Bartels-Stewart: diagonal balancing of A
// (powers of 2, Parlett-Reinsch), complex Schur form A = U T U^H, column-by-column triangular
// solves of T X + X T^H = -U^H Q U, back-transformation. A: n x n, Q: n x n symmetric.
// Throws std::invalid_argument when the sizes disagree, an entry is not finite, Q is not
// symmetric (|Q - Q'| > 1e-10 |Q| in the max norm) or A is not Hurwitz (an eigenvalue with
// Re >= 0; the message names it). Throws std::runtime_error when the relative residual
// ||A P + P A' + Q||_F / (2 ||A||_F ||P||_F + ||Q||_F) exceeds kLyapunovResidualTolerance.
Eigen::MatrixXd SolveContinuousLyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q);

// Relative residual accepted by SolveContinuousLyapunov: a backward-stable solve gives ~n eps;
// 1e-8 still leaves 8 correct digits in every variance of a well-posed problem.
inline constexpr double kLyapunovResidualTolerance = 1e-8;
// An output whose DC gain from r satisfies |g_i| <= this * (|C_i| |s| + |d_i|) is taken as not
// following the road (g_i = 0 up to the rounding of s = -A^-1 b; cond(A) up to ~1e7 in SI units).
inline constexpr double kDcGainRelativeTolerance = 1e-8;

struct StationaryResult {
  // s = -A^-1 b: the state offset per metre of constant road height [state unit / m], n.
  Eigen::VectorXd static_gain;
  // g = C s + d: DC gain from road height to each output [output unit / m], q.
  Eigen::VectorXd dc_gain;
  // output_bounded[i] is false when output i follows the road (g_i != 0: body displacement,
  // whose variance grows without bound for a random-walk road) or carries r' directly
  // (d_rate_i != 0: a white component, infinite variance). output_rms[i] is then quiet NaN.
  std::vector<bool> output_bounded;
  // sqrt(C_i P C_i') for bounded outputs [output unit], q.
  Eigen::VectorXd output_rms;
  // Wk-weighted RMS a_w [m/s^2] of output acceleration_row (ISO 2631-1 Wk, 8 states appended);
  // empty when acceleration_row = -1.
  std::optional<double> weighted_rms;
  // P of the transformed state xi^ = xi - s r (n x n).
  Eigen::MatrixXd covariance;
  // Largest relative Lyapunov residual of the solves made (see SolveContinuousLyapunov).
  double relative_residual = 0;
};

// Closed loop  xi' = A xi + b r + b_rate r',  Y = C xi + d r + d_rate r',
// A n x n Hurwitz, b and b_rate n, C q x n, d and d_rate q, driven by a road height r whose
// velocity r' is white with two-sided intensity W [m^2/s] (E[r'(t) r'(t+s)] = W delta(s); for
// ISO 8608, W = road::RoadVelocityWhiteIntensity). b_rate / d_rate carry a tyre damper.
//
// Because r is a random walk, the state is split as xi = xi^ + s r, s = -A^-1 b, giving
//   xi^' = A xi^ + (b_rate - s) r',   Y = C xi^ + g r + d_rate r',   g = C s + d,
// with xi^ stationary: A P + P A' + W (b_rate - s)(b_rate - s)' = 0, var(Y_i) = C_i P C_i'.
// If acceleration_row >= 0 that output (which must not follow the road: g_row = 0) drives the
// Wk filter, u_f = C_row xi^ + d_row_rate r', and a_w^2 = C_f P_aug C_f' of the 8 + n state
// augmented system (Wk is strictly proper, so a white d_rate part still has finite a_w).
// Throws std::invalid_argument for mismatched sizes, non-finite entries, W < 0, a row out of
// [-1, q), g_row != 0, or A not Hurwitz; std::runtime_error as SolveContinuousLyapunov.
StationaryResult StationaryRoadResponse(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                        const Eigen::VectorXd& b_rate, const Eigen::MatrixXd& C,
                                        const Eigen::VectorXd& d, const Eigen::VectorXd& d_rate,
                                        double W, int acceleration_row = -1);

// Two roads, the second the first delayed by tau >= 0 (a half car's rear tyre on the front's
// track): xi' = A xi + b r(t) + b2 r(t - tau),  Y = C xi + d r + d2 r(t - tau) + d_rate r' +
// d2_rate r'(t - tau), r' white as above. With s = -A^-1 b, s2 = -A^-1 b2 and xi^ = xi - s r -
// s2 r(t - tau), xi^(t) = X(t) + X2(t - tau), where X and X2 answer the same white noise through
// -s and -s2. Their joint covariance [P P12; P12' P2] solves one Lyapunov equation of the doubled
// system, and E[X(t) X2(t - tau)'] = e^(A tau) P12, so
//   cov(xi^) = P + P2 + e^(A tau) P12 + (e^(A tau) P12)'.
// The Wk-weighted row likewise on the loop with the filter appended. An output is bounded when it
// follows neither road's height (g = C s + d = 0 and g2 = C s2 + d2 = 0) and has no white part,
// or when it follows only their difference (g2 = -g1 != 0: pitch), which is stationary:
// Y = C xi^ + g1 (r(t) - r(t - tau)), var(Y) = C cov(xi^) C' + W tau g1^2 - 2 W g1 C J s with
// J = int_0^tau e^(A theta) d theta (xi^(t) has seen the road velocity of (t - tau, t) through
// -s only). With tau = 0 this is StationaryRoadResponse with b + b2, d + d2, d_rate + d2_rate.
StationaryResult StationaryDelayedRoadResponse(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                               const Eigen::VectorXd& b2, const Eigen::MatrixXd& C,
                                               const Eigen::VectorXd& d, const Eigen::VectorXd& d2,
                                               const Eigen::VectorXd& d_rate, const Eigen::VectorXd& d2_rate,
                                               double tau, double W, int acceleration_row = -1);

// The same with b_rate = 0 and d_rate = 0 (no tyre damper).
StationaryResult StationaryRoadResponse(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                        const Eigen::MatrixXd& C, const Eigen::VectorXd& d,
                                        double W, int acceleration_row = -1);

}  // namespace gaintune::metrics
