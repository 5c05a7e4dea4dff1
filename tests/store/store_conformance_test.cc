// The job store's contract (gaintune/store/store.h), one set of test bodies run against every
// implementation: the SQLite store on a temporary file and the PostgreSQL store on a database of
// its own (CREATE DATABASE with a random name, dropped afterwards, so tests run in parallel).
// Then the PostgreSQL store's own cases: a lost connection, schema versions, the worker columns.
//
// The PostgreSQL cases need a server: GAINTUNE_TEST_POSTGRES_URI (a superuser's URI, e.g. from
//   eval "$(bash tests/store/pg_cluster.sh start)"
// ); without it they are skipped with a message saying so.
#include <libpq-fe.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <ostream>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "gaintune/store/postgres.h"
#include "gaintune/store/store.h"
#include "gaintune/store/task_queue.h"

namespace gaintune::store::internal {
// src/store/postgres_store.cc: test hooks, not in a header.
int PostgresSchemaVersion();
void MigratePostgresTo(const std::string& uri, int version);
}  // namespace gaintune::store::internal

namespace gaintune::store {
namespace {

namespace fs = std::filesystem;

const char* kUriVariable = "GAINTUNE_TEST_POSTGRES_URI";
const char* kSkipMessage =
    "GAINTUNE_TEST_POSTGRES_URI is not set: no PostgreSQL server to test against (start a throw-away one with "
    "eval \"$(bash tests/store/pg_cluster.sh start)\" and stop it with "
    "bash tests/store/pg_cluster.sh stop \"$GAINTUNE_TEST_POSTGRES_DIR\")";

std::string RandomHex(int digits) {
  static std::mutex m;
  static std::mt19937_64 rng{std::random_device{}()};
  std::lock_guard<std::mutex> lock(m);
  std::string s;
  for (int i = 0; i < digits; ++i) s += "0123456789abcdef"[rng() % 16];
  return s;
}

// The URI (or key=value string) naming the database `db` instead of its own.
std::string WithDatabase(const std::string& uri, const std::string& db) {
  const auto scheme = uri.find("://");
  if (scheme == std::string::npos) return uri + " dbname=" + db;
  const auto query = uri.find('?', scheme + 3);
  const auto slash = uri.find('/', scheme + 3);
  const auto path_end = query == std::string::npos ? uri.size() : query;
  if (slash == std::string::npos || slash > path_end) return uri.substr(0, path_end) + "/" + db + uri.substr(path_end);
  return uri.substr(0, slash) + "/" + db + uri.substr(path_end);
}

// A plain libpq connection of the tests' own (an administrator's view of the database).
class PgConnection {
 public:
  explicit PgConnection(const std::string& uri) : c_(PQconnectdb(uri.c_str())) {
    if (PQstatus(c_) != CONNECTION_OK) {
      const std::string msg = PQerrorMessage(c_);
      PQfinish(c_);
      throw std::runtime_error("test: cannot connect to " + uri + ": " + msg);
    }
  }
  ~PgConnection() { PQfinish(c_); }
  PgConnection(const PgConnection&) = delete;
  PgConnection& operator=(const PgConnection&) = delete;
  // The first value of the first row ("" when none).
  std::string Query(const std::string& sql) {
    PGresult* r = PQexec(c_, sql.c_str());
    const auto st = PQresultStatus(r);
    if (st != PGRES_TUPLES_OK && st != PGRES_COMMAND_OK) {
      const std::string msg = PQresultErrorMessage(r);
      PQclear(r);
      throw std::runtime_error("test: " + sql + ": " + msg);
    }
    std::string v = PQntuples(r) > 0 && PQnfields(r) > 0 ? PQgetvalue(r, 0, 0) : "";
    PQclear(r);
    return v;
  }

 private:
  PGconn* c_;
};

// A fresh, empty database of one implementation.
class Backend {
 public:
  virtual ~Backend() = default;
  virtual std::unique_ptr<Store> Open() = 0;
};

class SqliteBackend : public Backend {
 public:
  SqliteBackend() {
    std::string tmpl = (fs::temp_directory_path() / "gaintune-store-test-XXXXXX").string();
    if (!mkdtemp(tmpl.data())) throw std::runtime_error("test: mkdtemp failed");
    dir_ = tmpl;
  }
  ~SqliteBackend() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::unique_ptr<Store> Open() override { return OpenSqliteStore(dir_ + "/gaintune.db"); }

 private:
  std::string dir_;
};

class PostgresBackend : public Backend {
 public:
  explicit PostgresBackend(const std::string& base_uri)
      : admin_(base_uri), db_("gaintune_test_" + RandomHex(16)), uri_(WithDatabase(base_uri, db_)) {
    admin_.Query("CREATE DATABASE " + db_);
  }
  ~PostgresBackend() override {
    try {
      admin_.Query("DROP DATABASE IF EXISTS " + db_ + " WITH (FORCE)");
    } catch (const std::exception& e) {
      ADD_FAILURE() << e.what();
    }
  }
  std::unique_ptr<Store> Open() override { return OpenPostgresStore(uri_); }
  const std::string& uri() const { return uri_; }
  // Terminates every connection to the test database (the stores' pools) and waits for them to
  // end; returns how many.
  int TerminateConnections() {
    return std::stoi(admin_.Query("SELECT count(*) FILTER (WHERE pg_terminate_backend(pid, 10000)) "
                                  "FROM pg_stat_activity WHERE datname = '" + db_ + "'"));
  }
  // The first value of a query in the test database, on a connection of its own.
  std::string Query(const std::string& sql) { return PgConnection(uri_).Query(sql); }

