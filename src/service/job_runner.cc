#include "service/job_runner.h"

#include <stdlib.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "gaintune/store/store_sink.h"
#include "gaintune/store/task_queue.h"
#include "service/job_request.h"

namespace gaintune::service {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

// How often the watchdog looks at the running jobs (cancel requests, limits, checkpoints) [s].
constexpr double kWatchdogPeriod_s = 0.1;
// How often a job end that the store could not take (a full disk) is stored again.
constexpr double kFinishRetryPeriod_s = 2.0;
// How long an idle worker sleeps before it looks at the store again (a job queued by another
// process on the same database) [s].
constexpr double kIdlePoll_s = 1.0;

json Number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Checkpoints in the shape of a result.json's designs, which job::CheckpointsOfResult reads.
std::string CheckpointsJson(const std::map<std::string, tune::TunerCheckpoint>& cks) {
  json designs = json::array();
  for (const auto& [name, c] : cks)
    designs.push_back({{"name", name},
                       {"tuning",
                        {{"status", c.status},
                         {"algorithm", c.algorithm},
                         {"simulations", c.simulations},
                         {"engines", c.engines_used},
                         {"checkpoint",
                          {{"x", c.x},
                           {"evaluations", c.evaluations},
                           {"wall_time_s", c.wall_time_s},
                           {"start_index", c.start_index},
                           {"seed", c.seed},
                           {"objective", Number(c.best_objective)},
                           {"feasible", c.feasible},
                           {"finished", c.finished}}}}}});
  return json{{"designs", designs}}.dump();
}

json CheckpointSummary(const std::map<std::string, tune::TunerCheckpoint>& cks) {
  json out = json::array();
  for (const auto& [name, c] : cks)
    out.push_back({{"design", name}, {"evaluations", c.evaluations}, {"best_objective", Number(c.best_objective)},
                   {"feasible", c.feasible}});
  return out;
}

}  // namespace

void LogLine(const std::string& line) {
  static std::mutex m;
  std::lock_guard<std::mutex> lock(m);
  std::cerr << line << '\n' << std::flush;
}

json EventJson(const job::Event& e) {
  json j;
  j["kind"] = ToString(e.kind);
  j["time_s"] = e.time_s;
  switch (e.kind) {
    case job::EventKind::kJobStarted: j["message"] = e.message; break;
    case job::EventKind::kDesignStarted: j["design"] = e.design; break;
    case job::EventKind::kTunerProgress:
    case job::EventKind::kDesignFinished:
      j["design"] = e.design;
      j["evaluations"] = e.evaluations;
      j["budget"] = e.budget;
      j["best_objective"] = Number(e.best_objective);
      j["feasible"] = e.feasible;
      if (!e.status.empty()) j["status"] = e.status;
      break;
    case job::EventKind::kArtifactsWritten: j["artifacts"] = e.artifacts; break;
    case job::EventKind::kJobFinished:
    case job::EventKind::kJobFailed:
      j["status"] = e.status;
      j["message"] = e.message;
      break;
  }
  return j;
}

std::string MakeScratchFolder(const std::string& root, const std::string& prefix) {
  std::error_code ec;
  std::filesystem::create_directories(root, ec);
  std::string tmpl = root + "/" + prefix + "-XXXXXX";
  if (!mkdtemp(tmpl.data()))
    throw std::runtime_error("cannot make a scratch folder in " + root + ": " + std::strerror(errno));
  return tmpl;
}

JobRunner::JobRunner(store::Store& store, const ServerOptions& options, Metrics& metrics, std::string scratch_root)
    : store_(store), options_(options), metrics_(metrics), scratch_root_(std::move(scratch_root)) {}

JobRunner::~JobRunner() { Stop(); }

void JobRunner::Start() {
  if (!options_.run_jobs) {
    watchdog_ = std::thread([this]() { WatchdogLoop(); });
    return;
  }
  for (const auto& id : store_.RequeueRunning()) {
    const auto rec = store_.GetJob(id);
    const bool has_checkpoint = rec && !rec->checkpoints_json.empty();
    Event(id, {{"kind", "job_requeued"},
               {"message", std::string("the server restarted while the job ran; it runs again") +
                               (has_checkpoint ? " from its last checkpoint" : " from the start")}});
    LogLine("job " + id + " re-queued (the server restarted while it ran)");
  }
  const int n = options_.workers > 0 ? options_.workers : std::max(1u, std::thread::hardware_concurrency());
  for (int i = 0; i < n; ++i) threads_.emplace_back([this]() { WorkerLoop(); });
  watchdog_ = std::thread([this]() { WatchdogLoop(); });
}

