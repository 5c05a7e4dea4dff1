#!/usr/bin/env bash
# The whole project built with AddressSanitizer + UndefinedBehaviorSanitizer by clang-14
# (-DGAINTUNE_SANITIZE=ON; clang compiles this Eigen-heavy code about twice as fast as g++) in
# build-asan, with the libFuzzer targets of fuzz/ in the same build (-DGAINTUNE_BUILD_FUZZ=ON:
# .ci/fuzz.sh runs them), and the test suite run there (but three kill-and-restart tests, below). Any sanitizer report fails the test
# that triggered it (UBSan does not recover: -fno-sanitize-recover=undefined).
# Usage: .ci/sanitize.sh   (Debian packages clang-14 libclang-rt-14-dev besides the project's own)
set -euo pipefail
cd "$(dirname "$0")/.."
export GAINTUNE_TEST_INSTRUMENTED=1
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:${UBSAN_OPTIONS:-}"
# -O1: a third of the compile time of -O2 with Eigen, and the sanitizers see the same code paths.
CC=clang-14 CXX=clang++-14 cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g1" \
  -DCMAKE_C_FLAGS_DEBUG="-O1 -g1" -DGAINTUNE_SANITIZE=ON -DGAINTUNE_BUILD_FUZZ=ON -DGAINTUNE_BUILD_BENCH=OFF
cmake --build build-asan -j2
# Left out here (they run in the release build's suite): the three tests that kill a worker, a
# server or PostgreSQL and wait for the job to finish again. Under ASan their tune jobs take 5 to
# 20 times as long (60 to 110 s each, a quarter of this run's time), and the code they run is
# the job and store code the other Workers.* and ServiceDurability.* tests run here.
ctest --test-dir build-asan -j2 --output-on-failure --timeout 900 \
  -E '^(Workers\.AKilledWorkersTaskIsRunAgainAndTheResultIsTheOneProcessResult|Workers\.AJobSurvivesAPostgresRestart|ServiceDurability\.KillNineKeepsFinishedJobsAndResumesTheRunningOneFromItsCheckpoint)$'
