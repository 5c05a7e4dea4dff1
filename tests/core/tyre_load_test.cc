// Tyre-load metrics on the linear model (min_tyre_load_N, airborne_time_s) against a closed form.
//
// A first-order "wheel" x' = -x + r under a unit road step r has x = 1 - e^-t; its dynamic tyre
// force output F = -A x with A = 1000 N and a static load W = 600 N gives the load
// W - A (1 - e^-t), negative from t* = ln(A / (A - W)) = ln 2.5 on. Over a horizon T = 5 s:
//   airborne_time_s = T - ln 2.5 = 4.0837092,   min_tyre_load_N = W - A (1 - e^-T) = -393.2621.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "gaintune/core/evaluation.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/tune/objective.h"

namespace gaintune {
namespace {

using Json = nlohmann::json;

constexpr double kA = 1000, kW = 600, kT = 5;

Problem FirstOrderWheel() {
  const Json j = {
      {"name", "first-order-wheel"},
      {"plant",
       {{"type", "state_space"},
        {"A", {{-1}}},
        {"B", {{0}}},
        {"E", {{1}}},
        {"C", {{-kA}}},
        {"output_names", {"tyre_force"}},
        {"disturbance_names", {"road"}},
        {"roles", {{"dynamic_tyre_force", "tyre_force"}, {"static_tyre_load_N", kW}}}}},
      {"simulation", {{"horizon_s", kT}, {"output_step_s", 0.001}}},
      {"scenarios", {{{"name", "step"}, {"channel", "road"}, {"input", {{"type", "step"}, {"amplitude", 1}}}}}},
      {"requirements",
       {{"objective", {{{"metric", "airborne_time_s"}, {"scenario", "step"}}}},
        {"constraints", {{{"metric", "min_tyre_load_N"}, {"scenario", "step"}, {"min", 0}}}}}},
      {"designs", {{{"name", "zero"}, {"K", {{0}}}}}},
  };
  return io::ParseProblem(j.dump(), ".");
}

TEST(TyreLoad, NegativeTimeOfALinearInterpolant) {
  // Below zero on (0.5, 2.5): half of the first and last intervals and all of the middle one.
  EXPECT_DOUBLE_EQ(NegativeTime(Eigen::Vector4d(0, 1, 2, 3), Eigen::Vector4d(1, -1, -1, 1)), 2.0);
  EXPECT_DOUBLE_EQ(NegativeTime(Eigen::Vector3d(0, 1, 2), Eigen::Vector3d(0, 0, 0)), 0.0);
  EXPECT_DOUBLE_EQ(NegativeTime(Eigen::Vector2d(0, 4), Eigen::Vector2d(-3, 1)), 3.0);
}

TEST(TyreLoad, AirborneTimeAndMinimumLoadMatchTheClosedForm) {
  const Problem p = FirstOrderWheel();
  const double airborne = kT - std::log(kA / (kA - kW));
  const double min_load = kW - kA * (1 - std::exp(-kT));
  Evaluator ev(p);
  EvaluationOptions o;
  const DesignResult d = ev.Evaluate("zero", "given", p.FindDesign("zero")->K, o);
  ASSERT_TRUE(d.error.empty()) << d.error;
  const ScenarioResult& r = d.scenarios.at(0);
  ASSERT_TRUE(r.min_tyre_load_N && r.airborne_time_s);
  EXPECT_NEAR(*r.min_tyre_load_N, min_load, 1e-9 * kA);
  // Linear interpolation at the crossing: error ~ dt^2 |F''| / (8 |F'|), far below 1e-6 s.
  EXPECT_NEAR(*r.airborne_time_s, airborne, 1e-6);
  // The same through the tuning objective, and the no-lift-off constraint is violated.
  tune::Objective obj(p);
  const tune::CandidateValue v = obj.Evaluate(p.FindDesign("zero")->K);
  EXPECT_NEAR(v.term_values.at(0), airborne, 1e-6);
  EXPECT_NEAR(v.constraint_values.at(0), min_load, 1e-9 * kA);
  EXPECT_FALSE(v.feasible);
}

}  // namespace
}  // namespace gaintune
