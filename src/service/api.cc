#include "service/api.h"

#include <cmath>
#include <ctime>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "gaintune/io/output_sink.h"
#include "gaintune/io/result_reader.h"
#include "service/job_request.h"
#include "service/openapi.h"
#include "service/web_assets.h"

namespace gaintune::service {

using nlohmann::json;

namespace {

// Paging of GET /api/v1/jobs.
constexpr int kDefaultListLimit = 50;
constexpr int kMaxListLimit = 500;
// Events per answer of GET .../events.
constexpr int kMaxEventsPerAnswer = 1000;

ApiResponse Json(int status, const json& j) {
  ApiResponse r;
  r.status = status;
  r.body = j.dump();
  return r;
}

ApiResponse Error(int status, const std::string& message, const std::string& path = "") {
  json j = {{"error", message}};
  if (!path.empty()) j["path"] = path;
  return Json(status, j);
}

json Time(double unix_s) {
  if (unix_s <= 0) return nullptr;
  const std::time_t t = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[80];
  const int ms = static_cast<int>(std::lround((unix_s - std::floor(unix_s)) * 1000)) % 1000;
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday,
                tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return buf;
}

json JobJson(const store::JobRecord& r) {
  json j = {{"id", r.id},
            {"status", ToString(r.state)},
            {"command", r.command},
            {"problem_name", r.problem_name},
            {"created_at", Time(r.created_at)},
            {"started_at", Time(r.started_at)},
            {"finished_at", Time(r.finished_at)},
            {"attempts", r.attempts},
            {"url", "/api/v1/jobs/" + r.id}};
  json progress = json::parse(r.progress_json.empty() ? "{\"designs\":[]}" : r.progress_json, nullptr, false);
  j["progress"] = progress.is_discarded() ? json{{"designs", json::array()}} : progress;
  if (!r.error.empty()) j["error"] = r.error;
  if (r.state == store::JobState::kSucceeded && !r.document_name.empty()) {
    j["result_url"] = "/api/v1/jobs/" + r.id + "/result";
    j["document_name"] = r.document_name;
  }
  return j;
}

std::string ContentTypeOf(const std::string& path) {
  const auto ext = std::filesystem::path(path).extension().string();
  if (ext == ".json") return "application/json";
  if (ext == ".csv") return "text/csv; charset=utf-8";
  if (ext == ".png") return "image/png";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".md") return "text/markdown; charset=utf-8";
  if (ext == ".txt") return "text/plain; charset=utf-8";
  if (ext == ".c" || ext == ".h") return "text/x-c; charset=utf-8";
  return "application/octet-stream";
}

std::vector<std::string> Split(const std::string& path) {
  std::vector<std::string> out;
  size_t i = 1;
  while (i <= path.size()) {
    const size_t j = path.find('/', i);
    out.push_back(path.substr(i, j == std::string::npos ? std::string::npos : j - i));
    if (j == std::string::npos) break;
    i = j + 1;
  }
  return out;
}

// Compares the whole of both strings whatever they hold (no early exit on the first difference).
bool ConstantTimeEquals(const std::string& a, const std::string& b) {
  const size_t n = std::max(a.size(), b.size());
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

bool ParseLong(const std::string& s, long* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (errno || *end) return false;
  *out = v;
  return true;
}

}  // namespace

const std::vector<RouteInfo>& Routes() {
  static const std::vector<RouteInfo> routes = {
      {"GET", "/healthz", false},
      {"GET", "/metrics", true},
      {"GET", "/api/v1/openapi.json", false},
      {"POST", "/api/v1/jobs", true},
      {"GET", "/api/v1/jobs", true},
      {"GET", "/api/v1/jobs/{id}", true},
      {"DELETE", "/api/v1/jobs/{id}", true},
      {"GET", "/api/v1/jobs/{id}/events", true},
      {"GET", "/api/v1/jobs/{id}/result", true},
      {"GET", "/api/v1/jobs/{id}/artifacts", true},
      {"GET", "/api/v1/jobs/{id}/artifacts/{path}", true},
      {"POST", "/api/v1/jobs/{id}/cancel", true},
  };
  return routes;
}

bool PercentDecode(const std::string& in, std::string* out, bool plus_is_space) {
  out->clear();
  for (size_t i = 0; i < in.size(); ++i) {
    const char c = in[i];
    if (c == '%') {
      if (i + 2 >= in.size()) return false;
      const auto hex = [](char h) -> int {
        if (h >= '0' && h <= '9') return h - '0';
        if (h >= 'a' && h <= 'f') return h - 'a' + 10;
        if (h >= 'A' && h <= 'F') return h - 'A' + 10;
        return -1;
      };
      const int hi = hex(in[i + 1]), lo = hex(in[i + 2]);
      if (hi < 0 || lo < 0) return false;
      out->push_back(static_cast<char>(hi * 16 + lo));
      i += 2;
    } else if (c == '+' && plus_is_space) {
      out->push_back(' ');
    } else {
      out->push_back(c);
    }
  }
  return true;
}

Api::Api(store::Store& store, JobRunner& runner, Metrics& metrics, const ServerOptions& options, std::string token,
         std::string scratch_root)
    : store_(store), runner_(runner), metrics_(metrics), options_(options), token_(std::move(token)),
      scratch_root_(std::move(scratch_root)) {}

bool Api::Authorized(const ApiRequest& rq) const {
  if (token_.empty()) return true;
  const auto it = rq.headers.find("authorization");
  const std::string given = it == rq.headers.end() ? "" : it->second;
  const std::string prefix = "Bearer ";
  const std::string presented = given.compare(0, prefix.size(), prefix) == 0 ? given.substr(prefix.size()) : "";
  return ConstantTimeEquals(presented, token_);
}

ApiResponse Api::Handle(const ApiRequest& rq) {
  try {
    const size_t q = rq.target.find('?');
    std::string path;
    if (!PercentDecode(rq.target.substr(0, q), &path, false)) return Error(400, "malformed percent escape in the path");
    std::map<std::string, std::string> query;
    if (q != std::string::npos) {
      const std::string qs = rq.target.substr(q + 1);
      size_t i = 0;
      while (i <= qs.size()) {
        const size_t amp = std::min(qs.find('&', i), qs.size());
        const std::string part = qs.substr(i, amp - i);
        if (!part.empty()) {
          const size_t eq = part.find('=');
          std::string k, v;
          if (!PercentDecode(part.substr(0, eq), &k, true) ||
              !PercentDecode(eq == std::string::npos ? "" : part.substr(eq + 1), &v, true))
            return Error(400, "malformed percent escape in the query");
          query[k] = v;
        }
        i = amp + 1;
      }
    }
    return Route(rq, path, query);
  } catch (const ApiError& e) {
    return Error(e.status, e.what(), e.path);
  } catch (const store::StoreError& e) {
    return Error(503, std::string("the store failed: ") + e.what());
  } catch (const std::exception& e) {
    return Error(500, std::string("internal error: ") + e.what());
  }
}

ApiResponse Api::Route(const ApiRequest& rq, const std::string& path, const std::map<std::string, std::string>& query) {
  const std::string& m = rq.method;
  const auto method_not_allowed = [](const std::string& allow) {
    ApiResponse r = Error(405, "method not allowed (allowed: " + allow + ")");
    r.headers.emplace_back("Allow", allow);
    return r;
  };
  if (path == "/healthz") {
    if (m != "GET") return method_not_allowed("GET");
    return Json(200, {{"status", "ok"}});
  }
  if (path == "/api/v1/openapi.json") {
    if (m != "GET") return method_not_allowed("GET");
    ApiResponse r;
    r.body = OpenApiDocument();
    return r;
  }
  // The page and its files hold no data: no token needed to load them.
  if (m == "GET" && path.compare(0, 5, "/api/") != 0 && path != "/metrics") {
    if (const WebAsset* a = FindWebAsset(path)) {
      ApiResponse r;
      r.content_type = a->content_type;
      r.body.assign(reinterpret_cast<const char*>(a->data), a->size);
      r.headers.emplace_back("Cache-Control", "no-cache");
      return r;
    }
    return Error(404, "no such page: " + path);
  }
  if (!Authorized(rq)) {
    ApiResponse r = Error(401, "missing or wrong bearer token (Authorization: Bearer <token>)");
    r.headers.emplace_back("WWW-Authenticate", "Bearer");
    return r;
  }
  if (path == "/metrics") {
    if (m != "GET") return method_not_allowed("GET");
    ApiResponse r;
    r.content_type = "text/plain; version=0.0.4; charset=utf-8";
    r.body = metrics_.Render(store_.CountByState(), runner_.workers());
    return r;
  }
  const std::string base = "/api/v1/jobs";
  if (path == base) {
    if (m == "POST") return SubmitJob(rq);
    if (m == "GET") return ListJobs(query);
    return method_not_allowed("GET, POST");
  }
  if (path.compare(0, base.size() + 1, base + "/") != 0) return Error(404, "no such route: " + path);
  const auto parts = Split(path.substr(base.size()));  // id, then the rest
  if (parts.empty() || parts[0].empty()) return Error(404, "no such route: " + path);
  const std::string& id = parts[0];
  if (parts.size() == 1) {
    if (m == "GET") {
      const auto rec = store_.GetJob(id);
      if (!rec) return Error(404, "no job " + id);
      return Json(200, JobJson(*rec));
    }
    if (m == "DELETE") {
      const auto rec = store_.GetJob(id);
      if (!rec) return Error(404, "no job " + id);
      if (!store::IsFinished(rec->state))
        return Error(409, "job " + id + " is " + std::string(ToString(rec->state)) + ": cancel it first");
      if (!store_.DeleteJob(id)) return Error(409, "job " + id + " is not finished");
      LogLine("job " + id + " deleted");
      return Json(200, {{"id", id}, {"deleted", true}});
    }
    return method_not_allowed("GET, DELETE");
  }
  const std::string& what = parts[1];
  if (what == "cancel" && parts.size() == 2) {
    if (m != "POST") return method_not_allowed("POST");
    switch (runner_.Cancel(id)) {
      case JobRunner::CancelOutcome::kAccepted: return Json(202, {{"id", id}, {"status", "cancelling"}});
      case JobRunner::CancelOutcome::kFinished: return Error(409, "job " + id + " has finished");
      case JobRunner::CancelOutcome::kNotFound: return Error(404, "no job " + id);
    }
  }
  if (m != "GET") {
    if (what == "events" || what == "result" || what == "artifacts") return method_not_allowed("GET");
    return Error(404, "no such route: " + path);
  }
  if (what == "events" && parts.size() == 2) return Events(rq, id, query);
  const auto rec = store_.GetJob(id);
  if (!rec) return Error(404, "no job " + id);
  if (what == "result" && parts.size() == 2) {
    if (!store::IsFinished(rec->state))
      return Error(409, "job " + id + " is " + std::string(ToString(rec->state)) + ": no result yet");
    if (rec->document_name.empty()) return Error(404, "job " + id + " has no result (" + rec->error + ")");
    const auto doc = store_.GetArtifact(id, rec->document_name);
    if (!doc) return Error(404, "job " + id + ": its result is missing");
    ApiResponse r;
    r.body = *doc;
    r.headers.emplace_back("Content-Disposition", "inline; filename=\"" + rec->document_name + "\"");
    return r;
  }
  if (what == "artifacts") {
    if (parts.size() == 2) {
      json list = json::array();
      for (const auto& a : store_.ListArtifacts(id))
        list.push_back({{"path", a.path},
                        {"size", a.size},
                        {"content_type", ContentTypeOf(a.path)},
                        {"url", "/api/v1/jobs/" + id + "/artifacts/" + a.path}});
      return Json(200, {{"id", id}, {"artifacts", list}});
    }
    std::string rel;
    for (size_t i = 2; i < parts.size(); ++i) rel += (i > 2 ? "/" : "") + parts[i];
    try {
      io::CheckRelativePath(rel);
    } catch (const std::invalid_argument&) {
      return Error(404, "no artifact " + rel + " (a path must stay inside the job's folder)");
    }
    const auto content = store_.GetArtifact(id, rel);
    if (!content) return Error(404, "job " + id + " has no artifact " + rel);
    ApiResponse r;
    r.content_type = ContentTypeOf(rel);
    r.body = *content;
    return r;
  }
  return Error(404, "no such route: " + path);
}

ApiResponse Api::SubmitJob(const ApiRequest& rq) {
  json body = json::parse(rq.body, nullptr, false);
  if (body.is_discarded()) {
    try {
      const json again = json::parse(rq.body);  // throws with the parser's message
      (void)again;
    } catch (const json::exception& e) {
      return Error(400, std::string("malformed JSON: ") + e.what());
    }
    return Error(400, "malformed JSON");
  }
  if (body.is_object() && body.contains("from_job")) body = ResolveFromJob(std::move(body));
  const std::string scratch = MakeScratchFolder(scratch_root_, "submit");
  JobRequest jr;
  try {
    RequestLimits limits;
    limits.max_evaluations = options_.max_evaluations;
    jr = ParseJobRequest(body, scratch, limits);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove_all(scratch, ec);
    throw;
  }
  std::error_code ec;
  std::filesystem::remove_all(scratch, ec);
  store::NewJob nj;
  nj.command = jr.command;
  nj.problem_name = jr.problem.name;
  nj.request_json = body.dump();
  const auto key = rq.headers.find("idempotency-key");
  if (key != rq.headers.end()) nj.idempotency_key = key->second;
  nj.progress_json = InitialProgress(jr).dump();
  bool created = false;
  const store::JobRecord rec = store_.CreateJob(nj, &created);
  if (created) {
    store_.AppendEvent(rec.id, json{{"kind", "job_queued"}, {"message", jr.command + " " + jr.problem.name}}.dump(), "");
    LogLine("job " + rec.id + " queued (" + jr.command + " " + jr.problem.name + ")");
    runner_.Notify();
  }
  ApiResponse r = Json(created ? 201 : 200, {{"id", rec.id}, {"status", ToString(rec.state)}, {"url", "/api/v1/jobs/" + rec.id}});
  r.headers.emplace_back("Location", "/api/v1/jobs/" + rec.id);
  return r;
}

json Api::ResolveFromJob(json body) {
  const json& from_value = body["from_job"];
  if (!from_value.is_string()) throw ApiError(400, "/from_job: must be a job id (a string)", "/from_job");
  const std::string from = from_value.get<std::string>();
  if (!body.contains("command") || body["command"] != "export")
    throw ApiError(400, "/from_job = " + from + ": only an export takes its design from a previous job", "/from_job");
  if (body.contains("problem"))
    throw ApiError(400, "/problem: give either a problem or from_job, not both (from_job brings its job's problem)",
                   "/problem");
  const auto src = store_.GetJob(from);
  if (!src) throw ApiError(400, "/from_job = " + from + ": no such job", "/from_job");
  if (src->command != "tune" && src->command != "simulate")
    throw ApiError(400, "/from_job = " + from + ": a " + src->command + " job has no designs to export (a tune or simulate job has)",
                   "/from_job");
  if (src->state != store::JobState::kSucceeded)
    throw ApiError(400, "/from_job = " + from + ": the job is " + std::string(ToString(src->state)) + "; only a succeeded job's designs can be exported",
                   "/from_job");
  if (!body.contains("options") || !body["options"].is_object() || !body["options"].contains("design") ||
      !body["options"]["design"].is_string())
    throw ApiError(400, "/options/design: is required (the design of job " + from + " to export)", "/options/design");
  if (body["options"].contains("K"))
    throw ApiError(400, "/options/K: not with from_job (the gain is the design's in job " + from + "'s result)", "/options/K");
  const auto doc = store_.GetArtifact(from, src->document_name);
  if (!doc) throw ApiError(400, "/from_job = " + from + ": the job has no result document", "/from_job");
  const std::string design = body["options"]["design"];
  Eigen::MatrixXd K;
  try {
    K = io::GainOfResultText(*doc, design, "job " + from + " " + src->document_name);
  } catch (const std::invalid_argument& e) {
    throw ApiError(400, std::string("/options/design: ") + e.what(), "/options/design");
  }
  const json previous = json::parse(src->request_json);
  body["problem"] = previous.at("problem");
  if (previous.contains("problem_file")) body["problem_file"] = previous["problem_file"];
  json rows = json::array();
  for (Eigen::Index r = 0; r < K.rows(); ++r) {
    json row = json::array();
    for (Eigen::Index c = 0; c < K.cols(); ++c) row.push_back(K(r, c));
    rows.push_back(row);
  }
  body["options"]["K"] = rows;
  return body;
}

ApiResponse Api::ListJobs(const std::map<std::string, std::string>& query) {
  std::optional<store::JobState> state;
  long limit = kDefaultListLimit;
  std::string after;
  for (const auto& [k, v] : query) {
    if (k == "status") {
      if (v.empty()) continue;
      state = TryParse<store::JobState>(v);
      if (!state) return Error(400, "status=" + v + ": unknown status (valid: " + ValidNames<store::JobState>() + ")");
    } else if (k == "limit") {
      if (!ParseLong(v, &limit) || limit < 1 || limit > kMaxListLimit)
        return Error(400, "limit=" + v + ": must be an integer in 1.." + std::to_string(kMaxListLimit));
    } else if (k == "after") {
      after = v;
    } else {
      return Error(400, "unknown query parameter " + k + " (valid: status, limit, after)");
    }
  }
  const auto rows = store_.ListJobs(state, static_cast<int>(limit), after);
  json jobs = json::array();
  for (const auto& r : rows) jobs.push_back(JobJson(r));
  json out = {{"jobs", jobs}};
  out["next_after"] = static_cast<long>(rows.size()) == limit ? json(rows.back().id) : json(nullptr);
  return Json(200, out);
}

ApiResponse Api::Events(const ApiRequest& rq, const std::string& id, const std::map<std::string, std::string>& query) {
  long after = 0;
  double wait_s = 0;
  for (const auto& [k, v] : query) {
    if (k == "after") {
      if (!ParseLong(v, &after) || after < 0) return Error(400, "after=" + v + ": must be an integer >= 0");
    } else if (k == "wait_s") {
      char* end = nullptr;
      wait_s = std::strtod(v.c_str(), &end);
      if (v.empty() || *end || !(wait_s >= 0)) return Error(400, "wait_s=" + v + ": must be a number >= 0");
      wait_s = std::min(wait_s, options_.max_wait_s);
    } else {
      return Error(400, "unknown query parameter " + k + " (valid: after, wait_s)");
    }
  }
  const auto rec = store_.GetJob(id);
  if (!rec) return Error(404, "no job " + id);
  const auto events = store_.EventsAfter(id, after, kMaxEventsPerAnswer);
  const auto now = std::chrono::steady_clock::now();
  if (events.empty() && wait_s > 0 && !store::IsFinished(rec->state)) {
    const auto until = rq.poll_until ? *rq.poll_until
                                     : now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                 std::chrono::duration<double>(wait_s));
    if (now < until) {
      ApiResponse r;
      r.poll = true;
      r.poll_until = until;
      return r;
    }
  }
  json list = json::array();
  long last = after;
  for (const auto& e : events) {
    json j = json::parse(e.json, nullptr, false);
    if (j.is_discarded()) j = json::object();
    j["sequence"] = e.sequence;
    list.push_back(std::move(j));
    last = e.sequence;
  }
  return Json(200, {{"id", id}, {"status", ToString(rec->state)}, {"events", list}, {"last_sequence", last}});
}

}  // namespace gaintune::service