 private:
  PgConnection admin_;
  std::string db_, uri_;
};

enum class Kind { kSqlite, kPostgres };
void PrintTo(Kind k, std::ostream* os) { *os << (k == Kind::kSqlite ? "SQLite" : "PostgreSQL"); }

// Threads that start together and whose exceptions become test failures.
class Threads {
 public:
  template <typename F>
  void Run(int n, F f) {
    std::mutex m;
    std::condition_variable cv;
    int waiting = 0;
    std::vector<std::thread> threads;
    for (int t = 0; t < n; ++t) {
      threads.emplace_back([&, t] {
        {
          std::unique_lock<std::mutex> lock(m);
          if (++waiting == n) cv.notify_all();
          else cv.wait(lock, [&] { return waiting == n; });
        }
        try {
          f(t);
        } catch (const std::exception& e) {
          std::lock_guard<std::mutex> lock(m);
          errors.push_back("thread " + std::to_string(t) + ": " + e.what());
        }
      });
    }
    for (auto& th : threads) th.join();
  }
  std::vector<std::string> errors;
};

double WallNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

NewJob MakeJob(const std::string& problem, const std::string& key = "") {
  NewJob j;
  j.command = "tune";
  j.problem_name = problem;
  j.request_json = R"({"problem":")" + problem + R"(","command":"tune"})";
  j.idempotency_key = key;
  j.progress_json = R"({"designs":[]})";
  return j;
}

void ExpectSameJob(const JobRecord& a, const JobRecord& b) {
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.state, b.state);
  EXPECT_EQ(a.command, b.command);
  EXPECT_EQ(a.problem_name, b.problem_name);
  EXPECT_EQ(a.request_json, b.request_json);
  EXPECT_EQ(a.idempotency_key, b.idempotency_key);
  EXPECT_DOUBLE_EQ(a.created_at, b.created_at);
  EXPECT_DOUBLE_EQ(a.started_at, b.started_at);
  EXPECT_DOUBLE_EQ(a.finished_at, b.finished_at);
  EXPECT_EQ(a.error, b.error);
  EXPECT_EQ(a.progress_json, b.progress_json);
  EXPECT_EQ(a.checkpoints_json, b.checkpoints_json);
  EXPECT_EQ(a.document_name, b.document_name);
  EXPECT_EQ(a.attempts, b.attempts);
}

std::vector<std::string> Ids(const std::vector<JobRecord>& jobs) {
  std::vector<std::string> ids;
  for (const auto& j : jobs) ids.push_back(j.id);
  return ids;
}

// ---- The contract, for every implementation ----------------------------------------------------

class StoreConformance : public ::testing::TestWithParam<Kind> {
 protected:
  void SetUp() override {
    backend_ = MakeBackend();
    if (!backend_) GTEST_SKIP() << kSkipMessage;
    store_ = backend_->Open();
  }
  void TearDown() override {
    store_.reset();
    backend_.reset();
  }
  // nullptr: PostgreSQL without a server to test against.
  std::unique_ptr<Backend> MakeBackend() {
    if (GetParam() == Kind::kSqlite) return std::make_unique<SqliteBackend>();
    const char* uri = std::getenv(kUriVariable);
    if (!uri || !*uri) return nullptr;
    return std::make_unique<PostgresBackend>(uri);
  }
  Store& store() { return *store_; }

