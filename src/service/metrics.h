// Counters of the service for /metrics (Prometheus text format 0.0.4): requests by status class,
// a request latency histogram, tuner evaluations (total and per second over the last window).
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <deque>
#include <map>
#include <mutex>
#include <string>

#include "gaintune/store/store.h"

namespace gaintune::service {

class Metrics {
 public:
  // Upper bounds of the latency histogram's buckets [s] (then +Inf).
  static constexpr std::array<double, 12> kLatencyBuckets_s = {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
                                                               0.05,   0.1,   0.25,   0.5,   1,     2.5};
  // Evaluations per second are counted over this window [s].
  static constexpr double kRateWindow_s = 10;

  void ObserveRequest(int status, double seconds);
  void AddEvaluations(long n);
  // The text of /metrics; counts: jobs by state from the store; running: jobs a worker runs.
  std::string Render(const std::map<store::JobState, long>& counts, long workers) const;

 private:
  mutable std::mutex m_;
  std::array<long, kLatencyBuckets_s.size() + 1> buckets_{};
  double latency_sum_s_ = 0;
  long requests_ = 0;
  std::map<int, long> by_status_;
  long evaluations_ = 0;
  std::deque<std::pair<std::chrono::steady_clock::time_point, long>> recent_;  // (when, evaluations)
};

}  // namespace gaintune::service
