// The library job API (issue 11): each kind of job, the event stream, cancellation and resume
// from a checkpoint, and bad input refused before anything is written.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "gaintune/io/problem_file.h"
#include "gaintune/job/job.h"
#include "gaintune/tune/objective.h"
#include "test_util.h"

namespace gaintune::job {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using ::testing::HasSubstr;

// The tracking problem (tests/data/tracking_problem.json: optimum k1 = k2 = 1 under |u| <= 1,
// rms(e) = sqrt(1 / 40)) with a tuner.
Problem Tracking(const std::string& algorithm, long evaluations, double wall_s = 600, double tol = 0,
                 double horizon_s = 0) {
  Json j = gaintune::testing::TrackingProblem();
  if (horizon_s > 0) j["simulation"]["horizon_s"] = horizon_s;
  j["simulation"]["cross_check"] = false;
  j["designs"].push_back({{"name", "tuned"}, {"method", "tune"}, {"algorithm", algorithm}, {"start", "start"},
                          {"max_evaluations", evaluations}, {"max_wall_time_s", wall_s}, {"bound_factor", 20},
                          {"seed", 7}});
  if (tol > 0) {
    j["designs"].back()["xtol_rel"] = tol;
    j["designs"].back()["ftol_rel"] = tol;
  }
  return io::ParseProblem(j.dump(), ".");
}

// Every event, in order.
struct Recorder {
  std::vector<Event> events;
  ProgressSink sink() {
    return [this](const Event& e) { events.push_back(e); };
  }
  long Count(EventKind k) const {
    long n = 0;
    for (const auto& e : events) n += e.kind == k;
    return n;
  }
};

void ExpectWellFormed(const Recorder& rec, const JobResult& r) {
  ASSERT_FALSE(rec.events.empty());
  EXPECT_EQ(rec.events.front().kind, EventKind::kJobStarted);
  EXPECT_TRUE(rec.events.back().kind == EventKind::kJobFinished || rec.events.back().kind == EventKind::kJobFailed);
  EXPECT_EQ(static_cast<long>(rec.events.size()), r.events);
  for (size_t i = 0; i < rec.events.size(); ++i) {
    EXPECT_EQ(rec.events[i].sequence, static_cast<long>(i) + 1);  // 1, 2, ... without gaps
    if (i) {
      EXPECT_GE(rec.events[i].time_s, rec.events[i - 1].time_s);
    }
  }
  // The rate limit: tuner progress events at least kMinProgressInterval_s apart.
  double last = -1;
  for (const auto& e : rec.events)
    if (e.kind == EventKind::kTunerProgress) {
      if (last >= 0) {
        EXPECT_GE(e.time_s - last, kMinProgressInterval_s - 1e-9);
      }
      last = e.time_s;
    }
}

TEST(Job, TuneFindsTheClosedFormOptimumAndReportsEvents) {
  const Problem p = Tracking("LN_COBYLA", 600);
  JobSpec spec;
  spec.kind = JobKind::kTune;
  io::MemorySink sink;
  Recorder rec;
  const JobResult r = RunJob(p, spec, sink, rec.sink());
  ASSERT_EQ(r.status, JobStatus::kSucceeded) << r.message;
  ExpectWellFormed(rec, r);
  EXPECT_EQ(r.document_name, "result.json");
  EXPECT_TRUE(sink.files().count("result.json"));
  EXPECT_TRUE(sink.files().count("csv/tuned__step.csv"));
  EXPECT_EQ(rec.Count(EventKind::kArtifactsWritten), 1);
  EXPECT_EQ(rec.Count(EventKind::kDesignStarted), 1);  // the tuner (closed-form designs are not "started")
  const Json doc = Json::parse(r.document);
  const auto& d = doc["designs"][1];
  EXPECT_EQ(d["name"], "tuned");
  EXPECT_NEAR(d["K"][0][0].get<double>(), 1.0, 1e-4);  // the force limit binds: k1 = u(0+) = 1
  EXPECT_NEAR(d["K"][0][1].get<double>(), 1.0, 2e-2);  // zeta = 1/2
  EXPECT_NEAR(d["requirements"]["objective"].get<double>(), std::sqrt(1.0 / 40), 1e-4);
  // The result records where the tuner stood, for a resume.
  ASSERT_TRUE(d["tuning"].contains("checkpoint"));
  EXPECT_EQ(d["tuning"]["checkpoint"]["evaluations"], d["tuning"]["evaluations"]);
  ASSERT_TRUE(r.checkpoints.count("tuned"));
  EXPECT_EQ(r.checkpoints.at("tuned").x.size(), 2u);
}

TEST(Job, SimulateWritesTheClosedFormDesignsOnly) {
  const Problem p = Tracking("LN_COBYLA", 10);
  JobSpec spec;
  spec.kind = JobKind::kSimulate;
  io::MemorySink sink;
  Recorder rec;
  const JobResult r = RunJob(p, spec, sink, rec.sink());
  ASSERT_EQ(r.status, JobStatus::kSucceeded) << r.message;
  ExpectWellFormed(rec, r);
  ASSERT_EQ(r.designs.size(), 1u);
  EXPECT_EQ(r.designs[0].name, "start");
  EXPECT_THAT(r.warnings.front(), HasSubstr("simulating the 1 closed-form designs"));
  const Json doc = Json::parse(r.document);
  EXPECT_EQ(doc["provenance"]["command"], "simulate");
  // K = [0.5, 2]: wn^2 = 0.5, 2 zeta wn = 2: e(0+) = -1 decays, u(0+) = k1 = 0.5.
  EXPECT_NEAR(r.designs[0].scenarios[0].peak_control_N(0), 0.5, 1e-9);
}

TEST(Job, BenchComparesMethodsUnderOneBudget) {
  const Problem p = Tracking("LN_COBYLA", 10);
  JobSpec spec;
  spec.kind = JobKind::kBench;
  spec.bench.methods = {Algorithm::kLnCobyla, Algorithm::kGtNelderMead};
  spec.bench.budget = 120;
  spec.bench.micro = false;
  spec.bench.start = "start";
  io::MemorySink sink;
  Recorder rec;
  const JobResult r = RunJob(p, spec, sink, rec.sink());
  ASSERT_EQ(r.status, JobStatus::kSucceeded) << r.message;
  ExpectWellFormed(rec, r);
  EXPECT_EQ(rec.Count(EventKind::kDesignStarted), 2);  // one run each (neither is stochastic)
  const Json b = Json::parse(sink.files().at("bench.json"));
  ASSERT_EQ(b["methods"].size(), 2u);
  EXPECT_EQ(b["methods"][0]["method"], "LN_COBYLA");
  EXPECT_LE(b["methods"][0]["runs_detail"][0]["evaluations"].get<long>(), 120);
  EXPECT_TRUE(sink.files().count("bench.md"));
}

TEST(Job, ExportWritesTheFirmwareSet) {
  const Problem p = Tracking("LN_COBYLA", 10);
  JobSpec spec;
  spec.kind = JobKind::kExport;
  spec.export_options.design = "start";
  spec.export_options.sample_time_s = 0.01;
  io::MemorySink sink;
  Recorder rec;
  const JobResult r = RunJob(p, spec, sink, rec.sink());
  ASSERT_EQ(r.status, JobStatus::kSucceeded) << r.message;
  ExpectWellFormed(rec, r);
  for (const char* f : {"gt_start.h", "gt_start.c", "gt_start_vectors.h", "gt_start_test_main.c", "gt_start.json"})
    EXPECT_TRUE(sink.files().count(f)) << f;
  EXPECT_EQ(r.document_name, "gt_start.json");
  // A tuned design without a gain: the gain comes from a tune result.
  spec.export_options.design = "tuned";
  io::MemorySink sink2;
  EXPECT_THROW(RunJob(p, spec, sink2), JobInputError);
}

TEST(Job, BadInputIsRefusedBeforeTheSinkIsTouched) {
  const Problem p = Tracking("LN_COBYLA", 10);
  const fs::path dir = fs::path(::testing::TempDir()) / "gaintune_job_bad";
  fs::remove_all(dir);
  JobSpec spec;
  spec.kind = JobKind::kTune;
  spec.designs = {"nope"};
  io::FolderSink sink((dir / "out").string());
  try {
    RunJob(p, spec, sink);
    FAIL() << "no error";
  } catch (const JobInputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("--design nope: no such design in the problem (designs: start, tuned)"));
  }
  EXPECT_FALSE(fs::exists(dir));  // not even the parent folder
  spec = JobSpec{};
  spec.kind = JobKind::kExport;
  spec.export_options.design = "start";
  spec.export_options.sample_time_s = -1;
  EXPECT_THROW(RunJob(p, spec, sink), JobInputError);
  spec.kind = JobKind::kBench;
  spec.bench.budget = 0;
  EXPECT_THROW(RunJob(p, spec, sink), JobInputError);
  EXPECT_FALSE(fs::exists(dir));
}

