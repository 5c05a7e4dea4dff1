#include "gaintune/bench/bench_report.h"

#include <cmath>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>

#include "gaintune/core/version.h"

namespace gaintune::bench {
namespace {

using OJson = nlohmann::ordered_json;

OJson Num(double v) { return std::isfinite(v) ? OJson(v) : OJson(nullptr); }

std::string Cell(double v, int precision = 4) {
  if (!std::isfinite(v)) return "-";
  std::ostringstream os;
  os << std::setprecision(precision) << v;
  return os.str();
}

std::string Seconds(double s) {
  std::ostringstream os;
  os << std::setprecision(3);
  if (s >= 1) os << s << " s";
  else if (s >= 1e-3) os << s * 1e3 << " ms";
  else os << s * 1e6 << " us";
  return os.str();
}

}  // namespace

std::string BenchJson(const Problem& pr, const MethodBenchOptions& o, const MethodBenchResult& r,
                      const std::vector<MicroResult>& micro, const std::string& micro_note) {
  OJson j;
  j["format"] = "gaintune-bench/1";
  j["problem"] = {{"name", pr.name}, {"file", pr.source_path}, {"sha256", pr.source_sha256}};
  j["budget"] = o.budget;
  j["seeds"] = o.seeds;
  j["start"] = r.start_design;
  j["best_objective"] = Num(r.best_objective);
  OJson methods = OJson::array();
  for (const auto& s : r.summary) {
    OJson runs = OJson::array();
    for (const auto& run : r.runs) {
      if (run.method != s.method) continue;
      OJson hist = OJson::array();
      for (size_t i = 0; i < run.result.history.size(); ++i) {
        const auto& h = run.result.history[i];
        if (i == 0 || i + 1 == run.result.history.size() || h.best_objective != run.result.history[i - 1].best_objective ||
            h.feasible != run.result.history[i - 1].feasible)
          hist.push_back({h.evaluation, Num(h.best_objective), h.feasible});
      }
      OJson K = OJson::array();
      for (Eigen::Index i = 0; i < run.result.K.rows(); ++i) {
        OJson row = OJson::array();
        for (Eigen::Index k = 0; k < run.result.K.cols(); ++k) row.push_back(Num(run.result.K(i, k)));
        K.push_back(row);
      }
      runs.push_back({{"seed", run.seed},
                      {"algorithm", run.result.algorithm},
                      {"status", run.result.status},
                      {"objective", Num(run.result.value.objective)},
                      {"feasible", run.result.feasible},
                      {"evaluations", run.result.evaluations},
                      {"simulations", run.result.simulations},
                      {"evaluations_to_1_percent", run.evaluations_to_1_percent ? OJson(*run.evaluations_to_1_percent) : OJson(nullptr)},
                      {"wall_time_s", Num(run.result.wall_time_s)},
                      {"settling_time_s", Num(run.settling_time_s)},
                      {"overshoot_percent", Num(run.overshoot_percent)},
                      {"rebound_percent", Num(run.rebound_percent)},
                      {"comfort_aw", Num(run.comfort_aw)},
                      {"K", K},
                      {"history", hist}});
    }
    methods.push_back({{"method", ToString(s.method)},
                       {"stochastic", s.stochastic},
                       {"runs", s.runs},
                       {"feasible_runs", s.feasible_runs},
                       {"median_objective", Num(s.median_objective)},
                       {"min_objective", Num(s.min_objective)},
                       {"max_objective", Num(s.max_objective)},
                       {"median_evaluations_to_1_percent", s.median_evaluations_to_1_percent ? Num(*s.median_evaluations_to_1_percent) : OJson(nullptr)},
                       {"median_wall_time_s", Num(s.median_wall_time_s)},
                       {"median_settling_time_s", Num(s.median_settling_time_s)},
                       {"median_overshoot_percent", Num(s.median_overshoot_percent)},
                       {"median_rebound_percent", Num(s.median_rebound_percent)},
                       {"median_comfort_aw", Num(s.median_comfort_aw)},
                       {"runs_detail", runs}});
  }
  j["methods"] = methods;
  if (!r.front_summary.empty()) {
    OJson fronts = OJson::array();
    for (const auto& [design, ref] : r.front_reference_points) {
      OJson runs = OJson::array();
      for (const auto& fr : r.front_runs) {
        if (fr.design != design) continue;
        runs.push_back({{"algorithm", ToString(fr.algorithm)},
                        {"seed", fr.seed},
                        {"status", fr.front.status},
                        {"points", fr.front.points.size()},
                        {"evaluations", fr.front.evaluations},
                        {"feasible_evaluations", fr.front.feasible_evaluations},
                        {"hypervolume", Num(fr.hypervolume)},
                        {"wall_time_s", Num(fr.front.wall_time_s)}});
      }
      OJson summary = OJson::array();
      for (const auto& sm : r.front_summary) {
        if (sm.design != design) continue;
        summary.push_back({{"algorithm", ToString(sm.algorithm)},
                           {"runs", sm.runs},
                           {"median_hypervolume", Num(sm.median_hypervolume)},
                           {"min_hypervolume", Num(sm.min_hypervolume)},
                           {"max_hypervolume", Num(sm.max_hypervolume)},
                           {"median_points", Num(sm.median_points)},
                           {"median_evaluations", Num(sm.median_evaluations)},
                           {"median_wall_time_s", Num(sm.median_wall_time_s)}});
      }
      OJson rp = OJson::array();
      for (double x : ref) rp.push_back(Num(x));
      fronts.push_back({{"design", design}, {"reference_point", rp}, {"summary", summary}, {"runs", runs}});
    }
    j["fronts"] = fronts;
  }
  OJson refs = OJson::array();
  for (const auto& ref : r.references)
    refs.push_back({{"design", ref.design}, {"method", ToString(ref.method)}, {"objective", Num(ref.value.objective)},
                    {"feasible", ref.value.feasible}});
  j["references"] = refs;
  OJson mj = OJson::object();
  for (const auto& m : micro) mj[m.name] = Num(m.median_s);
  j["micro"] = mj;
  if (!micro_note.empty()) j["micro_note"] = micro_note;
  OJson md = OJson::array();
  for (const auto& m : micro)
    md.push_back({{"name", m.name}, {"median_s", Num(m.median_s)}, {"min_s", Num(m.min_s)}, {"max_s", Num(m.max_s)},
                  {"repetitions", m.repetitions}, {"iterations", m.iterations}, {"description", m.description}});
  j["micro_detail"] = md;
  j["provenance"] = {{"tool", "gaintune"}, {"version", Version()}, {"git_commit", GitCommit()},
                     {"note", "wall-clock medians on a shared machine: compare ratios within one run"}};

  return j.dump(2) + "\n";
}

std::string BenchMarkdown(const Problem& pr, const MethodBenchOptions& o, const MethodBenchResult& r,
                          const std::vector<MicroResult>& micro, const std::string& micro_note,
                          int micro_repetitions) {
  std::ostringstream m;
  m << "# Tuning methods on " << pr.name << "\n\n"
    << "Same start (`" << r.start_design << "`), budget " << o.budget << " evaluations per run, "
    << o.seeds << " seeds for stochastic methods (1.." << o.seeds << "). Objective: ";
  for (size_t i = 0; i < r.term_labels.size(); ++i) m << (i ? " + " : "") << "w x " << r.term_labels[i];
  m << "; constraints: ";
  for (size_t i = 0; i < r.constraint_labels.size(); ++i) m << (i ? ", " : "") << r.constraint_labels[i];
  m << ". Best feasible objective of any run: " << Cell(r.best_objective, 6) << ".\n\n"
    << "| method | runs (feasible) | objective median [min, max] | settling s | overshoot % | rebound % | comfort a_w | evals to 1 % of best | wall time |\n"
    << "|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& s : r.summary)
    m << "| " << ToString(s.method) << " | " << s.runs << " (" << s.feasible_runs << ") | " << Cell(s.median_objective)
      << " [" << Cell(s.min_objective) << ", " << Cell(s.max_objective) << "] | " << Cell(s.median_settling_time_s)
      << " | " << Cell(s.median_overshoot_percent, 3) << " | " << Cell(s.median_rebound_percent, 3) << " | " << Cell(s.median_comfort_aw) << " | "
      << (s.median_evaluations_to_1_percent ? Cell(*s.median_evaluations_to_1_percent, 6) : std::string("never")) << " | "
      << Seconds(s.median_wall_time_s) << " |\n";
  m << "\nReference rows (closed-form designs, not tuned):\n\n| design | method | objective | feasible |\n|---|---|---|---|\n";
  for (const auto& ref : r.references)
    m << "| " << ref.design << " | " << ToString(ref.method) << " | " << Cell(ref.value.objective) << " | "
      << (ref.value.feasible ? "yes" : "no") << " |\n";
  if (!r.front_summary.empty()) {
    m << "\nPareto fronts (hypervolume against one reference point per design; NSGA-II with seeds 1.."
      << o.seeds << " at about " << o.budget << " evaluations, the epsilon-constraint sweep with "
      << "budget / (points + 2) evaluations per tuner run):\n\n"
      << "| design | algorithm | runs | hypervolume median [min, max] | points | evaluations | wall time |\n"
      << "|---|---|---|---|---|---|---|\n";
    for (const auto& sm : r.front_summary)
      m << "| " << sm.design << " | " << ToString(sm.algorithm) << " | " << sm.runs << " | " << Cell(sm.median_hypervolume, 5)
        << " [" << Cell(sm.min_hypervolume, 5) << ", " << Cell(sm.max_hypervolume, 5) << "] | " << Cell(sm.median_points, 4)
        << " | " << Cell(sm.median_evaluations, 6) << " | " << Seconds(sm.median_wall_time_s) << " |\n";
  }
  if (!micro.empty()) {
    m << "\nMicro-benchmarks (median of " << micro_repetitions << " repetitions, this run):\n\n| kernel | median | what one call does |\n|---|---|---|\n";
    for (const auto& k : micro) m << "| " << k.name << " | " << Seconds(k.median_s) << " | " << k.description << " |\n";
  } else if (!micro_note.empty()) {
    m << "\n" << micro_note << "\n";
  }
  // Issue 6 targets against the peers measured on this machine (REFERENCE.md section 7).
  auto micro_of = [&](const std::string& name) {
    for (const auto& k : micro)
      if (k.name == name) return k.median_s;
    return static_cast<double>(NAN);
  };
  const double exact = micro_of("simulate_exact_road_step"), cvode = micro_of("simulate_cvode_road_step");
  const double eval = micro_of("evaluate_candidate");
  constexpr double kScipyExact_s = 0.20e-3, kScipyNelderMead2000_s = 0.54;  // REFERENCE.md section 7
  auto verdict = [](double measured, double target) {
    if (!std::isfinite(measured)) return std::string("not measured");
    std::ostringstream os;
    os << std::setprecision(3);
    if (measured <= target) os << "met";
    else os << "MISSED by " << measured / target << "x";
    return os.str();
  };
  if (!micro.empty()) {
    m << "\nTargets (issues 2 and 6; peer times from REFERENCE.md section 7, measured on a quiet machine):\n\n"
      << "| target | measured | verdict |\n|---|---|---|\n"
      << "| exact simulation of the 10 s road step <= SciPy / 10 = 20 us | " << Seconds(exact) << " | "
      << verdict(exact, kScipyExact_s / 10) << " |\n"
      << "| CVODE simulation of the 10 s road step <= 0.5 ms | " << Seconds(cvode) << " | " << verdict(cvode, 0.5e-3) << " |\n"
      << "| 2000 evaluations of this problem's objective <= SciPy Nelder-Mead / 10 = 54 ms (2000 x evaluate_candidate) | "
      << Seconds(2000 * eval) << " | " << verdict(2000 * eval, kScipyNelderMead2000_s / 10) << " |\n"
      << "\nsimulate_exact_road_step is the selective path a tuner uses (the plant loop, the suspension deflection "
         "only); simulate_exact_full_state and simulate_exact_all_rows above keep every state or every row. "
         "evaluate_candidate is tune::Objective::Evaluate on this problem's requirements, with every scenario "
         "they read (the peers' objective is a single 10 s road step: bench/peers/last_run.md compares real "
         "2000-evaluation runs on it, same machine, same run).\n"
      << "\nWhy a target is missed: the exact engine costs about one multiply-add per loop state and input-generator "
         "state (7 on the paper loop) for each sampled row and sample, plus a new gain's matrix exponential and "
         "stacked output rows; CVODE at rtol 1e-10 (the tolerance the engines' 1e-6 cross-check needs) takes "
         "about 4 500 BDF steps of about 2 us each in SUNDIALS' dense solver and vector operations, and even at "
         "rtol 1e-4 (500 steps) it stays above 1 ms.\n";
  }
  return m.str();
}

io::Panel BenchConvergencePanel(const MethodBenchResult& r) {
// Convergence: the median-objective run of each method.
  io::Panel panel;
  panel.ylabel = "best feasible objective";
  panel.log_y = true;
  for (const auto& s : r.summary) {
    if (s.median_run < 0) continue;
    const auto& h = r.runs[s.median_run].result.history;
    io::Curve c;
    c.label = std::string(ToString(s.method));
    c.x.resize(static_cast<Eigen::Index>(h.size()));
    c.y.resize(static_cast<Eigen::Index>(h.size()));
    for (size_t i = 0; i < h.size(); ++i) {
      c.x(i) = static_cast<double>(h[i].evaluation);
      c.y(i) = h[i].feasible && h[i].best_objective > 0 ? h[i].best_objective : NAN;
    }
    panel.curves.push_back(std::move(c));
  }
  return panel;
}

}  // namespace gaintune::bench
