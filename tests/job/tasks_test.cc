// A tune job split into tasks (issue 13): every start of every tuner runs on its own, its result
// crosses a process boundary as JSON, and the assembling RunJob gives the one-process result.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include <nlohmann/json.hpp>

#include "gaintune/io/problem_file.h"
#include "gaintune/job/job.h"
#include "gaintune/job/tasks.h"
#include "test_util.h"

namespace gaintune::job {
namespace {

using Json = nlohmann::json;
using ::testing::HasSubstr;
using ::testing::Not;

// The tracking problem with two multi-start tuners and an Ipopt tuner (one start).
Problem ThreeTuners() {
  Json j = gaintune::testing::TrackingProblem();
  j["simulation"]["cross_check"] = false;
  j["designs"].push_back({{"name", "cobyla"}, {"method", "tune"}, {"algorithm", "LN_COBYLA"}, {"start", "start"},
                          {"max_evaluations", 120}, {"bound_factor", 20}, {"seed", 3}, {"starts", 3},
                          {"start_spread", 1.0}});
  j["designs"].push_back({{"name", "isres"}, {"method", "tune"}, {"algorithm", "GN_ISRES"}, {"start", "start"},
                          {"max_evaluations", 81}, {"bound_factor", 20}, {"seed", 5}, {"starts", 2}});
  j["designs"].push_back({{"name", "ipopt"}, {"method", "tune"}, {"algorithm", "ipopt"}, {"start", "start"},
                          {"max_evaluations", 30}, {"bound_factor", 20}, {"starts", 4}});
  return io::ParseProblem(j.dump(), ".");
}

// result.json without what may differ between runs (wall times, provenance).
Json Stable(Json j) {
  if (j.is_object()) {
    Json out = Json::object();
    for (auto it = j.begin(); it != j.end(); ++it)
      if (it.key().find("wall") == std::string::npos && it.key() != "provenance") out[it.key()] = Stable(it.value());
    return out;
  }
  if (j.is_array()) {
    Json out = Json::array();
    for (const auto& x : j) out.push_back(Stable(x));
    return out;
  }
  return j;
}

TEST(Tasks, ATuneJobIsItsStartsRunAnywhereAndAssembled) {
  const Problem p = ThreeTuners();
  JobSpec spec;
  spec.kind = JobKind::kTune;
  const std::vector<Task> tasks = PlanTasks(p, spec);
  ASSERT_EQ(tasks.size(), 6u);  // cobyla 3 starts, isres 2, ipopt 1 (it has one start)
  EXPECT_EQ(TaskKey(tasks[0]), "cobyla/0");
  EXPECT_EQ(TaskKey(tasks[4]), "isres/1");
  EXPECT_EQ(TaskKey(tasks[5]), "ipopt/0");

  io::MemorySink one;
  const JobResult whole = RunJob(p, spec, one);
  ASSERT_EQ(whole.status, JobStatus::kSucceeded) << whole.message;

  // Each task in reverse order, its result through JSON as a worker would store it.
  JobSpec assemble = spec;
  for (auto it = tasks.rbegin(); it != tasks.rend(); ++it) {
    const tune::TuneResult r = RunTask(p, spec, *it, {}, {});
    const std::string text = TuneResultToJson(r);
    auto& parts = assemble.tuned_starts[it->design];
    parts.resize(static_cast<size_t>(TaskStarts(*p.FindDesign(it->design)->tune)));
    parts[static_cast<size_t>(it->start)] = TuneResultFromJson(text);
    EXPECT_EQ(TuneResultToJson(parts[static_cast<size_t>(it->start)]), text);  // exact round trip
  }
  EXPECT_TRUE(PlanTasks(p, assemble).empty());  // nothing left to run
  io::MemorySink many;
  const JobResult assembled = RunJob(p, assemble, many);
  ASSERT_EQ(assembled.status, JobStatus::kSucceeded) << assembled.message;
  ASSERT_EQ(assembled.designs.size(), whole.designs.size());
  for (size_t i = 0; i < whole.designs.size(); ++i) {
    const auto& a = assembled.designs[i];
    const auto& b = whole.designs[i];
    ASSERT_EQ(a.K.size(), b.K.size());
    for (Eigen::Index k = 0; k < a.K.size(); ++k) EXPECT_EQ(a.K.data()[k], b.K.data()[k]) << a.name;
  }
  const Json ja = Stable(Json::parse(many.files().at("result.json")));
  const Json jb = Stable(Json::parse(one.files().at("result.json")));
  EXPECT_EQ(ja.dump(1), jb.dump(1));
  int checked = 0;
  const std::map<std::string, std::string> suffix = {
      {"cobyla", "(last of 3 starts)"}, {"isres", "(last of 2 starts)"}, {"ipopt", ""}};
  for (const auto& d : ja["designs"]) {
    if (!d.contains("tuning")) continue;
    ++checked;
    const std::string status = d["tuning"]["status"].get<std::string>();
    const std::string& want = suffix.at(d["name"].get<std::string>());
    if (want.empty()) {
      EXPECT_THAT(status, Not(HasSubstr("starts)"))) << d["name"];
    } else {
      EXPECT_THAT(status, HasSubstr(want)) << d["name"];
    }
  }
  EXPECT_EQ(checked, 3);
}

// Every kind of task of a tune job: tuner starts, a front, chunks of a closed-form design's draws.
Problem RobustProblem() { return io::ParseProblem(gaintune::testing::RobustTasksProblem().dump(), "."); }

TEST(Tasks, FrontsAndMonteCarloDrawsAreTasksAndAssembleToTheOneProcessResult) {
  const Problem p = RobustProblem();
  JobSpec spec;
  spec.kind = JobKind::kTune;
  const std::vector<Task> tasks = PlanTasks(p, spec);
  std::vector<std::string> keys;
  for (const auto& t : tasks) keys.push_back(TaskKey(t));
  // 120 draws in chunks of 50: 3 per closed-form design.
  EXPECT_EQ(keys, (std::vector<std::string>{"tuned/0", "tuned/1", "front:front", "samples:stiff/0", "samples:stiff/1",
                                             "samples:stiff/2"}));
  io::MemorySink one;
  const JobResult whole = RunJob(p, spec, one);
  ASSERT_EQ(whole.status, JobStatus::kSucceeded) << whole.message;

  JobSpec assemble = spec;
  std::map<std::string, std::map<int, std::vector<tune::CandidateValue>>> chunks;
  for (auto it = tasks.rbegin(); it != tasks.rend(); ++it) {
    ASSERT_EQ(ParseTaskKey(TaskKey(*it))->kind, it->kind);
    const TaskOutput out = RunTaskToJson(p, spec, *it, {}, {});
    EXPECT_FALSE(out.interrupted);
    switch (it->kind) {
      case TaskKind::kTunerStart: {
        auto& parts = assemble.tuned_starts[it->design];
        parts.resize(2);
        parts[static_cast<size_t>(it->start)] = TuneResultFromJson(out.json);
        break;
      }
      case TaskKind::kParetoFront:
        assemble.pareto_fronts[it->design] = ParetoFrontFromJson(out.json);
        EXPECT_EQ(ParetoFrontToJson(assemble.pareto_fronts[it->design]), out.json);  // exact round trip
        break;
      case TaskKind::kSamples:
        chunks[it->design][it->start] = SampleValuesFromJson(out.json);
        EXPECT_EQ(SampleValuesToJson(chunks[it->design][it->start]), out.json);
        EXPECT_EQ(chunks[it->design][it->start].size(), it->start < 2 ? 50u : 20u);
        break;
      case TaskKind::kBenchRun: FAIL() << "a tune job has no bench runs";
    }
  }
  for (auto& [design, parts] : chunks)
    for (auto& [k, values] : parts)
      assemble.sample_values[design].insert(assemble.sample_values[design].end(), values.begin(), values.end());
  EXPECT_TRUE(PlanTasks(p, assemble).empty());
  io::MemorySink many;
  const JobResult assembled = RunJob(p, assemble, many);
  ASSERT_EQ(assembled.status, JobStatus::kSucceeded) << assembled.message;
  const Json ja = Stable(Json::parse(many.files().at("result.json")));
  const Json jb = Stable(Json::parse(one.files().at("result.json")));
  EXPECT_EQ(ja.dump(1), jb.dump(1));
  // Every design has its report and variants; the front has points.
  int reports = 0;
  for (const auto& d : ja["designs"]) {
    if (d.contains("robustness")) ++reports;
    EXPECT_EQ(d["requirements"]["variants"].size(), 2u) << d["name"];
  }
  EXPECT_EQ(reports, 3);
  EXPECT_GT(ja["designs"][2]["pareto"]["points"].size(), 0u);
}

// A bench job's runs as tasks: the assembled bench.json is the one-process bench's.
TEST(Tasks, ABenchJobIsItsRunsRunAnywhereAndAssembled) {
  const Problem p = ThreeTuners();
  JobSpec spec;
  spec.kind = JobKind::kBench;
  spec.bench.methods = {Algorithm::kLnCobyla, Algorithm::kGnIsres};
  spec.bench.seeds = 2;
  spec.bench.budget = 60;
  spec.bench.micro = false;
  const std::vector<Task> tasks = PlanTasks(p, spec);
  ASSERT_EQ(tasks.size(), 3u);  // COBYLA is deterministic: one seed; ISRES: two
  EXPECT_EQ(TaskKey(tasks[0]), "bench/LN_COBYLA/1");
  EXPECT_EQ(TaskKey(tasks[2]), "bench/GN_ISRES/2");
  io::MemorySink one;
  const JobResult whole = RunJob(p, spec, one);
  ASSERT_EQ(whole.status, JobStatus::kSucceeded) << whole.message;
  JobSpec assemble = spec;
  for (auto it = tasks.rbegin(); it != tasks.rend(); ++it) {
    const std::string key = TaskKey(*it);
    const auto parsed = ParseTaskKey(key);
    ASSERT_TRUE(parsed);
    EXPECT_EQ(TaskKey(*parsed), key);
    assemble.bench_runs[key.substr(6)] = TuneResultFromJson(TuneResultToJson(RunTask(p, spec, *parsed, {}, {})));
  }
  EXPECT_TRUE(PlanTasks(p, assemble).empty());
  io::MemorySink many;
  const JobResult assembled = RunJob(p, assemble, many);
  ASSERT_EQ(assembled.status, JobStatus::kSucceeded) << assembled.message;
  EXPECT_EQ(Stable(Json::parse(many.files().at("bench.json"))).dump(1),
            Stable(Json::parse(one.files().at("bench.json"))).dump(1));
}

TEST(Tasks, TaskKeysNameTheirTasksAndNothingElse) {
  for (const std::string key : {"cobyla/0", "a/b/12", "bench/GN_ISRES/3", "bench/7", "front:pf", "samples:lqr/3"}) {
    const auto t = ParseTaskKey(key);
    ASSERT_TRUE(t) << key;
    EXPECT_EQ(TaskKey(*t), key);
  }
  EXPECT_EQ(ParseTaskKey("bench/7")->design, "bench");  // a design named bench, start 7
  EXPECT_EQ(ParseTaskKey("front:pf")->kind, TaskKind::kParetoFront);
  EXPECT_EQ(ParseTaskKey("samples:lqr/3")->start, 3);
  for (const std::string key : {"", "x", "x/", "/3", "x/-1", "x/1e3", "bench/NOPE/1", "bench/GN_ISRES/0", "x/99999999999999999999",
                                "front:", "front:a/1", "samples:lqr", "samples:/2", "samples:a/b/2", "a:b/1"})
    EXPECT_FALSE(ParseTaskKey(key)) << key;
}

TEST(Tasks, ATaskResultRoundTripsEveryBitAndUndefinedMetrics) {
  tune::TuneResult r;
  r.algorithm = "AUGLAG(LN_BOBYQA)";
  r.status = "xtol_rel reached";
  r.K = (Eigen::MatrixXd(2, 3) << 0.1, -1e-300, 1.0 / 3, 2e15, M_PI, -0.0).finished();
  r.value.objective = 0.28885850123456789;
  r.value.term_values = {NAN, 1.5, INFINITY};
  r.value.constraint_values = {-INFINITY, 4.9e-324};
  r.value.failure = "the state overflowed";
  r.history = {{1, 7.25, false}, {2, NAN, true}};
  r.best_x = {std::nextafter(1.0, 2.0)};
  r.evaluations = 17;
  r.start_index = 2;
  tune::TunerCheckpoint ck;
  ck.x = {0.5};
  ck.K = Eigen::MatrixXd::Constant(1, 1, 2.5);
  ck.best_objective = NAN;
  r.resumed_from = ck;
  const tune::TuneResult b = TuneResultFromJson(TuneResultToJson(r));
  EXPECT_EQ(b.K(0, 1), -1e-300);
  EXPECT_EQ(b.K(0, 2), 1.0 / 3);
  EXPECT_TRUE(std::signbit(b.K(1, 2)));
  EXPECT_EQ(b.value.objective, r.value.objective);
  EXPECT_TRUE(std::isnan(b.value.term_values[0]));
  EXPECT_EQ(b.value.term_values[2], INFINITY);
  EXPECT_EQ(b.value.constraint_values[0], -INFINITY);
  EXPECT_EQ(b.value.constraint_values[1], 4.9e-324);
  EXPECT_EQ(b.best_x[0], std::nextafter(1.0, 2.0));
  EXPECT_TRUE(std::isnan(b.history[1].best_objective));
  ASSERT_TRUE(b.resumed_from);
  EXPECT_EQ(b.resumed_from->K(0, 0), 2.5);
  EXPECT_EQ(TuneResultToJson(b), TuneResultToJson(r));
}

TEST(Tasks, BadTasksAndAssembliesAreRefused) {
  const Problem p = ThreeTuners();
  JobSpec spec;
  EXPECT_THROW(RunTask(p, spec, {"start", 0}, {}, {}), JobInputError);   // not a tuner
  EXPECT_THROW(RunTask(p, spec, {"cobyla", 3}, {}, {}), JobInputError);  // it has 3 starts
  EXPECT_THROW(RunTask(p, spec, {"nope", 0}, {}, {}), JobInputError);
  JobSpec bad = spec;
  bad.tuned_starts["cobyla"].resize(2);  // 3 starts
  io::MemorySink sink;
  try {
    RunJob(p, bad, sink);
    ADD_FAILURE() << "accepted";
  } catch (const JobInputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("design cobyla has 3 starts, 2 results were given"));
  }
  EXPECT_THROW(TuneResultFromJson("{\"format\": \"other\"}"), JobInputError);
  EXPECT_THROW(TuneResultFromJson("not json"), JobInputError);
  JobSpec simulate;
  simulate.kind = JobKind::kSimulate;
  EXPECT_TRUE(PlanTasks(p, simulate).empty());
}

}  // namespace
}  // namespace gaintune::job
