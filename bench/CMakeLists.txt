# Google Benchmark micro-benchmarks and the scaling study (issue 6). Timings are never asserted
# in a test; bench/peers/run_peers.sh runs these next to SciPy and GNU Octave.
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(FATAL_ERROR "gaintune benchmarks need Google Benchmark: apt-get install -y libbenchmark-dev "
                      "(or configure with -DGAINTUNE_BUILD_BENCH=OFF)")
endif()

add_executable(gaintune_micro_bench micro_bench.cc)
target_compile_options(gaintune_micro_bench PRIVATE -Wall -Wextra)
target_compile_definitions(gaintune_micro_bench PRIVATE GAINTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(gaintune_micro_bench PRIVATE gaintune benchmark::benchmark)
set_target_properties(gaintune_micro_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

add_executable(gaintune_scaling_bench scaling_bench.cc)
target_compile_options(gaintune_scaling_bench PRIVATE -Wall -Wextra)
target_compile_definitions(gaintune_scaling_bench PRIVATE GAINTUNE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(gaintune_scaling_bench PRIVATE gaintune)
set_target_properties(gaintune_scaling_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# ---- service load generator (bench/service) ----
# An external HTTP client of `gaintune serve` (plain sockets, nlohmann-json, std::thread): it does
# not link the gaintune library. bench/service/run_service_bench.sh BUILD_DIR runs it.
find_package(Threads REQUIRED)
add_executable(gaintune_service_load service/service_load.cc)
target_compile_options(gaintune_service_load PRIVATE -Wall -Wextra)
target_link_libraries(gaintune_service_load PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
set_target_properties(gaintune_service_load PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
# ---- end ----
