// The Ipopt tuner on a problem with a known optimum, determinism, and the paper problem.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include <nlohmann/json.hpp>

#include "gaintune/core/designs.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/tune/ipopt_tuner.h"
#include "gaintune/tune/objective.h"
#include "test_util.h"

namespace gaintune::tune {
namespace {

using Json = nlohmann::json;

// The tracking loop of tuner_test.cc: e'' + k2 e' + k1 e = 0, e(0+) = -1, u(0+) = k1, and
// ISE = (1 + 4 zeta^2) / (4 zeta wn). Minimising rms(e) = sqrt(ISE / T) with |u| <= 1: k1 = 1
// (binding), zeta = 1/2, k2 = 1. The rms surrogate is the rms itself, so the only surrogate
// error is the KS of |u|, which sits above max |u| = u(0+) = k1 by delta = ln(sum_k e^{rho
// (u_k - k1)}) / rho ~ 5e-4 here (u decays like e^{-k2 t}: ~1 / (1 - e^{-rho dt}) samples
// count), so Ipopt stops at k1 = 1 / (1 + delta) — conservative, below the bound. delta also
// falls as k2 grows (u decays faster), which moves the surrogate's optimum to k2 slightly above
// sqrt(k1), by about as much (measured 2.4e-4).
constexpr double kKsGainTolerance = 1e-3;

Json TrackingProblem() {
  Json j = gaintune::testing::TrackingProblem();
  j["designs"].push_back({{"name", "tuned"}, {"method", "tune"}, {"algorithm", "ipopt"}, {"start", "start"},
                          {"max_evaluations", 300}, {"bound_factor", 20}});
  return j;
}

TuneResult RunTuned(const Problem& p) {
  Objective obj(p);
  const DesignSpec* d = p.FindDesign("tuned");
  return RunIpopt(obj, *d->tune, p.FindDesign(d->tune->start)->K);
}

TEST(Ipopt, FindsTheKnownOptimumWithTheForceLimitBinding) {
  const Problem p = io::ParseProblem(TrackingProblem().dump(), ".");
  const auto r = RunTuned(p);
  ASSERT_TRUE(r.ok) << r.status;
  EXPECT_THAT(r.status, ::testing::StartsWith("Solve_Succeeded"));
  ASSERT_TRUE(r.feasible);
  EXPECT_EQ(r.algorithm, "ipopt");
  EXPECT_LE(r.K(0, 0), 1.0);
  EXPECT_NEAR(r.K(0, 0), 1.0, kKsGainTolerance);
  // zeta = 1/2 at wn = sqrt(k1): k2 = sqrt(k1), the exact optimum of the rms for that k1.
  EXPECT_NEAR(r.K(0, 1), std::sqrt(r.K(0, 0)), kKsGainTolerance);
  EXPECT_NEAR(r.K(0, 1), 1.0, kKsGainTolerance);
  // The rms is first order in k1 at the bound: within delta of the optimum sqrt(1 / 40).
  const double optimum = std::sqrt((1 + 4 * 0.25) / (4 * 0.5) / 40);
  EXPECT_GE(r.value.objective, optimum * (1 - 1e-9));
  EXPECT_NEAR(r.value.objective, optimum, kKsGainTolerance * optimum);
  EXPECT_EQ(static_cast<long>(r.history.size()), r.evaluations);
  std::printf("tracking: K = [%.9f %.9f], rms %.9f, %ld evaluations, %s\n", r.K(0, 0), r.K(0, 1),
              r.value.objective, r.evaluations, r.status.c_str());
}

// The lower bound on the spectral abscissa (tuner_test.cc: optimum K = [1, 0.6]) is exact in
// Ipopt (the abscissa needs no surrogate); a lower bound on any other metric is checked on
// re-evaluation only (a surrogate approximates its metric from above).
TEST(Ipopt, LowerBoundOnTheSpectralAbscissa) {
  // The start [0.5, 2] is overdamped: the optimum of that part, zeta = 1.09 / 0.6, k2 = 2 zeta.
  Json j = TrackingProblem();
  j["requirements"]["constraints"].push_back({{"metric", "spectral_abscissa"}, {"min", -0.3}});
  const Problem p = io::ParseProblem(j.dump(), ".");
  const auto r = RunTuned(p);
  ASSERT_TRUE(r.feasible) << r.status;
  EXPECT_NEAR(r.K(0, 0), 1.0, kKsGainTolerance);
  EXPECT_NEAR(r.K(0, 1), 2 * 1.09 / 0.6, 1e-2);
  EXPECT_GE(r.value.constraint_values[1], -0.3 - 1e-6);
  EXPECT_NEAR(r.value.constraint_values[1], -0.3, 1e-4);
  EXPECT_THAT(r.status, ::testing::Not(::testing::HasSubstr("re-evaluation only")));
  Json other = TrackingProblem();
  other["requirements"]["constraints"].push_back({{"metric", "rms"}, {"scenario", "step"}, {"output", "e"}, {"min", 0.01}});
  const auto ro = RunTuned(io::ParseProblem(other.dump(), "."));
  EXPECT_THAT(ro.status, ::testing::HasSubstr("checked on re-evaluation only: rms"));
}

TEST(Ipopt, SameInputGivesBitIdenticalResults) {
  const Problem p = io::ParseProblem(TrackingProblem().dump(), ".");
  const auto a = RunTuned(p), b = RunTuned(p);
  EXPECT_EQ(a.evaluations, b.evaluations);
  EXPECT_EQ(a.status, b.status);
  for (Eigen::Index i = 0; i < a.K.size(); ++i) EXPECT_EQ(a.K.data()[i], b.K.data()[i]);
  EXPECT_EQ(a.value.objective, b.value.objective);
  ASSERT_EQ(a.history.size(), b.history.size());
  for (size_t i = 0; i < a.history.size(); ++i) EXPECT_EQ(a.history[i].best_objective, b.history[i].best_objective);
}

TEST(Ipopt, StopFlagEndsTheRunCleanly) {
  const Problem p = io::ParseProblem(TrackingProblem().dump(), ".");
  Objective obj(p);
  std::atomic<bool> stop{true};
  const DesignSpec* d = p.FindDesign("tuned");
  const auto r = RunIpopt(obj, *d->tune, p.FindDesign("start")->K, {}, &stop);
  EXPECT_TRUE(r.interrupted);
  EXPECT_THAT(r.status, ::testing::StartsWith("interrupted"));
  EXPECT_GE(r.evaluations, 1);
}

TEST(Ipopt, EvaluationBudgetIsAStatus) {
  Json j = TrackingProblem();
  j["designs"][1]["max_evaluations"] = 3;
  const Problem p = io::ParseProblem(j.dump(), ".");
  const auto r = RunTuned(p);
  EXPECT_TRUE(r.ok);
  EXPECT_THAT(r.status, ::testing::StartsWith("max_evaluations reached"));
}

TEST(Ipopt, MinMaxObjectiveIsAFailedStatusNotACrash) {
  Json j = TrackingProblem();
  j["requirements"]["combine"] = "max";
  const Problem p = io::ParseProblem(j.dump(), ".");
  const auto r = RunTuned(p);
  EXPECT_FALSE(r.ok);
  EXPECT_THAT(r.status, ::testing::HasSubstr("min-max"));
}

TEST(Ipopt, ALoopBeyondItsSurrogatesIsAFailedStatusNotAnAbort) {
  // The loader refuses Ipopt with actuator dynamics; a problem built in code reaches RunIpopt,
  // whose surrogates differentiate a loop [plant; integrators] only.
  Problem p = io::ParseProblem(TrackingProblem().dump(), ".");
  p.controller.actuator_time_constant_s = Eigen::VectorXd::Constant(p.plant.num_inputs(), 0.01);
  const auto r = RunTuned(p);
  EXPECT_FALSE(r.ok);
  EXPECT_THAT(r.status, ::testing::HasSubstr("actuator dynamics or a seat"));
  EXPECT_TRUE(std::isfinite(r.value.objective));  // the start, evaluated on the real loop
  EXPECT_EQ(r.K, p.FindDesign("start")->K);  // returned unchanged
}

TEST(Ipopt, AHalfCarRoadIsAFailedStatusNotAnAbort) {
  // The loader refuses Ipopt on a half car; in code, RunIpopt refuses a delayed road (its
  // surrogates would see the front road only). The half car without lags, so that this is the
  // reason.
  nlohmann::json j = testing::ReadJson("tests/data/half_car_problem.json");
  j["controller"].erase("actuator");
  j["requirements"] = {{"objective", nlohmann::json::array({{{"metric", "settling_time_s"}, {"scenario", "kerb"},
                                                             {"output", "front_suspension_deflection"}}})}};
  const Problem p = io::ParseProblem(j.dump(), ".");
  Objective obj(p);
  TuneSpec spec;
  spec.algorithm = "ipopt";
  spec.max_evaluations = 20;
  const auto r = RunIpopt(obj, spec, p.designs[0].K);
  EXPECT_FALSE(r.ok);
  EXPECT_THAT(r.status, ::testing::HasSubstr("a half car's road scenario drives two"));
  EXPECT_TRUE(std::isfinite(r.value.objective));
  EXPECT_EQ(r.K, p.designs[0].K);
}

TEST(Ipopt, PaperProblemFromLqrEndsFeasibleAfterReEvaluation) {
  const Problem p = io::LoadProblemFile(std::string(GAINTUNE_SOURCE_DIR) + "/problems/kubota-m110x.json");
  Objective obj(p);
  const Eigen::MatrixXd K0 = ComputeDesign(p, *p.FindDesign("lqr")).K;
  TuneSpec spec;
  spec.algorithm = "ipopt";
  spec.max_evaluations = 500;
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = RunIpopt(obj, spec, K0);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("kubota ipopt: %s\n  objective %.6g, feasible %d, %ld evaluations, %.2f s\n  K =", r.status.c_str(),
              r.value.objective, r.feasible, r.evaluations, wall);
  for (Eigen::Index i = 0; i < r.K.size(); ++i) std::printf(" %.6g", r.K.data()[i]);
  std::printf("\n");
  const auto labels = obj.ConstraintLabels();
  for (size_t j = 0; j < labels.size(); ++j)
    std::printf("  %s = %.6g (bound %.6g)\n", labels[j].c_str(), r.value.constraint_values[j], r.value.constraint_bounds[j]);
  ASSERT_TRUE(r.ok) << r.status;
  EXPECT_TRUE(r.feasible);
  // It must beat its start on the true objective.
  EXPECT_LT(r.value.objective, obj.Evaluate(K0).objective);
}

}  // namespace
}  // namespace gaintune::tune
