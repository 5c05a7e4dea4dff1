// The PostgreSQL job store (gaintune/store/postgres.h) on libpq's C API.
//
// Connections: a pool of at most kMaxConnections, opened on demand; a call takes one for its
// whole transaction. A write is BEGIN ... COMMIT (READ COMMITTED: the row locks below give the
// guarantees); a read is one statement (a transaction of its own, one snapshot). A call whose
// connection was lost (the server restarted, the backend was terminated) reconnects with
// backoff and runs again once, when nothing can have been committed: a read always, a write
// when the loss came before its COMMIT was sent.
//
// Concurrency, as the SQLite store gives it with one writer at a time:
// - ClaimNextQueued: the oldest queued row, FOR UPDATE SKIP LOCKED, updated in the same
//   statement: two claimers never get the same job and never wait for each other.
// - AppendEvent: UPDATE jobs SET last_event = last_event + 1 locks the job's row until the
//   commit, so appenders to one job take turns and a rolled-back append leaves no gap.
// - CreateJob with an idempotency key: INSERT ... ON CONFLICT (idempotency_key) DO NOTHING waits
//   for a concurrent insert of the same key to commit, then the SELECT finds the first job.
// - PutArtifacts: locks the job's row (FOR NO KEY UPDATE) so that replacing sets take turns.
// Times are the server's now() (the transaction's start), returned as Unix seconds like the
// SQLite store's; text sorts as bytes (COLLATE "C"), as in SQLite.
//
// Where it differs from SQLite: text columns are PostgreSQL text (valid UTF-8 in a UTF8
// database, no NUL byte: a value with one is refused, never cut), where SQLite keeps any bytes;
// the service stores JSON, which is both. RequeueRunning requeues every running job, as SQLite's
// does: with several front ends on one database it takes the other live servers' jobs too (the
// heartbeats of issue 13's workers are to replace it there).
#include <libpq-fe.h>
#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <charconv>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <random>
#include <thread>
#include <utility>
#include <vector>

#include "gaintune/store/postgres.h"
#include "gaintune/store/task_queue.h"
#include "store/job_id.h"

