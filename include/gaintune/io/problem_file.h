// Problem files (JSON, problems/schema.json): reading and checking.
//
// The loader rejects unknown keys, wrong types and out-of-range values, and checks the plant
// (finite numbers, positive masses and stiffnesses, dimensions, stabilisability by the PBH test)
// before anything runs. Every failure is a ProblemError whose message starts with the JSON path:
//   "/plant/params/sprung_mass_kg = -700: must be > 0"   (a value that breaks a rule)
//   "/plant/params/unsprung_mass_kg: is required"        (a structural problem)
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

#include "gaintune/core/problem.h"

namespace gaintune::io {

class ProblemError : public std::invalid_argument {
 public:
  // "<path>: <rule>"
  ProblemError(const std::string& path, const std::string& what)
      : std::invalid_argument(path + ": " + what), path_(path) {}
  // "<path> = <value>: <rule>"
  ProblemError(const std::string& path, const std::string& value, const std::string& rule)
      : std::invalid_argument(path + " = " + value + ": " + rule), path_(path) {}
  const std::string& path() const { return path_; }
 private:
  std::string path_;
};

// Limits that protect the machine (issue 7); the problem may lower them, never raise past them.
struct LoaderLimits {
  double max_horizon_s = 3600;
  long max_samples = 5000000;  // horizon / output step per scenario
  int max_states = 200;
  int max_scenarios = 200;
  int max_designs = 200;
  double max_abs_value = 1e15; // any number in a matrix or gain
};

// Files read whole (issue 18): only regular files (a device such as /dev/zero, a FIFO, a socket
// or a folder would never end or is not text) of at most a stated size.
constexpr std::uintmax_t kMaxProblemFileBytes = 64ull << 20;   // problem files: 64 MiB
constexpr std::uintmax_t kMaxResultFileBytes = 512ull << 20;   // result files (export): 512 MiB
constexpr std::uintmax_t kMaxCsvFileBytes = 512ull << 20;      // CSV road profiles: 512 MiB

// Reads the whole file `path` when it is a regular file of at most max_bytes bytes (the bound
// also holds while reading: a file that grows past it is refused). `what` names the file in
// messages ("problem file", "result file"). Throws std::runtime_error naming what, the path, the
// value and the rule, e.g.
//   "problem file /dev/zero: is a character device, not a regular file (only regular files are read)"
//   "problem file big.json: is 70000000 bytes, more than the limit of 67108864 bytes (64 MiB)"
//   "cannot read problem file none.json: No such file or directory"
std::string ReadTextFileGuarded(const std::string& path, const std::string& what,
                                std::uintmax_t max_bytes);

// Reads and checks a problem file (ReadTextFileGuarded with kMaxProblemFileBytes). Relative paths
// inside (CSV road profiles) are relative to the file's folder. Throws ProblemError (bad content)
// or std::runtime_error (unreadable, not a regular file, or too large).
Problem LoadProblemFile(const std::string& path, const LoaderLimits& limits = {});
// The same from JSON text; base_dir resolves relative paths.
Problem ParseProblem(const std::string& json_text, const std::string& base_dir,
                     const LoaderLimits& limits = {});

std::string Sha256Hex(const std::string& bytes);

}  // namespace gaintune::io
