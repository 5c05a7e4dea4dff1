// gaintune_service_load: an external load generator for `gaintune serve` (bench/service). It is a
// client only: plain POSIX sockets, HTTP/1.1 keep-alive, a minimal response parser, nlohmann-json;
// it does not link the gaintune library. bench/service/run_service_bench.sh starts the server and
// runs it; the numbers go to bench/service/last_run.md. Timings are never asserted in a test.
//
//   gaintune_service_load load --port P --problem FILE [--rate 1000] [--duration 30] [--connections 64]
//   gaintune_service_load throughput --port P --problem FILE [--jobs 200] [--clients 20]
//                         [--kill-file F --restarted-file G]      (the fault scenario)
//   common: [--json OUT.json] [--md OUT.md] [--timeout 3600]
//
// load: two "tune" jobs run (replaced when one ends, so that two are always running) while
//   GET /api/v1/jobs/{id} is sent open-loop at a fixed rate over keep-alive connections: request
//   i is due at t0 + i / rate and its latency is measured from that due time (no coordinated
//   omission: a request that waits for a free connection counts its wait).
// throughput: N "simulate" jobs of the problem's paper design, submitted by C client threads
//   (each submits its share, then long-polls /events until each of its jobs is finished); every
//   POST has its own Idempotency-Key. Checks that the store lists exactly those N ids once each,
//   all succeeded, and that re-sending each POST with its key returns the same job (200).
// fault (throughput with --kill-file): when half the jobs are acknowledged, the client takes a
//   snapshot of the job list and creates F; the driver kill -9s the server, restarts it on the same
//   data folder and port, and creates G. Clients retry their failed requests with the same key.
//   Socket errors are expected only around the outage (a request started before G, or on a
//   connection opened before G); every other error is a violation.
// Exit code: 0 all checks passed, 1 a violation (listed on stderr and in the outputs), 2 bad usage.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }
Clock::duration Dur(double s) { return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s)); }
double WallNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}
bool Finished(const std::string& s) { return s == "succeeded" || s == "failed" || s == "cancelled"; }

// ---------------------------------------------------------------------------------------------
// A keep-alive HTTP/1.1 connection to 127.0.0.1:port. One request at a time (no pipelining); the
// answer must carry Content-Length (the server's answers all do). Any socket or protocol error
// closes the connection (the next request opens a new one) and is returned as status 0.
struct Response {
  int status = 0;  // 0: no answer (the error says why)
  std::string body;
  std::string error;
};

class HttpConn {
 public:
  explicit HttpConn(int port) : port_(port) {}
  ~HttpConn() { Close(); }
  HttpConn(const HttpConn&) = delete;
  HttpConn& operator=(const HttpConn&) = delete;

  bool connected() const { return fd_ >= 0; }
  Clock::time_point connected_at() const { return connected_at_; }

  bool Connect(std::string* err) {
    Close();
    fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) {
      *err = std::string("socket: ") + std::strerror(errno);
      return false;
    }
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(port_));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
      *err = std::string("connect: ") + std::strerror(errno);
      Close();
      return false;
    }
    const int one = 1;
    setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    connected_at_ = Clock::now();
    return true;
  }

  void Close() {
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
    in_.clear();
  }

  Response Do(const std::string& method, const std::string& target, const std::string& body = "",
              const std::vector<std::pair<std::string, std::string>>& headers = {}, double timeout_s = 30) {
    Response r;
    if (fd_ < 0 && !Connect(&r.error)) return r;
    std::string req = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port_) +
                      "\r\nConnection: keep-alive\r\n";
    for (const auto& [k, v] : headers) req += k + ": " + v + "\r\n";
    if (!body.empty() || method == "POST")
      req += "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) + "\r\n";
    req += "\r\n";
    req += body;
    const auto deadline = Clock::now() + Dur(timeout_s);
    size_t sent = 0;
    while (sent < req.size()) {
      const ssize_t n = send(fd_, req.data() + sent, req.size() - sent, MSG_NOSIGNAL);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return Fail(&r, std::string("send: ") + std::strerror(errno));
      sent += static_cast<size_t>(n);
    }
    size_t head_end;
    while ((head_end = in_.find("\r\n\r\n")) == std::string::npos) {
      if (in_.size() > (1u << 20)) return Fail(&r, "answer header over 1 MiB");
      if (!ReadSome(deadline, &r.error)) return Fail(&r, r.error);
    }
    const std::string head = in_.substr(0, head_end);
    if (head.compare(0, 7, "HTTP/1.") != 0 || head.size() < 12) return Fail(&r, "not an HTTP answer: " + head.substr(0, 40));
    const bool http10 = head[7] == '0';
    const int status = std::atoi(head.c_str() + 9);
    long length = -1;
    bool close_after = http10, chunked = false;
    size_t pos = head.find("\r\n");
    while (pos != std::string::npos) {
      const size_t next = head.find("\r\n", pos + 2);
      std::string line = head.substr(pos + 2, next == std::string::npos ? std::string::npos : next - pos - 2);
      const size_t colon = line.find(':');
      if (colon != std::string::npos) {
        std::string k = line.substr(0, colon), v = line.substr(colon + 1);
        for (auto& c : k) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        for (auto& c : v) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        v.erase(0, v.find_first_not_of(" \t"));
        if (k == "content-length") length = std::atol(v.c_str());
        if (k == "connection") close_after = v.find("close") != std::string::npos ? true : (v.find("keep-alive") != std::string::npos ? false : close_after);
        if (k == "transfer-encoding" && v.find("chunked") != std::string::npos) chunked = true;
      }
      pos = next;
    }
    if (chunked) return Fail(&r, "chunked answers are not supported by this client");
    if (length < 0) {
      if (status == 204 || status == 304 || (status >= 100 && status < 200)) length = 0;
      else return Fail(&r, "answer without Content-Length (status " + std::to_string(status) + ")");
    }
    const size_t total = head_end + 4 + static_cast<size_t>(length);
    while (in_.size() < total)
      if (!ReadSome(deadline, &r.error)) return Fail(&r, r.error + " (in the body)");
    r.status = status;
    r.body = in_.substr(head_end + 4, static_cast<size_t>(length));
    in_.erase(0, total);
    if (close_after) Close();
    return r;
  }

 private:
  Response& Fail(Response* r, const std::string& why) {
    r->status = 0;
    r->error = why;
    Close();
    return *r;
  }
  bool ReadSome(Clock::time_point deadline, std::string* err) {
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      if (left <= 0) {
        *err = "timeout waiting for the answer";
        return false;
      }
      pollfd p{fd_, POLLIN, 0};
      const int k = poll(&p, 1, static_cast<int>(std::min<long long>(left, 1000)));
      if (k < 0 && errno == EINTR) continue;
      if (k < 0) {
        *err = std::string("poll: ") + std::strerror(errno);
        return false;
      }
      if (k == 0) continue;
      char buf[65536];
      const ssize_t n = recv(fd_, buf, sizeof buf, 0);
      if (n > 0) {
        in_.append(buf, static_cast<size_t>(n));
        return true;
      }
      if (n == 0) {
        *err = "connection closed by the server";
        return false;
      }
      if (errno == EINTR || errno == EAGAIN) continue;
      *err = std::string("recv: ") + std::strerror(errno);
      return false;
    }
  }

  int port_;
  int fd_ = -1;
  std::string in_;
  Clock::time_point connected_at_{};
};

