// The task queue of the PostgreSQL store, for `gaintune worker` processes on many machines
// (issue 13). A job claimed by a worker is split into its tasks (job::PlanTasks: the starts of
// its tuners) and a final task "assemble" that runs the job with their results and stores its
// artifacts. Workers claim tasks one at a time with SELECT ... FOR UPDATE SKIP LOCKED; "assemble"
// becomes claimable once every other task of its job is done. A claimed task carries the
// worker's name and a heartbeat stamped with the database's clock (now()); Reap puts a task whose
// heartbeat is older than the grace period back in the queue, up to a number of attempts, after
// which its job fails with a message naming the task. A task's result and its state change commit
// in one transaction, and only while the task is still the claiming worker's: a worker presumed
// dead whose task was handed on cannot complete it a second time. Every change that makes work
// claimable sends NOTIFY gaintune_tasks; WaitForWork sleeps on LISTEN until one comes.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "gaintune/store/store.h"

namespace gaintune::store {

inline constexpr const char* kAssembleTask = "assemble";

struct ClaimedTask {
  std::string job_id, key;
  std::string request_json;  // the job's accepted request
  int attempts = 0;          // times it was claimed, this claim included
  std::string checkpoints_json;  // the job's stored checkpoints (resumed tuners)
};

struct TaskInfo {
  std::string key, state, worker;  // state: queued | running | done
  int attempts = 0;
  int completions = 0;  // times it was completed (1 when done: a task's effect happens once)
};

class TaskQueue {
 public:
  virtual ~TaskQueue() = default;
  // host:pid of this process, as stamped on what it claims.
  virtual std::string WorkerName() const = 0;
  // Inserts the tasks of a job this process claimed (ClaimNextQueued), in order, and "assemble"
  // after them; one transaction. False when the job is no longer this process's or running.
  virtual bool SplitJob(const std::string& job_id, const std::vector<std::string>& keys) = 0;
  // The next claimable task (oldest job first, tasks in order), now running with this worker's
  // name, attempts + 1 and a fresh heartbeat; nullopt when none.
  virtual std::optional<ClaimedTask> ClaimTask() = 0;
  // Stamps the heartbeat. False when the task is no longer this worker's (it was handed on), or
  // its job is no longer running or has a cancel request: the worker should stop it.
  virtual bool Heartbeat(const ClaimedTask& task) = 0;
  // running -> done with its result; false (nothing changed) when the task is not this worker's.
  virtual bool CompleteTask(const ClaimedTask& task, const std::string& result) = 0;
  // running -> queued (a worker that stops); its attempt counts.
  virtual void ReleaseTask(const ClaimedTask& task) = 0;
  // The results of the job's done tasks, by key.
  virtual std::map<std::string, std::string> TaskResults(const std::string& job_id) = 0;
  // The assemble task's end: the job's artifacts, its end state and the task done, in one
  // transaction. False (nothing changed) when the task is not this worker's.
  virtual bool FinishAssembly(const ClaimedTask& task, const std::map<std::string, std::string>& files,
                              JobState state, const std::string& error, const std::string& document_name) = 0;
  // Asks a running job to stop (the workers running its tasks see it at their next heartbeat);
  // false when it is not running.
  virtual bool RequestCancel(const std::string& job_id) = 0;
  // Housekeeping any worker may do: tasks silent for more than grace_s back in the queue; a task
  // silent after max_attempts claims fails its job naming the task; a running job with a cancel
  // request and no running task is cancelled. Returns what it did, one line each, for the log.
  virtual std::vector<std::string> Reap(double grace_s, int max_attempts) = 0;
  // Sleeps until a NOTIFY gaintune_tasks arrives or timeout_s passes (no busy polling).
  virtual void WaitForWork(double timeout_s) = 0;
  virtual std::vector<TaskInfo> ListTasks(const std::string& job_id) = 0;
};

}  // namespace gaintune::store
