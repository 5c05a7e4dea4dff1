// gaintune worker --store postgresql://... [--threads N] [--grace S] [--max-attempts N]
// Runs the tasks of jobs from a shared PostgreSQL store (include/gaintune/worker/worker.h).
#include <atomic>
#include <csignal>

#include "cli/common.h"
#include "gaintune/worker/worker.h"

namespace gaintune::cli {
namespace {

std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free);
extern "C" void OnWorkerSignal(int) { g_stop.store(true); }

}  // namespace

void AddWorkerCommand(CLI::App& app, std::vector<Command>& commands) {
  auto o = std::make_shared<worker::WorkerOptions>();
  auto* sub = app.add_subcommand("worker", "Run the tasks of jobs from a shared PostgreSQL store (any number of machines)");
  sub->add_option("--store", o->store, "the PostgreSQL store: postgresql://user@host:port/db")->required();
  sub->add_option("--threads", o->threads, "tasks run at once")->capture_default_str();
  sub->add_option("--grace", o->grace_s, "a task silent this long is re-queued [s]")->capture_default_str();
  sub->add_option("--max-attempts", o->max_attempts, "claims of a task before its job fails")->capture_default_str();
  sub->add_option("--heartbeat", o->heartbeat_s, "heartbeat period [s] (0: grace / 6)")->capture_default_str();
  sub->add_option("--scratch", o->scratch_dir, "folder for scratch files (default: the system's temp folder)");
  sub->add_flag("--quiet", o->quiet, "no line per task");
  commands.push_back({sub, [o]() {
    std::signal(SIGINT, OnWorkerSignal);
    std::signal(SIGTERM, OnWorkerSignal);
    try {
      return worker::RunWorker(*o, g_stop);
    } catch (const std::invalid_argument& e) {
      throw BadInput(e.what());
    }
  }});
}

}  // namespace gaintune::cli