  std::unique_ptr<Backend> backend_;
  std::unique_ptr<Store> store_;
};

TEST_P(StoreConformance, CreateAndGetRoundTripEveryField) {
  NewJob n = MakeJob("kubota-m110x");
  n.request_json = "{\"problem\":\"caf\xc3\xa9 \xf0\x9f\x9a\x9c\",\"quote\":\"a'b\\\"c\",\"path\":\"C:\\\\x\",\"nl\":\"l1\\nl2\"}\n";
  n.progress_json = R"({"designs":[{"name":"tuned","evaluations":0,"budget":400}]})";
  bool created = false;
  const double before = WallNow();
  const JobRecord r = store().CreateJob(n, &created);
  EXPECT_TRUE(created);
  ASSERT_EQ(r.id.size(), 16u) << r.id;
  EXPECT_TRUE(std::all_of(r.id.begin(), r.id.end(), [](char c) { return std::isxdigit(c) && !std::isupper(c); }))
      << r.id;
  EXPECT_EQ(r.state, JobState::kQueued);
  EXPECT_EQ(r.command, "tune");
  EXPECT_EQ(r.problem_name, "kubota-m110x");
  EXPECT_EQ(r.request_json, n.request_json);
  EXPECT_EQ(r.progress_json, n.progress_json);
  EXPECT_EQ(r.idempotency_key, "");
  EXPECT_EQ(r.started_at, 0);
  EXPECT_EQ(r.finished_at, 0);
  EXPECT_EQ(r.attempts, 0);
  EXPECT_EQ(r.error, "");
  EXPECT_EQ(r.checkpoints_json, "");
  EXPECT_EQ(r.document_name, "");
  // Unix seconds (the database's clock for PostgreSQL: the same machine here).
  EXPECT_NEAR(r.created_at, before, 60.0);

  const auto got = store().GetJob(r.id);
  ASSERT_TRUE(got.has_value());
  ExpectSameJob(*got, r);
  EXPECT_FALSE(store().GetJob("0000000000000000").has_value());
  EXPECT_FALSE(store().GetJob("").has_value());
  EXPECT_FALSE(store().GetJob("x'; DROP TABLE jobs; --").has_value());

  // Creation times: non-decreasing, with sub-second resolution (the API shows milliseconds).
  double last = r.created_at;
  bool fractional = r.created_at != static_cast<double>(static_cast<long long>(r.created_at));
  for (int i = 0; i < 5; ++i) {
    const JobRecord k = store().CreateJob(MakeJob("p" + std::to_string(i)), nullptr);
    EXPECT_GE(k.created_at, last);
    last = k.created_at;
    fractional |= k.created_at != static_cast<double>(static_cast<long long>(k.created_at));
    EXPECT_NE(k.id, r.id);
  }
  EXPECT_TRUE(fractional) << "created_at has whole seconds only";
}

TEST_P(StoreConformance, ListJobsPagesNewestFirstAndFiltersByState) {
  std::vector<std::string> ids;
  for (int i = 0; i < 7; ++i) ids.push_back(store().CreateJob(MakeJob("p" + std::to_string(i)), nullptr).id);
  const std::vector<std::string> newest_first(ids.rbegin(), ids.rend());
  EXPECT_EQ(Ids(store().ListJobs(std::nullopt, 100, "")), newest_first);

  std::vector<std::string> paged;
  std::string after;
  int pages = 0;
  for (;; ++pages) {
    const auto page = store().ListJobs(std::nullopt, 3, after);
    ASSERT_LE(page.size(), 3u);
    if (page.empty()) break;
    for (const auto& j : page) paged.push_back(j.id);
    after = page.back().id;
  }
  EXPECT_EQ(pages, 3);
  EXPECT_EQ(paged, newest_first);

  const auto claimed = store().ClaimNextQueued();
  ASSERT_TRUE(claimed.has_value());
  EXPECT_EQ(claimed->id, ids[0]);
  ASSERT_TRUE(store().CancelQueued(ids[1], "not needed"));
  EXPECT_EQ(Ids(store().ListJobs(JobState::kQueued, 100, "")),
            (std::vector<std::string>{ids[6], ids[5], ids[4], ids[3], ids[2]}));
  EXPECT_EQ(Ids(store().ListJobs(JobState::kRunning, 100, "")), (std::vector<std::string>{ids[0]}));
  EXPECT_EQ(Ids(store().ListJobs(JobState::kCancelled, 100, "")), (std::vector<std::string>{ids[1]}));
  EXPECT_TRUE(store().ListJobs(JobState::kSucceeded, 100, "").empty());
  EXPECT_EQ(Ids(store().ListJobs(JobState::kQueued, 2, ids[5])), (std::vector<std::string>{ids[4], ids[3]}));
  EXPECT_TRUE(store().ListJobs(std::nullopt, 0, "").empty());
  EXPECT_TRUE(store().ListJobs(std::nullopt, 10, "no-such-job").empty());
  EXPECT_TRUE(store().ListJobs(std::nullopt, 10, ids[0]).empty());  // nothing older than the oldest
}

TEST_P(StoreConformance, IdempotencyKeyNamesOneJob) {
  bool created = false;
  const JobRecord a = store().CreateJob(MakeJob("first", "key-1"), &created);
  EXPECT_TRUE(created);
  EXPECT_EQ(a.idempotency_key, "key-1");
  NewJob again = MakeJob("second", "key-1");
  again.command = "bench";
  created = true;
  const JobRecord b = store().CreateJob(again, &created);
  EXPECT_FALSE(created);
  ExpectSameJob(b, a);  // the first job as it was submitted, not the second request
  const JobRecord c = store().CreateJob(MakeJob("third", "key-2 \xc3\xa9"), &created);
  EXPECT_TRUE(created);
  EXPECT_NE(c.id, a.id);
  EXPECT_EQ(store().GetJob(c.id)->idempotency_key, "key-2 \xc3\xa9");
  // No key: a new job every time.
  const JobRecord d = store().CreateJob(MakeJob("none"), &created);
  EXPECT_TRUE(created);
  const JobRecord e = store().CreateJob(MakeJob("none"), &created);
  EXPECT_TRUE(created);
  EXPECT_NE(d.id, e.id);
  EXPECT_EQ(store().CountByState()[JobState::kQueued], 4);
  // The key stays with its job once it finished, too.
  ASSERT_TRUE(store().CancelQueued(a.id, "x"));
  EXPECT_EQ(store().CreateJob(MakeJob("fourth", "key-1"), &created).id, a.id);
  EXPECT_FALSE(created);
}

TEST_P(StoreConformance, ConcurrentDuplicatePostsGetTheFirstJob) {
  // 8 threads on two stores (two front ends on one database) submit the same key at once.
  auto other = backend_->Open();
  for (int round = 0; round < 5; ++round) {
    const std::string key = "dup-" + std::to_string(round);
    std::vector<std::string> ids(8);
    std::vector<int> created(8, 0);
    Threads threads;
    threads.Run(8, [&](int t) {
      Store& s = t % 2 ? *other : store();
      bool c = false;
      ids[t] = s.CreateJob(MakeJob("dup", key), &c).id;
      created[t] = c;
    });
    ASSERT_TRUE(threads.errors.empty()) << threads.errors.front();
    EXPECT_EQ(std::set<std::string>(ids.begin(), ids.end()).size(), 1u) << "round " << round;
    EXPECT_EQ(std::count(created.begin(), created.end(), 1), 1) << "round " << round;
  }
  EXPECT_EQ(store().ListJobs(std::nullopt, 100, "").size(), 5u);
}

TEST_P(StoreConformance, ClaimTakesTheOldestQueuedJob) {
  EXPECT_FALSE(store().ClaimNextQueued().has_value());
  std::vector<JobRecord> jobs;
  for (int i = 0; i < 3; ++i) jobs.push_back(store().CreateJob(MakeJob("p" + std::to_string(i)), nullptr));
  ASSERT_TRUE(store().CancelQueued(jobs[1].id, "skip me"));
  for (int i : {0, 2}) {
    const auto c = store().ClaimNextQueued();
    ASSERT_TRUE(c.has_value());
    EXPECT_EQ(c->id, jobs[i].id);
    EXPECT_EQ(c->state, JobState::kRunning);
    EXPECT_EQ(c->attempts, 1);
    EXPECT_GT(c->started_at, 0);
    EXPECT_GE(c->started_at, c->created_at);
    EXPECT_EQ(c->finished_at, 0);
    EXPECT_EQ(c->problem_name, jobs[i].problem_name);
    ExpectSameJob(*store().GetJob(c->id), *c);
  }
  EXPECT_FALSE(store().ClaimNextQueued().has_value());
}

TEST_P(StoreConformance, ConcurrentClaimersTakeEachJobOnce) {
  std::vector<std::string> ids;
  for (int i = 0; i < 50; ++i) ids.push_back(store().CreateJob(MakeJob("p" + std::to_string(i)), nullptr).id);
  auto other = backend_->Open();
  std::vector<std::vector<std::string>> claimed(8);
  Threads threads;
  threads.Run(8, [&](int t) {
    Store& s = t % 2 ? *other : store();
    while (auto j = s.ClaimNextQueued()) {
      if (j->state != JobState::kRunning || j->attempts != 1)
        throw std::runtime_error("claimed " + j->id + " in a bad state");
      claimed[t].push_back(j->id);
    }
  });
  ASSERT_TRUE(threads.errors.empty()) << threads.errors.front();
  std::map<std::string, int> times;
  for (const auto& c : claimed)
    for (const auto& id : c) ++times[id];
  EXPECT_EQ(times.size(), 50u);
  for (const auto& id : ids) EXPECT_EQ(times[id], 1) << id;
  // Each claimer took its jobs oldest first.
  for (const auto& c : claimed)
    for (size_t i = 1; i < c.size(); ++i)
      EXPECT_LT(std::find(ids.begin(), ids.end(), c[i - 1]), std::find(ids.begin(), ids.end(), c[i]));
  const auto counts = store().CountByState();
  EXPECT_EQ(counts.at(JobState::kRunning), 50);
  EXPECT_EQ(counts.at(JobState::kQueued), 0);
}

TEST_P(StoreConformance, EventsAreNumberedWithoutGapsUnderConcurrentAppenders) {
  const std::string id = store().CreateJob(MakeJob("events"), nullptr).id;
  const std::string other_id = store().CreateJob(MakeJob("other"), nullptr).id;
  auto other = backend_->Open();
  constexpr int kThreads = 4, kEach = 50;
  std::vector<std::vector<std::pair<long, std::string>>> appended(kThreads);
  Threads threads;
  threads.Run(kThreads, [&](int t) {
    Store& s = t % 2 ? *other : store();
    for (int i = 0; i < kEach; ++i) {
      const std::string body = R"({"type":"evaluation","thread":)" + std::to_string(t) + R"(,"i":)" +
                               std::to_string(i) + "}";
      appended[t].push_back({s.AppendEvent(id, body, ""), body});
    }
  });
  ASSERT_TRUE(threads.errors.empty()) << threads.errors.front();
  std::map<long, std::string> by_seq;
  for (const auto& a : appended) {
    for (size_t i = 0; i < a.size(); ++i) {
      EXPECT_TRUE(by_seq.emplace(a[i].first, a[i].second).second) << "sequence " << a[i].first << " twice";
      if (i > 0) {
        EXPECT_LT(a[i - 1].first, a[i].first);
      }
    }
  }
  ASSERT_EQ(by_seq.size(), static_cast<size_t>(kThreads * kEach));
  EXPECT_EQ(by_seq.begin()->first, 1);
  EXPECT_EQ(by_seq.rbegin()->first, kThreads * kEach);  // 200 distinct in 1..200: no gap
  EXPECT_EQ(store().LastEventSequence(id), kThreads * kEach);

  const auto all = store().EventsAfter(id, 0, 1000);
  ASSERT_EQ(all.size(), static_cast<size_t>(kThreads * kEach));
  for (size_t i = 0; i < all.size(); ++i) {
    EXPECT_EQ(all[i].sequence, static_cast<long>(i) + 1);
    EXPECT_EQ(all[i].json, by_seq[all[i].sequence]);
  }
  const auto page = store().EventsAfter(id, 100, 10);
  ASSERT_EQ(page.size(), 10u);
  EXPECT_EQ(page.front().sequence, 101);
  EXPECT_EQ(page.back().sequence, 110);
  EXPECT_TRUE(store().EventsAfter(id, kThreads * kEach, 10).empty());
  // Another job's events are numbered on their own.
  EXPECT_EQ(store().AppendEvent(other_id, R"({"type":"job_started"})", ""), 1);
  EXPECT_EQ(store().LastEventSequence(other_id), 1);
  EXPECT_EQ(store().LastEventSequence("no-such-job"), 0);
  EXPECT_TRUE(store().EventsAfter("no-such-job", 0, 10).empty());
}

TEST_P(StoreConformance, AppendEventReplacesProgressInTheSameTransaction) {
  const JobRecord j = store().CreateJob(MakeJob("progress"), nullptr);
  EXPECT_EQ(store().AppendEvent(j.id, R"({"type":"job_started"})", ""), 1);
  EXPECT_EQ(store().GetJob(j.id)->progress_json, j.progress_json);  // "" keeps it
  const std::string p = R"({"designs":[{"name":"tuned","evaluations":12,"budget":400,"best_objective":0.5}]})";
  EXPECT_EQ(store().AppendEvent(j.id, R"({"type":"evaluation"})", p), 2);
  EXPECT_EQ(store().GetJob(j.id)->progress_json, p);
  EXPECT_EQ(store().GetJob(j.id)->state, JobState::kQueued);
  try {
    store().AppendEvent("no-such-job", "{}", "");
    FAIL() << "AppendEvent to an unknown job did not throw";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("AppendEvent"), std::string::npos) << e.what();
  }
  EXPECT_EQ(store().LastEventSequence(j.id), 2);
}

