// Internal: the one thread loop of the library (the job's tuners and evaluations, the Monte
// Carlo samples).
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <thread>
#include <vector>

namespace gaintune {

// Runs fn(0) .. fn(n - 1) on up to `threads` threads (the calling one among them), each index
// once; fn must be safe to run concurrently for different indices.
template <typename F>
void ParallelFor(size_t n, unsigned threads, F&& fn) {
  if (n == 0) return;
  threads = static_cast<unsigned>(std::min<size_t>(std::max(1u, threads), n));
  std::atomic<size_t> next{0};
  auto loop = [&]() {
    for (size_t i; (i = next.fetch_add(1)) < n;) fn(i);
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t) pool.emplace_back(loop);
  loop();
  for (auto& t : pool) t.join();
}

// The machine's hardware threads (at least 1).
inline unsigned HardwareThreads() { return std::max(1u, std::thread::hardware_concurrency()); }

}  // namespace gaintune
