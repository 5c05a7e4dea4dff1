#!/usr/bin/env bash
# Fuzzes, with libFuzzer + ASan + UBSan for a bounded time, the problem-file loader and the designs
# of the problems it accepts (fuzz/problem_loader_fuzz.cc, half the time) and the closed-form
# designs (lqr, dlqr, lqrd, place, the stabilisability test) on raw small matrices plus the CSV
# road reader (fuzz/design_fuzz.cc, the other half), and fails on any finding (crash, sanitizer
# report, leak, uncaught exception, timeout, out-of-memory). Needs the Debian packages clang-14 libclang-rt-14-dev besides the
# project's own. Usage: .ci/fuzz.sh [seconds]   (default 60; FUZZ_JOBS=2 runs two workers;
# FUZZ_SEED=n a fixed seed)
# A finding is left in build-asan/findings/ (crash-*, leak-*, timeout-*, oom-*): add it to
# tests/bad_inputs/ with its expectation, fix the loader, and run again.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
jobs="${FUZZ_JOBS:-1}"
# The targets live in the clang ASan + UBSan build of .ci/sanitize.sh (build-asan); configured
# here the same way when that build is not there yet.
if [ ! -f build-asan/CMakeCache.txt ]; then
  CC=clang-14 CXX=clang++-14 cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g1" \
    -DCMAKE_C_FLAGS_DEBUG="-O1 -g1" -DGAINTUNE_SANITIZE=ON -DGAINTUNE_BUILD_FUZZ=ON -DGAINTUNE_BUILD_BENCH=OFF >/dev/null
fi
cmake --build build-asan -j2 --target problem_loader_fuzz design_fuzz
work=build-asan/fuzz-work
findings=build-asan/findings
rm -rf "$work" "$findings"
mkdir -p "$work/corpus" "$work/design_corpus" "$findings"
design_seconds=$(( seconds / 2 ))
loader_seconds=$(( seconds - design_seconds ))
export GAINTUNE_FUZZ_BASE_DIR="$PWD/fuzz/corpus"  # relative CSV paths of the seeds resolve here
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:${UBSAN_OPTIONS:-}"
common=(-timeout=10 -rss_limit_mb=2048 -artifact_prefix="$findings"/ -print_final_stats=1)
# FUZZ_SEED fixes libFuzzer's random seed: .ci/run uses one, so a CI verdict depends on the
# change, not on the draw (a slower machine runs a prefix of the same sequence). Unset, every run
# explores anew: that is how to hunt for findings before they reach CI.
if [ -n "${FUZZ_SEED:-}" ]; then common+=(-seed="$FUZZ_SEED"); fi
args=(-max_total_time="$loader_seconds" -max_len=16384 -dict=fuzz/problem.dict "${common[@]}")
dargs=(-max_total_time="$design_seconds" -max_len=4096 "${common[@]}")
# New inputs go to the first (scratch) corpus folder; fuzz/corpus and fuzz/design_corpus hold
# the committed seeds.
if [ "$jobs" -gt 1 ]; then
  build-asan/problem_loader_fuzz "${args[@]}" -jobs="$jobs" -workers="$jobs" "$work/corpus" fuzz/corpus
  build-asan/design_fuzz "${dargs[@]}" -jobs="$jobs" -workers="$jobs" "$work/design_corpus" fuzz/design_corpus
else
  build-asan/problem_loader_fuzz "${args[@]}" "$work/corpus" fuzz/corpus
  build-asan/design_fuzz "${dargs[@]}" "$work/design_corpus" fuzz/design_corpus
fi
if compgen -G "$findings/*" >/dev/null; then
  echo "fuzz.sh: findings in $findings/:" >&2
  ls -l "$findings"/ >&2
  exit 1
fi
echo "fuzz.sh: no findings in ${seconds} s"
