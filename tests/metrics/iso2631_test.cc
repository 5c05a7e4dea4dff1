// ISO 2631-1 Wk weighting and clause 6 comfort metrics. Ground truth: ISO 2631-1 Table 3 and
// REFERENCE.md section 3, closed forms, and SciPy values from tests/data/comfort_reference.py.
#include "gaintune/metrics/iso2631.h"
#include "gaintune/core/dense.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "gaintune/metrics/stationary.h"

namespace gaintune::metrics {
namespace {

using ::testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;
// ISO 2631-1 Table 3 values are printed to 3 digits and the analogue formula reproduces them
// within 1 % (REFERENCE.md section 3).
constexpr double kTableTolerance = 0.01;
// Two evaluations of the same rational function in double precision.
constexpr double kSameFunctionTolerance = 1e-10;
// SciPy and gaintune computing the same sums in a different order: rounding only.
constexpr double kScipyTolerance = 1e-9;

nlohmann::json LoadReference() {
  std::ifstream in(std::string(GAINTUNE_SOURCE_DIR) + "/tests/data/comfort_reference.json");
  EXPECT_TRUE(in.good()) << "tests/data/comfort_reference.json missing";
  return nlohmann::json::parse(in);
}

TEST(WkFilter, MagnitudesMatchIso2631Table3) {
  const double f_Hz[] = {0.5, 1, 2, 4, 6.3, 8, 10, 16, 31.5, 80};
  const double table_x1000[] = {418, 482, 531, 967, 1054, 1036, 988, 768, 405, 132};
  for (int i = 0; i < 10; ++i) {
    const double expected = table_x1000[i] / 1000.0;
    EXPECT_NEAR(WkMagnitude(f_Hz[i]), expected, kTableTolerance * expected) << f_Hz[i] << " Hz";
  }
}

TEST(WkFilter, MagnitudesMatchScipyPolynomialProduct) {
  const nlohmann::json ref = LoadReference()["wk_magnitude"];
  for (std::size_t i = 0; i < ref["f_hz"].size(); ++i) {
    const double f = ref["f_hz"][i], m = ref["magnitude"][i];
    EXPECT_NEAR(WkMagnitude(f), m, 1e-12 * m) << f << " Hz";
  }
  const nlohmann::json check = LoadReference()["wk_response_check"];
  for (std::size_t i = 0; i < check["f_hz"].size(); ++i) {
    const std::complex<double> want(check["re"][i].get<double>(), check["im"][i].get<double>());
    EXPECT_LE(std::abs(WkResponse(check["f_hz"][i]) - want), 1e-12 * std::abs(want));
  }
}

TEST(WkFilter, PeakIs1_0545At6_17Hz) {
  // Golden-section search for the maximum of |Wk| on [4, 9] Hz.
  double lo = 4.0, hi = 9.0;
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  for (int it = 0; it < 200; ++it) {
    const double a = hi - g * (hi - lo), b = lo + g * (hi - lo);
    if (WkMagnitude(a) > WkMagnitude(b)) hi = b; else lo = a;
  }
  const double f_peak = 0.5 * (lo + hi);
  EXPECT_NEAR(f_peak, 6.17, 0.005);                 // printed to 0.01 Hz
  EXPECT_NEAR(WkMagnitude(f_peak), 1.0545, 5e-5);   // printed to 4 decimals
}

TEST(WkFilter, RealisationEqualsFormula) {
  const LinearFilter wk = WkFilter();
  ASSERT_EQ(wk.num_states(), 8);
  ASSERT_EQ(wk.B.rows(), 8);
  ASSERT_EQ(wk.B.cols(), 1);
  ASSERT_EQ(wk.C.rows(), 1);
  ASSERT_EQ(wk.C.cols(), 8);
  ASSERT_EQ(wk.D.rows(), 1);
  EXPECT_EQ(wk.D(0, 0), 0.0);
  for (double f : {0.01, 0.1, 0.4, 1.0, 2.37, 3.35, 6.17, 12.5, 50.0, 100.0, 1000.0}) {
    const std::complex<double> want = WkResponse(f);
    EXPECT_LE(std::abs(FrequencyResponse(wk, f) - want), kSameFunctionTolerance * std::abs(want))
        << f << " Hz";
  }
  // Poles: the four section denominators.
  const Eigen::VectorXcd poles = Eigenvalues(wk.A);
  for (int i = 0; i < 8; ++i) EXPECT_LT(poles[i].real(), 0.0);
}

TEST(WkFilter, RealisationIsWellScaled) {
  // Steady-state amplitude of every state per unit input amplitude, 0.05-500 Hz: a well-scaled
  // realisation keeps all states of the order of the input (a controllable canonical form of
  // the same Wk has states 1e-11 .. 1 apart).
  const LinearFilter wk = WkFilter();
  double largest = 0.0;
  for (double f = 0.05; f < 500.0; f *= 1.05) {
    const Eigen::MatrixXcd M =
        std::complex<double>(0.0, 2.0 * kPi * f) * Eigen::MatrixXcd::Identity(8, 8) -
        wk.A.cast<std::complex<double>>();
    const Eigen::VectorXcd x = M.partialPivLu().solve(wk.B.col(0).cast<std::complex<double>>());
    largest = std::max(largest, x.cwiseAbs().maxCoeff());
  }
  std::printf("[ Wk states ] largest steady-state |x_i| / |u| over 0.05-500 Hz: %.4f\n", largest);
  EXPECT_LT(largest, 2.0);
  // y = Hl x1 (the last section has D = 0).
  EXPECT_EQ(wk.C.cwiseAbs().maxCoeff(), 1.0);
  EXPECT_EQ(wk.C(0, 6), 1.0);
}

TEST(WkFilter, EquivalentNoiseBandwidthIs20_92Hz) {
  // integral_0^inf |Wk|^2 df = var / 2 for unit-intensity white noise input (two-sided).
  const LinearFilter wk = WkFilter();
  const Eigen::MatrixXd P = SolveContinuousLyapunov(wk.A, wk.B * wk.B.transpose());
  const double enbw = 0.5 * (wk.C * P * wk.C.transpose())(0, 0);
  EXPECT_NEAR(enbw, 20.92, 0.005);  // REFERENCE.md, printed to 0.01 Hz
  const double scipy = LoadReference()["wk_enbw_hz"];
  EXPECT_NEAR(enbw, scipy, 1e-9 * scipy);  // quad of |H|^2 vs Lyapunov
}

// Exact first-order-hold discretisation (what scipy.signal.lsim does): for u linear on each
// step, x[k+1] = Phi x[k] + G1 u[k] + G2 (u[k+1] - u[k]), from expm of the 10 x 10 block matrix.
Eigen::VectorXd SimulateFirstOrderHold(const LinearFilter& f, const Eigen::VectorXd& u, double dt) {
  const int n = f.num_states();
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n + 2, n + 2);
  M.topLeftCorner(n, n) = f.A * dt;
  M.block(0, n, n, 1) = f.B * dt;
  M(n, n + 1) = 1.0;
  const Eigen::MatrixXd E = MatrixExponential(M);
  const Eigen::MatrixXd Phi = E.topLeftCorner(n, n);
  const Eigen::VectorXd G1 = E.block(0, n, n, 1), G2 = E.block(0, n + 1, n, 1);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n), y(u.size());
  for (Eigen::Index k = 0; k < u.size(); ++k) {
    y[k] = (f.C * x)(0) + f.D(0, 0) * u[k];
    if (k + 1 < u.size()) x = Phi * x + G1 * u[k] + G2 * (u[k + 1] - u[k]);
  }
  return y;
}

