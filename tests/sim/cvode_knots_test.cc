// CVODE over the knots of piecewise-linear inputs. A linear loop glides over a knot where the
// input is continuous (src/sim/cvode_simulator.cc: it stops there but does not restart), and
// restarts where the input jumps or a sinusoidal piece begins or ends. Checked against the
// closed form of a first-order lag x' = a (s - x): on a linear piece s = s0 + m (t - t0),
//   x(t) = s(t) - m / a + (x(t0) - s0 + m / a) e^{-a (t - t0)}.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "gaintune/road/profiles.h"
#include "gaintune/sim/closed_loop.h"
#include "gaintune/sim/simulator.h"

namespace gaintune {
namespace {

constexpr double kA = 10.0;  // 1/s

sim::LoopModel Lag() {
  plant::StateSpace s;
  s.A = Eigen::MatrixXd::Constant(1, 1, -kA);
  s.B = Eigen::MatrixXd::Constant(1, 1, 0);
  s.E = Eigen::MatrixXd::Constant(1, 1, kA);
  s.Complete();
  sim::ControllerStructure cs;
  return sim::BuildLoop(s, cs, Eigen::MatrixXd::Zero(1, 1), {sim::ChannelKind::kDisturbance, 0});
}

// The closed form at the grid times t (ascending), for knots (times, values) from x(0) = 0;
// the input holds its last value after the last knot.
Eigen::VectorXd ClosedForm(const std::vector<double>& times, const std::vector<double>& values,
                           const Eigen::VectorXd& t) {
  Eigen::VectorXd x(t.size());
  size_t piece = 0;
  double x0 = 0;  // x at times[piece]
  auto slope = [&](size_t i) {
    return i + 1 < times.size() ? (values[i + 1] - values[i]) / (times[i + 1] - times[i]) : 0.0;
  };
  auto at = [&](size_t i, double xi, double tt) {
    const double m = slope(i), s0 = values[i], tau = tt - times[i];
    return s0 + m * tau - m / kA + (xi - s0 + m / kA) * std::exp(-kA * tau);
  };
  for (Eigen::Index k = 0; k < t.size(); ++k) {
    while (piece + 1 < times.size() && times[piece + 1] <= t(k)) {
      x0 = at(piece, x0, times[piece + 1]);
      ++piece;
    }
    x(k) = at(piece, x0, t(k));
  }
  return x;
}

sim::SimulationOptions Options(double horizon_s, double rtol) {
  sim::SimulationOptions o;
  o.horizon_s = horizon_s;
  o.output_step_s = 1e-3;
  o.engine = sim::Engine::kCvode;
  o.rtol = rtol;
  return o;
}

TEST(CvodeKnots, ATriangleAfterAQuietRoadIsNotSteppedOver) {
  // Five quiet seconds let CVODE's step grow to seconds; the 0.4 s triangle after them must
  // still be seen in full (the step stops at each knot), and its continuous knots are glided.
  const std::vector<double> times = {0, 5, 5.2, 5.4}, values = {0, 0, 0.1, 0};
  const auto L = Lag();
  sim::CvodeSimulator cvode;
  sim::Trajectory tr;
  const auto st = cvode.Simulate(L, road::PiecewiseLinearInput(times, values), Options(8, 1e-10), &tr);
  ASSERT_TRUE(st.ok) << st.message;
  const Eigen::VectorXd x = ClosedForm(times, values, tr.t);
  double worst = 0;
  for (Eigen::Index k = 0; k < tr.t.size(); ++k) worst = std::max(worst, std::abs(tr.xi(0, k) - x(k)));
  // Peak of the response: 0.0688 just after 5.2 s; CVODE at rtol 1e-10 to 1e-9 of it.
  EXPECT_NEAR(x.maxCoeff(), 0.0688, 1e-4);
  EXPECT_LT(worst, 1e-10) << "largest error " << worst;
}

TEST(CvodeKnots, ASampledRoadIsGlidedAtAFewStepsPerKnot) {
  // A 1 ms sampled road of 3000 random knots (a random walk of +-1 mm per sample).
  std::mt19937 rng(8608);
  std::uniform_real_distribution<double> step(-1e-3, 1e-3);
  std::vector<double> times, values;
  double v = 0;
  for (int k = 0; k <= 3000; ++k) {
    times.push_back(1e-3 * k);
    values.push_back(v);
    v += step(rng);
  }
  const auto L = Lag();
  const auto input = road::PiecewiseLinearInput(times, values);
  for (const double rtol : {1e-10, 1e-6}) {
    sim::CvodeSimulator cvode;
    sim::Trajectory tr;
    const auto st = cvode.Simulate(L, input, Options(3.0, rtol), &tr);
    ASSERT_TRUE(st.ok) << st.message;
    const Eigen::VectorXd x = ClosedForm(times, values, tr.t);
    const double scale = x.cwiseAbs().maxCoeff();
    double worst = 0;
    for (Eigen::Index k = 0; k < tr.t.size(); ++k) worst = std::max(worst, std::abs(tr.xi(0, k) - x(k)));
    // CVODE's local error control: the global error a small multiple of rtol (2e-8 relative at
    // rtol 1e-10, 1e-5 at 1e-6).
    EXPECT_LT(worst, 1000 * rtol * scale) << "rtol " << rtol << ": largest error " << worst << " of " << scale;
    // Steps: each knot is a stop (at least one step each). Restarting at every knot took 28149
    // steps at rtol 1e-6 here (9.4 per knot), gliding 23699 (7.9); on the tractor's field road
    // the difference is larger (10.4 against 6.0 per knot).
    EXPECT_GE(st.steps, 3000);
    if (rtol > 1e-8) EXPECT_LT(st.steps, 8.6 * 3000) << "rtol " << rtol;
  }
}

}  // namespace
}  // namespace gaintune
