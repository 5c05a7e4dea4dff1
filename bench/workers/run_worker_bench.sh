#!/usr/bin/env bash
# The workers' measurements (issue 13): `gaintune worker` processes on a throw-away PostgreSQL 15
# cluster (tests/store/pg_cluster.sh), measured from outside, never in a timed test.
#   bench/workers/run_worker_bench.sh BUILD_DIR
# 1. speed-up: the tractor's ISRES design (problems/kubota-m110x.json) as 16 starts of 250
#    evaluations each, run by `gaintune tune` in one process, then submitted to a front end
#    (`serve --front-end`) and run by 1 and by 2 workers (started before the job, idle on LISTEN);
#    wall time from submission to the job's end (`gaintune submit --wait`).
# 2. per-task overhead: a job of TASKS starts of one evaluation each on the tracking problem
#    (tests/data/tracking_problem.json: one evaluation is about 0.1 ms), one worker: the job's
#    wall time per task, and the part of it outside the task's own run (claim, request parse,
#    heartbeat, the result's commit), from the worker's log.
# Writes OUT (default bench/workers/last_run.md). Knobs: TASKS=500 OUT=... KEEP_TMP=1.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
[ $# -ge 1 ] && [ -x "$1/gaintune" ] || { echo "usage: $0 BUILD_DIR (holding gaintune)" >&2; exit 2; }
g=$(cd "$1" && pwd)/gaintune
TASKS=${TASKS:-500}
OUT=${OUT:-$here/last_run.md}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/gaintune-wbench.XXXXXX")
pids=()
cleanup() {
  for p in "${pids[@]:-}"; do [ -n "$p" ] && kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  [ -n "${GAINTUNE_TEST_POSTGRES_DIR:-}" ] && bash "$root/tests/store/pg_cluster.sh" stop "$GAINTUNE_TEST_POSTGRES_DIR" || true
  [ -n "${KEEP_TMP:-}" ] || rm -rf "$tmp"
}
trap cleanup EXIT
eval "$(bash "$root/tests/store/pg_cluster.sh" start)"
admin=$GAINTUNE_TEST_POSTGRES_URI
now() { date +%s.%N; }

python3 - "$root" "$tmp" "$TASKS" <<'PY'
import json, sys
root, tmp, tasks = sys.argv[1], sys.argv[2], int(sys.argv[3])
p = json.load(open(root + "/problems/kubota-m110x.json"))
for d in p["designs"]:
    if d["name"] == "isres":
        d["starts"] = 16
        d["max_evaluations"] = 16 * 250
json.dump(p, open(tmp + "/sixteen.json", "w"))
t = json.load(open(root + "/tests/data/tracking_problem.json"))
t["simulation"]["cross_check"] = False
t["simulation"]["output_step_s"] = 0.01
t["designs"].append({"name": "many", "method": "tune", "algorithm": "LN_COBYLA", "start": "given",
                     "start_K": [[0.5, 2.0]], "max_evaluations": tasks, "starts": tasks})
json.dump(t, open(tmp + "/many.json", "w"))
PY
(cd "$root/problems" && cp -r . "$tmp/problems")  # the tractor's road profiles, if any, beside it

front() {  # front DB -> sets url
  local db=$1
  local log=$tmp/front-$db.log
  psql "$admin" -qc "CREATE DATABASE $db"
  local uri=${admin%/*}/$db
  "$g" serve --listen 127.0.0.1:0 --data "$tmp/data-$db" --store "$uri" --front-end --quiet 2>"$log" &
  pids+=($!)
  for _ in $(seq 100); do grep -q "listening on" "$log" && break; sleep 0.1; done
  url=$(sed -n 's/.*listening on \(http:[^ ]*\).*/\1/p' "$log" | head -1)
  store=$uri
}
workers() {  # workers N LOG
  for i in $(seq "$1"); do "$g" worker --store "$store" 2>>"$2" & pids+=($!); done
  sleep 0.5
}
stop_workers() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  pids=()
}

t0=$(now); "$g" tune "$tmp/sixteen.json" --design isres --out "$tmp/one" --quiet >/dev/null; t1=$(now)
one=$(echo "$t1 - $t0" | bc -l)
declare -A wall
for n in 1 2; do
  front "speed$n"
  workers "$n" "$tmp/workers$n.log"
  t0=$(now)
  "$g" submit "$tmp/sixteen.json" --design isres --server "$url" --wait --quiet >/dev/null
  t1=$(now)
  wall[$n]=$(echo "$t1 - $t0" | bc -l)
  stop_workers
done

front overhead
"$g" worker --store "$store" 2>"$tmp/overhead.log" & pids+=($!)
sleep 0.5
t0=$(now)
"$g" submit "$tmp/many.json" --server "$url" --wait --quiet >/dev/null
t1=$(now)
stop_workers
many=$(echo "$t1 - $t0" | bc -l)
in_task=$(sed -n 's/.* done in \([0-9.]*\) s.*/\1/p' "$tmp/overhead.log" | awk '{s += $1; n++} END {printf "%.6f", s / n}')
done_tasks=$(grep -c " done in " "$tmp/overhead.log" || true)

{
  echo "# gaintune worker measurements (bench/workers/run_worker_bench.sh)"
  echo
  echo "Machine: $(nproc) cores; $(date -u +%Y-%m-%d). PostgreSQL: $(psql "$admin" -Atc 'SHOW server_version'), local (loopback TCP), fsync off (the test cluster)."
  echo
  echo "## 16-start job (tractor, GN_ISRES, 16 x 250 evaluations)"
  echo
  echo "| run | wall [s] | speed-up vs one process |"
  echo "|---|---|---|"
  printf "| gaintune tune (one process) | %.2f | 1.00 |\n" "$one"
  for n in 1 2; do printf "| %d worker(s) | %.2f | %.2f |\n" "$n" "${wall[$n]}" "$(echo "$one / ${wall[$n]}" | bc -l)"; done
  echo
  echo "The distributed wall time includes the job's split, the assemble task (evaluating every design"
  echo "of the job's selection and writing its artifacts) and the polling of \`submit --wait\` (0.5 s)."
  echo
  echo "## Per-task overhead ($TASKS tasks of one evaluation, one worker)"
  echo
  printf "| job wall [s] | per task [ms] | of which inside the task (parse + run) [ms] | outside (claim, heartbeat, commit) [ms] |\n"
  echo "|---|---|---|---|"
  printf "| %.2f | %.2f | %.2f | %.2f |\n" "$many" "$(echo "1000 * $many / $TASKS" | bc -l)" "$(echo "1000 * $in_task" | bc -l)" \
    "$(echo "1000 * ($many / $TASKS - $in_task)" | bc -l)"
  echo
  echo "Tasks completed: $done_tasks of $TASKS."
} >"$OUT"
cat "$OUT"
