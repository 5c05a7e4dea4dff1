// gaintune submit PROBLEM --server URL [--command tune] [--design NAME]... [--wait]
// gaintune fetch ID --server URL --out DIR
// Clients of gaintune serve. submit prints the job id; with --wait it follows the job's events
// (a progress line on stderr) and exits with its outcome: 0 succeeded, 2 refused input,
// 1 failed, 130 cancelled. fetch downloads a job's result and artifacts into a folder (all or
// nothing, like every output set).
#include <cmath>
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "cli/common.h"
#include "gaintune/io/output_sink.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/service/client.h"

namespace gaintune::cli {
namespace {

using nlohmann::json;

// The long poll of --wait asks for events this long at a time [s].
constexpr double kWaitPoll_s = 10;

std::string ReadTokenFile(const std::string& path) {
  if (path.empty()) return "";
  std::string t = io::ReadTextFileGuarded(path, "token file", 4096);
  const size_t nl = t.find('\n');
  if (nl != std::string::npos) t.resize(nl);
  while (!t.empty() && (t.back() == '\r' || t.back() == ' ')) t.pop_back();
  return t;
}

json ParseAnswer(const service::HttpResponse& r, const std::string& what) {
  json j = json::parse(r.body, nullptr, false);
  if (j.is_discarded()) throw std::runtime_error(what + ": the server answered " + std::to_string(r.status) + " with no JSON");
  return j;
}

// GET that must succeed; else the server's error message.
json GetJson(const std::string& server, const std::string& target, const std::string& token) {
  const auto r = service::HttpCall(server, "GET", target, "", token);
  json j = ParseAnswer(r, "GET " + target);
  if (r.status != 200)
    throw std::runtime_error("GET " + target + ": " + std::to_string(r.status) + " " + j.value("error", std::string()));
  return j;
}

int Follow(const std::string& server, const std::string& id, const std::string& token, bool quiet) {
  long after = 0;
  bool drawn = false;
  for (;;) {
    const json ev = GetJson(server, "/api/v1/jobs/" + id + "/events?after=" + std::to_string(after) +
                                        "&wait_s=" + std::to_string(static_cast<int>(kWaitPoll_s)),
                            token);
    for (const auto& e : ev["events"]) {
      after = e["sequence"].get<long>();
      const std::string kind = e.value("kind", "");
      if (quiet) continue;
      if (kind == "tuner_progress") {
        const double best = e["best_objective"].is_number() ? e["best_objective"].get<double>() : NAN;
        std::fprintf(stderr, "\r%s: %ld/%ld evaluations, best %.6g%s   ", e.value("design", "").c_str(),
                     e.value("evaluations", 0L), e.value("budget", 0L), best,
                     e.value("feasible", false) ? " (feasible)" : " (infeasible)");
        drawn = true;
        continue;
      }
      if (drawn) std::fprintf(stderr, "\r%80s\r", "");
      drawn = false;
      if (kind == "design_finished" || kind == "job_finished" || kind == "job_failed" || kind == "job_resumed" ||
          kind == "job_requeued" || kind == "checkpoint_saved") {
        std::cerr << kind;
        if (e.contains("design")) std::cerr << " " << e["design"].get<std::string>();
        if (e.contains("status")) std::cerr << " " << e["status"].get<std::string>();
        if (e.contains("message") && !e["message"].get<std::string>().empty())
          std::cerr << ": " << e["message"].get<std::string>();
        std::cerr << "\n";
      }
    }
    const std::string status = ev.value("status", "");
    if ((status == "succeeded" || status == "failed" || status == "cancelled") && ev["events"].empty()) {
      if (drawn) std::fprintf(stderr, "\r%80s\r", "");
      const json job = GetJson(server, "/api/v1/jobs/" + id, token);
      std::cout << id << " " << status << "\n";
      if (status == "succeeded") return kExitOk;
      std::cerr << "job " << id << " " << status << ": " << job.value("error", std::string()) << "\n";
      return status == "cancelled" ? kExitInterrupted : kExitInternal;
    }
  }
}

}  // namespace

void AddSubmitCommand(CLI::App& app, std::vector<Command>& commands) {
  struct Args {
    std::string problem, server = "http://127.0.0.1:8080", command = "tune", token_file, key;
    std::vector<std::string> designs;
    bool wait = false, quiet = false;
  };
  auto a = std::make_shared<Args>();
  auto* sub = app.add_subcommand("submit", "Submit a problem to a gaintune server as a job; print its id (exit codes "
                                           "with --wait: 0 succeeded, 2 refused, 1 failed, 130 cancelled)");
  sub->add_option("PROBLEM", a->problem, "problem file (JSON)")->required();
  sub->add_option("--server", a->server, "server URL")->capture_default_str();
  sub->add_option("--command", a->command, "simulate, tune or bench")->capture_default_str();
  sub->add_option("--design", a->designs, "design to run (repeatable; default: all)");
  sub->add_option("--token-file", a->token_file, "file whose first line is the server's bearer token");
  sub->add_option("--idempotency-key", a->key, "a retried submit with the same key returns the first job");
  sub->add_flag("--wait", a->wait, "follow the job until it ends; exit with its outcome");
  sub->add_flag("--quiet", a->quiet, "with --wait: no progress on stderr");
  commands.push_back({sub, [a]() {
    std::string text;
    try {
      text = io::ReadTextFileGuarded(a->problem, "problem file", io::kMaxProblemFileBytes);
    } catch (const std::runtime_error& e) {
      throw BadInput(e.what());
    }
    const std::string token = ReadTokenFile(a->token_file);
    json body = {{"problem", text}, {"problem_file", a->problem}, {"command", a->command}};
    if (!a->designs.empty()) body["designs"] = a->designs;
    std::map<std::string, std::string> headers;
    if (!a->key.empty()) headers["Idempotency-Key"] = a->key;
    const auto r = service::HttpCall(a->server, "POST", "/api/v1/jobs", body.dump(), token, headers);
    const json j = ParseAnswer(r, "POST /api/v1/jobs");
    if (r.status == 400 || r.status == 413) throw BadInput(a->problem + ": " + j.value("error", std::string()));
    if (r.status != 201 && r.status != 200)
      throw std::runtime_error("POST /api/v1/jobs: " + std::to_string(r.status) + " " + j.value("error", std::string()));
    const std::string id = j.at("id").get<std::string>();
    if (!a->wait) {
      std::cout << id << "\n";
      return kExitOk;
    }
    std::cerr << "job " << id << " " << j.value("status", "") << "\n";
    return Follow(a->server, id, token, a->quiet);
  }});
}

void AddFetchCommand(CLI::App& app, std::vector<Command>& commands) {
  struct Args {
    std::string id, server = "http://127.0.0.1:8080", out_dir, token_file;
  };
  auto a = std::make_shared<Args>();
  auto* sub = app.add_subcommand("fetch", "Download a finished job's result and artifacts from a gaintune server");
  sub->add_option("ID", a->id, "job id")->required();
  sub->add_option("--server", a->server, "server URL")->capture_default_str();
  sub->add_option("--out", a->out_dir, "output folder")->required();
  sub->add_option("--token-file", a->token_file, "file whose first line is the server's bearer token");
  commands.push_back({sub, [a]() {
    const std::string token = ReadTokenFile(a->token_file);
    const auto jr = service::HttpCall(a->server, "GET", "/api/v1/jobs/" + a->id, "", token);
    if (jr.status == 404) throw BadInput("no job " + a->id + " on " + a->server);
    const json job = ParseAnswer(jr, "GET job");
    if (jr.status != 200) throw std::runtime_error("GET job: " + job.value("error", std::string()));
    const std::string status = job.value("status", "");
    if (status == "queued" || status == "running") throw BadInput("job " + a->id + " is " + status + ": nothing to fetch yet");
    const json list = GetJson(a->server, "/api/v1/jobs/" + a->id + "/artifacts", token);
    io::FolderSink sink(a->out_dir);
    try {
      sink.Begin();
    } catch (const io::OutputError& e) {
      throw BadInput(e.what());
    }
    long long bytes = 0;
    for (const auto& f : list["artifacts"]) {
      const std::string path = f.at("path").get<std::string>();
      const auto r = service::HttpCall(a->server, "GET", "/api/v1/jobs/" + a->id + "/artifacts/" + path, "", token);
      if (r.status != 200) {
        sink.Abort();
        throw std::runtime_error("GET artifact " + path + ": " + std::to_string(r.status));
      }
      sink.Put(path, r.body);
      bytes += static_cast<long long>(r.body.size());
    }
    sink.Commit();
    std::cout << "wrote " << list["artifacts"].size() << " files (" << bytes << " bytes) of job " << a->id << " ("
              << status << ") to " << a->out_dir << "\n";
    return status == "succeeded" ? kExitOk : (status == "cancelled" ? kExitInterrupted : kExitInternal);
  }});
}

}  // namespace gaintune::cli
