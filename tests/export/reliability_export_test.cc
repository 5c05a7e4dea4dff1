// Issue 18, items 4 and 14: the export's sample time is checked against the check scenario's
// horizon before anything is allocated, and a fixed-point export says when its scales (taken from
// the check scenario) do not cover the problem's other scenarios or actuator limit; a check
// scenario whose signals are all zero is refused.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>

#include "gaintune/export/c_codegen.h"
#include "gaintune/export/discrete_controller.h"
#include "gaintune/export/fixed_point.h"
#include "gaintune/export/sampled_loop.h"
#include "test_util.h"

namespace gaintune {
namespace {

using exporting::FixedPointFormat;
using ::testing::AllOf;
using ::testing::HasSubstr;
using ::testing::ThrowsMessage;
using Json = nlohmann::json;

// A frozen copy of the paper's problem (10 s horizons), as tests/export/export_test.cc uses.
constexpr const char* kProblem = "tests/data/export_kubota.json";

Eigen::MatrixXd PaperK() { return (Eigen::MatrixXd(1, 5) << 250, 500, 300, 200, 150).finished(); }

exporting::DiscreteController Controller(const Problem& pr, double Ts) {
  exporting::DiscreteControllerOptions o;
  o.sample_time_s = Ts;
  return exporting::MakeDiscreteController(pr, "paper", PaperK(), o);
}

// ---- item 4: sample time against the horizon ----

TEST(ReliabilityExport, SampleTimeBoundsAreStated) {
  EXPECT_EQ(exporting::kMinSampledIntervals, 10);
  EXPECT_EQ(exporting::kMaxSampledSamples, io::LoaderLimits().max_samples);
}

TEST(ReliabilityExport, TinySampleTimeIsRefusedBeforeAllocating) {
  const Problem pr = testing::LoadProblem(kProblem);
  for (double Ts : {1e-9, 1e-6, 1.9e-6}) {
    EXPECT_THAT([&] { exporting::ChooseScenario(pr, "", Ts); },
                ThrowsMessage<std::invalid_argument>(AllOf(
                    HasSubstr("on scenario road_step (horizon 10 s)"), HasSubstr("more than the limit 5000000"),
                    HasSubstr("Ts >= 2e-06 s"))))
        << Ts;
  }
  // SimulateSampled itself refuses it at once (it used to allocate 2.5 GB at 1e-6 s, bad_alloc at 1e-9 s).
  const auto t0 = std::chrono::steady_clock::now();
  const exporting::DiscreteController c = Controller(pr, 1e-9);
  EXPECT_THROW(exporting::SimulateSampled(pr, c, exporting::ChooseScenario(pr, ""), {}), std::invalid_argument);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
}

TEST(ReliabilityExport, SampleTimeNearTheHorizonIsRefused) {
  const Problem pr = testing::LoadProblem(kProblem);
  for (double Ts : {20.0, 1e300, 10.0, 1.01}) {
    EXPECT_THAT([&] { exporting::ChooseScenario(pr, "actuator_step", Ts); },
                ThrowsMessage<std::invalid_argument>(AllOf(HasSubstr("on scenario actuator_step (horizon 10 s)"),
                                                           HasSubstr("sample periods, must be >= 10 (Ts <= 1 s)"))))
        << Ts;
  }
  // Before: 20 s simulated one sample and the check failed inside with "horizon_s = 0".
  const exporting::DiscreteController c = Controller(pr, 20);
  EXPECT_THROW(exporting::SimulateSampled(pr, c, *pr.FindScenario("road_step"), {}), std::invalid_argument);
  for (double bad : {0.0, -1.0, std::nan("")})
    EXPECT_THAT([&] { exporting::ChooseScenario(pr, "", bad); },
                ThrowsMessage<std::invalid_argument>(HasSubstr("must be > 0 and finite")));
}

TEST(ReliabilityExport, SampleTimesInsideTheBoundsAreAccepted) {
  const Problem pr = testing::LoadProblem(kProblem);
  for (double Ts : {2.1e-6, 1e-3, 0.05, 1.0})
    EXPECT_NO_THROW(exporting::ChooseScenario(pr, "", Ts)) << Ts;
  // The plant's fine grid (sub-steps of at most max_substep_s) is bounded too.
  exporting::SampledSimulationOptions o;
  o.max_substep_s = 1e-9;
  EXPECT_THAT([&] { exporting::CheckSampleTime(*pr.FindScenario("road_step"), 1e-3, o); },
              ThrowsMessage<std::invalid_argument>(HasSubstr("sub-steps of at most 1e-09 s")));
  const exporting::DiscreteController c = Controller(pr, 1.0);
  const exporting::SampledTrajectory tr = exporting::SimulateSampled(pr, c, *pr.FindScenario("road_step"), {});
  EXPECT_EQ(tr.num_samples(), 11);
}

// ---- item 14: fixed-point scales and zero signals ----

struct SampledRun {
  exporting::DiscreteController c;
  exporting::SampledTrajectory tr;
  exporting::SampledCheck check;
};

SampledRun Sampled(const Problem& pr, const std::string& scenario, double Ts = 1e-3) {
  SampledRun r;
  r.c = Controller(pr, Ts);
  const Scenario& sc = exporting::ChooseScenario(pr, scenario, Ts);
  r.tr = exporting::SimulateSampled(pr, r.c, sc, {});
  r.check = exporting::CheckSampledLoop(pr, r.c, PaperK(), sc, r.tr, {});
  return r;
}

std::string Joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& w : v) s += w + "\n";
  return s;
}