// Cancelled at the next evaluation after the cancel; nothing committed; the checkpoint resumes
// with the remaining budget and ends at least as good.
TEST(Job, CancelStopsAtTheNextEvaluationAndResumeContinuesTheCheckpoint) {
  const long budget = 3000;
  const Problem p = Tracking("GN_ISRES", budget);
  CancellationToken cancel;
  long evaluations_at_cancel = 0;
  Recorder rec;
  const ProgressSink sink_fn = [&](const Event& e) {
    rec.events.push_back(e);
    if (e.kind == EventKind::kTunerProgress && e.evaluations >= 200 && !cancel.cancelled()) {
      evaluations_at_cancel = e.evaluations;
      cancel.Cancel();
    }
  };
  JobSpec spec;
  spec.kind = JobKind::kTune;
  io::MemorySink sink;
  const JobResult r = RunJob(p, spec, sink, sink_fn, cancel);
  ASSERT_EQ(r.status, JobStatus::kCancelled) << r.message;
  EXPECT_THAT(r.message, HasSubstr("interrupted: design tuned stopped after"));
  EXPECT_TRUE(sink.files().empty());
  EXPECT_TRUE(r.artifacts.empty());
  ASSERT_TRUE(r.checkpoints.count("tuned"));
  const tune::TunerCheckpoint ck = r.checkpoints.at("tuned");
  ASSERT_GT(evaluations_at_cancel, 0);
  EXPECT_EQ(ck.evaluations, evaluations_at_cancel);  // no evaluation after the one that saw the cancel
  EXPECT_EQ(rec.events.back().status, "cancelled");

  // Resume: the remaining budget, from the checkpoint's best point.
  JobSpec again;
  again.kind = JobKind::kTune;
  again.resume["tuned"] = ck;
  io::MemorySink sink2;
  const JobResult r2 = RunJob(p, again, sink2);
  ASSERT_EQ(r2.status, JobStatus::kSucceeded) << r2.message;
  const Json doc = Json::parse(r2.document);
  const auto& t = doc["designs"][1]["tuning"];
  EXPECT_EQ(t["resumed_from"]["evaluations"].get<long>(), ck.evaluations);
  EXPECT_LE(t["evaluations"].get<long>(), budget);
  EXPECT_GT(t["evaluations"].get<long>(), ck.evaluations);
  // At least as good: any feasible point beats any infeasible one, then the objective.
  const double resumed = doc["designs"][1]["requirements"]["objective"].get<double>();
  const bool feasible = doc["designs"][1]["requirements"]["feasible"].get<bool>();
  if (ck.feasible) {
    EXPECT_TRUE(feasible);
    EXPECT_LE(resumed, ck.best_objective);
  }
  EXPECT_TRUE(feasible);  // 2800 ISRES evaluations find the feasible region of this problem

  // The checkpoint as written in result.json reads back to the same checkpoint.
  const auto back = CheckpointsOfResult(r2.document);
  ASSERT_TRUE(back.count("tuned"));
  EXPECT_EQ(back.at("tuned").evaluations, t["evaluations"].get<long>());

  // That run has ended (the cancelled one had not): resuming it optimises nothing more and
  // reports it as it ended (a service job resumed after a crash keeps its finished tuners).
  EXPECT_FALSE(ck.finished);
  ASSERT_TRUE(back.at("tuned").finished);
  EXPECT_EQ(back.at("tuned").status, t["status"].get<std::string>());
  JobSpec ended;
  ended.kind = JobKind::kTune;
  ended.resume["tuned"] = back.at("tuned");
  Recorder rec3;
  io::MemorySink sink4;
  const JobResult r3 = RunJob(p, ended, sink4, rec3.sink());
  ASSERT_EQ(r3.status, JobStatus::kSucceeded) << r3.message;
  EXPECT_EQ(rec3.Count(EventKind::kTunerProgress), 0);
  const Json doc3 = Json::parse(r3.document);
  const auto& t3 = doc3["designs"][1]["tuning"];
  EXPECT_EQ(t3["status"], t["status"]);
  EXPECT_EQ(t3["algorithm"], t["algorithm"]);
  EXPECT_EQ(t3["evaluations"], t["evaluations"]);
  EXPECT_EQ(doc3["designs"][1]["K"], doc["designs"][1]["K"]);
  EXPECT_EQ(doc3["designs"][1]["requirements"]["objective"], doc["designs"][1]["requirements"]["objective"]);
  EXPECT_EQ(t3["resumed_from"]["evaluations"], t["evaluations"]);

  // A checkpoint of another seed does not fit.
  tune::TunerCheckpoint wrong = ck;
  wrong.seed = 8;
  again.resume["tuned"] = wrong;
  io::MemorySink sink3;
  EXPECT_THROW(RunJob(p, again, sink3), JobInputError);
}