namespace gaintune::store {
namespace {

constexpr int kMaxConnections = 4;
// How long a call keeps trying to re-establish a lost connection (50 ms, 100 ms, ... 1 s apart).
constexpr std::chrono::milliseconds kReconnectBudget{5000};
constexpr const char* kConnectTimeout_s = "10";
// pg_advisory_xact_lock key of the schema migrations: "gaintune" in ASCII.
constexpr long long kSchemaLockKey = 0x6761696e74756e65LL;

constexpr Oid kTextOid = 25, kInt8Oid = 20, kByteaOid = 17;  // pg_type's oids (stable since 7.x)

// The schema, in order; a database at version v gets the migrations after v, in one transaction.
// Never edit a released migration: append one.
struct Migration {
  int version;
  const char* sql;
};
const Migration kMigrations[] = {
    {1, R"sql(
CREATE TABLE gaintune_jobs (
  seq bigserial PRIMARY KEY,
  id text NOT NULL UNIQUE,
  state text NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
  command text NOT NULL,
  problem_name text NOT NULL,
  request_json text NOT NULL,
  idempotency_key text UNIQUE,
  created_at timestamptz NOT NULL DEFAULT now(),
  started_at timestamptz,
  finished_at timestamptz,
  error text NOT NULL DEFAULT '',
  progress_json text NOT NULL DEFAULT '',
  checkpoints_json text NOT NULL DEFAULT '',
  document_name text NOT NULL DEFAULT '',
  attempts integer NOT NULL DEFAULT 0,
  last_event bigint NOT NULL DEFAULT 0
);
CREATE INDEX gaintune_jobs_by_state ON gaintune_jobs (state, seq);
CREATE TABLE gaintune_events (
  job_id text NOT NULL REFERENCES gaintune_jobs (id) ON DELETE CASCADE,
  seq bigint NOT NULL,
  body text NOT NULL,
  PRIMARY KEY (job_id, seq)
);
CREATE TABLE gaintune_artifacts (
  job_id text NOT NULL REFERENCES gaintune_jobs (id) ON DELETE CASCADE,
  path text NOT NULL,
  content bytea NOT NULL,
  PRIMARY KEY (job_id, path)
);
)sql"},
    // For the worker processes (issue 13): who runs a job and when it last showed signs of life
    // (the database's clock); the running jobs by heartbeat, for finding the silent ones.
    {2, R"sql(
ALTER TABLE gaintune_jobs ADD COLUMN worker text, ADD COLUMN heartbeat_at timestamptz;
CREATE INDEX gaintune_jobs_running_by_heartbeat ON gaintune_jobs (heartbeat_at) WHERE state = 'running';
)sql"},
    // The task queue of `gaintune worker` (store/task_queue.h): a job's tasks with their state,
    // worker, heartbeat (the database's clock), attempts, completions and result; a job's cancel
    // request, which the workers running its tasks see at their heartbeat.
    {3, R"sql(
CREATE TABLE gaintune_tasks (
  job_id text NOT NULL REFERENCES gaintune_jobs (id) ON DELETE CASCADE,
  key text NOT NULL,
  ord integer NOT NULL,
  state text NOT NULL CHECK (state IN ('queued', 'running', 'done')),
  attempts integer NOT NULL DEFAULT 0,
  completions integer NOT NULL DEFAULT 0,
  worker text,
  heartbeat_at timestamptz,
  finished_at timestamptz,
  result text NOT NULL DEFAULT '',
  PRIMARY KEY (job_id, key)
);
CREATE INDEX gaintune_tasks_queued ON gaintune_tasks (job_id, ord) WHERE state = 'queued';
CREATE INDEX gaintune_tasks_running_by_heartbeat ON gaintune_tasks (heartbeat_at) WHERE state = 'running';
ALTER TABLE gaintune_jobs ADD COLUMN cancel_requested boolean NOT NULL DEFAULT false;
)sql"},
};
constexpr int kLatestVersion = 3;

std::string ProcessName() {
  char host[256] = {};
  if (gethostname(host, sizeof host - 1) != 0) std::strcpy(host, "unknown-host");
  return std::string(host) + ":" + std::to_string(static_cast<long>(getpid()));
}

// libpq's messages are multi-line ("ERROR:  ...\nDETAIL: ..."): one line, without the trailing
// newline.
std::string OneLine(const char* msg) {
  std::string out;
  bool space = false;
  for (const char* p = msg ? msg : ""; *p; ++p) {
    if (*p == '\n' || *p == '\r' || *p == '\t') {
      space = true;
      continue;
    }
    if (space && !out.empty()) out += ' ';
    space = false;
    out += *p;
  }
  return out.empty() ? "(no message from libpq)" : out;
}

struct ResultDeleter {
  void operator()(PGresult* r) const { PQclear(r); }
};
using Result = std::unique_ptr<PGresult, ResultDeleter>;

// A statement parameter: text (sent NUL-terminated, so a NUL inside is refused rather than
// silently cutting the value), a 64-bit integer, bytes (bytea in binary format: any byte value,
// no escaping) or NULL.
struct Param {
  static Param Text(const std::string& s) {
    if (s.find('\0') != std::string::npos)
      throw StoreError("a text value contains a NUL byte, which PostgreSQL text cannot hold");
    Param p;
    p.text = &s;
    p.type = kTextOid;
    return p;
  }
  static Param TextOrNull(const std::string& s) { return s.empty() ? Null() : Text(s); }
  static Param Int(long long v) {
    Param p;
    p.owned = std::to_string(v);
    p.type = kInt8Oid;
    return p;
  }
  static Param Bytes(const std::string& s) {
    Param p;
    p.bytes = &s;
    p.type = kByteaOid;
    return p;
  }
  static Param Null() {
    Param p;
    p.null = true;
    p.type = kTextOid;
    return p;
  }
  const std::string* text = nullptr;
  const std::string* bytes = nullptr;
  std::string owned;
  bool null = false;
  Oid type = 0;
};

double Real(const PGresult* r, int row, int col) {
  const char* s = PQgetvalue(r, row, col);
  double v = 0;
  std::from_chars(s, s + std::strlen(s), v);
  return v;
}
long long Int(const PGresult* r, int row, int col) {
  const char* s = PQgetvalue(r, row, col);
  long long v = 0;
  std::from_chars(s, s + std::strlen(s), v);
  return v;
}
std::string Text(const PGresult* r, int row, int col) {
  return std::string(PQgetvalue(r, row, col), static_cast<size_t>(PQgetlength(r, row, col)));
}

constexpr const char* kJobColumns =
    "id, state, command, problem_name, request_json, coalesce(idempotency_key, ''), "
    "extract(epoch FROM created_at)::float8, coalesce(extract(epoch FROM started_at)::float8, 0), "
    "coalesce(extract(epoch FROM finished_at)::float8, 0), error, progress_json, checkpoints_json, "
    "document_name, attempts";

JobRecord ReadJob(const PGresult* r, int row) {
  JobRecord j;
  j.id = Text(r, row, 0);
  j.state = TryParse<JobState>(Text(r, row, 1)).value_or(JobState::kFailed);
  j.command = Text(r, row, 2);
  j.problem_name = Text(r, row, 3);
  j.request_json = Text(r, row, 4);
  j.idempotency_key = Text(r, row, 5);
  j.created_at = Real(r, row, 6);
  j.started_at = Real(r, row, 7);
  j.finished_at = Real(r, row, 8);
  j.error = Text(r, row, 9);
  j.progress_json = Text(r, row, 10);
  j.checkpoints_json = Text(r, row, 11);
  j.document_name = Text(r, row, 12);
  j.attempts = static_cast<int>(Int(r, row, 13));
  return j;
}

void IgnoreNotice(void*, const char*) {}

// One libpq connection. Not thread-safe: the pool hands it to one call at a time.
class Connection {
 public:
  explicit Connection(const std::string& uri) {
    // Ours first: what the URI says overrides them (libpq takes the last value of a keyword).
    const char* keys[] = {"connect_timeout", "application_name", "client_encoding", "dbname", nullptr};
    const char* values[] = {kConnectTimeout_s, "gaintune", "UTF8", uri.c_str(), nullptr};
    c_ = PQconnectdbParams(keys, values, /*expand_dbname=*/1);
    if (!c_) throw StoreError("cannot connect: out of memory");
    if (PQstatus(c_) != CONNECTION_OK) {
      const std::string msg = "cannot connect to " + Describe() + ": " + OneLine(PQerrorMessage(c_));
      PQfinish(c_);
      throw StoreError(msg);
    }
    try {
      Setup();
    } catch (...) {
      PQfinish(c_);
      throw;
    }
  }
  ~Connection() { PQfinish(c_); }
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  bool Lost() const { return PQstatus(c_) != CONNECTION_OK; }
  int Socket() const { return PQsocket(c_); }
  // Reads what the server sent; true when a notification was among it.
  bool ConsumeNotifications() {
    if (!PQconsumeInput(c_)) return false;
    bool any = false;
    while (PGnotify* n = PQnotifies(c_)) {
      any = true;
      PQfreemem(n);
    }
    return any;
  }
  bool Idle() const { return PQtransactionStatus(c_) == PQTRANS_IDLE; }

