// gaintune worker processes on a shared PostgreSQL store (issue 13), as real processes on a real
// server (the throw-away cluster of tests/store/pg_cluster.sh that GAINTUNE_TEST_POSTGRES_URI
// names): a 16-start tuning job spread over three workers, one killed with SIGKILL in the middle
// of a task, ends with every task completed exactly once and the one-process result; a
// PostgreSQL restart in the middle of a job (on a cluster of the test's own, so that the tests
// beside it keep theirs); two front ends on one database.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "service/service_harness.h"
#include "test_util.h"

namespace gaintune::testing {
namespace {

using json = nlohmann::json;

// A fresh database on the test cluster, dropped at the end.
struct Database {
  std::string admin, uri, name;
  bool ok = false;
  Database() {
    const char* base = std::getenv("GAINTUNE_TEST_POSTGRES_URI");
    if (!base || !*base) return;
    admin = base;
    std::random_device rd;
    name = "gt_worker_" + std::to_string(rd()) + std::to_string(rd());
    uri = admin.substr(0, admin.rfind('/') + 1) + name;
    ok = RunCommand("psql '" + admin + "' -v ON_ERROR_STOP=1 -qc 'CREATE DATABASE " + name + "'").code == 0;
  }
  ~Database() {
    if (ok) RunCommand("psql '" + admin + "' -qc 'DROP DATABASE " + name + " WITH (FORCE)'");
  }
  // One value of a query (psql -At).
  std::string Query(const std::string& sql) const {
    auto r = RunCommand("psql '" + uri + "' -At -v ON_ERROR_STOP=1 -c \"" + sql + "\"");
    while (!r.text.empty() && (r.text.back() == '\n' || r.text.back() == '\r')) r.text.pop_back();
    return r.text;
  }
};

std::unique_ptr<ChildProcess> StartWorker(const std::string& uri, double grace_s = 2) {
  return std::make_unique<ChildProcess>(
      std::vector<std::string>{std::string(GAINTUNE_CLI), "worker", "--store", uri, "--grace", std::to_string(grace_s)},
      "a worker");
}

// Evaluations per start: about 0.4 s of work each in a release build; an instrumented build
// (.ci/sanitize.sh, .ci/tsan.sh set GAINTUNE_TEST_INSTRUMENTED) is 3 to 10 times slower.
long PerStart() { return std::getenv("GAINTUNE_TEST_INSTRUMENTED") ? 400 : 2500; }

// 16 ISRES starts on the tracking problem.
// Only the evaluation budget may end a start: with the default max_wall_time_s (300 s, 18.75 s per
// start) a start slowed down by ThreadSanitizer and by progress events waiting out a database
// outage stopped at its wall-time bound two evaluations short (CI, 2026-12-24), and the result
// then differed from the one-process run's for a reason that is not the store's.
json SixteenStarts() {
  json p = TrackingProblem();
  p["simulation"]["cross_check"] = false;
  p["designs"].push_back({{"name", "isres"}, {"method", "tune"}, {"algorithm", "GN_ISRES"}, {"start", "given"},
                          {"start_K", {{0.5, 2.0}}}, {"max_evaluations", 16 * PerStart()}, {"starts", 16}, {"seed", 11},
                          {"max_wall_time_s", 86400}});
  return p;
}

std::string Submit(int port, const json& problem) {
  const Http h = Request(port, "POST", "/api/v1/jobs", json{{"problem", problem}}.dump());
  if (h.status != 201) throw std::runtime_error("POST: " + std::to_string(h.status) + " " + h.body);
  return h.Json()["id"];
}

// result.json without what may differ between two runs: provenance, wall times, and the problem
// file's name and hash (the service's copy of the problem is its JSON, not the file's bytes).
json Comparable(json j) {
  if (j.is_object()) {
    json out = json::object();
    for (auto it = j.begin(); it != j.end(); ++it)
      if (it.key() != "provenance" && it.key() != "file" && it.key() != "sha256" &&
          it.key().find("wall") == std::string::npos)
        out[it.key()] = Comparable(it.value());
    return out;
  }
  if (j.is_array()) {
    json out = json::array();
    for (const auto& x : j) out.push_back(Comparable(x));
    return out;
  }
  return j;
}

json OneProcessResult(const json& problem, const std::string& dir) {
  std::ofstream(dir + "/problem.json") << problem.dump(1);
  const auto r = RunCommand(std::string(GAINTUNE_CLI) + " tune " + dir + "/problem.json --quiet --out " + dir + "/one");
  if (r.code != 0) throw std::runtime_error(r.text);
  std::ifstream in(dir + "/one/result.json");
  return json::parse(in);
}

TEST(Workers, AKilledWorkersTaskIsRunAgainAndTheResultIsTheOneProcessResult) {
  Database db;
  if (!db.ok) GTEST_SKIP() << "GAINTUNE_TEST_POSTGRES_URI is not set (eval \"$(bash tests/store/pg_cluster.sh start)\")";
  TempDir dir;
  ServerProcess front(dir.path + "/front", {"--store", db.uri, "--front-end"});
  const json problem = SixteenStarts();
  const std::string id = Submit(front.port(), problem);
  std::vector<std::unique_ptr<ChildProcess>> workers;
  for (int i = 0; i < 3; ++i) workers.push_back(StartWorker(db.uri));
  // The first worker, killed while it holds a task.
  const std::string victim = std::to_string(workers[0]->pid());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  std::string held;
  while (held.empty() && std::chrono::steady_clock::now() < deadline) {
    held = db.Query("SELECT key FROM gaintune_tasks WHERE state = 'running' AND key <> 'assemble' AND worker LIKE '%:" +
                    victim + "' LIMIT 1");
    if (held.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_FALSE(held.empty()) << workers[0]->Log();
  workers[0]->Signal(SIGKILL);
  const json job = WaitFinished(front.port(), id, 180);
  ASSERT_EQ(job["status"], "succeeded") << job.dump() << workers[1]->Log() << workers[2]->Log();
  // Every task completed exactly once; the killed one was claimed again.
  EXPECT_EQ(db.Query("SELECT count(*) FROM gaintune_tasks WHERE job_id = '" + id + "'"), "17");
  EXPECT_EQ(db.Query("SELECT count(*) FROM gaintune_tasks WHERE job_id = '" + id + "' AND state = 'done' AND completions = 1"),
            "17");
  EXPECT_EQ(db.Query("SELECT attempts FROM gaintune_tasks WHERE job_id = '" + id + "' AND key = '" + held + "'"), "2");
  // Both live workers did some of the work.
  for (int i = 1; i < 3; ++i)
    EXPECT_NE(db.Query("SELECT count(*) FROM gaintune_tasks WHERE job_id = '" + id + "' AND worker LIKE '%:" +
                       std::to_string(workers[i]->pid()) + "'"),
              "0");
  const Http r = Request(front.port(), "GET", "/api/v1/jobs/" + id + "/result");
  ASSERT_EQ(r.status, 200);
  const json distributed = r.Json();
  const json one = OneProcessResult(problem, dir.path);
  EXPECT_EQ(Comparable(distributed).dump(1), Comparable(one).dump(1));
  EXPECT_NE(distributed["designs"].back()["tuning"]["status"].get<std::string>().find("(last of 16 starts)"),
            std::string::npos);
  // The job's progress object shows the merged tuner: every evaluation of the 16 starts.
  EXPECT_EQ(job["progress"]["designs"][0]["evaluations"], 16 * PerStart()) << job.dump();
  EXPECT_EQ(job["progress"]["designs"][0]["name"], "isres");
}

// A robust tune job: its tuner starts, its front and the chunks of its closed-form designs'
// Monte Carlo draws are tasks of their own; the assembled result is the one-process result.
TEST(Workers, FrontsAndMonteCarloDrawsAreTasksAcrossWorkers) {
  Database db;
  if (!db.ok) GTEST_SKIP() << "GAINTUNE_TEST_POSTGRES_URI is not set (eval \"$(bash tests/store/pg_cluster.sh start)\")";
  TempDir dir;
  ServerProcess front(dir.path + "/front", {"--store", db.uri, "--front-end"});
  const json problem = RobustTasksProblem();
  const std::string id = Submit(front.port(), problem);
  std::vector<std::unique_ptr<ChildProcess>> workers;
  for (int i = 0; i < 2; ++i) workers.push_back(StartWorker(db.uri));
  const json job = WaitFinished(front.port(), id, 180);
  ASSERT_EQ(job["status"], "succeeded") << job.dump() << workers[0]->Log() << workers[1]->Log();
  // 2 tuner starts, the front, 3 chunks of the one closed-form design's 120 draws, the assembly.
  EXPECT_EQ(db.Query("SELECT count(*) FROM gaintune_tasks WHERE job_id = '" + id + "' AND state = 'done'"), "7");
  EXPECT_EQ(db.Query("SELECT string_agg(key, ',' ORDER BY key) FROM gaintune_tasks WHERE job_id = '" + id + "'"),
            "assemble,front:front,samples:stiff/0,samples:stiff/1,samples:stiff/2,tuned/0,tuned/1");
  const Http r = Request(front.port(), "GET", "/api/v1/jobs/" + id + "/result");
  ASSERT_EQ(r.status, 200);
  const json distributed = r.Json();
  EXPECT_EQ(Comparable(distributed).dump(1), Comparable(OneProcessResult(problem, dir.path)).dump(1));
  EXPECT_EQ(distributed["designs"][0]["robustness"]["samples"], 120);
  EXPECT_GT(distributed["designs"][2]["pareto"]["points"].size(), 0u);
}

// A bench job: each method x seed is a task; bench.json is the one-process bench's.
TEST(Workers, ABenchJobsRunsAreTasksAndItsResultIsTheOneProcessBench) {
  Database db;
  if (!db.ok) GTEST_SKIP() << "GAINTUNE_TEST_POSTGRES_URI is not set";
  TempDir dir;
  ServerProcess front(dir.path + "/front", {"--store", db.uri, "--front-end"});
  json problem = TrackingProblem();
  problem["simulation"]["cross_check"] = false;
  problem["designs"].push_back({{"name", "cobyla"}, {"method", "tune"}, {"algorithm", "LN_COBYLA"}, {"start", "given"},
                                {"start_K", {{0.5, 2.0}}}, {"max_evaluations", 100}});
  const json options = {{"methods", {"LN_COBYLA", "GN_ISRES", "LN_SBPLX"}}, {"seeds", 3}, {"budget", 150}, {"micro", false}, {"start", "start"}};
  const Http h = Request(front.port(), "POST", "/api/v1/jobs",
                         json{{"problem", problem}, {"command", "bench"}, {"options", options}}.dump());
  ASSERT_EQ(h.status, 201) << h.body;
  const std::string id = h.Json()["id"];
  auto w1 = StartWorker(db.uri), w2 = StartWorker(db.uri);
  const json job = WaitFinished(front.port(), id, 120);
  ASSERT_EQ(job["status"], "succeeded") << job.dump() << w1->Log() << w2->Log();
  // COBYLA and SBPLX: one run each; ISRES: three seeds; and the assembly.
  EXPECT_EQ(db.Query("SELECT string_agg(key, ',' ORDER BY ord) FROM gaintune_tasks WHERE job_id = '" + id + "'"),
            "bench/LN_COBYLA/1,bench/GN_ISRES/1,bench/GN_ISRES/2,bench/GN_ISRES/3,bench/LN_SBPLX/1,assemble");
  std::ofstream(dir.path + "/problem.json") << problem.dump(1);
  const auto r = RunCommand(std::string(GAINTUNE_CLI) + " bench " + dir.path +
                            "/problem.json --methods LN_COBYLA GN_ISRES LN_SBPLX --seeds 3 --budget 150 --no-micro --start start --out " +
                            dir.path + "/one");
  ASSERT_EQ(r.code, 0) << r.text;
  std::ifstream in(dir.path + "/one/bench.json");
  const json one = json::parse(in);
  const Http got = Request(front.port(), "GET", "/api/v1/jobs/" + id + "/result");
  ASSERT_EQ(got.status, 200);
  EXPECT_EQ(Comparable(got.Json()).dump(1), Comparable(one).dump(1));
}

// A cluster of its own (tests/store/pg_cluster.sh start), stopped and removed at the end: the
// restart test must not take the shared cluster away from the tests running beside it.
struct OwnCluster {
  std::string uri, dir;
  OwnCluster() {
    const auto r = RunCommand("bash " + std::string(GAINTUNE_SOURCE_DIR) + "/tests/store/pg_cluster.sh start");
    if (r.code != 0) return;
    auto value = [&](const std::string& name) {
      const auto at = r.text.find("export " + name + "=");
      if (at == std::string::npos) return std::string();
      const auto from = at + name.size() + 8;
      return r.text.substr(from, r.text.find('\n', from) - from);
    };
    uri = value("GAINTUNE_TEST_POSTGRES_URI");
    dir = value("GAINTUNE_TEST_POSTGRES_DIR");
  }
  ~OwnCluster() {
    if (!dir.empty()) RunCommand("bash " + std::string(GAINTUNE_SOURCE_DIR) + "/tests/store/pg_cluster.sh stop '" + dir + "'");
  }
};

TEST(Workers, AJobSurvivesAPostgresRestart) {
  if (!std::getenv("GAINTUNE_TEST_POSTGRES_URI")) GTEST_SKIP() << "GAINTUNE_TEST_POSTGRES_URI is not set";
  OwnCluster cluster;
  ASSERT_FALSE(cluster.uri.empty() || cluster.dir.empty()) << "tests/store/pg_cluster.sh start failed";
  TempDir dir;
  const json problem = SixteenStarts();
  std::string id;
  {
    ServerProcess front(dir.path + "/front", {"--store", cluster.uri, "--front-end"});
    id = Submit(front.port(), problem);
  }
  auto query = [&](const std::string& sql) {
    auto r = RunCommand("psql '" + cluster.uri + "' -At -c \"" + sql + "\"");
    while (!r.text.empty() && r.text.back() == '\n') r.text.pop_back();
    return r.text;
  };
  auto w1 = StartWorker(cluster.uri, 5), w2 = StartWorker(cluster.uri, 5);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (query("SELECT count(*) FROM gaintune_tasks WHERE job_id = '" + id + "' AND state = 'done'") == "0" &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const auto restart = RunCommand("bash " + std::string(GAINTUNE_SOURCE_DIR) + "/tests/store/pg_cluster.sh restart '" +
                                  cluster.dir + "' 7");
  ASSERT_EQ(restart.code, 0) << restart.text;
  ServerProcess front(dir.path + "/front2", {"--store", cluster.uri, "--front-end"});
  const json job = WaitFinished(front.port(), id, 180);
  ASSERT_EQ(job["status"], "succeeded") << job.dump() << w1->Log() << w2->Log();
  // The outage (7 s: longer than the store's own reconnect budget of about 5 s) was seen by the
  // workers (a store call gave up on its connection) and outlived.
  EXPECT_NE((w1->Log() + w2->Log()).find("was lost"), std::string::npos) << w1->Log() << w2->Log();
  EXPECT_EQ(query("SELECT count(*) FROM gaintune_tasks WHERE job_id = '" + id + "' AND completions = 1"), "17");
  EXPECT_EQ(Comparable(Request(front.port(), "GET", "/api/v1/jobs/" + id + "/result").Json()).dump(1),
            Comparable(OneProcessResult(problem, dir.path)).dump(1));
  w1.reset();
  w2.reset();
}

TEST(Workers, AJobSubmittedToOneFrontEndIsSeenAndCancelledThroughAnother) {
  Database db;
  if (!db.ok) GTEST_SKIP() << "GAINTUNE_TEST_POSTGRES_URI is not set";
  TempDir dir;
  ServerProcess a(dir.path + "/a", {"--store", db.uri, "--front-end"});
  ServerProcess b(dir.path + "/b", {"--store", db.uri, "--front-end"});
  json problem = SixteenStarts();
  problem["designs"].back()["max_evaluations"] = 16 * 60000;  // minutes: it must be cancelled
  const std::string id = Submit(a.port(), problem);
  EXPECT_EQ(Request(b.port(), "GET", "/api/v1/jobs/" + id).Json()["status"], "queued");
  auto w = StartWorker(db.uri);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (db.Query("SELECT count(*) FROM gaintune_tasks WHERE job_id = '" + id + "' AND state = 'running'") == "0" &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(Request(b.port(), "GET", "/api/v1/jobs/" + id).Json()["status"], "running");
  EXPECT_EQ(Request(b.port(), "POST", "/api/v1/jobs/" + id + "/cancel").status, 202);
  const json job = WaitFinished(a.port(), id, 60);
  EXPECT_EQ(job["status"], "cancelled") << job.dump() << w->Log();
  EXPECT_EQ(db.Query("SELECT count(*) FROM gaintune_tasks WHERE job_id = '" + id + "' AND state = 'running'"), "0");
  // The worker is free again: a small job submitted now runs.
  json small = TrackingProblem();
  small["designs"].push_back({{"name", "cobyla"}, {"method", "tune"}, {"algorithm", "LN_COBYLA"}, {"start", "given"},
                              {"start_K", {{0.5, 2.0}}}, {"max_evaluations", 100}});
  const std::string next = Submit(b.port(), small);
  EXPECT_EQ(WaitFinished(a.port(), next, 60)["status"], "succeeded") << w->Log();
}

}  // namespace
}  // namespace gaintune::testing