TEST(Job, CheckpointModeWritesTheBestDesignsSoFar) {
  const Problem p = Tracking("GN_ISRES", 10000000);
  CancellationToken cancel;
  const ProgressSink cancel_soon = [&](const Event& e) {
    if (e.kind == EventKind::kTunerProgress && e.evaluations >= 100) cancel.Cancel();
  };
  JobSpec spec;
  spec.kind = JobKind::kTune;
  spec.checkpoint = true;
  io::MemorySink sink;
  const JobResult r = RunJob(p, spec, sink, cancel_soon, cancel);
  EXPECT_EQ(r.status, JobStatus::kCancelled);
  ASSERT_TRUE(sink.files().count("result.json"));
  const Json doc = Json::parse(sink.files().at("result.json"));
  EXPECT_THAT(doc["provenance"]["command"].get<std::string>(), HasSubstr("interrupted"));
  EXPECT_TRUE(doc["designs"][1]["tuning"]["interrupted"].get<bool>());
}

// A sink that cancels the job while its files are being written.
class CancellingSink : public io::MemorySink {
 public:
  CancellingSink(const CancellationToken& t, int after) : token_(t), after_(after) {}
  void Put(const std::string& rel, const std::string& content) override {
    if (++puts_ == after_) token_.Cancel();
    io::MemorySink::Put(rel, content);
  }
  int puts_ = 0;

