// gaintune worker (include/gaintune/worker/worker.h).
#include "gaintune/worker/worker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "gaintune/job/job.h"
#include "gaintune/job/tasks.h"
#include "gaintune/store/postgres.h"
#include "gaintune/store/task_queue.h"
#include "service/job_request.h"
#include "service/job_runner.h"

namespace gaintune::worker {

void WorkerOptions::Validate() const {
  auto fail = [](const std::string& name, const std::string& value, const std::string& rule) {
    throw std::invalid_argument("--" + name + " = " + value + ": must be " + rule);
  };
  if (store.rfind("postgresql://", 0) != 0 && store.rfind("postgres://", 0) != 0 && store.find("dbname=") == std::string::npos)
    fail("store", store.empty() ? "''" : store, "a PostgreSQL URI (postgresql://user@host:port/db): workers share a PostgreSQL store");
  if (threads < 1 || threads > 256) fail("threads", std::to_string(threads), "in 1..256");
  if (!(grace_s >= 0.5 && grace_s <= 86400)) fail("grace", std::to_string(grace_s), "in 0.5..86400 s");
  if (max_attempts < 1 || max_attempts > 100) fail("max-attempts", std::to_string(max_attempts), "in 1..100");
  if (heartbeat_s != 0 && !(heartbeat_s > 0 && heartbeat_s < grace_s))
    fail("heartbeat", std::to_string(heartbeat_s), "> 0 and below the grace period");
}

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

class Worker {
 public:
  Worker(const WorkerOptions& o, const std::atomic<bool>& stop) : o_(o), stop_(stop) {
    store_ = store::OpenPostgresStore(o.store);
    queue_ = dynamic_cast<store::TaskQueue*>(store_.get());
    if (!queue_) throw std::runtime_error("the store has no task queue");
    heartbeat_s_ = o.heartbeat_s > 0 ? o.heartbeat_s : o.grace_s / 6;
    namespace fs = std::filesystem;
    scratch_root_ = o.scratch_dir.empty() ? (fs::temp_directory_path() / "gaintune-worker").string() : o.scratch_dir;
    fs::create_directories(scratch_root_);
    Log("started: " + std::to_string(o.threads) + " thread(s), heartbeat every " + std::to_string(heartbeat_s_) +
        " s, grace " + std::to_string(o.grace_s) + " s, " + std::to_string(o.max_attempts) + " attempts per task");
  }

  void Loop() {
    auto backoff = std::chrono::milliseconds(200);
    while (!stop_.load()) {
      try {
        ReapIfDue();
        if (auto t = queue_->ClaimTask()) {
          RunClaimed(*t);
        } else if (auto rec = store_->ClaimNextQueued()) {
          Split(*rec);
        } else {
          queue_->WaitForWork(std::min(heartbeat_s_, 5.0));
        }
        backoff = std::chrono::milliseconds(200);
      } catch (const std::exception& e) {
        // The database is away (restarting, unreachable): try again, waiting longer each time.
        Log(std::string("store: ") + e.what() + "; again in " + std::to_string(backoff.count()) + " ms");
        SleepUnlessStopped(backoff);
        backoff = std::min(backoff * 2, std::chrono::milliseconds(5000));
      }
    }
  }

  std::string Name() const { return queue_->WorkerName(); }

 private:
  void Log(const std::string& line) const {
    if (!o_.quiet) service::LogLine("gaintune worker " + (queue_ ? queue_->WorkerName() : std::string()) + ": " + line);
  }