// ---------------------------------------------------------------------------------------------
struct Args {
  std::string scenario;
  std::map<std::string, std::string> kv;
  std::string Get(const std::string& k, const std::string& def = "") const {
    const auto it = kv.find(k);
    return it == kv.end() ? def : it->second;
  }
  double Num(const std::string& k, double def) const {
    const auto it = kv.find(k);
    if (it == kv.end()) return def;
    char* end = nullptr;
    const double v = std::strtod(it->second.c_str(), &end);
    if (it->second.empty() || *end) throw std::invalid_argument("--" + k + " " + it->second + ": not a number");
    return v;
  }
};

struct Dist {
  size_t n = 0;
  double p50 = 0, p90 = 0, p99 = 0, p999 = 0, max = 0, mean = 0;
};
Dist Summarize(std::vector<double> v) {
  Dist d;
  d.n = v.size();
  if (v.empty()) return d;
  std::sort(v.begin(), v.end());
  const auto at = [&](double p) {
    const size_t k = static_cast<size_t>(std::ceil(p * static_cast<double>(v.size())));
    return v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
  };
  d.p50 = at(0.50);
  d.p90 = at(0.90);
  d.p99 = at(0.99);
  d.p999 = at(0.999);
  d.max = v.back();
  double s = 0;
  for (double x : v) s += x;
  d.mean = s / static_cast<double>(v.size());
  return d;
}
json DistJson(const Dist& d) {
  return {{"n", d.n}, {"p50", d.p50}, {"p90", d.p90}, {"p99", d.p99}, {"p99_9", d.p999}, {"max", d.max}, {"mean", d.mean}};
}
std::string Fmt(double v, int prec = 2) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", prec, v);
  return b;
}

// Violations: anything the server must not do. Thread-safe; printed loudly at the end.
class Violations {
 public:
  void Add(const std::string& what) {
    std::lock_guard<std::mutex> lock(m_);
    ++count_;
    if (list_.size() < 50) list_.push_back(what);
    std::cerr << "VIOLATION: " << what << "\n";
  }
  long count() {
    std::lock_guard<std::mutex> lock(m_);
    return count_;
  }
  std::vector<std::string> list() {
    std::lock_guard<std::mutex> lock(m_);
    return list_;
  }

 private:
  std::mutex m_;
  long count_ = 0;
  std::vector<std::string> list_;
};

struct Problem {
  std::string text, file_label, paper_design;
};

Problem LoadProblem(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument("--problem " + path + ": cannot be read");
  std::ostringstream os;
  os << in.rdbuf();
  Problem p;
  p.text = os.str();
  const std::filesystem::path fp(path);
  p.file_label = fp.parent_path().filename().string() + "/" + fp.filename().string();
  const json j = json::parse(p.text);
  // The paper's design: the one named "paper", else the one whose description names the paper.
  for (const auto& d : j.at("designs"))
    if (d.value("name", "") == "paper") p.paper_design = "paper";
  if (p.paper_design.empty())
    for (const auto& d : j.at("designs"))
      if (d.value("description", "").find("paper") != std::string::npos) {
        p.paper_design = d.value("name", "");
        break;
      }
  if (p.paper_design.empty()) throw std::invalid_argument("--problem " + path + ": no design of the paper in its designs");
  return p;
}

std::string TuneBody(const Problem& p) {
  return json{{"command", "tune"}, {"problem", p.text}, {"problem_file", p.file_label}}.dump();
}
std::string SimulateBody(const Problem& p) {
  return json{{"command", "simulate"}, {"problem", p.text}, {"problem_file", p.file_label}, {"designs", {p.paper_design}}}
      .dump();
}

std::optional<json> ParseJson(const std::string& s) {
  json j = json::parse(s, nullptr, false);
  if (j.is_discarded()) return std::nullopt;
  return j;
}

// "2026-12-16T04:44:41.304Z" -> Unix seconds; 0 for null or a malformed time.
double ParseTime(const json& v) {
  if (!v.is_string()) return 0;
  std::tm tm{};
  int ms = 0;
  const std::string s = v;
  if (std::sscanf(s.c_str(), "%d-%d-%dT%d:%d:%d.%dZ", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour, &tm.tm_min,
                  &tm.tm_sec, &ms) != 7)
    return 0;
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  return static_cast<double>(timegm(&tm)) + ms / 1000.0;
}

