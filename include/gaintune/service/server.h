// gaintune serve: the tuning service. An HTTP/1.1 JSON API under /api/v1 over the job store
// (store.h) and a pool of workers that run jobs through the library's job API (job.h), plus
// /healthz, /metrics (Prometheus text), /api/v1/openapi.json and the web page at /.
// README-service.md describes the API, durability and limits.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace gaintune::service {

struct ServerOptions {
  std::string listen = "127.0.0.1:8080";  // host:port; port 0 picks a free one (printed at start)
  std::string data_dir = "gaintune-data"; // holds gaintune.db (the default store) and tmp/ (scratch files)
  // The job store: "" = sqlite:DATA/gaintune.db; "sqlite:PATH" (one machine), or a PostgreSQL
  // connection URI "postgresql://user@host:port/db?..." (a database that several machines share).
  std::string store;
  int workers = 0;                         // jobs run at once; 0 = the machine's cores
  // false: a front end only (accepts, shows and cancels jobs; `gaintune worker` processes on the
  // same PostgreSQL store run them).
  bool run_jobs = true;
  std::string token_file;                  // bearer token (first line); "" = no auth (loopback only)
  std::size_t max_body_bytes = 8u << 20;   // request body limit [bytes] (413 beyond)
  std::size_t max_header_bytes = 16u << 10;  // request header limit [bytes] (431 beyond)
  int max_connections = 256;               // open connections at once (503 beyond)
  double read_timeout_s = 30;              // a request must arrive whole within this (slowloris)
  double max_job_wall_time_s = 3600;       // server cap on one job's wall time [s] (failed beyond)
  long max_evaluations = 1000000;          // server cap on a tuner's max_evaluations (400 beyond)
  double max_wait_s = 30;                  // cap on the events long-poll wait_s [s]
  double checkpoint_interval_s = 30;       // a running tuner's checkpoint is stored this often [s]; 0 = only at stop
  int io_threads = 2;                      // threads serving HTTP
  bool log_requests = true;                // one line per request on stderr
  // Throws std::invalid_argument naming the field, its value and the rule.
  void Validate() const;
};

// Runs the service until SIGTERM or SIGINT: running jobs are then checkpointed and re-queued.
// Prints "gaintune serve: listening on http://HOST:PORT" on stderr once it accepts connections,
// then one line per request and per job state change. Returns the process exit code (0 after a
// clean stop). Throws std::invalid_argument for bad options (a non-loopback address without a
// token, an unreadable token file) and std::runtime_error when the data folder or the address
// cannot be used.
int RunServer(const ServerOptions& options);

// One route of the API: its method and its OpenAPI path template ("/api/v1/jobs/{id}").
struct RouteInfo {
  std::string method;  // "GET", "POST", "DELETE"
  std::string path;
  bool needs_auth = true;
};
// Every route the server answers (what /api/v1/openapi.json documents, checked by a test).
const std::vector<RouteInfo>& Routes();

}  // namespace gaintune::service
