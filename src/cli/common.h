// Shared pieces of the command line: exit codes, loading with bad-input reporting, and the
// registry each command file adds itself to.
#pragma once

#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "gaintune/core/evaluation.h"
#include "gaintune/core/problem.h"

namespace gaintune::cli {

constexpr int kExitOk = 0;
constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;

// Bad user input found by a command: printed as "error: ..." with exit code 2.
struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A parsed subcommand and what running it does.
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};

// Loads and checks a problem file; any problem becomes BadInput naming the file and JSON path.
Problem LoadOrThrow(const std::string& path);

// The designs named on the command line (all when empty); an unknown name is BadInput.
std::vector<const DesignSpec*> SelectDesigns(const Problem& problem, const std::vector<std::string>& names);

// ComputeDesign, with a refused design (std::invalid_argument) turned into BadInput naming the
// file, the design's JSON path (and its field: R, Q, N, poles, when the message is about one) and
// the rule, e.g. "p.json/designs/1/R: design lqr: ContinuousLqr: R is not positive definite ...".
DesignOutcome ComputeDesignOrThrow(const Problem& problem, const DesignSpec& design, const std::string& file);

// Computes the closed-form designs (given, lqr, place) among `designs` and evaluates them;
// a design that cannot be computed (bad weights, unstabilisable, ...) is BadInput.
std::vector<DesignResult> ComputeAndEvaluate(const Problem& problem,
                                             const std::vector<const DesignSpec*>& designs,
                                             const EvaluationOptions& options);

// Each command file defines one of these.
void AddValidateCommand(CLI::App& app, std::vector<Command>& commands);
void AddSimulateCommand(CLI::App& app, std::vector<Command>& commands);
void AddExportCommand(CLI::App& app, std::vector<Command>& commands);
void AddTuneCommand(CLI::App& app, std::vector<Command>& commands);
void AddBenchCommand(CLI::App& app, std::vector<Command>& commands);

}  // namespace gaintune::cli