  // Re-establishes a lost connection: PQreset, 50 ms, 100 ms, ... (at most 1 s) apart, for
  // kReconnectBudget in all. Throws StoreError with libpq's last message.
  void Reconnect() {
    const auto deadline = std::chrono::steady_clock::now() + kReconnectBudget;
    auto delay = std::chrono::milliseconds(50);
    for (;;) {
      PQreset(c_);
      if (PQstatus(c_) == CONNECTION_OK) {
        Setup();
        return;
      }
      if (std::chrono::steady_clock::now() + delay > deadline)
        throw StoreError("the connection to " + Describe() + " was lost and could not be re-established within " +
                         std::to_string(kReconnectBudget.count() / 1000) + " s: " + OneLine(PQerrorMessage(c_)));
      std::this_thread::sleep_for(delay);
      delay = std::min(delay * 2, std::chrono::milliseconds(1000));
    }
  }

  // Runs one statement; throws StoreError with the server's (or libpq's) message.
  Result Exec(const char* sql, const std::vector<Param>& params = {}, bool binary_result = false) {
    std::vector<const char*> values(params.size());
    std::vector<int> lengths(params.size()), formats(params.size());
    std::vector<Oid> types(params.size());
    for (size_t i = 0; i < params.size(); ++i) {
      const Param& p = params[i];
      types[i] = p.type;
      if (p.null) {
        values[i] = nullptr;
      } else if (p.bytes) {
        if (p.bytes->size() > static_cast<size_t>(INT32_MAX)) throw StoreError("a value is larger than 2 GiB");
        values[i] = p.bytes->data();
        lengths[i] = static_cast<int>(p.bytes->size());
        formats[i] = 1;
      } else {
        values[i] = p.text ? p.text->c_str() : p.owned.c_str();
      }
    }
    Result r(PQexecParams(c_, sql, static_cast<int>(params.size()), types.data(),
                          values.data(), lengths.data(), formats.data(), binary_result ? 1 : 0));
    const ExecStatusType st = r ? PQresultStatus(r.get()) : PGRES_FATAL_ERROR;
    if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK) {
      const char* msg = r ? PQresultErrorMessage(r.get()) : "";
      throw StoreError(OneLine(msg && *msg ? msg : PQerrorMessage(c_)));
    }
    return r;
  }

  // Several statements without parameters (the migrations).
  void ExecScript(const char* sql) {
    Result r(PQexec(c_, sql));
    const ExecStatusType st = r ? PQresultStatus(r.get()) : PGRES_FATAL_ERROR;
    if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK) {
      const char* msg = r ? PQresultErrorMessage(r.get()) : "";
      throw StoreError(OneLine(msg && *msg ? msg : PQerrorMessage(c_)));
    }
  }

  // Ends a failed transaction; a connection that cannot is left to be closed.
  void RollbackQuietly() {
    if (!Lost() && !Idle()) Result(PQexec(c_, "ROLLBACK"));
  }

  // postgresql://user@host:port/db, never the password.
  std::string Describe() const {
    const char* host = PQhost(c_);
    const char* port = PQport(c_);
    const char* user = PQuser(c_);
    const char* db = PQdb(c_);
    std::string s = "postgresql://";
    if (user && *user) s += std::string(user) + "@";
    s += host && *host ? host : "localhost";
    if (port && *port) s += std::string(":") + port;
    if (db && *db) s += std::string("/") + db;
    return s;
  }

 private:
  void Setup() {
    // CREATE ... IF NOT EXISTS and the like send notices; libpq's default prints them on stderr.
    PQsetNoticeProcessor(c_, IgnoreNotice, nullptr);
    if (PQserverVersion(c_) < 90500) {
      const std::string msg = Describe() + " runs PostgreSQL " + std::to_string(PQserverVersion(c_)) +
                              ": the store needs 9.5 or newer (SKIP LOCKED, ON CONFLICT)";
      throw StoreError(msg);
    }
  }

  PGconn* c_ = nullptr;
};

// At most max connections, opened on demand; Take blocks while all are in use.
class Pool {
 public:
  Pool(std::string uri, int max) : uri_(std::move(uri)), max_(max) {}

  void Add(std::unique_ptr<Connection> c) {
    std::lock_guard<std::mutex> lock(m_);
    ++open_;
    idle_.push_back(std::move(c));
  }

  std::unique_ptr<Connection> Take() {
    {
      std::unique_lock<std::mutex> lock(m_);
      cv_.wait(lock, [&] { return !idle_.empty() || open_ < max_; });
      if (!idle_.empty()) {
        auto c = std::move(idle_.back());
        idle_.pop_back();
        return c;
      }
      ++open_;
    }
    // A new connection, outside the lock; with the same backoff as a reconnect (the server may
    // be restarting).
    const auto deadline = std::chrono::steady_clock::now() + kReconnectBudget;
    auto delay = std::chrono::milliseconds(50);
    for (;;) {
      try {
        return std::make_unique<Connection>(uri_);
      } catch (const StoreError&) {
        if (std::chrono::steady_clock::now() + delay > deadline) {
          Give(nullptr);
          throw;
        }
      }
      std::this_thread::sleep_for(delay);
      delay = std::min(delay * 2, std::chrono::milliseconds(1000));
    }
  }

  // Returns a connection taken; nullptr: it was closed.
  void Give(std::unique_ptr<Connection> c) {
    {
      std::lock_guard<std::mutex> lock(m_);
      if (c) idle_.push_back(std::move(c));
      else --open_;
    }
    cv_.notify_one();
  }

 private:
  const std::string uri_;
  const int max_;
  std::mutex m_;
  std::condition_variable cv_;
  std::vector<std::unique_ptr<Connection>> idle_;
  int open_ = 0;
};

