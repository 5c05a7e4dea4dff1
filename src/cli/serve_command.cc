// gaintune serve [--listen 127.0.0.1:8080] [--data DIR] [--store URI] [--workers N] [--token-file FILE] ...
// The tuning service (include/gaintune/service/server.h): an HTTP API over a durable job store.
#include <iostream>

#include "cli/common.h"
#include "gaintune/service/server.h"

namespace gaintune::cli {

void AddServeCommand(CLI::App& app, std::vector<Command>& commands) {
  auto o = std::make_shared<service::ServerOptions>();
  auto quiet = std::make_shared<bool>(false);
  auto* sub = app.add_subcommand("serve", "Run the tuning service: HTTP API, durable job store, web page");
  sub->add_option("--listen", o->listen, "host:port to listen on (port 0: a free one, printed)")->capture_default_str();
  sub->add_option("--data", o->data_dir, "data folder (the default store gaintune.db, scratch files)")->capture_default_str();
  sub->add_option("--store", o->store,
                  "job store: sqlite:PATH (default: sqlite:DATA/gaintune.db) or postgresql://user@host:port/db");
  sub->add_option("--workers", o->workers, "jobs run at once (0: the machine's cores)")->capture_default_str();
  sub->add_option("--token-file", o->token_file,
                  "file whose first line is the bearer token every route but /healthz needs (required off loopback)");
  sub->add_option("--max-body-bytes", o->max_body_bytes, "request body limit")->capture_default_str();
  sub->add_option("--max-connections", o->max_connections, "open connections at once")->capture_default_str();
  sub->add_option("--read-timeout", o->read_timeout_s, "a request must arrive whole within this [s]")->capture_default_str();
  sub->add_option("--max-job-time", o->max_job_wall_time_s, "a job running longer fails [s]")->capture_default_str();
  sub->add_option("--max-evaluations", o->max_evaluations, "cap on a tuner's max_evaluations")->capture_default_str();
  sub->add_option("--checkpoint-interval", o->checkpoint_interval_s,
                  "store running tuners' checkpoints this often [s] (0: only when stopping)")
      ->capture_default_str();
  sub->add_option("--io-threads", o->io_threads, "threads serving HTTP")->capture_default_str();
  sub->add_flag("--quiet", *quiet, "no line per request (job state changes are still logged)");
  auto front_end = std::make_shared<bool>(false);
  sub->add_flag("--front-end", *front_end,
                "run no jobs: only accept, show and cancel them (gaintune worker processes on the same PostgreSQL store run them)");
  commands.push_back({sub, [o, quiet, front_end]() {
    o->log_requests = !*quiet;
    o->run_jobs = !*front_end;
    try {
      return service::RunServer(*o);
    } catch (const std::invalid_argument& e) {
      throw BadInput(e.what());
    } catch (const std::runtime_error& e) {  // a data folder or an address that cannot be used
      throw BadInput(e.what());
    }
  }});
}

}  // namespace gaintune::cli
