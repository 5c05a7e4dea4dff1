// gaintune tune PROBLEM [--design NAME]... [--out DIR] [--quiet] [--checkpoint] [--resume RESULT]
// Computes the closed-form designs, runs the tuners, evaluates every design on every scenario
// and against the requirements, and writes result.json, CSV and plots (the job layer's tune job).
#include <iostream>

#include "cli/common.h"
#include "gaintune/io/problem_file.h"

namespace gaintune::cli {

void AddTuneCommand(CLI::App& app, std::vector<Command>& commands) {
  struct Args {
    std::string problem, out_dir, resume;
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
  sub->add_option("--resume", a->resume,
                  "continue the tuners of a result.json written with --checkpoint, with their remaining budgets");
  commands.push_back({sub, [a]() {
    const auto pr = LoadOrThrow(a->problem);
    job::JobSpec spec;
    spec.kind = job::JobKind::kTune;
    spec.designs = a->designs;
    spec.checkpoint = a->checkpoint;
    if (!a->resume.empty()) {
      try {
        spec.resume = job::CheckpointsOfResult(io::ReadTextFileGuarded(a->resume, "result file", io::kMaxResultFileBytes));
      } catch (const std::exception& e) {
        throw BadInput("--resume " + a->resume + ": " + e.what());
      }
    }
    const std::string out_dir = a->out_dir.empty() ? "results/" + pr.name : a->out_dir;
    return RunAndReport(pr, spec, out_dir, a->quiet);
  }});
}

}  // namespace gaintune::cli
