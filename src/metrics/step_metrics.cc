#include "gaintune/metrics/step_metrics.h"

#include "core/kernels.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace gaintune {

template <>
const std::vector<VocabularyEntry<metrics::SettlingStatus>>& VocabularyTable<metrics::SettlingStatus>() {
  static const std::vector<VocabularyEntry<metrics::SettlingStatus>> t = {
      {metrics::SettlingStatus::kSettled, "settled", "the output enters its band and stays in it to the horizon"},
      {metrics::SettlingStatus::kNotSettled, "not_settled_within_horizon",
       "the output is outside its band at the horizon (or its final value is not reached)"},
      {metrics::SettlingStatus::kUndefined, "undefined", "no settling time: the band is zero or the signal not finite"},
  };
  return t;
}
template <>
const char* VocabularyKind<metrics::SettlingStatus>() {
  return "settling status";
}

}  // namespace gaintune

namespace gaintune::metrics {
namespace {

using kernels::Extrema;
using kernels::FindExtrema;

}  // namespace

void StepMetricsOptions::Validate() const {
  if (!(settling_band > 0 && settling_band < 1)) {
    std::ostringstream os;
    os << "StepMetricsOptions::settling_band = " << settling_band << " must be in (0, 1)";
    throw std::invalid_argument(os.str());
  }
  if (!(std::isfinite(absolute_band) && absolute_band >= 0)) {
    std::ostringstream os;
    os << "StepMetricsOptions::absolute_band = " << absolute_band << " must be >= 0";
    throw std::invalid_argument(os.str());
  }
  if (!(rise_low >= 0 && rise_low < rise_high && rise_high <= 1)) {
    std::ostringstream os;
    os << "StepMetricsOptions::rise_low, rise_high = " << rise_low << ", " << rise_high
       << " must satisfy 0 <= rise_low < rise_high <= 1";
    throw std::invalid_argument(os.str());
  }
  if (!std::isfinite(y_init)) throw std::invalid_argument("StepMetricsOptions::y_init must be finite");
}

namespace {

// When |e| enters the band for good: between samples k-1 (outside, e = a) and k (inside, e = b),
// k >= 1, where the linear interpolation of e meets the band on the side of a; sampled: t(k-1),
// the last sample outside. Shared by SettlingTime and SettleBands.
double BandEntry(const Eigen::Ref<const Eigen::VectorXd>& t, Eigen::Index k, double a, double b, double band,
                 bool sampled) {
  if (sampled) return t(k - 1);
  const double level = a > 0 ? band : -band;
  const double frac = (a - level) / (a - b);
  return t(k - 1) + std::clamp(frac, 0.0, 1.0) * (t(k) - t(k - 1));
}

}  // namespace

Settling SettlingTime(const Eigen::Ref<const Eigen::VectorXd>& t,
                      const Eigen::Ref<const Eigen::VectorXd>& e, double band, bool sampled) {
  Settling s;
  s.band = band;
  const Eigen::Index K = e.size();
  if (K == 0 || !std::isfinite(band) || !e.allFinite()) return s;
  if (std::abs(e(K - 1)) > band) {
    s.status = SettlingStatus::kNotSettled;
    return s;
  }
  s.status = SettlingStatus::kSettled;
  Eigen::Index k = K - 1;
  while (k > 0 && std::abs(e(k - 1)) <= band) --k;
  if (k == 0) {
    s.time_s = t(0);  // inside the band from the first sample
    return s;
  }
  s.time_s = BandEntry(t, k, e(k - 1), e(k), band, sampled);
  return s;
}

double Rms(const Eigen::Ref<const Eigen::VectorXd>& t, const Eigen::Ref<const Eigen::VectorXd>& y) {
  const Eigen::Index K = y.size();
  if (K < 2) return K == 1 ? std::abs(y(0)) : 0.0;
  // Trapezoid rule as one vectorised expression (no temporaries).
  const Eigen::Index n = K - 1;
  const double integral =
      0.5 * ((y.head(n).array().square() + y.tail(n).array().square()) * (t.tail(n) - t.head(n)).array()).sum();
  return std::sqrt(integral / (t(K - 1) - t(0)));
}

namespace {

// Settling of e = y - yf for up to three bands in one backward pass over y, in chunks whose
// largest |e| (a vectorised reduction) is compared first: a chunk inside every band still being
// looked for is skipped whole. Same definition and interpolation as SettlingTime.
void SettleBands(const Eigen::Ref<const Eigen::VectorXd>& t, const Eigen::Ref<const Eigen::VectorXd>& y,
                 double yf, const double* bands, Settling** out, int nb, bool sampled) {
  const Eigen::Index K = y.size();
  Eigen::Index exit_at[3] = {-1, -1, -1};  // last index with |e| > band (-1: none)
  bool open[3] = {false, false, false};
  int left = 0;
  for (int i = 0; i < nb; ++i) {
    out[i]->band = bands[i];
    if (!std::isfinite(bands[i])) continue;
    if (std::abs(y(K - 1) - yf) > bands[i]) {
      out[i]->status = SettlingStatus::kNotSettled;
      continue;
    }
    open[i] = true;
    ++left;
  }
  constexpr Eigen::Index kChunk = 32;
  Eigen::Index hi = K;  // [lo, hi) is the chunk
  while (left > 0 && hi > 0) {
    const Eigen::Index lo = std::max<Eigen::Index>(0, hi - kChunk);
    double smallest = INFINITY;
    for (int i = 0; i < nb; ++i)
      if (open[i]) smallest = std::min(smallest, bands[i]);
    const double m = (y.segment(lo, hi - lo).array() - yf).abs().maxCoeff();
    if (m > smallest) {
      for (Eigen::Index k = hi - 1; k >= lo && left > 0; --k) {
        const double a = std::abs(y(k) - yf);
        for (int i = 0; i < nb; ++i)
          if (open[i] && a > bands[i]) {
            exit_at[i] = k;
            open[i] = false;
            --left;
          }
      }
    }
    hi = lo;
  }
  for (int i = 0; i < nb; ++i) {
    Settling& s = *out[i];
    if (s.status == SettlingStatus::kNotSettled || !std::isfinite(bands[i])) continue;
    s.status = SettlingStatus::kSettled;
    const Eigen::Index k = exit_at[i] + 1;  // first index of the final stay inside the band
    if (k == 0) {
      s.time_s = t(0);
      continue;
    }
    s.time_s = BandEntry(t, k, y(k - 1) - yf, y(k) - yf, bands[i], sampled);
  }
}

// stepinfo's RiseTime, SettlingMin and SettlingMax on y_n = (y - yi) / d (see the header).
void Rise(const Eigen::Ref<const Eigen::VectorXd>& t, const Eigen::Ref<const Eigen::VectorXd>& y, double yi, double d,
          const StepMetricsOptions& options, OutputMetrics& m) {
  const Eigen::Index K = y.size();
  const double inv = 1.0 / d;
  auto yn = [&](Eigen::Index k) { return (y(k) - yi) * inv; };
  Eigen::Index hi = 0;
  while (hi < K && !(yn(hi) >= options.rise_high)) ++hi;
  if (hi == K) return;  // never rises that far
  // The level crossed between samples a (before) and b, interpolated linearly; t(a) if none.
  auto cross = [&](Eigen::Index a, double level) {
    if (options.sampled) return t(a + 1);  // the first sample at or past the level
    const double fa = yn(a), fb = yn(a + 1);
    const double frac = fb != fa ? (level - fa) / (fb - fa) : 0.0;
    return t(a) + std::clamp(frac, 0.0, 1.0) * (t(a + 1) - t(a));
  };
  const double t_high = hi == 0 ? t(0) : cross(hi - 1, options.rise_high);
  Eigen::Index lo = hi;  // last sample below rise_low before hi
  while (lo > 0 && !(yn(lo - 1) < options.rise_low)) --lo;
  const double t_low = lo == 0 ? t(0) : cross(lo - 1, options.rise_low);
  m.rise_time_s = t_high - t_low;
  const Extrema tail = FindExtrema(y.data() + hi, K - hi);
  m.settling_min = tail.min;
  m.settling_max = tail.max;
}

}  // namespace

OutputMetrics ComputeOutputMetrics(const Eigen::Ref<const Eigen::VectorXd>& t,
                                   const Eigen::Ref<const Eigen::VectorXd>& y,
                                   std::optional<double> final_value, double input_amplitude,
                                   const StepMetricsOptions& options) {
  options.Validate();
  OutputMetrics m;
  const Eigen::Index K = y.size();
  if (K == 0) return m;
  // One pass for max, min and finiteness; the first index of a maximum is then found by a scan
  // that stops there. max_k (y_k - c) = max_k y_k - c exactly (rounding is monotone).
  const Extrema ex = FindExtrema(y.data(), K);
  const bool finite = ex.finite;
  const double ymax = ex.max, ymin = ex.min;
  Eigen::Index ip = 0;
  if (finite) {
    const double peak = std::max(std::abs(ymax), std::abs(ymin));
    while (std::abs(y(ip)) != peak) ++ip;
  } else {
    for (Eigen::Index k = 1; k < K; ++k)
      if (std::abs(y(k)) > std::abs(y(ip))) ip = k;
  }
  m.peak = std::abs(y(ip));
  m.peak_time_s = t(ip);
  m.rms = options.rms ? Rms(t, y) : NAN;
  if (input_amplitude > 0 && std::isfinite(input_amplitude)) m.peak_over_input = m.peak / input_amplitude;
  m.final_value = final_value;
  m.final_deviation = NAN;
  if (!final_value || !finite) return m;
  m.final_deviation = std::abs(y(K - 1) - *final_value);
  const double yf = *final_value;
  const double emax = ymax - yf, emin = ymin - yf;
  const double eabs = std::max(std::abs(emax), std::abs(emin));
  Eigen::Index ie = 0;
  while (std::abs(y(ie) - yf) != eabs) ++ie;
  const double ep = y(ie) - yf;
  double bands[3];
  Settling* outs[3];
  int nb = 0;
  bands[nb] = options.settling_band * std::abs(ep);
  outs[nb++] = &m.settling_peak_relative;
  const double yi = options.y_init, d = yf - yi;
  if (d != 0) {
    bands[nb] = options.settling_band * std::abs(d);
    outs[nb++] = &m.settling_step_relative;
    m.overshoot_percent = 100.0 * std::max(0.0, d > 0 ? emax : -emin) / std::abs(d);
    m.undershoot_percent = 100.0 * std::max(0.0, d > 0 ? yi - ymin : ymax - yi) / std::abs(d);
    Rise(t, y, yi, d, options, m);
  }
  if (options.absolute_band > 0) {
    bands[nb] = options.absolute_band;
    outs[nb++] = &m.settling_absolute;
  }
  SettleBands(t, y, yf, bands, outs, nb, options.sampled);
  if (ep == 0) m.settling_peak_relative.status = SettlingStatus::kSettled;
  if (ep != 0) m.rebound_percent = 100.0 * std::max(0.0, ep > 0 ? -emin : emax) / std::abs(ep);
  return m;
}

}  // namespace gaintune::metrics
