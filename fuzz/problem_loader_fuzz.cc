// libFuzzer target: the problem-file loader and validator (gaintune::io::ParseProblem) on arbitrary
// bytes. Bad input must come back as ProblemError (std::invalid_argument) or std::runtime_error;
// anything else escaping, a crash, a sanitizer report, a leak, a hang or a blown memory limit is a
// finding. Relative CSV paths resolve in $GAINTUNE_FUZZ_BASE_DIR (.ci/fuzz.sh: fuzz/corpus).
// A problem that loads then has every design computed (ComputeDesign: lqr / lqrd / place on the
// augmented plant; given gains return at once, tuners are refused as "no closed form") when the
// augmented plant has at most kMaxDesignStates states, so the design step sees the loader's
// accepted inputs too (design_fuzz.cc fuzzes it on raw matrices).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "gaintune/core/designs.h"
#include "gaintune/io/problem_file.h"

namespace {
constexpr long kMaxDesignStates = 12;  // O(n^3) designs stay well under the 10 s timeout
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string base_dir = [] {
    const char* d = std::getenv("GAINTUNE_FUZZ_BASE_DIR");
    return std::string(d ? d : ".");
  }();
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const gaintune::Problem pr = gaintune::io::ParseProblem(text, base_dir);
    if (pr.plant.A.rows() + pr.controller.num_integrators() <= kMaxDesignStates) {
      for (const auto& spec : pr.designs) {
        try {
          const gaintune::DesignOutcome d = gaintune::ComputeDesign(pr, spec);
          if (!d.K.allFinite()) __builtin_trap();  // a computed gain is finite
        } catch (const std::invalid_argument&) {  // refused design (weights, stabilisability)
        } catch (const std::runtime_error&) {     // numerically singular design
        }
      }
    }
  } catch (const std::invalid_argument&) {  // ProblemError and its base: rejected input
  } catch (const std::runtime_error&) {     // unreadable files
  }
  return 0;
}