 private:
  CancellationToken token_;
  int after_;
};

TEST(Job, CancelWhileWritingWritesNothing) {
  const Problem p = Tracking("LN_COBYLA", 10);
  CancellationToken cancel;
  CancellingSink sink(cancel, 1);  // after simulation.json, before the CSV
  JobSpec spec;
  spec.kind = JobKind::kSimulate;
  const JobResult r = RunJob(p, spec, sink, {}, cancel);
  EXPECT_EQ(r.status, JobStatus::kCancelled);
  EXPECT_EQ(sink.puts_, 1);
  EXPECT_TRUE(sink.files().empty());
}

TEST(Tuners, EveryTunerHonoursTheWallTimeLimit) {
  // GT_NELDERMEAD with a 10 million budget and a 0.3 s limit (issue 18, item 1: it ran 52 s).
  for (const char* alg : {"GT_NELDERMEAD", "LN_COBYLA", "GN_ISRES", "ipopt"}) {
    // 400 s horizons (a few ms an evaluation) and tiny tolerances: no convergence test ends it first.
    const Problem p = Tracking(alg, 10000000, 0.3, 1e-300, 400);
    tune::Objective objective(p);
    const DesignSpec* d = p.FindDesign("tuned");
    const tune::TuneResult r = tune::RunTuner(objective, *d->tune, p.FindDesign("start")->K);
    // The limit is seen at the next evaluation (milliseconds here; generous for sanitizer builds
    // on a loaded machine: before the fix GT_NELDERMEAD ran its 10 million evaluations).
    EXPECT_LT(r.wall_time_s, 0.3 + 20) << alg;
    EXPECT_LT(r.evaluations, 10000000) << alg;
    // COBYLA and Ipopt may stop earlier for reasons of their own (roundoff, convergence).
    const std::string a = alg;
    if (a == "GT_NELDERMEAD" || a == "GN_ISRES") {
      EXPECT_THAT(r.status, HasSubstr("max_wall_time_s reached")) << alg;
    }
  }
}

TEST(Vocabulary, NamesRoundTripAndUnknownNamesListTheValidOnes) {
  for (const auto& e : VocabularyTable<Algorithm>()) EXPECT_EQ(Parse<Algorithm>(e.name), e.value);
  for (const auto& e : VocabularyTable<DesignMethod>()) EXPECT_EQ(Parse<DesignMethod>(e.name), e.value);
  try {
    Parse<Algorithm>("LN_FOO");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("unknown tuner algorithm 'LN_FOO' (valid: LN_COBYLA, LN_BOBYQA"));
  }
  EXPECT_EQ(ToString(JobKind::kBench), "bench");
  EXPECT_TRUE(Traits(Algorithm::kGnIsres).stochastic);
  EXPECT_FALSE(Traits(Algorithm::kGMlslLds).stochastic);  // Sobol points
}

}  // namespace
}  // namespace gaintune::job
