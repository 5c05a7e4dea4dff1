// Tunes a problem through the library's job API, as a program of its own would:
//   tune_tracking PROBLEM.json
// prints every event and the tuned gain; writes nothing (a memory sink). Exit 0 when the tune
// job succeeded and its tuned design is feasible.
#include <cstdio>
#include <iostream>

#include <gaintune/io/problem_file.h>
#include <gaintune/job/job.h>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: tune_tracking PROBLEM.json\n";
    return 2;
  }
  try {
    const gaintune::Problem problem = gaintune::io::LoadProblemFile(argv[1]);
    gaintune::job::JobSpec spec;
    spec.kind = gaintune::job::JobKind::kTune;
    gaintune::io::MemorySink sink;
    const auto on_event = [](const gaintune::job::Event& e) {
      std::printf("event %ld %s %s evaluations=%ld best=%.6g\n", e.sequence,
                  std::string(gaintune::ToString(e.kind)).c_str(), e.design.c_str(), e.evaluations,
                  e.best_objective);
    };
    const auto result = gaintune::job::RunJob(problem, spec, sink, on_event);
    std::printf("status %s, %zu artifacts\n", std::string(gaintune::ToString(result.status)).c_str(),
                result.artifacts.size());
    for (const auto& d : result.designs)
      if (d.tuning) {
        std::printf("design %s K = [%.6f %.6f] objective %.6f feasible %d\n", d.name.c_str(), d.K(0, 0), d.K(0, 1),
                    d.requirements->objective, d.requirements->feasible ? 1 : 0);
        if (!d.requirements->feasible) return 1;
      }
    return result.status == gaintune::job::JobStatus::kSucceeded ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  }
}
