// gaintune validate PROBLEM; gaintune simulate PROBLEM [--design NAME]... [--out DIR]
#include <iostream>

#include "cli/common.h"

namespace gaintune::cli {

void AddValidateCommand(CLI::App& app, std::vector<Command>& commands) {
  auto path = std::make_shared<std::string>();
  auto* sub = app.add_subcommand("validate", "Check a problem file and print what it holds (writes nothing)");
  sub->add_option("PROBLEM", *path, "problem file (JSON)")->required();
  commands.push_back({sub, [path]() {
    const auto pr = LoadOrThrow(*path);
    try {
      job::CheckDesigns(pr);
    } catch (const job::JobInputError& e) {
      throw BadInput(e.what());
    }
    std::cout << *path << ": valid. Plant " << ToString(pr.plant_type) << " (" << pr.plant.num_states() << " states, "
              << pr.plant.num_inputs() << " inputs, " << pr.plant.num_disturbances() << " disturbances, "
              << pr.plant.num_outputs() << " outputs" << (pr.plant.seat ? ", a seat and driver (4 states)" : "")
              << "), " << pr.controller.num_integrators()
              << " integrator(s), " << pr.scenarios.size() << " scenario(s), " << pr.designs.size()
              << " design(s).\n";
    for (const auto& sc : pr.scenarios)
      if (sc.delayed)
        std::cout << "  scenario " << sc.name << ": its input on front_road, and on " << sc.delayed->channel_name << " "
                  << sc.delayed->delay_s << " s later\n";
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
  sub->add_option("--design", a->designs, "design to simulate (repeatable; default: all closed-form designs)");
  sub->add_option("--out", a->out_dir, "output folder (default results/<problem name>/)");
  sub->add_flag("--quiet", a->quiet, "print only the table");
  commands.push_back({sub, [a]() {
    const auto pr = LoadOrThrow(a->problem);
    job::JobSpec spec;
    spec.kind = job::JobKind::kSimulate;
    spec.designs = a->designs;
    const std::string out_dir = a->out_dir.empty() ? "results/" + pr.name : a->out_dir;
    return RunAndReport(pr, spec, out_dir, a->quiet);
  }});
}

}  // namespace gaintune::cli
