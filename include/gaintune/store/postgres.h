// The PostgreSQL job store: the Store interface (gaintune/store/store.h) on a PostgreSQL
// database shared by any number of front ends and, later, workers on other machines.
//
// Same semantics as the SQLite store: every call is one transaction; ClaimNextQueued hands out
// each queued job once, oldest first, across all processes on the database (FOR UPDATE SKIP
// LOCKED); event sequence numbers are 1, 2, ... per job without gaps whatever the number of
// concurrent appenders; an idempotency key names at most one job (a concurrent duplicate gets
// the first job); artifacts are bytea, byte for byte. Times are the database server's clock
// (now()), in the JobRecord's Unix seconds; job ids have the SQLite store's shape (16 lowercase
// hex digits). A claim also stamps the job's worker (host:pid of the claiming process) and its
// heartbeat_at (now()), columns kept for the coming worker processes.
//
// Tables: gaintune_schema (version), gaintune_jobs, gaintune_events, gaintune_artifacts, in the
// connection's search_path (a schema of its own: ...?options=-csearch_path%3Dmyschema).
#pragma once

#include <memory>
#include <string>

#include "gaintune/store/store.h"

namespace gaintune::store {

// Opens the store on the database named by `uri`, a libpq connection string: a URI
// (postgresql://user[:password]@host[:port]/dbname[?param=value&...], a Unix socket as
// host=%2Fpath%2Fto%2Fdir or ?host=/path/to/dir) or key=value pairs ("host=... dbname=...").
// The PG* environment variables and ~/.pgpass fill in what it leaves out, as for psql.
//
// At open: connects (connect_timeout 10 s unless the URI sets one), then, in one transaction
// under an advisory lock (so that processes opening at once do not race), creates the schema or
// brings it up to this version's migrations. Throws StoreError when the server cannot be reached,
// the credentials are refused, or the database's schema is newer than this gaintune knows.
//
// Thread-safe: the store keeps a small pool of connections (at most 4), each used by one call at
// a time. A connection lost (a server restart, a terminated backend) is re-established with
// backoff (about 5 s in all) on the next call, and a call that failed before its commit was
// sent is retried once on the new connection; otherwise the call throws StoreError naming the
// method and libpq's message (never the password). When the connection drops while a COMMIT is
// in flight, the outcome is unknown and the call throws without retrying.
std::unique_ptr<Store> OpenPostgresStore(const std::string& uri);

}  // namespace gaintune::store
