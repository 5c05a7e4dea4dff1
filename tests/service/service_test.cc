// gaintune serve as a real process over real loopback sockets: the API (submit, status, events,
// result, artifacts, cancel, delete, paging, idempotency), refusals (400 with the JSON path, 413,
// 404, 409), auth, /metrics, the OpenAPI document against the routes, durability (kill -9 and
// restart: finished jobs intact, a running job resumed from its checkpoint; SIGTERM re-queues),
// and the CLI clients (submit --wait, fetch). Problem: the tracking problem of tests/data, whose
// tuning optimum is K = (1, 1) in closed form.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include "gaintune/service/server.h"
#include "service/service_harness.h"
#include "test_util.h"

namespace gaintune::testing {
namespace {

using nlohmann::json;

// COBYLA reaches the closed-form optimum K = (1, 1) to about this (its ftol_rel stop, 300 evaluations).
constexpr double kOptimumTolerance = 2e-2;

json FastTuneProblem() {
  json p = TrackingProblem();
  p["designs"].push_back({{"name", "cobyla"}, {"method", "tune"}, {"algorithm", "LN_COBYLA"}, {"start", "given"},
                          {"start_K", {{0.5, 2.0}}}, {"max_evaluations", 300}});
  return p;
}

// A tuner that runs a few seconds (ISRES spends its whole budget): coarse output step and no
// cross-check keep each evaluation and the segments' outputs cheap.
json LongTuneProblem(long evaluations) {
  json p = TrackingProblem();
  p["simulation"]["output_step_s"] = 0.01;
  p["simulation"]["cross_check"] = false;
  p["designs"].push_back({{"name", "isres"}, {"method", "tune"}, {"algorithm", "GN_ISRES"}, {"start", "given"},
                          {"start_K", {{0.5, 2.0}}}, {"max_evaluations", evaluations}});
  return p;
}

// COBYLA (ends in well under a second), then the long ISRES run.
json FinishedThenLongTuneProblem(long evaluations) {
  json p = LongTuneProblem(evaluations);
  json isres = p["designs"].back();
  p["designs"].erase(p["designs"].size() - 1);
  p["designs"].push_back({{"name", "cobyla"}, {"method", "tune"}, {"algorithm", "LN_COBYLA"}, {"start", "given"},
                          {"start_K", {{0.5, 2.0}}}, {"max_evaluations", 300}});
  p["designs"].push_back(isres);
  return p;
}

std::string Submit(int port, const json& body, const std::map<std::string, std::string>& headers = {}) {
  const Http h = Request(port, "POST", "/api/v1/jobs", body.dump(), headers);
  if (h.status != 201) throw std::runtime_error("POST: " + std::to_string(h.status) + " " + h.body);
  return h.Json()["id"];
}

json Events(int port, const std::string& id, long after = 0) {
  return Request(port, "GET", "/api/v1/jobs/" + id + "/events?after=" + std::to_string(after)).Json();
}

void ExpectNoGaps(const json& events) {
  long expected = 1;
  for (const auto& e : events["events"]) EXPECT_EQ(e["sequence"].get<long>(), expected++);
}

// The result without what differs between two runs: provenance and wall times.
json Comparable(json j) {
  j.erase("provenance");
  std::function<void(json&)> strip = [&](json& x) {
    if (x.is_object()) {
      for (const char* k : {"wall_time_s", "wall_time_before_s"}) x.erase(k);
      for (auto& [k, v] : x.items()) strip(v);
    } else if (x.is_array()) {
      for (auto& v : x) strip(v);
    }
  };
  strip(j);
  return j;
}

TEST(ServiceApi, TuneJobRunsThroughTheJobLayerAndServesTheCliResult) {
  TempDir dir;
  ServerProcess server(dir.path + "/data", {"--workers", "2"});
  const int port = server.port();
  const std::string problem_path = dir.path + "/tracking.json";
  std::ofstream(problem_path) << FastTuneProblem().dump(2);
  std::ifstream in(problem_path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());

  const Http created = Request(port, "POST", "/api/v1/jobs",
                               json{{"problem", text}, {"problem_file", problem_path}, {"command", "tune"}}.dump());
  ASSERT_EQ(created.status, 201) << created.body;
  const std::string id = created.Json()["id"];
  EXPECT_EQ(created.Json()["status"], "queued");
  EXPECT_EQ(created.Json()["url"], "/api/v1/jobs/" + id);

  const json job = WaitFinished(port, id);
  ASSERT_EQ(job["status"], "succeeded") << job.dump();
  EXPECT_EQ(job["command"], "tune");
  EXPECT_EQ(job["problem_name"], "tracking");
  EXPECT_TRUE(job["created_at"].is_string() && job["started_at"].is_string() && job["finished_at"].is_string());
  ASSERT_EQ(job["progress"]["designs"].size(), 1u);
  EXPECT_EQ(job["progress"]["designs"][0]["name"], "cobyla");
  EXPECT_EQ(job["progress"]["designs"][0]["budget"], 300);
  EXPECT_TRUE(job["progress"]["designs"][0]["feasible"]);

  // The tuned gain is the closed-form optimum.
  Http result = Request(port, "GET", "/api/v1/jobs/" + id + "/result");
  ASSERT_EQ(result.status, 200);
  EXPECT_EQ(result.headers["content-type"], "application/json");
  const json doc = result.Json();
  json K;
  for (const auto& d : doc["designs"])
    if (d["name"] == "cobyla") K = d["K"];
  ASSERT_FALSE(K.is_null());
  EXPECT_NEAR(K[0][0].get<double>(), 1.0, kOptimumTolerance);
  EXPECT_NEAR(K[0][1].get<double>(), 1.0, kOptimumTolerance);

  // The same input through the CLI gives the same document apart from provenance and times.
  const auto cli = RunCommand(std::string(GAINTUNE_CLI) + " tune " + problem_path + " --quiet --out " + dir.path + "/cli");
  ASSERT_EQ(cli.code, 0) << cli.text;
  EXPECT_EQ(Comparable(ReadJsonFile(dir.path + "/cli/result.json")), Comparable(doc));

  // Events: numbered without gaps, from queued to finished.
  const json ev = Events(port, id);
  ExpectNoGaps(ev);
  std::vector<std::string> kinds;
  for (const auto& e : ev["events"]) kinds.push_back(e["kind"]);
  ASSERT_GE(kinds.size(), 5u);
  EXPECT_EQ(kinds.front(), "job_queued");
  EXPECT_EQ(kinds[1], "job_started");
  EXPECT_EQ(kinds.back(), "job_finished");
  EXPECT_NE(std::find(kinds.begin(), kinds.end(), "artifacts_written"), kinds.end());
  EXPECT_EQ(Events(port, id, ev["last_sequence"])["events"].size(), 0u);

  // Artifacts with their content types; a path that leaves the job's folder is 404.
  const json arts = Request(port, "GET", "/api/v1/jobs/" + id + "/artifacts").Json();
  std::set<std::string> paths;
  for (const auto& a : arts["artifacts"]) paths.insert(a["path"].get<std::string>());
  EXPECT_TRUE(paths.count("result.json"));
  EXPECT_TRUE(paths.count("csv/cobyla__step.csv"));
  Http csv = Request(port, "GET", "/api/v1/jobs/" + id + "/artifacts/csv/cobyla__step.csv");
  EXPECT_EQ(csv.status, 200);
  EXPECT_EQ(csv.headers["content-type"], "text/csv; charset=utf-8");
  EXPECT_EQ(csv.body.compare(0, 4, "t_s,"), 0);
  for (const char* bad : {"/artifacts/../result.json", "/artifacts/csv/../../x", "/artifacts/%2e%2e/result.json",
                          "/artifacts//etc/passwd"}) {
    const Http h = Request(port, "GET", "/api/v1/jobs/" + id + bad);
    EXPECT_EQ(h.status, 404) << bad;
    EXPECT_TRUE(h.Json().contains("error")) << bad;
  }

  // The firmware export of the tuned design, taken from the job (no problem text, no K in the
  // request): byte for byte the CLI's export of the same result file.
  std::filesystem::create_directories(dir.path + "/fetched");
  std::ofstream(dir.path + "/fetched/result.json") << result.body;
  const json export_options = {{"design", "cobyla"}, {"sample_time_s", 0.01}};
  const std::string export_id = Submit(port, {{"command", "export"}, {"from_job", id}, {"options", export_options}});
  const json exported = WaitFinished(port, export_id);
  ASSERT_EQ(exported["status"], "succeeded") << exported.dump();
  const auto cli_export = RunCommand(std::string(GAINTUNE_CLI) + " export " + dir.path +
                                     "/fetched/result.json --design cobyla --target c --sample-time 0.01 --out " +
                                     dir.path + "/cli_export");
  ASSERT_EQ(cli_export.code, 0) << cli_export.text;
  int compared = 0;
  for (const auto& f : std::filesystem::directory_iterator(dir.path + "/cli_export")) {
    const std::string name = f.path().filename().string();
    if (name.front() == '.') continue;
    const Http art = Request(port, "GET", "/api/v1/jobs/" + export_id + "/artifacts/" + name);
    ASSERT_EQ(art.status, 200) << name;
    std::ifstream cf(f.path());
    const std::string cli_text((std::istreambuf_iterator<char>(cf)), std::istreambuf_iterator<char>());
    if (name.size() > 5 && name.compare(name.size() - 5, 5, ".json") == 0)
      EXPECT_EQ(Comparable(json::parse(art.body)), Comparable(json::parse(cli_text))) << name;
    else
      EXPECT_EQ(art.body, cli_text) << name;
    ++compared;
  }
  EXPECT_GE(compared, 4);  // .h, .c, _vectors.h, _test_main.c, .json
  // Refused with the JSON path, nothing stored: a job that does not exist, a design it does not
  // have, a problem and from_job together, a job with no designs to export.
  const long jobs_before = Request(port, "GET", "/api/v1/jobs").Json()["jobs"].size();
  for (const auto& [body, path, words] : std::vector<std::tuple<json, std::string, std::string>>{
           {{{"command", "export"}, {"from_job", "0000000000000000"}, {"options", export_options}}, "/from_job", "no such job"},
           {{{"command", "export"}, {"from_job", id}, {"options", {{"design", "nope"}, {"sample_time_s", 0.01}}}},
            "/options/design", "no such design"},
           {{{"command", "export"}, {"from_job", id}, {"problem", text}, {"options", export_options}}, "/problem", "not both"},
           {{{"command", "export"}, {"from_job", export_id}, {"options", export_options}}, "/from_job", "no designs"},
           {{{"command", "tune"}, {"from_job", id}}, "/from_job", "only an export"}}) {
    const Http h = Request(port, "POST", "/api/v1/jobs", body.dump());
    EXPECT_EQ(h.status, 400) << body.dump() << h.body;
    EXPECT_EQ(h.Json()["path"], path) << h.body;
    EXPECT_NE(h.Json()["error"].get<std::string>().find(words), std::string::npos) << h.body;
  }
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs").Json()["jobs"].size(), jobs_before);

  // A finished job cannot be cancelled; it can be deleted, with its artifacts.
  EXPECT_EQ(Request(port, "POST", "/api/v1/jobs/" + id + "/cancel").status, 409);
  EXPECT_EQ(Request(port, "DELETE", "/api/v1/jobs/" + id).status, 200);
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs/" + id).status, 404);
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs/" + id + "/artifacts/result.json").status, 404);
}

TEST(ServiceApi, RefusesBadRequestsWithJsonErrorsAndStoresNothing) {
  TempDir dir;
  ServerProcess server(dir.path + "/data", {"--max-body-bytes", "100000", "--max-evaluations", "1000"});
  const int port = server.port();
  const auto post = [&](const std::string& body) { return Request(port, "POST", "/api/v1/jobs", body); };

  json bad = FastTuneProblem();
  bad["plant"]["A"] = {{0, 1}};
  Http h = post(json{{"problem", bad}}.dump());
  EXPECT_EQ(h.status, 400) << h.body;
  EXPECT_EQ(h.Json()["path"].get<std::string>().rfind("/plant", 0), 0u) << h.body;

  json unknown_design = {{"problem", FastTuneProblem()}, {"designs", {"nope"}}};
  h = post(unknown_design.dump());
  EXPECT_EQ(h.status, 400) << h.body;
  EXPECT_NE(h.Json()["error"].get<std::string>().find("nope"), std::string::npos);

  h = post(json{{"problem", FastTuneProblem()}, {"command", "optimise"}}.dump());
  EXPECT_EQ(h.status, 400);
  EXPECT_EQ(h.Json()["path"], "/command");
  EXPECT_NE(h.Json()["error"].get<std::string>().find("tune"), std::string::npos);  // lists the valid ones

  h = post("{\"problem\": ");
  EXPECT_EQ(h.status, 400);
  EXPECT_NE(h.Json()["error"].get<std::string>().find("malformed JSON"), std::string::npos);

  h = post(json{{"problem", FastTuneProblem()}, {"colour", "red"}}.dump());
  EXPECT_EQ(h.status, 400);
  EXPECT_EQ(h.Json()["path"], "/colour");

  json csv = FastTuneProblem();
  csv["scenarios"][0]["input"] = {{"type", "csv"}, {"file", "/etc/passwd"}};
  h = post(json{{"problem", csv}}.dump());
  EXPECT_EQ(h.status, 400);
  EXPECT_NE(h.Json()["error"].get<std::string>().find("CSV"), std::string::npos);

  json big_budget = FastTuneProblem();
  big_budget["designs"][1]["max_evaluations"] = 5000;
  h = post(json{{"problem", big_budget}}.dump());
  EXPECT_EQ(h.status, 400);
  EXPECT_EQ(h.Json()["path"], "/designs/1/max_evaluations");

  h = post(std::string(200000, ' '));
  EXPECT_EQ(h.status, 413);
  EXPECT_TRUE(h.Json().contains("error"));

  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs/0123456789abcdef").status, 404);
  EXPECT_EQ(Request(port, "GET", "/api/v1/nothing").status, 404);
  EXPECT_EQ(Request(port, "PUT", "/api/v1/jobs").status, 405);
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs?status=done").status, 400);
  EXPECT_EQ(RawHttp(port, "NOT HTTP\r\n\r\n").status, 400);

  // Nothing was stored.
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs").Json()["jobs"].size(), 0u);
}

TEST(ServiceApi, IdempotencyKeyPagingCancelAndMetrics) {
  TempDir dir;
  ServerProcess server(dir.path + "/data", {"--workers", "1"});
  const int port = server.port();
  const json body = {{"problem", FastTuneProblem()}, {"command", "simulate"}};
  const std::string a = Submit(port, body, {{"Idempotency-Key", "k-1"}});
  const Http again = Request(port, "POST", "/api/v1/jobs", body.dump(), {{"Idempotency-Key", "k-1"}});
  EXPECT_EQ(again.status, 200);
  EXPECT_EQ(again.Json()["id"], a);
  // A long job, then one queued behind it (one worker) that is cancelled before it runs.
  const std::string b = Submit(port, {{"problem", LongTuneProblem(200000)}});
  const std::string c = Submit(port, body);
  EXPECT_EQ(Request(port, "POST", "/api/v1/jobs/" + c + "/cancel").status, 202);
  EXPECT_EQ(WaitFinished(port, c)["status"], "cancelled");
  // Cancel the running one: it ends cancelled, its events say so.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (Request(port, "GET", "/api/v1/jobs/" + b).Json()["status"] != "running" &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(Request(port, "POST", "/api/v1/jobs/" + b + "/cancel").status, 202);
  EXPECT_EQ(WaitFinished(port, b)["status"], "cancelled");
  EXPECT_EQ(WaitFinished(port, a)["status"], "succeeded");

  // Newest first, paged by `after`.
  const json p1 = Request(port, "GET", "/api/v1/jobs?limit=2").Json();
  ASSERT_EQ(p1["jobs"].size(), 2u);
  EXPECT_EQ(p1["jobs"][0]["id"], c);
  EXPECT_EQ(p1["jobs"][1]["id"], b);
  const json p2 = Request(port, "GET", "/api/v1/jobs?limit=2&after=" + p1["next_after"].get<std::string>()).Json();
  ASSERT_EQ(p2["jobs"].size(), 1u);
  EXPECT_EQ(p2["jobs"][0]["id"], a);
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs?status=cancelled").Json()["jobs"].size(), 2u);

  // Long poll: a finished job answers at once; events of a finished job end with job_finished.
  const auto t0 = std::chrono::steady_clock::now();
  const json ev = Request(port, "GET", "/api/v1/jobs/" + a + "/events?after=1000&wait_s=5").Json();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 2.0);
  EXPECT_EQ(ev["events"].size(), 0u);