TEST(WkFilter, TimeResponseMatchesScipyLsim) {
  const nlohmann::json ref = LoadReference()["wk_time_response"];
  const double dt = ref["dt"], t_end = ref["t_end"];
  const int stride = ref["stride"];
  const double f0 = ref["chirp_f0_f1"][0], f1 = ref["chirp_f0_f1"][1];
  const int n = static_cast<int>(std::lround(t_end / dt)) + 1;
  Eigen::VectorXd sine(n), chirp(n);
  for (int k = 0; k < n; ++k) {
    const double t = k * dt;
    sine[k] = std::sin(2.0 * kPi * 5.0 * t);
    chirp[k] = std::cos(2.0 * kPi * (f0 * t + (f1 - f0) * t * t / (2.0 * t_end)));
  }
  const LinearFilter wk = WkFilter();
  for (const auto& [name, u] : {std::pair<std::string, Eigen::VectorXd>{"sine_5hz", sine},
                                std::pair<std::string, Eigen::VectorXd>{"chirp", chirp}}) {
    const Eigen::VectorXd y = SimulateFirstOrderHold(wk, u, dt);
    const std::vector<double> want = ref[name]["y"];
    ASSERT_EQ(static_cast<int>(want.size()), (n - 1) / stride + 1);
    double peak = 0.0, worst = 0.0;
    for (std::size_t i = 0; i < want.size(); ++i) {
      peak = std::max(peak, std::abs(want[i]));
      worst = std::max(worst, std::abs(y[static_cast<Eigen::Index>(i) * stride] - want[i]));
    }
    // Two exact discretisations of the same system (expm accuracy ~1e-13 per step).
    EXPECT_LT(worst, 1e-9 * peak) << name;
    // The 5 Hz sinusoid settles on |Wk(5 Hz)| (last second: transient of the 0.4 Hz
    // high-pass decays as exp(-2.5 t)).
    if (name == "sine_5hz") {
      const double amp = y.tail(static_cast<Eigen::Index>(1.0 / dt)).cwiseAbs().maxCoeff();
      EXPECT_NEAR(amp, WkMagnitude(5.0), 2e-3);
    }
  }
}

