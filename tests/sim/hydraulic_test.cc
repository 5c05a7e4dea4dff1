// The electro-hydraulic actuator (sim::HydraulicActuator: Alleyne-Hedrick pressure dynamics,
// square-root valve flow, a spool lag driven by a force loop with velocity feed-forward) on
// CVODE, against an independent hybrid simulation in SciPy (tests/data/hydraulic_reference.py:
// solve_ivp Radau at rtol 1e-10 restarted where the spool crosses its centre, at the actuator
// limit, at lift-off and at the road's breakpoint; its output committed as
// hydraulic_reference.json), and the loop's linearisation.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>

#include "gaintune/core/evaluation.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/sim/closed_loop.h"
#include "test_util.h"

namespace gaintune {
namespace {

using Json = nlohmann::json;
using testing::LoadError;
using testing::ReadJson;

Json HydraulicActuatorJson(const Json& c) {
  const Json& h = c.at("hydraulic");
  return {{"type", "hydraulic"},
          {"piston_area_m2", h.at("A")},
          {"supply_pressure_Pa", h.at("pS")},
          {"alpha_Pa_per_m3", h.at("alpha")},
          {"beta_per_s", h.at("beta")},
          {"gamma", h.at("gamma")},
          {"spool_time_constant_s", h.at("tau")},
          {"force_gain_m_per_N", h.at("kf")}};
}

// The paper's quarter car with the case's hydraulic actuator, gain on [xs, xs', y, y', int y],
// limit, lift-off and road.
Json CaseProblem(const Json& c) {
  Json plant = testing::PaperQuarterCarPlant();
  plant["tyre_lift_off"] = c.at("tyre_lift_off");
  Json controller = {{"integral_of", "suspension_deflection"}, {"actuator", HydraulicActuatorJson(c)}};
  if (!c.at("max_force_N").is_null()) controller["max_force_N"] = c.at("max_force_N");
  Json input = c.at("road");
  input["start_s"] = 0;
  return {{"name", c.at("name")},
          {"plant", plant},
          {"controller", controller},
          {"simulation", {{"horizon_s", c.at("horizon_s")}, {"output_step_s", 0.001}, {"rtol", 1e-10}}},
          {"scenarios", {{{"name", "road"}, {"channel", "road"}, {"input", input}}}},
          {"designs", {{{"name", "k"}, {"K", {c.at("K")}}}}}};
}

TEST(HydraulicActuator, CvodeMatchesTheScipyHybridReference) {
  const Json ref = ReadJson("tests/data/hydraulic_reference.json");
  ASSERT_EQ(ref.at("cases").size(), 2u);
  for (const Json& c : ref.at("cases")) {
    SCOPED_TRACE(c.at("name").get<std::string>());
    const testing::DesignRun run = testing::EvaluateDesignK(CaseProblem(c));
    const Problem& pb = run.problem;
    ASSERT_TRUE(run.design.error.empty()) << run.design.error;
    const ScenarioResult& r = run.design.scenarios.at(0);
    ASSERT_TRUE(r.status.ok) << r.status.message;
    EXPECT_EQ(r.status.engine, "cvode");
    // The default feed-forward gain is the reference's alpha A / (gamma sqrt(pS)).
    EXPECT_NEAR(pb.controller.hydraulic->velocity_gain_s, c.at("hydraulic").at("kv").get<double>(),
                1e-15 * c.at("hydraulic").at("kv").get<double>());
    // Every switch of the reference is a root CVODE found.
    const std::vector<int> events = testing::CountReferenceEvents(
        c.at("events"), 3, [](const std::string& el) { return el == "spool_sign" ? 0 : el == "actuator" ? 1 : 2; });
    EXPECT_EQ(r.status.spool_reversals, events[0]);
    EXPECT_EQ(r.status.saturation_switches, events[1]);
    EXPECT_EQ(r.status.element_switches, events[2]);

    const sim::Trajectory& tr = r.trajectory;
    const plant::StateSpace& P = pb.plant;
    const sim::LoopModel L = sim::BuildLoop(P, pb.controller, pb.FindDesign("k")->K, pb.scenarios[0].channel);
    ASSERT_EQ(L.hydraulics.size(), 1u);
    const int spool_state = L.hydraulics[0].spool_state, pressure_state = L.hydraulics[0].pressure_state;
    const double Fs = 790 * 9.80665;
    struct Signal {
      const char* key;
      std::function<double(int)> value;
    };
    const int xs = P.OutputIndex("body_displacement"), xw = P.OutputIndex("wheel_displacement");
    const int y = P.OutputIndex("suspension_deflection"), f = P.OutputIndex("control_force");
    const int ft = P.OutputIndex("dynamic_tyre_force");
    const Signal signals[] = {
        {"xs", [&](int k) { return tr.Y(xs, k); }},
        {"xw", [&](int k) { return tr.Y(xw, k); }},
        {"y", [&](int k) { return tr.Y(y, k); }},
        {"F_N", [&](int k) { return tr.Y(f, k); }},  // the force on the plant: A PL
        {"PL_Pa", [&](int k) { return tr.xi(pressure_state, k); }},
        {"xv_m", [&](int k) { return tr.xi(spool_state, k); }},
        {"u_N", [&](int k) { return tr.U(0, k); }},  // the limited command
        {"contact_force_N", [&](int k) { return Fs + tr.Y(ft, k); }},
    };
    const auto& t = c.at("t");
    for (const Signal& s : signals) {
      SCOPED_TRACE(s.key);
      const Json& want = c.at(s.key);
      // 1e-6 of each signal's range (both sides at rtol 1e-10; what remains is where each puts
      // a switch, a few 1e-9 s apart, times the slope there).
      EXPECT_LE(testing::WorstOnReferenceSamples(tr, t, want, s.value), 1e-6 * testing::MaxAbsOf(want));
    }
    ASSERT_TRUE(r.airborne_time_s && r.min_tyre_load_N);
    if (c.at("tyre_lift_off").get<bool>()) {
      EXPECT_NEAR(*r.airborne_time_s, c.at("airborne_time_s").get<double>(), 1e-7 * static_cast<double>(c.at("events").size()));
    }
    EXPECT_NEAR(*r.min_tyre_load_N, c.at("min_contact_force_N").get<double>(), 1e-6 * testing::MaxAbsOf(c.at("contact_force_N")));
  }
}

TEST(HydraulicActuator, LinearisedLoopHasTheReferencePoles) {
  const Json c = ReadJson("tests/data/hydraulic_reference.json").at("cases").at(0);
  const Problem pb = io::ParseProblem(CaseProblem(c).dump(), ".");
  const sim::PoleReport pr = sim::ClosedLoopPoles(pb.plant, pb.controller, pb.FindDesign("k")->K);
  const Json& re = c.at("linear_eigenvalues").at("real");
  const Json& im = c.at("linear_eigenvalues").at("imag");
  ASSERT_EQ(pr.poles.size(), re.size());
  // Each reference eigenvalue has a pole within 1e-8 of its magnitude.
  for (size_t i = 0; i < re.size(); ++i) {
    const std::complex<double> want(re[i].get<double>(), im[i].get<double>());
    double best = INFINITY;
    for (const auto& p : pr.poles) best = std::min(best, std::abs(p - want));
    EXPECT_LT(best, 1e-8 * std::max(1.0, std::abs(want))) << want;
  }
  EXPECT_TRUE(pr.stable);
}

TEST(HydraulicActuator, CorrectionAndItsGradientAreTheValveFlow) {
  sim::LoopHydraulic h;
  h.gamma = 1.545e9;
  h.supply_pressure_Pa = 10.34e6;
  // gamma xv sgn(D) sqrt|D| - gamma sqrt(pS) xv, D = pS - sgn(xv) PL.
  const double xv = 2e-4, PL = 3e6;
  EXPECT_NEAR(h.Correction(xv, PL), h.gamma * xv * (std::sqrt(10.34e6 - 3e6) - std::sqrt(10.34e6)), 1e-6);
  EXPECT_NEAR(h.Correction(-xv, PL), h.gamma * -xv * (std::sqrt(10.34e6 + 3e6) - std::sqrt(10.34e6)), 1e-6);
  // Beyond the supply pressure the flow reverses: sgn(D) sqrt|D|.
  EXPECT_NEAR(h.Correction(xv, 12e6), h.gamma * xv * (-std::sqrt(12e6 - 10.34e6) - std::sqrt(10.34e6)), 1e-6);
  EXPECT_EQ(h.Correction(0, PL), 0.0);
  // The gradient against central differences.
  for (const double x : {xv, -xv}) {
    double d_xv = 0, d_PL = 0;
    h.CorrectionGradient(x, PL, &d_xv, &d_PL);
    const double ex = 1e-9, ep = 1.0;
    EXPECT_NEAR(d_xv, (h.Correction(x + ex, PL) - h.Correction(x - ex, PL)) / (2 * ex), 1e-6 * std::abs(d_xv));
    EXPECT_NEAR(d_PL, (h.Correction(x, PL + ep) - h.Correction(x, PL - ep)) / (2 * ep), 1e-6 * std::abs(d_PL));
  }
}

TEST(HydraulicActuator, LoaderAndEngineRules) {
  const Json c = ReadJson("tests/data/hydraulic_reference.json").at("cases").at(0);
  Json j = CaseProblem(c);
  j["controller"]["actuator"]["max_rate_N_per_s"] = 1e5;
  std::string m = LoadError(j);
  EXPECT_NE(m.find("/controller/actuator/max_rate_N_per_s"), std::string::npos) << m;
  j = CaseProblem(c);
  j["controller"]["actuator"]["gamma"] = -1;
  m = LoadError(j);
  EXPECT_NE(m.find("/controller/actuator/gamma = -1"), std::string::npos) << m;
  j = CaseProblem(c);
  j["controller"]["actuator"]["type"] = "pneumatic";
  m = LoadError(j);
  EXPECT_NE(m.find("/controller/actuator/type"), std::string::npos) << m;
  j = CaseProblem(c);
  j["controller"]["actuator"]["velocity_outputs"] = {"control_force"};
  m = LoadError(j);
  EXPECT_NE(m.find("/controller/actuator/velocity_outputs"), std::string::npos) << m;
  // Ipopt differentiates the linear loop of an ideal actuator: refused.
  j = CaseProblem(c);
  j["requirements"] = {{"objective", {{{"metric", "settling_time_s"}, {"output", "body_displacement"}, {"scenario", "road"}}}}};
  j["designs"].push_back({{"name", "t"}, {"method", "tune"}, {"algorithm", "ipopt"}, {"start", "k"}});
  m = LoadError(j);
  EXPECT_NE(m.find("/designs/1/algorithm"), std::string::npos) << m;
  // The exact engine refuses the loop: it is nonlinear.
  const testing::DesignRun run = testing::EvaluateDesignK(CaseProblem(c), sim::Engine::kExact);
  const ScenarioResult& r = run.design.scenarios.at(0);
  EXPECT_FALSE(r.status.ok);
  EXPECT_NE(r.status.message.find("hydraulic actuator"), std::string::npos) << r.status.message;
}

}  // namespace
}  // namespace gaintune