TEST_P(StoreConformance, CheckpointsAreSavedAndKeptAcrossARequeue) {
  const std::string id = store().CreateJob(MakeJob("ckpt"), nullptr).id;
  ASSERT_TRUE(store().ClaimNextQueued().has_value());
  const std::string c1 = R"([{"name":"tuned","checkpoint":{"x":[1.5,2.25],"evaluations":40}}])";
  store().SaveCheckpoints(id, c1);
  EXPECT_EQ(store().GetJob(id)->checkpoints_json, c1);
  const std::string c2 = R"([{"name":"tuned","checkpoint":{"x":[1.0,2.0],"evaluations":80}}])";
  store().SaveCheckpoints(id, c2);
  EXPECT_EQ(store().GetJob(id)->checkpoints_json, c2);
  store().RequeueJob(id);
  EXPECT_EQ(store().GetJob(id)->checkpoints_json, c2);
  const auto again = store().ClaimNextQueued();
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(again->checkpoints_json, c2);
  EXPECT_EQ(again->attempts, 2);
  store().SaveCheckpoints("no-such-job", c1);  // nothing to update: no error, as for SQLite
  EXPECT_FALSE(store().GetJob("no-such-job").has_value());
}

TEST_P(StoreConformance, ArtifactsKeepBinaryContentByteForByte) {
  const std::string id = store().CreateJob(MakeJob("artifacts"), nullptr).id;
  const std::string other_id = store().CreateJob(MakeJob("other"), nullptr).id;
  std::string all_bytes;
  for (int b = 0; b < 256; ++b) all_bytes += static_cast<char>(b);
  std::string big(5 << 20, '\0');
  std::mt19937 rng(13);
  for (auto& ch : big) ch = static_cast<char>(rng() & 0xff);
  const std::map<std::string, std::string> files = {
      {"result.json", R"({"designs":[]})"},
      {"bytes.bin", all_bytes + all_bytes},
      {"big/5MiB.bin", big},
      {"empty.txt", ""},
      {"plots/step response.svg", "<svg/>\n"},
      {"B.txt", "upper"},
      {"_under.txt", "under"},
  };
  store().PutArtifacts(id, files);
  const auto list = store().ListArtifacts(id);
  ASSERT_EQ(list.size(), files.size());
  size_t i = 0;
  for (const auto& [path, content] : files) {  // std::map order: byte order, as both stores sort
    EXPECT_EQ(list[i].path, path);
    EXPECT_EQ(list[i].size, static_cast<long long>(content.size())) << path;
    ++i;
  }
  for (const auto& [path, content] : files) {
    const auto got = store().GetArtifact(id, path);
    ASSERT_TRUE(got.has_value()) << path;
    EXPECT_EQ(got->size(), content.size()) << path;
    EXPECT_TRUE(*got == content) << path << ": the bytes differ";
  }
  EXPECT_FALSE(store().GetArtifact(id, "missing.txt").has_value());
  EXPECT_FALSE(store().GetArtifact(other_id, "result.json").has_value());
  EXPECT_TRUE(store().ListArtifacts(other_id).empty());

  // A second set replaces the first whole.
  store().PutArtifacts(id, {{"only.txt", std::string("a\0b", 3)}});
  const auto replaced = store().ListArtifacts(id);
  ASSERT_EQ(replaced.size(), 1u);
  EXPECT_EQ(replaced[0].path, "only.txt");
  EXPECT_EQ(replaced[0].size, 3);
  EXPECT_EQ(*store().GetArtifact(id, "only.txt"), std::string("a\0b", 3));
  EXPECT_FALSE(store().GetArtifact(id, "big/5MiB.bin").has_value());
  store().PutArtifacts(id, {});
  EXPECT_TRUE(store().ListArtifacts(id).empty());

  EXPECT_THROW(store().PutArtifacts("no-such-job", {{"a.txt", "x"}}), StoreError);
}

