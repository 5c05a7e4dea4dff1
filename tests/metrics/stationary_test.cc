// Lyapunov solver and stationary road RMS. Ground truth: closed-form Lyapunov solutions, a
// Kronecker-product solve, the REFERENCE.md section 4 quarter-car test vector and closed forms,
// SciPy (tests/data/comfort_reference.py), and a time simulation on a generated ISO 8608 road.
#include "gaintune/metrics/stationary.h"
#include "gaintune/core/dense.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unsupported/Eigen/KroneckerProduct>

#include "gaintune/metrics/iso2631.h"
#include "gaintune/road/iso8608.h"

namespace gaintune::metrics {
namespace {

using ::testing::HasSubstr;

// REFERENCE.md prints the test vector to 4-5 digits; the brief asks for 0.5 %.
constexpr double kReferenceTolerance = 0.005;
// Closed forms vs a backward-stable Lyapunov solve of a 4-state system.
constexpr double kClosedFormTolerance = 1e-9;

std::string Message(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "no throw";
}

TEST(StationaryLyapunov, ScalarAndOscillatorClosedForms) {
  Eigen::MatrixXd a(1, 1), q(1, 1);
  a << -2.0;
  q << 4.0;
  EXPECT_NEAR(SolveContinuousLyapunov(a, q)(0, 0), 1.0, 1e-15);  // -4 p + 4 = 0

  // x'' + 2 zeta w x' + w^2 x = noise of intensity q0: var x = q0 / (4 zeta w^3),
  // var x' = q0 / (4 zeta w), cov = 0.
  const double w = 7.0, zeta = 0.3, q0 = 2.5;
  Eigen::MatrixXd A(2, 2), Q = Eigen::MatrixXd::Zero(2, 2);
  A << 0, 1, -w * w, -2 * zeta * w;
  Q(1, 1) = q0;
  const Eigen::MatrixXd P = SolveContinuousLyapunov(A, Q);
  EXPECT_NEAR(P(0, 0), q0 / (4 * zeta * w * w * w), 1e-14);
  EXPECT_NEAR(P(1, 1), q0 / (4 * zeta * w), 1e-14);
  EXPECT_NEAR(P(0, 1), 0.0, 1e-15);
  EXPECT_EQ(P(0, 1), P(1, 0));
}

TEST(StationaryLyapunov, MatchesKroneckerSolveAndScalesByBalancing) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;  // only the test data; any library's values do
  const int n = 12;
  Eigen::MatrixXd A0(n, n), G(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) A0(i, j) = normal(rng);
    for (int j = 0; j < 3; ++j) G(i, j) = normal(rng);
  }
  const double shift = Eigenvalues(A0).real().maxCoeff() + 0.5;
  A0 -= shift * Eigen::MatrixXd::Identity(n, n);  // Hurwitz with margin 0.5
  const Eigen::MatrixXd Q0 = G * G.transpose();
  const Eigen::MatrixXd P0 = SolveContinuousLyapunov(A0, Q0);

  // (I kron A + A kron I) vec(P) = -vec(Q)
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd K = Eigen::kroneckerProduct(I, A0) + Eigen::kroneckerProduct(A0, I);
  const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(Q0.data(), n * n);
  const Eigen::VectorXd p = K.partialPivLu().solve(-q);
  const Eigen::MatrixXd Pk = Eigen::Map<const Eigen::MatrixXd>(p.data(), n, n);
  EXPECT_LT((P0 - Pk).norm(), 1e-11 * Pk.norm());
  EXPECT_LT((A0 * P0 + P0 * A0.transpose() + Q0).norm(), 1e-13 * Q0.norm());

