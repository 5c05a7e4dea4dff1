// The half car's nonlinear elements (tyre lift-off and bump stops per axle, actuator limit, lag
// and rate limit) with both roads in one CVODE run (sim::AddSecondInput): against the sum of the
// two linear responses while no element reaches its bound, and against an independent hybrid
// simulation in SciPy (tests/data/half_car_elements_reference.py: solve_ivp Radau at rtol 1e-10
// restarted at every mode switch and road breakpoint, its output committed as
// half_car_elements_reference.json).
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "gaintune/core/evaluation.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/plant/half_car.h"
#include "gaintune/sim/simulator.h"
#include "test_util.h"

namespace gaintune {
namespace {

using Json = nlohmann::json;
using testing::LoadError;
using testing::ReadJson;

// The reference's half car (tests/data/half_car_reference.py's parameters, no seat) with a case's
// elements, gain (8 states, no integrators), actuator and road.
Json CaseProblem(const Json& c) {
  Json pb = ReadJson("tests/data/half_car_problem.json");
  pb["name"] = c.at("name");
  Json& plant = pb["plant"];
  plant["tyre_lift_off"] = c.at("tyre_lift_off");
  if (!c.at("bump_stop").is_null()) plant["bump_stop"] = c.at("bump_stop");
  Json controller = Json::object();
  if (!c.at("max_force_N").is_null()) controller["max_force_N"] = c.at("max_force_N");
  if (!c.at("actuator_time_constant_s").is_null()) {
    controller["actuator"] = {{"time_constant_s", c.at("actuator_time_constant_s")}};
    if (!c.at("max_force_rate_N_per_s").is_null())
      controller["actuator"]["max_rate_N_per_s"] = c.at("max_force_rate_N_per_s");
  }
  pb["controller"] = controller;
  Json input = c.at("road");
  input["start_s"] = 0;
  pb["simulation"] = {{"horizon_s", c.at("horizon_s")}, {"output_step_s", 0.001}, {"rtol", 1e-10}};
  pb["scenarios"] = {{{"name", "road"}, {"input", input}}};
  pb["designs"] = {{{"name", "k"}, {"K", c.at("K")}}};
  return pb;
}


// A problem with both tyres lifting off and bump stops far beyond a 1 mm kerb: no element
// reaches its bound, so the one CVODE run of both roads is the sum of the linear responses.
Json QuietProblem() {
  Json pb = ReadJson("tests/data/half_car_problem.json");
  pb["plant"]["tyre_lift_off"] = true;
  pb["plant"]["bump_stop"] = {{"front", {{"compression_m", 0.05}, {"extension_m", 0.05}, {"stiffness_N_per_m", 2e6}}},
                              {"rear", {{"compression_m", 0.06}, {"stiffness_N_per_m", 3e6}}}};
  pb["scenarios"] = {{{"name", "kerb"}, {"input", {{"type", "ramp_step"}, {"amplitude", 0.001}, {"start_s", 0}, {"rise_time_s", 0.1}}}}};
  pb["designs"][0]["name"] = "k";  // the reference gain
  return pb;
}

TEST(HalfCarElements, PlantHasTheElementsOfEachAxleInOrder) {
  const Problem pb = io::ParseProblem(QuietProblem().dump(), ".");
  const auto& el = pb.plant.elements;
  ASSERT_EQ(el.size(), 4u);
  EXPECT_EQ(el[0].name, "front_tyre_contact");
  EXPECT_EQ(el[1].name, "rear_tyre_contact");
  EXPECT_EQ(el[2].name, "front_bump_stop");
  EXPECT_EQ(el[3].name, "rear_bump_stop");
  EXPECT_EQ(pb.roles.tyre_contact_element, 0);
  EXPECT_EQ(pb.roles.rear_tyre_contact_element, 1);
  EXPECT_EQ(pb.roles.bump_stop_element, 2);
  EXPECT_EQ(pb.roles.rear_bump_stop_element, 3);
  // Static loads by the lever rule (the reference's 1967 kg body, no seat): the bounds.
  const double g = 9.80665, a = 1.449, b = 0.801;
  EXPECT_NEAR(-el[0].lo, (1967 * b / (a + b) + 90) * g, 1e-9);
  EXPECT_NEAR(-el[1].lo, (1967 * a / (a + b) + 200) * g, 1e-9);
  EXPECT_EQ(el[2].lo, -0.05);
  EXPECT_EQ(el[2].hi, 0.05);
  EXPECT_EQ(el[3].lo, -0.06);
  EXPECT_TRUE(std::isinf(el[3].hi));
  // A stop's force acts at its axle as the actuator there: on heave, pitch and that wheel, and
  // in the body and pitch accelerations, not in the control force.
  const int front_u = pb.plant.InputIndex("front_control_force");
  EXPECT_LT((el[2].b - 2e6 * pb.plant.B.col(front_u)).cwiseAbs().maxCoeff(), 1e-12 * el[2].b.cwiseAbs().maxCoeff());
  EXPECT_EQ(el[2].f(pb.plant.OutputIndex("front_control_force")), 0.0);
  EXPECT_NEAR(el[3].f(pb.plant.OutputIndex("body_acceleration")), 3e6 / 1967, 1e-9);
  EXPECT_NEAR(el[3].f(pb.plant.OutputIndex("pitch_acceleration")), -3e6 * b / 2283, 1e-9);
}

TEST(HalfCarElements, WithinTheirBoundsTheLoopIsTheSumOfTheTwoLinearResponses) {
  // Engine auto: the sum of the two linear responses on the exact engine, kept since no bound is
  // reached (and cross-checked by CVODE running both roads); engine cvode: that one run.
  const testing::DesignRun first_try = testing::EvaluateDesignK(QuietProblem());
  const testing::DesignRun nonlinear = testing::EvaluateDesignK(QuietProblem(), sim::Engine::kCvode);
  Json linear_json = QuietProblem();
  linear_json["plant"].erase("tyre_lift_off");
  linear_json["plant"].erase("bump_stop");
  const testing::DesignRun linear = testing::EvaluateDesignK(linear_json);
  const ScenarioResult &e = first_try.design.scenarios.at(0), &n = nonlinear.design.scenarios.at(0),
                       &l = linear.design.scenarios.at(0);
  ASSERT_TRUE(e.status.ok) << e.status.message;
  ASSERT_TRUE(n.status.ok) << n.status.message;
  ASSERT_TRUE(l.status.ok) << l.status.message;
  EXPECT_EQ(e.status.engine, "exact");
  EXPECT_EQ(n.status.engine, "cvode");  // both roads in one run
  EXPECT_EQ(l.status.engine, "exact");  // each road on the exact engine, added
  EXPECT_EQ(n.status.element_switches, 0);
  // The first try is cross-checked against the one CVODE run (rtol 1e-10); a CVODE run of a
  // nonlinear loop has no exact twin.
  for (const sim::Engine engine : {sim::Engine::kAuto, sim::Engine::kCvode}) {
    Problem pb = first_try.problem;
    for (Scenario& sc : pb.scenarios) sc.simulation.engine = engine;
    Evaluator ev(pb);
    EvaluationOptions o;
    o.cross_check = true;
    const DesignResult d = ev.Evaluate("k", "given", pb.FindDesign("k")->K, o);
    const ScenarioResult& r = d.scenarios.at(0);
    ASSERT_TRUE(r.status.ok) << r.status.message;
    if (engine == sim::Engine::kAuto) {
      ASSERT_TRUE(r.cross_check_max_rel_diff.has_value()) << r.cross_check_note;
      EXPECT_EQ(r.cross_check_engine, "cvode");
      EXPECT_LT(*r.cross_check_max_rel_diff, 1e-6);
    } else {
      EXPECT_FALSE(r.cross_check_max_rel_diff.has_value());
    }
  }
  const int q = nonlinear.problem.plant.num_outputs();
  const Eigen::MatrixXd& Ye = e.trajectory.Y;
  const Eigen::MatrixXd& Yn = n.trajectory.Y;
  const Eigen::MatrixXd& Yl = l.trajectory.Y;
  ASSERT_EQ(Yn.cols(), Yl.cols());
  ASSERT_EQ(Ye.cols(), Yl.cols());
  for (int i = 0; i < q; ++i) {
    const double scale = Yl.row(i).cwiseAbs().maxCoeff();
    EXPECT_LE((Ye.row(i) - Yl.row(i)).cwiseAbs().maxCoeff(), 1e-12 * scale) << nonlinear.problem.plant.output_names[i];
    EXPECT_LT((Yn.row(i) - Yl.row(i)).cwiseAbs().maxCoeff(), 1e-6 * scale + 1e-15)
        << nonlinear.problem.plant.output_names[i];
  }
  for (const ScenarioResult* r : {&e, &n}) {
    ASSERT_TRUE(r->min_tyre_load_N && r->airborne_time_s && r->time_on_stop_s);
    EXPECT_EQ(*r->airborne_time_s, 0.0);
    EXPECT_EQ(*r->time_on_stop_s, 0.0);
    EXPECT_NEAR(*r->min_tyre_load_N, *l.min_tyre_load_N, 1e-6 * std::abs(*l.min_tyre_load_N));
  }
  // A selective evaluation (a tuner's) takes the same first try, the element rows added to it.
  Evaluator ev(first_try.problem);
  EvaluationOptions o;
  o.selective = true;
  o.outputs = {first_try.problem.plant.OutputIndex("front_suspension_deflection")};
  ScenarioResult sel;
  ev.EvaluateScenario(first_try.problem.FindDesign("k")->K, first_try.problem.scenarios.at(0), o, &sel);
  ASSERT_TRUE(sel.status.ok) << sel.status.message;
  EXPECT_EQ(sel.status.engine, "exact");
  const int fy = sel.trajectory.RowIndex(o.outputs[0]);
  ASSERT_GE(fy, 0);
  EXPECT_LE((sel.trajectory.Y.row(fy) - Yl.row(o.outputs[0])).cwiseAbs().maxCoeff(),
            1e-12 * Yl.row(o.outputs[0]).cwiseAbs().maxCoeff());
}

TEST(HalfCarElements, CvodeMatchesTheScipyHybridReference) {
  const Json ref = ReadJson("tests/data/half_car_elements_reference.json");
  ASSERT_EQ(ref.at("cases").size(), 3u);
  for (const Json& c : ref.at("cases")) {
    SCOPED_TRACE(c.at("name").get<std::string>());
    const testing::DesignRun run = testing::EvaluateDesignK(CaseProblem(c));
    const plant::StateSpace& P = run.problem.plant;
    ASSERT_TRUE(run.design.error.empty()) << run.design.error;
    const ScenarioResult& r = run.design.scenarios.at(0);
    ASSERT_TRUE(r.status.ok) << r.status.message;
    EXPECT_EQ(r.status.engine, "cvode");
    EXPECT_NEAR(run.problem.scenarios.at(0).delayed->delay_s, c.at("delay_s").get<double>(), 1e-15);
    // Every switch of the reference is a root CVODE found (one restart each).
    const std::vector<int> events = testing::CountReferenceEvents(
        c.at("events"), 2, [](const std::string& el) { return el == "front_actuator" || el == "rear_actuator"; });
    EXPECT_EQ(r.status.element_switches, events[0]);
    EXPECT_EQ(r.status.saturation_switches, events[1]);

    const sim::Trajectory& tr = r.trajectory;
    const bool lag = !c.at("actuator_time_constant_s").is_null();
    const double Fs_f = run.problem.roles.static_tyre_load_N;
    const double Fs_r = run.problem.roles.rear_static_tyre_load_N;
    const std::pair<const char*, int> signals[] = {
        {"z", P.OutputIndex("body_displacement")},          {"theta", P.OutputIndex("pitch_angle")},
        {"zw_f", P.OutputIndex("front_wheel_displacement")}, {"zw_r", P.OutputIndex("rear_wheel_displacement")},
        {"y_f", P.OutputIndex("front_suspension_deflection")}, {"y_r", P.OutputIndex("rear_suspension_deflection")},
        {"contact_force_f_N", P.OutputIndex("front_dynamic_tyre_force")},
        {"contact_force_r_N", P.OutputIndex("rear_dynamic_tyre_force")},
        // The force on the plant: the limited command (ideal actuator) or the lag's force.
        {lag ? "A_f_N" : "u_f_N", P.OutputIndex("front_control_force")},
        {lag ? "A_r_N" : "u_r_N", P.OutputIndex("rear_control_force")},
    };
    const auto& t = c.at("t");
    for (const auto& [key, row] : signals) {
      SCOPED_TRACE(key);
      ASSERT_GE(row, 0);
      const Json& want = c.at(key);
      const double offset = std::string(key) == "contact_force_f_N" ? Fs_f : std::string(key) == "contact_force_r_N" ? Fs_r : 0.0;
      // 1e-6 of each signal's range (both sides at rtol 1e-10; what remains is where each puts
      // a switch, a few 1e-9 s apart, times the slope there).
      const double tol = 1e-6 * std::max(testing::MaxAbsOf(want), key[0] == 'u' || key[0] == 'A' ? 1.0 : 0.0);
      const int r0 = row;  // a structured binding is not captured in C++17
      EXPECT_LE(testing::WorstOnReferenceSamples(tr, t, want, [&](int k) { return offset + tr.Y(r0, k); }), tol);
    }
    if (lag) {
      // The limited command, before the lag.
      ASSERT_EQ(tr.U.rows(), 2);
      const double worst =
          std::max(testing::WorstOnReferenceSamples(tr, t, c.at("u_f_N"), [&](int k) { return tr.U(0, k); }),
                   testing::WorstOnReferenceSamples(tr, t, c.at("u_r_N"), [&](int k) { return tr.U(1, k); }));
      EXPECT_LE(worst, 1e-6 * std::max(testing::MaxAbsOf(c.at("u_f_N")), testing::MaxAbsOf(c.at("u_r_N"))));
    }
    // Times at a bound, per axle, between CVODE's located switches: 1e-7 s per switch.
    const double per_switch = 1e-7 * static_cast<double>(c.at("events").size());
    const auto& clipped = r.status.element_clipped_time_s;
    const auto& roles = run.problem.roles;
    auto clipped_of = [&](int element) { return element >= 0 ? clipped.at(element) : 0.0; };
    EXPECT_NEAR(clipped_of(roles.tyre_contact_element), c.at("airborne_time_s_front").get<double>(), per_switch);
    EXPECT_NEAR(clipped_of(roles.rear_tyre_contact_element), c.at("airborne_time_s_rear").get<double>(), per_switch);
    EXPECT_NEAR(clipped_of(roles.bump_stop_element), c.at("time_on_stop_s_front").get<double>(), per_switch);
    EXPECT_NEAR(clipped_of(roles.rear_bump_stop_element), c.at("time_on_stop_s_rear").get<double>(), per_switch);
    // The summaries are the worse axle's.
    ASSERT_TRUE(r.airborne_time_s && r.min_tyre_load_N);
    EXPECT_NEAR(*r.airborne_time_s,
                std::max(c.at("airborne_time_s_front").get<double>(), c.at("airborne_time_s_rear").get<double>()), per_switch);
    const double min_load = std::min(c.at("min_contact_force_N_front").get<double>(), c.at("min_contact_force_N_rear").get<double>());
    EXPECT_NEAR(*r.min_tyre_load_N, min_load, 1e-6 * testing::MaxAbsOf(c.at("contact_force_f_N")));
    if (!c.at("bump_stop").is_null()) {
      ASSERT_TRUE(r.time_on_stop_s);
      EXPECT_NEAR(*r.time_on_stop_s,
                  std::max(c.at("time_on_stop_s_front").get<double>(), c.at("time_on_stop_s_rear").get<double>()), per_switch);
    }
    if (!c.at("max_force_rate_N_per_s").is_null()) {
      ASSERT_TRUE(r.time_at_rate_limit_s);
      EXPECT_NEAR(*r.time_at_rate_limit_s,
                  std::max(c.at("time_at_rate_limit_s_front").get<double>(), c.at("time_at_rate_limit_s_rear").get<double>()),
                  per_switch);
    }
  }
}

TEST(HalfCarElements, TwoInputLoopsRunOnCvodeOnly) {
  const Problem pb = io::ParseProblem(QuietProblem().dump(), ".");
  const Scenario& sc = pb.scenarios.at(0);
  ASSERT_TRUE(sc.delayed.has_value());
  const Eigen::MatrixXd K = pb.FindDesign("k")->K;
  sim::LoopModel L = sim::BuildLoop(pb.plant, pb.controller, K, sc.channel);
  const sim::LoopModel L2 = sim::BuildLoop(pb.plant, pb.controller, K, sc.delayed->channel);
  sim::AddSecondInput(&L, L2);
  ASSERT_TRUE(L.two_inputs());
  sim::Simulator simulator;
  sim::Trajectory tr;
  sim::SimulationOptions o = sc.simulation;
  o.engine = sim::Engine::kExact;
  sim::SimulationStatus st = simulator.Simulate(L, sc.input, o, &tr, nullptr, &sc.delayed->input);
  EXPECT_FALSE(st.ok);
  EXPECT_NE(st.message.find("two inputs"), std::string::npos) << st.message;
  o.engine = sim::Engine::kCvode;
  st = simulator.Simulate(L, sc.input, o, &tr, nullptr, nullptr);  // no second signal
  EXPECT_FALSE(st.ok);
  EXPECT_NE(st.message.find("second input"), std::string::npos) << st.message;
  st = simulator.Simulate(L, sc.input, o, &tr, nullptr, &sc.delayed->input);
  EXPECT_TRUE(st.ok) << st.message;
  // Engine exact on a half car whose wheel lifts off: a failed status naming the bound.
  const Json c = ReadJson("tests/data/half_car_elements_reference.json").at("cases").at(0);
  const testing::DesignRun exact = testing::EvaluateDesignK(CaseProblem(c), sim::Engine::kExact);
  const ScenarioResult& r = exact.design.scenarios.at(0);
  EXPECT_FALSE(r.status.ok);
  EXPECT_NE(r.status.message.find("the bound of force element front_tyre_contact is reached on the two roads"),
            std::string::npos) << r.status.message;
  EXPECT_NE(r.status.message.find("needs engine cvode"), std::string::npos) << r.status.message;
  // A loop built on the other channel of another size cannot be its second input.
  sim::LoopModel small = sim::BuildLoop(pb.plant, pb.controller, Eigen::MatrixXd::Zero(2, 10), sc.channel);
  EXPECT_THROW(sim::AddSecondInput(&small, L2), std::invalid_argument);
}

TEST(HalfCarElements, LoaderAcceptsLimitsAndChecksTheStops) {
  // An actuator limit and a rate limit on a half car: accepted now (one CVODE run of both roads).
  Json j = QuietProblem();
  j["controller"]["max_force_N"] = 20000;
  j["controller"]["actuator"]["max_rate_N_per_s"] = 600000;
  EXPECT_EQ(LoadError(j), "") << LoadError(j);
  j = QuietProblem();
  j["plant"]["bump_stop"] = {{"front", {{"stiffness_N_per_m", 1e6}}}};
  std::string m = LoadError(j);
  EXPECT_NE(m.find("/plant/bump_stop/front"), std::string::npos) << m;
  EXPECT_NE(m.find("compression_m"), std::string::npos) << m;
  j = QuietProblem();
  j["plant"]["bump_stop"] = {{"front", {{"compression_m", 0.05}, {"stiffness_N_per_m", 1e6}}}, {"middle", 1}};
  m = LoadError(j);
  EXPECT_NE(m.find("/plant/bump_stop/middle"), std::string::npos) << m;
  j = QuietProblem();
  j["plant"]["bump_stop"] = {{"compression_m", -0.05}, {"stiffness_N_per_m", 1e6}};
  m = LoadError(j);
  EXPECT_NE(m.find("/plant/bump_stop/compression_m"), std::string::npos) << m;
  // One stop for both axles.
  j = QuietProblem();
  j["plant"]["bump_stop"] = {{"compression_m", 0.05}, {"stiffness_N_per_m", 1e6}};
  const Problem pb = io::ParseProblem(j.dump(), ".");
  ASSERT_EQ(pb.plant.elements.size(), 4u);
  EXPECT_EQ(pb.plant.elements[3].lo, -0.05);
  // time_on_stop_s on a half car with a stop is a valid metric.
  j["requirements"] = {{"objective", {{{"metric", "settling_time_s"}, {"scenario", "kerb"}, {"output", "front_suspension_deflection"}}}},
                       {"constraints", {{{"metric", "time_on_stop_s"}, {"scenario", "kerb"}, {"max", 0.1}}}}};
  EXPECT_EQ(LoadError(j), "") << LoadError(j);
}

}  // namespace
}  // namespace gaintune
