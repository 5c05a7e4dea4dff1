// gaintune bench PROBLEM [--methods M]... [--seeds N] [--budget EVALUATIONS] [--out DIR]
// Compares tuning methods under one budget and times the kernels; writes bench.json, bench.md and
// plots/convergence.png (default folder results/bench/<problem name>/).
#include <iostream>

#include "cli/common.h"

namespace gaintune::cli {

void AddBenchCommand(CLI::App& app, std::vector<Command>& commands) {
  struct Args {
    std::string problem, out_dir, start;
    std::vector<std::string> methods;
    int seeds = 3;
    long budget = 500;
    int micro_repetitions = 9;
    bool no_micro = false;
  };
  auto a = std::make_shared<Args>();
  auto* sub = app.add_subcommand("bench", "Compare tuning methods on a problem under one budget; time the kernels");
  sub->add_option("PROBLEM", a->problem, "problem file (JSON) with requirements")->required();
  sub->add_option("--methods", a->methods, "tuner algorithms (default: all): " + ValidNames<Algorithm>());
  sub->add_option("--seeds", a->seeds, "runs of each stochastic method (default 3)")->check(CLI::Range(1, 100));
  sub->add_option("--budget", a->budget, "evaluations per run (default 500)")->check(CLI::Range(1L, 1000000L));
  sub->add_option("--start", a->start, "start design (default: the first tuner's start, else lqr)");
  sub->add_option("--micro-repetitions", a->micro_repetitions, "repetitions of each micro-benchmark (median)")
      ->check(CLI::Range(1, 1000));
  sub->add_flag("--no-micro", a->no_micro, "skip the micro-benchmarks");
  sub->add_option("--out", a->out_dir, "output folder (default results/bench/<problem name>/)");
  commands.push_back({sub, [a]() {
    job::JobSpec spec;
    spec.kind = job::JobKind::kBench;
    for (const auto& m : a->methods) {
      const auto alg = TryParse<Algorithm>(m);
      if (!alg) throw BadInput("--methods " + m + ": unknown method (valid: " + ValidNames<Algorithm>() + ")");
      spec.bench.methods.push_back(*alg);
    }
    const auto pr = LoadOrThrow(a->problem);
    spec.bench.seeds = a->seeds;
    spec.bench.budget = a->budget;
    spec.bench.start = a->start;
    spec.bench.micro = !a->no_micro;
    spec.bench.micro_repetitions = a->micro_repetitions;
    const std::string out_dir = a->out_dir.empty() ? "results/bench/" + pr.name : a->out_dir;
    const auto r = RunCliJob(pr, spec, out_dir, true);
    std::cout << r.report;
    if (r.status == job::JobStatus::kSucceeded)
      std::cout << "\nwrote " << out_dir << "/bench.json, bench.md, plots/convergence.png\n";
    return ExitCodeOf(r);
  }});
}

}  // namespace gaintune::cli
