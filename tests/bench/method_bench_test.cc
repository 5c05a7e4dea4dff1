// The method benchmark (gaintune bench) on the tracking problem, whose optimum is known in closed
// form (tests/data/tracking_problem.json): k1 = k2 = 1, i.e. wn = 1, zeta = 1/2, with
// rms(e) = sqrt(ISE / T), ISE = (1 + 4 zeta^2) / (4 zeta wn) = 1, T = 40 s, and a rebound of e
// (the overshoot past 0 of an underdamped response from e(0+) = -1) of
// 100 exp(-zeta pi / sqrt(1 - zeta^2)) = 16.30 %.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "gaintune/bench/method_bench.h"
#include "gaintune/io/problem_file.h"
#include "test_util.h"

namespace gaintune::bench {
namespace {

namespace fs = std::filesystem;

Problem Tracking() {
  auto j = testing::TrackingProblem();
  j["designs"].push_back({{"name", "tuned"}, {"method", "tune"}, {"algorithm", "LN_COBYLA"}, {"start", "start"},
                          {"bound_factor", 20}, {"xtol_rel", 1e-8}});
  j["simulation"]["cross_check"] = false;
  return io::ParseProblem(j.dump(), ".");
}

TEST(MethodBench, FindsTheKnownOptimumAndReportsEveryColumn) {
  const Problem p = Tracking();
  MethodBenchOptions o;
  o.methods = {Algorithm::kLnCobyla, Algorithm::kGnCrs2Lm, Algorithm::kGtNelderMead};
  o.seeds = 2;
  o.budget = 400;
  const MethodBenchResult r = RunMethodBench(p, o);
  EXPECT_EQ(r.start_design, "start");
  ASSERT_EQ(r.summary.size(), 3u);
  EXPECT_EQ(r.runs.size(), 1u + 2u + 1u);  // the stochastic method runs once per seed
  const double optimum = std::sqrt(1.0 / 40.0);
  EXPECT_NEAR(r.best_objective, optimum, 2e-3 * optimum);
  for (const auto& s : r.summary) {
    SCOPED_TRACE(std::string(ToString(s.method)));
    EXPECT_EQ(s.runs, s.method == Algorithm::kGnCrs2Lm ? 2 : 1);
    ASSERT_GT(s.feasible_runs, 0);
    EXPECT_LE(s.min_objective, s.median_objective);
    EXPECT_LE(s.median_objective, s.max_objective);
    EXPECT_GE(s.min_objective, optimum * (1 - 1e-3));  // nothing beats the closed-form optimum
    EXPECT_GT(s.median_wall_time_s, 0);
  }
  // The best run comes within 1 % of the best objective by construction, and says when.
  bool someone = false;
  for (const auto& run : r.runs) {
    if (!run.evaluations_to_1_percent) continue;
    someone = true;
    EXPECT_GE(*run.evaluations_to_1_percent, 1);
    EXPECT_LE(*run.evaluations_to_1_percent, run.result.evaluations);
  }
  EXPECT_TRUE(someone);
  // COBYLA's answer: near k = (1, 1), so its step metrics are the closed form's.
  const MethodRun& cobyla = r.runs[0];
  ASSERT_EQ(ToString(cobyla.method), "LN_COBYLA");
  EXPECT_NEAR(cobyla.rebound_percent, 100 * std::exp(-0.5 * M_PI / std::sqrt(0.75)), 0.6);
  EXPECT_TRUE(std::isnan(cobyla.overshoot_percent));  // the final value of e is 0: undefined
  EXPECT_GT(cobyla.settling_time_s, 5.0);  // 2 % of the peak under the envelope e^{-t/2} / 0.866
  EXPECT_LT(cobyla.settling_time_s, 8.2);
  // The closed-form designs of the problem are reference rows.
  ASSERT_EQ(r.references.size(), 1u);
  EXPECT_EQ(r.references[0].design, "start");
}

TEST(MethodBench, RefusesBadOptions) {
  const Problem p = Tracking();
  MethodBenchOptions o;
  o.budget = 0;
  EXPECT_THROW(RunMethodBench(p, o), std::invalid_argument);
  o = MethodBenchOptions{};
  o.start = "tuned";  // a tuner is not a start
  EXPECT_THROW(RunMethodBench(p, o), std::invalid_argument);
}

TEST(BenchCommand, WritesJsonMarkdownAndPlot) {
  const fs::path dir = fs::path(::testing::TempDir()) / "gaintune_bench_cli";
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto j = testing::TrackingProblem();
  j["simulation"]["cross_check"] = false;
  std::ofstream(dir / "p.json") << j.dump(2);
  const std::string cli = GAINTUNE_CLI;
  const auto r = testing::RunCommand(cli + " bench " + (dir / "p.json").string() +
                                     " --methods LN_COBYLA GT_NELDERMEAD --budget 150 --no-micro --start start --out " +
                                     (dir / "out").string());
  ASSERT_EQ(r.code, 0) << r.text;
  const auto b = testing::ReadJsonFile((dir / "out" / "bench.json").string());
  ASSERT_EQ(b["methods"].size(), 2u);
  for (const auto& m : b["methods"]) {
    EXPECT_TRUE(m.contains("median_objective"));
    EXPECT_TRUE(m.contains("median_overshoot_percent"));
    EXPECT_TRUE(m.contains("median_evaluations_to_1_percent"));
  }
  std::ifstream md(dir / "out" / "bench.md");
  std::stringstream ss;
  ss << md.rdbuf();
  EXPECT_NE(ss.str().find("| method | runs (feasible) | objective median [min, max] | settling s | overshoot % |"),
            std::string::npos);
  // Bad input: exit 2, nothing written.
  const auto bad = testing::RunCommand(cli + " bench " + (dir / "p.json").string() + " --methods NOPE --no-micro --out " +
                                       (dir / "bad").string());
  EXPECT_EQ(bad.code, 2) << bad.text;
  EXPECT_FALSE(fs::exists(dir / "bad"));
}

}  // namespace
}  // namespace gaintune::bench
