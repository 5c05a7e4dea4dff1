// `gaintune worker`: a process that runs the tasks of jobs from a shared PostgreSQL store
// (store/task_queue.h), on any machine that can reach the database. It needs nothing but the
// binary and the store's URI.
//
// Each worker thread loops: housekeeping (Reap: silent tasks back in the queue, jobs failed past
// their attempts, cancelled jobs ended) every heartbeat period; claim a task (SKIP LOCKED); if
// there is none, claim a queued job and split it into its tasks (job::PlanTasks: the starts of its
// tuners; a job without tuners is one "assemble" task that runs it whole); if there is nothing,
// sleep on LISTEN/NOTIFY. A claimed task is run through the job layer (job::RunTask, or RunJob
// with every start's result for "assemble") while a heartbeat thread stamps it every
// heartbeat_s; a heartbeat refused (the task was handed on, the job cancelled or ended) stops the
// task at its next evaluation and its result is dropped. A task's result and its done state
// commit in one transaction; the assembled job's artifacts, its end state and the assemble task's
// done state too. A lost database connection is re-established with backoff; the task in hand
// carries on and its result is stored when the database is back (or dropped if the task was
// handed on meanwhile).
#pragma once

#include <atomic>
#include <string>

namespace gaintune::worker {

struct WorkerOptions {
  std::string store;          // postgresql://... (the only store workers share)
  int threads = 1;            // tasks run at once
  double grace_s = 30;        // a task whose heartbeat is older than this is re-queued
  int max_attempts = 3;       // claims of a task before its job fails
  double heartbeat_s = 0;     // heartbeat period; 0 = grace_s / 6
  std::string scratch_dir;    // scratch files (problem folders); "" = the system's temp folder
  bool quiet = false;         // no line per task
  // Throws std::invalid_argument naming the option, its value and the rule.
  void Validate() const;
};

// Runs until `stop` is set (SIGINT / SIGTERM in the CLI): the tasks in hand are then stopped and
// put back in the queue. Returns the exit code (0). Throws std::invalid_argument for bad options
// and std::runtime_error when the store cannot be opened.
int RunWorker(const WorkerOptions& options, const std::atomic<bool>& stop);

}  // namespace gaintune::worker
