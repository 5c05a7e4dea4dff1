// Progress of a job as typed events. Every event of a job carries a sequence number (1, 2, ...
// in the order they were emitted) and the time since the job started. Tuner progress events are
// rate-limited to at most one per kMinProgressInterval_s per job; the others (started, finished,
// artifacts) are few and always emitted. The terminal progress bar of the CLI is one consumer,
// the service's store another.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "gaintune/core/vocabulary.h"
#include "gaintune/tune/tuner.h"

namespace gaintune::job {

enum class EventKind {
  kJobStarted,        // message: the kind of job and the problem
  kDesignStarted,     // design
  kTunerProgress,     // design, evaluations, budget, best_objective, feasible
  kDesignFinished,    // design, best_objective (the design's objective when it has requirements), feasible
  kArtifactsWritten,  // artifacts: every file of the committed set (paths as the sink reports them)
  kJobFinished,       // status ("succeeded", "cancelled", "check_failed"), message
  kJobFailed,         // message: why
};

inline constexpr double kMinProgressInterval_s = 0.1;  // at most ~10 tuner progress events a second

struct Event {
  long sequence = 0;      // 1-based, per job, no gaps
  EventKind kind = EventKind::kJobStarted;
  double time_s = 0;      // since the job started (steady clock)
  std::string design;
  long evaluations = 0;   // tuner progress: evaluations done (a resumed run counts the checkpoint's)
  long budget = 0;        // the tuner's max_evaluations
  double best_objective = 0;
  bool feasible = false;
  std::vector<std::string> artifacts;
  std::string status;
  std::string message;
  // Tuner progress and a tuner's design_finished: where the tuner stands (best point, evaluations,
  // wall time, start, seed), what JobSpec::resume continues: a store saves it to survive a crash.
  std::optional<tune::TunerCheckpoint> checkpoint;
};

// Called in sequence order, one call at a time (a tune job's tuners run on several threads and
// their events are serialised: a call may come from any of them). Must not throw.
using ProgressSink = std::function<void(const Event&)>;

}  // namespace gaintune::job

namespace gaintune {
template <>
const std::vector<VocabularyEntry<job::EventKind>>& VocabularyTable<job::EventKind>();
template <>
const char* VocabularyKind<job::EventKind>();
}  // namespace gaintune
