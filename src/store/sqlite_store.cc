// The embedded store: one SQLite database in WAL mode. One connection, serialised by a mutex:
// every public call is one transaction (BEGIN IMMEDIATE ... COMMIT), rolled back when any step
// fails. synchronous = FULL: a committed transaction survives a crash of the process and of the
// machine.
#include <sqlite3.h>

#include <chrono>
#include <cstdio>
#include <mutex>
#include <random>
#include <thread>

#include "gaintune/store/store.h"
#include "store/job_id.h"

namespace gaintune {

template <>
const std::vector<VocabularyEntry<store::JobState>>& VocabularyTable<store::JobState>() {
  static const std::vector<VocabularyEntry<store::JobState>> table = {
      {store::JobState::kQueued, "queued", "waiting for a worker"},
      {store::JobState::kRunning, "running", "a worker runs it"},
      {store::JobState::kSucceeded, "succeeded", "finished; its result and artifacts are stored"},
      {store::JobState::kFailed, "failed", "stopped by an error; see its error"},
      {store::JobState::kCancelled, "cancelled", "stopped by a cancel request"},
  };
  return table;
}
template <>
const char* VocabularyKind<store::JobState>() {
  return "job status";
}

namespace store {
namespace {

// How long a call waits for a lock held by another connection (another process on the file).
constexpr int kBusyTimeout_ms = 5000;

double Now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

class Statement {
 public:
  Statement(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &st_, nullptr) != SQLITE_OK)
      throw StoreError(std::string("store: sqlite3_prepare_v2(") + sql + "): " + sqlite3_errmsg(db));
  }
  ~Statement() { sqlite3_finalize(st_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;
  Statement& Bind(int i, const std::string& s) {
    Check(sqlite3_bind_text(st_, i, s.data(), static_cast<int>(s.size()), SQLITE_TRANSIENT), "sqlite3_bind_text");
    return *this;
  }
  Statement& BindBlob(int i, const std::string& s) {
    Check(sqlite3_bind_blob(st_, i, s.data(), static_cast<int>(s.size()), SQLITE_TRANSIENT), "sqlite3_bind_blob");
    return *this;
  }
  Statement& BindNullIfEmpty(int i, const std::string& s) {
    if (s.empty()) Check(sqlite3_bind_null(st_, i), "sqlite3_bind_null");
    else Bind(i, s);
    return *this;
  }
  Statement& Bind(int i, double v) {
    Check(sqlite3_bind_double(st_, i, v), "sqlite3_bind_double");
    return *this;
  }
  Statement& Bind(int i, long long v) {
    Check(sqlite3_bind_int64(st_, i, v), "sqlite3_bind_int64");
    return *this;
  }
  // true: a row is there.
  bool Step() {
    const int rc = sqlite3_step(st_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw StoreError(std::string("store: sqlite3_step(") + sqlite3_sql(st_) + ") returned " + std::to_string(rc) +
                     ": " + sqlite3_errmsg(db_));
  }
  std::string Text(int c) const {
    const auto* p = reinterpret_cast<const char*>(sqlite3_column_blob(st_, c));
    return p ? std::string(p, static_cast<size_t>(sqlite3_column_bytes(st_, c))) : std::string();
  }
  double Real(int c) const { return sqlite3_column_double(st_, c); }
  long long Int(int c) const { return sqlite3_column_int64(st_, c); }

 private:
  void Check(int rc, const char* call) {
    if (rc != SQLITE_OK) throw StoreError(std::string("store: ") + call + " returned " + std::to_string(rc));
  }
  sqlite3* db_;
  sqlite3_stmt* st_ = nullptr;
};

constexpr const char* kJobColumns =
    "id, state, command, problem_name, request_json, idempotency_key, created_at, started_at, finished_at, "
    "error, progress_json, checkpoints_json, document_name, attempts";

JobRecord ReadJob(const Statement& s) {
  JobRecord r;
  r.id = s.Text(0);
  r.state = TryParse<JobState>(s.Text(1)).value_or(JobState::kFailed);
  r.command = s.Text(2);
  r.problem_name = s.Text(3);
  r.request_json = s.Text(4);
  r.idempotency_key = s.Text(5);
  r.created_at = s.Real(6);
  r.started_at = s.Real(7);
  r.finished_at = s.Real(8);
  r.error = s.Text(9);
  r.progress_json = s.Text(10);
  r.checkpoints_json = s.Text(11);
  r.document_name = s.Text(12);
  r.attempts = static_cast<int>(s.Int(13));
  return r;
}

class SqliteStore : public Store {
 public:
  explicit SqliteStore(const std::string& path) : path_(path) {
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                        nullptr) != SQLITE_OK) {
      const std::string msg = db_ ? sqlite3_errmsg(db_) : "out of memory";
      sqlite3_close(db_);
      throw StoreError("store " + path + ": cannot open: " + msg);
    }
    sqlite3_busy_timeout(db_, kBusyTimeout_ms);
    try {
      // Switching a fresh database to WAL takes an exclusive lock. When several processes open
      // it at once, SQLite can answer SQLITE_BUSY at once, without waiting in the busy handler
      // (its deadlock avoidance: "PRAGMA journal_mode=WAL: database is locked"), so the switch
      // is retried within the busy timeout.
      for (int waited_ms = 0;; waited_ms += 10) {
        const int rc = sqlite3_exec(db_, "PRAGMA journal_mode=WAL", nullptr, nullptr, nullptr);
        if (rc == SQLITE_OK) break;
        if ((rc != SQLITE_BUSY && rc != SQLITE_LOCKED) || waited_ms >= kBusyTimeout_ms) {
          Exec("PRAGMA journal_mode=WAL");  // once more, to report the error with its message
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
      Exec("PRAGMA synchronous=FULL");
      Exec("PRAGMA foreign_keys=ON");
      Exec("CREATE TABLE IF NOT EXISTS jobs ("
           " seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT NOT NULL UNIQUE, state TEXT NOT NULL,"
           " command TEXT NOT NULL, problem_name TEXT NOT NULL, request_json TEXT NOT NULL,"
           " idempotency_key TEXT UNIQUE, created_at REAL NOT NULL, started_at REAL NOT NULL DEFAULT 0,"
           " finished_at REAL NOT NULL DEFAULT 0, error TEXT NOT NULL DEFAULT '',"
           " progress_json TEXT NOT NULL DEFAULT '', checkpoints_json TEXT NOT NULL DEFAULT '',"
           " document_name TEXT NOT NULL DEFAULT '', attempts INTEGER NOT NULL DEFAULT 0,"
           " last_event INTEGER NOT NULL DEFAULT 0)");
      Exec("CREATE INDEX IF NOT EXISTS jobs_by_state ON jobs(state, seq)");
      Exec("CREATE TABLE IF NOT EXISTS events (job_id TEXT NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,"
           " seq INTEGER NOT NULL, body TEXT NOT NULL, PRIMARY KEY (job_id, seq)) WITHOUT ROWID");
      Exec("CREATE TABLE IF NOT EXISTS artifacts (job_id TEXT NOT NULL REFERENCES jobs(id) ON DELETE CASCADE,"
           " path TEXT NOT NULL, content BLOB NOT NULL, PRIMARY KEY (job_id, path)) WITHOUT ROWID");
    } catch (...) {
      sqlite3_close(db_);
      throw;
    }
  }
  ~SqliteStore() override { sqlite3_close(db_); }

  JobRecord CreateJob(const NewJob& job, bool* created) override {
    return Transaction("CreateJob", [&]() {
      if (!job.idempotency_key.empty()) {
        Statement s(db_, (std::string("SELECT ") + kJobColumns + " FROM jobs WHERE idempotency_key = ?").c_str());
        s.Bind(1, job.idempotency_key);
        if (s.Step()) {
          if (created) *created = false;
          return ReadJob(s);
        }
      }
      JobRecord r;
      r.id = NewJobId();
      r.command = job.command;
      r.problem_name = job.problem_name;
      r.request_json = job.request_json;
      r.idempotency_key = job.idempotency_key;
      r.created_at = Now();
      r.progress_json = job.progress_json;
      Statement s(db_,
                  "INSERT INTO jobs (id, state, command, problem_name, request_json, idempotency_key, created_at,"
                  " progress_json) VALUES (?, 'queued', ?, ?, ?, ?, ?, ?)");
      s.Bind(1, r.id).Bind(2, r.command).Bind(3, r.problem_name).Bind(4, r.request_json);
      s.BindNullIfEmpty(5, r.idempotency_key).Bind(6, r.created_at).Bind(7, r.progress_json);
      s.Step();
      if (created) *created = true;
      return r;
    });
  }

  std::optional<JobRecord> GetJob(const std::string& id) override {
    std::lock_guard<std::mutex> lock(m_);
    return GetLocked(id);
  }

  std::vector<JobRecord> ListJobs(std::optional<JobState> state, int limit, const std::string& after_id) override {
    std::lock_guard<std::mutex> lock(m_);
    std::string sql = std::string("SELECT ") + kJobColumns + " FROM jobs WHERE 1";
    if (state) sql += " AND state = ?1";
    if (!after_id.empty()) sql += " AND seq < (SELECT seq FROM jobs WHERE id = ?2)";
    sql += " ORDER BY seq DESC LIMIT ?3";
    Statement s(db_, sql.c_str());
    if (state) s.Bind(1, std::string(ToString(*state)));
    if (!after_id.empty()) s.Bind(2, after_id);
    s.Bind(3, static_cast<long long>(limit));
    std::vector<JobRecord> out;
    while (s.Step()) out.push_back(ReadJob(s));
    return out;
  }

  std::optional<JobRecord> ClaimNextQueued() override {
    return Transaction("ClaimNextQueued", [&]() -> std::optional<JobRecord> {
      std::string id;
      {
        Statement s(db_, "SELECT id FROM jobs WHERE state = 'queued' ORDER BY seq LIMIT 1");
        if (!s.Step()) return std::nullopt;
        id = s.Text(0);
      }
      Statement u(db_, "UPDATE jobs SET state = 'running', started_at = ?, attempts = attempts + 1 WHERE id = ?");
      u.Bind(1, Now()).Bind(2, id);
      u.Step();
      return GetLocked(id);
    });
  }

  long AppendEvent(const std::string& id, const std::string& event_json, const std::string& progress_json) override {
    return Transaction("AppendEvent", [&]() {
      long seq = 0;
      {
        Statement s(db_, "SELECT last_event FROM jobs WHERE id = ?");
        s.Bind(1, id);
        if (!s.Step()) throw StoreError("store: AppendEvent: no job " + id);
        seq = static_cast<long>(s.Int(0)) + 1;
      }
      Statement e(db_, "INSERT INTO events (job_id, seq, body) VALUES (?, ?, ?)");
      e.Bind(1, id).Bind(2, static_cast<long long>(seq)).Bind(3, event_json);
      e.Step();
      if (progress_json.empty()) {
        Statement u(db_, "UPDATE jobs SET last_event = ? WHERE id = ?");
        u.Bind(1, static_cast<long long>(seq)).Bind(2, id);
        u.Step();
      } else {
        Statement u(db_, "UPDATE jobs SET last_event = ?, progress_json = ? WHERE id = ?");
        u.Bind(1, static_cast<long long>(seq)).Bind(2, progress_json).Bind(3, id);
        u.Step();
      }
      return seq;
    });
  }

  std::vector<EventRecord> EventsAfter(const std::string& id, long after, int limit) override {
    std::lock_guard<std::mutex> lock(m_);
    Statement s(db_, "SELECT seq, body FROM events WHERE job_id = ? AND seq > ? ORDER BY seq LIMIT ?");
    s.Bind(1, id).Bind(2, static_cast<long long>(after)).Bind(3, static_cast<long long>(limit));
    std::vector<EventRecord> out;
    while (s.Step()) out.push_back({static_cast<long>(s.Int(0)), s.Text(1)});
    return out;
  }

  long LastEventSequence(const std::string& id) override {
    std::lock_guard<std::mutex> lock(m_);
    Statement s(db_, "SELECT last_event FROM jobs WHERE id = ?");
    s.Bind(1, id);
    return s.Step() ? static_cast<long>(s.Int(0)) : 0;
  }

  void SaveCheckpoints(const std::string& id, const std::string& checkpoints_json) override {
    Transaction("SaveCheckpoints", [&]() {
      Statement u(db_, "UPDATE jobs SET checkpoints_json = ? WHERE id = ?");
      u.Bind(1, checkpoints_json).Bind(2, id);
      u.Step();
      return 0;
    });
  }

  void PutArtifacts(const std::string& id, const std::map<std::string, std::string>& files) override {
    Transaction("PutArtifacts", [&]() {
      Statement d(db_, "DELETE FROM artifacts WHERE job_id = ?");
      d.Bind(1, id);
      d.Step();
      for (const auto& [path, content] : files) {
        Statement s(db_, "INSERT INTO artifacts (job_id, path, content) VALUES (?, ?, ?)");
        s.Bind(1, id).Bind(2, path).BindBlob(3, content);
        s.Step();
      }
      return 0;
    });
  }

  std::vector<ArtifactInfo> ListArtifacts(const std::string& id) override {
    std::lock_guard<std::mutex> lock(m_);
    Statement s(db_, "SELECT path, length(content) FROM artifacts WHERE job_id = ? ORDER BY path");
    s.Bind(1, id);
    std::vector<ArtifactInfo> out;
    while (s.Step()) out.push_back({s.Text(0), s.Int(1)});
    return out;
  }

  std::optional<std::string> GetArtifact(const std::string& id, const std::string& path) override {
    std::lock_guard<std::mutex> lock(m_);
    Statement s(db_, "SELECT content FROM artifacts WHERE job_id = ? AND path = ?");
    s.Bind(1, id).Bind(2, path);
    if (!s.Step()) return std::nullopt;
    return s.Text(0);
  }

  void FinishJob(const std::string& id, JobState state, const std::string& error,
                 const std::string& document_name) override {
    Transaction("FinishJob", [&]() {
      Statement u(db_, "UPDATE jobs SET state = ?, error = ?, document_name = ?, finished_at = ? WHERE id = ?");
      u.Bind(1, std::string(ToString(state))).Bind(2, error).Bind(3, document_name).Bind(4, Now()).Bind(5, id);
      u.Step();
      return 0;
    });
  }

  bool CancelQueued(const std::string& id, const std::string& error) override {
    return Transaction("CancelQueued", [&]() {
      Statement u(db_, "UPDATE jobs SET state = 'cancelled', error = ?, finished_at = ? WHERE id = ? AND state = 'queued'");
      u.Bind(1, error).Bind(2, Now()).Bind(3, id);
      u.Step();
      return sqlite3_changes(db_) > 0;
    });
  }

  void RequeueJob(const std::string& id) override {
    Transaction("RequeueJob", [&]() {
      Statement u(db_, "UPDATE jobs SET state = 'queued' WHERE id = ? AND state = 'running'");
      u.Bind(1, id);
      u.Step();
      return 0;
    });
  }

  std::vector<std::string> RequeueRunning() override {
    return Transaction("RequeueRunning", [&]() {
      std::vector<std::string> ids;
      {
        Statement s(db_, "SELECT id FROM jobs WHERE state = 'running' ORDER BY seq");
        while (s.Step()) ids.push_back(s.Text(0));
      }
      Statement u(db_, "UPDATE jobs SET state = 'queued' WHERE state = 'running'");
      u.Step();
      return ids;
    });
  }

  bool DeleteJob(const std::string& id) override {
    return Transaction("DeleteJob", [&]() {
      Statement u(db_, "DELETE FROM jobs WHERE id = ? AND state IN ('succeeded', 'failed', 'cancelled')");
      u.Bind(1, id);
      u.Step();
      return sqlite3_changes(db_) > 0;
    });
  }

  std::map<JobState, long> CountByState() override {
    std::lock_guard<std::mutex> lock(m_);
    std::map<JobState, long> out;
    for (const auto& e : VocabularyTable<JobState>()) out[e.value] = 0;
    Statement s(db_, "SELECT state, count(*) FROM jobs GROUP BY state");
    while (s.Step())
      if (auto st = TryParse<JobState>(s.Text(0))) out[*st] = static_cast<long>(s.Int(1));
    return out;
  }

 private:
  void Exec(const char* sql) {
    char* err = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
      const std::string msg = err ? err : sqlite3_errmsg(db_);
      sqlite3_free(err);
      throw StoreError(std::string("store ") + path_ + ": " + sql + ": " + msg);
    }
  }

  std::optional<JobRecord> GetLocked(const std::string& id) {
    Statement s(db_, (std::string("SELECT ") + kJobColumns + " FROM jobs WHERE id = ?").c_str());
    s.Bind(1, id);
    if (!s.Step()) return std::nullopt;
    return ReadJob(s);
  }

  // Runs f inside BEGIN IMMEDIATE ... COMMIT under the mutex; rolls back and rethrows (naming the
  // call) when anything fails, the COMMIT included (SQLITE_FULL on a full disk).
  template <typename F>
  auto Transaction(const char* what, F f) -> decltype(f()) {
    std::lock_guard<std::mutex> lock(m_);
    try {
      Exec("BEGIN IMMEDIATE");
    } catch (const StoreError& e) {
      throw StoreError(std::string("store: ") + what + ": " + e.what());
    }
    try {
      auto r = f();
      Exec("COMMIT");
      return r;
    } catch (const std::exception& e) {
      sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
      throw StoreError(std::string("store: ") + what + ": " + e.what());
    }
  }

  std::string path_;
  sqlite3* db_ = nullptr;
  std::mutex m_;
};

}  // namespace

std::unique_ptr<Store> OpenSqliteStore(const std::string& path) { return std::make_unique<SqliteStore>(path); }

}  // namespace store
}  // namespace gaintune
