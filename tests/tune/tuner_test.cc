// Tuners on problems whose optimum is known in closed form.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include <nlohmann/json.hpp>

#include "gaintune/io/problem_file.h"
#include "gaintune/tune/objective.h"
#include "gaintune/tune/tuner.h"
#include "test_util.h"

namespace gaintune::tune {
namespace {

using Json = nlohmann::json;

// The tracking problem of tests/data/tracking_problem.json (optimum k1 = k2 = 1 with |u| <= 1).
Json TrackingProblem(double force_limit, const std::string& algorithm, long evaluations) {
  Json j = gaintune::testing::TrackingProblem();
  j["requirements"]["constraints"][0]["max"] = force_limit;
  j["designs"].push_back({{"name", "tuned"}, {"method", "tune"}, {"algorithm", algorithm}, {"start", "start"},
                          {"max_evaluations", evaluations}, {"bound_factor", 20}, {"xtol_rel", 1e-8},
                          {"seed", 7}});
  return j;
}

TuneResult RunTuned(const Problem& p) {
  Objective obj(p);
  const DesignSpec* d = p.FindDesign("tuned");
  return RunTuner(obj, *d->tune, p.FindDesign(d->tune->start)->K);
}

TEST(Tuner, CobylaFindsTheKnownOptimumWithTheForceLimitBinding) {
  const Problem p = io::ParseProblem(TrackingProblem(1.0, "LN_COBYLA", 600).dump(), ".");
  const auto r = RunTuned(p);
  ASSERT_TRUE(r.ok) << r.status;
  ASSERT_TRUE(r.feasible);
  // The binding limit: k1 = u(0+) = 1 (to the constraint tolerance).
  EXPECT_NEAR(r.K(0, 0), 1.0, 1e-4);
  // The flat optimum in zeta: rms is quadratic there, so k2 is found to ~1e-2.
  EXPECT_NEAR(r.K(0, 1), 1.0, 2e-2);
  EXPECT_NEAR(r.value.objective, std::sqrt((1 + 4 * 0.25) / (4 * 0.5) / 40), 1e-4);
  EXPECT_NEAR(r.value.constraint_values[0], 1.0, 1e-4);
}

// A lower bound ("min"): the spectral abscissa at least -0.3, so the loop may be no faster than
// e^(-0.3 t). With wn = sqrt(k1) <= 1 (the force limit) the ISE (1 + 4 zeta^2) / (4 zeta wn) falls
// with wn, so wn = 1, and the bound leaves two parts: zeta <= 0.3 (underdamped, optimum at
// zeta = 0.3: K = [1, 0.6], ISE 1.36 / 1.2) and zeta >= 1.09 / 0.6 (overdamped, -zeta +
// sqrt(zeta^2 - 1) = -0.3: K = [1, 3.6333], ISE 1.954). A local tuner stays in the part of its
// start: the given start [0.5, 2] is overdamped, [1, 0.4] underdamped.
struct LowerBoundCase {
  Eigen::RowVector2d start;
  double k2, ise;
};
const LowerBoundCase kLowerBoundCases[] = {
    {{0.5, 2.0}, 2 * 1.09 / 0.6, (1 + 4 * (1.09 / 0.6) * (1.09 / 0.6)) / (4 * 1.09 / 0.6)},
    {{1.0, 0.4}, 0.6, 1.36 / 1.2},
};

Json LowerBoundProblem(const Json& base, const Eigen::RowVector2d& start) {
  Json j = base;
  j["requirements"]["constraints"].push_back({{"metric", "spectral_abscissa"}, {"min", -0.3}});
  j["designs"][0]["K"] = {{start(0), start(1)}};
  return j;
}

TEST(Tuner, LowerBoundOnTheSpectralAbscissaBinds) {
  for (const auto& c : kLowerBoundCases) {
    const Problem p = io::ParseProblem(LowerBoundProblem(TrackingProblem(1.0, "LN_COBYLA", 800), c.start).dump(), ".");
    ASSERT_TRUE(p.requirements.constraints[1].at_least);
    const auto r = RunTuned(p);
    ASSERT_TRUE(r.feasible) << r.status;
    EXPECT_NEAR(r.K(0, 0), 1.0, 1e-4);
    EXPECT_NEAR(r.K(0, 1), c.k2, 1e-3);
    EXPECT_NEAR(r.value.constraint_values[1], -0.3, 1e-5);  // binding, from above
    EXPECT_GE(r.value.constraint_values[1], -0.3 - 1e-6);
    EXPECT_NEAR(r.value.objective, std::sqrt(c.ise / 40), 1e-4);
  }
  // Violated means below the bound: the start [0.5, 2] has abscissa -1 + sqrt(0.5) = -0.293.
  Json j = LowerBoundProblem(TrackingProblem(1.0, "LN_COBYLA", 800), kLowerBoundCases[0].start);
  const double a0 = -1 + std::sqrt(0.5);
  {
    const Problem p = io::ParseProblem(j.dump(), ".");
    Objective obj(p);
    const auto v = obj.Evaluate(p.FindDesign("start")->K);
    EXPECT_NEAR(v.constraint_values[1], a0, 1e-12);
    EXPECT_NEAR(v.violations[1], (-0.3 - a0) / 0.3, 1e-12);  // < 0: holds
  }
  j["requirements"]["constraints"][1]["min"] = -0.2;
  const Problem pt = io::ParseProblem(j.dump(), ".");
  Objective obj_t(pt);
  EXPECT_NEAR(obj_t.Evaluate(pt.FindDesign("start")->K).violations[1], (-0.2 - a0) / 0.2, 1e-12);  // > 0
}

// Pole-region requirements (MATLAB TuningGoal.Poles). The loop e'' + k2 e' + k1 e = 0 has
// wn = sqrt(k1), zeta = k2 / (2 sqrt(k1)) and ISE (1 + 4 zeta^2) / (4 zeta wn), least at
// zeta = 1/2 for any wn. So:
// - min_damping_ratio >= 0.7 with the force limit k1 <= 1: wn = 1, zeta = 0.7 (binding),
//   K = [1, 1.4], ISE = 2.96 / 2.8;
// - max_natural_frequency_rad_s <= 0.8: wn = 0.8 (binding, the force limit then slack), zeta =
//   1/2, K = [0.64, 0.8], ISE = 2 / 1.6;
// - min_decay_rate >= 0.6 (= zeta wn, so zeta >= 0.6 at wn = 1): K = [1, 1.2], ISE = 2.44 / 2.4.
TEST(Tuner, PoleRegionRequirementsBindAtTheirClosedFormOptima) {
  struct Case {
    const char* metric;
    const char* side;
    double bound, k1, k2, ise;
  };
  const Case cases[] = {
      {"min_damping_ratio", "min", 0.7, 1.0, 1.4, 2.96 / 2.8},
      {"max_natural_frequency_rad_s", "max", 0.8, 0.64, 0.8, 2.0 / 1.6},
      {"min_decay_rate", "min", 0.6, 1.0, 1.2, 2.44 / 2.4},
  };
  for (const auto& c : cases) {
    Json j = TrackingProblem(1.0, "LN_COBYLA", 1500);
    j["requirements"]["constraints"].push_back({{"metric", c.metric}, {c.side, c.bound}});
    const Problem p = io::ParseProblem(j.dump(), ".");
    const auto r = RunTuned(p);
    ASSERT_TRUE(r.feasible) << c.metric << ": " << r.status;
    EXPECT_NEAR(r.K(0, 0), c.k1, 2e-3) << c.metric;
    EXPECT_NEAR(r.K(0, 1), c.k2, 2e-3) << c.metric;
    EXPECT_NEAR(r.value.constraint_values[1], c.bound, 1e-4) << c.metric;  // binding
    EXPECT_NEAR(r.value.objective, std::sqrt(c.ise / 40), 1e-4) << c.metric;
  }
  // The values at a known gain: K = [4, 2]: s = -1 +- i sqrt(3), wn = 2, zeta = 1/2, decay 1;
  // K = [0.5, 2]: s = -1 +- sqrt(0.5) (real): zeta 1 for both, wn = 1.7071 and 0.2929.
  Json j = TrackingProblem(1.0, "LN_COBYLA", 10);
  for (const char* m : {"min_damping_ratio", "max_natural_frequency_rad_s", "min_decay_rate"})
    j["requirements"]["constraints"].push_back({{"metric", m}, {"max", 100}});
  j["designs"][0]["K"] = {{4.0, 2.0}};
  {
    const Problem p = io::ParseProblem(j.dump(), ".");
    Objective obj(p);
    const auto v = obj.Evaluate(p.FindDesign("start")->K);
    EXPECT_NEAR(v.constraint_values[1], 0.5, 1e-12);
    EXPECT_NEAR(v.constraint_values[2], 2.0, 1e-12);
    EXPECT_NEAR(v.constraint_values[3], 1.0, 1e-12);
  }
  j["designs"][0]["K"] = {{0.5, 2.0}};
  const Problem p = io::ParseProblem(j.dump(), ".");
  Objective obj(p);
  const auto v = obj.Evaluate(p.FindDesign("start")->K);
  EXPECT_NEAR(v.constraint_values[1], 1.0, 1e-12);
  EXPECT_NEAR(v.constraint_values[2], 1 + std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(v.constraint_values[3], 1 - std::sqrt(0.5), 1e-12);
}

TEST(Tuner, AuglagWrappedLocalMethodFindsItToo) {
  const Problem p = io::ParseProblem(TrackingProblem(1.0, "LN_BOBYQA", 1500).dump(), ".");
  const auto r = RunTuned(p);
  ASSERT_TRUE(r.feasible) << r.status;
  EXPECT_EQ(r.algorithm, "AUGLAG(LN_BOBYQA)");
  EXPECT_NEAR(r.K(0, 0), 1.0, 1e-3);
  EXPECT_NEAR(r.K(0, 1), 1.0, 5e-2);
}

TEST(Tuner, SameSeedGivesBitIdenticalResults) {
  for (const char* alg : {"LN_COBYLA", "GN_ISRES"}) {
    const Problem p = io::ParseProblem(TrackingProblem(1.0, alg, 300).dump(), ".");
    const auto a = RunTuned(p), b = RunTuned(p);
    EXPECT_EQ(a.evaluations, b.evaluations) << alg;
    for (Eigen::Index i = 0; i < a.K.size(); ++i) EXPECT_EQ(a.K.data()[i], b.K.data()[i]) << alg;
    EXPECT_EQ(a.value.objective, b.value.objective) << alg;
  }
}

// Multi-start: the starts are independent runs (each its own budget and seed), so the starts run
// one by one (as tasks of a distributed job, in any order and any process) and merged equal the
// one-process run bit for bit, and the merged best is the best start.
TEST(Tuner, MultiStartIsTheMergeOfItsIndependentStarts) {
  for (const char* alg : {"LN_COBYLA", "GN_ISRES", "GT_NELDERMEAD", "LN_BOBYQA"}) {
    Json j = TrackingProblem(1.0, alg, 203);
    j["designs"].back()["starts"] = 4;
    j["designs"].back()["start_spread"] = 1.5;
    const Problem p = io::ParseProblem(j.dump(), ".");
    const DesignSpec* d = p.FindDesign("tuned");
    const Eigen::MatrixXd K0 = p.FindDesign(d->tune->start)->K;
    Objective whole_obj(p);
    const TuneResult whole = RunTuner(whole_obj, *d->tune, K0);
    ASSERT_TRUE(whole.ok) << alg << ": " << whole.status;
    std::vector<TuneResult> parts(4);
    long budget = 0;
    for (int s : {3, 1, 0, 2}) {  // any order, each on a fresh objective (another process)
      Objective obj(p);
      parts[s] = RunTunerStart(obj, *d->tune, K0, s);
      EXPECT_LE(parts[s].evaluations, StartBudget(*d->tune, s)) << alg << " start " << s;
      EXPECT_EQ(parts[s].start_index, s);
    }
    for (int s = 0; s < 4; ++s) budget += StartBudget(*d->tune, s);
    EXPECT_EQ(budget, 203);
    EXPECT_EQ(StartBudget(*d->tune, 0), 51);  // 203 = 51 + 51 + 51 + 50
    EXPECT_EQ(StartBudget(*d->tune, 3), 50);
    const TuneResult merged = MergeStarts(*d->tune, parts);
    EXPECT_EQ(merged.evaluations, whole.evaluations) << alg;
    EXPECT_EQ(merged.simulations, whole.simulations) << alg;
    ASSERT_EQ(merged.K.size(), whole.K.size());
    for (Eigen::Index i = 0; i < whole.K.size(); ++i) EXPECT_EQ(merged.K.data()[i], whole.K.data()[i]) << alg;
    EXPECT_EQ(merged.value.objective, whole.value.objective) << alg;
    EXPECT_EQ(merged.status, whole.status) << alg;
    ASSERT_EQ(merged.history.size(), whole.history.size()) << alg;
    for (size_t i = 0; i < whole.history.size(); ++i) {
      EXPECT_EQ(merged.history[i].evaluation, whole.history[i].evaluation);
      EXPECT_EQ(merged.history[i].best_objective, whole.history[i].best_objective);
    }
    EXPECT_EQ(whole.history.back().evaluation, whole.evaluations);
    EXPECT_THAT(whole.status, ::testing::HasSubstr("(last of 4 starts)"));
    // The best start by the ranking; the starts differ (their points are seeded perturbations).
    double best = INFINITY;
    for (const auto& r : parts)
      if (r.feasible) best = std::min(best, r.value.objective);
    ASSERT_TRUE(whole.feasible) << alg;
    EXPECT_EQ(whole.value.objective, best) << alg;
    EXPECT_NE(parts[0].value.objective, parts[1].value.objective) << alg;
  }
}

TEST(Tuner, InfeasibleProblemIsReportedWithTheViolatedConstraint) {
  // A settling time under 0.05 s needs far more than 0.01 N at the step.
  Json j = TrackingProblem(0.01, "LN_COBYLA", 300);
  j["requirements"]["constraints"].push_back(
      {{"metric", "settling_time_s"}, {"scenario", "step"}, {"output", "e"}, {"max", 0.05}});
  const Problem p = io::ParseProblem(j.dump(), ".");
  const auto r = RunTuned(p);
  EXPECT_FALSE(r.feasible);
  EXPECT_GT(r.value.violations[1], 0) << "the settling constraint is the violated one";
}

TEST(Tuner, UnstableCandidatesArePenalisedNotSimulated) {
  const Problem p = io::ParseProblem(TrackingProblem(1.0, "LN_COBYLA", 10).dump(), ".");
  Objective obj(p);
  Eigen::MatrixXd K(1, 2);
  K << -1, 1;  // e'' + e' - e = 0: unstable
  const auto v = obj.Evaluate(K);
  EXPECT_FALSE(v.stable);
  EXPECT_EQ(v.simulations, 0);
  EXPECT_GE(v.objective, kUnstablePenalty);
  EXPECT_FALSE(v.feasible);
}

TEST(Tuner, PenalisedSettlingGrowsWithTheFinalDeviation) {
  metrics::OutputMetrics m;
  m.settling_peak_relative.status = metrics::SettlingStatus::kNotSettled;
  m.settling_peak_relative.band = 0.01;
  m.final_deviation = 0.01 * std::exp(1.0);
  EXPECT_NEAR(PenalisedMetric(Metric::kSettlingTime, m, 10), 20.0, 1e-12);
  m.settling_peak_relative.status = metrics::SettlingStatus::kSettled;
  m.settling_peak_relative.time_s = 3;
  EXPECT_EQ(PenalisedMetric(Metric::kSettlingTime, m, 10), 3.0);
}

TEST(Tuner, ZeroStartCannotBeScaledLogarithmically) {
  Json j = TrackingProblem(1.0, "LN_COBYLA", 10);
  j["designs"][0]["K"] = Json::parse("[[0, 0]]");
  const Problem p = io::ParseProblem(j.dump(), ".");
  const auto r = RunTuned(p);
  EXPECT_FALSE(r.ok);
  EXPECT_THAT(r.status, ::testing::HasSubstr("zero everywhere"));
}

}  // namespace
}  // namespace gaintune::tune

namespace gaintune::tune {
namespace {

// Two scenarios (a step and a ramp) so that parallel simulation and min-max have something to do.
nlohmann::json TwoScenarioProblem(bool parallel, const char* combine) {
  auto j = TrackingProblem(1.0, "LN_COBYLA", 50);
  j["simulation"]["parallel_scenarios"] = parallel;
  j["scenarios"].push_back(nlohmann::json::parse(
      R"({"name": "ramp", "channel": "r", "input": {"type": "ramp_step", "amplitude": 1, "rise_time_s": 0.5}})"));
  j["requirements"]["objective"].push_back(nlohmann::json::parse(R"({"metric": "rms", "scenario": "ramp", "output": "e", "weight": 3})"));
  j["requirements"]["combine"] = combine;
  return j;
}

TEST(Tuner, ParallelScenariosGiveTheSerialValues) {
  const Problem serial = io::ParseProblem(TwoScenarioProblem(false, "sum").dump(), ".");
  const Problem parallel = io::ParseProblem(TwoScenarioProblem(true, "sum").dump(), ".");
  Objective a(serial), b(parallel);
  Eigen::MatrixXd K(1, 2);
  K << 0.8, 1.3;
  const auto va = a.Evaluate(K), vb = b.Evaluate(K);
  EXPECT_EQ(va.objective, vb.objective);  // bit-identical: the same computation on other threads
  EXPECT_EQ(va.constraint_values, vb.constraint_values);
  EXPECT_EQ(vb.simulations, 2);
}

TEST(Tuner, MinMaxTakesTheLargestWeightedTerm) {
  const Problem p = io::ParseProblem(TwoScenarioProblem(false, "max").dump(), ".");
  Objective obj(p);
  Eigen::MatrixXd K(1, 2);
  K << 0.8, 1.3;
  const auto v = obj.Evaluate(K);
  ASSERT_EQ(v.term_values.size(), 2u);
  EXPECT_EQ(v.objective, std::max(v.term_values[0], 3 * v.term_values[1]));
}

}  // namespace
}  // namespace gaintune::tune