TEST_P(StoreConformance, FinishCancelAndRequeueFollowTheJobsLife) {
  std::vector<std::string> ids;
  for (int i = 0; i < 6; ++i) ids.push_back(store().CreateJob(MakeJob("life" + std::to_string(i)), nullptr).id);

  const auto a = store().ClaimNextQueued();
  ASSERT_TRUE(a.has_value());
  ASSERT_EQ(a->id, ids[0]);
  store().FinishJob(a->id, JobState::kSucceeded, "", "result.json");
  const auto a2 = store().GetJob(a->id);
  EXPECT_EQ(a2->state, JobState::kSucceeded);
  EXPECT_EQ(a2->document_name, "result.json");
  EXPECT_EQ(a2->error, "");
  EXPECT_GE(a2->finished_at, a2->started_at);
  EXPECT_DOUBLE_EQ(a2->started_at, a->started_at);

  const auto b = store().ClaimNextQueued();
  ASSERT_TRUE(b.has_value());
  store().FinishJob(b->id, JobState::kFailed, "design tuned: the closed loop is unstable", "");
  EXPECT_EQ(store().GetJob(b->id)->state, JobState::kFailed);
  EXPECT_EQ(store().GetJob(b->id)->error, "design tuned: the closed loop is unstable");
  EXPECT_GT(store().GetJob(b->id)->finished_at, 0);

  // Cancel: only a queued job.
  EXPECT_TRUE(store().CancelQueued(ids[2], "cancelled by a DELETE request"));
  const auto c = store().GetJob(ids[2]);
  EXPECT_EQ(c->state, JobState::kCancelled);
  EXPECT_EQ(c->error, "cancelled by a DELETE request");
  EXPECT_GT(c->finished_at, 0);
  EXPECT_EQ(c->started_at, 0);
  EXPECT_FALSE(store().CancelQueued(ids[2], "again"));
  EXPECT_EQ(store().GetJob(ids[2])->error, "cancelled by a DELETE request");
  EXPECT_FALSE(store().CancelQueued(ids[0], "finished"));
  EXPECT_FALSE(store().CancelQueued("no-such-job", "absent"));

  // Requeue: running -> queued, attempts kept; the next claim counts another attempt.
  const auto d = store().ClaimNextQueued();
  ASSERT_TRUE(d.has_value());
  ASSERT_EQ(d->id, ids[3]);
  EXPECT_FALSE(store().CancelQueued(d->id, "running"));
  store().RequeueJob(d->id);
  EXPECT_EQ(store().GetJob(d->id)->state, JobState::kQueued);
  EXPECT_EQ(store().GetJob(d->id)->attempts, 1);
  const auto d2 = store().ClaimNextQueued();
  ASSERT_TRUE(d2.has_value());
  EXPECT_EQ(d2->id, ids[3]);  // oldest queued again
  EXPECT_EQ(d2->attempts, 2);
  EXPECT_GE(d2->started_at, d->started_at);
  store().RequeueJob(ids[0]);  // finished: unchanged
  EXPECT_EQ(store().GetJob(ids[0])->state, JobState::kSucceeded);
  store().RequeueJob(ids[4]);  // queued: unchanged
  EXPECT_EQ(store().GetJob(ids[4])->state, JobState::kQueued);
  store().RequeueJob("no-such-job");

  // RequeueRunning: every running job, in submission order.
  const auto e = store().ClaimNextQueued();
  ASSERT_TRUE(e.has_value());
  ASSERT_EQ(e->id, ids[4]);
  const auto requeued = store().RequeueRunning();
  EXPECT_EQ(requeued, (std::vector<std::string>{ids[3], ids[4]}));
  EXPECT_EQ(store().GetJob(ids[3])->state, JobState::kQueued);
  EXPECT_EQ(store().GetJob(ids[4])->state, JobState::kQueued);
  EXPECT_TRUE(store().RequeueRunning().empty());
  const auto counts = store().CountByState();
  EXPECT_EQ(counts.at(JobState::kQueued), 3);
  EXPECT_EQ(counts.at(JobState::kRunning), 0);
  EXPECT_EQ(counts.at(JobState::kSucceeded), 1);
  EXPECT_EQ(counts.at(JobState::kFailed), 1);
  EXPECT_EQ(counts.at(JobState::kCancelled), 1);
}

