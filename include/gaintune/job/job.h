// One call runs a job: the pipeline problem -> designs -> evaluation -> tuners -> result and
// artifacts, for each of the four kinds the command line, the service and the workers run.
//
//   simulate  closed-form designs (given, lqr, place) on every scenario: simulation.json, CSV, plots
//   tune      closed-form designs and tuners, requirements checked: result.json, CSV, plots,
//             plots/convergence.png
//   bench     tuning methods compared under one budget, kernels timed: bench.json, bench.md,
//             plots/convergence.png
//   export    one design as C99 firmware with test vectors: <prefix>.h, .c, _vectors.h,
//             _test_main.c, .json
//
// Contract:
// - Bad input (a design that cannot be computed, an unknown design or method, export options
//   that break a rule, an output sink that cannot be written) throws JobInputError before any
//   work is done and before anything is written.
// - Anything that fails later (an optimiser, a solver, a file that cannot be stored) is a status
//   (JobStatus::kFailed with its message), never an exception.
// - Cancellation (token.Cancel(), e.g. from SIGINT) stops the job at its next evaluation; nothing
//   is written, unless JobSpec::checkpoint is set and the cancel came while tuners ran: then the
//   best designs so far are evaluated and written, and the result carries each tuner's
//   checkpoint. JobSpec::resume continues such checkpoints with their remaining budgets.
// - The sink receives the whole set of artifacts and commits it at the end: all or nothing.
#pragma once

#include <atomic>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/core/evaluation.h"
#include "gaintune/core/problem.h"
#include "gaintune/core/vocabulary.h"
#include "gaintune/export/discrete_controller.h"
#include "gaintune/export/fixed_point.h"
#include "gaintune/io/output_sink.h"
#include "gaintune/job/events.h"
#include "gaintune/job/tasks.h"
#include "gaintune/tune/tuner.h"

namespace gaintune::job {

enum class JobKind { kSimulate, kTune, kBench, kExport };

enum class JobStatus {
  kSucceeded,
  kCancelled,     // stopped by the token; nothing written (or a checkpoint, see above)
  kCheckFailed,   // export with strict: the sampled loop failed its check; nothing written
  kFailed,        // a failure after the start; message says what
};

// Bad input to a job. path: the JSON path of the offending value when there is one
// ("/designs/2/R"), else "".
class JobInputError : public std::invalid_argument {
 public:
  explicit JobInputError(const std::string& what, std::string path = "")
      : std::invalid_argument(what), path_(std::move(path)) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// Shared flag; copies refer to the same flag. Cancel() is async-signal-safe.
class CancellationToken {
 public:
  CancellationToken() : flag_(std::make_shared<std::atomic<bool>>(false)) {}
  void Cancel() const { flag_->store(true); }
  bool cancelled() const { return flag_->load(); }
  const std::atomic<bool>* flag() const { return flag_.get(); }

 private:
  std::shared_ptr<std::atomic<bool>> flag_;
};

struct BenchJobOptions {
  std::vector<Algorithm> methods;  // empty: every algorithm
  int seeds = 3;                   // runs of each stochastic method (seeds 1..seeds), 1..100
  long budget = 500;               // evaluations per run, 1..1e6
  std::string start;               // start design; "" = the first tuner's start, else "lqr"
  bool micro = true;               // also time the kernels
  int micro_repetitions = 9;       // repetitions of each kernel (median), 1..1000
};

struct ExportJobOptions {
  std::string design;                    // design to export (required)
  std::string target = "c";              // only "c"
  double sample_time_s = 0;              // controller sample time Ts [s], > 0
  exporting::ObserverKind observer = exporting::ObserverKind::kNone;
  std::vector<std::string> measure;      // measured outputs for the observer
  double observer_speed = 4;             // Luenberger poles = this times the controller's, >= 1
  exporting::FixedPointFormat fixed_point = exporting::FixedPointFormat::kNone;
  std::string scenario;                  // check scenario; "" = road_step, else the first
  std::string prefix;                    // C identifier prefix; "" = gt_<design>
  long max_vector_samples = 20000;       // > 0
  bool strict = false;                   // a failed sampled-loop check is JobStatus::kCheckFailed
  // The gain to export (m x nz), e.g. a tuned design read from a result file; unset: the design
  // is computed from the problem (it must then be closed-form).
  std::optional<Eigen::MatrixXd> K;
};

struct JobSpec {
  JobKind kind = JobKind::kTune;
  // simulate / tune: the designs to run (empty: all; simulate: all closed-form ones).
  std::vector<std::string> designs;
  bool checkpoint = false;                                // tune: see the contract above
  std::map<std::string, tune::TunerCheckpoint> resume;   // tune: design name -> checkpoint
  // tune: design name -> the result of each of its starts (index = start), run elsewhere as
  // tasks (job/tasks.h); such a design is not tuned again but assembled from them
  // (tune::MergeStarts), so the job's result is the one-process result.
  std::map<std::string, std::vector<tune::TuneResult>> tuned_starts;
  // bench: the results of runs made elsewhere (tasks), by bench::BenchRunKey ("METHOD/seed").
  std::map<std::string, tune::TuneResult> bench_runs;
  // tune: pareto design name -> its front, computed elsewhere (a task); not computed again.
  std::map<std::string, tune::ParetoFront> pareto_fronts;
  // tune: design name -> its Monte Carlo samples' values in draw order, evaluated elsewhere
  // (tasks of tune::kSamplesPerTask draws); used when they cover every draw.
  std::map<std::string, std::vector<tune::CandidateValue>> sample_values;
  BenchJobOptions bench;
  ExportJobOptions export_options;
};

struct JobResult {
  JobStatus status = JobStatus::kSucceeded;
  std::string message;                   // why it failed or was cancelled
  std::string document_name;             // "result.json", "simulation.json", "bench.json", "<prefix>.json"
  std::string document;                  // its content (empty when nothing was written)
  std::vector<std::string> artifacts;    // every committed file, as the sink names them
  std::vector<std::string> warnings;
  std::string report;                    // the human-readable summary the CLI prints
  std::vector<DesignResult> designs;     // simulate / tune: every design's evaluation
  // tune: where every tuner stopped (the best point, evaluations used, seed): what JobSpec::resume takes.
  std::map<std::string, tune::TunerCheckpoint> checkpoints;
  long events = 0;                       // events emitted
};

// Runs the job. progress may be empty. Throws JobInputError (see the contract above).
JobResult RunJob(const Problem& problem, const JobSpec& spec, io::OutputSink& sink,
                 const ProgressSink& progress = {}, const CancellationToken& cancel = {});

// Computes every closed-form design of the problem (what `gaintune validate` checks); throws
// JobInputError for a refused one, as RunJob would.
void CheckDesigns(const Problem& problem);

// The checkpoint a result.json records for a tuner design (its "tuning"/"checkpoint"), for
// JobSpec::resume; std::nullopt when the design has none. Throws JobInputError for a result that
// is not JSON or whose checkpoint is malformed.
std::map<std::string, tune::TunerCheckpoint> CheckpointsOfResult(const std::string& result_json_text);

}  // namespace gaintune::job

namespace gaintune {
template <>
const std::vector<VocabularyEntry<job::JobKind>>& VocabularyTable<job::JobKind>();
template <>
const char* VocabularyKind<job::JobKind>();
template <>
const std::vector<VocabularyEntry<job::JobStatus>>& VocabularyTable<job::JobStatus>();
template <>
const char* VocabularyKind<job::JobStatus>();
}  // namespace gaintune
