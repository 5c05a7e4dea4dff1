// Google Benchmark micro-benchmarks of gaintune's kernels on the paper plant (issue 6):
// problems/kubota-m110x.json, scenario road_step (0.25 m ideal step, 10 s, 1 ms grid), design
// paper (K = [250 500 300 200 150]). The kernels are gaintune::bench::MicroKernels, the same
// calls `gaintune bench` times for bench.json "micro".
//
//   gaintune_micro_bench [--problem FILE] [--scenario NAME] [--design NAME] [Google Benchmark flags, e.g.
//                        --benchmark_repetitions=9 --benchmark_report_aggregates_only=true
//                        --benchmark_format=json]
#include <cstring>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "gaintune/bench/micro.h"
#include "gaintune/io/problem_file.h"

namespace {

std::unique_ptr<gaintune::Problem> g_problem;
std::unique_ptr<gaintune::bench::MicroKernels> g_kernels;

}  // namespace

int main(int argc, char** argv) {
  std::string problem_path = std::string(GAINTUNE_SOURCE_DIR) + "/problems/kubota-m110x.json";
  gaintune::bench::MicroOptions options;
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--problem") == 0 && i + 1 < argc) {
      problem_path = argv[++i];
      continue;
    }
    if (std::strcmp(argv[i], "--scenario") == 0 && i + 1 < argc) {
      options.scenario = argv[++i];
      continue;
    }
    if (std::strcmp(argv[i], "--design") == 0 && i + 1 < argc) {
      options.design = argv[++i];
      continue;
    }
    rest.push_back(argv[i]);
  }
  int rest_argc = static_cast<int>(rest.size());
  try {
    g_problem = std::make_unique<gaintune::Problem>(gaintune::io::LoadProblemFile(problem_path));
    g_kernels = std::make_unique<gaintune::bench::MicroKernels>(*g_problem, options);
  } catch (const std::exception& e) {
    std::cerr << "gaintune_micro_bench: " << e.what() << "\n";
    return 2;
  }
  for (auto& k : g_kernels->Kernels()) {
    auto run = k.run;
    const bool simulation = k.name.rfind("simulate_", 0) == 0;
    benchmark::RegisterBenchmark(k.name.c_str(), [run, simulation](benchmark::State& state) {
      for (auto _ : state) run();
      benchmark::DoNotOptimize(g_kernels->checksum());
      if (simulation)
        state.counters["steps"] = static_cast<double>(g_kernels->last_status().steps);
    })->Unit(benchmark::kMicrosecond);
  }
  benchmark::Initialize(&rest_argc, rest.data());
  if (benchmark::ReportUnrecognizedArguments(rest_argc, rest.data())) return 1;
  benchmark::AddCustomContext("problem", problem_path);
  benchmark::AddCustomContext("states_with_wk", std::to_string(g_kernels->loop().num_states()));
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
