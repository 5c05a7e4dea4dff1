// Issue 18 item 2: every simulation has a total work bound (CVODE steps over the whole run and
// wall time), reported as a failed status with work_bound_reached, and a CVODE cross-check that
// cannot finish within its bound is skipped with a note instead of hanging.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>

#include <nlohmann/json.hpp>

#include "gaintune/core/evaluation.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/road/profiles.h"
#include "gaintune/sim/closed_loop.h"
#include "gaintune/sim/simulator.h"
#include "test_util.h"

namespace gaintune {
namespace {

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// x'' + 2 a x' + (a^2 + w^2) x = s: poles -a +/- i w.
sim::LoopModel Oscillator(double a, double w) {
  plant::StateSpace p;
  p.A.resize(2, 2);
  p.A << 0, 1, -(a * a + w * w), -2 * a;
  p.B.resize(2, 1);
  p.B << 0, 1;
  p.E.resize(2, 1);
  p.E << 0, 1;
  p.C.resize(1, 2);
  p.C << 1, 0;
  p.Complete();
  return sim::BuildLoop(p, sim::ControllerStructure{}, Eigen::MatrixXd::Zero(1, 2),
                        {sim::ChannelKind::kDisturbance, 0});
}

TEST(ReliabilityBounds, DefaultsAreDocumentedValues) {
  const sim::SimulationOptions o;
  EXPECT_EQ(o.max_total_steps, 1000000);
  EXPECT_EQ(o.max_steps_per_breakpoint, 100);
  EXPECT_EQ(o.max_wall_time_s, 60);
  // Three breakpoints inside a 10 s horizon (one at 0 and one past it do not count).
  std::vector<road::SignalPiece> pieces(5);
  for (int i = 0; i < 5; ++i) pieces[i].start_s = 3.0 * i;  // 0, 3, 6, 9, 12
  EXPECT_EQ(sim::CvodeStepBound(road::Signal(pieces), o), 1000000 + 100 * 3);
  sim::SimulationOptions bad;
  bad.max_total_steps = 0;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
  bad = {};
  bad.max_wall_time_s = 0;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
}

TEST(ReliabilityBounds, CvodeStopsAtItsTotalStepBound) {
  // w = 1e4 rad/s for 10 s: 1e5 radians, more steps than 1e4 at one step per radian, so the
  // bound must be reached; before the bound, CV_ONE_STEP made the per-call max_steps void.
  const auto L = Oscillator(1.5, 1e4);
  sim::SimulationOptions o;
  o.engine = sim::Engine::kCvode;
  o.max_total_steps = 10000;
  sim::CvodeSimulator cvode;
  sim::Trajectory tr;
  const auto t0 = std::chrono::steady_clock::now();
  const auto st = cvode.Simulate(L, road::StepInput(1.0, 0.0), o, &tr);
  EXPECT_LT(Seconds(t0), 5);
  EXPECT_FALSE(st.ok);
  EXPECT_TRUE(st.work_bound_reached);
  EXPECT_EQ(st.steps, 10000);
  EXPECT_NE(st.message.find("max_total_steps"), std::string::npos) << st.message;
  EXPECT_GT(st.failed_at_s, 0);
  EXPECT_LT(st.failed_at_s, o.horizon_s);
  // The trajectory is complete on its grid: samples after the stop are NaN, not stale.
  ASSERT_EQ(tr.Y.cols(), tr.num_samples());
  EXPECT_TRUE(std::isnan(tr.Y(0, tr.num_samples() - 1)));
  EXPECT_TRUE(std::isfinite(tr.Y(0, 1)));
}

TEST(ReliabilityBounds, CvodeStopsAtItsWallTimeBound) {
  // 1e6 rad/s for 10 s: at least 1e7 steps, far more than 0.2 s of CVODE.
  const auto L = Oscillator(1.5, 1e6);
  sim::SimulationOptions o;
  o.engine = sim::Engine::kCvode;
  o.max_total_steps = 1000000000;
  o.max_wall_time_s = 0.2;
  sim::CvodeSimulator cvode;
  sim::Trajectory tr;
  const auto t0 = std::chrono::steady_clock::now();
  const auto st = cvode.Simulate(L, road::StepInput(1.0, 0.0), o, &tr);
  EXPECT_LT(Seconds(t0), 3);
  EXPECT_FALSE(st.ok);
  EXPECT_TRUE(st.work_bound_reached);
  EXPECT_NE(st.message.find("max_wall_time_s"), std::string::npos) << st.message;
}

TEST(ReliabilityBounds, ExactEngineHonoursTheWallTimeBound) {
  // A bound far below the run: the exact engine stops with the same status.
  const auto L = Oscillator(1.5, 10);
  sim::SimulationOptions o;
  o.engine = sim::Engine::kExact;
  o.horizon_s = 3600;
  o.output_step_s = 1e-3;  // 3.6e6 samples, with a breakpoint at every sample (a sampled input)
  std::vector<road::SignalPiece> pieces(360000);
  for (size_t i = 0; i < pieces.size(); ++i) {
    pieces[i].start_s = 0.01 * static_cast<double>(i);
    pieces[i].c0 = (i % 2) ? 1.0 : 0.0;
  }
  o.max_wall_time_s = 1e-6;
  sim::ExactSimulator exact;
  sim::Trajectory tr;
  const auto st = exact.Simulate(L, road::Signal(pieces), o, &tr);
  EXPECT_FALSE(st.ok);
  EXPECT_TRUE(st.work_bound_reached);
  EXPECT_NE(st.message.find("max_wall_time_s"), std::string::npos) << st.message;
}

TEST(ReliabilityBounds, StepEstimateFollowsTheFastestOscillation) {
  sim::SimulationOptions o;  // horizon 10 s, rtol 1e-10
  // Poles -a +/- i w: the mode lasts min(T, ln(1/rtol) / a) at one step per radian.
  {
    const double a = 1.5, w = 1e4;
    const double expected = w * std::min(o.horizon_s, std::log(1e10) / a);
    EXPECT_NEAR(sim::CvodeStepEstimate(Oscillator(a, w), road::StepInput(1.0, 0.0), o), expected, 1e-6 * expected);
  }
  {
    const double a = 100, w = 1e4;  // decays in 0.23 s
    const double expected = w * std::log(1e10) / a;
    EXPECT_NEAR(sim::CvodeStepEstimate(Oscillator(a, w), road::StepInput(1.0, 0.0), o), expected, 1e-6 * expected);
  }
  // A stiff real mode (-1e15) costs BDF no resolution: no steps from it.
  plant::StateSpace p;
  p.A.resize(2, 2);
  p.A << -1e15, 0, 1, -1;
  p.B = Eigen::MatrixXd::Constant(2, 1, 0);
  p.B(0, 0) = 1;
  p.E = p.B;
  p.C.resize(1, 2);
  p.C << 0, 1;
  p.Complete();
  const auto stiff = sim::BuildLoop(p, sim::ControllerStructure{}, Eigen::MatrixXd::Zero(1, 2),
                                    {sim::ChannelKind::kDisturbance, 0});
  EXPECT_EQ(sim::CvodeStepEstimate(stiff, road::StepInput(1.0, 0.0), o), 0);
  // A sine input costs w T whatever the loop's response (x' = -x + s: the response to 1e15 Hz is
  // 1.6e-16, below atol, and CVODE still resolves it); one that starts at 4 s of 10 costs w 6 s.
  plant::StateSpace f;
  f.A = Eigen::MatrixXd::Constant(1, 1, -1);
  f.B = Eigen::MatrixXd::Constant(1, 1, 1);
  f.E = Eigen::MatrixXd::Constant(1, 1, 1);
  f.C = Eigen::MatrixXd::Constant(1, 1, 1);
  f.Complete();
  const auto first = sim::BuildLoop(f, sim::ControllerStructure{}, Eigen::MatrixXd::Zero(1, 1),
                                    {sim::ChannelKind::kDisturbance, 0});
  const double w = 2 * M_PI * 1e3;
  EXPECT_NEAR(sim::CvodeStepEstimate(first, road::SineInput(1.0, 1e3, 0.0, 0.0, 0.0), o), w * o.horizon_s, 1e-6 * w);
  EXPECT_NEAR(sim::CvodeStepEstimate(first, road::SineInput(1.0, 1e3, 0.0, 4.0, 0.0), o), w * 6, 1e-6 * w);
  EXPECT_NEAR(sim::CvodeStepEstimate(first, road::SineInput(1.0, 1e15, 0.0, 0.0, 0.0), o), 2 * M_PI * 1e16,
              1e-6 * 2 * M_PI * 1e16);
}

// The problem files of the issue: every one must be simulated in seconds with its cross-check
// run, stopped at a bound, or refused up front, and the reason written.
struct StiffCase {
  const char* file;
  double max_seconds;
};

class StiffProblems : public ::testing::TestWithParam<StiffCase> {};

TEST_P(StiffProblems, SimulateFinishesWithinSecondsAndNotesASkippedCrossCheck) {
  const auto c = GetParam();
  const Problem pr = testing::LoadProblem(std::string("tests/bad_inputs/") + c.file);
  ASSERT_TRUE(pr.cross_check);
  Evaluator ev(pr);
  EvaluationOptions opt;
  opt.cross_check = true;
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& d : pr.designs) {
    const DesignResult r = ev.Evaluate(d.name, "given", d.K, opt);
    ASSERT_TRUE(r.error.empty()) << r.error;
    for (const auto& s : r.scenarios) {
      EXPECT_TRUE(s.status.ok) << s.status.message;  // the exact engine does the work
      EXPECT_EQ(s.cross_check_engine, "cvode");
      // Either the cross-check ran and agrees, or it says why it did not.
      if (s.cross_check_max_rel_diff) {
        EXPECT_TRUE(s.cross_check_note.empty()) << s.cross_check_note;
      } else {
        EXPECT_EQ(s.cross_check_note.rfind("skipped: ", 0), 0u) << s.cross_check_note;
      }
    }
  }
  EXPECT_LT(Seconds(t0), c.max_seconds) << c.file;
}

INSTANTIATE_TEST_SUITE_P(Issue18, StiffProblems,
                         ::testing::Values(StiffCase{"r18_sim_stiff_entry_1e15.json", 20},
                                           StiffCase{"r18_sim_sine_1e15_Hz.json", 20},
                                           StiffCase{"r18_sim_oscillator_1e8.json", 20},
                                           StiffCase{"r18_sim_oscillator_1e10.json", 20},
                                           StiffCase{"r18_sim_oscillator_1e12.json", 20}));

TEST(ReliabilityBounds, HopelessCrossCheckIsRefusedUpFront) {
  // w = 1e6 rad/s for 10 s: at least 1e7 steps, ten times the default bound: refused without
  // running (well under a second).
  const Problem pr = testing::LoadProblem("tests/bad_inputs/r18_sim_oscillator_1e12.json");
  Evaluator ev(pr);
  EvaluationOptions opt;
  opt.cross_check = true;
  const auto t0 = std::chrono::steady_clock::now();
  const DesignResult r = ev.Evaluate(pr.designs[0].name, "given", pr.designs[0].K, opt);
  EXPECT_LT(Seconds(t0), 2);
  ASSERT_EQ(r.scenarios.size(), 1u);
  const auto& s = r.scenarios[0];
  EXPECT_FALSE(s.cross_check_max_rel_diff);
  EXPECT_NE(s.cross_check_note.find("max_total_steps"), std::string::npos) << s.cross_check_note;
}

}  // namespace
}  // namespace gaintune