// Every job of the store, newest first, in pages of `limit` (GET /api/v1/jobs?limit=&after=).
std::optional<std::vector<json>> ListAll(HttpConn& c, int limit, std::string* err) {
  std::vector<json> out;
  std::string after;
  for (int page = 0; page < 100000; ++page) {
    std::string target = "/api/v1/jobs?limit=" + std::to_string(limit);
    if (!after.empty()) target += "&after=" + after;
    Response r;
    for (int attempt = 0; attempt < 3; ++attempt) {  // a stale keep-alive connection is re-opened
      r = c.Do("GET", target);
      if (r.status != 0) break;
    }
    if (r.status != 200) {
      *err = "GET " + target + ": " + (r.status ? std::to_string(r.status) + " " + r.body.substr(0, 200) : r.error);
      return std::nullopt;
    }
    const auto j = ParseJson(r.body);
    if (!j || !j->contains("jobs")) {
      *err = "GET " + target + ": not a job list: " + r.body.substr(0, 200);
      return std::nullopt;
    }
    for (const auto& job : (*j)["jobs"]) out.push_back(job);
    if (!j->contains("next_after") || (*j)["next_after"].is_null()) return out;
    after = (*j)["next_after"];
  }
  *err = "GET /api/v1/jobs: paging does not end";
  return std::nullopt;
}

std::map<std::string, long> CountByStatus(const std::vector<json>& jobs) {
  std::map<std::string, long> m = {{"queued", 0}, {"running", 0}, {"succeeded", 0}, {"failed", 0}, {"cancelled", 0}};
  for (const auto& j : jobs) ++m[j.value("status", "?")];
  return m;
}

void WriteText(const std::string& path, const std::string& text) {
  if (path.empty()) return;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error("cannot write " + path);
}

bool FileExists(const std::string& path) {
  struct stat st{};
  return stat(path.c_str(), &st) == 0;
}

std::string MdList(const std::vector<std::string>& items) {
  std::string s;
  for (const auto& i : items) s += "  - " + i + "\n";
  return s;
}

