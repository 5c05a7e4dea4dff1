// The job store of the service: jobs, their events, checkpoints and artifacts behind one
// interface. Every method is one transaction: what it returns has been committed (a reader, a
// restarted server, sees it), and a failed call (disk full, an unwritable folder) changes nothing
// and throws StoreError naming the call and the database's message.
//
// A job's life: CreateJob (queued) -> ClaimNextQueued (running) -> FinishJob (succeeded, failed,
// cancelled), or RequeueJob / RequeueRunning (back to queued: a stopping or restarted server).
// OpenSqliteStore is the embedded default: one SQLite database file in WAL mode.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "gaintune/core/vocabulary.h"

namespace gaintune::store {

enum class JobState { kQueued, kRunning, kSucceeded, kFailed, kCancelled };

inline bool IsFinished(JobState s) {
  return s == JobState::kSucceeded || s == JobState::kFailed || s == JobState::kCancelled;
}

struct StoreError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A new job as the service submits it.
struct NewJob {
  std::string command;          // "tune", "simulate", "bench", "export"
  std::string problem_name;
  std::string request_json;     // the accepted request (problem, command, designs, options)
  std::string idempotency_key;  // "" = none
  std::string progress_json;    // initial progress ({"designs": [...]})
};

struct JobRecord {
  std::string id;
  JobState state = JobState::kQueued;
  std::string command, problem_name, request_json, idempotency_key;
  double created_at = 0, started_at = 0, finished_at = 0;  // Unix time [s]; 0 = not yet
  std::string error;             // why it failed or was cancelled
  std::string progress_json;     // {"designs": [{"name", "evaluations", "budget", "best_objective", "feasible"}]}
  std::string checkpoints_json;  // the last saved tuner checkpoints (a result.json's "designs" shape); "" = none
  std::string document_name;     // the result document among the artifacts ("result.json", ...)
  int attempts = 0;              // times the job was claimed (a restart makes it > 1)
};

struct EventRecord {
  long sequence = 0;  // 1, 2, ... per job, no gaps
  std::string json;   // the event object without its sequence
};

struct ArtifactInfo {
  std::string path;   // relative, '/' separated
  long long size = 0;
};

class Store {
 public:
  virtual ~Store() = default;
  // Inserts a queued job. With a non-empty idempotency key that a job already has, returns that
  // job and sets *created = false.
  virtual JobRecord CreateJob(const NewJob& job, bool* created) = 0;
  virtual std::optional<JobRecord> GetJob(const std::string& id) = 0;
  // Newest first; state: only that state; after_id: the jobs older than that one (paging).
  virtual std::vector<JobRecord> ListJobs(std::optional<JobState> state, int limit, const std::string& after_id) = 0;
  // The oldest queued job, now running (started_at set, attempts + 1); nullopt when none.
  virtual std::optional<JobRecord> ClaimNextQueued() = 0;
  // Appends an event (sequence = the job's last + 1, returned); progress_json, when not empty,
  // replaces the job's progress in the same transaction.
  virtual long AppendEvent(const std::string& id, const std::string& event_json, const std::string& progress_json) = 0;
  // Events with sequence > after, at most limit.
  virtual std::vector<EventRecord> EventsAfter(const std::string& id, long after, int limit) = 0;
  virtual long LastEventSequence(const std::string& id) = 0;
  virtual void SaveCheckpoints(const std::string& id, const std::string& checkpoints_json) = 0;
  // Replaces the job's artifacts with these (relative path -> bytes), all or nothing.
  virtual void PutArtifacts(const std::string& id, const std::map<std::string, std::string>& files) = 0;
  virtual std::vector<ArtifactInfo> ListArtifacts(const std::string& id) = 0;
  virtual std::optional<std::string> GetArtifact(const std::string& id, const std::string& path) = 0;
  // running -> finished state, with its error and result document name.
  virtual void FinishJob(const std::string& id, JobState state, const std::string& error,
                         const std::string& document_name) = 0;
  // queued -> cancelled; false when the job is not queued.
  virtual bool CancelQueued(const std::string& id, const std::string& error) = 0;
  // running -> queued (a stopping server); the checkpoints stay.
  virtual void RequeueJob(const std::string& id) = 0;
  // Every running job -> queued (a server starting after a crash); returns their ids.
  virtual std::vector<std::string> RequeueRunning() = 0;
  // Removes a finished job with its events and artifacts; false when it is not finished or absent.
  virtual bool DeleteJob(const std::string& id) = 0;
  virtual std::map<JobState, long> CountByState() = 0;
};

// Opens (creating when absent) the SQLite store in `path` (WAL journal, synchronous = FULL).
// Throws StoreError when the file cannot be opened or its schema made.
std::unique_ptr<Store> OpenSqliteStore(const std::string& path);

}  // namespace gaintune::store

namespace gaintune {
template <>
const std::vector<VocabularyEntry<store::JobState>>& VocabularyTable<store::JobState>();
template <>
const char* VocabularyKind<store::JobState>();
}  // namespace gaintune
