// The quarter car's force elements (tyre lift-off, bump stops; plant::ClipElement) on CVODE with
// root finding, against an independent hybrid simulation in SciPy (tests/data/elements_reference.py:
// solve_ivp Radau at rtol 1e-10 restarted at every mode switch, its output committed as
// elements_reference.json), and the loop structure: a loop whose elements stay within their
// bounds is its linear model, on both engines.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "gaintune/core/evaluation.h"
#include "gaintune/io/problem_file.h"
#include "test_util.h"

namespace gaintune {
namespace {

using Json = nlohmann::json;
using testing::ReadJson;
using testing::LoadError;

// The problem of one reference case: the paper's quarter car with the case's elements, gain,
// limit and road.
Json CaseProblem(const Json& c) {
  Json plant = testing::PaperQuarterCarPlant();  // the seed's parameters, b2 = 22.5 kN s/m
  plant["tyre_lift_off"] = c.at("tyre_lift_off");
  if (!c.at("bump_stop").is_null()) plant["bump_stop"] = c.at("bump_stop");
  Json controller = Json::object();
  if (!c.at("max_force_N").is_null()) controller["max_force_N"] = {c.at("max_force_N")};
  Json input = c.at("road");
  input["start_s"] = 0;
  return {{"name", c.at("name")},
          {"plant", plant},
          {"controller", controller},
          {"simulation", {{"horizon_s", c.at("horizon_s")}, {"output_step_s", 0.001}}},
          {"scenarios", {{{"name", "road"}, {"channel", "road"}, {"input", input}}}},
          {"designs", {{{"name", "k"}, {"K", {c.at("K")}}}}}};
}



TEST(ForceElements, CvodeMatchesTheScipyHybridReference) {
  const Json ref = ReadJson("tests/data/elements_reference.json");
  ASSERT_EQ(ref.at("cases").size(), 3u);
  for (const Json& c : ref.at("cases")) {
    SCOPED_TRACE(c.at("name").get<std::string>());
    const testing::DesignRun run = testing::EvaluateDesignK(CaseProblem(c));
    const plant::StateSpace& P = run.problem.plant;
    ASSERT_TRUE(run.design.error.empty()) << run.design.error;
    const ScenarioResult& r = run.design.scenarios.at(0);
    ASSERT_TRUE(r.status.ok) << r.status.message;
    EXPECT_EQ(r.status.engine, "cvode");
    // Every switch of the reference is a root CVODE found (one restart each).
    const std::vector<int> events =
        testing::CountReferenceEvents(c.at("events"), 2, [](const std::string& el) { return el == "actuator"; });
    EXPECT_EQ(r.status.element_switches, events[0]);
    EXPECT_EQ(r.status.saturation_switches, events[1]);

    const sim::Trajectory& tr = r.trajectory;
    const double Fs = 790 * 9.80665;
    const int xs = P.OutputIndex("body_displacement"), xw = P.OutputIndex("wheel_displacement");
    const int y = P.OutputIndex("suspension_deflection"), ft = P.OutputIndex("dynamic_tyre_force");
    const int u = P.OutputIndex("control_force");
    // Tolerances: 1e-6 of each signal's range (both engines run at rtol 1e-10; what remains is
    // where each puts a switch, a few 1e-9 s apart, times the slope there).
    const double tol_x = 1e-6 * testing::MaxAbsOf(c.at("xw")), tol_f = 1e-6 * testing::MaxAbsOf(c.at("contact_force_N"));
    const double tol_u = 1e-6 * std::max(1.0, testing::MaxAbsOf(c.at("u_N")));
    const auto& t = c.at("t");
    auto row = [&](int r0, double offset) { return [&tr, r0, offset](int k) { return offset + tr.Y(r0, k); }; };
    EXPECT_LE(testing::WorstOnReferenceSamples(tr, t, c.at("xs"), row(xs, 0)), tol_x) << "xs";
    EXPECT_LE(testing::WorstOnReferenceSamples(tr, t, c.at("xw"), row(xw, 0)), tol_x) << "xw";
    EXPECT_LE(testing::WorstOnReferenceSamples(tr, t, c.at("y"), row(y, 0)), tol_x) << "y";
    EXPECT_LE(testing::WorstOnReferenceSamples(tr, t, c.at("contact_force_N"), row(ft, Fs)), tol_f) << "contact force";
    EXPECT_LE(testing::WorstOnReferenceSamples(tr, t, c.at("u_N"), row(u, 0)), tol_u) << "u";
    // The contact force never pulls.
    EXPECT_GE(Fs + tr.Y.row(ft).minCoeff(), c.at("tyre_lift_off").get<bool>() ? -1e-9 : -INFINITY);
    ASSERT_TRUE(r.min_tyre_load_N && r.airborne_time_s);
    EXPECT_NEAR(*r.min_tyre_load_N, c.at("min_contact_force_N").get<double>(), tol_f);
    // Airborne time: with lift-off, between CVODE's located switches, against the reference's
    // event times (1e-7 s per switch); without it, from the 1 ms samples of the load (linear
    // between samples), within one output step of the exact value where the load jumps (the
    // ramp's end, where r' drops and b2 r' with it) and 1e-5 s per crossing.
    const bool lift = c.at("tyre_lift_off").get<bool>();
    EXPECT_NEAR(*r.airborne_time_s, c.at("airborne_time_s").get<double>(),
                lift ? 1e-7 * static_cast<double>(c.at("events").size()) : 1e-3 + 6e-5);
    // Time on the stop, between the located switches: 1e-7 s per switch.
    if (c.at("bump_stop").is_null()) {
      EXPECT_FALSE(r.time_on_stop_s);
    } else {
      ASSERT_TRUE(r.time_on_stop_s);
      EXPECT_NEAR(*r.time_on_stop_s, c.at("time_on_stop_s").get<double>(),
                  1e-7 * static_cast<double>(c.at("events").size()));
    }
    ASSERT_TRUE(r.max_suspension_travel_m);
    EXPECT_NEAR(*r.max_suspension_travel_m, c.at("max_abs_deflection_m").get<double>(), tol_x);
  }
}

TEST(ForceElements, WithinTheirBoundsTheLoopIsItsLinearModelOnBothEngines) {
  // A 1 mm ramped step: the wheel keeps its contact and the suspension stays off its 5 cm stops.
  Json c = ReadJson("tests/data/elements_reference.json").at("cases").at(1);
  c["road"] = {{"type", "ramp_step"}, {"amplitude", 0.001}, {"rise_time_s", 0.05}};
  c["max_force_N"] = nullptr;
  const testing::DesignRun exact = testing::EvaluateDesignK(CaseProblem(c), sim::Engine::kAuto);
  const testing::DesignRun cvode = testing::EvaluateDesignK(CaseProblem(c), sim::Engine::kCvode);
  Json linear_case = c;
  linear_case["tyre_lift_off"] = false;
  linear_case["bump_stop"] = nullptr;
  const testing::DesignRun linear = testing::EvaluateDesignK(CaseProblem(linear_case), sim::Engine::kAuto);
  const ScenarioResult &a = exact.design.scenarios.at(0), &b = cvode.design.scenarios.at(0),
                       &l = linear.design.scenarios.at(0);
  ASSERT_TRUE(a.status.ok && b.status.ok && l.status.ok);
  EXPECT_EQ(a.status.engine, "exact");  // no element reached its bound: no CVODE fallback
  EXPECT_EQ(b.status.engine, "cvode");
  EXPECT_EQ(b.status.element_switches, 0);
  const int q = exact.problem.plant.num_outputs();
  // The linear plant's outputs on the exact engine to rounding (the corrections are exactly 0;
  // the rows are summed in another order).
  const double scale = l.trajectory.Y.topRows(q).cwiseAbs().maxCoeff();
  EXPECT_LT((a.trajectory.Y.topRows(q) - l.trajectory.Y.topRows(q)).cwiseAbs().maxCoeff(), 1e-14 * scale);
  EXPECT_LT((b.trajectory.Y.topRows(q) - l.trajectory.Y.topRows(q)).cwiseAbs().maxCoeff(), 1e-7 * scale);
  EXPECT_EQ(*a.airborne_time_s, 0.0);
}

TEST(ForceElements, ExactEngineRefusesALoopWhoseElementReachesItsBound) {
  const Json c = ReadJson("tests/data/elements_reference.json").at("cases").at(0);
  const testing::DesignRun run = testing::EvaluateDesignK(CaseProblem(c), sim::Engine::kExact);
  const ScenarioResult& r = run.design.scenarios.at(0);
  EXPECT_FALSE(r.status.ok);
  EXPECT_NE(r.status.message.find("the bound of force element tyre_contact is reached"), std::string::npos)
      << r.status.message;
}

TEST(ForceElements, LoaderRefusals) {
  const Json c = ReadJson("tests/data/elements_reference.json").at("cases").at(1);
  Json j = CaseProblem(c);
  j["plant"]["bump_stop"] = {{"stiffness_N_per_m", 1e6}};
  EXPECT_NE(LoadError(j).find("/plant/bump_stop"), std::string::npos) << LoadError(j);
  EXPECT_NE(LoadError(j).find("compression_m"), std::string::npos) << LoadError(j);
  j = CaseProblem(c);
  j["plant"]["bump_stop"]["stiffness_N_per_m"] = -1;
  EXPECT_NE(LoadError(j).find("/plant/bump_stop/stiffness_N_per_m"), std::string::npos) << LoadError(j);
  j = CaseProblem(c);
  j["plant"]["tyre_lift_off"] = "yes";
  EXPECT_NE(LoadError(j).find("/plant/tyre_lift_off"), std::string::npos) << LoadError(j);
  // Ipopt differentiates the linear loop: refused on a plant with elements.
  j = CaseProblem(c);
  j["requirements"] = {{"objective", {{{"metric", "settling_time_s"}, {"output", "body_displacement"}, {"scenario", "road"}}}}};
  j["designs"].push_back({{"name", "t"}, {"method", "tune"}, {"algorithm", "ipopt"}, {"start", "k"}});
  const std::string m = LoadError(j);
  EXPECT_NE(m.find("/designs/1/algorithm"), std::string::npos) << m;
  EXPECT_NE(m.find("tyre_lift_off"), std::string::npos) << m;
}

// A lagged, rate-limited actuator on its own (K = 0, a force step u_ext = A on the actuator
// channel): F' = min(R, (A - F) / tau) from F = 0 has the closed form
//   F = R t                                   for t <= t1 = (A - R tau) / R   (on the rate limit),
//   F = A - R tau e^(-(t - t1) / tau)         after (the lag),
// read off the plant's control_force output (the force on the plant is F, not the command).
TEST(ActuatorDynamics, LaggedRateLimitedForceStepMatchesTheClosedForm) {
  constexpr double kA = 1000, kTau = 0.02, kR = 20000;  // A / tau = 50 kN/s > R: the limit binds
  Json c = ReadJson("tests/data/elements_reference.json").at("cases").at(0);
  Json j = CaseProblem(c);
  j["plant"]["tyre_lift_off"] = false;
  j["controller"] = {{"actuator", {{"time_constant_s", kTau}, {"max_rate_N_per_s", kR}}}};
  j["scenarios"] = {{{"name", "road"}, {"channel", "control_force"}, {"input", {{"type", "step"}, {"amplitude", kA}}}}};
  j["simulation"]["horizon_s"] = 0.5;
  j["designs"][0]["K"] = {{0, 0, 0, 0}};
  const testing::DesignRun run = testing::EvaluateDesignK(j);
  const ScenarioResult& r = run.design.scenarios.at(0);
  ASSERT_TRUE(r.status.ok) << r.status.message;
  EXPECT_EQ(r.status.engine, "cvode");
  EXPECT_EQ(r.status.element_switches, 1);  // starts on the rate limit (its initial mode), leaves it at t1
  const int f = run.problem.plant.OutputIndex("control_force");
  const double t1 = (kA - kR * kTau) / kR;
  double worst = 0;
  for (int k = 0; k < r.trajectory.num_samples(); ++k) {
    const double t = r.trajectory.t(k);
    const double exact = t <= t1 ? kR * t : kA - kR * kTau * std::exp(-(t - t1) / kTau);
    worst = std::max(worst, std::abs(r.trajectory.Y(f, k) - exact));
  }
  EXPECT_LT(worst, 1e-6 * kA);
  // The command is the step itself: peak_control_N reads the command, which the limit bounds.
  EXPECT_NEAR(r.peak_control_N(0), kA, 1e-9);
  // On the limit from 0 to t1, at rate R; after it the rate (A - F) / tau = R e^(-(t - t1) / tau).
  ASSERT_TRUE(r.time_at_rate_limit_s && r.peak_force_rate_N_per_s);
  EXPECT_NEAR(*r.time_at_rate_limit_s, t1, 1e-9);
  EXPECT_NEAR(*r.peak_force_rate_N_per_s, kR, 1e-9 * kR);
  // The loader refuses the rate metrics without a rate limit.
  j["requirements"] = {{"objective", {{{"metric", "time_at_rate_limit_s"}, {"scenario", "road"}}}}};
  EXPECT_EQ(LoadError(j), "");
  j["controller"]["actuator"].erase("max_rate_N_per_s");
  EXPECT_NE(LoadError(j).find("needs a force rate limit"), std::string::npos) << LoadError(j);
}

TEST(ActuatorDynamics, LagAddsItsPoleAndLoaderChecks) {
  // The passive quarter car with a 20 ms lag: the loop's poles are the plant's and -1 / tau.
  Json c = ReadJson("tests/data/elements_reference.json").at("cases").at(0);
  Json j = CaseProblem(c);
  j["plant"]["tyre_lift_off"] = false;
  j["controller"] = {{"actuator", {{"bandwidth_Hz", 8}}}};
  const Problem p = io::ParseProblem(j.dump(), ".");
  EXPECT_NEAR(p.controller.actuator_time_constant_s(0), 1 / (2 * M_PI * 8), 1e-15);
  const sim::PoleReport with = sim::ClosedLoopPoles(p.plant, p.controller, Eigen::MatrixXd::Zero(1, 4));
  sim::ControllerStructure ideal = p.controller;
  ideal.actuator_time_constant_s.resize(0);
  const sim::PoleReport without = sim::ClosedLoopPoles(p.plant, ideal, Eigen::MatrixXd::Zero(1, 4));
  ASSERT_EQ(with.poles.size(), without.poles.size() + 1);
  bool found = false;
  for (const auto& z : with.poles) found = found || std::abs(z - std::complex<double>(-2 * M_PI * 8, 0)) < 1e-9;
  EXPECT_TRUE(found);
  Json bad = j;
  bad["controller"] = {{"actuator", {{"max_rate_N_per_s", 1e4}}}};
  EXPECT_NE(LoadError(bad).find("/controller/actuator/max_rate_N_per_s"), std::string::npos) << LoadError(bad);
  bad["controller"] = {{"actuator", {{"time_constant_s", 0.01}, {"bandwidth_Hz", 8}}}};
  EXPECT_NE(LoadError(bad).find("/controller/actuator/bandwidth_Hz"), std::string::npos) << LoadError(bad);
  bad["controller"] = {{"actuator", {{"time_constant_s", {0.01, 0.02}}}}};
  EXPECT_NE(LoadError(bad).find("one per actuator"), std::string::npos) << LoadError(bad);
  bad["controller"] = {{"actuator", {{"time_constant_s", -0.01}}}};
  EXPECT_NE(LoadError(bad).find("must be > 0"), std::string::npos) << LoadError(bad);
}

}  // namespace
}  // namespace gaintune