  Http m = Request(port, "GET", "/metrics");
  EXPECT_EQ(m.status, 200);
  EXPECT_EQ(m.headers["content-type"].rfind("text/plain", 0), 0u);
  for (const char* line : {"gaintune_jobs{status=\"succeeded\"} 1", "gaintune_jobs{status=\"cancelled\"} 2",
                           "gaintune_queue_length 0", "gaintune_http_request_duration_seconds_bucket{le=\"+Inf\"}",
                           "gaintune_evaluations_per_second", "gaintune_evaluations_total"})
    EXPECT_NE(m.body.find(line), std::string::npos) << line << "\n" << m.body;
  EXPECT_EQ(Request(port, "GET", "/healthz").Json()["status"], "ok");
}

TEST(ServiceAuth, TokenGuardsEveryRouteButHealthz) {
  TempDir dir;
  const std::string token = "s3cret-token-0123456789";
  std::ofstream(dir.path + "/token") << token << "\n";
  ServerProcess server(dir.path + "/data", {"--token-file", dir.path + "/token"});
  const int port = server.port();
  EXPECT_EQ(Request(port, "GET", "/healthz").status, 200);
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs").status, 401);
  EXPECT_EQ(Request(port, "GET", "/metrics").status, 401);
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs", "", {{"Authorization", "Bearer wrong"}}).status, 401);
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs", "", {{"Authorization", "Bearer " + token + "x"}}).status, 401);
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs", "", {{"Authorization", "Bearer " + token}}).status, 200);
  EXPECT_EQ(Request(port, "POST", "/api/v1/jobs", "{}").status, 401);
  // Off loopback without a token: refused (exit 2) before listening.
  const auto r = RunCommand(std::string(GAINTUNE_CLI) + " serve --listen 0.0.0.0:0 --data " + dir.path + "/d2");
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_NE(r.text.find("token"), std::string::npos) << r.text;
}

TEST(ServiceOpenApi, DocumentListsExactlyTheRoutesAndEveryRouteAnswers) {
  TempDir dir;
  ServerProcess server(dir.path + "/data");
  const int port = server.port();
  const Http h = Request(port, "GET", "/api/v1/openapi.json");
  ASSERT_EQ(h.status, 200);
  const json doc = h.Json();
  EXPECT_EQ(doc["openapi"].get<std::string>().rfind("3.", 0), 0u);
  std::set<std::pair<std::string, std::string>> documented, served;
  for (const auto& [path, item] : doc["paths"].items())
    for (const auto& [method, op] : item.items())
      if (method != "parameters") {
        std::string m = method;
        for (auto& ch : m) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
        documented.insert({m, path});
      }
  for (const auto& r : service::Routes()) served.insert({r.method, r.path});
  EXPECT_EQ(documented, served);
  // Every route exists on the server: with an unknown job id it says "no job", never "no such route" or 405.
  for (const auto& [method, path] : served) {
    std::string target = path;
    for (const auto& [from, to] : std::vector<std::pair<std::string, std::string>>{{"{id}", "ffffffffffffffff"},
                                                                                  {"{path}", "result.json"}}) {
      const size_t at = target.find(from);
      if (at != std::string::npos) target.replace(at, from.size(), to);
    }
    const Http r = Request(port, method, target, method == "POST" ? "{}" : "");
    EXPECT_NE(r.status, 405) << method << " " << target;
    if (r.status == 404) {
      EXPECT_EQ(r.Json()["error"].get<std::string>().rfind("no job", 0), 0u) << method << " " << target;
    }
  }
}

TEST(ServiceDurability, KillNineKeepsFinishedJobsAndResumesTheRunningOneFromItsCheckpoint) {
  TempDir dir;
  const std::string data = dir.path + "/data";
  // A checkpoint every 0.2 s: the kill comes early in the ISRES run (its 60 000 evaluations take
  // about a second in a release build, so a 1 s interval found it nearly done).
  const std::vector<std::string> args = {"--workers", "1", "--checkpoint-interval", "0.2"};
  std::string done, running, done_result;
  json cobyla_finished;
  {
    ServerProcess server(data, args);
    const int port = server.port();
    done = Submit(port, {{"problem", FastTuneProblem()}});
    ASSERT_EQ(WaitFinished(port, done)["status"], "succeeded");
    done_result = Request(port, "GET", "/api/v1/jobs/" + done + "/result").body;
    running = Submit(port, {{"problem", FinishedThenLongTuneProblem(60000)}});
    // Wait for a stored checkpoint of the ISRES run (COBYLA has finished by then), then kill -9.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    bool checkpointed = false;
    while (!checkpointed && std::chrono::steady_clock::now() < deadline) {
      const json ev = Events(port, running);  // kept: a range-for over a temporary's member would dangle
      for (const auto& e : ev["events"]) {
        if (e["kind"] == "design_finished" && e["design"] == "cobyla") cobyla_finished = e;
        if (e["kind"] == "checkpoint_saved")
          for (const auto& c : e["checkpoints"]) checkpointed |= c["design"] == "isres";
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_TRUE(checkpointed) << server.Log();
    server.Kill();
  }
  ASSERT_FALSE(cobyla_finished.is_null());
  ServerProcess server(data, args);
  const int port = server.port();
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs/" + done).Json()["status"], "succeeded");
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs/" + done + "/result").body, done_result);
  // The rest of the 60 000 ISRES evaluations: seconds in a release build, a minute or more under
  // ThreadSanitizer.
  const json job = WaitFinished(port, running, 300);
  ASSERT_EQ(job["status"], "succeeded") << job.dump() << server.Log();
  EXPECT_EQ(job["attempts"], 2);
  const json ev = Events(port, running);
  ExpectNoGaps(ev);
  bool requeued = false, resumed = false;
  for (const auto& e : ev["events"]) {
    requeued |= e["kind"] == "job_requeued";
    if (e["kind"] == "job_resumed") resumed = e["from_checkpoint"].get<bool>();
  }
  EXPECT_TRUE(requeued);
  EXPECT_TRUE(resumed);
  // The result says the tuner resumed, and it spent its budget once (checkpoint + rest).
  const json doc = Request(port, "GET", "/api/v1/jobs/" + running + "/result").Json();
  for (const auto& d : doc["designs"])
    if (d["name"] == "isres") {
      ASSERT_TRUE(d["tuning"].contains("resumed_from")) << d["tuning"].dump();
      // The budget is spent once (checkpoint + rest), never more. ISRES may end a few
      // evaluations early on a tolerance, depending on where the checkpoint stood.
      EXPECT_LE(d["tuning"]["evaluations"].get<long>(), 60000);
      EXPECT_GT(d["tuning"]["evaluations"].get<long>(), d["tuning"]["resumed_from"]["evaluations"].get<long>());
    }
  // The tuner that had finished before the crash is not run again: reported as it ended.
  bool saw_cobyla = false;
  for (const auto& d : doc["designs"])
    if (d["name"] == "cobyla") {
      saw_cobyla = true;
      ASSERT_TRUE(d["tuning"].contains("resumed_from")) << d["tuning"].dump();
      EXPECT_EQ(d["tuning"]["evaluations"], cobyla_finished["evaluations"]);
      EXPECT_EQ(d["tuning"]["resumed_from"]["evaluations"], cobyla_finished["evaluations"]);
      EXPECT_EQ(d["tuning"]["status"], cobyla_finished["status"]);
      // The same best point evaluated again: the same objective, bit for bit.
      EXPECT_EQ(d["tuning"]["checkpoint"]["objective"].get<double>(), cobyla_finished["best_objective"].get<double>());
    }
  EXPECT_TRUE(saw_cobyla);
  long cobyla_progress_after_restart = 0;
  bool after_restart = false;
  for (const auto& e : ev["events"]) {
    after_restart |= e["kind"] == "job_resumed";
    if (after_restart && e["kind"] == "tuner_progress" && e["design"] == "cobyla") ++cobyla_progress_after_restart;
  }
  EXPECT_EQ(cobyla_progress_after_restart, 0);
  // Nothing duplicated.
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs").Json()["jobs"].size(), 2u);
}

// A data folder on a full file system (a 4 MiB tmpfs in a mount namespace of the server's own,
// made by unshare as an unprivileged user): a job whose outputs do not fit fails with the
// system's message, stores no artifact, and the store stays consistent: the server keeps
// serving, the failed job can be deleted, and then a small job succeeds in the freed space.
TEST(ServiceDurability, DiskFullFailsTheJobWithItsMessageAndTheStoreStaysConsistent) {
  TempDir dir;
  const std::string mnt = dir.path + "/small";
  std::filesystem::create_directories(mnt);
  const std::vector<std::string> wrapper = {
      "/usr/bin/unshare", "--user", "--map-root-user", "--mount", "/bin/sh", "-c",
      "mount -t tmpfs -o size=4m tmpfs \"$0\" && exec \"$@\"", mnt};
  if (RunCommand("/usr/bin/unshare --user --map-root-user --mount /bin/sh -c 'mount -t tmpfs -o size=1m tmpfs " +
                 mnt + "'").code != 0)
    GTEST_SKIP() << "unprivileged user and mount namespaces are not available here (unshare -U -m)";
  ServerProcess server(mnt + "/data", {"--workers", "1"}, wrapper);
  const int port = server.port();
  // 40 s at a 0.1 ms output step: CSV and plots of tens of MiB.
  json big = TrackingProblem();
  big["simulation"]["output_step_s"] = 0.0001;
  const std::string id = Submit(port, {{"problem", big}, {"command", "simulate"}});
  const json job = WaitFinished(port, id, 120);
  ASSERT_EQ(job["status"], "failed") << job.dump() << server.Log();
  const std::string error = job["error"];
  EXPECT_TRUE(error.find("No space left on device") != std::string::npos ||
              error.find("database or disk is full") != std::string::npos)
      << error;
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs/" + id + "/artifacts").Json()["artifacts"].size(), 0u);
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs/" + id + "/result").status, 404);
  const json ev = Events(port, id);
  ExpectNoGaps(ev);
  EXPECT_EQ(ev["events"].back()["kind"], "job_failed") << ev.dump();
  EXPECT_EQ(Request(port, "GET", "/healthz").status, 200);
  EXPECT_EQ(Request(port, "DELETE", "/api/v1/jobs/" + id).status, 200);
  json small = TrackingProblem();
  small["simulation"]["output_step_s"] = 0.05;
  const std::string ok = Submit(port, {{"problem", small}, {"command", "simulate"}});
  const json done = WaitFinished(port, ok, 60);
  EXPECT_EQ(done["status"], "succeeded") << done.dump() << server.Log();
  EXPECT_EQ(Request(port, "GET", "/api/v1/jobs/" + ok + "/result").status, 200);
  const json list = Request(port, "GET", "/api/v1/jobs").Json();
  ASSERT_EQ(list["jobs"].size(), 1u);
  EXPECT_EQ(list["jobs"][0]["id"], ok);
}

// --store postgresql://...: the same service on a PostgreSQL database (a fresh one on the server
// that GAINTUNE_TEST_POSTGRES_URI names; .ci/run starts a throw-away cluster). The job and its
// result live in the database: a server started after a kill -9 with another data folder serves
// them unchanged.
TEST(ServiceStore, PostgresStoreRunsAJobAndKeepsItAcrossARestart) {
  const char* base = std::getenv("GAINTUNE_TEST_POSTGRES_URI");
  if (!base || !*base)
    GTEST_SKIP() << "GAINTUNE_TEST_POSTGRES_URI is not set (eval \"$(bash tests/store/pg_cluster.sh start)\")";
  const std::string admin = base;
  std::random_device rd;
  const std::string db = "gt_service_" + std::to_string(rd()) + std::to_string(rd());
  const std::string uri = admin.substr(0, admin.rfind('/') + 1) + db;
  const auto created = RunCommand("psql '" + admin + "' -v ON_ERROR_STOP=1 -qc 'CREATE DATABASE " + db + "'");
  ASSERT_EQ(created.code, 0) << created.text;
  TempDir dir;
  std::string id, result;
  {
    ServerProcess server(dir.path + "/data1", {"--store", uri, "--workers", "1"});
    const int port = server.port();
    id = Submit(port, {{"problem", FastTuneProblem()}});
    const json job = WaitFinished(port, id);
    ASSERT_EQ(job["status"], "succeeded") << job.dump() << server.Log();
    const Http r = Request(port, "GET", "/api/v1/jobs/" + id + "/result");
    ASSERT_EQ(r.status, 200);
    result = r.body;
    const json doc = r.Json();  // kept: a range-for over a temporary's member would dangle
    for (const auto& d : doc["designs"])
      if (d["name"] == "cobyla") {
        EXPECT_NEAR(d["K"][0][0].get<double>(), 1.0, kOptimumTolerance);
        EXPECT_NEAR(d["K"][0][1].get<double>(), 1.0, kOptimumTolerance);
      }
    server.Kill();
  }
  {
    ServerProcess server(dir.path + "/data2", {"--store", uri, "--workers", "1"});
    const int port = server.port();
    EXPECT_EQ(Request(port, "GET", "/api/v1/jobs/" + id).Json()["status"], "succeeded");
    EXPECT_EQ(Request(port, "GET", "/api/v1/jobs/" + id + "/result").body, result);
    const json ev = Events(port, id);
    ExpectNoGaps(ev);
    EXPECT_EQ(ev["events"].back()["kind"], "job_finished");
    EXPECT_EQ(Request(port, "GET", "/api/v1/jobs").Json()["jobs"].size(), 1u);
  }
  // A store URI that is neither: refused before listening (exit 2) with the rule.
  const auto bad = RunCommand(std::string(GAINTUNE_CLI) + " serve --listen 127.0.0.1:0 --data " + dir.path +
                              "/d3 --store mysql://x");
  EXPECT_EQ(bad.code, 2) << bad.text;
  EXPECT_NE(bad.text.find("postgresql://"), std::string::npos) << bad.text;
  RunCommand("psql '" + admin + "' -qc 'DROP DATABASE " + db + " WITH (FORCE)'");
}

TEST(ServiceDurability, SigtermCheckpointsAndRequeuesTheRunningJob) {
  TempDir dir;
  const std::string data = dir.path + "/data";
  std::string id;
  {
    ServerProcess server(data, {"--workers", "1", "--checkpoint-interval", "0"});
    const int port = server.port();
    id = Submit(port, {{"problem", LongTuneProblem(200000)}});
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    bool tuning = false;
    while (!tuning && std::chrono::steady_clock::now() < deadline) {
      const json ev = Events(port, id);
      for (const auto& e : ev["events"]) tuning |= e["kind"] == "tuner_progress";
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_TRUE(tuning) << Events(port, id).dump() << server.Log();
    EXPECT_EQ(server.Terminate(), 0) << server.Log();
  }
  ServerProcess server(data, {"--workers", "1"});
  const int port = server.port();
  bool saved = false, requeued = false;
  const json ev = Events(port, id);
  for (const auto& e : ev["events"]) {
    saved |= e["kind"] == "checkpoint_saved";
    requeued |= e["kind"] == "job_requeued";
  }
  EXPECT_TRUE(saved);
  EXPECT_TRUE(requeued);
  EXPECT_EQ(Request(port, "POST", "/api/v1/jobs/" + id + "/cancel").status, 202);
  EXPECT_EQ(WaitFinished(port, id)["status"], "cancelled");
}

TEST(ServiceCli, SubmitWaitAndFetch) {
  TempDir dir;
  ServerProcess server(dir.path + "/data");
  const std::string problem = dir.path + "/tracking.json";
  std::ofstream(problem) << FastTuneProblem().dump(2);
  const std::string cli = std::string(GAINTUNE_CLI);
  const auto r = RunCommand(cli + " submit " + problem + " --server " + server.url() + " --wait --quiet");
  ASSERT_EQ(r.code, 0) << r.text;
  const std::string id = r.text.substr(r.text.rfind('\n', r.text.size() - 2) + 1, 16);
  const auto f = RunCommand(cli + " fetch " + id + " --server " + server.url() + " --out " + dir.path + "/got");
  ASSERT_EQ(f.code, 0) << f.text;
  EXPECT_EQ(ReadJsonFile(dir.path + "/got/result.json"),
            json::parse(Request(server.port(), "GET", "/api/v1/jobs/" + id + "/result").body));
  EXPECT_TRUE(std::filesystem::exists(dir.path + "/got/csv/cobyla__step.csv"));
  // Refused input: exit 2 with the server's message.
  json bad = FastTuneProblem();
  bad["plant"]["A"] = {{0, 1}};
  std::ofstream(dir.path + "/bad.json") << bad.dump();
  const auto b = RunCommand(cli + " submit " + dir.path + "/bad.json --server " + server.url());
  EXPECT_EQ(b.code, 2) << b.text;
  EXPECT_NE(b.text.find("/plant"), std::string::npos) << b.text;
}

}  // namespace
}  // namespace gaintune::testing
