// Shared pieces of the command line: exit codes, loading with bad-input reporting, running a job
// with the terminal as its progress consumer and SIGINT/SIGTERM as its cancel, and the registry
// each command file adds itself to. No pipeline logic lives here: that is the job layer's.
#pragma once

#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "gaintune/core/problem.h"
#include "gaintune/job/job.h"

namespace gaintune::cli {

constexpr int kExitOk = 0;
constexpr int kExitInternal = 1;
constexpr int kExitBadInput = 2;
constexpr int kExitCheckFailed = 3;   // export --strict: the sampled loop fails its check
constexpr int kExitInterrupted = 130;  // SIGINT / SIGTERM (128 + SIGINT)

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

// Runs a job into the folder `out_dir`: a progress line on stderr for tuners (unless quiet or
// stderr is not a terminal), SIGINT / SIGTERM cancel the job (a second one ends the process),
// JobInputError becomes BadInput. Prints the job's report on stdout and its warnings on stderr.
job::JobResult RunCliJob(const Problem& problem, const job::JobSpec& spec, const std::string& out_dir, bool quiet);

// RunCliJob, then the report on stdout, "wrote N files to DIR" (unless quiet) and the exit code.
int RunAndReport(const Problem& problem, const job::JobSpec& spec, const std::string& out_dir, bool quiet);

// The exit code of a finished job (0, 130 cancelled, 3 check failed, 1 failed), after printing
// its message.
int ExitCodeOf(const job::JobResult& result);

// Each command file defines one of these.
void AddValidateCommand(CLI::App& app, std::vector<Command>& commands);
void AddSimulateCommand(CLI::App& app, std::vector<Command>& commands);
void AddExportCommand(CLI::App& app, std::vector<Command>& commands);
void AddTuneCommand(CLI::App& app, std::vector<Command>& commands);
void AddBenchCommand(CLI::App& app, std::vector<Command>& commands);
// The service and its clients (serve_command.cc, submit_command.cc).
void AddServeCommand(CLI::App& app, std::vector<Command>& commands);
void AddWorkerCommand(CLI::App& app, std::vector<Command>& commands);
void AddSubmitCommand(CLI::App& app, std::vector<Command>& commands);
void AddFetchCommand(CLI::App& app, std::vector<Command>& commands);

}  // namespace gaintune::cli
