// The paper's tractor (REFERENCE.md section 1) reproduced against the numbers checked there and
// against tests/data/paper_reference.py (SciPy, cross-checked by Octave in paper_reference.m).
#include <gtest/gtest.h>

#include "gaintune/core/evaluation.h"
#include "test_util.h"

namespace gaintune {
namespace {

using testing::LoadProblem;
using testing::ReadJson;
using testing::RelDiff;

// Reference metrics come from the same 1 ms grid and the same interpolation rule, so exact
// propagation agrees to rounding; 1e-7 leaves room for the SciPy/Octave spread (5.5e-9).
constexpr double kSameGridRelTol = 1e-7;

class PaperTest : public ::testing::Test {
 protected:
  void SetUp() override {
    problem_ = LoadProblem("problems/kubota-m110x.json");
    ref_ = ReadJson("tests/data/paper_reference.json");
  }
  DesignResult Run(const std::string& design, bool cross_check = false, double cross_check_rtol = 1e-6) {
    Evaluator ev(problem_);
    EvaluationOptions o;
    o.cross_check = cross_check;
    o.cross_check_rtol = cross_check_rtol;
    const auto* d = problem_.FindDesign(design);
    return ev.Evaluate(d->name, std::string(ToString(d->method)), d->K, o);
  }
  const ScenarioResult& Scenario(const DesignResult& d, const std::string& name) {
    for (const auto& s : d.scenarios)
      if (s.name == name) return s;
    throw std::runtime_error("no scenario " + name);
  }
  static const metrics::OutputMetrics& Output(const ScenarioResult& s, const std::string& name) {
    for (size_t i = 0; i < s.output_names.size(); ++i)
      if (s.output_names[i] == name) return s.outputs[i];
    throw std::runtime_error("no output " + name);
  }
  Problem problem_;
  nlohmann::json ref_;
};

TEST_F(PaperTest, OpenLoopPolesMatchReferenceToOneThousandth) {
  const auto d = Run("passive");
  // REFERENCE.md: -224.244, -31.145, -0.4406 +/- 8.9513i (sorted by real part).
  ASSERT_EQ(d.poles.poles.size(), 4u);
  EXPECT_NEAR(d.poles.poles[0].real(), -224.244, 1e-3);
  EXPECT_NEAR(d.poles.poles[1].real(), -31.145, 1e-3);
  EXPECT_NEAR(d.poles.poles[2].real(), -0.4406, 1e-3);
  EXPECT_NEAR(std::abs(d.poles.poles[2].imag()), 8.9513, 1e-3);
  EXPECT_NEAR(d.poles.poles[2].real(), d.poles.poles[3].real(), 1e-12);
  EXPECT_NEAR(d.poles.poles[2].imag(), -d.poles.poles[3].imag(), 1e-12);
}

TEST_F(PaperTest, PassiveActuatorStepOvershootAndSettling) {
  const auto d = Run("passive");
  const auto& y = Output(Scenario(d, "actuator_step"), "suspension_deflection");
  ASSERT_TRUE(y.overshoot_percent.has_value());
  EXPECT_NEAR(*y.overshoot_percent, 78.4, 0.1);  // paper Fig. 8 and REFERENCE.md
  ASSERT_TRUE(y.settling_step_relative.time().has_value());
  EXPECT_NEAR(*y.settling_step_relative.time(), 8.47, 0.01);
  // Final value is the model's steady state u / k1 (not the last sample).
  ASSERT_TRUE(y.final_value.has_value());
  EXPECT_NEAR(*y.final_value, 0.25 / 62000, 1e-15);
}

TEST_F(PaperTest, PassiveRoadStepPeakRelativeSettling) {
  const auto d = Run("passive");
  const auto& y = Output(Scenario(d, "road_step"), "suspension_deflection");
  ASSERT_TRUE(y.settling_peak_relative.time().has_value());
  EXPECT_NEAR(*y.settling_peak_relative.time(), 8.465, 0.01);
  EXPECT_EQ(*y.final_value, 0.0);
  EXPECT_FALSE(y.overshoot_percent.has_value()) << "y_final = 0: overshoot is undefined";
  EXPECT_EQ(y.settling_step_relative.status, metrics::SettlingStatus::kUndefined);
}

TEST_F(PaperTest, RoadStepStateJumpThroughTyreDamper) {
  Evaluator ev(problem_);
  EvaluationOptions o;
  o.keep_trajectories = true;
  const auto* d = problem_.FindDesign("passive");
  const auto r = ev.Evaluate(d->name, std::string(ToString(d->method)), d->K, o);
  const auto& tr = Scenario(r, "road_step").trajectory;
  const int iv = problem_.plant.OutputIndex("suspension_velocity");
  EXPECT_NEAR(tr.Y(iv, 0), -22500.0 / 90.0 * 0.25, 1e-12);  // y'(0+) = -(b2/M2) 0.25 = -62.5
}

TEST_F(PaperTest, PaperGainPolesAgreeWithScipy) {
  const auto d = Run("paper");
  const auto& refp = ref_["designs"]["paper"]["closed_loop_poles"];
  ASSERT_EQ(d.poles.poles.size(), refp.size());
  // Match each reference pole to the nearest computed one.
  for (const auto& p : refp) {
    const std::complex<double> z(p[0].get<double>(), p[1].get<double>());
    double best = 1e300;
    for (const auto& q : d.poles.poles) best = std::min(best, std::abs(q - z));
    EXPECT_LT(best / std::abs(z), 1e-9) << "pole " << z;
  }
  EXPECT_NEAR(d.poles.spectral_abscissa, ref_["designs"]["paper"]["spectral_abscissa"].get<double>(), 1e-10);
  EXPECT_NEAR(d.poles.spectral_abscissa, -0.0024, 1e-4);  // the slow pole of REFERENCE.md
}

TEST_F(PaperTest, MetricsAgreeWithScipyOnEveryScenario) {
  for (const std::string design : {"passive", "paper"}) {
    const auto d = Run(design);
    for (const std::string sc : {"road_step", "bump", "two_steps", "two_bumps", "actuator_step", "ramped_step"}) {
      const std::string ref_sc = sc == "ramped_step" ? "ramp_step" : sc;
      const auto& ro = ref_["designs"][design]["scenarios"][ref_sc]["outputs"];
      const auto& s = Scenario(d, sc);
      ASSERT_TRUE(s.status.ok) << design << "/" << sc;
      for (const std::string out : {"suspension_deflection", "body_displacement", "body_acceleration",
                                    "control_force", "dynamic_tyre_force"}) {
        const auto& r = ro[out];
        const auto& m = Output(s, out);
        const std::string where = design + "/" + sc + "/" + out;
        EXPECT_LT(RelDiff(m.peak, r["peak"].get<double>(), 1e-12), kSameGridRelTol) << where << " peak";
        EXPECT_LT(RelDiff(m.rms, r["rms"].get<double>(), 1e-12), kSameGridRelTol) << where << " rms";
        if (r["settling_time_peak_relative_2pct_s"].is_null()) {
          EXPECT_FALSE(m.settling_peak_relative.time().has_value()) << where;
        } else {
          ASSERT_TRUE(m.settling_peak_relative.time().has_value()) << where;
          EXPECT_NEAR(*m.settling_peak_relative.time(), r["settling_time_peak_relative_2pct_s"].get<double>(), 1e-6) << where;
        }
        if (!r["overshoot_percent"].is_null()) {
          ASSERT_TRUE(m.overshoot_percent.has_value()) << where;
          EXPECT_NEAR(*m.overshoot_percent, r["overshoot_percent"].get<double>(), 1e-5) << where;
        }
        if (r["rebound_percent"].is_null())  // no deviation from the final value at all
          EXPECT_EQ(m.rebound_percent, 0.0) << where;
        else
          EXPECT_NEAR(m.rebound_percent, r["rebound_percent"].get<double>(), 1e-5) << where;
      }
    }
  }
}

TEST_F(PaperTest, PaperClaimOf436SecondsIsNotWhatTheDefinitionsGive) {
  // The paper claims 4.36 s (Fig. 11). Peak-relative 2 % settling gives 4.289 s; no definition
  // gives 4.36 s (REFERENCE.md: "do not force it"). This pins the number we publish.
  const auto d = Run("paper");
  const auto& y = Output(Scenario(d, "road_step"), "suspension_deflection");
  EXPECT_NEAR(*y.settling_peak_relative.time(),
              ref_["paper_claim_4_36s"]["road_step_y_peak_relative_2pct_s"].get<double>(), 1e-6);
  EXPECT_GT(std::abs(*y.settling_peak_relative.time() - 4.36), 0.05);
}

TEST_F(PaperTest, CvodeAgreesWithExactEngineOnEveryLinearScenario) {
  // The requirement: the engines agree to 1e-6 relative on all metrics. With the CVODE
  // twin at the scenarios' rtol (1e-10) everywhere, the 30 s field road included.
  for (const std::string design : {"passive", "paper"}) {
    const auto d = Run(design, /*cross_check=*/true, /*cross_check_rtol=*/1e-10);
    for (const auto& s : d.scenarios) {
      ASSERT_TRUE(s.cross_check_max_rel_diff.has_value()) << design << "/" << s.name;
      EXPECT_EQ(s.cross_check_engine, "cvode");
      EXPECT_EQ(s.cross_check_rtol, 1e-10);
      EXPECT_LT(*s.cross_check_max_rel_diff, 1e-6) << design << "/" << s.name << " worst "
                                                   << s.cross_check_worst_metric;
    }
  }
}

TEST_F(PaperTest, TheFieldRoadsCrossCheckRunsAtItsOwnTolerance) {
  // By default (Problem::cross_check_rtol 1e-6) the sampled field road is checked at rtol 1e-6,
  // the other scenarios at theirs (1e-10): the field's metrics agree to about 1e-5, the rest
  // still to 1e-6.
  const auto d = Run("paper", /*cross_check=*/true);
  for (const auto& s : d.scenarios) {
    ASSERT_TRUE(s.cross_check_max_rel_diff.has_value()) << s.name;
    const bool sampled = s.name == "field";
    EXPECT_EQ(s.cross_check_rtol, sampled ? 1e-6 : 1e-10) << s.name;
    EXPECT_LT(*s.cross_check_max_rel_diff, sampled ? 1e-4 : 1e-6) << s.name << " worst " << s.cross_check_worst_metric;
  }
}

TEST_F(PaperTest, StationaryComfortMatchesSimulatedFieldRun) {
  // The Lyapunov a_w (white road velocity) and the simulated ISO 8608 road estimate the same
  // quantity; over 30 s of one random profile they agree to sampling error (a few percent).
  const auto d = Run("passive");
  ASSERT_EQ(d.stationary.size(), 1u);
  const auto& field = Scenario(d, "field");
  ASSERT_TRUE(field.comfort.has_value());
  ASSERT_TRUE(d.stationary[0].weighted_rms.has_value());
  EXPECT_LT(RelDiff(field.comfort->aw_rms, *d.stationary[0].weighted_rms), 0.15);
}

}  // namespace
}  // namespace gaintune