// ---------------------------------------------------------------------------------------------
// load
int RunLoad(const Args& a) {
  const int port = static_cast<int>(a.Num("port", 0));
  const double rate = a.Num("rate", 1000), duration = a.Num("duration", 30);
  const int connections = static_cast<int>(a.Num("connections", 64));
  const double timeout = a.Num("request-timeout", 10);
  if (port <= 0 || rate <= 0 || duration <= 0 || connections < 1) throw std::invalid_argument("load: bad --port/--rate/--duration/--connections");
  const Problem problem = LoadProblem(a.Get("problem"));
  const std::string tune_body = TuneBody(problem);
  Violations v;

  HttpConn ctl(port);
  const auto submit_tune = [&](HttpConn& c) -> std::string {
    const Response r = c.Do("POST", "/api/v1/jobs", tune_body, {}, 60);
    const auto j = r.status == 201 ? ParseJson(r.body) : std::nullopt;
    if (!j || !j->contains("id")) {
      v.Add("POST tune job: " + (r.status ? std::to_string(r.status) + " " + r.body.substr(0, 300) : r.error));
      return "";
    }
    return (*j)["id"];
  };
  const auto status_of = [&](HttpConn& c, const std::string& id, std::string* error) -> std::string {
    const Response r = c.Do("GET", "/api/v1/jobs/" + id);
    const auto j = r.status == 200 ? ParseJson(r.body) : std::nullopt;
    if (!j) return "";
    if (error) *error = j->value("error", "");
    return j->value("status", "");
  };

  std::mutex ids_m;
  std::vector<std::string> ids(2);
  std::vector<std::string> all_tunes;
  for (auto& id : ids) {
    id = submit_tune(ctl);
    if (id.empty()) return 1;
    all_tunes.push_back(id);
  }
  // Both running before the window opens.
  const auto wait_until = Clock::now() + std::chrono::seconds(120);
  for (;;) {
    const bool both = status_of(ctl, ids[0], nullptr) == "running" && status_of(ctl, ids[1], nullptr) == "running";
    if (both) break;
    if (Clock::now() > wait_until) {
      v.Add("the two tune jobs were not both running within 120 s of their submission");
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::cerr << "load: tune jobs " << ids[0] << " and " << ids[1] << " running; " << rate << " requests/s for "
            << duration << " s over " << connections << " connections\n";

  // The monitor keeps two tune jobs running and samples how many are.
  std::atomic<bool> window_open{false}, stop{false};
  std::atomic<int> min_running{2}, tunes_finished{0};
  std::atomic<long> samples{0}, samples_below_2{0};
  std::thread monitor([&]() {
    HttpConn c(port);
    while (!stop.load()) {
      int running = 0;
      for (int slot = 0; slot < 2; ++slot) {
        std::string id;
        {
          std::lock_guard<std::mutex> lock(ids_m);
          id = ids[slot];
        }
        std::string error;
        const std::string s = status_of(c, id, &error);
        if (s.empty()) v.Add("load: the monitor's GET /api/v1/jobs/" + id + " failed");
        if (s == "running") ++running;
        if (Finished(s)) {
          ++tunes_finished;
          if (s != "succeeded") v.Add("tune job " + id + " ended " + s + ": " + error);
          const std::string next = submit_tune(c);
          if (!next.empty()) {
            std::lock_guard<std::mutex> lock(ids_m);
            ids[slot] = next;
            all_tunes.push_back(next);
          }
          std::cerr << "load: tune job " << id << " " << s << "; submitted " << next << " in its place\n";
        }
      }
      if (window_open.load()) {
        ++samples;
        if (running < 2) ++samples_below_2;
        int cur = min_running.load();
        while (running < cur && !min_running.compare_exchange_weak(cur, running)) {
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });

  const long total = std::lround(rate * duration);
  std::vector<double> latency_ms(static_cast<size_t>(total), -1), lag_ms(static_cast<size_t>(total), -1);
  std::atomic<long> next{0}, errors{0}, ok{0};
  std::mutex err_m;
  std::vector<std::string> error_samples;
  std::vector<std::unique_ptr<HttpConn>> conns;
  for (int i = 0; i < connections; ++i) {
    conns.push_back(std::make_unique<HttpConn>(port));
    std::string err;
    if (!conns.back()->Connect(&err)) {
      v.Add("load: cannot open connection " + std::to_string(i) + ": " + err);
      stop = true;
      monitor.join();
      return 1;
    }
  }
  const auto t0 = Clock::now() + std::chrono::milliseconds(200);
  const auto period = 1.0 / rate;
  std::atomic<long> reconnects{0};
  std::vector<std::thread> threads;
  for (int k = 0; k < connections; ++k)
    threads.emplace_back([&, k]() {
      HttpConn& c = *conns[static_cast<size_t>(k)];
      for (;;) {
        const long i = next.fetch_add(1);
        if (i >= total) return;
        const auto due = t0 + Dur(static_cast<double>(i) * period);
        std::this_thread::sleep_until(due);
        std::string id;
        {
          std::lock_guard<std::mutex> lock(ids_m);
          id = ids[static_cast<size_t>(i % 2)];
        }
        const auto start = Clock::now();
        if (!c.connected()) ++reconnects;
        const Response r = c.Do("GET", "/api/v1/jobs/" + id, "", {}, timeout);
        const auto end = Clock::now();
        latency_ms[static_cast<size_t>(i)] = Seconds(end - due) * 1000;
        lag_ms[static_cast<size_t>(i)] = Seconds(start - due) * 1000;
        const bool good = r.status >= 200 && r.status < 300 && r.body.find(id) != std::string::npos;
        if (good) {
          ++ok;
        } else {
          ++errors;
          std::lock_guard<std::mutex> lock(err_m);
          if (error_samples.size() < 20)
            error_samples.push_back("t=" + Fmt(Seconds(due - t0), 3) + " s GET /api/v1/jobs/" + id + ": " +
                                    (r.status ? std::to_string(r.status) + " " + r.body.substr(0, 200) : r.error));
        }
      }
    });
  window_open = true;
  for (auto& t : threads) t.join();
  const auto t_end = Clock::now();
  window_open = false;
  stop = true;
  monitor.join();

  std::vector<double> lat, lag;
  for (long i = 0; i < total; ++i)
    if (latency_ms[static_cast<size_t>(i)] >= 0) {
      lat.push_back(latency_ms[static_cast<size_t>(i)]);
      lag.push_back(lag_ms[static_cast<size_t>(i)]);
    }
  const Dist dl = Summarize(lat), dg = Summarize(lag);
  long late_1ms = 0;
  for (double x : lag) late_1ms += x > 1.0;
  const double elapsed = Seconds(t_end - t0);
  if (errors.load() > 0)
    v.Add("load: " + std::to_string(errors.load()) + " of " + std::to_string(total) +
          " status requests failed (non-2xx or socket errors); first: " + (error_samples.empty() ? "" : error_samples[0]));
  if (min_running.load() < 2)
    std::cerr << "load: note: fewer than 2 tune jobs were running in " << samples_below_2.load() << " of "
              << samples.load() << " samples (a job ending and its replacement starting)\n";

  json out = {{"scenario", "load"},
              {"rate_per_s", rate},
              {"duration_s", duration},
              {"connections", connections},
              {"requests_scheduled", total},
              {"requests_sent", static_cast<long>(lat.size())},
              {"responses_2xx", ok.load()},
              {"errors", errors.load()},
              {"reconnects", reconnects.load()},
              {"elapsed_s", elapsed},
              {"achieved_rate_per_s", static_cast<double>(lat.size()) / elapsed},
              {"latency_ms", DistJson(dl)},
              {"send_lag_ms", DistJson(dg)},
              {"sends_late_over_1ms", late_1ms},
              {"tune_jobs",
               {{"ids", all_tunes},
                {"finished_during_window", tunes_finished.load()},
                {"min_running_sampled", min_running.load()},
                {"samples", samples.load()},
                {"samples_below_2", samples_below_2.load()}}},
              {"error_samples", error_samples},
              {"violations", v.list()}};
  WriteText(a.Get("json"), out.dump(1) + "\n");

  std::ostringstream md;
  md << "| measure | value |\n|---|---|\n";
  md << "| target rate, window | " << rate << " requests/s for " << duration << " s (open loop, latency from each request's due time) |\n";
  md << "| connections (keep-alive) | " << connections << " |\n";
  md << "| requests sent / scheduled | " << lat.size() << " / " << total << " (achieved " << Fmt(static_cast<double>(lat.size()) / elapsed, 1) << "/s) |\n";
  md << "| errors (non-2xx or socket) | **" << errors.load() << "** |\n";
  md << "| latency p50 / p90 / p99 / p99.9 / max [ms] | " << Fmt(dl.p50, 3) << " / " << Fmt(dl.p90, 3) << " / "
     << Fmt(dl.p99, 3) << " / " << Fmt(dl.p999, 3) << " / " << Fmt(dl.max, 3) << " |\n";
  md << "| latency mean [ms] | " << Fmt(dl.mean, 3) << " |\n";
  md << "| client send lag p50 / p99 / max [ms] (included in the latency) | " << Fmt(dg.p50, 3) << " / "
     << Fmt(dg.p99, 3) << " / " << Fmt(dg.max, 3) << "; " << late_1ms << " sends over 1 ms late |\n";
  md << "| tune jobs running (sampled every 100 ms) | min " << min_running.load() << " of 2; " << samples_below_2.load()
     << " of " << samples.load() << " samples below 2; " << tunes_finished.load() << " finished and replaced during the window |\n";
  if (!error_samples.empty()) md << "\nFirst errors:\n\n" << MdList(error_samples);
  WriteText(a.Get("md"), md.str());

  std::cout << "load: " << lat.size() << " requests, " << errors.load() << " errors, latency p50 " << Fmt(dl.p50, 3)
            << " ms, p90 " << Fmt(dl.p90, 3) << " ms, p99 " << Fmt(dl.p99, 3) << " ms, max " << Fmt(dl.max, 3) << " ms\n";
  return v.count() ? 1 : 0;
}

// ---------------------------------------------------------------------------------------------
// throughput (and the fault scenario)
struct Slot {
  std::string key, id;
  double first_attempt_s = -1, ack_s = -1, finished_s = -1;  // since the scenario's start
  double ack_wall = 0;                                         // Unix time of the acknowledgement
  int attempts = 0, ack_status = 0;
  std::string final_status;
};

int RunThroughput(const Args& a) {
  const int port = static_cast<int>(a.Num("port", 0));
  const int n_jobs = static_cast<int>(a.Num("jobs", 200)), n_clients = static_cast<int>(a.Num("clients", 20));
  const double timeout = a.Num("timeout", 3600);
  const std::string kill_file = a.Get("kill-file"), restarted_file = a.Get("restarted-file");
  const bool fault = !kill_file.empty();
  if (fault && restarted_file.empty()) throw std::invalid_argument("--kill-file needs --restarted-file");
  if (port <= 0 || n_jobs < 1 || n_clients < 1) throw std::invalid_argument("throughput: bad --port/--jobs/--clients");
  const Problem problem = LoadProblem(a.Get("problem"));
  const std::string body = SimulateBody(problem);
  const char* name = fault ? "fault" : "throughput";
  Violations v;

  std::mt19937_64 rng{std::random_device{}() ^ static_cast<uint64_t>(getpid())};
  char run_id[20];
  std::snprintf(run_id, sizeof run_id, "%012llx", static_cast<unsigned long long>(rng() & 0xffffffffffffULL));
  std::vector<Slot> slots(static_cast<size_t>(n_jobs));
  for (int i = 0; i < n_jobs; ++i) slots[static_cast<size_t>(i)].key = std::string("svcbench-") + run_id + "-" + std::to_string(i);

  const auto t0 = Clock::now();
  const auto deadline = t0 + Dur(timeout);
  const auto since = [&]() { return Seconds(Clock::now() - t0); };
  std::atomic<long> acked{0}, finished{0}, expected_errors{0}, replays_200{0}, retried_posts{0}, http_errors{0};
  // The fault's times (seconds since t0; < 0: not yet).
  std::atomic<double> t_kill{-1}, t_restarted{-1};
  std::mutex slots_m;  // ack_s / id are read by the fault coordinator

  // An error on a request is expected only around the outage: the kill was requested and the
  // request started before the restart was signalled, or used a connection opened before it.
  const auto expected_error = [&](double attempt_start_s, const HttpConn& c, bool was_connected) {
    if (!fault || t_kill.load() < 0) return false;
    const double tr = t_restarted.load();
    if (tr < 0 || attempt_start_s < tr) return true;
    return was_connected && Seconds(c.connected_at() - t0) < tr;
  };
  const auto backoff = []() { std::this_thread::sleep_for(std::chrono::milliseconds(100)); };

  std::vector<std::thread> clients;
  for (int c = 0; c < n_clients; ++c)
    clients.emplace_back([&, c]() {
      HttpConn conn(port);
      std::vector<size_t> mine;
      for (int i = c; i < n_jobs; i += n_clients) mine.push_back(static_cast<size_t>(i));
      // Submit this client's share, one POST after the other, each with its own key.
      for (size_t i : mine) {
        Slot& s = slots[i];
        for (;;) {
          if (Clock::now() > deadline) {
            v.Add(std::string(name) + ": job " + s.key + " not acknowledged before the timeout");
            break;
          }
          const double start = since();
          const bool was_connected = conn.connected();
          {
            std::lock_guard<std::mutex> lock(slots_m);
            if (s.first_attempt_s < 0) s.first_attempt_s = start;
            ++s.attempts;
          }
          if (s.attempts > 1) ++retried_posts;
          const Response r = conn.Do("POST", "/api/v1/jobs", body, {{"Idempotency-Key", s.key}}, 60);
          if (r.status == 201 || r.status == 200) {
            const auto j = ParseJson(r.body);
            if (!j || !j->contains("id")) {
              v.Add(std::string(name) + ": POST answered " + std::to_string(r.status) + " without an id: " + r.body.substr(0, 200));
              backoff();
              continue;
            }
            const std::string id = (*j)["id"];
            std::lock_guard<std::mutex> lock(slots_m);
            if (r.status == 200) ++replays_200;
            if (!s.id.empty() && s.id != id) v.Add(std::string(name) + ": key " + s.key + " answered job " + id + " after job " + s.id);
            s.id = id;
            s.ack_status = r.status;
            s.ack_s = since();
            s.ack_wall = WallNow();
            ++acked;
            break;
          }
          if (r.status == 0 && expected_error(start, conn, was_connected)) {
            ++expected_errors;
          } else {
            ++http_errors;
            v.Add(std::string(name) + ": POST /api/v1/jobs (key " + s.key + ", attempt " + std::to_string(s.attempts) +
                  ", t=" + Fmt(start, 3) + " s): " + (r.status ? std::to_string(r.status) + " " + r.body.substr(0, 300) : r.error));
          }
          backoff();
        }
      }
      // Wait for each of them: long polls of its events until the job is finished.
      for (size_t i : mine) {
        Slot& s = slots[i];
        if (s.id.empty()) continue;
        long after = 0;
        for (;;) {
          if (Clock::now() > deadline) {
            v.Add(std::string(name) + ": job " + s.id + " not finished before the timeout");
            break;
          }
          const double start = since();
          const bool was_connected = conn.connected();
          const Response r = conn.Do("GET", "/api/v1/jobs/" + s.id + "/events?after=" + std::to_string(after) + "&wait_s=10", "", {}, 40);
          const auto j = r.status == 200 ? ParseJson(r.body) : std::nullopt;
          if (j && j->contains("status")) {
            after = j->value("last_sequence", after);
            const std::string st = (*j)["status"];
            if (Finished(st)) {
              std::lock_guard<std::mutex> lock(slots_m);
              s.final_status = st;
              s.finished_s = since();
              ++finished;
              break;
            }
            continue;
          }
          if (r.status == 0 && expected_error(start, conn, was_connected)) {
            ++expected_errors;
          } else {
            ++http_errors;
            v.Add(std::string(name) + ": GET events of " + s.id + " (t=" + Fmt(start, 3) + " s): " +
                  (r.status ? std::to_string(r.status) + " " + r.body.substr(0, 300) : r.error));
          }
          backoff();
        }
      }
    });

  // Progress on stderr, and the fault coordinator.
  std::atomic<bool> done{false};
  json before_kill, after_restart;
  std::set<std::string> survivors;  // stored after the restart and created before the kill
  double restart_wait_s = -1, kill_epoch = 0;
  std::thread coordinator([&]() {
    HttpConn c(port);
    bool fired = false;
    auto last_print = Clock::now();
    while (!done.load()) {
      if (fault && !fired && acked.load() >= (n_jobs + 1) / 2) {
        fired = true;
        std::string err;
        const long acked_at = acked.load();
        const auto jobs = ListAll(c, 500, &err);
        if (!jobs) v.Add("fault: the job list before the kill: " + err);
        const auto counts = jobs ? CountByStatus(*jobs) : std::map<std::string, long>{};
        before_kill = {{"t_s", since()}, {"acknowledged", acked_at}, {"stored", jobs ? static_cast<long>(jobs->size()) : -1}, {"by_status", counts}};
        t_kill = since();
        WriteText(kill_file, "kill\n");
        std::cerr << "fault: " << acked_at << " acknowledged, " << before_kill["stored"] << " stored; asked for kill -9 at t="
                  << Fmt(t_kill.load(), 3) << " s\n";
        c.Close();
        const auto wait_until = Clock::now() + std::chrono::seconds(120);
        while (!FileExists(restarted_file) && Clock::now() < wait_until) std::this_thread::sleep_for(std::chrono::milliseconds(5));
        if (!FileExists(restarted_file)) {
          v.Add("fault: the driver did not signal the restart within 120 s");
          t_restarted = since();
        } else {
          t_restarted = since();
          restart_wait_s = t_restarted.load() - t_kill.load();
          // The driver writes the Unix time at which the killed server was gone: every job the
          // old server committed has a created_at before it, every job of the new one after it.
          {
            std::ifstream in(restarted_file);
            in >> kill_epoch;
            if (!in || !(kill_epoch > 0)) {
              v.Add("fault: the restart file " + restarted_file + " does not hold the kill time");
              kill_epoch = 0;
            }
          }
          const auto after = ListAll(c, 500, &err);
          if (!after) v.Add("fault: the job list after the restart: " + err);
          std::lock_guard<std::mutex> lock(slots_m);
          long acked_before_kill = 0, created_after = 0;
          for (const auto& s : slots) acked_before_kill += s.ack_wall > 0 && s.ack_wall <= kill_epoch;
          if (after)
            for (const auto& j : *after) {
              if (kill_epoch > 0 && ParseTime(j["created_at"]) <= kill_epoch) survivors.insert(j.value("id", ""));
              else ++created_after;
            }
          after_restart = {{"t_s", t_restarted.load()},
                           {"acknowledged", acked_before_kill},
                           {"stored", after ? static_cast<long>(after->size()) : -1},
                           {"survived_the_kill", static_cast<long>(survivors.size())},
                           {"created_after_the_restart", created_after},
                           {"by_status", after ? CountByStatus(*after) : std::map<std::string, long>{}}};
          std::cerr << "fault: restarted at t=" << Fmt(t_restarted.load(), 3) << " s; " << after_restart["stored"]
                    << " jobs stored, " << survivors.size() << " of them from before the kill\n";
        }
      }
      if (Clock::now() - last_print > std::chrono::seconds(15)) {
        last_print = Clock::now();
        std::cerr << name << ": t=" << Fmt(since(), 0) << " s: " << acked.load() << " acknowledged, " << finished.load()
                  << " finished of " << n_jobs << "\n";
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  });
  for (auto& t : clients) t.join();
  const double t_all_done = since();
  done = true;
  coordinator.join();
  if (fault && t_kill.load() < 0) v.Add("fault: the kill point was never reached");

  // Verification.
  HttpConn c(port);
  std::string err;
  const auto listed = ListAll(c, 500, &err);
  if (!listed) v.Add(std::string(name) + ": the final job list: " + err);
  const auto paged = ListAll(c, 37, &err);
  if (!paged) v.Add(std::string(name) + ": the final job list in pages of 37: " + err);
  std::map<std::string, const Slot*> by_id;
  long not_acked = 0;
  for (const auto& s : slots) {
    if (s.id.empty()) {
      ++not_acked;
      continue;
    }
    if (by_id.count(s.id)) v.Add(std::string(name) + ": keys " + by_id[s.id]->key + " and " + s.key + " got the same job " + s.id);
    by_id[s.id] = &s;
  }
  std::map<std::string, int> seen;
  long extra = 0, repeated = 0, succeeded = 0, not_succeeded = 0, attempts2 = 0;
  double min_created = 1e300, max_finished = 0, run_sum = 0;
  std::vector<std::string> not_succeeded_samples;
  if (listed)
    for (const auto& j : *listed) {
      const std::string id = j.value("id", "");
      if (++seen[id] > 1) ++repeated;
      if (!by_id.count(id)) {
        ++extra;
        continue;
      }
      if (seen[id] > 1) continue;
      const std::string st = j.value("status", "");
      if (st == "succeeded") ++succeeded;
      else {
        ++not_succeeded;
        if (not_succeeded_samples.size() < 10) not_succeeded_samples.push_back(id + " " + st + ": " + j.value("error", ""));
      }
      if (j.value("attempts", 0) > 1) ++attempts2;
      const double created = ParseTime(j["created_at"]), started = ParseTime(j["started_at"]), fin = ParseTime(j["finished_at"]);
      if (created > 0) min_created = std::min(min_created, created);
      if (fin > 0) max_finished = std::max(max_finished, fin);
      if (fin > 0 && started > 0) run_sum += fin - started;
    }
  long lost = 0;
  for (const auto& [id, s] : by_id)
    if (listed && !seen.count(id)) {
      ++lost;
      v.Add(std::string(name) + ": job " + id + " (key " + s->key + ", acknowledged " + std::to_string(s->ack_status) + ") is not in the job list");
    }
  lost += not_acked;
  const long duplicated = repeated + extra;
  if (not_acked) v.Add(std::string(name) + ": " + std::to_string(not_acked) + " jobs were never acknowledged");
  if (repeated) v.Add(std::string(name) + ": " + std::to_string(repeated) + " ids are listed more than once by GET /api/v1/jobs");
  if (extra) v.Add(std::string(name) + ": " + std::to_string(extra) + " listed jobs are none of the acknowledged ones (duplicates of a retried POST?)");
  if (not_succeeded) v.Add(std::string(name) + ": " + std::to_string(not_succeeded) + " jobs did not succeed; first: " + not_succeeded_samples[0]);
  long paged_mismatch = 0;
  if (listed && paged) {
    std::multiset<std::string> x, y;
    for (const auto& j : *listed) x.insert(j.value("id", ""));
    for (const auto& j : *paged) y.insert(j.value("id", ""));
    if (x != y) {
      paged_mismatch = 1;
      v.Add(std::string(name) + ": the list in pages of 37 (" + std::to_string(paged->size()) + " entries) differs from the list with limit=500 (" +
            std::to_string(listed->size()) + ")");
    }
  }
  long client_not_succeeded = 0;
  for (const auto& s : slots)
    if (!s.id.empty() && s.final_status != "succeeded") ++client_not_succeeded;
  // Fault: every job acknowledged before the restart must have been in the store right after it.
  // Fault: every job acknowledged before the kill must have survived it; a job that survived
  // without having been acknowledged (committed, answer lost) must be answered 200 on its retry.
  long acked_missing_after_restart = 0, acked_before_kill = 0, unanswered = 0, unanswered_replayed = 0;
  if (fault && !after_restart.is_null() && kill_epoch > 0) {
    for (const auto& s : slots)
      if (s.ack_wall > 0 && s.ack_wall <= kill_epoch) {
        ++acked_before_kill;
        if (!survivors.count(s.id)) {
          ++acked_missing_after_restart;
          v.Add("fault: job " + s.id + " was acknowledged before the kill but is not in the store after the restart");
        }
      }
    for (const auto& id : survivors) {
      const auto it = by_id.find(id);
      if (it == by_id.end()) continue;  // counted as a duplicate (extra) above
      const Slot& s = *it->second;
      if (s.ack_wall > kill_epoch) {
        ++unanswered;
        if (s.ack_status == 200) ++unanswered_replayed;
        else v.Add("fault: job " + id + " was stored before the kill, but its retried POST (key " + s.key + ") was answered " +
                   std::to_string(s.ack_status) + ", not 200");
      }
    }
  }
  // Idempotency: the same POST with the same key again returns the same job with 200.
  long replay_ok = 0, replay_bad = 0;
  for (const auto& s : slots) {
    if (s.id.empty()) continue;
    Response r = c.Do("POST", "/api/v1/jobs", body, {{"Idempotency-Key", s.key}}, 60);
    if (r.status == 0) r = c.Do("POST", "/api/v1/jobs", body, {{"Idempotency-Key", s.key}}, 60);
    const auto j = ParseJson(r.body);
    if (r.status == 200 && j && j->value("id", "") == s.id) {
      ++replay_ok;
    } else {
      ++replay_bad;
      if (replay_bad <= 5)
        v.Add(std::string(name) + ": replaying key " + s.key + " (job " + s.id + "): " +
              (r.status ? std::to_string(r.status) + " " + r.body.substr(0, 200) : r.error));
    }
  }
  if (replay_bad > 5) v.Add(std::string(name) + ": " + std::to_string(replay_bad) + " replays in all did not return their job with 200");
  std::string err2;
  const auto after_replay = ListAll(c, 500, &err2);
  const long stored_after_replay = after_replay ? static_cast<long>(after_replay->size()) : -1;
  if (listed && after_replay && after_replay->size() != listed->size())
    v.Add(std::string(name) + ": replaying the POSTs changed the number of stored jobs from " + std::to_string(listed->size()) + " to " +
          std::to_string(after_replay->size()));

  // Numbers.
  std::vector<double> submit_ms;
  double last_finished = 0, first_submit = 1e300;
  for (const auto& s : slots) {
    if (s.ack_s >= 0) submit_ms.push_back((s.ack_s - s.first_attempt_s) * 1000);
    if (s.first_attempt_s >= 0) first_submit = std::min(first_submit, s.first_attempt_s);
    last_finished = std::max(last_finished, s.finished_s);
  }
  const Dist ds = Summarize(submit_ms);
  const double e2e_s = last_finished - first_submit;
  double last_ack = 0;
  for (const auto& s : slots) last_ack = std::max(last_ack, s.ack_s);
  const double server_span = max_finished > 0 && min_created < 1e300 ? max_finished - min_created : 0;
  const long n_listed = listed ? static_cast<long>(listed->size()) : -1;

  json out = {{"scenario", name},
              {"jobs", n_jobs},
              {"clients", n_clients},
              {"design", problem.paper_design},
              {"acknowledged", acked.load()},
              {"acknowledged_201", acked.load() - replays_200.load()},
              {"acknowledged_200_replay", replays_200.load()},
              {"retried_posts", retried_posts.load()},
              {"expected_socket_errors", expected_errors.load()},
              {"errors", http_errors.load()},
              {"end_to_end_s", e2e_s},
              {"jobs_per_s", e2e_s > 0 ? n_jobs / e2e_s : 0},
              {"all_submitted_s", last_ack - first_submit},
              {"server_span_s", server_span},
              {"server_jobs_per_s", server_span > 0 ? n_jobs / server_span : 0},
              {"mean_job_run_s", succeeded + not_succeeded > 0 ? run_sum / static_cast<double>(succeeded + not_succeeded) : 0},
              {"submit_latency_ms", DistJson(ds)},
              {"stored", n_listed},
              {"succeeded", succeeded},
              {"not_succeeded", not_succeeded},
              {"client_saw_not_succeeded", client_not_succeeded},
              {"duplicated", duplicated},
              {"lost", lost},
              {"paged_list_mismatch", paged_mismatch},
              {"jobs_run_twice", attempts2},
              {"replay_same_job_200", replay_ok},
              {"replay_bad", replay_bad},
              {"stored_after_replay", stored_after_replay},
              {"clients_done_s", t_all_done},
              {"violations", v.list()}};
  if (fault) {
    out["before_kill"] = before_kill;
    out["after_restart"] = after_restart;
    out["restart_signalled_after_s"] = restart_wait_s;
    out["kill_epoch"] = kill_epoch;
    out["acknowledged_before_kill"] = acked_before_kill;
    out["acknowledged_before_kill_missing_after_restart"] = acked_missing_after_restart;
    out["committed_unanswered_at_kill"] = unanswered;
    out["committed_unanswered_replayed_200"] = unanswered_replayed;
  }
  WriteText(a.Get("json"), out.dump(1) + "\n");

  const auto status_line = [](const json& snap) {
    if (snap.is_null() || !snap.contains("by_status")) return std::string("(none)");
    const auto& b = snap["by_status"];
    std::ostringstream os;
    os << snap["stored"] << " stored (" << b.value("succeeded", 0L) << " succeeded, " << b.value("running", 0L) << " running, "
       << b.value("queued", 0L) << " queued, " << b.value("failed", 0L) + b.value("cancelled", 0L) << " failed/cancelled); "
       << snap["acknowledged"] << " acknowledged to the clients";
    return os.str();
  };
  std::ostringstream md;
  md << "| measure | value |\n|---|---|\n";
  md << "| jobs, clients | " << n_jobs << " `simulate` jobs of design `" << problem.paper_design << "`, " << n_clients
     << " client threads (each submits its " << (n_jobs + n_clients - 1) / n_clients << ", then long-polls `/events?wait_s=10` until each is finished) |\n";
  md << "| end to end (first POST to last job seen finished) | " << Fmt(e2e_s, 1) << " s: **" << Fmt(e2e_s > 0 ? n_jobs / e2e_s : 0, 3) << " jobs/s** |\n";
  md << "| server span (first created_at to last finished_at) | " << Fmt(server_span, 1) << " s (" << Fmt(server_span > 0 ? n_jobs / server_span : 0, 3)
     << " jobs/s); mean run time of a job " << Fmt(out["mean_job_run_s"].get<double>(), 2) << " s |\n";
  md << "| all " << n_jobs << " POSTs acknowledged after | " << Fmt(last_ack - first_submit, 2) << " s |\n";
  md << "| submit latency p50 / p99 / max [ms]" << (fault ? " (from the first attempt, retries included)" : "") << " | " << Fmt(ds.p50, 1)
     << " / " << Fmt(ds.p99, 1) << " / " << Fmt(ds.max, 1) << " |\n";
  md << "| errors (non-2xx, or socket errors" << (fault ? " outside the outage" : "") << ") | **" << http_errors.load() << "** |\n";
  if (fault) {
    if (before_kill.is_null()) md << "| just before the kill request | (the kill point was not reached) |\n";
    else md << "| just before the kill request (snapshot at t=" << Fmt(before_kill.value("t_s", 0.0), 2) << " s) | " << status_line(before_kill) << " |\n";
    if (after_restart.is_null()) after_restart = {{"by_status", json::object()}};
    md << "| at the kill (the store after the restart, created_at before the kill) | " << survivors.size()
       << " jobs survived: " << acked_before_kill << " acknowledged before the kill (missing: **" << acked_missing_after_restart
       << "**), " << unanswered << " committed but not answered (their retried POSTs: " << unanswered_replayed
       << " answered 200 with that job) |\n";
    md << "| after the restart (snapshot at t=" << Fmt(after_restart.value("t_s", 0.0), 2) << " s, " << Fmt(restart_wait_s, 2)
       << " s after the kill request) | " << after_restart.value("stored", -1L) << " stored (" << after_restart.value("survived_the_kill", -1L)
       << " from before the kill, " << after_restart.value("created_after_the_restart", -1L) << " created by the new server); "
       << after_restart["by_status"].value("running", 0L) << " running, " << after_restart["by_status"].value("queued", 0L) << " queued |\n";
    md << "| socket errors during the outage (retried) | " << expected_errors.load() << "; " << retried_posts.load()
       << " POST attempts retried, " << replays_200.load() << " answered 200 (a job stored before the kill) |\n";
    md << "| jobs run twice (attempts > 1: running at the kill, re-queued) | " << attempts2 << " |\n";
  }
  md << "| stored at the end / succeeded | " << n_listed << " / " << succeeded << " |\n";
  md << "| duplicated / lost | **" << duplicated << "** / **" << lost << "** |\n";
  md << "| same list in pages of 37 | " << (paged_mismatch || !paged ? "**no**" : "yes") << " |\n";
  md << "| each POST replayed with its key: same job, 200 | " << replay_ok << " of " << by_id.size() << "; stored after: "
     << stored_after_replay << " |\n";
  const auto vl = v.list();
  if (!vl.empty()) md << "\nViolations:\n\n" << MdList(vl);
  WriteText(a.Get("md"), md.str());

  std::cout << name << ": " << n_jobs << " jobs in " << Fmt(e2e_s, 1) << " s (" << Fmt(e2e_s > 0 ? n_jobs / e2e_s : 0, 3)
            << " jobs/s), submit p50 " << Fmt(ds.p50, 1) << " ms p99 " << Fmt(ds.p99, 1) << " ms; stored " << n_listed
            << ", succeeded " << succeeded << ", duplicated " << duplicated << ", lost " << lost << ", errors "
            << http_errors.load() << "\n";
  return v.count() ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    Args a;
    if (argc < 2) throw std::invalid_argument("usage: gaintune_service_load load|throughput --port P --problem FILE ...");
    a.scenario = argv[1];
    for (int i = 2; i < argc; ++i) {
      std::string k = argv[i];
      if (k.compare(0, 2, "--") != 0 || i + 1 >= argc) throw std::invalid_argument("bad argument " + k + " (--key value expected)");
      a.kv[k.substr(2)] = argv[++i];
    }
    if (a.Get("problem").empty()) throw std::invalid_argument("--problem FILE is required");
    if (a.scenario == "load") return RunLoad(a);
    if (a.scenario == "throughput") return RunThroughput(a);
    throw std::invalid_argument("unknown scenario " + a.scenario + " (load, throughput)");
  } catch (const std::invalid_argument& e) {
    std::cerr << "gaintune_service_load: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "gaintune_service_load: " << e.what() << "\n";
    return 2;
  }
}