  void SleepUnlessStopped(std::chrono::milliseconds d) {
    const auto until = Clock::now() + d;
    while (!stop_.load() && Clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }

  void ReapIfDue() {
    {
      std::lock_guard<std::mutex> lock(reap_m_);
      if (have_reaped_ && std::chrono::duration<double>(Clock::now() - last_reap_).count() < heartbeat_s_) return;
      have_reaped_ = true;
      last_reap_ = Clock::now();
    }
    for (const auto& line : queue_->Reap(o_.grace_s, o_.max_attempts)) Log(line);
  }

  void Event(const std::string& id, const json& e, const std::string& progress_json = "") {
    try {
      store_->AppendEvent(id, e.dump(), progress_json);
    } catch (const std::exception& ex) {
      Log("job " + id + ": an event could not be stored: " + ex.what());
    }
  }

  // The accepted request, parsed again in this process (it was checked when it was accepted).
  service::JobRequest Parse(const std::string& id, const std::string& request_json, std::string* scratch) {
    *scratch = service::MakeScratchFolder(scratch_root_, "job-" + id);
    service::RequestLimits unlimited;
    unlimited.max_evaluations = std::numeric_limits<long>::max();
    return service::ParseJobRequest(json::parse(request_json), *scratch, unlimited);
  }

  struct Scratch {
    std::string path;
    ~Scratch() {
      std::error_code ec;
      if (!path.empty()) std::filesystem::remove_all(path, ec);
    }
  };

  void Split(const store::JobRecord& rec) {
    Scratch scratch;
    std::vector<std::string> keys;
    try {
      const service::JobRequest rq = Parse(rec.id, rec.request_json, &scratch.path);
      for (const auto& t : job::PlanTasks(rq.problem, rq.spec)) keys.push_back(job::TaskKey(t));
    } catch (const std::exception& e) {
      Event(rec.id, {{"kind", "job_failed"}, {"status", "failed"}, {"message", e.what()}});
      store_->FinishJob(rec.id, store::JobState::kFailed, e.what(), "");
      Log("job " + rec.id + " failed: " + e.what());
      return;
    }
    if (!queue_->SplitJob(rec.id, keys)) return;
    Event(rec.id, {{"kind", "job_split"}, {"worker", Name()}, {"tasks", keys}, {"attempt", rec.attempts}});
    Log("job " + rec.id + " split into " + std::to_string(keys.size()) + " task(s) and assemble");
  }

  // Retries a store call until it is done or the worker stops; false when stopped first.
  template <typename F>
  bool Persist(const char* what, F f, bool* result) {
    auto backoff = std::chrono::milliseconds(200);
    while (true) {
      try {
        *result = f();
        return true;
      } catch (const std::exception& e) {
        if (stop_.load()) return false;
        Log(std::string(what) + ": " + e.what() + "; again in " + std::to_string(backoff.count()) + " ms");
        SleepUnlessStopped(backoff);
        backoff = std::min(backoff * 2, std::chrono::milliseconds(5000));
      }
    }
  }

  void RunClaimed(const store::ClaimedTask& t) {
    const auto t0 = Clock::now();
    job::CancellationToken token;
    std::atomic<bool> lost{false}, done{false};
    std::mutex m;
    std::condition_variable cv;
    Clock::time_point beat_at = t0;  // the last heartbeat (the claim stamped the first)
    std::thread beat([&]() {
      std::unique_lock<std::mutex> lock(m);
      while (!done.load()) {
        cv.wait_for(lock, std::chrono::duration<double>(std::min(heartbeat_s_, 0.25)));
        if (done.load()) break;
        if (stop_.load()) token.Cancel();
        if (std::chrono::duration<double>(Clock::now() - beat_at).count() < heartbeat_s_) continue;
        lock.unlock();
        try {
          if (!queue_->Heartbeat(t)) {
            lost = true;
            token.Cancel();
          }
        } catch (const std::exception&) {
          // The database is away: the task carries on; its heartbeat resumes when it is back.
        }
        lock.lock();
        beat_at = Clock::now();
      }
    });
    struct Join {
      std::atomic<bool>& done;
      std::condition_variable& cv;
      std::thread& th;
      std::mutex& m;
      ~Join() {
        {
          std::lock_guard<std::mutex> lock(m);  // the beat thread is waiting or sees `done` first
          done = true;
        }
        cv.notify_all();
        th.join();
      }
    } join{done, cv, beat, m};

    Scratch scratch;
    service::JobRequest rq;
    try {
      rq = Parse(t.job_id, t.request_json, &scratch.path);
    } catch (const std::exception& e) {
      Event(t.job_id, {{"kind", "job_failed"}, {"status", "failed"}, {"message", e.what()}});
      store_->FinishJob(t.job_id, store::JobState::kFailed, e.what(), "");
      return;
    }
    // The job's progress object (the page's per-design table) from the assembly's design_finished
    // events: every tuner's evaluations, budget, best objective and feasibility as merged.
    json designs = json::array();
    const auto progress = [&](const job::Event& e) {
      if (e.kind == job::EventKind::kJobStarted && t.key != store::kAssembleTask) return;
      json j = service::EventJson(e);
      j["task"] = t.key;
      std::string progress_json;
      if (t.key == store::kAssembleTask && e.kind == job::EventKind::kDesignFinished && e.budget > 0) {
        designs.push_back({{"name", e.design},
                           {"evaluations", e.evaluations},
                           {"budget", e.budget},
                           {"best_objective", std::isfinite(e.best_objective) ? json(e.best_objective) : json(nullptr)},
                           {"feasible", e.feasible}});
        progress_json = json{{"designs", designs}}.dump();
      }
      Event(t.job_id, j, progress_json);
    };
    if (t.key == store::kAssembleTask) {
      RunAssembly(t, rq, token, lost, progress, t0);
      return;
    }
    job::TaskOutput r;
    try {
      const std::optional<job::Task> task = job::ParseTaskKey(t.key);
      if (!task) throw std::runtime_error("not a task this gaintune knows");
      r = job::RunTaskToJson(rq.problem, rq.spec, *task, progress, token);
    } catch (const std::exception& e) {
      Event(t.job_id, {{"kind", "job_failed"}, {"status", "failed"}, {"message", "task " + t.key + ": " + e.what()}});
      store_->FinishJob(t.job_id, store::JobState::kFailed, "task " + t.key + ": " + e.what(), "");
      return;
    }
    if (lost.load()) {
      Log("job " + t.job_id + ": task " + t.key + " dropped (it was handed on, or its job was cancelled or ended)");
      if (!stop_.load()) Release(t);
      return;
    }
    if (stop_.load() || r.interrupted) {
      Release(t);
      return;
    }
    bool stored = false;
    const std::string& text = r.json;
    if (!Persist("a task's result", [&]() { return queue_->CompleteTask(t, text); }, &stored)) return;
    Log("job " + t.job_id + ": task " + t.key + (stored ? " done" : " done but not stored (handed on meanwhile)") +
        " in " + std::to_string(std::chrono::duration<double>(Clock::now() - t0).count()) + " s, " +
        std::to_string(r.evaluations) + " evaluations");
  }

  template <typename Progress>
  void RunAssembly(const store::ClaimedTask& t, service::JobRequest& rq, const job::CancellationToken& token,
                   const std::atomic<bool>& lost, const Progress& progress, Clock::time_point t0) {
    job::JobSpec spec = rq.spec;
    std::string error;
    std::map<std::string, std::map<int, std::vector<tune::CandidateValue>>> chunks;  // design -> chunk -> values
    try {
      for (const auto& [key, text] : queue_->TaskResults(t.job_id)) {
        const std::optional<job::Task> task = job::ParseTaskKey(key);
        if (!task) throw std::runtime_error("task " + key + " is not a task this gaintune knows");
        if (task->kind == job::TaskKind::kBenchRun) {
          spec.bench_runs[key.substr(key.find('/') + 1)] = job::TuneResultFromJson(text);
          continue;
        }
        if (task->kind == job::TaskKind::kParetoFront) {
          spec.pareto_fronts[task->design] = job::ParetoFrontFromJson(text);
          continue;
        }
        if (task->kind == job::TaskKind::kSamples) {
          chunks[task->design][task->start] = job::SampleValuesFromJson(text);
          continue;
        }
        const DesignSpec* d = rq.problem.FindDesign(task->design);
        if (!d || !d->tune) throw std::runtime_error("task " + key + " is not a tuner start of the problem");
        auto& parts = spec.tuned_starts[task->design];
        parts.resize(static_cast<size_t>(job::TaskStarts(*d->tune)));
        parts.at(static_cast<size_t>(task->start)) = job::TuneResultFromJson(text);
      }
      // The chunks of each design's Monte Carlo draws, in draw order.
      for (auto& [design, parts] : chunks) {
        std::vector<tune::CandidateValue> all;
        for (auto& [k, values] : parts) all.insert(all.end(), values.begin(), values.end());
        if (rq.problem.uncertainty && static_cast<int>(all.size()) == rq.problem.uncertainty->samples)
          spec.sample_values[design] = std::move(all);  // else the assembly draws them itself
      }
    } catch (const std::exception& e) {
      error = e.what();
    }
    io::MemorySink sink;
    job::JobResult result;
    store::JobState state = store::JobState::kFailed;
    if (error.empty()) {
      try {
        result = job::RunJob(rq.problem, spec, sink, progress, token);
        switch (result.status) {
          case job::JobStatus::kSucceeded: state = store::JobState::kSucceeded; break;
          case job::JobStatus::kCancelled: state = store::JobState::kCancelled; break;
          default: state = store::JobState::kFailed; break;
        }
        error = result.message;
      } catch (const std::exception& e) {
        error = e.what();
      }
    }
    if (lost.load()) return;
    if (stop_.load()) {
      Release(t);
      return;
    }
    const auto files = state == store::JobState::kSucceeded ? sink.files() : std::map<std::string, std::string>{};
    bool stored = false;
    if (!Persist("store the assembled job", [&]() {
          return queue_->FinishAssembly(t, files, state, state == store::JobState::kSucceeded ? "" : error,
                                        result.document_name);
        }, &stored))
      return;
    if (!stored) return;
    if (state == store::JobState::kSucceeded)
      Event(t.job_id, {{"kind", "job_finished"}, {"status", "succeeded"}, {"artifacts", result.artifacts}});
    else
      Event(t.job_id, {{"kind", "job_failed"}, {"status", std::string(ToString(state))}, {"message", error}});
    Log("job " + t.job_id + " " + std::string(ToString(state)) + " (assembled in " +
        std::to_string(std::chrono::duration<double>(Clock::now() - t0).count()) + " s)" +
        (error.empty() ? "" : ": " + error));
  }

  void Release(const store::ClaimedTask& t) {
    try {
      queue_->ReleaseTask(t);
    } catch (const std::exception& e) {
      Log("job " + t.job_id + ": task " + t.key + " could not be released (" + e.what() +
          "); it is re-queued when its heartbeat is found silent");
    }
  }

  const WorkerOptions& o_;
  const std::atomic<bool>& stop_;
  std::unique_ptr<store::Store> store_;
  store::TaskQueue* queue_ = nullptr;
  double heartbeat_s_ = 5;
  std::string scratch_root_;
  std::mutex reap_m_;
  bool have_reaped_ = false;
  Clock::time_point last_reap_;
};

}  // namespace

int RunWorker(const WorkerOptions& options, const std::atomic<bool>& stop) {
  options.Validate();
  Worker w(options, stop);
  std::vector<std::thread> threads;
  for (int i = 0; i < options.threads; ++i) threads.emplace_back([&w]() { w.Loop(); });
  for (auto& th : threads) th.join();
  if (!options.quiet) service::LogLine("gaintune worker " + w.Name() + ": stopped");
  return 0;
}

}  // namespace gaintune::worker