  // A = S A0 S^-1 with S spanning 12 decades (SI states: metres next to newtons): the exact
  // solution is S P0 S; the relative error per entry stays small thanks to the balancing.
  Eigen::VectorXd s(n);
  for (int i = 0; i < n; ++i) s[i] = std::pow(10.0, (i % 5) * 3.0 - 6.0);
  const Eigen::MatrixXd A = s.asDiagonal() * A0 * s.cwiseInverse().asDiagonal();
  const Eigen::MatrixXd Q = s.asDiagonal() * Q0 * s.asDiagonal();
  const Eigen::MatrixXd P = SolveContinuousLyapunov(A, Q);
  const Eigen::MatrixXd want = s.asDiagonal() * P0 * s.asDiagonal();
  for (int i = 0; i < n; ++i) {
    EXPECT_NEAR(P(i, i), want(i, i), 1e-10 * want(i, i)) << i;
  }
}

TEST(StationaryLyapunov, RejectsBadInput) {
  Eigen::MatrixXd A(2, 2), Q = Eigen::MatrixXd::Identity(2, 2);
  A << 0.5, 1, 0, -1;
  EXPECT_THAT(Message([&] { SolveContinuousLyapunov(A, Q); }),
              HasSubstr("SolveContinuousLyapunov: A has the eigenvalue 0.5 + 0i with real part "
                        ">= 0; A must be Hurwitz"));
  A << 0, 1, 0, -1;  // marginal: eigenvalue 0
  EXPECT_THAT(Message([&] { SolveContinuousLyapunov(A, Q); }), HasSubstr("must be Hurwitz"));
  A << -1, 1, 0, -1;
  EXPECT_THAT(Message([&] { SolveContinuousLyapunov(A, Eigen::MatrixXd::Identity(3, 3)); }),
              HasSubstr("SolveContinuousLyapunov: Q is 3 x 3, must be 2 x 2"));
  EXPECT_THAT(Message([&] { SolveContinuousLyapunov(Eigen::MatrixXd::Zero(2, 3), Q); }),
              HasSubstr("SolveContinuousLyapunov: A is 2 x 3, must be 2 x 2"));
  Eigen::MatrixXd asym = Q;
  asym(0, 1) = 0.1;
  EXPECT_THAT(Message([&] { SolveContinuousLyapunov(A, asym); }),
              HasSubstr("SolveContinuousLyapunov: Q has max |Q - Q'| = 0.1, must be symmetric"));
  Eigen::MatrixXd nan = A;
  nan(1, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(Message([&] { SolveContinuousLyapunov(nan, Q); }),
              HasSubstr("SolveContinuousLyapunov: A has a non-finite entry"));
}

// REFERENCE.md section 4 passive quarter car, no tyre damping. States xs, xs', xw, xw'; input r;
// outputs body acceleration, suspension deflection xs - xw, tyre deflection xw - r, dynamic tyre
// load kt (r - xw).
struct QuarterCar {
  double ms = 320, mu = 40, ks = 18000, cs = 1000, kt = 200000;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(4, 4), C = Eigen::MatrixXd::Zero(4, 4);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(4), d = Eigen::VectorXd::Zero(4);
  QuarterCar() {
    A << 0, 1, 0, 0,                                    //
        -ks / ms, -cs / ms, ks / ms, cs / ms,           //
        0, 0, 0, 1,                                     //
        ks / mu, cs / mu, -(ks + kt) / mu, -cs / mu;
    b << 0, 0, 0, kt / mu;
    C.row(0) = A.row(1);
    C.row(1) << 1, 0, -1, 0;
    C.row(2) << 0, 0, 1, 0;
    C.row(3) << 0, 0, -kt, 0;
    d << 0, 0, -1, kt;
  }
};

nlohmann::json LoadReference() {
  std::ifstream in(std::string(GAINTUNE_SOURCE_DIR) + "/tests/data/comfort_reference.json");
  EXPECT_TRUE(in.good()) << "tests/data/comfort_reference.json missing";
  return nlohmann::json::parse(in);
}

TEST(StationaryQuarterCar, ReferenceTestVector) {
  const QuarterCar q;
  const double W = road::RoadVelocityWhiteIntensity(road::RoadClass::C, 20.0);
  const StationaryResult r = StationaryRoadResponse(q.A, q.b, q.C, q.d, W, 0);
  ASSERT_TRUE(r.weighted_rms.has_value());
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(r.output_bounded[i]) << i;
  const auto rel = [](double got, double want, double tol) {
    EXPECT_NEAR(got, want, tol * std::abs(want));
  };
  rel(W, 1.0106e-3, kReferenceTolerance);
  rel(r.output_rms[0], 1.2500, kReferenceTolerance);
  rel(*r.weighted_rms, 1.0054, kReferenceTolerance);
  rel(r.output_rms[1], 13.49e-3, kReferenceTolerance);
  rel(r.output_rms[2], 4.602e-3, kReferenceTolerance);
  rel(r.output_rms[3], 920.5, kReferenceTolerance);
  // Closed forms.
  const double var_acc = W * (q.kt * q.cs * q.cs + q.ks * q.ks * (q.ms + q.mu)) /
                         (2 * q.cs * q.ms * q.ms);
  const double var_defl = W * (q.ms + q.mu) / (2 * q.cs);
  rel(r.output_rms[0] * r.output_rms[0], var_acc, kClosedFormTolerance);
  rel(r.output_rms[1] * r.output_rms[1], var_defl, kClosedFormTolerance);
  // The static shift of a unit road height lifts both masses by 1 m.
  EXPECT_LT((r.static_gain - Eigen::Vector4d(1, 0, 1, 0)).norm(), 1e-14);
  EXPECT_LT(r.relative_residual, 1e-13);
  // SciPy (solve_continuous_lyapunov, tf2ss realisation of Wk).
  const nlohmann::json ref = LoadReference()["quarter_car"];
  for (int i = 0; i < 4; ++i) rel(r.output_rms[i], ref["rms"][i].get<double>(), 1e-9);
  rel(*r.weighted_rms, ref["aw"].get<double>(), 1e-9);
  std::printf("[ quarter car ] W %.6e  acc %.6f  a_w %.6f  defl %.4f mm  tyre %.4f mm  load %.2f N\n",
              W, r.output_rms[0], *r.weighted_rms, 1e3 * r.output_rms[1], 1e3 * r.output_rms[2],
              r.output_rms[3]);
}

TEST(StationaryQuarterCar, BodyDisplacementFollowsTheRoad) {
  const QuarterCar q;
  Eigen::MatrixXd C(2, 4);
  C.row(0) = q.C.row(0);
  C.row(1) << 1, 0, 0, 0;  // xs: DC gain 1 from r
  const Eigen::VectorXd d = Eigen::VectorXd::Zero(2);
  const StationaryResult r = StationaryRoadResponse(q.A, q.b, C, d, 1e-3);
  EXPECT_TRUE(r.output_bounded[0]);
  EXPECT_FALSE(r.output_bounded[1]);
  EXPECT_TRUE(std::isnan(r.output_rms[1]));
  EXPECT_NEAR(r.dc_gain[1], 1.0, 1e-14);
  EXPECT_FALSE(r.weighted_rms.has_value());
  EXPECT_THAT(Message([&] { StationaryRoadResponse(q.A, q.b, C, d, 1e-3, 1); }),
              HasSubstr("StationaryRoadResponse: acceleration_row = 1 has DC gain g = 1 from road "
                        "height, must be 0"));
}

TEST(StationaryQuarterCar, TyreDamperTwoRealisationsAgree) {
  // With a tyre damper ct the road velocity enters: xi' = A xi + b r + b_rate r'. The same plant
  // in the states xs, xs', xw, v = xw' - (ct/mu) r has only an r input (and a d term in the body
  // acceleration). Both must give the same stationary RMS.
  const QuarterCar q;
  const double ct = 300.0, ms = q.ms, mu = q.mu, cs = q.cs, kt = q.kt;
  Eigen::MatrixXd A1 = q.A;
  A1(3, 3) = -(cs + ct) / mu;
  Eigen::VectorXd b1 = q.b, b1_rate = Eigen::VectorXd::Zero(4);
  b1_rate[3] = ct / mu;
  Eigen::MatrixXd C1(4, 4);
  C1.row(0) = A1.row(1);
  C1.row(1) << 1, 0, -1, 0;
  C1.row(2) << 0, 0, 1, 0;
  C1.row(3) = A1.row(3);  // wheel acceleration: d = kt/mu, d_rate = ct/mu (white)
  Eigen::VectorXd d1(4), d1_rate = Eigen::VectorXd::Zero(4);
  d1 << 0, 0, -1, kt / mu;
  d1_rate[3] = ct / mu;

  Eigen::MatrixXd A2 = A1;
  Eigen::VectorXd b2(4);
  b2 << 0, cs * ct / (mu * ms), ct / mu, kt / mu - (cs + ct) * ct / (mu * mu);
  Eigen::MatrixXd C2 = C1.topRows(3);
  C2.row(0) = A2.row(1);
  Eigen::VectorXd d2(3);
  d2 << cs * ct / (mu * ms), 0, -1;

  const double W = road::RoadVelocityWhiteIntensity(road::RoadClass::D, 15.0);
  const StationaryResult r1 = StationaryRoadResponse(A1, b1, b1_rate, C1, d1, d1_rate, W, 0);
  const StationaryResult r2 = StationaryRoadResponse(A2, b2, C2, d2, W, 0);
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(r1.output_bounded[i]);
    EXPECT_NEAR(r1.output_rms[i], r2.output_rms[i], 1e-10 * r2.output_rms[i]) << i;
  }
  EXPECT_NEAR(*r1.weighted_rms, *r2.weighted_rms, 1e-10 * *r2.weighted_rms);
  // Wheel acceleration has a white part ct/mu r': unbounded RMS, but a finite Wk-weighted RMS.
  EXPECT_FALSE(r1.output_bounded[3]);
  EXPECT_TRUE(std::isnan(r1.output_rms[3]));
  const StationaryResult wheel = StationaryRoadResponse(A1, b1, b1_rate, C1, d1, d1_rate, W, 3);
  EXPECT_TRUE(std::isfinite(*wheel.weighted_rms));
  EXPECT_GT(*wheel.weighted_rms, *r1.weighted_rms);
  // The tyre damper changes the result (the r' path is not silently dropped).
  const StationaryResult undamped = StationaryRoadResponse(q.A, q.b, q.C, q.d, W, 0);
  EXPECT_GT(*r1.weighted_rms, 0.0);
  EXPECT_NE(*r1.weighted_rms, *undamped.weighted_rms);
}

