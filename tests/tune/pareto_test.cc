// Pareto fronts against a front known in closed form, and the hypervolume against hand counts.
//
// The double integrator x'' = u with u = -k1 x - k2 x' has the characteristic polynomial
// s^2 + k2 s + k1. Minimise f1 = spectral abscissa and f2 = largest pole modulus: for real poles
// p1, p2 < 0, f1 + f2 = max|p| - min|p| >= 0; for complex ones |p| = sqrt(k1) and f1 = -k2/2 >
// -sqrt(k1). So f1 >= -f2 with equality exactly at critical damping (k2 = 2 sqrt(k1)): the front is
// the line f1 = -f2. From K0 = [1 2] with bound_factor 100 (k1 in [0.01, 100]) it spans f2 = w in
// [0.1, 10], and its hypervolume against the reference (0, 11) is
//   int_0.1^10 w dw + 10 * (11 - 10) = 49.995 + 10 = 59.995.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "gaintune/bench/method_bench.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/tune/pareto.h"
#include "test_util.h"

namespace gaintune::tune {
namespace {

using Json = nlohmann::json;

constexpr double kFrontHypervolume = 59.995;

Json DoubleIntegratorFront(const std::string& algorithm) {
  Json d = {{"name", "front"},
            {"method", "pareto"},
            {"algorithm", algorithm},
            {"objectives", {{{"metric", "spectral_abscissa"}}, {{"metric", "max_natural_frequency_rad_s"}}}},
            {"start", "start"},
            {"bound_factor", 100},
            {"seed", 3},
            {"reference_point", {0, 11}}};
  if (algorithm == "nsga2") {
    d["population"] = 40;
    d["generations"] = 150;
  } else {
    d["points"] = 11;
    d["max_evaluations"] = 400;
    d["xtol_rel"] = 1e-10;
  }
  return {{"name", "double-integrator"},
          {"plant", {{"type", "state_space"}, {"A", {{0, 1}, {0, 0}}}, {"B", {{0}, {1}}}, {"C", {{1, 0}}}}},
          {"designs", {{{"name", "start"}, {"K", {{1, 2}}}}, d}}};
}

ParetoFront RunFront(const std::string& algorithm) {
  const Problem p = io::ParseProblem(DoubleIntegratorFront(algorithm).dump(), ".");
  const DesignSpec* d = p.FindDesign("front");
  return RunPareto(p, *d->pareto, p.FindDesign("start")->K);
}

TEST(Pareto, HypervolumeAndDominanceByHand) {
  // Staircase of (1, 3), (2, 2), (3, 1) under (4, 4): 1 x 1 + 1 x 2 + 1 x 3.
  EXPECT_DOUBLE_EQ(Hypervolume({{1, 3}, {2, 2}, {3, 1}}, {4, 4}), 6.0);
  // A box in 3-D, and a point beyond the reference is left out.
  EXPECT_DOUBLE_EQ(Hypervolume({{1, 1, 1}, {5, 0, 0}}, {2, 3, 4}), 6.0);
  // (2, 2) is dominated by (1, 2); the repeat of (1, 2) is dropped; (0, 5) stays.
  EXPECT_EQ(NonDominated({{2, 2}, {1, 2}, {0, 5}, {1, 2}}), (std::vector<size_t>{1, 2}));
}

TEST(Pareto, Nsga2FindsTheCriticallyDampedLine) {
  const ParetoFront f = RunFront("nsga2");
  ASSERT_TRUE(f.ok) << f.status;
  ASSERT_GE(f.points.size(), 20u);
  for (const auto& p : f.points) {
    // Never beyond the line (the closed-form bound f1 >= -f2); how close the points come is
    // measured by the hypervolume below (the line is a ridge: the metrics are not smooth there).
    EXPECT_GE(p.f[0] + p.f[1], -1e-9 * p.f[1]) << "f = " << p.f[0] << ", " << p.f[1];
    EXPECT_GE(p.f[1], 0.1 * (1 - 1e-9));
    EXPECT_LE(p.f[1], 10 * (1 + 1e-9));
  }
  EXPECT_LE(f.hypervolume, kFrontHypervolume + 1e-9);
  EXPECT_GE(f.hypervolume, 0.95 * kFrontHypervolume);
  // The initial population, the start gain put in place of its first member, 150 generations.
  EXPECT_EQ(f.evaluations, 40L * 151 + 1);
  // Reproducible with the seed.
  const ParetoFront again = RunFront("nsga2");
  EXPECT_EQ(again.hypervolume, f.hypervolume);
}

// The tracking problem of tests/data/tracking_problem.json: e'' + k2 e' + k1 e = 0 from e = -1,
// ISE = (1 + 4 zeta^2) / (4 zeta wn) with wn^2 = k1, 2 zeta wn = k2, and the peak force is
// u(0+) = k1 = wn^2. For a given peak the ISE is least at zeta = 1/2, ISE = 1 / wn, so the front
// of f1 = rms(e) = sqrt(ISE / T) (T = 40 s) against f2 = peak force is the smooth curve
//   f1 = T^-1/2 f2^-1/4,
// here for f2 in [0.25, 10] (a constraint peak >= 0.25 keeps the decay within the horizon; the
// bound factor 20 on k1 = 0.5 caps it at 10).
Json TrackingFront(const std::string& algorithm) {
  Json j = gaintune::testing::TrackingProblem();
  j["requirements"]["constraints"] = {{{"metric", "peak_control_N"}, {"scenario", "step"}, {"min", 0.25}}};
  Json d = {{"name", "front"},
            {"method", "pareto"},
            {"algorithm", algorithm},
            {"objectives", {{{"metric", "rms"}, {"scenario", "step"}, {"output", "e"}},
                            {{"metric", "peak_control_N"}, {"scenario", "step"}}}},
            {"start", "start"},
            {"bound_factor", 20},
            {"seed", 5},
            {"reference_point", {0.25, 11}}};
  if (algorithm == "nsga2") {
    d["population"] = 32;
    d["generations"] = 60;
  } else {
    d["points"] = 8;
    d["max_evaluations"] = 300;
    d["xtol_rel"] = 1e-9;
  }
  j["designs"].push_back(d);
  return j;
}

double TrackingCurve(double peak) { return std::pow(peak, -0.25) / std::sqrt(40.0); }

// Its hypervolume under (0.25, 11): int_0.25^10 (0.25 - c f^-1/4) df + (11 - 10)(0.25 - f1(10)),
// with int c f^-1/4 df = c (4/3) f^3/4.
double TrackingHypervolume() {
  const double c = 1 / std::sqrt(40.0);
  const double integral = 0.25 * (10 - 0.25) - c * 4.0 / 3.0 * (std::pow(10.0, 0.75) - std::pow(0.25, 0.75));
  return integral + (0.25 - TrackingCurve(10));
}

ParetoFront RunTrackingFront(const std::string& algorithm) {
  const Problem p = io::ParseProblem(TrackingFront(algorithm).dump(), ".");
  return RunPareto(p, *p.FindDesign("front")->pareto, p.FindDesign("start")->K);
}

TEST(Pareto, BothMethodsFindTheSmoothClosedFormFront) {
  const double hv = TrackingHypervolume();
  const ParetoFront e = RunTrackingFront("epsilon_constraint");
  ASSERT_TRUE(e.ok) << e.status;
  ASSERT_GE(e.points.size(), 7u);
  for (const auto& p : e.points)
    EXPECT_NEAR(p.f[0], TrackingCurve(p.f[1]), 1e-4 * p.f[0]) << "peak " << p.f[1];
  // The anchors: the largest peak the bounds allow (10) and the smallest the constraint allows.
  EXPECT_NEAR(e.points.front().f[1], 10.0, 1e-3);
  EXPECT_NEAR(e.points.back().f[1], 0.25, 1e-4);
  const ParetoFront g = RunTrackingFront("nsga2");
  ASSERT_TRUE(g.ok) << g.status;
  ASSERT_GE(g.points.size(), 20u);
  for (const auto& p : g.points) {
    EXPECT_GE(p.f[0], TrackingCurve(p.f[1]) * (1 - 1e-4)) << "beyond the front at peak " << p.f[1];
    EXPECT_LE(p.f[0], TrackingCurve(p.f[1]) * 1.02) << "peak " << p.f[1];
  }
  // Both below the closed form's hypervolume, and close to it: NSGA-II's dense front closer than
  // the sweep's 8-point staircase.
  std::printf("hypervolume: closed form %.6f, epsilon_constraint %.6f, nsga2 %.6f\n", hv, e.hypervolume, g.hypervolume);
  for (const ParetoFront* f : {&e, &g}) EXPECT_LT(f->hypervolume, hv * (1 + 1e-6));
  EXPECT_GT(e.hypervolume, 0.85 * hv);
  EXPECT_GT(g.hypervolume, 0.95 * hv);
}

TEST(Pareto, BenchComparesTheMethodsByHypervolumeOnOneReference) {
  const Problem p = io::ParseProblem(TrackingFront("nsga2").dump(), ".");
  bench::MethodBenchOptions o;
  o.methods = {Algorithm::kLnCobyla};
  o.seeds = 2;
  o.budget = 640;
  const bench::MethodBenchResult r = bench::RunMethodBench(p, o);
  ASSERT_EQ(r.front_summary.size(), 2u);  // nsga2 (2 seeds), epsilon_constraint (1 run)
  EXPECT_EQ(r.front_reference_points.at("front"), (std::vector<double>{0.25, 11}));  // the design's
  ASSERT_EQ(r.front_runs.size(), 3u);
  const double hv = TrackingHypervolume();
  for (const auto& run : r.front_runs) {
    EXPECT_LT(run.hypervolume, hv * (1 + 1e-6));
    EXPECT_GT(run.hypervolume, 0.9 * hv) << ToString(run.algorithm) << " seed " << run.seed;
    std::printf("%s seed %d: hypervolume %.5f (closed form %.5f), %zu points, %ld evaluations\n",
                std::string(ToString(run.algorithm)).c_str(), static_cast<int>(run.seed), run.hypervolume, hv,
                run.front.points.size(), run.front.evaluations);
  }
  // NSGA-II's budget: 640 / 32 - 1 = 19 generations after the first: 32 x 20 + 1 evaluations.
  EXPECT_EQ(r.front_runs[0].front.evaluations, 32 * 20 + 1);
  EXPECT_NE(r.front_runs[0].hypervolume, r.front_runs[1].hypervolume);  // two seeds, two runs
}

TEST(Pareto, BadSpecsAreRefusedWithTheirPath) {
  auto refused = [](Json j, const std::string& path, const std::string& rule) {
    try {
      io::ParseProblem(j.dump(), ".");
      ADD_FAILURE() << "accepted; expected " << path;
    } catch (const io::ProblemError& e) {
      EXPECT_EQ(e.path(), path) << e.what();
      EXPECT_NE(std::string(e.what()).find(rule), std::string::npos) << e.what();
    }
  };
  Json j = DoubleIntegratorFront("nsga2");
  j["designs"][1]["population"] = 42;
  refused(j, "/designs/1/population", "multiple of 4");
  j = DoubleIntegratorFront("nsga2");
  j["designs"][1]["objectives"].erase(1);
  refused(j, "/designs/1/objectives", "2 or 3 metrics");
  j = DoubleIntegratorFront("epsilon_constraint");
  j["designs"][1]["objectives"].push_back({{"metric", "min_damping_ratio"}});
  refused(j, "/designs/1/objectives", "exactly 2 metrics");
  j = DoubleIntegratorFront("nsga2");
  j["designs"][1]["tuner"] = "LN_COBYLA";
  refused(j, "/designs/1/tuner", "only with");
  j = DoubleIntegratorFront("nsga2");
  j["designs"][1]["algorithm"] = "spea2";
  refused(j, "/designs/1/algorithm", "nsga2, epsilon_constraint");
  j = DoubleIntegratorFront("nsga2");
  j["designs"][1]["reference_point"] = {0};
  refused(j, "/designs/1/reference_point", "one number per objective");
}

}  // namespace
}  // namespace gaintune::tune
