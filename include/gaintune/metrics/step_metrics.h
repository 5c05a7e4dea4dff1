// Response metrics of one sampled output y(t_k), each definition named after the tool it matches
// (REFERENCE.md section 2). e(t) = y(t) - y_final, y_final the model's steady state (not the
// last sample) unless the scenario gives one, y_init = 0 (every simulation starts at rest) unless
// the scenario gives one. Band crossings are located by
// linear interpolation between samples (not for a discrete-time plant: see
// StepMetricsOptions::sampled). A response still outside its band at the last sample
// is "not settled within the horizon": no number is given.
#pragma once

#include <optional>
#include <string>

#include "gaintune/core/vocabulary.h"

#include <Eigen/Dense>

namespace gaintune::metrics {

struct StepMetricsOptions {
  double settling_band = 0.02;  // relative band, in (0, 1)
  double absolute_band = 0;     // > 0: also report |e| <= absolute_band settling [output unit]
  bool rms = true;              // false: rms is left NaN (a tuning objective that does not read it)
  // Rise time from rise_low to rise_high of the way from y_init to y_final (MATLAB stepinfo's
  // RiseTimeLimits, default [0.1 0.9]); 0 <= rise_low < rise_high <= 1.
  double rise_low = 0.1, rise_high = 0.9;
  double y_init = 0;  // the value before the step (stepinfo's yinit); every simulation starts at rest
  // A discrete-time response: the samples are the signal (MATLAB stepinfo on a discrete model),
  // nothing is interpolated. A settling time is the time of the last sample outside the band (t(0)
  // if none); the rise time runs from the first sample at or past rise_low (after the last one
  // below it) to the first sample at or past rise_high. Set for a plant with a sample time.
  bool sampled = false;
  void Validate() const;
};

enum class SettlingStatus { kSettled, kNotSettled, kUndefined };
// Its names ("settled", "not_settled_within_horizon", "undefined") are a vocabulary table
// (gaintune::ToString, core/vocabulary.h).

struct Settling {
  SettlingStatus status = SettlingStatus::kUndefined;
  double time_s = 0;   // meaningful when settled
  double band = 0;     // the band used [output unit]
  std::optional<double> time() const {
    return status == SettlingStatus::kSettled ? std::optional<double>(time_s) : std::nullopt;
  }
};

struct OutputMetrics {
  double peak = 0;         // max_k |y_k|
  double peak_time_s = 0;  // first sample where it occurs
  std::optional<double> final_value;  // model steady state; absent when the loop has none
  // MATLAB lsiminfo / stepinfo TransientTime: last time |e| > band * max |e|.
  Settling settling_peak_relative;
  // Current MATLAB stepinfo SettlingTime: band * |y_final - y_init|; undefined when y_final = 0.
  Settling settling_step_relative;
  // CTMS-style absolute band: |e| <= absolute_band.
  Settling settling_absolute;
  // With d = y_final - y_init and s = sign(d), all absent when d = 0 (or no y_final):
  // 100 max(0, max_k s (y_k - y_final)) / |d| (MATLAB stepinfo Overshoot).
  std::optional<double> overshoot_percent;
  // 100 max(0, max_k -s (y_k - y_init)) / |d| (stepinfo Undershoot: the excursion against the step).
  std::optional<double> undershoot_percent;
  // stepinfo RiseTime: t_high - t_low, t_high the first time y_n = (y - y_init) / d reaches
  // rise_high, t_low the last time before it that y_n crosses rise_low (t(0) if it never was
  // below); both linearly interpolated between samples. Absent when y_n never reaches rise_high.
  std::optional<double> rise_time_s;
  // stepinfo SettlingMin / SettlingMax: min and max of y over the samples from the first one with
  // y_n >= rise_high ("once the response has risen"). Absent with rise_time_s.
  std::optional<double> settling_min, settling_max;
  // 100 max(0, max -sign(e_p) e) / |e_p|, e_p the deviation of largest magnitude.
  double rebound_percent = 0;
  std::optional<double> peak_over_input;  // peak / max |input|; absent for a zero input
  double rms = 0;          // sqrt(trapezoid integral of y^2 / horizon)
  double final_deviation = 0;  // |y(T) - y_final| at the last sample (NaN without y_final)
};

// y: samples on grid t (uniform or not, increasing). final_value empty: every metric that
// needs it is undefined. input_amplitude: max |s| of the scenario's input.
OutputMetrics ComputeOutputMetrics(const Eigen::Ref<const Eigen::VectorXd>& t,
                                   const Eigen::Ref<const Eigen::VectorXd>& y,
                                   std::optional<double> final_value, double input_amplitude,
                                   const StepMetricsOptions& options);

// Last time |e| > band, interpolated (sampled: the last sample outside); not settled when the
// last sample is outside.
Settling SettlingTime(const Eigen::Ref<const Eigen::VectorXd>& t,
                      const Eigen::Ref<const Eigen::VectorXd>& e, double band, bool sampled = false);

double Rms(const Eigen::Ref<const Eigen::VectorXd>& t, const Eigen::Ref<const Eigen::VectorXd>& y);

}  // namespace gaintune::metrics
