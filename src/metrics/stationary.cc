#include "gaintune/metrics/stationary.h"
#include "gaintune/core/dense.h"
#include "gaintune/core/linalg.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>

#include "gaintune/metrics/iso2631.h"

namespace gaintune::metrics {
namespace {

// Q is symmetric when |Q - Q'|_max <= this * |Q|_max (rounding of a product like e e' W).
constexpr double kSymmetryTolerance = 1e-10;

void CheckFinite(const char* where, const char* name, const Eigen::MatrixXd& M) {
  if (!M.allFinite()) {
    std::ostringstream os;
    os << where << ": " << name << " has a non-finite entry; all entries must be finite";
    throw std::invalid_argument(os.str());
  }
}

void CheckSize(const char* where, const char* name, Eigen::Index rows, Eigen::Index cols,
               Eigen::Index want_rows, Eigen::Index want_cols) {
  if (rows != want_rows || cols != want_cols) {
    std::ostringstream os;
    os << where << ": " << name << " is " << rows << " x " << cols << ", must be " << want_rows
       << " x " << want_cols;
    throw std::invalid_argument(os.str());
  }
}

// Throws unless every eigenvalue of A has Re < 0.
void CheckHurwitz(const char* where, const Eigen::VectorXcd& eigenvalues) {
  for (Eigen::Index i = 0; i < eigenvalues.size(); ++i) {
    if (!(eigenvalues[i].real() < 0.0)) {
      std::ostringstream os;
      os.precision(17);
      os << where << ": A has the eigenvalue " << eigenvalues[i].real()
         << (eigenvalues[i].imag() < 0 ? " - " : " + ") << std::abs(eigenvalues[i].imag())
         << "i with real part >= 0; A must be Hurwitz (all Re < 0)";
      throw std::invalid_argument(os.str());
    }
  }
}

double RelativeResidual(const Eigen::MatrixXd& A, const Eigen::MatrixXd& P,
                        const Eigen::MatrixXd& Q) {
  const double residual = (A * P + P * A.transpose() + Q).norm();
  const double scale = 2.0 * A.norm() * P.norm() + Q.norm();
  return scale > 0.0 ? residual / scale : 0.0;
}

// The Lyapunov solve, also returning its relative residual.
Eigen::MatrixXd Lyapunov(const char* where, const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q,
                         double* relative_residual) {
  const Eigen::Index n = A.rows();
  CheckSize(where, "A", A.rows(), A.cols(), n, n);
  CheckSize(where, "Q", Q.rows(), Q.cols(), n, n);
  CheckFinite(where, "A", A);
  CheckFinite(where, "Q", Q);
  const double asymmetry = (Q - Q.transpose()).cwiseAbs().maxCoeff();
  if (n > 0 && asymmetry > kSymmetryTolerance * Q.cwiseAbs().maxCoeff()) {
    std::ostringstream os;
    os << where << ": Q has max |Q - Q'| = " << asymmetry << ", must be symmetric";
    throw std::invalid_argument(os.str());
  }
  if (n == 0) {
    *relative_residual = 0.0;
    return Eigen::MatrixXd(0, 0);
  }

  // Balance: A = D Ab D^-1, then Ab Pb + Pb Ab' + D^-1 Q D^-1 = 0 with P = D Pb D. The one
  // balancing and the one Lyapunov kernel of core/linalg.h (its convention A' X + X A + Q = 0,
  // here with Ab' for A).
  const Eigen::VectorXd D = linalg::BalancingScaling(A, Eigen::MatrixXd(), Eigen::MatrixXd());
  const Eigen::MatrixXd Ab = D.cwiseInverse().asDiagonal() * A * D.asDiagonal();
  const Eigen::MatrixXd Qsym = 0.5 * (Q + Q.transpose());
  const Eigen::MatrixXd Qb = D.cwiseInverse().asDiagonal() * Qsym * D.cwiseInverse().asDiagonal();

  // A singular pivot (lambda + conj(mu) = 0) needs an eigenvalue with Re >= 0: the Hurwitz check
  // names it, from the Schur form of the solve or, when the solve stopped, from A's eigenvalues.
  Eigen::VectorXcd lambda;
  Eigen::MatrixXd Pb;
  try {
    Pb = linalg::SolveContinuousLyapunov(Ab.transpose(), Qb, &lambda);
  } catch (const std::runtime_error&) {
    CheckHurwitz(where, Eigenvalues(Ab));
    throw;
  }
  CheckHurwitz(where, lambda);
  const Eigen::MatrixXd P = D.asDiagonal() * Pb * D.asDiagonal();

  *relative_residual = RelativeResidual(A, P, Qsym);
  if (!(*relative_residual <= kLyapunovResidualTolerance)) {
    std::ostringstream os;
    os << where << ": relative residual " << *relative_residual << " exceeds "
       << kLyapunovResidualTolerance << " (A P + P A' + Q = 0 is ill-conditioned)";
    throw std::runtime_error(os.str());
  }
  return P;
}

// The loop with the Wk filter driven by row c of its output: [xi; x_f]' = [A 0; B_f c A_f] [..],
// read by ca = [0 C_f]; *bf = B_f (the filter's input column, for a white part of the row).
void AppendWk(const Eigen::MatrixXd& A, const Eigen::RowVectorXd& c, Eigen::MatrixXd* Aa, Eigen::RowVectorXd* ca,
              Eigen::VectorXd* bf) {
  const LinearFilter wk = WkFilter();
  const Eigen::Index n = A.rows(), nf = wk.num_states();
  *Aa = Eigen::MatrixXd::Zero(n + nf, n + nf);
  Aa->topLeftCorner(n, n) = A;
  Aa->bottomLeftCorner(nf, n) = wk.B * c;
  Aa->bottomRightCorner(nf, nf) = wk.A;
  *ca = Eigen::RowVectorXd::Zero(n + nf);
  ca->tail(nf) = wk.C.row(0);
  *bf = wk.B.col(0);
}

// output_bounded and output_rms from the covariance: unbounded outputs (unbounded(i)) are NaN.
template <class Unbounded>
void FillOutputRms(const Eigen::MatrixXd& C, Unbounded unbounded, StationaryResult* result) {
  const Eigen::Index q = C.rows();
  result->output_bounded.assign(static_cast<std::size_t>(q), true);
  result->output_rms.resize(q);
  for (Eigen::Index i = 0; i < q; ++i) {
    if (unbounded(i)) {
      result->output_bounded[static_cast<std::size_t>(i)] = false;
      result->output_rms[i] = std::numeric_limits<double>::quiet_NaN();
    } else {
      const double variance = C.row(i) * result->covariance * C.row(i).transpose();
      result->output_rms[i] = std::sqrt(std::max(variance, 0.0));
    }
  }
}

}  // namespace

Eigen::MatrixXd SolveContinuousLyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Q) {
  double residual = 0.0;
  return Lyapunov("SolveContinuousLyapunov", A, Q, &residual);
}

