// The independent units of work a job splits into, for workers on many machines (`gaintune
// worker`, issue 13). A tune job's tasks are the starts of its tuner designs: one per start
// (TuneSpec::starts; the Ipopt tuner has one), each independent of the others (tune::RunTunerStart:
// its own point, budget, wall time and seed). A task runs anywhere, in any order, and returns the
// start's tune::TuneResult; RunJob with JobSpec::tuned_starts holding every start's result is the
// final, assembling task: it merges the starts (tune::MergeStarts), evaluates every design and
// writes the artifacts. Its result equals RunJob run in one process, bit for bit apart from wall
// times (tested). A tune job's pareto designs are a task each (the front, tune::RunPareto;
// assembled through JobSpec::pareto_fronts), and with uncertain parameters the Monte Carlo draws
// of its closed-form designs are tasks of tune::kSamplesPerTask draws (JobSpec::sample_values).
// A bench job's tasks are its runs (bench::BenchRuns: every method, stochastic
// ones with each seed), assembled through JobSpec::bench_runs. Simulate and export jobs have no
// tasks (PlanTasks is empty): one process runs them whole.
//
// TuneResultToJson / TuneResultFromJson carry a task's result between processes exactly: every
// double as the shortest decimal that reads back to the same bits, non-finite ones as strings.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "gaintune/core/problem.h"
#include "gaintune/core/vocabulary.h"
#include "gaintune/job/events.h"
#include "gaintune/tune/pareto.h"
#include "gaintune/tune/result.h"

namespace gaintune::job {

struct JobSpec;
class CancellationToken;

// kParetoFront: a pareto design's whole front (tune::RunPareto). kSamples: draws
// [start * kSamplesPerTask, ...) of the Monte Carlo report of a closed-form design (its gain is
// known before anything runs; tuned and pareto designs' reports are made by the assembling task).
enum class TaskKind { kTunerStart, kBenchRun, kParetoFront, kSamples };

struct Task {
  std::string design;  // kTunerStart: a tuner design; kParetoFront: a pareto design; kSamples: a closed-form design
  int start = 0;       // kTunerStart: its start, 0 .. TaskStarts - 1; kSamples: the chunk
  TaskKind kind = TaskKind::kTunerStart;
  Algorithm method = Algorithm::kLnCobyla;  // kBenchRun: the run's method
  std::uint64_t seed = 1;                   // kBenchRun: and seed
};

// The task's name in a store and in messages: "<design>/<start>", "bench/<METHOD>/<seed>",
// "front:<design>" or "samples:<design>/<chunk>" (':' is not allowed in a design name).
std::string TaskKey(const Task& task);
// The task a TaskKey names; nullopt when it names none.
std::optional<Task> ParseTaskKey(const std::string& key);

// The starts a tuner design is split into: TuneSpec::starts (at least 1); the Ipopt tuner: 1.
int TaskStarts(const TuneSpec& tune);

// The tasks of a job: a tune job's every start of every selected tuner design not resumed from a
// checkpoint nor given in JobSpec::tuned_starts, in design then start order; a bench job's runs
// not given in JobSpec::bench_runs. Makes RunJob's input checks (throws JobInputError as RunJob
// would). Empty for simulate and export.
std::vector<Task> PlanTasks(const Problem& problem, const JobSpec& spec);

// Runs one task. progress: tuner_progress events of the start (its own sequence numbers; budget =
// the start's). cancel stops it at its next evaluation (the result then says interrupted).
// Throws JobInputError for a task the problem does not have.
tune::TuneResult RunTask(const Problem& problem, const JobSpec& spec, const Task& task,
                         const ProgressSink& progress, const CancellationToken& cancel);

// Any task, its result as the JSON its kind's reader takes (TuneResultFromJson,
// ParetoFrontFromJson, SampleValuesFromJson); `interrupted`: it was stopped before its end (a
// worker then hands it back instead of storing it).
struct TaskOutput {
  std::string json;
  bool interrupted = false;
  long evaluations = 0;
};
TaskOutput RunTaskToJson(const Problem& problem, const JobSpec& spec, const Task& task, const ProgressSink& progress,
                         const CancellationToken& cancel);

std::string TuneResultToJson(const tune::TuneResult& result);
// Throws JobInputError for text that is not a TuneResultToJson document.
tune::TuneResult TuneResultFromJson(const std::string& text);
std::string ParetoFrontToJson(const tune::ParetoFront& front);
tune::ParetoFront ParetoFrontFromJson(const std::string& text);
std::string SampleValuesToJson(const std::vector<tune::CandidateValue>& values);
std::vector<tune::CandidateValue> SampleValuesFromJson(const std::string& text);

}  // namespace gaintune::job