TEST(WkFilter, RejectsBadFrequency) {
  try {
    WkResponse(-1.0);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("WkResponse: f_Hz = -1 must be finite and >= 0"));
  }
  EXPECT_THROW(WkMagnitude(std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  EXPECT_THROW(FrequencyResponse(WkFilter(), std::numeric_limits<double>::infinity()),
               std::invalid_argument);
}

Eigen::VectorXd SignalFromSpec(const nlohmann::json& spec, int n, double dt) {
  Eigen::VectorXd a = Eigen::VectorXd::Zero(n);
  for (int k = 0; k < n; ++k) {
    const double t = k * dt;
    for (const auto& s : spec["sines"]) {
      a[k] += s[0].get<double>() * std::sin(2.0 * kPi * s[1].get<double>() * t + s[2].get<double>());
    }
    const auto& b = spec["burst"];
    const double z = (t - b[1].get<double>()) / b[2].get<double>();
    a[k] += b[0].get<double>() * std::exp(-z * z) * std::sin(2.0 * kPi * b[3].get<double>() * t);
  }
  return a;
}

TEST(Iso2631Comfort, MatchesScipyReference) {
  const nlohmann::json ref = LoadReference()["comfort"];
  const double dt = ref["dt"], t_end = ref["t_end"];
  const int n = static_cast<int>(std::lround(t_end / dt)) + 1;
  for (const auto& [name, entry] : ref["signals"].items()) {
    SCOPED_TRACE(name);
    const ComfortMetrics m = WeightedComfort(SignalFromSpec(entry["spec"], n, dt), dt);
    const nlohmann::json& want = entry["metrics"];
    const auto near = [](double got, double expected) {
      EXPECT_NEAR(got, expected, kScipyTolerance * std::abs(expected));
    };
    near(m.duration_s, want["duration_s"]);
    near(m.aw_rms, want["aw_rms"]);
    near(m.mtvv, want["mtvv"]);
    EXPECT_DOUBLE_EQ(m.mtvv_time_s, want["mtvv_time_s"].get<double>());
    near(m.vdv, want["vdv"]);
    near(m.peak_abs, want["peak_abs"]);
    near(m.crest_factor, want["crest_factor"]);
    near(m.mtvv_ratio, want["mtvv_ratio"]);
    near(m.vdv_ratio, want["vdv_ratio"]);
    for (const auto& [index, value] : want["running_rms_samples"].items()) {
      EXPECT_NEAR(m.running_rms[std::stoi(index)], value.get<double>(),
                  kScipyTolerance * std::max(1e-3, value.get<double>()))
          << "running_rms[" << index << "]";
    }
    const bool burst = name == "sines_burst";  // the burst exceeds all three limits
    EXPECT_EQ(m.crest_factor_exceeded, burst);
    EXPECT_EQ(m.mtvv_ratio_exceeded, burst);
    EXPECT_EQ(m.vdv_ratio_exceeded, burst);
    EXPECT_EQ(m.additional_methods_needed, burst);
  }
}

TEST(Iso2631Comfort, SinusoidClosedForms) {
  // a = A sin(2 pi 5 t) over T = 4 s (20 whole periods): a_w = A / sqrt 2, crest sqrt 2,
  // VDV^4 = 3/8 A^4 T, running RMS = A / sqrt 2 once t0 >= 1 s (tau holds 5 whole periods).
  const double A = 1.3, dt = 1e-4, T = 4.0;
  const int n = static_cast<int>(std::lround(T / dt)) + 1;
  Eigen::VectorXd a(n);
  for (int k = 0; k < n; ++k) a[k] = A * std::sin(2.0 * kPi * 5.0 * k * dt);
  const ComfortMetrics m = WeightedComfort(a, dt);
  // Trapezoid on a periodic signal over whole periods is spectrally accurate.
  EXPECT_NEAR(m.aw_rms, A / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(m.vdv, std::pow(3.0 / 8.0 * std::pow(A, 4) * T, 0.25), 1e-12);
  EXPECT_NEAR(m.crest_factor, std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(m.running_rms[n - 1], A / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(m.mtvv, A / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(m.vdv_ratio, std::pow(3.0 / 2.0, 0.25) , 1e-12);  // (3/8)^(1/4) / (1/2)^(1/2)
  // 0.919 lies in 0.5-1 and 0.8-1.6: the more severe label.
  EXPECT_EQ(m.comfort_reaction, ComfortReaction::kUncomfortable);
  EXPECT_EQ(m.comfort_reaction_label, "uncomfortable");
}

TEST(Iso2631Comfort, VdvIsNotDividedByDuration) {
  const double c = 0.7, dt = 0.01, T = 16.0;
  const Eigen::VectorXd a = Eigen::VectorXd::Constant(static_cast<int>(std::lround(T / dt)) + 1, c);
  const ComfortMetrics m = WeightedComfort(a, dt);
  EXPECT_NEAR(m.aw_rms, c, 1e-14);
  EXPECT_NEAR(m.vdv, c * std::pow(T, 0.25), 1e-13);  // = 1.4 m/s^1.75, not 0.7
  EXPECT_NEAR(m.vdv_ratio, 1.0, 1e-13);
  EXPECT_NEAR(m.crest_factor, 1.0, 1e-14);
}

TEST(Iso2631Comfort, RunningRmsWithWindowOffTheGrid) {
  // dt = 3 ms: tau = 333.3 samples, so the lower limit falls inside a step. a^2 = t is linear,
  // hence integrated exactly: running RMS^2 = (t0^2 - (t0 - 1)^2) / 2 = t0 - 1/2 for t0 >= 1,
  // and t0^2 / 2 before (signal zero before t = 0, divisor tau = 1 s).
  const double dt = 0.003;
  const int n = 2001;
  Eigen::VectorXd a(n);
  for (int k = 0; k < n; ++k) a[k] = std::sqrt(k * dt);
  const ComfortMetrics m = WeightedComfort(a, dt);
  for (int k : {0, 1, 100, 333, 334, 500, 1000, n - 1}) {
    const double t0 = k * dt;
    const double want = t0 >= 1.0 ? std::sqrt(t0 - 0.5) : t0 / std::sqrt(2.0);
    EXPECT_NEAR(m.running_rms[k], want, 1e-12) << "t0 = " << t0;
  }
  EXPECT_NEAR(m.mtvv, std::sqrt((n - 1) * dt - 0.5), 1e-12);
  EXPECT_DOUBLE_EQ(m.mtvv_time_s, (n - 1) * dt);
}

TEST(Iso2631Comfort, ZeroSignalHasNoRatios) {
  const ComfortMetrics m = WeightedComfort(Eigen::VectorXd::Zero(100), 0.01);
  EXPECT_EQ(m.aw_rms, 0.0);
  EXPECT_EQ(m.vdv, 0.0);
  EXPECT_TRUE(std::isnan(m.crest_factor));
  EXPECT_TRUE(std::isnan(m.mtvv_ratio));
  EXPECT_TRUE(std::isnan(m.vdv_ratio));
  EXPECT_FALSE(m.additional_methods_needed);
  EXPECT_EQ(m.comfort_reaction_label, "not uncomfortable");
}

TEST(Iso2631Comfort, ComfortReactionMostSevereBand) {
  const std::pair<double, ComfortReaction> cases[] = {
      {0.0, ComfortReaction::kNotUncomfortable},
      {0.3149, ComfortReaction::kNotUncomfortable},
      {0.315, ComfortReaction::kALittleUncomfortable},
      {0.4999, ComfortReaction::kALittleUncomfortable},
      {0.5, ComfortReaction::kFairlyUncomfortable},   // 0.5-0.63 overlaps: the worse label
      {0.7999, ComfortReaction::kFairlyUncomfortable},
      {0.8, ComfortReaction::kUncomfortable},
      {1.0, ComfortReaction::kUncomfortable},         // the paper's limit
      {1.25, ComfortReaction::kVeryUncomfortable},
      {2.0, ComfortReaction::kVeryUncomfortable},     // "> 2" is strict as printed
      {2.0001, ComfortReaction::kExtremelyUncomfortable},
      {10.0, ComfortReaction::kExtremelyUncomfortable},
  };
  for (const auto& [aw, want] : cases) {
    EXPECT_EQ(ComfortReactionFor(aw), want) << aw;
    EXPECT_EQ(ComfortReactionFromString(ToString(want)), want);
  }
  EXPECT_EQ(ToString(ComfortReaction::kALittleUncomfortable), "a little uncomfortable");
  try {
    ComfortReactionFromString("comfy");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("ComfortReactionFromString: \"comfy\""));
  }
  try {
    ComfortReactionFor(-0.1);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("ComfortReactionFor: aw_rms = -0.1 must be finite and >= 0"));
  }
}

TEST(Iso2631Comfort, DailyExposure) {
  EXPECT_DOUBLE_EQ(DailyExposureA8(1.0, 8.0), 1.0);
  EXPECT_DOUBLE_EQ(DailyExposureA8(1.0, 2.0), 0.5);  // 1 m/s^2 for 2 h = the action value
  EXPECT_NEAR(DailyExposureA8(1.15, 8.0), kEuDailyExposureLimitValue_m_s2, 1e-15);
  // VDV scales with the fourth root of duration: 16 times longer doubles it.
  EXPECT_NEAR(DailyVibrationDoseValue(3.0, 1800.0, 8.0), 6.0, 1e-12);
  try {
    DailyExposureA8(1.0, 0.0);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("DailyExposureA8: exposure_hours = 0 must be finite and > 0"));
  }
  EXPECT_THROW(DailyExposureA8(-1.0, 8.0), std::invalid_argument);
  EXPECT_THROW(DailyVibrationDoseValue(1.0, 0.0, 8.0), std::invalid_argument);
  EXPECT_THROW(DailyVibrationDoseValue(-1.0, 10.0, 8.0), std::invalid_argument);
  EXPECT_THROW(DailyVibrationDoseValue(1.0, 10.0, -8.0), std::invalid_argument);
}

TEST(Iso2631Comfort, RejectsBadInput) {
  const auto message = [](const Eigen::VectorXd& a, double dt) {
    try {
      WeightedComfort(a, dt);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  EXPECT_THAT(message(Eigen::VectorXd::Zero(1), 0.01),
              HasSubstr("WeightedComfort: a_w.size() = 1 must be >= 2"));
  EXPECT_THAT(message(Eigen::VectorXd::Zero(10), 0.0),
              HasSubstr("WeightedComfort: dt = 0 must be finite and > 0"));
  Eigen::VectorXd bad = Eigen::VectorXd::Zero(10);
  bad[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(message(bad, 0.01), HasSubstr("WeightedComfort: a_w[3] = nan must be finite"));
}

}  // namespace
}  // namespace gaintune::metrics
