// The bench's documents (issue 6): bench.json (the data), bench.md (the tables and targets) and
// the convergence panel, from a method benchmark and the kernels' timings.
#pragma once

#include <string>
#include <vector>

#include "gaintune/bench/method_bench.h"
#include "gaintune/bench/micro.h"
#include "gaintune/io/plots.h"

namespace gaintune::bench {

// "gaintune-bench/1": problem, budget, seeds, methods with every run, references, micro timings,
// provenance. micro_note: why the micro-benchmarks did not run ("" when they did).
std::string BenchJson(const Problem& problem, const MethodBenchOptions& options, const MethodBenchResult& result,
                      const std::vector<MicroResult>& micro, const std::string& micro_note);

// The markdown report: the methods' table, the reference rows, the kernels and the targets.
std::string BenchMarkdown(const Problem& problem, const MethodBenchOptions& options, const MethodBenchResult& result,
                          const std::vector<MicroResult>& micro, const std::string& micro_note,
                          int micro_repetitions);

// Best feasible objective against evaluations, the median run of each method.
io::Panel BenchConvergencePanel(const MethodBenchResult& result);

}  // namespace gaintune::bench