void JobRunner::Stop() {
  {
    std::lock_guard<std::mutex> lock(m_);
    if (stopping_ && threads_.empty()) return;
    stopping_ = true;
    for (auto& [id, r] : running_) {
      int expected = kNone;
      r->reason.compare_exchange_strong(expected, kShutdown);
      r->token.Cancel();
    }
  }
  cv_.notify_all();
  for (auto& t : threads_) t.join();
  threads_.clear();
  if (watchdog_.joinable()) watchdog_.join();
  RetryPendingFinishes();  // a last try; what is left stays "running" and is re-queued at the next start
}

// notify_all: the watchdog waits on the same condition variable.
void JobRunner::Notify() { cv_.notify_all(); }

JobRunner::CancelOutcome JobRunner::Cancel(const std::string& id) {
  for (int attempt = 0; attempt < 3; ++attempt) {
    {
      std::lock_guard<std::mutex> lock(m_);
      auto it = running_.find(id);
      if (it != running_.end()) {
        int expected = kNone;
        it->second->reason.compare_exchange_strong(expected, kUserCancel);
        it->second->token.Cancel();
        return CancelOutcome::kAccepted;
      }
    }
    if (store_.CancelQueued(id, "cancelled before it ran")) {
      Event(id, {{"kind", "job_finished"}, {"status", "cancelled"}, {"message", "cancelled before it ran"}});
      LogLine("job " + id + " cancelled (queued)");
      return CancelOutcome::kAccepted;
    }
    const auto rec = store_.GetJob(id);
    if (!rec) return CancelOutcome::kNotFound;
    if (store::IsFinished(rec->state)) return CancelOutcome::kFinished;
    // Running in another process on the same database (a worker's tasks): ask it to stop.
    if (auto* queue = dynamic_cast<store::TaskQueue*>(&store_); queue && rec->state == store::JobState::kRunning) {
      if (queue->RequestCancel(id)) {
        Event(id, {{"kind", "cancel_requested"}, {"message", "the workers running its tasks stop at their next heartbeat"}});
        return CancelOutcome::kAccepted;
      }
    }
    // Claimed between the two looks: look again.
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return CancelOutcome::kAccepted;
}

void JobRunner::Event(const std::string& id, const json& event) {
  try {
    store_.AppendEvent(id, event.dump(), "");
  } catch (const std::exception& e) {
    LogLine("job " + id + ": cannot store an event: " + e.what());
  }
}

void JobRunner::Finish(const std::string& id, store::JobState state, const std::string& error,
                       const std::string& document, double seconds) {
  try {
    store_.FinishJob(id, state, error, document);
  } catch (const std::exception& e) {
    LogLine("job " + id + ": cannot store its end (" + std::string(ToString(state)) + "): " + e.what() +
            "; trying again every " + std::to_string(static_cast<int>(kFinishRetryPeriod_s)) + " s");
    std::lock_guard<std::mutex> lock(m_);
    pending_finishes_.push_back({id, error, document, state});
    return;
  }
  std::ostringstream os;
  os << "job " << id << " " << ToString(state) << " after " << seconds << " s";
  if (!error.empty()) os << ": " << error;
  LogLine(os.str());
}

void JobRunner::RetryPendingFinishes() {
  std::vector<PendingFinish> pending;
  {
    std::lock_guard<std::mutex> lock(m_);
    pending.swap(pending_finishes_);
  }
  std::vector<PendingFinish> left;
  for (const auto& p : pending) {
    try {
      store_.FinishJob(p.id, p.state, p.error, p.document);
      LogLine("job " + p.id + " " + std::string(ToString(p.state)) + " (its end stored on a retry)" +
              (p.error.empty() ? "" : ": " + p.error));
    } catch (const std::exception&) {
      left.push_back(p);
    }
  }
  std::lock_guard<std::mutex> lock(m_);
  pending_finishes_.insert(pending_finishes_.end(), left.begin(), left.end());
}

void JobRunner::WorkerLoop() {
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(m_);
      if (stopping_) return;
    }
    std::optional<store::JobRecord> rec;
    try {
      rec = store_.ClaimNextQueued();
    } catch (const std::exception& e) {
      LogLine(std::string("worker: cannot claim a job: ") + e.what());
    }
    if (rec) {
      RunOne(*rec);
      continue;
    }
    std::unique_lock<std::mutex> lock(m_);
    if (stopping_) return;
    cv_.wait_for(lock, std::chrono::duration<double>(kIdlePoll_s));
  }
}