TEST_P(StoreConformance, DeleteJobRemovesAFinishedJobWithItsEventsAndArtifacts) {
  const std::string queued = store().CreateJob(MakeJob("queued"), nullptr).id;
  const std::string done = store().CreateJob(MakeJob("done", "delete-key"), nullptr).id;
  ASSERT_TRUE(store().CancelQueued(done, "x"));
  store().AppendEvent(done, R"({"type":"job_cancelled"})", "");
  store().PutArtifacts(done, {{"result.json", "{}"}});
  const auto running = store().ClaimNextQueued();
  ASSERT_TRUE(running.has_value());
  ASSERT_EQ(running->id, queued);

  EXPECT_FALSE(store().DeleteJob(queued));  // running
  EXPECT_FALSE(store().DeleteJob("no-such-job"));
  EXPECT_TRUE(store().DeleteJob(done));
  EXPECT_FALSE(store().GetJob(done).has_value());
  EXPECT_TRUE(store().EventsAfter(done, 0, 10).empty());
  EXPECT_EQ(store().LastEventSequence(done), 0);
  EXPECT_TRUE(store().ListArtifacts(done).empty());
  EXPECT_FALSE(store().GetArtifact(done, "result.json").has_value());
  EXPECT_FALSE(store().DeleteJob(done));
  EXPECT_TRUE(store().GetJob(queued).has_value());
  // Its idempotency key is free again.
  bool created = false;
  EXPECT_NE(store().CreateJob(MakeJob("again", "delete-key"), &created).id, done);
  EXPECT_TRUE(created);
  const std::string q2 = store().CreateJob(MakeJob("q2"), nullptr).id;
  EXPECT_FALSE(store().DeleteJob(q2));  // queued
}

TEST_P(StoreConformance, CountByStateNamesEveryState) {
  auto counts = store().CountByState();
  EXPECT_EQ(counts.size(), 5u);
  for (const auto& [state, n] : counts) EXPECT_EQ(n, 0) << ToString(state);
  std::vector<std::string> ids;
  for (int i = 0; i < 6; ++i) ids.push_back(store().CreateJob(MakeJob("c" + std::to_string(i)), nullptr).id);
  store().FinishJob(store().ClaimNextQueued()->id, JobState::kSucceeded, "", "result.json");
  store().FinishJob(store().ClaimNextQueued()->id, JobState::kFailed, "boom", "");
  store().ClaimNextQueued();
  store().CancelQueued(ids[5], "x");
  counts = store().CountByState();
  EXPECT_EQ(counts.at(JobState::kQueued), 2);
  EXPECT_EQ(counts.at(JobState::kRunning), 1);
  EXPECT_EQ(counts.at(JobState::kSucceeded), 1);
  EXPECT_EQ(counts.at(JobState::kFailed), 1);
  EXPECT_EQ(counts.at(JobState::kCancelled), 1);
}

TEST_P(StoreConformance, OpeningAgainKeepsTheData) {
  const JobRecord j = store().CreateJob(MakeJob("kept", "kept-key"), nullptr);
  store().AppendEvent(j.id, R"({"type":"job_started"})", "");
  {
    auto second = backend_->Open();  // while the first is open
    const auto got = second->GetJob(j.id);
    ASSERT_TRUE(got.has_value());
    ExpectSameJob(*got, j);
  }
  store_.reset();
  store_ = backend_->Open();
  const auto got = store().GetJob(j.id);
  ASSERT_TRUE(got.has_value());
  ExpectSameJob(*got, j);
  EXPECT_EQ(store().LastEventSequence(j.id), 1);
  EXPECT_EQ(store().AppendEvent(j.id, R"({"type":"evaluation"})", ""), 2);
  bool created = true;
  EXPECT_EQ(store().CreateJob(MakeJob("kept", "kept-key"), &created).id, j.id);
  EXPECT_FALSE(created);
}

TEST_P(StoreConformance, ProcessesOpeningAFreshDatabaseAtOnce) {
  store_.reset();
  backend_ = MakeBackend();  // a database nobody opened yet
  std::vector<std::unique_ptr<Store>> stores(4);
  Threads threads;
  threads.Run(4, [&](int t) { stores[t] = backend_->Open(); });
  ASSERT_TRUE(threads.errors.empty()) << threads.errors.front();
  const std::string id = stores[0]->CreateJob(MakeJob("fresh"), nullptr).id;
  for (auto& s : stores) EXPECT_TRUE(s->GetJob(id).has_value());
}

INSTANTIATE_TEST_SUITE_P(Store, StoreConformance, ::testing::Values(Kind::kSqlite, Kind::kPostgres),
                         [](const ::testing::TestParamInfo<Kind>& info) {
                           return info.param == Kind::kSqlite ? "SQLite" : "PostgreSQL";
                         });

// ---- The PostgreSQL store's own cases ------------------------------------------------------------

class PostgresStore : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* uri = std::getenv(kUriVariable);
    if (!uri || !*uri) GTEST_SKIP() << kSkipMessage;
    base_uri_ = uri;
    db_ = std::make_unique<PostgresBackend>(base_uri_);
  }
  void TearDown() override { db_.reset(); }
  std::string base_uri_;
  std::unique_ptr<PostgresBackend> db_;
};

