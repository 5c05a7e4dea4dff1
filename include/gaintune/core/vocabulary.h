// The words a problem file, a job and the command line know, each an enum class with one table:
// its name as written, a one-line description and what it needs. The loader, --help, the bench,
// the job layer and every error message read these tables; a name is parsed once and never
// compared as a string downstream. An unknown name is refused with the list of valid ones.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace gaintune {

// How a design's gain is found.
enum class DesignMethod { kGiven, kLqr, kPlace, kTune, kPareto };
// A gain computed from the problem alone (given, lqr, place): what tuners and fronts start from.
inline bool IsClosedForm(DesignMethod m) {
  return m == DesignMethod::kGiven || m == DesignMethod::kLqr || m == DesignMethod::kPlace;
}
// How a pareto design finds its front (tune/pareto.h).
enum class ParetoAlgorithm { kNsga2, kEpsilonConstraint };

// A tuner's optimiser. NLopt names are NLopt's own; GT_NELDERMEAD is gaintune's textbook
// Nelder-Mead (tuner.h); ipopt is the interior-point tuner on smooth surrogates (ipopt_tuner.h).
enum class Algorithm {
  kLnCobyla,
  kLnBobyqa,
  kLnSbplx,
  kLnNelderMead,
  kGnCrs2Lm,
  kGnIsres,
  kGnDirectL,
  kGnEsch,
  kGMlslLds,
  kGtNelderMead,
  kIpopt,
};

enum class PlantType { kQuarterCar, kHalfCar, kStateSpace };

// A named parameter of the quarter-car plant (plant::QuarterCarParams), as variants and
// uncertain parameters name it.
enum class QuarterCarParam {
  kSprungMass,
  kUnsprungMass,
  kSuspensionStiffness,
  kSuspensionDamping,
  kTyreStiffness,
  kTyreDamping,
  kGravity,
};

// How requirements stated over plant variants combine the variants ("over_variants"): the
// nominal plant only, the worst variant (objective max over variants, every constraint on every
// variant) or the mean objective (every constraint still on every variant).
enum class VariantAggregate { kNominal, kWorst, kMean };

// Distribution of an uncertain parameter: uniform on [min, max]; normal (mean, std), truncated to
// [min, max] when given.
enum class Distribution { kUniform, kNormal };

// A scenario's input signal ("input": {"type": ...}).
enum class InputType { kStep, kRampStep, kBump, kPulses, kBumps, kSine, kIso8608, kCsv };

// A metric that requirements can name (README "Metric definitions" states each one exactly).
enum class Metric {
  // per output of a scenario
  kSettlingTime,              // settling_time_s: 2 % band of the peak deviation (peak-relative)
  kSettlingTimeStepRelative,  // settling_time_step_relative_s: band of |y_final - y_initial|
  kSettlingTimeAbsolute,      // settling_time_absolute_s: absolute band
  kOvershootPercent,
  kReboundPercent,
  kUndershootPercent,         // undershoot_percent (MATLAB stepinfo Undershoot)
  kRiseTime,                  // rise_time_s (stepinfo RiseTime, limits rise_time_limits)
  kSettlingMin,               // settling_min (stepinfo SettlingMin)
  kSettlingMax,               // settling_max (stepinfo SettlingMax)
  kPeak,
  kPeakOverInput,
  kRms,
  // per scenario
  kPeakControl,               // peak_control_N
  kRmsControl,                // rms_control_N
  kRmsBodyAcceleration,
  kComfortAw,
  kComfortVdv,
  kComfortMtvv,
  kMaxSuspensionTravel,       // max_suspension_travel_m
  kMaxTyreLoadRatio,
  kMinTyreLoad,               // min_tyre_load_N: static load + min dynamic tyre force [N] (< 0: lift-off)
  kAirborneTime,              // airborne_time_s: time the tyre load (of a tyre that could pull) is negative [s]
  kTimeOnStop,                // time_on_stop_s: time the suspension is beyond its bump stops' free travel [s]
  kPeakForceRate,             // peak_force_rate_N_per_s: max |F'| of the lagged, rate-limited actuators [N/s]
  kTimeAtRateLimit,           // time_at_rate_limit_s: time an actuator's force rate is at its limit [s]
  kStationaryComfortAw,       // Lyapunov a_w on an ISO 8608 road (no simulation)
  kSeatComfortAw,             // seat_comfort_aw: a_w at the seat pan (plant.seat) [m/s^2]
  kSeatComfortVdv,            // seat_comfort_vdv [m/s^1.75]
  kStationarySeatComfortAw,   // stationary_seat_comfort_aw: Lyapunov a_w at the seat pan
  // per design
  kSpectralAbscissa,
  // per design, the pole region of MATLAB's TuningGoal.Poles (discrete poles via s = ln(z) / Ts)
  kMinDecayRate,              // min_decay_rate: min over the poles of -Re(s) [1/s]
  kMinDampingRatio,           // min_damping_ratio: min over the poles of -Re(s) / |s|
  kMaxNaturalFrequency,       // max_natural_frequency_rad_s: max over the poles of |s| [rad/s]
};

