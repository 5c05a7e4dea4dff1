#include "gaintune/core/vocabulary.h"

namespace gaintune {

template <>
const std::vector<VocabularyEntry<DesignMethod>>& VocabularyTable<DesignMethod>() {
  static const std::vector<VocabularyEntry<DesignMethod>> t = {
      {DesignMethod::kGiven, "given", "a gain written in the problem file (K)"},
      {DesignMethod::kLqr, "lqr", "linear-quadratic regulator on the gain coordinates (Q, R, N or Bryson)"},
      {DesignMethod::kPlace, "place", "pole placement (poles of the loop on the gain coordinates)"},
      {DesignMethod::kTune, "tune", "optimisation over simulated scenarios from a start design (needs requirements)"},
      {DesignMethod::kPareto, "pareto",
       "the Pareto front of 2 or 3 metrics under the requirements' constraints (NSGA-II or epsilon-constraint)"},
  };
  return t;
}
template <>
const char* VocabularyKind<DesignMethod>() {
  return "design method";
}

template <>
const std::vector<VocabularyEntry<ParetoAlgorithm>>& VocabularyTable<ParetoAlgorithm>() {
  static const std::vector<VocabularyEntry<ParetoAlgorithm>> t = {
      {ParetoAlgorithm::kNsga2, "nsga2", "pagmo 2's NSGA-II (Deb et al. 2002) on the log-scaled gains, seeded"},
      {ParetoAlgorithm::kEpsilonConstraint, "epsilon_constraint",
       "two metrics: minimise the first with the second bounded, the bound swept between the anchors, warm-started"},
  };
  return t;
}
template <>
const char* VocabularyKind<ParetoAlgorithm>() {
  return "pareto algorithm";
}

template <>
const std::vector<VocabularyEntry<Algorithm>>& VocabularyTable<Algorithm>() {
  static const std::vector<VocabularyEntry<Algorithm>> t = {
      {Algorithm::kLnCobyla, "LN_COBYLA", "NLopt COBYLA: local, linear approximations, native constraints"},
      {Algorithm::kLnBobyqa, "LN_BOBYQA", "NLopt BOBYQA: local, quadratic models (constraints by AUGLAG)"},
      {Algorithm::kLnSbplx, "LN_SBPLX", "NLopt Subplex: local, Nelder-Mead on subspaces (constraints by AUGLAG)"},
      {Algorithm::kLnNelderMead, "LN_NELDERMEAD", "NLopt Nelder-Mead with restarts (constraints by AUGLAG)"},
      {Algorithm::kGnCrs2Lm, "GN_CRS2_LM", "NLopt controlled random search: global, seeded (constraints by AUGLAG)"},
      {Algorithm::kGnIsres, "GN_ISRES", "NLopt ISRES evolution strategy: global, seeded, native constraints"},
      {Algorithm::kGnDirectL, "GN_DIRECT_L", "NLopt DIRECT-L: global, deterministic (constraints by AUGLAG)"},
      {Algorithm::kGnEsch, "GN_ESCH", "NLopt ESCH evolutionary: global, seeded (constraints by AUGLAG)"},
      {Algorithm::kGMlslLds, "G_MLSL_LDS", "NLopt MLSL on Sobol points with a local method (constraints by AUGLAG)"},
      {Algorithm::kGtNelderMead, "GT_NELDERMEAD",
       "textbook Nelder-Mead (Lagarias et al. 1998, as SciPy), constraints as an extreme barrier"},
      {Algorithm::kIpopt, "ipopt", "Ipopt interior point on smooth surrogates with exact gradients"},
  };
  return t;
}
template <>
const char* VocabularyKind<Algorithm>() {
  return "tuner algorithm";
}

template <>
const std::vector<VocabularyEntry<PlantType>>& VocabularyTable<PlantType>() {
  static const std::vector<VocabularyEntry<PlantType>> t = {
      {PlantType::kQuarterCar, "quarter_car", "two-mass quarter car with an actuator (paper's tractor model)"},
      {PlantType::kHalfCar, "half_car", "pitch-plane half car: a body on two axles, an actuator per axle, the rear road delayed"},
      {PlantType::kStateSpace, "state_space", "any linear plant as A, B, C, D (continuous or discrete)"},
  };
  return t;
}
template <>
const char* VocabularyKind<PlantType>() {
  return "plant type";
}

template <>
const std::vector<VocabularyEntry<QuarterCarParam>>& VocabularyTable<QuarterCarParam>() {
  static const std::vector<VocabularyEntry<QuarterCarParam>> t = {
      {QuarterCarParam::kSprungMass, "sprung_mass_kg", "M1, the body's share of the mass [kg]"},
      {QuarterCarParam::kUnsprungMass, "unsprung_mass_kg", "M2, wheel, hub and axle share [kg]"},
      {QuarterCarParam::kSuspensionStiffness, "suspension_stiffness_N_per_m", "k1 [N/m]"},
      {QuarterCarParam::kSuspensionDamping, "suspension_damping_Ns_per_m", "b1 [N s/m]"},
      {QuarterCarParam::kTyreStiffness, "tyre_stiffness_N_per_m", "k2 [N/m]"},
      {QuarterCarParam::kTyreDamping, "tyre_damping_Ns_per_m", "b2 [N s/m]"},
      {QuarterCarParam::kGravity, "gravity_m_per_s2", "g, for the static tyre load (M1 + M2) g [m/s^2]"},
  };
  return t;
}
template <>
const char* VocabularyKind<QuarterCarParam>() {
  return "quarter-car parameter";
}

template <>
const std::vector<VocabularyEntry<VariantAggregate>>& VocabularyTable<VariantAggregate>() {
  static const std::vector<VocabularyEntry<VariantAggregate>> t = {
      {VariantAggregate::kNominal, "nominal", "requirements on the nominal plant only"},
      {VariantAggregate::kWorst, "worst",
       "objective: the largest over the nominal plant and its variants; constraints on every one"},
      {VariantAggregate::kMean, "mean",
       "objective: the mean over the nominal plant and its variants; constraints on every one"},
  };
  return t;
}
template <>
const char* VocabularyKind<VariantAggregate>() {
  return "variant aggregate";
}

template <>
const std::vector<VocabularyEntry<Distribution>>& VocabularyTable<Distribution>() {
  static const std::vector<VocabularyEntry<Distribution>> t = {
      {Distribution::kUniform, "uniform", "uniform on [min, max]"},
      {Distribution::kNormal, "normal", "normal (mean, std), truncated to [min, max] when either is given"},
  };
  return t;
}
template <>
const char* VocabularyKind<Distribution>() {
  return "distribution";
}

template <>
const std::vector<VocabularyEntry<InputType>>& VocabularyTable<InputType>() {
  static const std::vector<VocabularyEntry<InputType>> t = {
      {InputType::kStep, "step", "a step of amplitude at start_s"},
      {InputType::kRampStep, "ramp_step", "a linear rise to amplitude over rise_time_s from start_s"},
      {InputType::kBump, "bump", "a half-sine bump of amplitude and duration_s from start_s"},
      {InputType::kPulses, "pulses", "rectangular pulses (events: start_s, duration_s, amplitude)"},
      {InputType::kBumps, "bumps", "half-sine bumps (events: start_s, duration_s, amplitude)"},
      {InputType::kSine, "sine", "amplitude sin(2 pi frequency_Hz t + phase_rad) from start_s, for duration_s"},
      {InputType::kIso8608, "iso8608", "a random road of ISO 8608 class A..H at a speed (seeded)"},
      {InputType::kCsv, "csv", "a measured profile: (time, value) columns of a CSV file, linear between rows"},
  };
  return t;
}
template <>
const char* VocabularyKind<InputType>() {
  return "input type";
}

template <>
const std::vector<VocabularyEntry<Metric>>& VocabularyTable<Metric>() {
  static const std::vector<VocabularyEntry<Metric>> t = {
      {Metric::kSettlingTime, "settling_time_s", "per output: last entry into the band of 2 % of the peak deviation [s]"},
      {Metric::kSettlingTimeStepRelative, "settling_time_step_relative_s",
       "per output: last entry into the band of 2 % of |y_final - y_initial| (MATLAB stepinfo) [s]"},
      {Metric::kSettlingTimeAbsolute, "settling_time_absolute_s", "per output: last entry into the absolute band [s]"},
      {Metric::kOvershootPercent, "overshoot_percent", "per output: (max - y_final) / |y_final - y_initial| x 100 (undefined for y_final = 0)"},
      {Metric::kReboundPercent, "rebound_percent", "per output: largest excursion opposite to the first peak, in % of it"},
      {Metric::kUndershootPercent, "undershoot_percent",
       "per output: largest excursion against the step, in % of |y_final - y_init| (MATLAB stepinfo Undershoot)"},
      {Metric::kRiseTime, "rise_time_s",
       "per output: time from 10 % to 90 % of the way from y_init to y_final (stepinfo RiseTime; rise_time_limits) [s]"},
      {Metric::kSettlingMin, "settling_min", "per output: min of y once it has risen to 90 % (stepinfo SettlingMin)"},
      {Metric::kSettlingMax, "settling_max", "per output: max of y once it has risen to 90 % (stepinfo SettlingMax)"},
      {Metric::kPeak, "peak", "per output: max |y|"},
      {Metric::kPeakOverInput, "peak_over_input", "per output: max |y| / max |input|"},
      {Metric::kRms, "rms", "per output: root mean square over the horizon"},
      {Metric::kPeakControl, "peak_control_N", "per scenario: max |u| over the actuators [N]"},
      {Metric::kRmsControl, "rms_control_N", "per scenario: rms of u, largest actuator [N]"},
      {Metric::kRmsBodyAcceleration, "rms_body_acceleration", "per scenario: rms of the body acceleration [m/s^2]"},
      {Metric::kComfortAw, "comfort_aw", "per scenario: ISO 2631-1 Wk-weighted rms acceleration a_w [m/s^2]"},
      {Metric::kComfortVdv, "comfort_vdv", "per scenario: ISO 2631-1 vibration dose value [m/s^1.75]"},
      {Metric::kComfortMtvv, "comfort_mtvv", "per scenario: ISO 2631-1 maximum transient vibration value [m/s^2]"},
      {Metric::kMaxSuspensionTravel, "max_suspension_travel_m", "per scenario: max |suspension deflection| [m]"},
      {Metric::kMaxTyreLoadRatio, "max_tyre_load_ratio", "per scenario: max |dynamic tyre force| / static load"},
      {Metric::kMinTyreLoad, "min_tyre_load_N",
       "per scenario: static load + min dynamic tyre force (< 0: a linear tyre pulls, the wheel would lift off; 0 with tyre_lift_off once it does) [N]"},
      {Metric::kAirborneTime, "airborne_time_s",
       "per scenario: time the tyre load of a tyre that could pull (static + dynamic, linear between samples) is negative: with tyre_lift_off the time the wheel is off the ground [s]"},
      {Metric::kTimeOnStop, "time_on_stop_s",
       "per scenario: time the suspension deflection is beyond the bump stop's free travel (linear between samples; needs a bump_stop) [s]"},
      {Metric::kPeakForceRate, "peak_force_rate_N_per_s",
       "per scenario: max |dF/dt| of the actuator forces, the lag's rate after its limit (needs controller.actuator.max_rate_N_per_s) [N/s]"},
      {Metric::kTimeAtRateLimit, "time_at_rate_limit_s",
       "per scenario: the longest time an actuator's force rate is at its limit, between the located switches (needs controller.actuator.max_rate_N_per_s) [s]"},
      {Metric::kStationaryComfortAw, "stationary_comfort_aw",
       "per ISO 8608 scenario: a_w from the Lyapunov equation (no simulation) [m/s^2]"},
      {Metric::kSeatComfortAw, "seat_comfort_aw",
       "per scenario: ISO 2631-1 Wk-weighted rms acceleration a_w at the seat pan (needs plant.seat) [m/s^2]"},
      {Metric::kSeatComfortVdv, "seat_comfort_vdv",
       "per scenario: ISO 2631-1 vibration dose value at the seat pan (needs plant.seat) [m/s^1.75]"},
      {Metric::kStationarySeatComfortAw, "stationary_seat_comfort_aw",
       "per ISO 8608 scenario: a_w at the seat pan from the Lyapunov equation (no simulation; needs plant.seat) [m/s^2]"},
      {Metric::kSpectralAbscissa, "spectral_abscissa", "per design: largest real part of the closed-loop poles [1/s]"},
      {Metric::kMinDecayRate, "min_decay_rate", "per design: smallest decay rate -Re(s) of the closed-loop poles [1/s]"},
      {Metric::kMinDampingRatio, "min_damping_ratio", "per design: smallest damping ratio -Re(s)/|s| of the closed-loop poles"},
      {Metric::kMaxNaturalFrequency, "max_natural_frequency_rad_s",
       "per design: largest natural frequency |s| of the closed-loop poles [rad/s]"},
  };
  return t;
}
template <>
const char* VocabularyKind<Metric>() {
  return "metric";
}

MetricTraits Traits(Metric m) {
  MetricTraits t;
  switch (m) {
    case Metric::kSettlingTime:
    case Metric::kSettlingTimeStepRelative:
    case Metric::kSettlingTimeAbsolute:
    case Metric::kOvershootPercent:
    case Metric::kReboundPercent:
    case Metric::kUndershootPercent:
    case Metric::kRiseTime:
    case Metric::kSettlingMin:
    case Metric::kSettlingMax:
    case Metric::kPeak:
    case Metric::kPeakOverInput: break;
    case Metric::kRms: t.reads_rms = true; break;
    case Metric::kPeakControl: t.scope = MetricScope::kScenario; t.reads_control = true; break;
    case Metric::kRmsControl: t.scope = MetricScope::kScenario; t.reads_control = true; t.reads_rms = true; break;
    case Metric::kRmsBodyAcceleration:
      t.scope = MetricScope::kScenario;
      t.role = MetricRole::kBodyAcceleration;
      t.reads_rms = true;
      break;
    case Metric::kComfortAw:
    case Metric::kComfortVdv:
    case Metric::kComfortMtvv:
      t.scope = MetricScope::kScenario;
      t.role = MetricRole::kBodyAcceleration;
      t.reads_comfort = true;
      break;
    case Metric::kMaxSuspensionTravel: t.scope = MetricScope::kScenario; t.role = MetricRole::kSuspensionDeflection; break;
    case Metric::kMaxTyreLoadRatio:
    case Metric::kMinTyreLoad:
    case Metric::kAirborneTime: t.scope = MetricScope::kScenario; t.role = MetricRole::kDynamicTyreForce; break;
    case Metric::kTimeOnStop: t.scope = MetricScope::kScenario; t.role = MetricRole::kBumpStop; break;
    case Metric::kPeakForceRate: t.scope = MetricScope::kScenario; t.role = MetricRole::kRateLimit; break;
    case Metric::kTimeAtRateLimit: t.scope = MetricScope::kScenario; t.role = MetricRole::kRateLimit; break;
    case Metric::kStationaryComfortAw:
      t.scope = MetricScope::kScenario;
      t.role = MetricRole::kBodyAcceleration;
      t.needs_simulation = false;
      t.needs_random_road = true;
      break;
    case Metric::kSeatComfortAw:
    case Metric::kSeatComfortVdv:
      t.scope = MetricScope::kScenario;
      t.role = MetricRole::kSeat;
      t.reads_seat_comfort = true;
      break;
    case Metric::kStationarySeatComfortAw:
      t.scope = MetricScope::kScenario;
      t.role = MetricRole::kSeat;
      t.needs_simulation = false;
      t.needs_random_road = true;
      break;
    case Metric::kSpectralAbscissa:
    case Metric::kMinDecayRate:
    case Metric::kMinDampingRatio:
    case Metric::kMaxNaturalFrequency: t.scope = MetricScope::kDesign; t.needs_simulation = false; break;
  }
  return t;
}

AlgorithmTraits Traits(Algorithm a) {
  AlgorithmTraits t;
  switch (a) {
    case Algorithm::kLnCobyla: t.native_constraints = true; t.local_subsidiary = true; break;
    case Algorithm::kLnBobyqa: t.local_subsidiary = true; break;
    case Algorithm::kLnSbplx: t.local_subsidiary = true; break;
    case Algorithm::kLnNelderMead: t.local_subsidiary = true; break;
    case Algorithm::kGnCrs2Lm: t.global = true; t.stochastic = true; break;
    case Algorithm::kGnIsres: t.global = true; t.stochastic = true; t.native_constraints = true; break;
    case Algorithm::kGnDirectL: t.global = true; break;
    case Algorithm::kGnEsch: t.global = true; t.stochastic = true; break;
    case Algorithm::kGMlslLds: t.global = true; break;  // Sobol points: deterministic
    case Algorithm::kGtNelderMead: break;
    case Algorithm::kIpopt: t.native_constraints = true; break;
  }
  return t;
}

std::vector<Algorithm> AllAlgorithms() {
  std::vector<Algorithm> out;
  for (const auto& e : VocabularyTable<Algorithm>()) out.push_back(e.value);
  return out;
}

}  // namespace gaintune