StationaryResult StationaryRoadResponse(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                        const Eigen::VectorXd& b_rate, const Eigen::MatrixXd& C,
                                        const Eigen::VectorXd& d, const Eigen::VectorXd& d_rate,
                                        double W, int acceleration_row) {
  const char* where = "StationaryRoadResponse";
  const Eigen::Index n = A.rows(), q = C.rows();
  CheckSize(where, "A", A.rows(), A.cols(), n, n);
  if (n == 0) throw std::invalid_argument(std::string(where) + ": A is empty, must be n x n, n >= 1");
  CheckSize(where, "b", b.rows(), 1, n, 1);
  CheckSize(where, "b_rate", b_rate.rows(), 1, n, 1);
  CheckSize(where, "C", C.rows(), C.cols(), q, n);
  CheckSize(where, "d", d.rows(), 1, q, 1);
  CheckSize(where, "d_rate", d_rate.rows(), 1, q, 1);
  CheckFinite(where, "A", A);
  CheckFinite(where, "b", b);
  CheckFinite(where, "b_rate", b_rate);
  CheckFinite(where, "C", C);
  CheckFinite(where, "d", d);
  CheckFinite(where, "d_rate", d_rate);
  if (!std::isfinite(W) || W < 0.0) {
    std::ostringstream os;
    os << where << ": W = " << W << " must be finite and >= 0";
    throw std::invalid_argument(os.str());
  }
  if (acceleration_row < -1 || acceleration_row >= q) {
    std::ostringstream os;
    os << where << ": acceleration_row = " << acceleration_row << " must be -1 or in [0, " << q
       << ")";
    throw std::invalid_argument(os.str());
  }
  // Hurwitz first: s = -A^-1 b needs A invertible, and the message should name the real cause.
  CheckHurwitz(where, Eigenvalues(A));

  StationaryResult result;
  // s = -A^-1 b with one step of iterative refinement (A may be badly scaled in SI units).
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(A);
  Eigen::VectorXd s = lu.solve(-b);
  s += lu.solve(-b - A * s);
  result.static_gain = s;
  result.dc_gain = C * s + d;

  const Eigen::VectorXd noise_input = b_rate - s;  // xi^' = A xi^ + (b_rate - s) r'
  const Eigen::MatrixXd Q = W * noise_input * noise_input.transpose();
  result.covariance = Lyapunov(where, A, Q, &result.relative_residual);

  FillOutputRms(C, [&](Eigen::Index i) {
    const double scale = C.row(i).norm() * s.norm() + std::abs(d[i]);
    const bool follows_road = std::abs(result.dc_gain[i]) > kDcGainRelativeTolerance * scale;
    return follows_road || d_rate[i] != 0.0;  // or white
  }, &result);

  if (acceleration_row >= 0) {
    const Eigen::Index r = acceleration_row;
    const double scale = C.row(r).norm() * s.norm() + std::abs(d[r]);
    if (std::abs(result.dc_gain[r]) > kDcGainRelativeTolerance * scale) {
      std::ostringstream os;
      os << where << ": acceleration_row = " << acceleration_row << " has DC gain g = "
         << result.dc_gain[r] << " from road height, must be 0 (an acceleration does not follow"
         << " the road)";
      throw std::invalid_argument(os.str());
    }
    // [xi^; x_f]' = [A 0; B_f C_r A_f] [xi^; x_f] + [b_rate - s; B_f d_rate_r] r'
    Eigen::MatrixXd Aa;
    Eigen::RowVectorXd ca;
    Eigen::VectorXd bf;
    AppendWk(A, C.row(r), &Aa, &ca, &bf);
    Eigen::VectorXd ba(Aa.rows());
    ba << noise_input, bf * d_rate[r];
    double residual = 0.0;
    const Eigen::MatrixXd Pa = Lyapunov(where, Aa, W * ba * ba.transpose(), &residual);
    result.relative_residual = std::max(result.relative_residual, residual);
    const double variance = ca * Pa * ca.transpose();
    result.weighted_rms = std::sqrt(std::max(variance, 0.0));
  }
  return result;
}

