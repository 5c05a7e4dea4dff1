// Shared helpers of the test suite: reading committed reference data and problem files.
#pragma once

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "gaintune/core/evaluation.h"
#include "gaintune/core/problem.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/plant/state_space.h"

namespace gaintune::testing {

inline std::string SourcePath(const std::string& relative) {
  return std::string(GAINTUNE_SOURCE_DIR) + "/" + relative;
}

inline nlohmann::json ReadJsonFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  return nlohmann::json::parse(in);
}

inline nlohmann::json ReadJson(const std::string& relative) { return ReadJsonFile(SourcePath(relative)); }

inline Problem LoadProblem(const std::string& relative) {
  return io::LoadProblemFile(SourcePath(relative));
}

// The loader's message for a problem it refuses ("" when it accepts it).
inline std::string LoadError(const nlohmann::json& j) {
  try {
    io::ParseProblem(j.dump(), ".");
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

// x'' + 2 zeta wn x' + wn^2 x = wn^2 s: a plant whose "road" s is a force, output x (K = 0 makes
// it the textbook second-order step response).
inline plant::StateSpace SecondOrderPlant(double zeta, double wn) {
  plant::StateSpace p;
  p.A.resize(2, 2);
  p.A << 0, 1, -wn * wn, -2 * zeta * wn;
  p.B.resize(2, 1);
  p.B << 0, 1;
  p.E.resize(2, 1);
  p.E << 0, wn * wn;
  p.C.resize(1, 2);
  p.C << 1, 0;
  p.Complete();
  return p;
}

// The double-integrator tracking problem whose tuning optimum is known in closed form
// (tests/data/tracking_problem.json, its description derives it: k1 = k2 = 1 with |u| <= 1).
// A JSON array of rows as a matrix (the layout of the reference files in tests/data).
inline Eigen::MatrixXd MatrixFromJson(const nlohmann::json& j) {
  Eigen::MatrixXd M(static_cast<Eigen::Index>(j.size()), static_cast<Eigen::Index>(j.at(0).size()));
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    for (Eigen::Index k = 0; k < M.cols(); ++k) M(i, k) = j.at(i).at(k).get<double>();
  return M;
}

inline nlohmann::json TrackingProblem() { return ReadJson("tests/data/tracking_problem.json"); }

// The paper's quarter car over two plants with a tuner, a front and a Monte Carlo report.
inline nlohmann::json RobustTasksProblem() { return ReadJson("tests/data/robust_tasks_problem.json"); }
// Its plant block: the paper's tractor (REFERENCE.md section 1).
inline nlohmann::json PaperQuarterCarPlant() { return RobustTasksProblem().at("plant"); }

// A shell command's exit code and its stdout + stderr.
struct CommandOutput {
  int code;
  std::string text;
};
inline CommandOutput RunCommand(const std::string& cmd) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  std::string out;
  char buf[512];
  while (fgets(buf, sizeof buf, p)) out += buf;
  const int status = pclose(p);
  return {WEXITSTATUS(status), out};
}

// Relative difference with a floor, for comparing a computed value with a reference.
inline double RelDiff(double a, double b, double floor = 1e-300) {
  return std::abs(a - b) / std::max({std::abs(a), std::abs(b), floor});
}

// A problem (JSON) and its design "k" evaluated with trajectories kept, every scenario on `engine`.
struct DesignRun {
  Problem problem;
  DesignResult design;
};
inline DesignRun EvaluateDesignK(const nlohmann::json& problem_json, sim::Engine engine = sim::Engine::kAuto) {
  DesignRun r{io::ParseProblem(problem_json.dump(), "."), {}};
  for (Scenario& sc : r.problem.scenarios) sc.simulation.engine = engine;
  Evaluator ev(r.problem);
  EvaluationOptions o;
  o.keep_trajectories = true;
  r.design = ev.Evaluate("k", "given", r.problem.FindDesign("k")->K, o);
  return r;
}

// Largest |x| of a JSON array of numbers (0 when empty).
inline double MaxAbsOf(const nlohmann::json& v) {
  double m = 0;
  for (const auto& x : v) m = std::max(m, std::abs(x.get<double>()));
  return m;
}

// The SciPy hybrid references (tests/data/*_reference.py) list a case's switches as "events",
// each naming its "element": their count per class, class_of(element) in [0, classes).
template <typename F>
std::vector<int> CountReferenceEvents(const nlohmann::json& events, int classes, F class_of) {
  std::vector<int> n(static_cast<size_t>(classes), 0);
  for (const auto& e : events) ++n.at(static_cast<size_t>(class_of(e.at("element").template get<std::string>())));
  return n;
}

// The largest |value(k) - want_i| over a reference's sample times t_i, k the sample of t_i on the
// trajectory's grid of step dt (a failure, and infinity, when the grid does not hold t_i).
template <typename F>
double WorstOnReferenceSamples(const sim::Trajectory& tr, const nlohmann::json& t, const nlohmann::json& want, F value,
                               double dt = 1e-3) {
  double worst = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    const double ti = t[i].get<double>();
    const int k = static_cast<int>(std::lround(ti / dt));
    if (k < 0 || k >= tr.num_samples() || std::abs(tr.t(k) - ti) > 1e-12) {
      ADD_FAILURE() << "the trajectory has no sample at the reference's t = " << ti;
      return INFINITY;
    }
    worst = std::max(worst, std::abs(value(k) - want[i].get<double>()));
  }
  return worst;
}

}  // namespace gaintune::testing
