// The service's workers: they claim queued jobs from the store and run them through the job
// layer (job::RunJob) with a StoreSink, store every event as it comes, and keep each running
// tuner's checkpoint in the store (every ServerOptions::checkpoint_interval_s and at a stop), so
// that a job interrupted by a stop or a crash resumes from it when it runs again.
//
// Checkpoints: every tuner progress event carries the tuner's checkpoint (job::Event::checkpoint);
// the worker saves the latest of each tuner to the store at most every checkpoint_interval_s while
// the job runs, and at a stop (the job is cancelled in checkpoint mode and re-queued). A job that
// runs again after a crash or a stop resumes its tuners from the stored checkpoints.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "gaintune/job/job.h"
#include "gaintune/service/server.h"
#include "gaintune/store/store.h"
#include "service/metrics.h"

namespace gaintune::service {

// One line on stderr (requests, job state changes), whole even when threads write at once.
void LogLine(const std::string& line);

// The JSON of a library event as the API shows it (without its sequence).
nlohmann::json EventJson(const job::Event& e);

// A fresh empty folder under root ("<root>/<prefix>-XXXXXX"); throws std::runtime_error.
std::string MakeScratchFolder(const std::string& root, const std::string& prefix);

class JobRunner {
 public:
  JobRunner(store::Store& store, const ServerOptions& options, Metrics& metrics, std::string scratch_root);
  ~JobRunner();
  // Re-queues the jobs a previous process left running, then starts the workers and the watchdog.
  void Start();
  // Cancels the running jobs with a checkpoint, re-queues them and joins the threads.
  void Stop();
  // A job was queued.
  void Notify();

  enum class CancelOutcome { kAccepted, kFinished, kNotFound };
  CancelOutcome Cancel(const std::string& id);
  long workers() const { return static_cast<long>(threads_.size()); }

 private:
  enum Reason : int { kNone = 0, kUserCancel, kShutdown, kCheckpoint, kWallLimit, kStoreFailure };
  struct Running {
    job::CancellationToken token;
    std::atomic<int> reason{kNone};
    std::chrono::steady_clock::time_point started;
    std::atomic<bool> tuning{false};        // the last event was a tuner's progress
    std::atomic<double> tuning_since_s{-1};  // when this segment's tuning began (since started), -1: not yet
  };
  void WorkerLoop();
  void WatchdogLoop();
  void RunOne(const store::JobRecord& record);
  // Ends a job in the store. A store failure (a full disk) is logged and the end is kept and
  // stored again by the watchdog until it succeeds (so the job does not stay "running").
  void Finish(const std::string& id, store::JobState state, const std::string& error, const std::string& document,
              double seconds);
  struct PendingFinish {
    std::string id, error, document;
    store::JobState state;
  };
  void RetryPendingFinishes();
  void Event(const std::string& id, const nlohmann::json& event);

  store::Store& store_;
  ServerOptions options_;
  Metrics& metrics_;
  std::string scratch_root_;
  std::mutex m_;
  std::condition_variable cv_;
  bool stopping_ = false;
  std::map<std::string, std::shared_ptr<Running>> running_;
  std::vector<PendingFinish> pending_finishes_;  // guarded by m_
  std::vector<std::thread> threads_;
  std::thread watchdog_;
};

}  // namespace gaintune::service
