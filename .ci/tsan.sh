#!/usr/bin/env bash
# The service's tests (tests/service: real `gaintune serve` processes over loopback, its worker
# threads, store and long polls) under ThreadSanitizer: clang-14 -fsanitize=thread builds the
# library, the CLI and gaintune_service_tests in build-tsan (-DGAINTUNE_TEST_SET=service). A race
# report in a server child fails the test that started it (the harness scans the server's log),
# and one in the test process fails through TSan's exit code.
# Usage: .ci/tsan.sh   (Debian packages clang-14 libclang-rt-14-dev besides the project's own)
set -euo pipefail
cd "$(dirname "$0")/.."
export GAINTUNE_TEST_INSTRUMENTED=1
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:${TSAN_OPTIONS:-}"
CC=clang-14 CXX=clang++-14 cmake -S . -B build-tsan -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g1" \
  -DCMAKE_C_FLAGS_DEBUG="-O1 -g1" -DGAINTUNE_TSAN=ON -DGAINTUNE_TEST_SET=service -DGAINTUNE_BUILD_BENCH=OFF
cmake --build build-tsan -j2
# TSan maps its shadow memory at fixed addresses; a kernel with more ASLR bits than clang-14's
# runtime expects makes every instrumented program die at start ("unexpected memory mapping").
# Then run without address randomisation, which is all that the runtime needs.
run=()
if ! build-tsan/gaintune --version >/dev/null 2>&1; then
  echo "tsan.sh: the instrumented binary does not start with ASLR; running under setarch -R" >&2
  run=(setarch "$(uname -m)" -R)
fi
"${run[@]}" ctest --test-dir build-tsan -j2 --output-on-failure --timeout 900
