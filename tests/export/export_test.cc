// Firmware export: the generated C99 is compiled with gcc -std=c99 -Wall -Wextra -Werror
// -pedantic, run over its test vectors and compared with gaintune's own C++ controller step;
// the sampled-loop check, the observer and the CLI end to end.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>

#include "gaintune/core/evaluation.h"
#include "gaintune/core/version.h"
#include "gaintune/design/lqr.h"
#include "gaintune/export/c_codegen.h"
#include "gaintune/export/discrete_controller.h"
#include "gaintune/export/fixed_point.h"
#include "gaintune/export/sampled_loop.h"
#include "test_util.h"

namespace gaintune {
namespace {

namespace fs = std::filesystem;
using exporting::FixedPointFormat;
using exporting::ObserverKind;
using ::testing::HasSubstr;

// A frozen copy of the paper's problem (problems/ evolves with other work).
constexpr const char* kProblem = "tests/data/export_kubota.json";

struct ShellRun {
  int code = -1;
  std::string output;
};

ShellRun Shell(const std::string& cmd) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  ShellRun r;
  if (!p) return r;
  char buf[512];
  while (fgets(buf, sizeof buf, p)) r.output += buf;
  const int status = pclose(p);
  r.code = WEXITSTATUS(status);
  return r;
}

bool HaveGcc() { return Shell("gcc --version").code == 0; }

fs::path Temp(const std::string& name) {
  fs::path p = fs::path(::testing::TempDir()) / ("gaintune_export_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

Eigen::MatrixXd PaperK() { return (Eigen::MatrixXd(1, 5) << 250, 500, 300, 200, 150).finished(); }

// LQR on the paper plant augmented with the integral of y (REFERENCE.md section 1 weights).
Eigen::MatrixXd PaperLqrK(const Problem& pr) {
  const auto& P = pr.plant;
  const int n = P.num_states();
  const int y = pr.controller.integral_outputs.at(0);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n + 1, n + 1), B = Eigen::MatrixXd::Zero(n + 1, 1);
  A.topLeftCorner(n, n) = P.A;
  A.block(n, 0, 1, n) = P.C.row(y);
  B.topRows(n) = P.B;
  Eigen::VectorXd q(5);
  q << 1e4, 1e2, 1e4, 1, 1e5;
  const Eigen::MatrixXd Q = q.asDiagonal();
  const Eigen::MatrixXd R = Eigen::MatrixXd::Constant(1, 1, 1e-6);
  return design::ContinuousLqr(A, B, Q, R, Eigen::MatrixXd()).K;
}

struct Exported {
  exporting::DiscreteController c;
  exporting::SampledTrajectory tr;
  exporting::SampledCheck check;
  exporting::FirmwareExport fw;
};

Exported Export(const Problem& pr, const std::string& name, const Eigen::MatrixXd& K, double Ts, ObserverKind obs,
                FixedPointFormat fx) {
  Exported e;
  exporting::DiscreteControllerOptions o;
  o.sample_time_s = Ts;
  o.observer = obs;
  e.c = exporting::MakeDiscreteController(pr, name, K, o);
  const Scenario& sc = exporting::ChooseScenario(pr, "");
  e.tr = exporting::SimulateSampled(pr, e.c, sc, {});
  e.check = exporting::CheckSampledLoop(pr, e.c, K, sc, e.tr, {});
  exporting::CodegenOptions co;
  co.fixed_point = fx;
  e.fw = exporting::GenerateFirmware(pr, e.c, e.tr, e.check, co);
  return e;
}

void Write(const fs::path& dir, const exporting::FirmwareExport& fw) {
  for (const auto& [name, content] : fw.files) std::ofstream(dir / name, std::ios::binary) << content;
}

// Compiles and runs the harness; returns its output (the test fails on a compiler message).
std::string CompileAndRun(const fs::path& dir, const std::string& prefix) {
  const std::string exe = (dir / (prefix + "_test")).string();
  const ShellRun cc = Shell("gcc -std=c99 -Wall -Wextra -Werror -pedantic -O2 -o " + exe + " " + (dir / (prefix + ".c")).string() +
                       " " + (dir / (prefix + "_test_main.c")).string());
  EXPECT_EQ(cc.code, 0) << cc.output;
  EXPECT_EQ(cc.output, "") << "compiler messages";
  const ShellRun r = Shell(exe);
  EXPECT_EQ(r.code, 0) << r.output;
  return r.output;
}

double Field(const std::string& out, const std::string& line_start, const std::string& key) {
  const std::regex re(line_start + R"([^\n]*)" + key + R"( ([-+0-9.eE]+|nan|inf))");
  std::smatch m;
  if (!std::regex_search(out, m, re)) {
    ADD_FAILURE() << "no " << line_start << " ... " << key << " in\n" << out;
    return NAN;
  }
  return std::stod(m[1]);
}

// Tolerances of the issue: double = the C++ step to rounding, float 1e-5 of the peak.
constexpr double kDoubleTol = exporting::kDoubleRelativeTolerance;
constexpr double kFloatTol = exporting::kFloatRelativeTolerance;

void CheckVariants(const Problem& pr, const std::string& name, const Eigen::MatrixXd& K, ObserverKind obs,
                   FixedPointFormat fx) {
  if (!HaveGcc()) GTEST_SKIP() << "gcc not found";
  const Exported e = Export(pr, name, K, 1e-3, obs, fx);
  const fs::path dir = Temp(name + "_" + exporting::ToString(obs) + "_" + exporting::ToString(fx));
  Write(dir, e.fw);
  const std::string out = CompileAndRun(dir, e.fw.prefix);
  EXPECT_LE(Field(out, "double", "max_rel_error"), kDoubleTol) << out;
  EXPECT_LE(Field(out, "float", "max_rel_error"), kFloatTol) << out;
  const double bound = Field(out, "fixed\\[0\\]", "bound");
  EXPECT_NEAR(bound, e.fw.fixed.error_bound(0), 1e-9 * bound);
  EXPECT_LE(Field(out, "fixed\\[0\\]", "max_abs_error"), bound) << out;
  EXPECT_THAT(out, HasSubstr("PASS"));
  std::printf("[ export %s observer %s %s ] %s", name.c_str(), exporting::ToString(obs), exporting::ToString(fx),
              out.c_str());
}

TEST(Export, PaperDesignFullStateQ15) {
  CheckVariants(testing::LoadProblem(kProblem), "paper", PaperK(), ObserverKind::kNone, FixedPointFormat::kQ15);
}
TEST(Export, PaperDesignFullStateQ31) {
  CheckVariants(testing::LoadProblem(kProblem), "paper", PaperK(), ObserverKind::kNone, FixedPointFormat::kQ31);
}
TEST(Export, LqrDesignFullStateQ31) {
  const Problem pr = testing::LoadProblem(kProblem);
  CheckVariants(pr, "lqr", PaperLqrK(pr), ObserverKind::kNone, FixedPointFormat::kQ31);
}
TEST(Export, LqrDesignKalmanQ15) {
  const Problem pr = testing::LoadProblem(kProblem);
  CheckVariants(pr, "lqr", PaperLqrK(pr), ObserverKind::kKalman, FixedPointFormat::kQ15);
}
// The LQR gain with the Luenberger observer gave a float error of 1.2e-5 of the peak with the
// plain float recursion, above the 1e-5 requirement; the estimate as a float pair (issue 17) keeps
// it below.
TEST(Export, LqrDesignLuenbergerQ31) {
  const Problem pr = testing::LoadProblem(kProblem);
  CheckVariants(pr, "lqr", PaperLqrK(pr), ObserverKind::kLuenberger, FixedPointFormat::kQ31);
}
TEST(Export, PaperDesignLuenbergerQ15) {
  CheckVariants(testing::LoadProblem(kProblem), "paper", PaperK(), ObserverKind::kLuenberger, FixedPointFormat::kQ15);
}
TEST(Export, PaperDesignKalmanQ31) {
  CheckVariants(testing::LoadProblem(kProblem), "paper", PaperK(), ObserverKind::kKalman, FixedPointFormat::kQ31);
}

TEST(Export, SecondGenerationIsByteIdentical) {
  const Problem pr = testing::LoadProblem(kProblem);
  const Exported a = Export(pr, "paper", PaperK(), 1e-3, ObserverKind::kLuenberger, FixedPointFormat::kQ15);
  const Exported b = Export(pr, "paper", PaperK(), 1e-3, ObserverKind::kLuenberger, FixedPointFormat::kQ15);
  ASSERT_EQ(a.fw.files.size(), 5u);
  ASSERT_EQ(a.fw.files.size(), b.fw.files.size());
  for (size_t i = 0; i < a.fw.files.size(); ++i) {
    EXPECT_EQ(a.fw.files[i].first, b.fw.files[i].first);
    EXPECT_TRUE(a.fw.files[i].second == b.fw.files[i].second) << a.fw.files[i].first;
  }
  const std::string& h = a.fw.files[0].second;
  EXPECT_THAT(h, HasSubstr("Problem: kubota-m110x"));
  EXPECT_THAT(h, HasSubstr("Design:  paper"));
  EXPECT_THAT(h, HasSubstr(std::string("gaintune ") + Version()));
  EXPECT_THAT(h, HasSubstr("u = -K z, integral of +y"));
  EXPECT_THAT(h, HasSubstr("[2] suspension_deflection [m]"));
  EXPECT_THAT(h, HasSubstr("Ts = 0.001 s"));
}

TEST(Export, DoubleCIsTheCxxStepAndGainsArePrintedWith17Digits) {
  const Problem pr = testing::LoadProblem(kProblem);
  const Exported e = Export(pr, "lqr", PaperLqrK(pr), 1e-3, ObserverKind::kNone, FixedPointFormat::kNone);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", e.c.Kx(0, 0));
  EXPECT_THAT(e.fw.files[1].second, HasSubstr(buf));
  EXPECT_EQ(e.fw.files[1].second.find("malloc"), std::string::npos);
  EXPECT_EQ(e.fw.files[1].second.find("math.h"), std::string::npos);
}

// The estimate converges from a wrong start on the noise-free ZOH plant at the observer's rate.
TEST(Export, ObserverEstimateConverges) {
  const Problem pr = testing::LoadProblem(kProblem);
  for (ObserverKind kind : {ObserverKind::kLuenberger, ObserverKind::kKalman}) {
    exporting::DiscreteControllerOptions o;
    o.observer = kind;
    const auto c = exporting::MakeDiscreteController(pr, "paper", PaperK(), o);
    ASSERT_EQ(c.nm, 2);
    double rho = 0;
    for (const auto& z : c.observer_poles) rho = std::max(rho, std::abs(z));
    EXPECT_LT(rho, 1.0) << exporting::ToString(kind);
    Eigen::VectorXd x(4);
    x << 0.02, 0.1, 0.01, -0.3;
    auto s = exporting::InitialState(c);  // xpred = 0: wrong by x
    const double e0 = x.norm();
    Eigen::VectorXd u;
    const int steps = 3000;  // 3 s: the slowest observer pole is about -3.5 1/s
    for (int k = 0; k < steps; ++k) {
      exporting::Step(c, &s, c.Cm * x, &u);
      if (k == steps - 1) break;
      x = c.Ad * x + c.Bd * u;
    }
    const double e = (s.xhat - x).norm();
    EXPECT_LT(e, 1e-3 * e0 + 2 * std::pow(rho, steps) * e0) << exporting::ToString(kind);
  }
  // Luenberger: poles where asked, exp(p Ts).
  exporting::DiscreteControllerOptions o;
  o.observer = ObserverKind::kLuenberger;
  const auto c = exporting::MakeDiscreteController(pr, "paper", PaperK(), o);
  bool has_capped_tyre_pole = false;
  for (const auto& z : c.observer_poles)
    if (std::abs(std::log(z).real() / 1e-3 + 500) < 1e-6 * 500) has_capped_tyre_pole = true;
  EXPECT_TRUE(has_capped_tyre_pole) << "4 x -227 1/s capped at 0.5 / Ts = 500 1/s";
}

TEST(Export, AntiWindupHoldsTheIntegratorWhileSaturated) {
  Problem pr = testing::LoadProblem(kProblem);
  pr.controller.max_force = Eigen::VectorXd::Constant(1, 100.0);
  const auto c = exporting::MakeDiscreteController(pr, "paper", PaperK(), {});
  auto s = exporting::InitialState(c);
  Eigen::VectorXd meas = Eigen::VectorXd::Zero(4), u, v;
  meas(2) = 1.0;  // y = 1 m: v = -300 - 150 q < -100, and dq = Ts y > 0 pushes v further down
  exporting::Step(c, &s, meas, &u, &v);
  EXPECT_DOUBLE_EQ(u(0), -100.0);
  EXPECT_DOUBLE_EQ(v(0), -300.0);
  EXPECT_EQ(s.q(0), 0.0) << "held";
  meas(2) = -0.1;  // now dq < 0 pulls v back up (v = +30 stays inside): integrates
  exporting::Step(c, &s, meas, &u, &v);
  EXPECT_DOUBLE_EQ(s.q(0), -1e-4);
}

TEST(Export, SampledCheckAtOneMillisecondMatchesContinuous) {
  const Problem pr = testing::LoadProblem(kProblem);
  const Exported e = Export(pr, "paper", PaperK(), 1e-3, ObserverKind::kNone, FixedPointFormat::kNone);
  EXPECT_TRUE(e.check.ok()) << ::testing::PrintToString(e.check.warnings);
  EXPECT_TRUE(e.check.poles.stable);
  EXPECT_NEAR(e.check.pole_sample_product, 0.2268, 1e-3);
  for (const auto& m : e.check.metrics) {
    std::printf("[ 1 ms ] %s: continuous %.6g sampled %.6g\n", m.name.c_str(), m.continuous, m.sampled);
    if (std::isfinite(m.continuous) && m.continuous != 0) {
      EXPECT_LT(std::abs(m.sampled - m.continuous) / std::abs(m.continuous), 0.01) << m.name;
    }
  }
}

// The sampled loop has the plant the continuous loop has: the actuator's lag (the firmware's
// command held, the force lagging) and a seat on the body. The lag changes the response by far
// more than the check's 1 %, so a sampled loop on the bare plant would fail it.
TEST(Export, SampledLoopHasTheActuatorLagAndTheSeat) {
  nlohmann::json j = testing::ReadJson(kProblem);
  const Problem bare = io::ParseProblem(j.dump(), ".");
  j["controller"]["actuator"] = {{"time_constant_s", 1.0 / 30}};  // the realistic spool lag
  j["plant"]["seat"] = testing::ReadJson("tests/data/seat_problems.json").at("bump").at("plant").at("seat");
  const Problem pr = io::ParseProblem(j.dump(), ".");
  const Eigen::MatrixXd K = PaperLqrK(bare);
  const Exported e = Export(pr, "lqr", K, 1e-3, ObserverKind::kNone, FixedPointFormat::kNone);
  EXPECT_TRUE(e.check.ok()) << ::testing::PrintToString(e.check.warnings);
  const Exported b = Export(bare, "lqr", K, 1e-3, ObserverKind::kNone, FixedPointFormat::kNone);
  int compared = 0;
  for (size_t i = 0; i < e.check.metrics.size(); ++i) {
    const auto& m = e.check.metrics[i];
    std::printf("[ lag + seat ] %s: continuous %.6g sampled %.6g (without them %.6g)\n", m.name.c_str(),
                m.continuous, m.sampled, b.check.metrics[i].continuous);
    if (!std::isfinite(m.continuous) || std::abs(m.continuous) < 0.01) continue;  // a 1e-8 % rebound: noise
    EXPECT_LT(std::abs(m.sampled - m.continuous) / std::abs(m.continuous), 0.01) << m.name;
    if (std::abs(m.continuous - b.check.metrics[i].continuous) > 0.05 * std::abs(m.continuous)) ++compared;
  }
  EXPECT_GE(compared, 1);  // the lag and the seat matter
  // The plant's control_force output is the lagged force, not the held command.
  const int fo = pr.plant.OutputIndex("control_force");
  const int k = 5;  // 5 ms in: the force is still rising towards the command
  EXPECT_GT(std::abs(e.tr.Y_fine(fo, k * 10) - e.tr.U_fine(0, k * 10)), 1e-3 * std::abs(e.tr.U_fine(0, k * 10)));
}

// The half car (two actuators, the rear road a wheelbase later): the sampled loop drives the
// rear road too, the check compares like with like, and the MIMO C harness agrees with the C++
// step (tests/data/half_car_problem.json, the reference gain with the 1/30 s lags).
TEST(Export, HalfCarSampledLoopHasTheRearRoad) {
  const Problem pr = io::ParseProblem(testing::ReadJson("tests/data/half_car_problem.json").dump(), ".");
  const Eigen::MatrixXd K = pr.designs[0].K;
  const Exported e = Export(pr, "reference", K, 1e-3, ObserverKind::kNone, FixedPointFormat::kNone);
  EXPECT_TRUE(e.check.ok()) << ::testing::PrintToString(e.check.warnings);
  ASSERT_GE(e.check.metrics.size(), 2u);
  // Within 3 %: the peak forces of this stiff gain feel the 1 ms hold most (1.9 % front).
  for (const auto& m : e.check.metrics) {
    if (std::isfinite(m.continuous) && std::abs(m.continuous) >= 0.01) {
      EXPECT_LT(std::abs(m.sampled - m.continuous) / std::abs(m.continuous), 0.03) << m.name;
    }
  }
  // Sample by sample against the continuous loop, on the rear deflection after the rear tyre's
  // kerb (1.0125 s): within 1 % of its peak (the zero-order hold of a 1 ms controller).
  Evaluator ev(pr);
  EvaluationOptions o;
  o.keep_trajectories = true;
  o.stationary = false;
  ScenarioResult r;
  ev.EvaluateScenario(K, pr.scenarios[0], o, &r);
  const int yr = pr.plant.OutputIndex("rear_suspension_deflection");
  const int row = r.trajectory.RowIndex(yr);
  ASSERT_GE(row, 0);
  const double peak = r.outputs[yr].peak;
  ASSERT_GT(peak, 0.01);
  int checked = 0;
  for (int k = 0; k < e.tr.t_fine.size(); k += 10) {
    const double t = e.tr.t_fine(k);
    if (t < 1.0 || t > 3.0) continue;
    const int j = static_cast<int>(std::lround(t / 1e-3));
    EXPECT_NEAR(e.tr.Y_fine(yr, k), r.trajectory.Y(row, j), 0.01 * peak) << t;
    ++checked;
  }
  EXPECT_GT(checked, 100);
  if (!HaveGcc()) GTEST_SKIP() << "gcc not found";
  const fs::path dir = Temp("half_car");
  Write(dir, e.fw);
  const std::string out = CompileAndRun(dir, e.fw.prefix);
  EXPECT_LE(Field(out, "double", "max_rel_error"), kDoubleTol) << out;
}

TEST(Export, FiftyMillisecondsWarnsForTheTyreMode) {
  const Problem pr = testing::LoadProblem(kProblem);
  const Exported e = Export(pr, "paper", PaperK(), 50e-3, ObserverKind::kNone, FixedPointFormat::kNone);
  ASSERT_FALSE(e.check.ok());
  bool tyre = false;
  for (const auto& w : e.check.warnings) {
    std::printf("[ 50 ms ] warning: %s\n", w.c_str());
    if (w.find("fastest continuous closed-loop pole |s| = 226.8") != std::string::npos) tyre = true;
  }
  EXPECT_TRUE(tyre);
}

TEST(Export, BadOptionsNameTheField) {
  const Problem pr = testing::LoadProblem(kProblem);
  exporting::DiscreteControllerOptions o;
  o.sample_time_s = 0;
  EXPECT_THAT([&] { exporting::MakeDiscreteController(pr, "paper", PaperK(), o); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("sample_time_s = 0 must be > 0")));
  o.sample_time_s = 1e-3;
  o.observer = ObserverKind::kLuenberger;
  o.measured_outputs = {"nope"};
  EXPECT_THAT([&] { exporting::MakeDiscreteController(pr, "paper", PaperK(), o); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("'nope' is not a plant output")));
  o.measured_outputs = {"tyre_deflection"};
  EXPECT_THAT([&] { exporting::MakeDiscreteController(pr, "paper", PaperK(), o); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("depends on the actuator or the road")));
  EXPECT_THAT([&] { exporting::MakeDiscreteController(pr, "paper", Eigen::MatrixXd::Ones(1, 4), {}); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("must be a finite 1 x 5 matrix")));
}

// ---- the command line ----

ShellRun Cli(const std::string& args) { return Shell(std::string(GAINTUNE_CLI) + " " + args); }

fs::path SimulatedResult(const fs::path& dir) {
  const fs::path problem = dir / "kubota.json";
  fs::copy_file(testing::SourcePath(kProblem), problem, fs::copy_options::overwrite_existing);
  const ShellRun r = Cli("simulate " + problem.string() + " --design paper --quiet --out " + (dir / "sim").string());
  EXPECT_EQ(r.code, 0) << r.output;
  return dir / "sim" / "simulation.json";
}

TEST(ExportCli, SimulateThenExportEndToEnd) {
  const fs::path dir = Temp("cli");
  const fs::path result = SimulatedResult(dir);
  const fs::path out = dir / "fw";
  const ShellRun r = Cli("export " + result.string() + " --design paper --target c --sample-time 0.001 --fixed-point q15 "
                    "--observer kalman --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"gt_paper.h", "gt_paper.c", "gt_paper_vectors.h", "gt_paper_test_main.c", "gt_paper.json"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  const auto j = testing::ReadJsonFile((out / "gt_paper.json").string());
  EXPECT_EQ(j["sample_time_s"], 0.001);
  EXPECT_EQ(j["observer"]["kind"], "kalman");
  EXPECT_EQ(j["fixed_point"]["format"], "q15");
  EXPECT_EQ(j["gains"]["Kx"][0][3], 200.0);
  EXPECT_EQ(j["states"][2]["name"], "suspension_deflection");
  if (HaveGcc()) {
    const std::string o = CompileAndRun(out, "gt_paper");
    EXPECT_THAT(o, HasSubstr("PASS"));
  }
}

TEST(ExportCli, StrictExitsThreeAndWritesNothingAtFiftyMilliseconds) {
  const fs::path dir = Temp("strict");
  const fs::path result = SimulatedResult(dir);
  const ShellRun w = Cli("export " + result.string() + " --design paper --sample-time 0.05 --out " + (dir / "loose").string());
  EXPECT_EQ(w.code, 0) << w.output;
  EXPECT_THAT(w.output, HasSubstr("warning: fastest continuous closed-loop pole"));
  const ShellRun s = Cli("export " + result.string() + " --design paper --sample-time 0.05 --strict --out " +
                    (dir / "strict").string());
  EXPECT_EQ(s.code, 3) << s.output;
  EXPECT_THAT(s.output, HasSubstr("--strict"));
  EXPECT_FALSE(fs::exists(dir / "strict"));
}

TEST(ExportCli, BadArgumentsExitTwoAndWriteNothing) {
  const fs::path dir = Temp("bad");
  const fs::path result = SimulatedResult(dir);
  const fs::path out = dir / "fw";
  struct Case {
    std::string args, message;
  };
  const std::vector<Case> cases = {
      {result.string() + " --design nope --sample-time 0.001", "--design nope: no such design"},
      {result.string() + " --design paper --sample-time 0", "--sample-time 0: must be > 0"},
      {result.string() + " --design paper --sample-time -0.001", "must be > 0"},
      {(dir / "missing.json").string() + " --design paper --sample-time 0.001", "cannot read result file"},
      {result.string() + " --design paper --sample-time 0.001 --target rust", "only 'c'"},
      {result.string() + " --design paper --sample-time 0.001 --observer magic", "unknown observer 'magic' (valid: none, luenberger, kalman)"},
      {result.string() + " --design paper --sample-time 0.001 --fixed-point q7", "unknown fixed-point format 'q7' (valid: none, q15, q31)"},
  };
  for (const auto& c : cases) {
    const ShellRun r = Cli("export " + c.args + " --out " + out.string());
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.output;
    EXPECT_THAT(r.output, HasSubstr(c.message)) << c.args;
    EXPECT_FALSE(fs::exists(out)) << c.args;
  }
}

}  // namespace
}  // namespace gaintune
