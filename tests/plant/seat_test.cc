// The seat and driver (plant/seat.h, plant.seat) against an independent SciPy reference
// (tests/data/seat_reference.py, output seat_reference.json): the seat's transmissibility from the
// second-order equations as polynomials, the stationary a_w of the quarter car with the seat on
// its body by frequency-domain integration, and a bump by Radau at rtol 1e-10.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <nlohmann/json.hpp>

#include "gaintune/core/evaluation.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/plant/seat.h"
#include "test_util.h"

namespace gaintune {
namespace {

using Json = nlohmann::json;

plant::SeatParams ReferenceSeat(const Json& p) {
  plant::SeatParams s;
  s.seat_mass_kg = p.at("m_s");
  s.seat_stiffness_N_per_m = p.at("k_s");
  s.seat_damping_Ns_per_m = p.at("c_s");
  s.driver_mass_kg = p.at("m_d");
  s.driver_natural_frequency_Hz = p.at("f_d");
  s.driver_damping_ratio = p.at("zeta_d");
  return s;
}

Problem SeatProblem(const char* which, bool with_seat = true) {
  Json j = testing::ReadJson("tests/data/seat_problems.json").at(which);
  if (!with_seat) j["plant"].erase("seat");
  return io::ParseProblem(j.dump(), ".");
}

double Rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

TEST(Seat, TransmissibilityMatchesThePolynomialReference) {
  const Json ref = testing::ReadJson("tests/data/seat_reference.json");
  const plant::SeatFilter f = plant::SeatModel(ReferenceSeat(ref.at("seat_params")));
  const Json& tr = ref.at("transmissibility");
  const auto& fs = tr.at("f_hz");
  ASSERT_GE(fs.size(), 5u);
  for (size_t i = 0; i < fs.size(); ++i) {
    const double hz = fs[i];
    const std::complex<double> s(0, 2 * M_PI * hz);
    const Eigen::Matrix4cd M = s * Eigen::Matrix4cd::Identity() - f.A.cast<std::complex<double>>();
    const std::complex<double> h = (f.C.cast<std::complex<double>>() *
                                    M.partialPivLu().solve(f.B.cast<std::complex<double>>()))(0);
    EXPECT_LT(Rel(std::abs(h), tr.at("magnitude")[i]), 1e-10) << hz << " Hz";
    EXPECT_NEAR(std::arg(h), tr.at("phase_rad")[i].get<double>(), 1e-10) << hz << " Hz";
  }
  // Closed form: a seat moves with the floor at DC.
  EXPECT_NEAR((-f.C * f.A.inverse() * f.B)(0), 1.0, 1e-12);
}

TEST(Seat, StationarySeatComfortMatchesFrequencyDomainIntegration) {
  const Json ref = testing::ReadJson("tests/data/seat_reference.json").at("stationary");
  const Problem p = SeatProblem("stationary");
  ASSERT_TRUE(p.plant.seat.has_value());
  Evaluator ev(p);
  const StationaryComfort st = ev.Stationary(Eigen::MatrixXd::Zero(1, 4), p.scenarios[0]);
  EXPECT_LT(Rel(st.road_velocity_intensity, ref.at("W")), 1e-12);
  ASSERT_TRUE(st.weighted_rms && st.seat_weighted_rms);
  const Json& fd = ref.at("frequency_domain");
  EXPECT_LT(Rel(*st.weighted_rms, fd.at("body_aw")), 1e-8);
  EXPECT_LT(Rel(*st.seat_weighted_rms, fd.at("seat_aw")), 1e-8);
  EXPECT_NEAR(*st.seat_weighted_rms, 0.4269, 1e-4);
  const int acc = p.plant.OutputIndex("body_acceleration");
  EXPECT_LT(Rel(st.output_rms(acc), fd.at("body_accel")), 1e-10);
  // The seat pushes back on the body: without it, REFERENCE.md section 4's 1.2500 and 1.0054.
  const Problem bare = SeatProblem("stationary", false);
  const StationaryComfort sb = Evaluator(bare).Stationary(Eigen::MatrixXd::Zero(1, 4), bare.scenarios[0]);
  EXPECT_NEAR(sb.output_rms(acc), 1.2500, 5e-5);
  EXPECT_NEAR(*sb.weighted_rms, 1.0054, 5e-5);
  EXPECT_FALSE(sb.seat_weighted_rms.has_value());
  EXPECT_GT(std::abs(*st.weighted_rms - *sb.weighted_rms), 0.01);
}

// Both engines: the exact one (a linear loop) and CVODE at a tight tolerance.
class SeatBump : public ::testing::TestWithParam<sim::Engine> {};

TEST_P(SeatBump, SeatComfortMatchesRadau) {
  const Json ref = testing::ReadJson("tests/data/seat_reference.json").at("time_response");
  Problem p = SeatProblem("bump");
  p.scenarios[0].simulation.engine = GetParam();
  Evaluator ev(p);
  EvaluationOptions o;
  o.keep_trajectories = true;
  ScenarioResult r;
  ev.EvaluateScenario(Eigen::MatrixXd::Zero(1, 4), p.scenarios[0], o, &r);
  ASSERT_TRUE(r.status.ok) << r.status.message;
  EXPECT_EQ(r.status.engine, GetParam() == sim::Engine::kExact ? "exact" : "cvode");
  ASSERT_TRUE(r.comfort && r.seat_comfort);
  const double tol = GetParam() == sim::Engine::kExact ? 1e-7 : 1e-5;
  EXPECT_LT(Rel(r.seat_comfort->aw_rms, ref.at("seat_aw")), tol);
  EXPECT_LT(Rel(r.seat_comfort->vdv, ref.at("seat_vdv")), tol);
  EXPECT_LT(Rel(r.seat_comfort->mtvv, ref.at("seat_mtvv")), tol);
  EXPECT_NEAR(r.seat_comfort->mtvv_time_s, ref.at("seat_mtvv_time_s").get<double>(), 1.5e-3);
  EXPECT_LT(Rel(r.comfort->aw_rms, ref.at("body_aw")), tol);
  EXPECT_LT(Rel(r.comfort->vdv, ref.at("body_vdv")), tol);
  const sim::Trajectory& tr = r.trajectory;
  const int seat_row = tr.RowIndex(r.seat_acceleration_row);
  ASSERT_GE(seat_row, 0);
  EXPECT_LT(Rel(tr.Y.row(seat_row).cwiseAbs().maxCoeff(), ref.at("peak_seat_acceleration")), 1e-6);
  for (const auto& [t, v] : ref.at("seat_acceleration_samples").items()) {
    const int k = static_cast<int>(std::lround(std::stod(t) / 1e-3));
    EXPECT_NEAR(tr.Y(seat_row, k), v.get<double>(), 1e-6 * 15.6) << "t = " << t;
  }
  // In the result's flat metrics (the engines' cross-check compares them).
  bool found = false;
  for (const auto& [name, value] : FlattenMetrics(r))
    if (name == "seat_comfort_aw") found = value == r.seat_comfort->aw_rms;
  EXPECT_TRUE(found);
}

TEST(Seat, LoopPolesAreTheCoupledModes) {
  // Body, wheel, seat and driver: 8 poles of the passive loop, from the physical equations.
  const Json ref = testing::ReadJson("tests/data/seat_reference.json").at("time_response");
  const Problem p = SeatProblem("bump");
  const sim::PoleReport r = sim::ClosedLoopPoles(p.plant, p.controller, Eigen::MatrixXd::Zero(1, 4));
  ASSERT_EQ(r.poles.size(), 8u);
  for (size_t i = 0; i < 8; ++i) {
    const std::complex<double> want(ref.at("poles_re")[i].get<double>(), ref.at("poles_im")[i].get<double>());
    EXPECT_LT(std::abs(r.poles[i] - want), 1e-9 * std::abs(want)) << i << ": " << r.poles[i] << " vs " << want;
  }
  EXPECT_TRUE(r.stable);
  // The seat's weight is carried by the tyre: (M1 + M2 + m_s + m_d) g.
  EXPECT_NEAR(p.roles.static_tyre_load_N, (700 + 90 + 25 + 75) * 9.80665, 1e-9);
}

INSTANTIATE_TEST_SUITE_P(Engines, SeatBump, ::testing::Values(sim::Engine::kExact, sim::Engine::kCvode));

TEST(Seat, SelectiveObjectivePathReadsTheSeat) {
  // A tuner's selective evaluation asks for the seat alone: the same a_w as the full path.
  Problem p = SeatProblem("bump");
  Evaluator ev(p);
  ScenarioResult full, sel;
  EvaluationOptions o;
  ev.EvaluateScenario(Eigen::MatrixXd::Zero(1, 4), p.scenarios[0], o, &full);
  EvaluationOptions s;
  s.selective = true;
  s.comfort = false;
  s.control = false;
  s.rms = false;
  ev.EvaluateScenario(Eigen::MatrixXd::Zero(1, 4), p.scenarios[0], s, &sel);
  ASSERT_TRUE(full.seat_comfort && sel.seat_comfort);
  EXPECT_FALSE(sel.comfort.has_value());
  EXPECT_LT(Rel(sel.seat_comfort->aw_rms, full.seat_comfort->aw_rms), 1e-10);  // other rounding
}

using testing::LoadError;

TEST(Seat, LoaderRefusesBadSeats) {
  const Json base = testing::ReadJson("tests/data/seat_problems.json").at("bump");
  Json j = base;
  j["plant"]["seat"]["mass_kg"] = -1;
  EXPECT_NE(LoadError(j).find("/plant/seat/mass_kg"), std::string::npos) << LoadError(j);
  j = base;
  j["plant"]["seat"].erase("driver");
  EXPECT_NE(LoadError(j).find("/plant/seat"), std::string::npos);
  EXPECT_NE(LoadError(j).find("driver"), std::string::npos) << LoadError(j);
  j = base;
  j["plant"]["seat"]["driver"]["damping_ratio"] = -0.1;
  EXPECT_NE(LoadError(j).find("/plant/seat/driver/damping_ratio"), std::string::npos) << LoadError(j);
  j = base;
  j["plant"]["seat"]["spring"] = 1;
  EXPECT_NE(LoadError(j).find("spring"), std::string::npos) << LoadError(j);
  // A seat metric needs a seat.
  j = base;
  j["plant"].erase("seat");
  j["requirements"] = {{"objective", {{{"metric", "seat_comfort_aw"}, {"scenario", "bump"}}}}};
  EXPECT_NE(LoadError(j).find("needs a plant with a seat"), std::string::npos) << LoadError(j);
  j["plant"]["seat"] = base["plant"]["seat"];
  EXPECT_EQ(LoadError(j), "");
  // A state-space plant does not say where its body is.
  Json ss = {{"name", "ss"},
             {"plant", {{"type", "state_space"}, {"A", {{-1}}}, {"B", {{1}}}, {"E", {{1}}},
                        {"seat", base["plant"]["seat"]}}},
             {"scenarios", {{{"name", "s"}, {"channel", "w0"}, {"input", {{"type", "step"}, {"amplitude", 1}}}}}},
             {"designs", {{{"name", "k"}, {"K", {{0}}}}}}};
  EXPECT_NE(LoadError(ss).find("/plant/seat: a seat needs a quarter_car plant"), std::string::npos) << LoadError(ss);
}

}  // namespace
}  // namespace gaintune