StationaryResult StationaryDelayedRoadResponse(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                               const Eigen::VectorXd& b2, const Eigen::MatrixXd& C,
                                               const Eigen::VectorXd& d, const Eigen::VectorXd& d2,
                                               const Eigen::VectorXd& d_rate, const Eigen::VectorXd& d2_rate,
                                               double tau, double W, int acceleration_row) {
  const char* where = "StationaryDelayedRoadResponse";
  const Eigen::Index n = A.rows(), q = C.rows();
  CheckSize(where, "A", A.rows(), A.cols(), n, n);
  if (n == 0) throw std::invalid_argument(std::string(where) + ": A is empty, must be n x n, n >= 1");
  CheckSize(where, "b", b.rows(), 1, n, 1);
  CheckSize(where, "b2", b2.rows(), 1, n, 1);
  CheckSize(where, "C", C.rows(), C.cols(), q, n);
  for (const auto& [name, v] : {std::pair<const char*, const Eigen::VectorXd*>{"d", &d}, {"d2", &d2},
                                {"d_rate", &d_rate}, {"d2_rate", &d2_rate}})
    CheckSize(where, name, v->rows(), 1, q, 1);
  CheckFinite(where, "A", A);
  CheckFinite(where, "b", b);
  CheckFinite(where, "b2", b2);
  CheckFinite(where, "C", C);
  CheckFinite(where, "d", d);
  CheckFinite(where, "d2", d2);
  CheckFinite(where, "d_rate", d_rate);
  CheckFinite(where, "d2_rate", d2_rate);
  if (!std::isfinite(W) || W < 0.0 || !std::isfinite(tau) || tau < 0.0) {
    std::ostringstream os;
    os << where << ": W = " << W << " and tau = " << tau << " must be finite and >= 0";
    throw std::invalid_argument(os.str());
  }
  if (acceleration_row < -1 || acceleration_row >= q) {
    std::ostringstream os;
    os << where << ": acceleration_row = " << acceleration_row << " must be -1 or in [0, " << q << ")";
    throw std::invalid_argument(os.str());
  }
  CheckHurwitz(where, Eigenvalues(A));

  StationaryResult result;
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(A);
  auto static_gain = [&](const Eigen::VectorXd& v) {
    Eigen::VectorXd s = lu.solve(-v);
    s += lu.solve(-v - A * s);
    return s;
  };
  const Eigen::VectorXd s1 = static_gain(b), s2 = static_gain(b2);
  result.static_gain = s1 + s2;
  const Eigen::VectorXd g1 = C * s1 + d, g2 = C * s2 + d2;
  result.dc_gain = g1 + g2;

  // cov of X(t) + X2(t - tau) for x' = Aa x + n w (X) and + n2 w (X2), one white w.
  auto delayed_sum_covariance = [&](const Eigen::MatrixXd& Aa, const Eigen::VectorXd& n1, const Eigen::VectorXd& n2) {
    const Eigen::Index m = Aa.rows();
    Eigen::MatrixXd AJ = Eigen::MatrixXd::Zero(2 * m, 2 * m);
    AJ.topLeftCorner(m, m) = Aa;
    AJ.bottomRightCorner(m, m) = Aa;
    Eigen::VectorXd nJ(2 * m);
    nJ << n1, n2;
    double residual = 0.0;
    const Eigen::MatrixXd PJ = Lyapunov(where, AJ, W * nJ * nJ.transpose(), &residual);
    result.relative_residual = std::max(result.relative_residual, residual);
    Eigen::MatrixXd E;
    BalancedMatrixExponential(Aa * tau, E);
    const Eigen::MatrixXd cross = E * PJ.topRightCorner(m, m);
    return Eigen::MatrixXd(PJ.topLeftCorner(m, m) + PJ.bottomRightCorner(m, m) + cross + cross.transpose());
  };
  result.covariance = delayed_sum_covariance(A, -s1, -s2);

  auto scale_of = [&](Eigen::Index i) {
    return C.row(i).norm() * (s1.norm() + s2.norm()) + std::abs(d[i]) + std::abs(d2[i]);
  };
  auto follows = [&](Eigen::Index i) {
    const double scale = scale_of(i);
    return std::abs(g1[i]) > kDcGainRelativeTolerance * scale || std::abs(g2[i]) > kDcGainRelativeTolerance * scale;
  };
  // An output that follows only the heights' difference (g2 = -g1: pitch) is stationary:
  //   Y = C xi^ + g1 (r(t) - r(t - tau)),  r(t) - r(t - tau) = int_{t - tau}^t w,
  // and E[xi^(t) w(sigma)] = -W e^(A (t - sigma)) s1 on (t - tau, t) (X2(t - tau) has not seen
  // it yet), so var(Y) = C P C' + W tau g1^2 - 2 W g1 C J s1 with J = int_0^tau e^(A theta).
  auto follows_difference = [&](Eigen::Index i) {
    return follows(i) && std::abs(g1[i] + g2[i]) <= kDcGainRelativeTolerance * scale_of(i) && d_rate[i] == 0.0 &&
           d2_rate[i] == 0.0;
  };
  FillOutputRms(C, [&](Eigen::Index i) { return follows(i) || d_rate[i] != 0.0 || d2_rate[i] != 0.0; }, &result);
  std::optional<Eigen::VectorXd> Js1;  // J s1, from the exponential of [A s1; 0 0] tau
  for (Eigen::Index i = 0; i < C.rows(); ++i) {
    if (!follows_difference(i)) continue;
    if (!Js1) {
      const Eigen::Index n = A.rows();
      Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + 1, n + 1), E;
      M.topLeftCorner(n, n) = A * tau;
      M.topRightCorner(n, 1) = s1 * tau;
      BalancedMatrixExponential(M, E);
      Js1 = E.topRightCorner(n, 1);
    }
    const double variance = C.row(i) * result.covariance * C.row(i).transpose() + W * tau * g1[i] * g1[i] -
                            2 * W * g1[i] * C.row(i).dot(*Js1);
    result.output_bounded[static_cast<std::size_t>(i)] = true;
    result.output_rms[i] = std::sqrt(std::max(variance, 0.0));
  }
  if (acceleration_row >= 0) {
    const Eigen::Index r = acceleration_row;
    if (follows(r)) {
      std::ostringstream os;
      os << where << ": acceleration_row = " << acceleration_row << " has DC gains " << g1[r] << " and " << g2[r]
         << " from the road heights, must be 0 (an acceleration does not follow the road)";
      throw std::invalid_argument(os.str());
    }
    Eigen::MatrixXd Aa;
    Eigen::RowVectorXd ca;
    Eigen::VectorXd bf;
    AppendWk(A, C.row(r), &Aa, &ca, &bf);
    Eigen::VectorXd a1(Aa.rows()), a2(Aa.rows());
    a1 << -s1, bf * d_rate[r];
    a2 << -s2, bf * d2_rate[r];
    const double variance = ca * delayed_sum_covariance(Aa, a1, a2) * ca.transpose();
    result.weighted_rms = std::sqrt(std::max(variance, 0.0));
  }
  return result;
}

StationaryResult StationaryRoadResponse(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                        const Eigen::MatrixXd& C, const Eigen::VectorXd& d,
                                        double W, int acceleration_row) {
  return StationaryRoadResponse(A, b, Eigen::VectorXd::Zero(b.size()), C, d,
                                Eigen::VectorXd::Zero(d.size()), W, acceleration_row);
}

}  // namespace gaintune::metrics
