// gaintune command line: a thin layer that parses arguments, calls the library and prints.
// Exit codes: 0 done, 2 bad input (nothing written), 1 internal error.
#include <iostream>

#include "cli/common.h"
#include "gaintune/core/version.h"

int main(int argc, char** argv) {
  using namespace gaintune::cli;
  CLI::App app{"gaintune: full-state-feedback gain design for suspensions and linear plants"};
  app.set_version_flag("--version", std::string(gaintune::Version()) + " (" + gaintune::GitCommit() + ")");
  app.require_subcommand(1);
  std::vector<Command> commands;
  AddValidateCommand(app, commands);
  AddSimulateCommand(app, commands);
  AddExportCommand(app, commands);
  AddTuneCommand(app, commands);
  AddBenchCommand(app, commands);
#ifndef GAINTUNE_NO_SERVICE
  AddServeCommand(app, commands);
  AddWorkerCommand(app, commands);
  AddSubmitCommand(app, commands);
  AddFetchCommand(app, commands);
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitBadInput;
  }
  try {
    for (const auto& c : commands)
      if (c.app->parsed()) return c.run();
  } catch (const BadInput& e) {
    std::cerr << "error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "internal error: " << e.what() << "\n";
    return kExitInternal;
  }
  return kExitOk;
}
