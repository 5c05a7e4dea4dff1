// Issue 18 item 11: a scenario whose simulation failed has no metrics: null in result.json (and
// NaN in memory), not the 0.0 of an empty OutputMetrics.
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>

#include <nlohmann/json.hpp>

#include "gaintune/core/evaluation.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/io/result_file.h"

namespace gaintune {
namespace {

// x' = 100 x + u + d, K = 0: x = (e^{100 t} - 1) / 100 overflows (DBL_MAX) at t = ln(100 DBL_MAX) / 100 = 7.144 s < 10 s.
const char* kOverflow = R"({
  "name": "overflow",
  "plant": {"type": "state_space", "A": [[100]], "B": [[1]], "E": [[1]], "C": [[1]],
            "output_names": ["y"], "disturbance_names": ["road"]},
  "simulation": {"cross_check": false},
  "scenarios": [{"name": "step", "channel": "road", "input": {"type": "step", "amplitude": 1}}],
  "designs": [{"name": "open_loop", "K": [[0]]}]
})";

TEST(ReliabilityFailedMetrics, FailedScenarioHasNoNumbers) {
  const Problem pr = io::ParseProblem(kOverflow, ".");
  Evaluator ev(pr);
  EvaluationOptions opt;
  opt.keep_trajectories = true;
  const DesignResult d = ev.Evaluate("open_loop", "given", pr.designs[0].K, opt);
  ASSERT_EQ(d.scenarios.size(), 1u);
  const ScenarioResult& s = d.scenarios[0];
  ASSERT_FALSE(s.status.ok);
  EXPECT_NEAR(s.status.failed_at_s, (std::log(DBL_MAX) + std::log(100.0)) / 100, 0.01) << s.status.message;
  ASSERT_EQ(s.outputs.size(), 1u);
  EXPECT_FALSE(s.output_computed[0]);
  EXPECT_TRUE(std::isnan(s.outputs[0].peak));
  EXPECT_TRUE(std::isnan(s.outputs[0].rebound_percent));
  EXPECT_TRUE(std::isnan(s.outputs[0].rms));
  EXPECT_FALSE(s.outputs[0].final_value);
  EXPECT_TRUE(FlattenMetrics(s).empty());

  const auto j = nlohmann::json::parse(io::ResultJson(pr, {d}, io::RunInfo{"simulate", {}}));
  const auto& js = j["designs"][0]["scenarios"]["step"];
  EXPECT_EQ(js["status"], "failed");
  const auto& y = js["outputs"]["y"];
  for (const char* key : {"peak", "peak_time_s", "rebound_percent", "rms", "settling_time_s", "final_value",
                          "overshoot_percent", "peak_over_input"})
    EXPECT_TRUE(y[key].is_null()) << key << " = " << y[key];
  EXPECT_TRUE(js["peak_control_N"].is_null());

  // The CSV has a row per sample, finite before the overflow and NaN after it.
  const std::string csv = io::TrajectoryCsv(pr, s);
  EXPECT_NE(csv.find("\n1,1,"), std::string::npos);  // t = 1 s: y = (e^100 - 1) / 100, finite
  EXPECT_NE(csv.find("\n9,1,nan"), std::string::npos);
}

}  // namespace
}  // namespace gaintune
