// Engines against closed forms: second-order step responses and a sinusoidal steady state.
#include <gtest/gtest.h>

#include <cmath>

#include "gaintune/metrics/step_metrics.h"
#include "gaintune/road/profiles.h"
#include "gaintune/sim/closed_loop.h"
#include "gaintune/sim/simulator.h"
#include "test_util.h"

namespace gaintune {
namespace {

class SecondOrderTest : public ::testing::TestWithParam<std::tuple<double, sim::Engine>> {};

TEST_P(SecondOrderTest, OvershootMatchesClosedForm) {
  const auto [zeta, engine] = GetParam();
  const double wn = 2 * M_PI;
  const auto plant = testing::SecondOrderPlant(zeta, wn);
  sim::ControllerStructure cs;
  const auto L = sim::BuildLoop(plant, cs, Eigen::MatrixXd::Zero(1, 2), {sim::ChannelKind::kDisturbance, 0});
  sim::SimulationOptions o;
  o.horizon_s = 20;
  o.output_step_s = 1e-4;
  o.engine = engine;
  sim::Simulator simulator;
  sim::Trajectory tr;
  const auto st = simulator.Simulate(L, road::StepInput(1.0, 0.0), o, &tr);
  ASSERT_TRUE(st.ok) << st.message;
  const auto m = metrics::ComputeOutputMetrics(tr.t, tr.Y.row(0).transpose(), 1.0, 1.0, {});
  const double expected = 100 * std::exp(-zeta * M_PI / std::sqrt(1 - zeta * zeta));
  // The peak falls between samples: on a 0.1 ms grid the sampled maximum is below the true one
  // by at most (wn dt)^2 / 2 of the oscillation amplitude.
  EXPECT_NEAR(*m.overshoot_percent, expected, 100 * std::pow(wn * 1e-4, 2));
  // Peak time pi / (wn sqrt(1 - zeta^2)) to within one sample.
  EXPECT_NEAR(m.peak_time_s, M_PI / (wn * std::sqrt(1 - zeta * zeta)), 1e-4);
}

INSTANTIATE_TEST_SUITE_P(ClosedForm, SecondOrderTest,
                         ::testing::Combine(::testing::Values(0.1, 0.3, 0.5, 0.7),
                                            ::testing::Values(sim::Engine::kExact, sim::Engine::kCvode)));

TEST(ExactEngine, SinusoidSteadyStateMatchesFrequencyResponse) {
  // First order x' = -a x + a s, s = sin(w t): steady amplitude a / sqrt(a^2 + w^2).
  plant::StateSpace s;
  const double a = 3, w = 10;
  s.A = Eigen::MatrixXd::Constant(1, 1, -a);
  s.B = Eigen::MatrixXd::Constant(1, 1, 0);
  s.E = Eigen::MatrixXd::Constant(1, 1, a);
  s.Complete();
  // B = 0 is uncontrollable but stable; BuildLoop does not check that.
  sim::ControllerStructure cs;
  const auto L = sim::BuildLoop(s, cs, Eigen::MatrixXd::Zero(1, 1), {sim::ChannelKind::kDisturbance, 0});
  sim::SimulationOptions o;
  o.horizon_s = 10;
  o.output_step_s = 1e-3;
  o.engine = sim::Engine::kExact;
  sim::ExactSimulator ex;
  sim::Trajectory tr;
  ASSERT_TRUE(ex.Simulate(L, road::SineInput(1.0, w / (2 * M_PI), 0, 0, 0), o, &tr).ok);
  const double phase = -std::atan2(w, a), amp = a / std::hypot(a, w);
  // Closed form including the transient: x(t) = amp sin(w t + phase) - amp sin(phase) e^{-a t}.
  for (int k = 0; k < tr.num_samples(); k += 997) {
    const double t = tr.t(k);
    const double x = amp * std::sin(w * t + phase) - amp * std::sin(phase) * std::exp(-a * t);
    EXPECT_NEAR(tr.Y(0, k), x, 1e-12) << "t = " << t;
  }
}

TEST(ExactEngine, BreakpointsOffTheGridArePropagatedExactly) {
  // A pulse from 0.1234 s to 0.5678 s (not on the 1 ms grid) into x' = -x + s.
  plant::StateSpace s;
  s.A = Eigen::MatrixXd::Constant(1, 1, -1);
  s.B = Eigen::MatrixXd::Constant(1, 1, 1);
  s.E = Eigen::MatrixXd::Constant(1, 1, 1);
  s.Complete();
  sim::ControllerStructure cs;
  const auto L = sim::BuildLoop(s, cs, Eigen::MatrixXd::Zero(1, 1), {sim::ChannelKind::kDisturbance, 0});
  sim::SimulationOptions o;
  o.horizon_s = 2;
  sim::Trajectory tr, tr2;
  const auto input = road::PulseTrainInput({{0.1234, 0.5678 - 0.1234, 1.0}});
  sim::ExactSimulator ex;
  ASSERT_TRUE(ex.Simulate(L, input, o, &tr).ok);
  o.engine = sim::Engine::kCvode;
  sim::CvodeSimulator cv;
  ASSERT_TRUE(cv.Simulate(L, input, o, &tr2).ok);
  for (int k = 0; k < tr.num_samples(); ++k) {
    const double t = tr.t(k);
    double x = 0;
    if (t > 0.1234) x = 1 - std::exp(-(std::min(t, 0.5678) - 0.1234));
    if (t > 0.5678) x *= std::exp(-(t - 0.5678));
    EXPECT_NEAR(tr.Y(0, k), x, 1e-13) << "t = " << t;
    EXPECT_NEAR(tr2.Y(0, k), x, 1e-8) << "t = " << t;
  }
}

}  // namespace
}  // namespace gaintune
