// Issue 18 item 12: a loop is asymptotically stable only with a margin, one rule for every
// caller: Re(s) < -1e-12 max(1, |s|) (continuous), |z| < 1 - 1e-12 (discrete). Poles on the
// imaginary axis to within rounding give stable = false and no final value.
#include <gtest/gtest.h>

#include <cmath>

#include "gaintune/core/evaluation.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/sim/closed_loop.h"

namespace gaintune {
namespace {

// x'' + 2 a x' + (a^2 + w^2) x = u: open-loop poles -a +/- i w; K = 0.
plant::StateSpace Oscillator(double a, double w) {
  plant::StateSpace p;
  p.A.resize(2, 2);
  p.A << 0, 1, -(a * a + w * w), -2 * a;
  p.B.resize(2, 1);
  p.B << 0, 1;
  p.E = p.B;
  p.C.resize(1, 2);
  p.C << 1, 0;
  p.Complete();
  return p;
}

bool Stable(double a, double w) {
  return sim::ClosedLoopPoles(Oscillator(a, w), sim::ControllerStructure{}, Eigen::MatrixXd::Zero(1, 2)).stable;
}

TEST(ReliabilityStabilityMargin, TheRuleIsStated) {
  EXPECT_EQ(sim::kStabilityMargin, 1e-12);
  EXPECT_TRUE(sim::StablePole({-1e-11, 0}, false));
  EXPECT_FALSE(sim::StablePole({-1e-13, 0}, false));
  EXPECT_FALSE(sim::StablePole({0, 2}, false));
  // Relative part: |s| = 1e6 needs Re(s) < -1e-6.
  EXPECT_FALSE(sim::StablePole({-1e-7, 1e6}, false));
  EXPECT_TRUE(sim::StablePole({-1e-5, 1e6}, false));
  EXPECT_FALSE(sim::StablePole({1 - 1e-14, 0}, true));
  EXPECT_FALSE(sim::StablePole({0, 1}, true));
  EXPECT_TRUE(sim::StablePole({1 - 1e-9, 0}, true));
  EXPECT_FALSE(sim::StablePole({NAN, 0}, false));
}

TEST(ReliabilityStabilityMargin, NearlyUndampedOscillatorIsNotStable) {
  // Poles -1e-14 +/- 1i: a decay time of 1e14 s is no asymptotic stability (before: stable).
  EXPECT_FALSE(Stable(1e-14, 1));
  EXPECT_FALSE(Stable(0, 2));              // exactly on the axis
  EXPECT_FALSE(Stable(1e-7, 1e6));         // |s| = 1e6: the margin is 1e-6
  EXPECT_TRUE(Stable(1e-9, 1));            // above the margin
  EXPECT_TRUE(Stable(1e-4, 1e6));
}

TEST(ReliabilityStabilityMargin, PolesPlacedOnTheAxisGiveNoFinalValue) {
  // Double integrator x'' = u + d with K = [4 0]: closed-loop poles exactly +/- 2i, an
  // undamped oscillator x(t) = d (1 - cos 2t) / 4 for a unit step d: no final value.
  const std::string json = R"({
    "name": "axis",
    "plant": {"type": "state_space", "A": [[0, 1], [0, 0]], "B": [[0], [1]], "E": [[0], [1]],
              "C": [[1, 0]], "output_names": ["y"], "disturbance_names": ["road"]},
    "simulation": {"cross_check": false},
    "scenarios": [{"name": "step", "channel": "road", "input": {"type": "step", "amplitude": 1}}],
    "designs": [{"name": "undamped", "K": [[4, 0]]}, {"name": "damped", "K": [[4, 4]]}]
  })";
  const Problem pr = io::ParseProblem(json, ".");
  Evaluator ev(pr);
  const DesignResult undamped = ev.Evaluate("undamped", "given", pr.designs[0].K, {});
  ASSERT_TRUE(undamped.error.empty()) << undamped.error;
  EXPECT_FALSE(undamped.poles.stable);
  ASSERT_EQ(undamped.scenarios.size(), 1u);
  ASSERT_TRUE(undamped.scenarios[0].status.ok);
  EXPECT_FALSE(undamped.scenarios[0].outputs[0].final_value);
  // Peak of d (1 - cos 2t) / 4: 0.5 (the sampled maximum to within the grid).
  EXPECT_NEAR(undamped.scenarios[0].outputs[0].peak, 0.5, 1e-6);
  // The damped twin (poles -2, -2) is stable with final value d / 4.
  const DesignResult damped = ev.Evaluate("damped", "given", pr.designs[1].K, {});
  EXPECT_TRUE(damped.poles.stable);
  ASSERT_TRUE(damped.scenarios[0].outputs[0].final_value);
  EXPECT_NEAR(*damped.scenarios[0].outputs[0].final_value, 0.25, 1e-12);
}

TEST(ReliabilityStabilityMargin, NearlyUndampedLoopHasNoFinalValue) {
  // Poles -1e-14 +/- 1i through the evaluator: before, a final value 1 was reported although
  // the response oscillates between 0 and 2 for 1e14 s.
  const std::string json = R"({
    "name": "near_axis",
    "plant": {"type": "state_space", "A": [[0, 1], [-1, -2e-14]], "B": [[0], [1]], "E": [[0], [1]],
              "C": [[1, 0]], "output_names": ["y"], "disturbance_names": ["road"]},
    "simulation": {"cross_check": false},
    "scenarios": [{"name": "step", "channel": "road", "input": {"type": "step", "amplitude": 1}}],
    "designs": [{"name": "open_loop", "K": [[0, 0]]}]
  })";
  const Problem pr = io::ParseProblem(json, ".");
  Evaluator ev(pr);
  const DesignResult r = ev.Evaluate("open_loop", "given", pr.designs[0].K, {});
  ASSERT_TRUE(r.error.empty()) << r.error;
  EXPECT_FALSE(r.poles.stable);
  EXPECT_FALSE(r.scenarios[0].outputs[0].final_value);
}

}  // namespace
}  // namespace gaintune
