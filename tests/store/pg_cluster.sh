#!/usr/bin/env bash
# A throw-away PostgreSQL 15 cluster for the store's tests (Debian package postgresql-15).
#
#   eval "$(bash tests/store/pg_cluster.sh start [DIR])"   # DIR: an empty or absent folder; default: a new temp folder
#   ... tests read GAINTUNE_TEST_POSTGRES_URI ...
#   bash tests/store/pg_cluster.sh stop "$GAINTUNE_TEST_POSTGRES_DIR"
#
# start: initdb + pg_ctl start in DIR as an unprivileged user (as root: the user nobody through
# runuser, since initdb and postgres refuse to run as root), listening on 127.0.0.1 only, on a
# free port, and on a Unix socket in DIR; trust authentication (local and loopback), superuser
# "postgres". Prints on stdout (and nothing else):
#   export GAINTUNE_TEST_POSTGRES_URI=postgresql://postgres@127.0.0.1:PORT/postgres
#   export GAINTUNE_TEST_POSTGRES_SOCKET_URI=postgresql://postgres@%2F...:PORT/postgres  (the Unix socket)
#   export GAINTUNE_TEST_POSTGRES_DIR=DIR
# Durability is off (fsync = off): the cluster is for tests and is thrown away.
# stop DIR: stops the server (fast shutdown) and removes DIR (only a folder this script made).
# status DIR: pg_ctl status. restart DIR [PAUSE_S]: stop, pause, start on the same port. Environment: PG_BIN (default /usr/lib/postgresql/15/bin).
set -euo pipefail

PG_BIN="${PG_BIN:-/usr/lib/postgresql/15/bin}"
MARKER=".gaintune-pg-cluster"

die() { echo "pg_cluster.sh: $*" >&2; exit 1; }

# Runs a command as the cluster's owner (nobody when we are root, else ourselves).
as_owner() {
  if [ "$(id -u)" = 0 ]; then
    runuser -u nobody -- "$@"
  else
    "$@"
  fi
}

port_in_use() {
  # Something accepts connections on 127.0.0.1:$1.
  (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null
}

start() {
  [ -x "$PG_BIN/initdb" ] && [ -x "$PG_BIN/pg_ctl" ] ||
    die "no PostgreSQL 15 in $PG_BIN: apt-get install -y postgresql-15 (or set PG_BIN)"
  local dir="${1:-}"
  if [ -z "$dir" ]; then
    dir="$(mktemp -d "${TMPDIR:-/tmp}/gaintune-pg.XXXXXX")"
  else
    mkdir -p "$dir"
    [ -z "$(ls -A "$dir")" ] || die "$dir is not empty"
  fi
  dir="$(cd "$dir" && pwd)"
  # A Unix socket path is at most 107 bytes: DIR/.s.PGSQL.PORT must fit.
  [ "${#dir}" -le 80 ] || die "$dir is too long a path for a Unix socket (at most 80 characters)"
  touch "$dir/$MARKER"
  if [ "$(id -u)" = 0 ]; then
    command -v runuser >/dev/null || die "running as root needs runuser (util-linux) to drop to nobody"
    chown nobody "$dir"
    # The owner must be able to reach DIR: every parent folder must be searchable by others.
    as_owner test -x "$dir" || die "user nobody cannot enter $dir (a parent folder is not searchable)"
  fi
  chmod 700 "$dir"
  local log="$dir/server.log"
  if ! as_owner "$PG_BIN/initdb" -D "$dir/data" -U postgres --auth-local=trust --auth-host=trust \
      --encoding=UTF8 --locale=C.UTF-8 --no-sync >"$dir/initdb.log" 2>&1; then
    cat "$dir/initdb.log" >&2
    die "initdb failed (the folder $dir is left for inspection)"
  fi
  # Loopback only: trust is safe because nothing else can connect.
  cat >>"$dir/data/postgresql.conf" <<EOF
# gaintune test cluster (tests/store/pg_cluster.sh)
listen_addresses = '127.0.0.1'
unix_socket_directories = '$dir'
unix_socket_permissions = 0700
max_connections = 200
fsync = off
synchronous_commit = off
full_page_writes = off
log_min_messages = warning
EOF
  # A free port: pick at random, skip the ones in use, and retry when another process takes it
  # between our check and the server's bind.
  local port="" tries
  for tries in 1 2 3 4 5 6 7 8 9 10; do
    port=$(( 20000 + (RANDOM * 32768 + RANDOM) % 40000 ))
    port_in_use "$port" && continue
    if as_owner "$PG_BIN/pg_ctl" -D "$dir/data" -l "$log" -w -t 60 -o "-p $port" start >/dev/null 2>&1; then
      echo "$port" >"$dir/port"
      break
    fi
    port=""
    grep -q "could not bind\|Address already in use" "$log" 2>/dev/null || break
  done
  if [ -z "$port" ]; then
    cat "$log" >&2 || true
    die "the server did not start (the folder $dir is left for inspection; remove it with: $0 stop $dir)"
  fi
  # The socket's folder, percent-encoded as a URI's host.
  local host_enc="${dir//\//%2F}"
  echo "export GAINTUNE_TEST_POSTGRES_URI=postgresql://postgres@127.0.0.1:$port/postgres"
  echo "export GAINTUNE_TEST_POSTGRES_SOCKET_URI=postgresql://postgres@$host_enc:$port/postgres"
  echo "export GAINTUNE_TEST_POSTGRES_DIR=$dir"
}

stop() {
  local dir="${1:-}"
  [ -n "$dir" ] || die "usage: $0 stop DIR"
  [ -d "$dir" ] || { echo "pg_cluster.sh: $dir is already gone" >&2; return 0; }
  [ -f "$dir/$MARKER" ] || die "$dir is not a cluster made by this script: not removing it"
  if [ -f "$dir/data/postmaster.pid" ]; then
    as_owner "$PG_BIN/pg_ctl" -D "$dir/data" -m fast -w -t 60 stop >/dev/null ||
      as_owner "$PG_BIN/pg_ctl" -D "$dir/data" -m immediate -w -t 30 stop >/dev/null ||
      echo "pg_cluster.sh: the server in $dir did not stop" >&2
  fi
  rm -rf "$dir"
}

# restart DIR [PAUSE_S]: stops the server (fast: every connection is terminated), waits PAUSE_S
# seconds (default 2) while nothing answers, and starts it again on the same port.
restart() {
  local dir="${1:-}" pause="${2:-2}"
  [ -n "$dir" ] && [ -f "$dir/$MARKER" ] && [ -f "$dir/port" ] || die "usage: $0 restart DIR [PAUSE_S]"
  as_owner "$PG_BIN/pg_ctl" -D "$dir/data" -m fast -w -t 60 stop >/dev/null
  sleep "$pause"
  as_owner "$PG_BIN/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 -o "-p $(cat "$dir/port")" start >/dev/null
}

status() {
  local dir="${1:-}"
  [ -n "$dir" ] && [ -f "$dir/$MARKER" ] || die "usage: $0 status DIR (a cluster made by this script)"
  as_owner "$PG_BIN/pg_ctl" -D "$dir/data" status
}

case "${1:-}" in
  start) shift; start "$@" ;;
  stop) shift; stop "$@" ;;
  status) shift; status "$@" ;;
  restart) shift; restart "$@" ;;
  *) echo "usage: $0 start [DIR] | stop DIR | status DIR | restart DIR [PAUSE_S]" >&2; exit 2 ;;
esac
