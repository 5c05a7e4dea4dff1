// The half car (plant/half_car.h, plant type "half_car") against an independent SciPy reference
// (tests/data/half_car_reference.py, output half_car_reference.json): the equations of motion in
// physical coordinates, a 2 x 10 gain on both actuators with and without their lags, and the kerb
// on both tyres, the rear one wheelbase / speed later, by Radau at rtol 1e-12 between the roads'
// breakpoints. Also the loader's rules for the delayed rear road and the balanced exponential the
// exact engine needs for the lags.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <nlohmann/json.hpp>

#include "gaintune/core/dense.h"
#include "gaintune/core/evaluation.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/metrics/stationary.h"
#include "gaintune/plant/half_car.h"
#include "test_util.h"

namespace gaintune {
namespace {

using Json = nlohmann::json;

Json ReferenceProblem() { return testing::ReadJson("tests/data/half_car_problem.json"); }

TEST(HalfCar, OpenLoopPolesMatchTheReference) {
  const Json ref = testing::ReadJson("tests/data/half_car_reference.json");
  const Problem p = io::ParseProblem(ReferenceProblem().dump(), ".");
  ASSERT_EQ(p.plant.num_states(), 8);
  ASSERT_EQ(p.plant.num_inputs(), 2);
  ASSERT_EQ(p.plant.num_disturbances(), 2);
  std::vector<std::complex<double>> ours;
  const Eigen::VectorXcd ev = Eigenvalues(p.plant.A);
  for (int i = 0; i < ev.size(); ++i) ours.push_back(ev(i));
  const auto& poles = ref.at("open_loop_poles");
  ASSERT_EQ(poles.size(), ours.size());
  for (const auto& z : poles) {
    const std::complex<double> want(z[0].get<double>(), z[1].get<double>());
    double best = INFINITY;
    for (const auto& o : ours) best = std::min(best, std::abs(o - want));
    EXPECT_LT(best, 1e-9 * std::abs(want)) << want;
  }
}

TEST(HalfCar, StaticLoadsAndDelayAreTheClosedForms) {
  const Problem p = io::ParseProblem(ReferenceProblem().dump(), ".");
  ASSERT_TRUE(p.half_car.has_value());
  const double g = 9.80665, L = 1.449 + 0.801;
  // W_f = (M b / L + m_f) g: the 790 kg front corner of the paper; W_r = (M a / L + m_r) g.
  EXPECT_NEAR(p.roles.static_tyre_load_N, (1967 * 0.801 / L + 90) * g, 1e-9);
  EXPECT_NEAR(p.roles.rear_static_tyre_load_N, (1967 * 1.449 / L + 200) * g, 1e-9);
  EXPECT_NEAR(p.roles.static_tyre_load_N / g, 790.252, 1e-9);
  ASSERT_TRUE(p.scenarios[0].delayed.has_value());
  EXPECT_EQ(p.scenarios[0].delayed->channel_name, "rear_road");
  EXPECT_NEAR(p.scenarios[0].delayed->delay_s, L / (8 / 3.6), 1e-15);  // 1.0125 s at 8 km/h
  EXPECT_FALSE(p.scenarios[1].delayed.has_value());  // front_road alone
  // The rear road is the front's, later: 0 before the delay, the ramp's middle 0.05 s after it.
  const road::Signal& rear = p.scenarios[0].delayed->input;
  const double d = p.scenarios[0].delayed->delay_s;
  EXPECT_EQ(rear.Value(d - 1e-9), 0.0);
  EXPECT_NEAR(rear.Value(d + 0.05), 0.035, 1e-12);
  EXPECT_NEAR(rear.Value(d + 0.2), 0.07, 1e-15);
}

// The first scenario of problem j with its trajectory kept.
ScenarioResult RunKerb(const Json& j, Problem* problem) {
  *problem = io::ParseProblem(j.dump(), ".");
  Evaluator ev(*problem);
  EvaluationOptions o;
  o.keep_trajectories = true;
  o.stationary = false;
  ScenarioResult r;
  ev.EvaluateScenario(problem->designs[0].K, problem->scenarios[0], o, &r);
  return r;
}

// Both engines against Radau, on every output the reference samples (every 10 ms for 4 s).
void CheckKerb(bool lag, sim::Engine engine, double tol) {
  const Json ref = testing::ReadJson("tests/data/half_car_reference.json").at(lag ? "kerb_lag" : "kerb_ideal");
  Json j = ReferenceProblem();
  if (!lag) j["controller"].erase("actuator");
  j["simulation"]["engine"] = engine == sim::Engine::kExact ? "exact" : "cvode";
  Problem p;
  const ScenarioResult r = RunKerb(j, &p);
  ASSERT_TRUE(r.status.ok) << r.status.message;
  const sim::Trajectory& tr = r.trajectory;
  const auto& t = ref.at("t");
  int checked = 0;
  for (const auto& [name, values] : ref.items()) {
    if (name == "t") continue;
    const int out = p.plant.OutputIndex(name);
    ASSERT_GE(out, 0) << name;
    const int row = tr.RowIndex(out);
    ASSERT_GE(row, 0) << name;
    double scale = 0, worst = 0;
    for (const auto& v : values) scale = std::max(scale, std::abs(v.get<double>()));
    for (size_t i = 0; i < t.size(); ++i) {
      const int k = static_cast<int>(std::lround(t[i].get<double>() / 1e-3));
      worst = std::max(worst, std::abs(tr.Y(row, k) - values[i].get<double>()));
    }
    EXPECT_LT(worst, tol * scale) << name << (lag ? " with lags" : " ideal") << " on " << r.status.engine;
    ++checked;
  }
  EXPECT_EQ(checked, 9);
  // The summaries are the worse axle's.
  const int yf = p.plant.OutputIndex("front_suspension_deflection"), yr = p.plant.OutputIndex("rear_suspension_deflection");
  ASSERT_TRUE(r.max_suspension_travel_m.has_value());
  EXPECT_EQ(*r.max_suspension_travel_m, std::max(r.outputs[yf].peak, r.outputs[yr].peak));
  const int ff = p.plant.OutputIndex("front_dynamic_tyre_force"), fr = p.plant.OutputIndex("rear_dynamic_tyre_force");
  ASSERT_TRUE(r.max_tyre_load_ratio.has_value());
  EXPECT_EQ(*r.max_tyre_load_ratio, std::max(r.outputs[ff].peak / p.roles.static_tyre_load_N,
                                             r.outputs[fr].peak / p.roles.rear_static_tyre_load_N));
}

TEST(HalfCar, KerbOnBothTyresMatchesRadauExact) { CheckKerb(false, sim::Engine::kExact, 1e-8); }
TEST(HalfCar, KerbOnBothTyresMatchesRadauCvode) { CheckKerb(false, sim::Engine::kCvode, 1e-7); }
TEST(HalfCar, KerbWithActuatorLagsMatchesRadauExact) { CheckKerb(true, sim::Engine::kExact, 1e-8); }
TEST(HalfCar, KerbWithActuatorLagsMatchesRadauCvode) { CheckKerb(true, sim::Engine::kCvode, 1e-7); }

// The stationary heave a_w on an ISO 8608 class C road at 8 km/h, both tyres on one track, the
// rear a wheelbase later (Lyapunov of the doubled loop and e^(A tau)) against frequency-domain
// integration of |Wk (H_f + e^(-i w tau) H_r) / (i w)|^2; and without the delay.
TEST(HalfCar, StationaryComfortWithTheWheelbaseDelayMatchesFrequencyIntegration) {
  const Json ref = testing::ReadJson("tests/data/half_car_reference.json");
  Json j = ReferenceProblem();
  j["scenarios"].push_back({{"name", "field"}, {"input", {{"type", "iso8608"}, {"class", "C"}, {"speed_kmh", 8}}}});
  const Problem p = io::ParseProblem(j.dump(), ".");
  const Scenario& field = p.scenarios.back();
  ASSERT_TRUE(field.delayed.has_value());
  Evaluator ev(p);
  const StationaryComfort st = ev.Stationary(p.designs[0].K, field);
  EXPECT_LT(testing::RelDiff(st.road_velocity_intensity, ref.at("stationary_lag").at("W")), 1e-12);
  ASSERT_TRUE(st.weighted_rms.has_value());
  EXPECT_LT(testing::RelDiff(*st.weighted_rms, ref.at("stationary_lag").at("aw")), 1e-8) << *st.weighted_rms;
  const int acc = p.plant.OutputIndex("body_acceleration");
  EXPECT_LT(testing::RelDiff(st.output_rms(acc), ref.at("stationary_lag").at("accel_rms")), 1e-5) << st.output_rms(acc);
  // Heights that follow the road are not bounded; pitch, which follows the two roads'
  // difference, is: against frequency-domain integration (tests/data/half_car_pitch_reference.py).
  EXPECT_TRUE(std::isnan(st.output_rms(p.plant.OutputIndex("body_displacement"))));
  const double pitch = st.output_rms(p.plant.OutputIndex("pitch_angle"));
  const Json pitch_ref = testing::ReadJson("tests/data/half_car_pitch_reference.json");
  EXPECT_LT(testing::RelDiff(pitch, pitch_ref.at("pitch_angle_rms_rad")), 1e-8) << pitch;
  EXPECT_GT(st.output_rms(p.plant.OutputIndex("front_suspension_deflection")), 0);
  // tau = 0: the frequency integral without the delay, and the single-road solution of b + b2.
  const sim::LoopModel L = sim::BuildLoop(p.plant, p.controller, p.designs[0].K, field.channel);
  const sim::LoopModel L2 = sim::BuildLoop(p.plant, p.controller, p.designs[0].K, field.delayed->channel);
  Eigen::MatrixXd A, C, A2, C2;
  Eigen::VectorXd b, d, b2, d2;
  L.Linear(&A, &b, &C, &d);
  L2.Linear(&A2, &b2, &C2, &d2);
  ASSERT_EQ(A, A2);
  const int q = p.plant.num_outputs();
  const auto none = metrics::StationaryDelayedRoadResponse(A, b, b2, C.topRows(q), d.head(q), d2.head(q), L.d1.head(q),
                                                           L2.d1.head(q), 0.0, st.road_velocity_intensity, acc);
  EXPECT_LT(testing::RelDiff(*none.weighted_rms, ref.at("stationary_lag_no_delay").at("aw")), 1e-8);
  const auto one = metrics::StationaryRoadResponse(A, b + b2, Eigen::VectorXd::Zero(b.size()), C.topRows(q),
                                                   d.head(q) + d2.head(q), L.d1.head(q) + L2.d1.head(q),
                                                   st.road_velocity_intensity, acc);
  EXPECT_LT(testing::RelDiff(*none.weighted_rms, *one.weighted_rms), 1e-10);
  // The delay matters: 0.46 against 0.61 m/s^2.
  EXPECT_GT(*none.weighted_rms - *st.weighted_rms, 0.1);
}

// A seat with its driver 0.3 m behind the centre of gravity: it rides on z'' + x_s theta'' and
// pushes back on heave and pitch. Every output of the kerb (the seat pan's too) and the
// stationary seat-pan a_w against the reference's 14 + 4 state model in absolute coordinates.
Json SeatProblem() {
  const Json ref = testing::ReadJson("tests/data/half_car_reference.json").at("seat");
  Json j = ReferenceProblem();
  j["plant"]["params"]["seat_position_m"] = ref.at("x_s");
  j["plant"]["seat"] = {{"mass_kg", ref.at("m_s")}, {"stiffness_N_per_m", ref.at("k_s")}, {"damping_Ns_per_m", ref.at("c_s")},
                        {"driver", {{"mass_kg", ref.at("m_d")}, {"natural_frequency_Hz", ref.at("f_d")},
                                    {"damping_ratio", ref.at("zeta_d")}}}};
  return j;
}

TEST(HalfCar, SeatBehindTheCentreOfGravityMatchesRadau) {
  const Json ref = testing::ReadJson("tests/data/half_car_reference.json").at("kerb_lag_seat");
  const Problem p = io::ParseProblem(SeatProblem().dump(), ".");
  ASSERT_TRUE(p.plant.seat.has_value());
  // Static loads: the 100 kg of seat and driver shared by the lever rule, (b + x_s) / L in front.
  const double g = 9.80665, L = 2.25;
  EXPECT_NEAR(p.roles.static_tyre_load_N, (1967 * 0.801 / L + 90 + 100 * (0.801 - 0.3) / L) * g, 1e-9);
  EXPECT_NEAR(p.roles.rear_static_tyre_load_N, (1967 * 1.449 / L + 200 + 100 * (1.449 + 0.3) / L) * g, 1e-9);
  for (const char* engine : {"exact", "cvode"}) {
    Json j = SeatProblem();
    j["simulation"]["engine"] = engine;
    Problem pe;
    const ScenarioResult r = RunKerb(j, &pe);
    ASSERT_TRUE(r.status.ok) << r.status.message;
    const double tol = std::string(engine) == "exact" ? 1e-8 : 1e-7;
    const auto& t = ref.at("t");
    int checked = 0;
    for (const auto& [name, values] : ref.items()) {
      if (name == "t") continue;
      const int row = name == "seat_acceleration" ? r.trajectory.RowIndex(r.seat_acceleration_row)
                                                  : r.trajectory.RowIndex(pe.plant.OutputIndex(name));
      ASSERT_GE(row, 0) << name;
      double scale = 0, worst = 0;
      for (const auto& v : values) scale = std::max(scale, std::abs(v.get<double>()));
      for (size_t i = 0; i < t.size(); ++i) {
        const int k = static_cast<int>(std::lround(t[i].get<double>() / 1e-3));
        worst = std::max(worst, std::abs(r.trajectory.Y(row, k) - values[i].get<double>()));
      }
      EXPECT_LT(worst, tol * scale) << name << " on " << engine;
      ++checked;
    }
    EXPECT_EQ(checked, 11);
  }
}

TEST(HalfCar, StationarySeatComfortMatchesFrequencyIntegration) {
  const Json ref = testing::ReadJson("tests/data/half_car_reference.json").at("stationary_lag_seat");
  Json j = SeatProblem();
  j["scenarios"].push_back({{"name", "field"}, {"input", {{"type", "iso8608"}, {"class", "C"}, {"speed_kmh", 8}}}});
  const Problem p = io::ParseProblem(j.dump(), ".");
  const StationaryComfort st = Evaluator(p).Stationary(p.designs[0].K, p.scenarios.back());
  ASSERT_TRUE(st.seat_weighted_rms.has_value());
  EXPECT_LT(testing::RelDiff(*st.seat_weighted_rms, ref.at("aw")), 1e-8) << *st.seat_weighted_rms;
  EXPECT_NEAR(*st.seat_weighted_rms, 0.1282, 1e-4);
}

TEST(HalfCar, TheLoaderStatesItsRules) {
  {
    Json j = ReferenceProblem();
    j["plant"]["params"].erase("travel_speed_kmh");
    EXPECT_NE(testing::LoadError(j).find("/scenarios/0: a half-car scenario on the channel \"road\" needs the travel speed"),
              std::string::npos) << testing::LoadError(j);
    // A speed so small that the delay overflows is refused at its scenario, not later.
    Json tiny = ReferenceProblem();
    tiny["plant"]["params"]["travel_speed_kmh"] = 1e-320;
    EXPECT_NE(testing::LoadError(tiny).find("/scenarios/0: the rear road's delay (a + b) / v = 2.25 m / "),
              std::string::npos) << testing::LoadError(tiny);
    // Without a road scenario it needs no speed.
    j["scenarios"] = Json::array({j["scenarios"][1]});
    EXPECT_EQ(testing::LoadError(j), "");
  }
  {
    Json j = ReferenceProblem();
    // An actuator limit on a road scenario: both roads then run in one CVODE run.
    j["controller"]["max_force_N"] = 20000;
    EXPECT_EQ(testing::LoadError(j), "");
  }
  {
    Json j = ReferenceProblem();
    j["scenarios"].push_back({{"name", "field"}, {"input", {{"type", "iso8608"}, {"class", "C"}, {"speed_kmh", 10}}}});
    // The ISO 8608 road's own speed sets its delay: 2.25 m at 10 km/h.
    const Problem p = io::ParseProblem(j.dump(), ".");
    EXPECT_NEAR(p.scenarios[2].delayed->delay_s, 2.25 / (10 / 3.6), 1e-15);
  }
  {
    Json j = ReferenceProblem();
    j["requirements"] = {{"objective", Json::array({{{"metric", "settling_time_s"}, {"scenario", "kerb"},
                                                     {"output", "front_suspension_deflection"}}})}};
    j["designs"].push_back({{"name", "ip"}, {"method", "tune"}, {"algorithm", "ipopt"}, {"start", "reference"}});
    EXPECT_NE(testing::LoadError(j).find("/designs/1/algorithm = \"ipopt\": differentiates single-channel loops"),
              std::string::npos) << testing::LoadError(j);
  }
  {
    Json j = ReferenceProblem();
    j["plant"]["params"]["rear"]["tyre_stiffness_N_per_m"] = -1;
    EXPECT_NE(testing::LoadError(j).find("/plant/params/rear/tyre_stiffness_N_per_m = -1: must be > 0"),
              std::string::npos) << testing::LoadError(j);
  }
}

TEST(BalancedMatrixExponential, MatchesTheClosedFormOfABadlyScaledRotation) {
  // M = [0 a; -b 0] with a b = 1: e^M = [cos 1, a sin 1; -b sin 1, cos 1]. With a = 1e-5 the
  // unbalanced Pade errs relative to |M| = 1e5 in every entry.
  const double a = 1e-5, b = 1e5;
  Eigen::MatrixXd M(2, 2);
  M << 0, a, -b, 0;
  Eigen::MatrixXd E;
  BalancedMatrixExponential(M, E);
  EXPECT_LT(std::abs(E(0, 0) - std::cos(1.0)), 1e-15);
  EXPECT_LT(std::abs(E(1, 1) - std::cos(1.0)), 1e-15);
  EXPECT_LT(std::abs(E(0, 1) / (a * std::sin(1.0)) - 1), 1e-14);
  EXPECT_LT(std::abs(E(1, 0) / (-b * std::sin(1.0)) - 1), 1e-14);
  Eigen::VectorXd d;
  BalancingScale(M, &d);
  EXPECT_NE(d(0), d(1));
  // A balanced matrix, or one that balancing improves only a little, is left alone: the result
  // is MatrixExponential's, bit for bit.
  for (const double scale : {1.0, 30.0}) {
    Eigen::MatrixXd S(2, 2), E1, E2;
    S << -1, 2 / scale, -2 * scale, -1;
    BalancedMatrixExponential(S, E1);
    MatrixExponential(S, E2);
    EXPECT_EQ(E1, E2) << scale;
  }
}

}  // namespace
}  // namespace gaintune