// Exact first-order-hold step for x' = F x + g u (see iso2631_test.cc).
struct FirstOrderHold {
  Eigen::MatrixXd Phi;
  Eigen::VectorXd G1, G2;
  FirstOrderHold(const Eigen::MatrixXd& F, const Eigen::VectorXd& g, double dt) {
    const Eigen::Index n = F.rows();
    Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + 2, n + 2);
    M.topLeftCorner(n, n) = F * dt;
    M.block(0, n, n, 1) = g * dt;
    M(n, n + 1) = 1.0;
    const Eigen::MatrixXd E = MatrixExponential(M);
    Phi = E.topLeftCorner(n, n);
    G1 = E.block(0, n, n, 1);
    G2 = E.block(0, n + 1, n, 1);
  }
};

TEST(StationaryQuarterCar, MatchesSimulationOnGeneratedRoad) {
  // Class C at 20 m/s, 0.011-10 cycle/m (0.22-200 Hz), one 100 s period of the profile. The
  // periodic steady state (second pass) has a phase-independent mean square, sum_i |H(f_i)|^2
  // Gd(n_i) dn: the Riemann sum of the Lyapunov integral, short of the band edges.
  road::RoadProfileOptions options;
  options.road_class = road::RoadClass::C;
  options.speed_m_per_s = 20.0;
  options.seed = 3;
  const double dt = 1e-3;
  const int samples = 100000;  // 2^5 5^5: one exact period
  const Eigen::VectorXd z = road::GenerateRoadProfile(options, dt, samples);
  ASSERT_EQ(road::RoadProfileComponents(options, dt, samples).period_samples, samples);

  const QuarterCar q;
  const LinearFilter wk = WkFilter();
  Eigen::MatrixXd F = Eigen::MatrixXd::Zero(12, 12);
  F.topLeftCorner(4, 4) = q.A;
  F.bottomLeftCorner(8, 4) = wk.B * q.C.row(0);
  F.bottomRightCorner(8, 8) = wk.A;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(12);
  g.head(4) = q.b;
  const FirstOrderHold foh(F, g, dt);
  // Start in static equilibrium on r(0).
  Eigen::VectorXd x = Eigen::VectorXd::Zero(12);
  x[0] = x[2] = z[0];
  Eigen::Vector4d sum = Eigen::Vector4d::Zero();
  double sum_aw = 0.0;
  for (int pass = 0; pass < 2; ++pass) {
    for (int k = 0; k < samples; ++k) {
      if (pass == 1) {
        const Eigen::Vector4d y = q.C * x.head(4) + q.d * z[k];
        sum += y.cwiseAbs2();
        const double aw = (wk.C * x.tail(8))(0);
        sum_aw += aw * aw;
      }
      const double next = z[(k + 1) % samples];  // periodic profile
      x = foh.Phi * x + foh.G1 * z[k] + foh.G2 * (next - z[k]);
    }
  }
  const Eigen::Vector4d rms = (sum / samples).cwiseSqrt();
  const double aw = std::sqrt(sum_aw / samples);
  const StationaryResult r = StationaryRoadResponse(
      q.A, q.b, q.C, q.d, road::RoadVelocityWhiteIntensity(options.road_class, 20.0), 0);
  std::printf("[ simulated / Lyapunov ] acc %.4f  a_w %.4f  defl %.4f  tyre %.4f  load %.4f\n",
              rms[0] / r.output_rms[0], aw / *r.weighted_rms, rms[1] / r.output_rms[1],
              rms[2] / r.output_rms[2], rms[3] / r.output_rms[3]);
  // Band truncation costs: the tyre deflection xw - r contains the road itself, and the road
  // above 200 Hz (integral of Gz = Gd0 n0^2 v / 200 Hz = 2.6e-7 m^2, 1.2 % of its variance) is
  // missing from the profile: simulated / Lyapunov = 0.9935 for it and for the tyre load. The
  // body quantities, filtered by the wheel, agree to 0.05 %.
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(rms[i] / r.output_rms[i], 1.0, 0.01) << i;
  EXPECT_NEAR(aw / *r.weighted_rms, 1.0, 0.01);
}

