// Job ids of every store: 16 lowercase hex digits from a seeded 64-bit generator (unique in
// practice; the stores' primary keys refuse a repeat).
#pragma once

#include <cstdio>
#include <mutex>
#include <random>
#include <string>

namespace gaintune::store {

inline std::string NewJobId() {
  static std::mutex m;
  static std::mt19937_64 rng{std::random_device{}()};
  std::lock_guard<std::mutex> lock(m);
  char buf[20];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(rng()));
  return buf;
}

}  // namespace gaintune::store
