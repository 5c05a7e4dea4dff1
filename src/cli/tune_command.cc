// gaintune tune PROBLEM [--design NAME]... [--out DIR] [--quiet] [--checkpoint]
// Computes the closed-form designs, runs the tuners, evaluates every design on every scenario
// and against the requirements, and writes result.json, CSV and plots.
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <unistd.h>

#include "cli/common.h"
#include "gaintune/core/designs.h"
#include "gaintune/io/plots.h"
#include "gaintune/io/report.h"
#include "gaintune/tune/objective.h"
#include "gaintune/tune/ipopt_tuner.h"
#include "gaintune/tune/tuner.h"

namespace gaintune::cli {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void OnSignal(int) { g_stop.store(true); }

RequirementsReport Report(const tune::Objective& obj, const tune::CandidateValue& v) {
  RequirementsReport r;
  r.objective = v.objective;
  r.feasible = v.feasible;
  r.term_labels = obj.TermLabels();
  r.term_values = v.term_values;
  r.constraint_labels = obj.ConstraintLabels();
  r.constraint_values = v.constraint_values;
  r.constraint_bounds = v.constraint_bounds;
  for (double viol : v.violations) r.constraint_holds.push_back(viol <= tune::kConstraintTolerance);
  return r;
}

std::string RequirementsTable(const std::vector<DesignResult>& designs) {
  std::ostringstream os;
  for (const auto& d : designs) {
    if (!d.requirements) continue;
    const auto& r = *d.requirements;
    os << "requirements " << std::left << std::setw(14) << d.name << std::right << " objective "
       << std::setw(10) << std::setprecision(5) << r.objective << (r.feasible ? "  feasible" : "  INFEASIBLE");
    for (size_t i = 0; i < r.constraint_labels.size(); ++i)
      if (!r.constraint_holds[i])
        os << "\n    violated: " << r.constraint_labels[i] << " = " << r.constraint_values[i] << " > "
           << r.constraint_bounds[i];
    if (d.tuning)
      os << "\n    " << d.tuning->algorithm << " from " << d.tuning->start << ": " << d.tuning->status << ", "
         << d.tuning->evaluations << " evaluations, " << d.tuning->simulations << " simulations, "
         << std::setprecision(3) << d.tuning->wall_time_s << " s";
    os << "\n";
  }
  return os.str();
}

}  // namespace