enum class MetricScope { kOutput, kScenario, kDesign };
// The plant role a metric reads (plant::SuspensionRoles), if any.
enum class MetricRole { kNone, kBodyAcceleration, kSuspensionDeflection, kDynamicTyreForce, kBumpStop, kSeat, kRateLimit };

struct MetricTraits {
  MetricScope scope = MetricScope::kOutput;
  MetricRole role = MetricRole::kNone;
  bool needs_simulation = true;   // false: from poles or a Lyapunov equation
  bool needs_random_road = false; // an ISO 8608 scenario
  bool reads_rms = false;         // the evaluation must compute rms values
  bool reads_control = false;     // the actuator force
  bool reads_comfort = false;     // the Wk-weighted body acceleration
  bool reads_seat_comfort = false;  // the Wk-weighted seat-pan acceleration
};
MetricTraits Traits(Metric m);

// One row of a vocabulary table.
template <typename E>
struct VocabularyEntry {
  E value;
  const char* name;         // as written in problem files, the API and on the command line
  const char* description;  // one line, for --help and error messages
};

// The table of an enum (defined in src/core/vocabulary.cc for each enum above and for the job
// layer's enums).
template <typename E>
const std::vector<VocabularyEntry<E>>& VocabularyTable();

// What the word is called in messages ("design method", "tuner algorithm", ...).
template <typename E>
const char* VocabularyKind();

template <typename E>
std::string_view ToString(E value) {
  for (const auto& e : VocabularyTable<E>())
    if (e.value == value) return e.name;
  return "?";
}

template <typename E>
std::optional<E> TryParse(std::string_view name) {
  for (const auto& e : VocabularyTable<E>())
    if (name == e.name) return e.value;
  return std::nullopt;
}

// "a, b, c": the valid names in table order.
template <typename E>
std::string ValidNames(std::string_view separator = ", ") {
  std::string out;
  for (const auto& e : VocabularyTable<E>()) {
    if (!out.empty()) out += separator;
    out += e.name;
  }
  return out;
}

// Throws std::invalid_argument "unknown <kind> 'x' (valid: a, b, c)".
template <typename E>
E Parse(std::string_view name) {
  if (auto v = TryParse<E>(name)) return *v;
  throw std::invalid_argument("unknown " + std::string(VocabularyKind<E>()) + " '" + std::string(name) +
                              "' (valid: " + ValidNames<E>() + ")");
}

// Properties of an algorithm that the tuners and the bench read (one row per Algorithm).
struct AlgorithmTraits {
  bool stochastic = false;          // results depend on the seed (the bench runs several seeds)
  bool native_constraints = false;  // takes inequality constraints itself (else AUGLAG or a barrier)
  bool global = false;              // a global method (no initial step)
  bool local_subsidiary = false;    // usable as the local method of G_MLSL_LDS and AUGLAG
};
AlgorithmTraits Traits(Algorithm a);

// Every algorithm in table order (the bench's default list).
std::vector<Algorithm> AllAlgorithms();

}  // namespace gaintune
