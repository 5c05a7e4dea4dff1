// gaintune validate PROBLEM; gaintune simulate PROBLEM [--design NAME]... [--out DIR]
#include <iostream>

#include "cli/common.h"
#include "gaintune/core/designs.h"
#include "gaintune/core/evaluation.h"
#include "gaintune/io/report.h"

namespace gaintune::cli {

void AddValidateCommand(CLI::App& app, std::vector<Command>& commands) {
  auto path = std::make_shared<std::string>();
  auto* sub = app.add_subcommand("validate", "Check a problem file and print what it holds (writes nothing)");
  sub->add_option("PROBLEM", *path, "problem file (JSON)")->required();
  commands.push_back({sub, [path]() {
    const auto pr = LoadOrThrow(*path);
    for (const auto& d : pr.designs) {
      if (d.method == "tune") continue;
      ComputeDesignOrThrow(pr, d, *path);
    }
    std::cout << *path << ": valid. Plant " << pr.plant_type << " (" << pr.plant.num_states() << " states, "
              << pr.plant.num_inputs() << " inputs, " << pr.plant.num_disturbances() << " disturbances, "
              << pr.plant.num_outputs() << " outputs), " << pr.controller.num_integrators()
              << " integrator(s), " << pr.scenarios.size() << " scenario(s), " << pr.designs.size()
              << " design(s).\n";
    return kExitOk;
  }});
}

void AddSimulateCommand(CLI::App& app, std::vector<Command>& commands) {
  struct Args {
    std::string problem, out_dir;
    std::vector<std::string> designs;
    bool quiet = false;
  };
  auto a = std::make_shared<Args>();
  auto* sub = app.add_subcommand(
      "simulate", "Simulate designs on every scenario; print a table; write simulation.json, CSV and plots");
  sub->add_option("PROBLEM", a->problem, "problem file (JSON)")->required();
  sub->add_option("--design", a->designs, "design to simulate (repeatable; default: all)");
  sub->add_option("--out", a->out_dir, "output folder (default results/<problem name>/)");
  sub->add_flag("--quiet", a->quiet, "print only the table");
  commands.push_back({sub, [a]() {
    const auto pr = LoadOrThrow(a->problem);
    auto designs = SelectDesigns(pr, a->designs);
    if (a->designs.empty()) {
      // Tuned designs come from 'gaintune tune'; simulate all the others.
      std::vector<const DesignSpec*> closed;
      for (const auto* d : designs)
        if (d->method != "tune") closed.push_back(d);
      if (closed.size() != designs.size() && !a->quiet)
        std::cout << "(tuner designs are computed by 'gaintune tune'; simulating the "
                  << closed.size() << " closed-form designs)\n";
      designs = closed;
    }
    const std::string out_dir = a->out_dir.empty() ? "results/" + pr.name : a->out_dir;
    EvaluationOptions opt;
    opt.keep_trajectories = true;
    opt.cross_check = pr.cross_check;
    for (const auto* d : designs)
      if (d->method == "tune")
        throw BadInput("design " + d->name + " is tuned by optimisation: run 'gaintune tune'");
    const auto results = ComputeAndEvaluate(pr, designs, opt);
    std::cout << io::SummaryTable(pr, results);
    io::RunInfo info;
    info.command = "simulate";
    const auto files = io::WriteRunOutputs(pr, results, info, out_dir, "simulation.json");
    for (const auto& w : files.warnings) std::cerr << "warning: " << w << "\n";
    if (!a->quiet) std::cout << "wrote " << files.written.size() << " files to " << out_dir << "\n";
    return kExitOk;
  }});
}

}  // namespace gaintune::cli