TEST_F(PostgresStore, ALostConnectionIsReestablishedOnTheNextCall) {
  auto store = db_->Open();
  const std::string id = store->CreateJob(MakeJob("lost"), nullptr).id;
  EXPECT_EQ(store->AppendEvent(id, R"({"type":"job_started"})", ""), 1);

  EXPECT_GE(db_->TerminateConnections(), 1);
  ASSERT_TRUE(store->GetJob(id).has_value());  // a read
  EXPECT_GE(db_->TerminateConnections(), 1);
  EXPECT_EQ(store->AppendEvent(id, R"({"type":"evaluation"})", ""), 2);  // a write: no gap, no double
  EXPECT_GE(db_->TerminateConnections(), 1);
  const auto claimed = store->ClaimNextQueued();
  ASSERT_TRUE(claimed.has_value());
  EXPECT_EQ(claimed->id, id);
  EXPECT_EQ(claimed->attempts, 1);
  EXPECT_GE(db_->TerminateConnections(), 1);
  store->PutArtifacts(id, {{"result.json", "{}"}});
  EXPECT_EQ(store->ListArtifacts(id).size(), 1u);
  EXPECT_EQ(store->LastEventSequence(id), 2);
  EXPECT_EQ(store->EventsAfter(id, 0, 10).size(), 2u);

  // Every pooled connection lost at once, with calls from several threads.
  EXPECT_GE(db_->TerminateConnections(), 1);
  Threads threads;
  std::vector<long> seqs(4);
  threads.Run(4, [&](int t) { seqs[t] = store->AppendEvent(id, R"({"type":"evaluation"})", ""); });
  ASSERT_TRUE(threads.errors.empty()) << threads.errors.front();
  std::sort(seqs.begin(), seqs.end());
  EXPECT_EQ(seqs, (std::vector<long>{3, 4, 5, 6}));
}

// No server needed: a closed port.
TEST(PostgresStoreOpen, AnUnreachableServerIsAStoreErrorWithoutThePassword) {
  try {
    OpenPostgresStore("postgresql://someone:s3cret-pw@127.0.0.1:1/nothing?connect_timeout=2");
    FAIL() << "opened a store on a closed port";
  } catch (const StoreError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("cannot connect"), std::string::npos) << msg;
    EXPECT_NE(msg.find("127.0.0.1"), std::string::npos) << msg;
    EXPECT_EQ(msg.find("s3cret-pw"), std::string::npos) << msg;
  }
  EXPECT_THROW(OpenPostgresStore("postgresql://127.0.0.1:1/x?no_such_parameter=1"), StoreError);
}

TEST_F(PostgresStore, SchemaIsVersionedAndOpeningTwiceIsANoOp) {
  db_->Open();
  EXPECT_EQ(db_->Query("SELECT count(*) FROM gaintune_schema"), "1");
  EXPECT_EQ(db_->Query("SELECT version FROM gaintune_schema"), std::to_string(internal::PostgresSchemaVersion()));
  const std::string tables = db_->Query(
      "SELECT string_agg(tablename, ',' ORDER BY tablename) FROM pg_tables WHERE tablename LIKE 'gaintune%'");
  EXPECT_EQ(tables, "gaintune_artifacts,gaintune_events,gaintune_jobs,gaintune_schema,gaintune_tasks");
  db_->Open();
  EXPECT_EQ(db_->Query("SELECT count(*) FROM gaintune_schema"), "1");
  EXPECT_EQ(db_->Query("SELECT version FROM gaintune_schema"), std::to_string(internal::PostgresSchemaVersion()));
}

TEST_F(PostgresStore, ADatabaseOfANewerSchemaIsRefused) {
  auto store = db_->Open();
  const std::string id = store->CreateJob(MakeJob("newer"), nullptr).id;
  store.reset();
  db_->Query("UPDATE gaintune_schema SET version = 999");
  try {
    db_->Open();
    FAIL() << "opened a database of schema version 999";
  } catch (const StoreError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("version 999"), std::string::npos) << msg;
    EXPECT_NE(msg.find("newer"), std::string::npos) << msg;
  }
  EXPECT_EQ(db_->Query("SELECT version FROM gaintune_schema"), "999");  // untouched
  EXPECT_EQ(db_->Query("SELECT count(*) FROM gaintune_jobs"), "1");
  (void)id;
}

TEST_F(PostgresStore, ADatabaseOfTheFirstSchemaIsMigrated) {
  internal::MigratePostgresTo(db_->uri(), 1);
  EXPECT_EQ(db_->Query("SELECT version FROM gaintune_schema"), "1");
  // A job as version 1 stored it.
  db_->Query("INSERT INTO gaintune_jobs (id, state, command, problem_name, request_json, progress_json) "
             "VALUES ('00000000000000aa', 'queued', 'tune', 'old', '{}', '{\"designs\":[]}')");
  auto store = db_->Open();
  EXPECT_EQ(db_->Query("SELECT version FROM gaintune_schema"), std::to_string(internal::PostgresSchemaVersion()));
  const auto claimed = store->ClaimNextQueued();
  ASSERT_TRUE(claimed.has_value());
  EXPECT_EQ(claimed->id, "00000000000000aa");
  EXPECT_EQ(db_->Query("SELECT worker IS NOT NULL AND heartbeat_at IS NOT NULL FROM gaintune_jobs"), "t");
}

TEST_F(PostgresStore, ADatabaseOfThePreviousSchemaIsMigrated) {
  internal::MigratePostgresTo(db_->uri(), internal::PostgresSchemaVersion() - 1);
  db_->Query("INSERT INTO gaintune_jobs (id, state, command, problem_name, request_json, progress_json, worker) "
             "VALUES ('00000000000000bb', 'running', 'tune', 'old', '{}', '{\"designs\":[]}', 'old-host:1')");
  auto store = db_->Open();
  EXPECT_EQ(db_->Query("SELECT version FROM gaintune_schema"), std::to_string(internal::PostgresSchemaVersion()));
  EXPECT_EQ(db_->Query("SELECT cancel_requested FROM gaintune_jobs"), "f");
  EXPECT_EQ(db_->Query("SELECT count(*) FROM gaintune_tasks"), "0");
  // The running job of the old version is re-queued by a starting server, as before.
  EXPECT_EQ(store->RequeueRunning(), std::vector<std::string>{"00000000000000bb"});
}

