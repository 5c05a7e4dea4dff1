#!/usr/bin/env bash
# The consumer test (ctest consumer_project): installs the built gaintune into a scratch prefix,
# builds examples/consumer against the installed package and runs it on tracking.json; checks
# the tuned gain against the closed form k = (1, 1) (see tracking.json's description).
# Usage: run_test.sh BUILD_DIR SOURCE_DIR CMAKE CXX [CXXFLAGS]  (the sanitizer flags of a sanitized build)
set -euo pipefail
build="$1" src="$2" cmake="$3" cxx="$4" flags="${5:-}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$cmake" --install "$build" --prefix "$work/prefix" >/dev/null
test -x "$work/prefix/bin/gaintune"
test -f "$work/prefix/include/gaintune/job/job.h"
# Public headers show our types, Eigen and the standard library only.
if grep -rlE '#include *<(nlopt|cvode|sundials|Ip|boost|sqlite|libpq|nlohmann)' "$work/prefix/include"; then
  echo "a public header includes a private dependency" >&2
  exit 1
fi
"$cmake" -S "$src/examples/consumer" -B "$work/build" -DCMAKE_PREFIX_PATH="$work/prefix" \
  -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS="$flags" >/dev/null
"$cmake" --build "$work/build" -j2 >/dev/null
out="$("$work/build/tune_tracking" "$src/examples/consumer/tracking.json")"
echo "$out" | tail -3
echo "$out" | grep -q '^event 1 job_started'
echo "$out" | grep -q 'status succeeded'
# k = (1, 1) to the tuner's tolerance (tests/tune/tuner_test.cc: 1e-4 on k1, 2e-2 on k2).
echo "$out" | awk '/^design tuned/ { k1 = substr($5, 2) + 0; k2 = $6 + 0;
  if (k1 < 0.999 || k1 > 1.001 || k2 < 0.98 || k2 > 1.02) { print "tuned K off the closed form: " k1 ", " k2; exit 1 }
  found = 1 } END { exit found ? 0 : 1 }'