// Brings the schema to `target` in one transaction under the advisory lock; throws when the
// database is newer than this code.
void Migrate(Connection& c, int target) {
  try {
    c.ExecScript("BEGIN");
    c.Exec("SELECT pg_advisory_xact_lock($1)", {Param::Int(kSchemaLockKey)});
    int version = 0;
    Result t = c.Exec("SELECT to_regclass('gaintune_schema') IS NOT NULL");
    if (std::strcmp(PQgetvalue(t.get(), 0, 0), "t") == 0) {
      Result v = c.Exec("SELECT max(version), count(*) FROM gaintune_schema");
      if (Int(v.get(), 0, 1) == 0) c.ExecScript("INSERT INTO gaintune_schema (version) VALUES (0)");
      else version = static_cast<int>(Int(v.get(), 0, 0));
    } else {
      c.ExecScript("CREATE TABLE gaintune_schema (version integer NOT NULL);"
                   "INSERT INTO gaintune_schema (version) VALUES (0)");
    }
    if (version > kLatestVersion)
      throw StoreError("the database's gaintune schema is version " + std::to_string(version) +
                       ", newer than this gaintune knows (version " + std::to_string(kLatestVersion) +
                       "): use a gaintune as new as the one that wrote it");
    for (const Migration& m : kMigrations) {
      if (m.version <= version || m.version > target) continue;
      try {
        c.ExecScript(m.sql);
      } catch (const StoreError& e) {
        throw StoreError("schema migration to version " + std::to_string(m.version) + ": " + e.what());
      }
    }
    if (target > version)
      c.Exec("UPDATE gaintune_schema SET version = $1", {Param::Int(target)});
    c.ExecScript("COMMIT");
  } catch (const StoreError& e) {
    c.RollbackQuietly();
    throw StoreError("store " + c.Describe() + ": " + e.what());
  }
}

enum class Tx { kRead, kWrite };

class PostgresStore : public Store, public TaskQueue {
 public:
  explicit PostgresStore(const std::string& uri, int schema_version = kLatestVersion)
      : pool_(uri, kMaxConnections), worker_(ProcessName()), uri_(uri) {
    std::unique_ptr<Connection> c;
    try {
      c = std::make_unique<Connection>(uri);
    } catch (const StoreError& e) {
      throw StoreError(std::string("store: ") + e.what());
    }
    Migrate(*c, schema_version);
    pool_.Add(std::move(c));
  }

  JobRecord CreateJob(const NewJob& job, bool* created) override {
    return Run("CreateJob", Tx::kWrite, [&](Connection& c) {
      const std::string id = NewJobId();
      const std::string sql = std::string(
                                  "INSERT INTO gaintune_jobs (id, state, command, problem_name, request_json, "
                                  "idempotency_key, progress_json) VALUES ($1, 'queued', $2, $3, $4, $5, $6) "
                                  "ON CONFLICT (idempotency_key) DO NOTHING RETURNING ") +
                              kJobColumns;
      const std::string get = std::string("SELECT ") + kJobColumns + " FROM gaintune_jobs WHERE idempotency_key = $1";
      // A key's job deleted between our conflict and our SELECT: insert again (at most twice).
      for (int round = 0; round < 3; ++round) {
        Result r = c.Exec(sql.c_str(), {Param::Text(id), Param::Text(job.command), Param::Text(job.problem_name),
                                        Param::Text(job.request_json), Param::TextOrNull(job.idempotency_key),
                                        Param::Text(job.progress_json)});
        if (PQntuples(r.get()) == 1) {
          if (created) *created = true;
          c.Exec("NOTIFY gaintune_tasks");  // idle workers wake (at commit)
          return ReadJob(r.get(), 0);
        }
        Result e = c.Exec(get.c_str(), {Param::Text(job.idempotency_key)});
        if (PQntuples(e.get()) == 1) {
          if (created) *created = false;
          return ReadJob(e.get(), 0);
        }
      }
      throw StoreError("the job of idempotency key " + job.idempotency_key + " keeps disappearing");
    });
  }

  std::optional<JobRecord> GetJob(const std::string& id) override {
    return Run("GetJob", Tx::kRead, [&](Connection& c) -> std::optional<JobRecord> {
      Result r = c.Exec((std::string("SELECT ") + kJobColumns + " FROM gaintune_jobs WHERE id = $1").c_str(),
                        {Param::Text(id)});
      if (PQntuples(r.get()) == 0) return std::nullopt;
      return ReadJob(r.get(), 0);
    });
  }

  std::vector<JobRecord> ListJobs(std::optional<JobState> state, int limit, const std::string& after_id) override {
    return Run("ListJobs", Tx::kRead, [&](Connection& c) {
      std::string sql = std::string("SELECT ") + kJobColumns + " FROM gaintune_jobs WHERE true";
      std::vector<Param> params;
      const std::string state_name = state ? std::string(ToString(*state)) : std::string();
      if (state) {
        params.push_back(Param::Text(state_name));
        sql += " AND state = $" + std::to_string(params.size());
      }
      if (!after_id.empty()) {
        params.push_back(Param::Text(after_id));
        sql += " AND seq < (SELECT seq FROM gaintune_jobs WHERE id = $" + std::to_string(params.size()) + ")";
      }
      sql += " ORDER BY seq DESC";
      if (limit >= 0) {  // SQLite's LIMIT -1: all
        params.push_back(Param::Int(limit));
        sql += " LIMIT $" + std::to_string(params.size());
      }
      Result r = c.Exec(sql.c_str(), params);
      std::vector<JobRecord> out;
      for (int i = 0; i < PQntuples(r.get()); ++i) out.push_back(ReadJob(r.get(), i));
      return out;
    });
  }

  std::optional<JobRecord> ClaimNextQueued() override {
    return Run("ClaimNextQueued", Tx::kWrite, [&](Connection& c) -> std::optional<JobRecord> {
      Result r = c.Exec((std::string("WITH next AS (SELECT seq FROM gaintune_jobs WHERE state = 'queued' "
                                     "ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED) "
                                     "UPDATE gaintune_jobs j SET state = 'running', started_at = now(), "
                                     "attempts = j.attempts + 1, worker = $1, heartbeat_at = now() "
                                     "FROM next WHERE j.seq = next.seq RETURNING ") +
                         kJobColumns)
                            .c_str(),
                        {Param::Text(worker_)});
      if (PQntuples(r.get()) == 0) return std::nullopt;
      return ReadJob(r.get(), 0);
    });
  }