TEST(ReliabilityExport, SmallCheckScenarioWarnsThatFixedPointSaturates) {
  const Problem pr = testing::LoadProblem(kProblem);
  const SampledRun r = Sampled(pr, "actuator_step");
  exporting::CodegenOptions co;
  co.fixed_point = FixedPointFormat::kQ15;
  const exporting::FirmwareExport fw = exporting::GenerateFirmware(pr, r.c, r.tr, r.check, co);
  const std::string w = Joined(fw.warnings);
  // The 0.25 N actuator step sets u's full scale to 1/16 N; the 0.25 m road step needs 12.5 kN.
  EXPECT_THAT(w, HasSubstr("fixed point q15: actuator command control_force peaks at"));
  EXPECT_THAT(w, HasSubstr("on the check scenario actuator_step that sets its full scale 0.0625 N"));
  EXPECT_THAT(w, HasSubstr("the fixed-point controller saturates there"));
  EXPECT_THAT(w, HasSubstr("sensor suspension_deflection"));
  // The JSON twin keeps them.
  for (const auto& [name, content] : fw.files)
    if (name == fw.prefix + ".json") {
      EXPECT_EQ(Json::parse(content)["fixed_point"]["range_warnings"].size(), fw.warnings.size());
    }
  // Without fixed point nothing is scaled: no range warning.
  const exporting::FirmwareExport plain = exporting::GenerateFirmware(pr, r.c, r.tr, r.check, {});
  EXPECT_TRUE(plain.warnings.empty()) << Joined(plain.warnings);
}

TEST(ReliabilityExport, LargestScenarioGivesNoRangeWarning) {
  const Problem pr = testing::LoadProblem(kProblem);
  const SampledRun r = Sampled(pr, "road_step");
  exporting::CodegenOptions co;
  co.fixed_point = FixedPointFormat::kQ31;
  const exporting::FirmwareExport fw = exporting::GenerateFirmware(pr, r.c, r.tr, r.check, co);
  EXPECT_THAT(Joined(fw.warnings), ::testing::Not(HasSubstr("saturates"))) << Joined(fw.warnings);
}

TEST(ReliabilityExport, CheckFarBelowTheActuatorLimitWarns) {
  Json j = testing::ReadJson(kProblem);
  j["controller"]["max_force_N"] = Json::array({1e5});
  const Problem pr = io::ParseProblem(j.dump(), testing::SourcePath("tests/data"));
  const SampledRun r = Sampled(pr, "actuator_step");
  exporting::CodegenOptions co;
  co.fixed_point = FixedPointFormat::kQ15;
  const exporting::FirmwareExport fw = exporting::GenerateFirmware(pr, r.c, r.tr, r.check, co);
  EXPECT_THAT(Joined(fw.warnings), HasSubstr("less than 1/10 of max_force_N 100000 N"));
}

TEST(ReliabilityExport, ZeroSignalCheckScenarioIsRefused) {
  Json j = testing::ReadJson(kProblem);
  Json zero = j["scenarios"][0];
  zero["name"] = "flat_road";
  zero["input"] = Json::parse(R"({"type": "step", "amplitude": 0, "start_s": 0})");
  Json late = j["scenarios"][0];
  late["name"] = "late_step";
  late["input"] = Json::parse(R"({"type": "step", "amplitude": 0.25, "start_s": 5})");
  j["scenarios"].push_back(zero);
  j["scenarios"].push_back(late);
  const Problem pr = io::ParseProblem(j.dump(), testing::SourcePath("tests/data"));
  const SampledRun r = Sampled(pr, "flat_road");
  for (auto fx : {FixedPointFormat::kNone, FixedPointFormat::kQ15}) {
    exporting::CodegenOptions co;
    co.fixed_point = fx;
    EXPECT_THAT([&] { exporting::GenerateFirmware(pr, r.c, r.tr, r.check, co); },
                ThrowsMessage<std::invalid_argument>(AllOf(
                    HasSubstr("check scenario flat_road: every sensor value and actuator command"),
                    HasSubstr("choose a scenario with a nonzero input"))));
  }
  // Signals that start after the samples kept are refused too, with the option to raise.
  const SampledRun l = Sampled(pr, "late_step");
  exporting::CodegenOptions co;
  co.max_vector_samples = 1000;  // 1 s of the 10 s; the step comes at 5 s
  EXPECT_THAT([&] { exporting::GenerateFirmware(pr, l.c, l.tr, l.check, co); },
              ThrowsMessage<std::invalid_argument>(HasSubstr("raise CodegenOptions::max_vector_samples = 1000")));
  co.max_vector_samples = 20000;
  EXPECT_NO_THROW(exporting::GenerateFirmware(pr, l.c, l.tr, l.check, co));
}

}  // namespace
}  // namespace gaintune
