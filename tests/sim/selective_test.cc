// The selective exact path (OutputSelection: only the rows a tuning objective needs) against a
// closed form and against the full-state path on every input kind: steps, ramps, bumps with
// breakpoints off the grid, sinusoids, ISO 8608 profiles, pulses on the actuator, saturation
// (auto falls back to CVODE) and an unstable loop.
#include <gtest/gtest.h>

#include <cmath>

#include "gaintune/metrics/step_metrics.h"
#include "gaintune/road/profiles.h"
#include "gaintune/sim/closed_loop.h"
#include "gaintune/sim/simulator.h"
#include "test_util.h"

namespace gaintune {
namespace {

TEST(SelectiveExact, SecondOrderOvershootMatchesClosedForm) {
  // x'' + 2 zeta wn x' + wn^2 x = wn^2 s: overshoot 100 exp(-zeta pi / sqrt(1 - zeta^2)).
  const double zeta = 0.3, wn = 2 * M_PI;
  const plant::StateSpace p = testing::SecondOrderPlant(zeta, wn);
  const auto L = sim::BuildLoop(p, {}, Eigen::MatrixXd::Zero(1, 2), {sim::ChannelKind::kDisturbance, 0});
  sim::SimulationOptions o;
  o.horizon_s = 20;
  o.output_step_s = 1e-4;
  sim::Simulator simulator;
  sim::Trajectory tr;
  sim::OutputSelection sel;
  sel.rows = {0};
  ASSERT_TRUE(simulator.Simulate(L, road::StepInput(1.0, 0.0), o, &tr, &sel).ok);
  EXPECT_EQ(tr.Y.rows(), 1);
  EXPECT_EQ(tr.xi.size(), 0);  // no state trajectory in the selective path
  const auto m = metrics::ComputeOutputMetrics(tr.t, tr.Y.row(0).transpose(), 1.0, 1.0, {});
  EXPECT_NEAR(*m.overshoot_percent, 100 * std::exp(-zeta * M_PI / std::sqrt(1 - zeta * zeta)),
              100 * std::pow(wn * 1e-4, 2));
}

// Every scenario of a problem, paper-like gain: the selected rows (in a shuffled order) and U
// equal the full path's to rounding.
void CompareOnProblem(const std::string& file, const Eigen::MatrixXd& K) {
  const Problem pr = testing::LoadProblem(file);
  for (const auto& sc : pr.scenarios) {
    SCOPED_TRACE(file + " / " + sc.name);
    const auto L = sim::BuildLoop(pr.plant, pr.controller, K, sc.channel);
    sim::SimulationOptions o = sc.simulation;
    o.engine = sim::Engine::kExact;
    sim::Simulator full_sim, sel_sim;
    sim::Trajectory full, part;
    ASSERT_TRUE(full_sim.Simulate(L, sc.input, o, &full).ok);
    sim::OutputSelection sel;
    for (int r = L.num_rows() - 1; r >= 0; r -= 2) sel.rows.push_back(r);
    sel.control = true;
    // Twice: the second call reuses the cached exponentials and the grid.
    for (int pass = 0; pass < 2; ++pass) {
      ASSERT_TRUE(sel_sim.Simulate(L, sc.input, o, &part, &sel).ok);
      ASSERT_EQ(part.num_samples(), full.num_samples());
      EXPECT_EQ((part.t - full.t).cwiseAbs().maxCoeff(), 0.0);
      for (size_t i = 0; i < sel.rows.size(); ++i) {
        const int r = sel.rows[i];
        ASSERT_EQ(part.RowIndex(r), static_cast<int>(i));
        const double scale = std::max(full.Y.row(r).cwiseAbs().maxCoeff(), 1e-300);
        EXPECT_LE((part.Y.row(i) - full.Y.row(r)).cwiseAbs().maxCoeff() / scale, 1e-10)
            << "row " << L.row_names[r];
      }
      const double uscale = std::max(full.U.cwiseAbs().maxCoeff(), 1e-300);
      EXPECT_LE((part.U - full.U).cwiseAbs().maxCoeff() / uscale, 1e-10);
    }
  }
}

TEST(SelectiveExact, MatchesFullPathOnEveryKubotaScenario) {
  Eigen::MatrixXd K(1, 5);
  K << 250, 500, 300, 200, 150;
  CompareOnProblem("problems/kubota-m110x.json", K);
}

TEST(SelectiveExact, MatchesFullPathOnTheBus) {
  const Problem pr = testing::LoadProblem("problems/ctms-bus.json");
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(pr.plant.num_inputs(), pr.plant.num_states() + pr.controller.num_integrators());
  K(0, 0) = 1e3;  // any stabilising-or-not gain works: the comparison is engine against engine
  CompareOnProblem("problems/ctms-bus.json", K);
}

TEST(SelectiveExact, OffGridBreakpointsSinusoidsAndDerivativeTerms) {
  const Problem pr = testing::LoadProblem("problems/kubota-m110x.json");
  Eigen::MatrixXd K(1, 5);
  K << 250, 500, 300, 200, 150;
  // Breakpoints at 0.1234 s, 0.5555 s and 0.7777 s (off the 1 ms grid); from 0.7777 s a ramp plus a sine.
  road::Signal s = road::HalfSineBumpInput(0.05, 0.1234, 0.4321);
  std::vector<road::SignalPiece> pieces = s.pieces();
  road::SignalPiece sine;
  sine.start_s = 0.7777;
  sine.c0 = 0.01;
  sine.c1 = 0.02;
  sine.amplitude = 0.03;
  sine.omega = 7.0;
  sine.phase = 0.4;
  pieces.push_back(sine);
  const road::Signal input(pieces);
  const auto L = sim::BuildLoop(pr.plant, pr.controller, K, {sim::ChannelKind::kDisturbance, 0});
  sim::SimulationOptions o;
  o.horizon_s = 2.0;
  o.output_step_s = 1e-3;
  o.engine = sim::Engine::kExact;
  sim::Simulator a, b;
  sim::Trajectory full, part;
  ASSERT_TRUE(a.Simulate(L, input, o, &full).ok);
  sim::OutputSelection sel;
  for (int r = 0; r < L.num_rows(); ++r) sel.rows.push_back(r);
  ASSERT_TRUE(b.Simulate(L, input, o, &part, &sel).ok);
  ASSERT_GT((L.d1.array() != 0).count(), 0);  // some row has the s' feed-through
  for (int r = 0; r < L.num_rows(); ++r) {
    const double scale = std::max(full.Y.row(r).cwiseAbs().maxCoeff(), 1e-300);
    EXPECT_LE((part.Y.row(r) - full.Y.row(r)).cwiseAbs().maxCoeff() / scale, 1e-10) << L.row_names[r];
  }
  EXPECT_EQ(part.U.size(), 0);  // not asked, linear loop
}

TEST(SelectiveExact, SampledRoadStretchesMatchTheFullPathAtTheirEnds) {
  // A sampled road is taken in blocks of one-step pieces (the stretch path of SimulateRows).
  // Its ends: a quiet road until 0.1005 s (off the grid), knots on the grid every 1 ms from
  // 0.2 s to 1.2 s, constant after; and the same knots 0.3 ms off the grid (no stretch: partial
  // steps). Both against the full-state path, every row and the control.
  const Problem pr = testing::LoadProblem("problems/kubota-m110x.json");
  Eigen::MatrixXd K(1, 5);
  K << 250, 500, 300, 200, 150;
  const auto L = sim::BuildLoop(pr.plant, pr.controller, K, {sim::ChannelKind::kDisturbance, 0});
  for (const double offset : {0.0, 3e-4}) {
    SCOPED_TRACE("offset " + std::to_string(offset));
    std::vector<double> times = {0.0, 0.1005}, values = {0.0, 0.0};
    double v = 0;
    for (int k = 0; k <= 1000; ++k) {
      times.push_back(0.2 + 1e-3 * k + offset);
      values.push_back(v);
      v = 0.02 * std::sin(0.05 * k) + 0.003 * std::sin(1.3 * k);
    }
    const road::Signal input = road::PiecewiseLinearInput(times, values);
    sim::SimulationOptions o;
    o.horizon_s = 1.6;
    o.output_step_s = 1e-3;
    o.engine = sim::Engine::kExact;
    sim::Simulator a, b;
    sim::Trajectory full, part;
    ASSERT_TRUE(a.Simulate(L, input, o, &full).ok);
    sim::OutputSelection sel;
    for (int r = 0; r < L.num_rows(); ++r) sel.rows.push_back(r);
    sel.control = true;
    for (int pass = 0; pass < 2; ++pass) {  // the second reuses the cached blocks
      const auto st = b.Simulate(L, input, o, &part, &sel);
      ASSERT_TRUE(st.ok) << st.message;
      for (int r = 0; r < L.num_rows(); ++r) {
        const double scale = std::max(full.Y.row(r).cwiseAbs().maxCoeff(), 1e-300);
        EXPECT_LE((part.Y.row(r) - full.Y.row(r)).cwiseAbs().maxCoeff() / scale, 1e-11) << L.row_names[r];
      }
      const double uscale = std::max(full.U.cwiseAbs().maxCoeff(), 1e-300);
      EXPECT_LE((part.U - full.U).cwiseAbs().maxCoeff() / uscale, 1e-11);
    }
    // The road moved the loop: not a comparison of zeros.
    EXPECT_GT(full.Y.row(pr.roles.suspension_deflection).cwiseAbs().maxCoeff(), 1e-3);
  }
}

TEST(SelectiveExact, SaturatedLoopFallsBackToCvodeWithTheSameRows) {
  const Problem pr = testing::LoadProblem("problems/kubota-m110x.json");
  Eigen::MatrixXd K(1, 5);
  K << 250, 500, 300, 200, 150;
  sim::ControllerStructure cs = pr.controller;
  cs.max_force = Eigen::VectorXd::Constant(1, 5000.0);
  const Scenario* sc = pr.FindScenario("road_step");
  ASSERT_NE(sc, nullptr);
  const auto L = sim::BuildLoop(pr.plant, cs, K, sc->channel);
  sim::Simulator a, b;
  sim::Trajectory full, part;
  const auto sa = a.Simulate(L, sc->input, sc->simulation, &full);
  sim::OutputSelection sel;
  sel.rows = {2};
  const auto sb = b.Simulate(L, sc->input, sc->simulation, &part, &sel);
  ASSERT_TRUE(sa.ok && sb.ok);
  EXPECT_EQ(sa.engine, "cvode");
  EXPECT_EQ(sb.engine, "cvode");
  EXPECT_EQ(sa.saturation_switches, sb.saturation_switches);
  EXPECT_LE((part.Y.row(0) - full.Y.row(2)).cwiseAbs().maxCoeff(), 1e-12 * full.Y.row(2).cwiseAbs().maxCoeff());
  EXPECT_LE(part.U.cwiseAbs().maxCoeff(), 5000.0 * (1 + 1e-12));  // clamped, and present
}

TEST(SelectiveExact, UnstableLoopReportsTheSameFailure) {
  const Problem pr = testing::LoadProblem("problems/kubota-m110x.json");
  Eigen::MatrixXd K(1, 5);
  K << -2e5, 0, 0, 0, 0;  // positive feedback on the body: unstable
  const auto L = sim::BuildLoop(pr.plant, pr.controller, K, {sim::ChannelKind::kDisturbance, 0});
  sim::SimulationOptions o;
  o.horizon_s = 400;
  o.output_step_s = 1e-2;
  o.engine = sim::Engine::kExact;
  sim::Simulator a, b;
  sim::Trajectory full, part;
  const auto sa = a.Simulate(L, road::StepInput(0.25, 0.0), o, &full);
  sim::OutputSelection sel;
  sel.rows = {0, 2};
  const auto sb = b.Simulate(L, road::StepInput(0.25, 0.0), o, &part, &sel);
  ASSERT_FALSE(sa.ok);
  ASSERT_FALSE(sb.ok);
  EXPECT_EQ(sb.message, sa.message);
  // Within one block of the selective path (64 samples) of the full path's first bad sample.
  EXPECT_NEAR(sb.failed_at_s, sa.failed_at_s, 64 * o.output_step_s);
  EXPECT_TRUE(std::isnan(part.Y(0, part.num_samples() - 1)));
}

TEST(SelectiveExact, RejectsBadRows) {
  const Problem pr = testing::LoadProblem("problems/kubota-m110x.json");
  const auto L = sim::BuildLoop(pr.plant, pr.controller, Eigen::MatrixXd::Zero(1, 5), {sim::ChannelKind::kDisturbance, 0});
  sim::Simulator s;
  sim::Trajectory tr;
  sim::OutputSelection sel;
  sel.rows = {0, 99};
  EXPECT_THROW(s.Simulate(L, road::StepInput(0.1, 0.0), {}, &tr, &sel), std::invalid_argument);
  sel.rows = {1, 1};
  EXPECT_THROW(s.Simulate(L, road::StepInput(0.1, 0.0), {}, &tr, &sel), std::invalid_argument);
}

}  // namespace
}  // namespace gaintune