  long AppendEvent(const std::string& id, const std::string& event_json, const std::string& progress_json) override {
    return Run("AppendEvent", Tx::kWrite, [&](Connection& c) {
      std::vector<Param> params = {Param::Text(id), Param::Text(event_json)};
      std::string set = "last_event = last_event + 1";
      if (!progress_json.empty()) {
        params.push_back(Param::Text(progress_json));
        set += ", progress_json = $3";
      }
      Result r = c.Exec(("WITH j AS (UPDATE gaintune_jobs SET " + set +
                         " WHERE id = $1 RETURNING id, last_event) "
                         "INSERT INTO gaintune_events (job_id, seq, body) SELECT id, last_event, $2 FROM j RETURNING seq")
                            .c_str(),
                        params);
      if (PQntuples(r.get()) == 0) throw StoreError("no job " + id);
      return static_cast<long>(Int(r.get(), 0, 0));
    });
  }

  std::vector<EventRecord> EventsAfter(const std::string& id, long after, int limit) override {
    return Run("EventsAfter", Tx::kRead, [&](Connection& c) {
      std::vector<Param> params = {Param::Text(id), Param::Int(after)};
      std::string sql = "SELECT seq, body FROM gaintune_events WHERE job_id = $1 AND seq > $2 ORDER BY seq";
      if (limit >= 0) {
        params.push_back(Param::Int(limit));
        sql += " LIMIT $3";
      }
      Result r = c.Exec(sql.c_str(), params);
      std::vector<EventRecord> out;
      for (int i = 0; i < PQntuples(r.get()); ++i)
        out.push_back({static_cast<long>(Int(r.get(), i, 0)), Text(r.get(), i, 1)});
      return out;
    });
  }

  long LastEventSequence(const std::string& id) override {
    return Run("LastEventSequence", Tx::kRead, [&](Connection& c) {
      Result r = c.Exec("SELECT last_event FROM gaintune_jobs WHERE id = $1", {Param::Text(id)});
      return PQntuples(r.get()) ? static_cast<long>(Int(r.get(), 0, 0)) : 0L;
    });
  }

  void SaveCheckpoints(const std::string& id, const std::string& checkpoints_json) override {
    Run("SaveCheckpoints", Tx::kWrite, [&](Connection& c) {
      c.Exec("UPDATE gaintune_jobs SET checkpoints_json = $2 WHERE id = $1",
             {Param::Text(id), Param::Text(checkpoints_json)});
      return 0;
    });
  }

  void PutArtifacts(const std::string& id, const std::map<std::string, std::string>& files) override {
    Run("PutArtifacts", Tx::kWrite, [&](Connection& c) {
      Result lock = c.Exec("SELECT 1 FROM gaintune_jobs WHERE id = $1 FOR NO KEY UPDATE", {Param::Text(id)});
      if (PQntuples(lock.get()) == 0) {
        if (files.empty()) return 0;  // as SQLite: nothing to insert, nothing to refuse
        throw StoreError("no job " + id);
      }
      c.Exec("DELETE FROM gaintune_artifacts WHERE job_id = $1", {Param::Text(id)});
      for (const auto& [path, content] : files)
        c.Exec("INSERT INTO gaintune_artifacts (job_id, path, content) VALUES ($1, $2, $3)",
               {Param::Text(id), Param::Text(path), Param::Bytes(content)});
      return 0;
    });
  }

  std::vector<ArtifactInfo> ListArtifacts(const std::string& id) override {
    return Run("ListArtifacts", Tx::kRead, [&](Connection& c) {
      Result r = c.Exec("SELECT path, octet_length(content) FROM gaintune_artifacts WHERE job_id = $1 "
                        "ORDER BY path COLLATE \"C\"",
                        {Param::Text(id)});
      std::vector<ArtifactInfo> out;
      for (int i = 0; i < PQntuples(r.get()); ++i) out.push_back({Text(r.get(), i, 0), Int(r.get(), i, 1)});
      return out;
    });
  }

  std::optional<std::string> GetArtifact(const std::string& id, const std::string& path) override {
    return Run("GetArtifact", Tx::kRead, [&](Connection& c) -> std::optional<std::string> {
      Result r = c.Exec("SELECT content FROM gaintune_artifacts WHERE job_id = $1 AND path = $2",
                        {Param::Text(id), Param::Text(path)}, /*binary_result=*/true);
      if (PQntuples(r.get()) == 0) return std::nullopt;
      return Text(r.get(), 0, 0);  // binary format: the bytes as stored
    });
  }

  void FinishJob(const std::string& id, JobState state, const std::string& error,
                 const std::string& document_name) override {
    Run("FinishJob", Tx::kWrite, [&](Connection& c) {
      const std::string state_name(ToString(state));
      c.Exec("UPDATE gaintune_jobs SET state = $2, error = $3, document_name = $4, finished_at = now() WHERE id = $1",
             {Param::Text(id), Param::Text(state_name), Param::Text(error), Param::Text(document_name)});
      return 0;
    });
  }

  bool CancelQueued(const std::string& id, const std::string& error) override {
    return Run("CancelQueued", Tx::kWrite, [&](Connection& c) {
      Result r = c.Exec("UPDATE gaintune_jobs SET state = 'cancelled', error = $2, finished_at = now() "
                        "WHERE id = $1 AND state = 'queued'",
                        {Param::Text(id), Param::Text(error)});
      return std::strcmp(PQcmdTuples(r.get()), "0") != 0;
    });
  }

  void RequeueJob(const std::string& id) override {
    Run("RequeueJob", Tx::kWrite, [&](Connection& c) {
      c.Exec("UPDATE gaintune_jobs SET state = 'queued', worker = NULL, heartbeat_at = NULL "
             "WHERE id = $1 AND state = 'running'",
             {Param::Text(id)});
      c.Exec("NOTIFY gaintune_tasks");
      return 0;
    });
  }

