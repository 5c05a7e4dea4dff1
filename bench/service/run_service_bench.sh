#!/usr/bin/env bash
# The service measurements (issue 12): load, throughput and faults of `gaintune serve`, measured
# from outside by gaintune_service_load (bench/service/service_load.cc), never in a timed test.
#   bench/service/run_service_bench.sh BUILD_DIR
# BUILD_DIR must hold gaintune and gaintune_service_load
#   (cmake --build BUILD_DIR --target gaintune_cli gaintune_service_load).
# Each scenario gets a fresh server `BUILD/gaintune serve --listen 127.0.0.1:0 --data TMP --workers 2`
# on a fresh data folder:
#   1. load: 2 tune jobs of problems/kubota-m110x.json kept running; GET /api/v1/jobs/{id} open loop
#      at RATE/s for DURATION s over CONNECTIONS keep-alive connections.
#   2. throughput: JOBS simulate jobs (the paper's design) from CLIENTS client threads.
#   3. faults: the same load; kill -9 of the server when half the jobs are acknowledged, restart on
#      the same data folder and port; the clients retry with their Idempotency-Key.
# Writes OUT (default bench/service/last_run.md). Knobs (environment): RATE=1000 DURATION=30
# CONNECTIONS=64 JOBS=200 CLIENTS=20 OUT=... STOP_TIMEOUT=900 (s allowed for a SIGTERM stop)
# KEEP_TMP=1 (keep the temporary folder and its logs).
# Exit code: 0 no violation; 1 the server violated something (errors, lost or duplicated jobs, an
# unclean stop): printed loudly, and listed in OUT; 2 the bench could not run.
set -u
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
if [ $# -lt 1 ] || [ ! -d "$1" ]; then
  echo "usage: $0 BUILD_DIR" >&2
  exit 2
fi
build=$(cd "$1" && pwd)
gaintune=$build/gaintune
loadgen=$build/gaintune_service_load
problem=$root/problems/kubota-m110x.json
RATE=${RATE:-1000}
DURATION=${DURATION:-30}
CONNECTIONS=${CONNECTIONS:-64}
JOBS=${JOBS:-200}
CLIENTS=${CLIENTS:-20}
OUT=${OUT:-$here/last_run.md}
STOP_TIMEOUT=${STOP_TIMEOUT:-900}
for f in "$gaintune" "$loadgen"; do
  [ -x "$f" ] || { echo "$0: $f is missing (cmake --build $build --target gaintune_cli gaintune_service_load)" >&2; exit 2; }
done

tmp=$(mktemp -d "${TMPDIR:-/tmp}/gaintune-svcbench-XXXXXX") || exit 2
server_pid=""
gen_pid=""
port=""
violations=()
weak=()

alive() {  # a child that has exited but is not yet reaped (a zombie) is not alive
  local s
  s=$(cut -d' ' -f3 "/proc/$1/stat" 2>/dev/null) || return 1
  [ -n "$s" ] && [ "$s" != Z ]
}
cleanup() {
  local rc=$? p
  trap - EXIT INT TERM HUP
  for p in $gen_pid $server_pid; do
    if alive "$p"; then kill -9 "$p" 2>/dev/null; fi
    wait "$p" 2>/dev/null
  done
  if [ "${KEEP_TMP:-0}" = 1 ]; then echo "kept $tmp" >&2; else rm -rf "$tmp"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'echo "$0: interrupted" >&2; exit 130' INT TERM HUP

fail() {
  violations+=("$1")
  echo "VIOLATION: $1" >&2
}
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }
loadavg() { cut -d' ' -f1-3 /proc/loadavg; }

# start_server DATA LISTEN LOG: sets server_pid and port (from "listening on http://127.0.0.1:PORT").
start_server() {
  : >"$3"
  "$gaintune" serve --listen "$2" --data "$1" --workers 2 >>"$3" 2>&1 &
  server_pid=$!
  local i
  for i in $(seq 1 300); do
    port=$(sed -n 's|.*listening on http://127\.0\.0\.1:\([0-9][0-9]*\).*|\1|p' "$3" | head -n 1)
    [ -n "$port" ] && return 0
    if ! alive "$server_pid"; then
      wait "$server_pid"
      echo "$0: gaintune serve exited ($?) before it listened:" >&2
      cat "$3" >&2
      server_pid=""
      return 1
    fi
    sleep 0.1
  done
  echo "$0: gaintune serve did not print its port within 30 s:" >&2
  cat "$3" >&2
  return 1
}

# stop_server NAME: SIGTERM, at most STOP_TIMEOUT s, exit code 0 expected; sets stop_s. A stop
# slower than 10 s is a weak point (listed in OUT), not a violation.
stop_server() {
  local t0 rc limit=$((SECONDS + STOP_TIMEOUT))
  t0=$(now)
  kill -TERM "$server_pid"
  while alive "$server_pid" && [ "$SECONDS" -lt "$limit" ]; do sleep 0.1; done
  if alive "$server_pid"; then
    fail "$1: the server did not stop within $STOP_TIMEOUT s of SIGTERM (killed)"
    kill -9 "$server_pid"
  fi
  wait "$server_pid"
  rc=$?
  stop_s=$(elapsed "$t0" "$(now)")
  server_pid=""
  [ "$rc" -eq 0 ] || fail "$1: the server exited with $rc after SIGTERM (0 expected)"
  echo "$1: server stopped by SIGTERM in $stop_s s (exit $rc)" >&2
  if awk -v s="$stop_s" 'BEGIN { exit !(s > 10) }'; then
    weak+=("$1: the server took $stop_s s to stop on SIGTERM$2")
  fi
}

# check_log NAME LOG...: 5xx answers and store failures in the server's log are violations.
check_log() {
  local name=$1 n5 n4 nstore posts gets
  shift
  n5=$(cat "$@" | grep -Ec '^[A-Z-]+ [^ ]+ 5[0-9][0-9] [0-9]+ bytes')
  n4=$(cat "$@" | grep -Ec '^[A-Z-]+ [^ ]+ 4[0-9][0-9] [0-9]+ bytes')
  nstore=$(cat "$@" | grep -Eci 'cannot store|cannot claim|cannot re-queue|internal error|store failed')
  [ "$n5" -eq 0 ] || fail "$name: the server's log has $n5 answers with a 5xx status: $(cat "$@" | grep -E '^[A-Z-]+ [^ ]+ 5[0-9][0-9] ' | head -n 3 | tr '\n' ';')"
  [ "$nstore" -eq 0 ] || fail "$name: the server's log has $nstore store failures: $(cat "$@" | grep -Ei 'cannot store|cannot claim|cannot re-queue|internal error|store failed' | head -n 3 | tr '\n' ';')"
  posts=$(cat "$@" | awk '$1 == "POST" && $2 == "/api/v1/jobs" && $5 == "bytes" { print $6 }' | sort -g |
          awk '{ v[NR] = $1 } END { if (NR) printf "%d POST /api/v1/jobs handled in p50 %.1f ms, max %.1f ms (server side)", NR, v[int((NR + 1) / 2)], v[NR] }')
  gets=$(cat "$@" | awk '$1 == "GET" && $2 ~ /^\/api\/v1\/jobs\/[0-9a-f]+$/ && $5 == "bytes" { print $6 }' | sort -g |
         awk '{ v[NR] = $1 } END { if (NR) printf "%d GET /api/v1/jobs/{id} handled in p50 %.1f / p99 %.1f / max %.1f ms (server side, from its header read to its answer)", NR, v[int((NR + 1) / 2)], v[int(NR * 0.99 + 0.999)], v[NR] }')
  log_summary+=("$name: $(cat "$@" | grep -Ec '^[A-Z-]+ [^ ]+ [0-9]{3} [0-9]+ bytes') requests logged, $n4 answered 4xx, $n5 answered 5xx; $nstore store failures; $(cat "$@" | grep -Ec '^job [0-9a-f]+ re-queued') jobs re-queued${posts:+; $posts (replays included)}${gets:+; $gets}")
}

# run_gen NAME ARGS...: runs the generator (its progress on stderr); records the command.
declare -a commands log_summary
record() {
  local s="" a
  for a in "$@"; do s+="$(printf '%q' "$a") "; done
  s=${s//$build/BUILD}
  s=${s//$root\//}
  s=${s//$tmp/TMP}
  commands+=("${s% }")
}

date_utc=$(date -u +%Y-%m-%dT%H:%M:%SZ)
commit=$(git -C "$root" rev-parse HEAD 2>/dev/null || echo unknown)
subject=$(git -C "$root" log -1 --format=%s 2>/dev/null)
dirty=$(git -C "$root" status --porcelain --untracked-files=no 2>/dev/null | wc -l)
version=$("$gaintune" --version 2>&1 | head -n 1)
binary_time=$(date -u -r "$gaintune" +%Y-%m-%dT%H:%M:%SZ)
cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1)
cores=$(nproc)
load_start=$(loadavg)
echo "service bench: $date_utc, commit $commit, load average $load_start, temp $tmp" >&2

# ---- 1. load -------------------------------------------------------------------------------
load_before=$(loadavg)
start_server "$tmp/data-load" 127.0.0.1:0 "$tmp/load-server.log" || exit 2
record "$gaintune" serve --listen 127.0.0.1:0 --data "$tmp/data-load" --workers 2
cmd=("$loadgen" load --port "$port" --problem "$problem" --rate "$RATE" --duration "$DURATION"
     --connections "$CONNECTIONS" --json "$tmp/load.json" --md "$tmp/load.md")
record "${cmd[@]}"
echo "== 1. load: $RATE requests/s for $DURATION s while 2 tune jobs run (port $port)" >&2
"${cmd[@]}" >"$tmp/load.out"
rc=$?
cat "$tmp/load.out" >&2
[ "$rc" -eq 0 ] || fail "load: gaintune_service_load exited with $rc (see its VIOLATION lines)"
stop_server load " with 2 tune jobs running (they are cancelled in checkpoint mode, and RunTune then still evaluates and writes every design into a sink that discards it)"
load_stop_s=$stop_s
check_log load "$tmp/load-server.log"
load_after=$(loadavg)

# ---- 2. throughput -------------------------------------------------------------------------
tp_before=$(loadavg)
start_server "$tmp/data-throughput" 127.0.0.1:0 "$tmp/throughput-server.log" || exit 2
record "$gaintune" serve --listen 127.0.0.1:0 --data "$tmp/data-throughput" --workers 2
cmd=("$loadgen" throughput --port "$port" --problem "$problem" --jobs "$JOBS" --clients "$CLIENTS"
     --json "$tmp/throughput.json" --md "$tmp/throughput.md")
record "${cmd[@]}"
echo "== 2. throughput: $JOBS simulate jobs from $CLIENTS clients (port $port)" >&2
"${cmd[@]}" >"$tmp/throughput.out"
rc=$?
cat "$tmp/throughput.out" >&2
[ "$rc" -eq 0 ] || fail "throughput: gaintune_service_load exited with $rc (see its VIOLATION lines)"
stop_server throughput ""
check_log throughput "$tmp/throughput-server.log"
tp_after=$(loadavg)

# ---- 3. faults -----------------------------------------------------------------------------
fault_before=$(loadavg)
start_server "$tmp/data-fault" 127.0.0.1:0 "$tmp/fault-server-1.log" || exit 2
fault_port=$port
record "$gaintune" serve --listen 127.0.0.1:0 --data "$tmp/data-fault" --workers 2
cmd=("$loadgen" throughput --port "$fault_port" --problem "$problem" --jobs "$JOBS" --clients "$CLIENTS"
     --kill-file "$tmp/kill" --restarted-file "$tmp/restarted" --json "$tmp/fault.json" --md "$tmp/fault.md")
record "${cmd[@]}"
echo "== 3. faults: the same load, kill -9 at half, restart on port $fault_port" >&2
"${cmd[@]}" >"$tmp/fault.out" &
gen_pid=$!
while [ ! -e "$tmp/kill" ] && alive "$gen_pid"; do sleep 0.01; done
fault_note=""
if [ -e "$tmp/kill" ]; then
  killed_pid=$server_pid
  kill -9 "$server_pid"
  wait "$server_pid" 2>/dev/null
  server_pid=""
  t_kill=$(now)  # the killed server is gone: everything it committed has a created_at before this
  echo "faults: killed the server (pid $killed_pid) with SIGKILL" >&2
  if start_server "$tmp/data-fault" "127.0.0.1:$fault_port" "$tmp/fault-server-2.log"; then
    record "$gaintune" serve --listen "127.0.0.1:$fault_port" --data "$tmp/data-fault" --workers 2
    restart_s=$(elapsed "$t_kill" "$(now)")
    [ "$port" = "$fault_port" ] || fail "faults: the restarted server listens on $port, not $fault_port"
    fault_note="kill -9 of pid $killed_pid; the new server listened on the same port $restart_s s later"
    echo "faults: restarted on port $port after $restart_s s" >&2
    echo "$t_kill" >"$tmp/restarted.part" && mv "$tmp/restarted.part" "$tmp/restarted"
  else
    fail "faults: the server did not restart on port $fault_port with the same data folder"
    kill -9 "$gen_pid" 2>/dev/null
  fi
else
  fail "faults: the load generator ended before the kill point"
fi
wait "$gen_pid"
rc=$?
gen_pid=""
cat "$tmp/fault.out" >&2
[ "$rc" -eq 0 ] || fail "faults: gaintune_service_load exited with $rc (see its VIOLATION lines)"
if [ -n "$server_pid" ]; then
  stop_server faults ""
  check_log "faults (after the restart)" "$tmp/fault-server-2.log"
fi
check_log "faults (before the kill)" "$tmp/fault-server-1.log"
fault_after=$(loadavg)

# ---- report --------------------------------------------------------------------------------
section() { [ -s "$1" ] && cat "$1" || echo "(no numbers: the generator did not write $1)"; }
{
  echo "# gaintune serve: load, throughput and faults (bench/service)"
  echo
  if [ ${#violations[@]} -eq 0 ]; then
    echo "Result: **PASS**, no violation (0 errors, nothing lost or duplicated, clean stops)."
  else
    echo "Result: **FAIL: ${#violations[@]} violation(s)** (listed at the end)."
  fi
  echo
  echo "- date: $date_utc"
  echo "- commit: $commit ($subject)$([ "$dirty" -gt 0 ] && echo "; working tree at run time: $dirty tracked files modified")"
  echo "- binary: \`gaintune --version\`: $version (Release, $(basename "$build"), built $binary_time)"
  echo "- machine: $cores cores ($cpu), shared with other work; memory $(awk '/MemTotal/ {printf "%.1f GiB", $2 / 1048576}' /proc/meminfo)"
  echo "- load average (/proc/loadavg, 1/5/15 min): start $load_start; load scenario $load_before -> $load_after;" \
       "throughput $tp_before -> $tp_after; faults $fault_before -> $fault_after"
  echo "- server: \`gaintune serve --listen 127.0.0.1:0 --data TMP --workers 2\` (default options: 2 I/O threads," \
       "request log on stderr to a file), a fresh data folder per scenario; client and server on the same 2 cores"
  echo
  echo "Commands (\`bench/service/run_service_bench.sh BUILD\`; BUILD = $(basename "$build"), TMP = a temporary folder):"
  echo
  echo '```sh'
  printf '%s\n' "${commands[@]}"
  echo '```'
  echo
  echo "## 1. Load: GET /api/v1/jobs/{id} at $RATE/s for $DURATION s while 2 tune jobs run"
  echo
  section "$tmp/load.md"
  echo
  echo "SIGTERM with the tune jobs running: the server stopped in **$load_stop_s s**;" \
       "$(grep -c 're-queued (the server is stopping)' "$tmp/load-server.log") running jobs re-queued."
  echo
  echo "## 2. Throughput: $JOBS small jobs from $CLIENTS clients"
  echo
  section "$tmp/throughput.md"
  echo
  echo "## 3. Faults: kill -9 at half the submissions, restart on the same data folder and port"
  echo
  [ -n "$fault_note" ] && { echo "$fault_note."; echo; }
  section "$tmp/fault.md"
  echo
  echo "## Server logs"
  echo
  printf -- '- %s\n' "${log_summary[@]}"
  if [ ${#weak[@]} -gt 0 ]; then
    echo
    echo "## Weak points seen (not violations)"
    echo
    printf -- '- %s\n' "${weak[@]}"
  fi
  if [ ${#violations[@]} -gt 0 ]; then
    echo
    echo "## Violations"
    echo
    printf -- '- %s\n' "${violations[@]}"
  fi
} >"$OUT"
echo "wrote $OUT" >&2

if [ ${#violations[@]} -gt 0 ]; then
  {
    echo
    echo "################################################################################"
    echo "### THE SERVER VIOLATED ${#violations[@]} CHECK(S): this is a server bug, not noise"
    printf '###   %s\n' "${violations[@]}"
    echo "### details: $OUT (KEEP_TMP=1 keeps the server logs)"
    echo "################################################################################"
  } >&2
  exit 1
fi
echo "service bench: PASS" >&2
exit 0
