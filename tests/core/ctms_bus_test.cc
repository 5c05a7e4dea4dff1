// The CTMS bus suspension (REFERENCE.md section 5) on its own state-space realisation, against
// tests/data/paper_reference.py's ctms_bus block (SciPy, cross-checked by Octave).
#include <gtest/gtest.h>

#include "gaintune/core/evaluation.h"
#include "test_util.h"

namespace gaintune {
namespace {

TEST(CtmsBus, PolesAndRoadStepMetricsMatchReference) {
  const Problem pr = testing::LoadProblem("problems/ctms-bus.json");
  const auto ref = testing::ReadJson("tests/data/paper_reference.json")["ctms_bus"];
  Evaluator ev(pr);
  const auto* d = pr.FindDesign("ctms");
  const auto r = ev.Evaluate(d->name, std::string(ToString(d->method)), d->K, {});
  for (const auto& p : ref["closed_loop_poles"]) {
    const std::complex<double> z(p[0].get<double>(), p[1].get<double>());
    double best = 1e300;
    for (const auto& q : r.poles.poles) best = std::min(best, std::abs(q - z));
    EXPECT_LT(best / std::abs(z), 1e-9) << z;
  }
  const auto& h = ref["horizons"]["10"];
  const auto& y = r.scenarios[0].outputs[0];  // Y1
  EXPECT_LT(testing::RelDiff(y.peak, h["peak_abs_Y1"].get<double>()), 1e-7);
  EXPECT_NEAR(y.peak_time_s, h["peak_time_s"].get<double>(), 1e-9);
  EXPECT_NEAR(*y.settling_peak_relative.time(), h["settling_time_peak_relative_2pct_s"].get<double>(), 1e-6);
  EXPECT_NEAR(*y.settling_absolute.time(), h["settling_time_absolute_5mm_s"].get<double>(), 1e-9);
  EXPECT_NEAR(*y.peak_over_input, h["peak_over_step"].get<double>(), 1e-7);
  // CTMS's own requirement: peak under 5 % of the 0.1 m step, settled within 5 s.
  EXPECT_LT(*y.peak_over_input, 0.05);
  EXPECT_LT(*y.settling_peak_relative.time(), 5.0);
}

}  // namespace
}  // namespace gaintune