void AddTuneCommand(CLI::App& app, std::vector<Command>& commands) {
  struct Args {
    std::string problem, out_dir;
    std::vector<std::string> designs;
    bool quiet = false, checkpoint = false;
  };
  auto a = std::make_shared<Args>();
  auto* sub = app.add_subcommand(
      "tune", "Compute the designs (lqr, place, tuners), simulate them, check the requirements; write result.json, CSV and plots");
  sub->add_option("PROBLEM", a->problem, "problem file (JSON)")->required();
  sub->add_option("--design", a->designs, "design to compute (repeatable; default: all)");
  sub->add_option("--out", a->out_dir, "output folder (default results/<problem name>/)");
  sub->add_flag("--quiet", a->quiet, "no progress on stderr");
  sub->add_flag("--checkpoint", a->checkpoint, "when interrupted, write the best designs found so far");
  commands.push_back({sub, [a]() {
    const auto pr = LoadOrThrow(a->problem);
    auto selected = SelectDesigns(pr, a->designs);
    const std::string out_dir = a->out_dir.empty() ? "results/" + pr.name : a->out_dir;
    // Closed-form designs first (tuners start from them).
    std::map<std::string, DesignOutcome> closed;
    for (const auto& d : pr.designs) {
      if (d.method == "tune") continue;
      closed[d.name] = ComputeDesignOrThrow(pr, d, a->problem);
    }
    std::unique_ptr<tune::Objective> objective;
    if (!pr.requirements.objective.empty()) {
      try {
        objective = std::make_unique<tune::Objective>(pr);
      } catch (const std::invalid_argument& e) {
        throw BadInput(a->problem + ": " + e.what());
      }
    }
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    const bool show_progress = !a->quiet && isatty(STDERR_FILENO);
    std::vector<std::pair<const DesignSpec*, Eigen::MatrixXd>> gains;
    std::map<std::string, TuningReport> tuning;
    bool interrupted = false;
    for (const auto* d : selected) {
      if (d->method != "tune") {
        gains.emplace_back(d, closed[d->name].K);
        continue;
      }
      if (interrupted) break;
      if (!objective) throw BadInput(a->problem + ": design " + d->name + " is a tuner and needs /requirements/objective");
      const auto& t = *d->tune;
      const Eigen::MatrixXd K0 = t.start == "given" ? t.start_K : closed[t.start].K;
      const auto t0 = std::chrono::steady_clock::now();
      auto last_print = t0;
      tune::ProgressFn progress;
      if (show_progress)
        progress = [&](const tune::TuneResult& r) {
          const auto now = std::chrono::steady_clock::now();
          if (now - t0 < std::chrono::seconds(1) || now - last_print < std::chrono::milliseconds(500)) return;
          last_print = now;
          std::fprintf(stderr, "\r%s: %ld/%ld evaluations, best %.6g%s   ", d->name.c_str(), r.evaluations,
                       t.max_evaluations, r.value.objective, r.feasible ? " (feasible)" : " (infeasible)");
        };
      tune::TuneResult r = t.algorithm == "ipopt" ? tune::RunIpopt(*objective, t, K0, progress, &g_stop) : tune::RunTuner(*objective, t, K0, progress, &g_stop);
      if (show_progress) std::fprintf(stderr, "\r%80s\r", "");
      TuningReport rep;
      rep.algorithm = r.algorithm;
      rep.status = r.status;
      rep.start = t.start;
      rep.ok = r.ok;
      rep.interrupted = r.interrupted;
      rep.evaluations = r.evaluations;
      rep.simulations = r.simulations;
      rep.wall_time_s = r.wall_time_s;
      rep.starts = r.starts;
      rep.seed = t.seed;
      rep.max_evaluations = t.max_evaluations;
      rep.engines = r.engines_used;
      for (const auto& h : r.history) {
        rep.history_evaluations.push_back(h.evaluation);
        rep.history_best_objective.push_back(h.best_objective);
        rep.history_feasible.push_back(h.feasible);
      }
      tuning[d->name] = rep;
      gains.emplace_back(d, r.K);
      if (r.interrupted || g_stop.load()) {
        interrupted = true;
        std::cerr << "interrupted: design " << d->name << " stopped after " << r.evaluations << " evaluations ("
                  << r.wall_time_s << " s), best objective " << r.value.objective << "\n";
      }
    }
    if (interrupted && !a->checkpoint) {
      std::cerr << "nothing written (use --checkpoint to keep the best designs found so far)\n";
      return 130;
    }
    EvaluationOptions opt;
    opt.keep_trajectories = true;
    opt.cross_check = pr.cross_check;
    Evaluator ev(pr);
    std::vector<DesignResult> results;
    for (const auto& [d, K] : gains) {
      auto r = ev.Evaluate(d->name, d->method, K, opt);
      r.description = d->description;
      if (d->method != "given" && d->method != "tune") r.outcome = closed[d->name];
      if (objective) r.requirements = Report(*objective, objective->Evaluate(K));
      if (tuning.count(d->name)) r.tuning = tuning[d->name];
      results.push_back(std::move(r));
    }
    std::cout << io::SummaryTable(pr, results) << RequirementsTable(results);
    io::RunInfo info;
    info.command = interrupted ? "tune (interrupted, checkpoint)" : "tune";
    auto files = io::WriteRunOutputs(pr, results, info, out_dir, "result.json");
    // Convergence of every tuner: best objective against evaluations.
    io::Panel panel;
    panel.ylabel = "best objective";
    panel.log_y = true;
    for (const auto& r : results) {
      if (!r.tuning || r.tuning->history_evaluations.empty()) continue;
      io::Curve c;
      c.label = r.name + " (" + r.tuning->algorithm + ")";
      const size_t n = r.tuning->history_evaluations.size();
      c.x.resize(n);
      c.y.resize(n);
      for (size_t i = 0; i < n; ++i) {
        c.x(i) = static_cast<double>(r.tuning->history_evaluations[i]);
        const double f = r.tuning->history_best_objective[i];
        c.y(i) = r.tuning->history_feasible[i] && f > 0 ? f : NAN;
      }
      panel.curves.push_back(std::move(c));
    }
    if (!panel.curves.empty() && io::PlottingAvailable()) {
      const std::string path = out_dir + "/plots/convergence.png";
      const std::string err = io::PlotPanels(path, pr.name + ": tuner convergence (feasible points)", "evaluations",
                                             {panel}, 1, 1000, 600);
      if (err.empty()) files.written.push_back(path);
      else files.warnings.push_back(err);
    }
    for (const auto& w : files.warnings) std::cerr << "warning: " << w << "\n";
    if (!a->quiet) std::cout << "wrote " << files.written.size() << " files to " << out_dir << "\n";
    return interrupted ? 130 : kExitOk;
  }});
}

}  // namespace gaintune::cli