namespace gaintune {
namespace {

// The 16 closed-loop poles of the half-car problem's given designs (1/30 s lags on both axles,
// the seat coupled) against NumPy's eigvals of the independent model (tests/data/
// half_car_closed_loop_poles.py). The loop's matrix spans K / tau ~ 1e7 next to 1 / M ~ 5e-4:
// unbalanced, Eigen's QR iteration was off by 1.2e-6 relative; balanced first (as LAPACK
// does), the poles agree to rounding.
TEST(HalfCar, ClosedLoopPolesOfTheProblemsDesignsMatchNumpy) {
  const Problem pb = testing::LoadProblem("problems/kubota-m110x-half-car.json");
  const nlohmann::json ref = testing::ReadJson("tests/data/half_car_closed_loop_poles.json").at("designs");
  ASSERT_EQ(ref.size(), 2u);
  for (const auto& [name, want] : ref.items()) {
    SCOPED_TRACE(name);
    const sim::PoleReport pr = sim::ClosedLoopPoles(pb.plant, pb.controller, pb.FindDesign(name)->K);
    // An integrator whose gain column is zero leaves the loop (its pole at 0).
    ASSERT_EQ(pr.poles.size() + want.at("zero_integrator_columns").get<size_t>(), want.at("real").size());
    for (const std::complex<double>& p : pr.poles) {
      double best = INFINITY;
      for (size_t i = 0; i < want.at("real").size(); ++i)
        best = std::min(best, std::abs(p - std::complex<double>(want.at("real")[i].get<double>(), want.at("imag")[i].get<double>())));
      EXPECT_LT(best, 1e-12 * std::max(1.0, std::abs(p))) << p;
    }
  }
}

}  // namespace
}  // namespace gaintune