  std::vector<std::string> RequeueRunning() override {
    return Run("RequeueRunning", Tx::kWrite, [&](Connection& c) {
      // Locks the rows oldest first (two concurrent calls cannot deadlock), then updates them.
      // A job split into tasks is the workers' (their heartbeats and Reap look after it).
      Result r = c.Exec("WITH l AS (SELECT seq FROM gaintune_jobs j WHERE state = 'running' AND NOT EXISTS "
                        "(SELECT 1 FROM gaintune_tasks t WHERE t.job_id = j.id) ORDER BY seq FOR UPDATE), "
                        "r AS (UPDATE gaintune_jobs j SET state = 'queued', worker = NULL, heartbeat_at = NULL "
                        "FROM l WHERE j.seq = l.seq RETURNING j.id, j.seq) SELECT id FROM r ORDER BY seq");
      std::vector<std::string> ids;
      for (int i = 0; i < PQntuples(r.get()); ++i) ids.push_back(Text(r.get(), i, 0));
      if (!ids.empty()) c.Exec("NOTIFY gaintune_tasks");
      return ids;
    });
  }

  bool DeleteJob(const std::string& id) override {
    return Run("DeleteJob", Tx::kWrite, [&](Connection& c) {
      Result r = c.Exec("DELETE FROM gaintune_jobs WHERE id = $1 AND state IN ('succeeded', 'failed', 'cancelled')",
                        {Param::Text(id)});
      return std::strcmp(PQcmdTuples(r.get()), "0") != 0;
    });
  }

  // --- the task queue (store/task_queue.h) ---

  std::string WorkerName() const override { return worker_; }

  bool SplitJob(const std::string& job_id, const std::vector<std::string>& keys) override {
    return Run("SplitJob", Tx::kWrite, [&](Connection& c) {
      Result r = c.Exec("SELECT 1 FROM gaintune_jobs WHERE id = $1 AND state = 'running' AND worker = $2 FOR UPDATE",
                        {Param::Text(job_id), Param::Text(worker_)});
      if (PQntuples(r.get()) == 0) return false;
      // A job split before (its splitter died before the job ended) keeps its tasks and results.
      Result have = c.Exec("SELECT count(*) FROM gaintune_tasks WHERE job_id = $1", {Param::Text(job_id)});
      if (Int(have.get(), 0, 0) == 0) {
        std::vector<std::string> all = keys;
        all.push_back(kAssembleTask);
        for (size_t i = 0; i < all.size(); ++i)
          c.Exec("INSERT INTO gaintune_tasks (job_id, key, ord, state) VALUES ($1, $2, $3, 'queued')",
                 {Param::Text(job_id), Param::Text(all[i]), Param::Int(static_cast<long long>(i))});
      }
      // The job's own claim is over: its tasks carry the heartbeats now.
      c.Exec("UPDATE gaintune_jobs SET worker = NULL, heartbeat_at = NULL WHERE id = $1", {Param::Text(job_id)});
      c.Exec("NOTIFY gaintune_tasks");
      return true;
    });
  }

  std::optional<ClaimedTask> ClaimTask() override {
    return Run("ClaimTask", Tx::kWrite, [&](Connection& c) -> std::optional<ClaimedTask> {
      Result r = c.Exec(
          "WITH next AS (SELECT t.job_id, t.key FROM gaintune_tasks t JOIN gaintune_jobs j ON j.id = t.job_id "
          "  WHERE t.state = 'queued' AND j.state = 'running' AND NOT j.cancel_requested "
          "  AND (t.key <> $2 OR NOT EXISTS (SELECT 1 FROM gaintune_tasks u WHERE u.job_id = t.job_id "
          "                                  AND u.key <> $2 AND u.state <> 'done')) "
          "  ORDER BY j.seq, t.ord LIMIT 1 FOR UPDATE OF t SKIP LOCKED) "
          "UPDATE gaintune_tasks t SET state = 'running', worker = $1, attempts = t.attempts + 1, "
          "  heartbeat_at = now() FROM next WHERE t.job_id = next.job_id AND t.key = next.key "
          "RETURNING t.job_id, t.key, t.attempts, "
          "  (SELECT request_json FROM gaintune_jobs WHERE id = t.job_id), "
          "  (SELECT checkpoints_json FROM gaintune_jobs WHERE id = t.job_id)",
          {Param::Text(worker_), Param::Text(kAssembleTask)});
      if (PQntuples(r.get()) == 0) return std::nullopt;
      ClaimedTask t;
      t.job_id = Text(r.get(), 0, 0);
      t.key = Text(r.get(), 0, 1);
      t.attempts = static_cast<int>(Int(r.get(), 0, 2));
      t.request_json = Text(r.get(), 0, 3);
      t.checkpoints_json = Text(r.get(), 0, 4);
      return t;
    });
  }

  bool Heartbeat(const ClaimedTask& t) override {
    return Run("Heartbeat", Tx::kWrite, [&](Connection& c) {
      Result r = c.Exec(
          "UPDATE gaintune_tasks t SET heartbeat_at = now() FROM gaintune_jobs j "
          "WHERE t.job_id = $1 AND t.key = $2 AND t.worker = $3 AND t.state = 'running' AND j.id = t.job_id "
          "RETURNING j.state = 'running' AND NOT j.cancel_requested",
          {Param::Text(t.job_id), Param::Text(t.key), Param::Text(worker_)});
      return PQntuples(r.get()) == 1 && Text(r.get(), 0, 0) == "t";
    });
  }

  bool CompleteTask(const ClaimedTask& t, const std::string& result) override {
    return Run("CompleteTask", Tx::kWrite, [&](Connection& c) {
      Result r = c.Exec(
          "UPDATE gaintune_tasks SET state = 'done', result = $4, completions = completions + 1, "
          "finished_at = now(), heartbeat_at = NULL "
          "WHERE job_id = $1 AND key = $2 AND worker = $3 AND state = 'running' RETURNING 1",
          {Param::Text(t.job_id), Param::Text(t.key), Param::Text(worker_), Param::Text(result)});
      if (PQntuples(r.get()) == 0) return false;
      c.Exec("NOTIFY gaintune_tasks");
      return true;
    });
  }