void JobRunner::WatchdogLoop() {
  auto last_retry = Clock::now();
  for (;;) {
    if (Since(last_retry) >= kFinishRetryPeriod_s) {
      last_retry = Clock::now();
      RetryPendingFinishes();
    }
    {
      std::unique_lock<std::mutex> lock(m_);
      if (cv_.wait_for(lock, std::chrono::duration<double>(kWatchdogPeriod_s), [this]() { return stopping_; }) &&
          running_.empty())
        return;
      for (auto& [id, r] : running_) {
        if (r->reason.load() != kNone) continue;
        const double t = Since(r->started);
        int expected = kNone;
        if (t > options_.max_job_wall_time_s) {
          if (r->reason.compare_exchange_strong(expected, kWallLimit)) r->token.Cancel();
          continue;
        }
      }
      if (stopping_ && running_.empty()) return;
    }
  }
}

void JobRunner::RunOne(const store::JobRecord& rec) {
  const std::string id = rec.id;
  const auto t0 = Clock::now();
  LogLine("job " + id + " running (" + rec.command + " " + rec.problem_name + ", attempt " +
          std::to_string(rec.attempts) + ")");
  std::string scratch;
  JobRequest rq;
  try {
    scratch = MakeScratchFolder(scratch_root_, "problem-" + id);
    RequestLimits unlimited;
    unlimited.max_evaluations = std::numeric_limits<long>::max();  // it was checked when it was accepted
    rq = ParseJobRequest(json::parse(rec.request_json), scratch, unlimited);
  } catch (const std::exception& e) {
    std::error_code ec;
    if (!scratch.empty()) std::filesystem::remove_all(scratch, ec);
    Event(id, {{"kind", "job_failed"}, {"status", "failed"}, {"message", e.what()}});
    Finish(id, store::JobState::kFailed, e.what(), "", Since(t0));
    return;
  }
  job::JobSpec spec = rq.spec;
  const bool tune = spec.kind == job::JobKind::kTune;
  spec.checkpoint = tune;
  std::map<std::string, tune::TunerCheckpoint> checkpoints;
  if (tune && !rec.checkpoints_json.empty()) {
    try {
      checkpoints = job::CheckpointsOfResult(rec.checkpoints_json);
    } catch (const std::exception& e) {
      LogLine("job " + id + ": its stored checkpoint is unusable (" + e.what() + "); it runs from the start");
    }
  }
  if (rec.attempts > 1)
    Event(id, {{"kind", "job_resumed"},
               {"attempt", rec.attempts},
               {"from_checkpoint", !checkpoints.empty()},
               {"checkpoints", CheckpointSummary(checkpoints)},
               {"message", checkpoints.empty() ? "runs again from the start"
                                               : "resumes its tuners from the stored checkpoint"}});
  json progress = json::parse(rec.progress_json.empty() ? "{\"designs\":[]}" : rec.progress_json);

  do {  // one pass; `break` leaves it early (a shutdown re-queues the job)
    auto run = std::make_shared<Running>();
    run->started = t0;
    {
      std::lock_guard<std::mutex> lock(m_);
      if (stopping_) {
        try {
          store_.RequeueJob(id);
        } catch (const std::exception& e) {
          LogLine("job " + id + ": cannot re-queue it: " + e.what());
        }
        std::error_code ec;
        std::filesystem::remove_all(scratch, ec);
        return;
      }
      running_[id] = run;
    }
    spec.resume = checkpoints;
    std::map<std::string, long> last_evaluations;
    for (const auto& [name, c] : checkpoints) last_evaluations[name] = c.evaluations;
    const auto discard = [run]() {
      const int r = run->reason.load();
      return r != kNone && r != kUserCancel;
    };
    store::StoreSink sink(store_, id, scratch_root_, discard);
    double last_checkpoint_save = Since(t0);
    const job::ProgressSink on_event = [&](const job::Event& e) {
      const int reason = run->reason.load();
      if (reason != kNone && reason != kUserCancel && e.kind != job::EventKind::kTunerProgress) return;
      bool progressed = false;
      if (e.kind == job::EventKind::kTunerProgress || e.kind == job::EventKind::kDesignFinished) {
        if (e.kind == job::EventKind::kTunerProgress) {
          run->tuning = true;
          if (run->tuning_since_s.load() < 0) run->tuning_since_s = Since(t0);
          const long delta = e.evaluations - last_evaluations[e.design];
          last_evaluations[e.design] = e.evaluations;
          metrics_.AddEvaluations(delta);
        } else {
          run->tuning = false;
        }
        if (e.checkpoint && reason == kNone) {
          // The latest checkpoint of this tuner, saved at most every checkpoint_interval_s (and
          // always when the tuner finishes), so that a crash loses at most that much tuning.
          checkpoints[e.design] = *e.checkpoint;
          const double now = Since(t0);
          if (e.kind == job::EventKind::kDesignFinished ||
              (options_.checkpoint_interval_s > 0 && now - last_checkpoint_save >= options_.checkpoint_interval_s)) {
            last_checkpoint_save = now;
            try {
              store_.SaveCheckpoints(id, CheckpointsJson(checkpoints));
              Event(id, {{"kind", "checkpoint_saved"}, {"checkpoints", CheckpointSummary(checkpoints)}});
            } catch (const std::exception& x) {
              LogLine("job " + id + ": cannot store its checkpoint: " + x.what());
            }
          }
        }
        json* row = nullptr;
        for (auto& d : progress["designs"])
          if (d["name"] == e.design) row = &d;
        if (!row) {
          progress["designs"].push_back({{"name", e.design}});
          row = &progress["designs"].back();
        }
        (*row)["evaluations"] = e.evaluations;
        (*row)["budget"] = e.budget;
        (*row)["best_objective"] = Number(e.best_objective);
        (*row)["feasible"] = e.feasible;
        progressed = true;
      } else if (e.kind == job::EventKind::kDesignStarted) {
        run->tuning = false;
      }
      try {
        store_.AppendEvent(id, EventJson(e).dump(), progressed ? progress.dump() : "");
      } catch (const std::exception& x) {
        LogLine("job " + id + ": cannot store an event: " + x.what());
        int expected = kNone;
        if (run->reason.compare_exchange_strong(expected, kStoreFailure)) run->token.Cancel();
      }
    };
    job::JobResult result;
    std::string thrown;
    try {
      result = job::RunJob(rq.problem, spec, sink, on_event, run->token);
    } catch (const std::exception& e) {
      thrown = e.what();
    }
    {
      std::lock_guard<std::mutex> lock(m_);
      running_.erase(id);
    }
    const int reason = run->reason.load();
    for (const auto& [name, c] : result.checkpoints) checkpoints[name] = c;
    if (reason == kShutdown && thrown.empty()) {
      if (!result.checkpoints.empty()) {
        try {
          store_.SaveCheckpoints(id, CheckpointsJson(checkpoints));
          Event(id, {{"kind", "checkpoint_saved"}, {"checkpoints", CheckpointSummary(checkpoints)}});
        } catch (const std::exception& e) {
          LogLine("job " + id + ": cannot store its checkpoint: " + e.what());
        }
      }
      try {
        store_.RequeueJob(id);
      } catch (const std::exception& e) {
        LogLine("job " + id + ": cannot re-queue it: " + e.what());
      }
      Event(id, {{"kind", "job_requeued"},
                 {"message", std::string("the server is stopping; the job runs again when it starts") +
                                 (checkpoints.empty() ? "" : ", from its checkpoint")}});
      LogLine("job " + id + " re-queued (the server is stopping)");
      break;
    }
    std::error_code ec;
    std::filesystem::remove_all(scratch, ec);
    const double seconds = Since(t0);
    if (!thrown.empty()) {
      Event(id, {{"kind", "job_failed"}, {"status", "failed"}, {"message", thrown}});
      Finish(id, store::JobState::kFailed, thrown, "", seconds);
    } else if (reason == kWallLimit) {
      std::ostringstream os;
      os << "stopped: the job ran longer than the server's limit of " << options_.max_job_wall_time_s << " s";
      Event(id, {{"kind", "job_failed"}, {"status", "failed"}, {"message", os.str()}});
      Finish(id, store::JobState::kFailed, os.str(), "", seconds);
    } else if (reason == kStoreFailure) {
      Finish(id, store::JobState::kFailed, "the store could not record the job's events", "", seconds);
    } else {
      switch (result.status) {
        case job::JobStatus::kSucceeded:
          Finish(id, store::JobState::kSucceeded, "", result.document_name, seconds);
          break;
        case job::JobStatus::kCancelled:
          Finish(id, store::JobState::kCancelled, result.message.empty() ? "cancelled" : result.message,
                 result.document_name, seconds);
          break;
        case job::JobStatus::kCheckFailed:
        case job::JobStatus::kFailed:
          Finish(id, store::JobState::kFailed,
                 (result.status == job::JobStatus::kCheckFailed ? "check_failed: " : "") + result.message, "",
                 seconds);
          break;
      }
    }
  } while (false);
  std::error_code ec;
  std::filesystem::remove_all(scratch, ec);
}

}  // namespace gaintune::service