namespace gaintune {
namespace {

TEST(ForceElements, ASwitchSteppedOverIsRunAgainSoDynamicsAndOutputsAgree) {
  // The passive quarter car (b2 = 1.7 kN s/m) on a 7 cm half-sine bump peaks at 93.578 mm on the
  // 1 ms grid (compression); with stops 1e-5 of that short, the exact engine's samples cross them, and CVODE
  // at rtol 1e-3 steps over the excursion. Its samples then show the deflection beyond the stop
  // while its dynamics had no stop: it runs again with short steps (rerun_for_switches), after
  // which no sample of the (still free) element is beyond its bound, so the outputs, which clip
  // at the samples, carry no stop force the dynamics did not have.
  const double peak = 0.09357841918128301, bound = peak * (1 - 1e-5);
  Json plant = testing::PaperQuarterCarPlant();
  plant["params"]["tyre_damping_Ns_per_m"] = 1700;
  Json j = {{"name", "missed_switch"},
            {"plant", plant},
            {"simulation", {{"horizon_s", 3}, {"output_step_s", 0.001}, {"rtol", 1e-3}, {"atol", 1e-6}}},
            {"scenarios", {{{"name", "bump"}, {"channel", "road"},
                            {"input", {{"type", "bump"}, {"amplitude", 0.07}, {"duration_s", 0.5}}}}}},
            {"designs", {{{"name", "k"}, {"K", {{0, 0, 0, 0}}}}}}};
  const testing::DesignRun linear = testing::EvaluateDesignK(j);
  const int y = linear.problem.plant.OutputIndex("suspension_deflection");
  ASSERT_NEAR(linear.design.scenarios.at(0).trajectory.Y.row(y).cwiseAbs().maxCoeff(), peak, 1e-12);
  j["plant"]["bump_stop"] = {{"compression_m", bound}, {"extension_m", bound}, {"stiffness_N_per_m", 1e6}};
  const testing::DesignRun run = testing::EvaluateDesignK(j);
  const ScenarioResult& r = run.design.scenarios.at(0);
  ASSERT_TRUE(r.status.ok) << r.status.message;
  EXPECT_EQ(r.status.engine, "cvode");
  EXPECT_TRUE(r.status.rerun_for_switches);
  const sim::Trajectory& tr = r.trajectory;
  if (r.status.element_switches == 0) {
    EXPECT_LE(tr.Y.row(y).cwiseAbs().maxCoeff(), bound);
    EXPECT_EQ(*r.time_on_stop_s, 0.0);
  } else {
    EXPECT_GT(*r.time_on_stop_s, 0.0);
  }
}

}  // namespace
}  // namespace gaintune