  void ReleaseTask(const ClaimedTask& t) override {
    Run("ReleaseTask", Tx::kWrite, [&](Connection& c) {
      c.Exec("UPDATE gaintune_tasks SET state = 'queued', worker = NULL, heartbeat_at = NULL "
             "WHERE job_id = $1 AND key = $2 AND worker = $3 AND state = 'running'",
             {Param::Text(t.job_id), Param::Text(t.key), Param::Text(worker_)});
      c.Exec("NOTIFY gaintune_tasks");
      return 0;
    });
  }

  std::map<std::string, std::string> TaskResults(const std::string& job_id) override {
    return Run("TaskResults", Tx::kRead, [&](Connection& c) {
      Result r = c.Exec("SELECT key, result FROM gaintune_tasks WHERE job_id = $1 AND state = 'done' AND key <> $2",
                        {Param::Text(job_id), Param::Text(kAssembleTask)});
      std::map<std::string, std::string> out;
      for (int i = 0; i < PQntuples(r.get()); ++i) out[Text(r.get(), i, 0)] = Text(r.get(), i, 1);
      return out;
    });
  }

  bool FinishAssembly(const ClaimedTask& t, const std::map<std::string, std::string>& files, JobState state,
                      const std::string& error, const std::string& document_name) override {
    return Run("FinishAssembly", Tx::kWrite, [&](Connection& c) {
      Result r = c.Exec(
          "UPDATE gaintune_tasks SET state = 'done', completions = completions + 1, finished_at = now(), "
          "heartbeat_at = NULL WHERE job_id = $1 AND key = $2 AND worker = $3 AND state = 'running' RETURNING 1",
          {Param::Text(t.job_id), Param::Text(t.key), Param::Text(worker_)});
      if (PQntuples(r.get()) == 0) return false;
      c.Exec("DELETE FROM gaintune_artifacts WHERE job_id = $1", {Param::Text(t.job_id)});
      for (const auto& [path, content] : files)
        c.Exec("INSERT INTO gaintune_artifacts (job_id, path, content) VALUES ($1, $2, $3)",
               {Param::Text(t.job_id), Param::Text(path), Param::Bytes(content)});
      const std::string state_name(ToString(state));
      c.Exec("UPDATE gaintune_jobs SET state = $2, error = $3, document_name = $4, finished_at = now(), "
             "worker = NULL, heartbeat_at = NULL WHERE id = $1 AND state = 'running'",
             {Param::Text(t.job_id), Param::Text(state_name), Param::Text(error), Param::Text(document_name)});
      return true;
    });
  }

  bool RequestCancel(const std::string& job_id) override {
    return Run("RequestCancel", Tx::kWrite, [&](Connection& c) {
      Result r = c.Exec("UPDATE gaintune_jobs SET cancel_requested = true WHERE id = $1 AND state = 'running' "
                        "RETURNING 1",
                        {Param::Text(job_id)});
      c.Exec("NOTIFY gaintune_tasks");
      return PQntuples(r.get()) == 1;
    });
  }

  std::vector<std::string> Reap(double grace_s, int max_attempts) override {
    return Run("Reap", Tx::kWrite, [&](Connection& c) {
      std::vector<std::string> lines;
      const std::string grace = std::to_string(grace_s);
      // Silent tasks past their attempts fail their job (once: the job is then no longer running).
      Result dead = c.Exec(
          "SELECT t.job_id, t.key, t.attempts, coalesce(t.worker, '') FROM gaintune_tasks t "
          "JOIN gaintune_jobs j ON j.id = t.job_id WHERE t.state = 'running' AND j.state = 'running' "
          "AND t.heartbeat_at < now() - make_interval(secs => $1::float8) AND t.attempts >= $2 "
          "ORDER BY j.seq, t.ord FOR UPDATE OF t, j SKIP LOCKED",
          {Param::Text(grace), Param::Int(max_attempts)});
      for (int i = 0; i < PQntuples(dead.get()); ++i) {
        const std::string job = Text(dead.get(), i, 0), key = Text(dead.get(), i, 1);
        const std::string msg = "task " + key + " was lost " + Text(dead.get(), i, 2) +
                                " times (its worker, last " + Text(dead.get(), i, 3) + ", stopped sending heartbeats for " +
                                grace + " s); the job is failed after " + std::to_string(max_attempts) + " attempts";
        Result f = c.Exec("UPDATE gaintune_jobs SET state = 'failed', error = $2, finished_at = now() "
                          "WHERE id = $1 AND state = 'running' RETURNING 1",
                          {Param::Text(job), Param::Text(msg)});
        if (PQntuples(f.get())) lines.push_back("job " + job + " failed: " + msg);
      }
      Result back = c.Exec(
          "WITH l AS (SELECT t.job_id, t.key FROM gaintune_tasks t WHERE t.state = 'running' "
          "  AND t.heartbeat_at < now() - make_interval(secs => $1::float8) AND t.attempts < $2 "
          "  ORDER BY t.job_id, t.ord FOR UPDATE SKIP LOCKED) "
          "UPDATE gaintune_tasks t SET state = 'queued', worker = NULL, heartbeat_at = NULL FROM l "
          "WHERE t.job_id = l.job_id AND t.key = l.key RETURNING t.job_id, t.key, t.attempts",
          {Param::Text(grace), Param::Int(max_attempts)});
      for (int i = 0; i < PQntuples(back.get()); ++i)
        lines.push_back("job " + Text(back.get(), i, 0) + ": task " + Text(back.get(), i, 1) +
                        " re-queued (no heartbeat for " + grace + " s; attempt " + Text(back.get(), i, 2) + ")");
      Result cancelled = c.Exec(
          "UPDATE gaintune_jobs j SET state = 'cancelled', error = 'cancelled', finished_at = now(), worker = NULL, "
          "heartbeat_at = NULL WHERE j.state = 'running' AND j.cancel_requested AND NOT EXISTS "
          "(SELECT 1 FROM gaintune_tasks t WHERE t.job_id = j.id AND t.state = 'running') "
          "AND EXISTS (SELECT 1 FROM gaintune_tasks t WHERE t.job_id = j.id) RETURNING j.id");
      for (int i = 0; i < PQntuples(cancelled.get()); ++i)
        lines.push_back("job " + Text(cancelled.get(), i, 0) + " cancelled");
      if (PQntuples(back.get())) c.Exec("NOTIFY gaintune_tasks");
      return lines;
    });
  }

