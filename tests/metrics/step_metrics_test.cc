// Step-response metric definitions on signals whose answers are known in closed form.
#include <gtest/gtest.h>

#include <cmath>

#include "gaintune/metrics/step_metrics.h"

namespace gaintune::metrics {
namespace {

Eigen::VectorXd Grid(double T, double dt) {
  const int K = static_cast<int>(std::lround(T / dt)) + 1;
  return Eigen::VectorXd::LinSpaced(K, 0, T);
}

TEST(SettlingTime, InterpolatesTheBandCrossing) {
  // e(t) = exp(-t): |e| = 0.02 at t = ln 50 exactly; the 0.1 s grid's linear interpolation of e
  // between 3.9 and 4.0 gives a crossing within the chord error of the exponential.
  const auto t = Grid(10, 0.1);
  const Eigen::VectorXd e = (-t.array()).exp();
  const auto s = SettlingTime(t, e, 0.02);
  ASSERT_EQ(s.status, SettlingStatus::kSettled);
  const double a = std::exp(-3.9), b = std::exp(-4.0);
  EXPECT_NEAR(s.time_s, 3.9 + 0.1 * (a - 0.02) / (a - b), 1e-12);
  EXPECT_NEAR(s.time_s, std::log(50.0), 2e-3);
}

TEST(SettlingTime, NotSettledWhenTheLastSampleIsOutside) {
  const auto t = Grid(1, 0.01);
  const Eigen::VectorXd e = Eigen::VectorXd::Constant(t.size(), 0.5);
  const auto s = SettlingTime(t, e, 0.1);
  EXPECT_EQ(s.status, SettlingStatus::kNotSettled);
  EXPECT_FALSE(s.time().has_value());
  EXPECT_EQ(gaintune::ToString(s.status), "not_settled_within_horizon");
}

TEST(OutputMetrics, DisturbanceResponseDefinitions) {
  // y = sin(t) e^{-t/2} on [0, 30]: y_final = 0, so overshoot and step-relative settling are
  // undefined; rebound = largest opposite excursion / peak.
  const auto t = Grid(30, 1e-3);
  const Eigen::VectorXd y = t.array().sin() * (-0.5 * t.array()).exp();
  const auto m = ComputeOutputMetrics(t, y, 0.0, 0.25, {});
  // Peak of sin(t) e^{-t/2} at tan t = 2.
  const double tp = std::atan(2.0);
  EXPECT_NEAR(m.peak_time_s, tp, 1e-3);
  EXPECT_NEAR(m.peak, std::sin(tp) * std::exp(-tp / 2), 1e-6);
  EXPECT_FALSE(m.overshoot_percent.has_value());
  EXPECT_EQ(m.settling_step_relative.status, SettlingStatus::kUndefined);
  // The first negative extremum at tp + pi: ratio e^{-pi/2}.
  EXPECT_NEAR(m.rebound_percent, 100 * std::exp(-M_PI / 2), 1e-3);
  EXPECT_NEAR(*m.peak_over_input, m.peak / 0.25, 1e-15);
  // RMS: integral of sin^2 e^{-t} over [0, inf) = 2/5 (tail beyond 30 s negligible).
  EXPECT_NEAR(m.rms, std::sqrt(0.4 / 30), 1e-7);
}

TEST(OutputMetrics, StepDefinitionsAgainstFinalValue) {
  // y = 1 - e^{-t} cos(2 t) ... use a first-order y = 2 (1 - e^{-t}): no overshoot, step-relative
  // settling at ln(50), peak-relative also ln(50) (max |e| = 2 at t = 0).
  const auto t = Grid(20, 1e-3);
  const Eigen::VectorXd y = 2 * (1 - (-t.array()).exp());
  const auto m = ComputeOutputMetrics(t, y, 2.0, 1.0, {});
  EXPECT_NEAR(*m.overshoot_percent, 0.0, 1e-12);
  EXPECT_NEAR(*m.settling_step_relative.time(), std::log(50.0), 1e-6);
  EXPECT_NEAR(*m.settling_peak_relative.time(), std::log(50.0), 1e-6);
  StepMetricsOptions abs;
  abs.absolute_band = 0.2;  // |e| = 2 e^{-t} <= 0.2 from ln(10)
  const auto ma = ComputeOutputMetrics(t, y, 2.0, 1.0, abs);
  EXPECT_NEAR(*ma.settling_absolute.time(), std::log(10.0), 1e-6);
}

TEST(OutputMetrics, NoFinalValueMeansNothingThatNeedsIt) {
  const auto t = Grid(1, 0.1);
  const Eigen::VectorXd y = t;
  const auto m = ComputeOutputMetrics(t, y, std::nullopt, 1.0, {});
  EXPECT_EQ(m.settling_peak_relative.status, SettlingStatus::kUndefined);
  EXPECT_FALSE(m.overshoot_percent.has_value());
  EXPECT_DOUBLE_EQ(m.peak, 1.0);
}

TEST(StepMetricsOptions, ValidateNamesTheField) {
  StepMetricsOptions o;
  o.settling_band = 1.5;
  try {
    o.Validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "StepMetricsOptions::settling_band = 1.5 must be in (0, 1)");
  }
}

}  // namespace
}  // namespace gaintune::metrics
