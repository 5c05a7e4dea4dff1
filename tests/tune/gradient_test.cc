// Every gradient of the Ipopt surrogates (objective and each constraint) against central finite
// differences, on the paper problem and on a small second-order problem.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <nlohmann/json.hpp>

#include "gaintune/core/designs.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/tune/objective.h"
#include "tune/smooth_objective.h"

namespace gaintune::tune {
namespace {

using Json = nlohmann::json;

// Central differences in the log-gain variables: truncation error h^2/6 |S'''| and rounding
// error ~ eps_S |S| / h, eps_S ~ 1e-14 being the noise of a surrogate made of ~1e4 exactly
// propagated steps. h = 1e-5 (a 0.001 % change of a gain) puts both near 1e-9 relative for
// the ISTSE, rms and Lyapunov surrogates; the KS aggregates (rho ~ 1e3 over a scale of 1) have
// |S'''| up to ~rho^2 |S'|, i.e. h^2 rho^2 / 6 ~ 2e-5 worst case, in practice far less since the
// dominant samples move smoothly; the measured errors are printed.
constexpr double kStep = 1e-5;
// Accepted error of each gradient entry relative to the largest entry of its gradient row.
constexpr double kRelativeTolerance = 1e-5;

struct Check {
  double worst_f = 0;
  std::vector<double> worst_g;
};

Check CheckGradients(SmoothObjective& s, const std::vector<double>& x0) {
  const int n = s.num_variables(), m = s.num_constraints();
  SmoothValue v;
  s.Evaluate(x0.data(), true, &v);
  EXPECT_TRUE(v.ok) << v.failure;
  Check c;
  c.worst_g.assign(m, 0);
  const double fscale = std::max(v.grad_f.cwiseAbs().maxCoeff(), 1e-300);
  for (int i = 0; i < n; ++i) {
    std::vector<double> xp = x0, xm = x0;
    xp[i] += kStep;
    xm[i] -= kStep;
    SmoothValue vp, vm;
    s.Evaluate(xp.data(), false, &vp);
    s.Evaluate(xm.data(), false, &vm);
    EXPECT_TRUE(vp.ok && vm.ok);
    const double fd = (vp.f - vm.f) / (2 * kStep);
    const double ef = std::abs(fd - v.grad_f(i)) / fscale;
    c.worst_f = std::max(c.worst_f, ef);
    EXPECT_LE(ef, kRelativeTolerance) << "objective, variable " << i << ": exact " << v.grad_f(i) << " fd " << fd;
    for (int j = 0; j < m; ++j) {
      const double gscale = std::max(v.jac_g.row(j).cwiseAbs().maxCoeff(), 1e-300);
      const double fdg = (vp.g(j) - vm.g(j)) / (2 * kStep);
      const double eg = std::abs(fdg - v.jac_g(j, i)) / gscale;
      c.worst_g[j] = std::max(c.worst_g[j], eg);
      EXPECT_LE(eg, kRelativeTolerance) << s.ConstraintLabels()[j] << ", variable " << i << ": exact "
                                        << v.jac_g(j, i) << " fd " << fd;
    }
  }
  return c;
}

void Print(const char* what, const SmoothObjective& s, const Check& c) {
  std::printf("[%s] objective: max rel error %.2e\n", what, c.worst_f);
  const auto labels = s.ConstraintLabels();
  for (size_t j = 0; j < labels.size(); ++j) std::printf("[%s] %s: max rel error %.2e\n", what, labels[j].c_str(), c.worst_g[j]);
}

Problem Paper() { return io::LoadProblemFile(std::string(GAINTUNE_SOURCE_DIR) + "/problems/kubota-m110x.json"); }

Eigen::MatrixXd Lqr(const Problem& p) { return ComputeDesign(p, *p.FindDesign("lqr")).K; }

TEST(Gradient, PaperProblemEverySurrogateAtTheLqrStartAndAwayFromIt) {
  const Problem p = Paper();
  Objective obj(p);
  const Eigen::MatrixXd K0 = Lqr(p);
  SmoothObjective s(p, K0, obj.bounds(), obj.Evaluate(K0));
  ASSERT_EQ(s.num_variables(), 5);
  // peak force, stationary comfort, travel, tyre load, spectral abscissa (settling and rebound
  // constraints have no surrogate).
  ASSERT_EQ(s.num_constraints(), 5);
  Print("paper, lqr", s, CheckGradients(s, std::vector<double>(5, 0.0)));
  Print("paper, moved", s, CheckGradients(s, {0.3, -0.2, 0.1, 0.25, -0.15}));
}

// The double integrator of tuner_test.cc in error coordinates, with a term of every kind that
// applies to it: rms (exact ISE), ISTSE (settling term), KS peak force and peak |e|, abscissa.
Json SecondOrder() {
  return Json::parse(R"({
    "name": "second_order",
    "plant": {"type": "state_space", "A": [[0, 1], [0, 0]], "B": [[0], [1]], "E": [[0], [0]],
              "E1": [[-1], [0]], "C": [[1, 0]], "state_names": ["e", "v"], "output_names": ["e"],
              "disturbance_names": ["r"]},
    "simulation": {"horizon_s": 20, "output_step_s": 0.001},
    "scenarios": [{"name": "step", "channel": "r", "input": {"type": "step", "amplitude": 1}},
                  {"name": "ramp", "channel": "r", "input": {"type": "ramp_step", "amplitude": 1, "rise_time_s": 0.5004}}],
    "requirements": {"objective": [{"metric": "rms", "scenario": "step", "output": "e"},
                                   {"metric": "settling_time_s", "scenario": "ramp", "output": "e", "weight": 0.1}],
                     "constraints": [{"metric": "peak_control_N", "scenario": "step", "max": 1},
                                     {"metric": "peak", "scenario": "ramp", "output": "e", "max": 0.5},
                                     {"metric": "rms_control_N", "scenario": "ramp", "max": 1},
                                     {"metric": "spectral_abscissa", "max": -0.2}]},
    "designs": [{"name": "start", "K": [[0.5, 2.0]]}]})");
}

TEST(Gradient, SecondOrderProblemEverySurrogate) {
  // The ramp's rise time 0.5004 s ends off the 1 ms grid: the partial steps are checked too.
  const Problem p = io::ParseProblem(SecondOrder().dump(), ".");
  Objective obj(p);
  const Eigen::MatrixXd K0 = p.FindDesign("start")->K;
  SmoothObjective s(p, K0, obj.bounds(), obj.Evaluate(K0));
  ASSERT_EQ(s.num_constraints(), 4);
  Print("second order, start", s, CheckGradients(s, {0.0, 0.0}));
  Print("second order, moved", s, CheckGradients(s, {0.4, -0.3}));
}

TEST(Gradient, SurrogatesAgreeWithTheTrueMetricsWhereTheyShould) {
  const Problem p = Paper();
  Objective obj(p);
  const Eigen::MatrixXd K0 = Lqr(p);
  const CandidateValue truth = obj.Evaluate(K0);
  SmoothObjective s(p, K0, obj.bounds(), truth);
  SmoothValue v;
  const std::vector<double> x(5, 0.0);
  s.Evaluate(x.data(), false, &v);
  ASSERT_TRUE(v.ok);
  // The objective is scaled to the true objective's size at the start.
  EXPECT_NEAR(v.f, 1.0, 1e-12);
  for (int j = 0; j < s.num_constraints(); ++j) {
    const int src = s.constraint_sources()[j];
    const Metric m = p.requirements.constraints[src].ref.metric;
    const std::string metric(ToString(m));
    const double t = truth.constraint_values[src], sur = v.constraint_surrogates(j);
    if (m == Metric::kStationaryComfortAw || m == Metric::kSpectralAbscissa) {
      // The same Lyapunov equation / eigenvalue: equal to rounding.
      EXPECT_NEAR(sur, t, 1e-9 * std::abs(t)) << metric;
    } else {
      // KS: never below the sampled maximum, at most kKsOverestimate of the bound above it.
      EXPECT_GE(sur, t * (1 - 1e-12)) << metric;
      EXPECT_LE(sur - t, kKsOverestimate * obj.bounds()[src]) << metric;
    }
  }
}

}  // namespace
}  // namespace gaintune::tune