// The task queue of the workers (store/task_queue.h), call by call: claim order, the assemble
// task gated on the others, a result stored once and only by its claimant, a silent task handed
// on by Reap (the database's clock), a task lost too often failing its job, a cancel request.
TEST_F(PostgresStore, TheTaskQueueHandsEachTaskOnceAndOnlyItsClaimantCompletesIt) {
  auto store = db_->Open();
  auto* q = dynamic_cast<TaskQueue*>(store.get());
  ASSERT_NE(q, nullptr);
  const std::string id = store->CreateJob(MakeJob("tasks"), nullptr).id;
  ASSERT_TRUE(store->ClaimNextQueued().has_value());
  ASSERT_TRUE(q->SplitJob(id, {"d/0", "d/1"}));
  const auto t0 = q->ClaimTask(), t1 = q->ClaimTask();
  ASSERT_TRUE(t0 && t1);
  EXPECT_EQ(t0->key, "d/0");
  EXPECT_EQ(t1->key, "d/1");
  EXPECT_EQ(t0->request_json, MakeJob("tasks").request_json);
  EXPECT_FALSE(q->ClaimTask().has_value());  // assemble waits for both
  EXPECT_TRUE(q->Heartbeat(*t0));
  EXPECT_TRUE(q->CompleteTask(*t0, "r0"));
  EXPECT_FALSE(q->CompleteTask(*t0, "again"));  // done: not a second time
  // d/1's worker goes silent: an hour old heartbeat by the database's clock.
  db_->Query("UPDATE gaintune_tasks SET heartbeat_at = now() - interval '1 hour' WHERE key = 'd/1'");
  const auto lines = q->Reap(30, 3);
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_NE(lines[0].find("task d/1 re-queued"), std::string::npos) << lines[0];
  EXPECT_FALSE(q->Heartbeat(*t1));  // no longer its claimant's
  EXPECT_FALSE(q->CompleteTask(*t1, "late"));
  const auto again = q->ClaimTask();
  ASSERT_TRUE(again);
  EXPECT_EQ(again->key, "d/1");
  EXPECT_EQ(again->attempts, 2);
  EXPECT_TRUE(q->CompleteTask(*again, "r1"));
  EXPECT_EQ(q->TaskResults(id), (std::map<std::string, std::string>{{"d/0", "r0"}, {"d/1", "r1"}}));
  const auto assemble = q->ClaimTask();
  ASSERT_TRUE(assemble);
  EXPECT_EQ(assemble->key, kAssembleTask);
  ASSERT_TRUE(q->FinishAssembly(*assemble, {{"result.json", "{}"}}, JobState::kSucceeded, "", "result.json"));
  EXPECT_FALSE(q->FinishAssembly(*assemble, {}, JobState::kFailed, "x", ""));
  EXPECT_EQ(store->GetJob(id)->state, JobState::kSucceeded);
  EXPECT_EQ(store->ListArtifacts(id).size(), 1u);
  for (const auto& t : q->ListTasks(id)) {
    EXPECT_EQ(t.state, "done") << t.key;
    EXPECT_EQ(t.completions, 1) << t.key;
  }

  // A task lost max_attempts times fails its job, naming the task.
  const std::string id2 = store->CreateJob(MakeJob("lost"), nullptr).id;
  ASSERT_TRUE(store->ClaimNextQueued().has_value());
  ASSERT_TRUE(q->SplitJob(id2, {"d/0"}));
  for (int attempt = 1; attempt <= 2; ++attempt) {
    const auto t = q->ClaimTask();
    ASSERT_TRUE(t);
    EXPECT_EQ(t->attempts, attempt);
    db_->Query("UPDATE gaintune_tasks SET heartbeat_at = now() - interval '1 hour' WHERE job_id = '" + id2 + "'");
    q->Reap(30, 2);
  }
  const auto failed = store->GetJob(id2);
  EXPECT_EQ(failed->state, JobState::kFailed);
  EXPECT_NE(failed->error.find("task d/0"), std::string::npos) << failed->error;
  EXPECT_FALSE(q->ClaimTask().has_value());

  // A cancel request: the heartbeat says stop, and the job ends once no task runs.
  const std::string id3 = store->CreateJob(MakeJob("cancel"), nullptr).id;
  ASSERT_TRUE(store->ClaimNextQueued().has_value());
  ASSERT_TRUE(q->SplitJob(id3, {"d/0", "d/1"}));
  const auto c0 = q->ClaimTask();
  ASSERT_TRUE(c0);
  EXPECT_TRUE(q->RequestCancel(id3));
  EXPECT_FALSE(q->Heartbeat(*c0));
  EXPECT_FALSE(q->ClaimTask().has_value());  // nothing of a cancelled job is handed out
  q->Reap(30, 3);
  EXPECT_EQ(store->GetJob(id3)->state, JobState::kRunning);  // d/0 still runs
  q->ReleaseTask(*c0);
  q->Reap(30, 3);
  EXPECT_EQ(store->GetJob(id3)->state, JobState::kCancelled);
  EXPECT_FALSE(q->RequestCancel(id3));
}

TEST_F(PostgresStore, AClaimStampsTheWorkerAndTheDatabaseClock) {
  auto store = db_->Open();
  const std::string id = store->CreateJob(MakeJob("worker"), nullptr).id;
  const auto claimed = store->ClaimNextQueued();
  ASSERT_TRUE(claimed.has_value());
  char host[256] = {};
  gethostname(host, sizeof host - 1);
  EXPECT_EQ(db_->Query("SELECT worker FROM gaintune_jobs WHERE id = '" + id + "'"),
            std::string(host) + ":" + std::to_string(getpid()));
  // Stamped by the server in the claim's transaction: heartbeat_at = started_at = now().
  EXPECT_EQ(db_->Query("SELECT heartbeat_at = started_at FROM gaintune_jobs WHERE id = '" + id + "'"), "t");
  const double server_now = std::stod(db_->Query("SELECT extract(epoch FROM now())::float8"));
  EXPECT_NEAR(claimed->started_at, server_now, 60.0);
  store->RequeueJob(id);
  EXPECT_EQ(db_->Query("SELECT coalesce(worker, 'none') FROM gaintune_jobs WHERE id = '" + id + "'"), "none");
}

TEST_F(PostgresStore, TextWithANulByteIsRefusedNotCut) {
  auto store = db_->Open();
  NewJob j = MakeJob("nul");
  j.request_json = std::string("{\"a\":\"x\0y\"}", 11);
  try {
    store->CreateJob(j, nullptr);
    FAIL() << "stored text with a NUL byte";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("CreateJob"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("NUL"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(store->ListJobs(std::nullopt, 10, "").empty());
}

}  // namespace
}  // namespace gaintune::store
