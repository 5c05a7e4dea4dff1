#include "service/metrics.h"

#include <cstdio>
#include <sstream>

namespace gaintune::service {

void Metrics::ObserveRequest(int status, double seconds) {
  std::lock_guard<std::mutex> lock(m_);
  size_t b = 0;
  while (b < kLatencyBuckets_s.size() && seconds > kLatencyBuckets_s[b]) ++b;
  ++buckets_[b];
  latency_sum_s_ += seconds;
  ++requests_;
  ++by_status_[status];
}

void Metrics::AddEvaluations(long n) {
  if (n <= 0) return;
  std::lock_guard<std::mutex> lock(m_);
  evaluations_ += n;
  const auto now = std::chrono::steady_clock::now();
  recent_.emplace_back(now, n);
  while (!recent_.empty() && now - recent_.front().first > std::chrono::duration<double>(kRateWindow_s))
    recent_.pop_front();
}

std::string Metrics::Render(const std::map<store::JobState, long>& counts, long workers) const {
  std::lock_guard<std::mutex> lock(m_);
  std::ostringstream os;
  os << "# HELP gaintune_jobs Jobs in the store by status.\n# TYPE gaintune_jobs gauge\n";
  for (const auto& [state, n] : counts) os << "gaintune_jobs{status=\"" << ToString(state) << "\"} " << n << "\n";
  const auto q = counts.find(store::JobState::kQueued);
  os << "# HELP gaintune_queue_length Jobs waiting for a worker.\n# TYPE gaintune_queue_length gauge\n"
     << "gaintune_queue_length " << (q == counts.end() ? 0 : q->second) << "\n";
  os << "# HELP gaintune_workers Workers that run jobs.\n# TYPE gaintune_workers gauge\ngaintune_workers " << workers
     << "\n";
  os << "# HELP gaintune_evaluations_total Tuner candidate evaluations done by this process.\n"
     << "# TYPE gaintune_evaluations_total counter\ngaintune_evaluations_total " << evaluations_ << "\n";
  long window = 0;
  const auto now = std::chrono::steady_clock::now();
  for (const auto& [t, n] : recent_)
    if (now - t <= std::chrono::duration<double>(kRateWindow_s)) window += n;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", window / kRateWindow_s);
  os << "# HELP gaintune_evaluations_per_second Tuner evaluations per second over the last " << kRateWindow_s
     << " s.\n# TYPE gaintune_evaluations_per_second gauge\ngaintune_evaluations_per_second " << buf << "\n";
  os << "# HELP gaintune_http_requests_total HTTP requests answered, by status code.\n"
     << "# TYPE gaintune_http_requests_total counter\n";
  for (const auto& [status, n] : by_status_) os << "gaintune_http_requests_total{code=\"" << status << "\"} " << n << "\n";
  os << "# HELP gaintune_http_request_duration_seconds Time from a whole request to its answer.\n"
     << "# TYPE gaintune_http_request_duration_seconds histogram\n";
  long cumulative = 0;
  for (size_t b = 0; b < kLatencyBuckets_s.size(); ++b) {
    cumulative += buckets_[b];
    std::snprintf(buf, sizeof buf, "%g", kLatencyBuckets_s[b]);
    os << "gaintune_http_request_duration_seconds_bucket{le=\"" << buf << "\"} " << cumulative << "\n";
  }
  cumulative += buckets_.back();
  os << "gaintune_http_request_duration_seconds_bucket{le=\"+Inf\"} " << cumulative << "\n";
  std::snprintf(buf, sizeof buf, "%.9g", latency_sum_s_);
  os << "gaintune_http_request_duration_seconds_sum " << buf << "\n";
  os << "gaintune_http_request_duration_seconds_count " << requests_ << "\n";
  return os.str();
}

}  // namespace gaintune::service