TEST(StationaryQuarterCar, RejectsBadInput) {
  const QuarterCar q;
  EXPECT_THAT(Message([&] { StationaryRoadResponse(q.A, q.b, q.C, q.d, -1.0); }),
              HasSubstr("StationaryRoadResponse: W = -1 must be finite and >= 0"));
  EXPECT_THAT(Message([&] { StationaryRoadResponse(q.A, q.b, q.C, q.d, 1.0, 4); }),
              HasSubstr("StationaryRoadResponse: acceleration_row = 4 must be -1 or in [0, 4)"));
  EXPECT_THAT(Message([&] { StationaryRoadResponse(q.A, Eigen::VectorXd::Zero(3), q.C, q.d, 1.0); }),
              HasSubstr("StationaryRoadResponse: b is 3 x 1, must be 4 x 1"));
  EXPECT_THAT(Message([&] { StationaryRoadResponse(q.A, q.b, q.C, Eigen::VectorXd::Zero(2), 1.0); }),
              HasSubstr("StationaryRoadResponse: d is 2 x 1, must be 4 x 1"));
  Eigen::MatrixXd unstable = q.A;
  unstable(1, 1) = +q.cs / q.ms;  // negative damping
  EXPECT_THAT(Message([&] { StationaryRoadResponse(unstable, q.b, q.C, q.d, 1.0); }),
              HasSubstr("must be Hurwitz"));
  const StationaryResult zero = StationaryRoadResponse(q.A, q.b, q.C, q.d, 0.0, 0);
  EXPECT_EQ(zero.output_rms[0], 0.0);
  EXPECT_EQ(*zero.weighted_rms, 0.0);
}

}  // namespace
}  // namespace gaintune::metrics