  void WaitForWork(double timeout_s) override {
    std::unique_lock<std::mutex> lock(listen_m_);
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    try {
      if (!listen_ || listen_->Lost()) {
        listen_.reset();
        listen_ = std::make_unique<Connection>(uri_);
        listen_->ExecScript("LISTEN gaintune_tasks");
      }
      if (listen_->ConsumeNotifications()) return;  // one came since the last wait
      for (;;) {
        const double left = std::chrono::duration<double>(until - std::chrono::steady_clock::now()).count();
        if (left <= 0) return;
        pollfd pfd{listen_->Socket(), POLLIN, 0};
        const int n = poll(&pfd, 1, static_cast<int>(std::ceil(left * 1000)));
        if (n < 0 && errno != EINTR) return;
        if (n > 0 && (listen_->ConsumeNotifications() || listen_->Lost())) return;
      }
    } catch (const StoreError&) {
      // The server is away: sleep out the timeout (the caller's next call reconnects).
      listen_.reset();
      std::this_thread::sleep_until(until);
    }
  }

  std::vector<TaskInfo> ListTasks(const std::string& job_id) override {
    return Run("ListTasks", Tx::kRead, [&](Connection& c) {
      Result r = c.Exec("SELECT key, state, coalesce(worker, ''), attempts, completions FROM gaintune_tasks "
                        "WHERE job_id = $1 ORDER BY ord",
                        {Param::Text(job_id)});
      std::vector<TaskInfo> out;
      for (int i = 0; i < PQntuples(r.get()); ++i)
        out.push_back({Text(r.get(), i, 0), Text(r.get(), i, 1), Text(r.get(), i, 2),
                       static_cast<int>(Int(r.get(), i, 3)), static_cast<int>(Int(r.get(), i, 4))});
      return out;
    });
  }

  std::map<JobState, long> CountByState() override {
    return Run("CountByState", Tx::kRead, [&](Connection& c) {
      std::map<JobState, long> out;
      for (const auto& e : VocabularyTable<JobState>()) out[e.value] = 0;
      Result r = c.Exec("SELECT state, count(*) FROM gaintune_jobs GROUP BY state");
      for (int i = 0; i < PQntuples(r.get()); ++i)
        if (auto st = TryParse<JobState>(Text(r.get(), i, 0))) out[*st] = static_cast<long>(Int(r.get(), i, 1));
      return out;
    });
  }

 private:
  // Runs f(connection) as one transaction on a pooled connection; see the top of the file for
  // the retry. Every failure is a StoreError "store: <what>: <message>".
  template <typename F>
  auto Run(const char* what, Tx tx, F f) -> decltype(f(std::declval<Connection&>())) {
    std::unique_ptr<Connection> c;
    try {
      c = pool_.Take();
    } catch (const StoreError& e) {
      throw StoreError(std::string("store: ") + what + ": " + e.what());
    }
    struct Return {
      Pool& pool;
      std::unique_ptr<Connection>& c;
      ~Return() {
        // A connection left inside a transaction (its ROLLBACK failed) is closed, not reused; a
        // lost one goes back to be re-established by its next call.
        if (c && !c->Lost() && !c->Idle()) c.reset();
        pool.Give(std::move(c));
      }
    } give_back{pool_, c};
    for (int attempt = 0;; ++attempt) {
      if (c->Lost()) {
        try {
          c->Reconnect();
        } catch (const StoreError& e) {
          throw StoreError(std::string("store: ") + what + ": " + e.what());
        }
      }
      bool commit_sent = false;
      try {
        if (tx == Tx::kWrite) c->ExecScript("BEGIN");
        auto r = f(*c);
        if (tx == Tx::kWrite) {
          commit_sent = true;
          c->ExecScript("COMMIT");
        }
        return r;
      } catch (const std::exception& e) {
        const bool lost = c->Lost();
        if (!lost) c->RollbackQuietly();
        // Nothing committed: a read, or a write whose COMMIT was not sent (the server rolls back
        // the transaction of a lost connection). Once.
        if (lost && attempt == 0 && (tx == Tx::kRead || !commit_sent)) continue;
        std::string msg = std::string("store: ") + what + ": " + e.what();
        if (lost && commit_sent)
          msg += " (the connection was lost during COMMIT: whether the transaction committed is unknown)";
        throw StoreError(msg);
      }
    }
  }

  Pool pool_;
  const std::string worker_;
  const std::string uri_;
  std::mutex listen_m_;
  std::unique_ptr<Connection> listen_;  // LISTEN gaintune_tasks (WaitForWork)
};

}  // namespace

std::unique_ptr<Store> OpenPostgresStore(const std::string& uri) { return std::make_unique<PostgresStore>(uri); }

namespace internal {
// For tests/store/store_conformance_test.cc only (not in a header): the schema version this code
// writes, and opening a database migrated only up to `version` (an older gaintune's database).
int PostgresSchemaVersion() { return kLatestVersion; }
void MigratePostgresTo(const std::string& uri, int version) {
  Connection c(uri);
  Migrate(c, version);
}
}  // namespace internal

}  // namespace gaintune::store
