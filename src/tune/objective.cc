#include "gaintune/tune/objective.h"

#include "gaintune/core/variants.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string_view>
#include <thread>

namespace gaintune::tune {
namespace {

// A metric of the closed-loop poles (design scope), or nullopt for the others. The pole region
// of MATLAB's TuningGoal.Poles: decay rate -Re(s), damping ratio -Re(s)/|s|, natural frequency
// |s|, over every pole (a discrete loop's through s = ln(z) / Ts, as PoleReport gives them).
std::optional<double> PoleMetric(Metric m, const sim::PoleReport& poles) {
  auto extreme = [](const std::vector<double>& v, bool largest) {
    double r = largest ? -INFINITY : INFINITY;
    for (double x : v) {
      if (std::isnan(x)) return static_cast<double>(NAN);
      r = largest ? std::max(r, x) : std::min(r, x);
    }
    return v.empty() ? static_cast<double>(NAN) : r;
  };
  switch (m) {
    case Metric::kSpectralAbscissa: return poles.spectral_abscissa;
    case Metric::kMinDecayRate: return -poles.spectral_abscissa;
    case Metric::kMinDampingRatio: return extreme(poles.damping_ratios, false);
    case Metric::kMaxNaturalFrequency: return extreme(poles.natural_frequencies_rad_s, true);
    default: return std::nullopt;
  }
}

// Penalty for a metric a stable, simulated candidate does not have (NaN), in violation units.
constexpr double kUndefinedViolation = 1e3;

double SettlingOrPenalty(const metrics::Settling& s, double final_deviation, double horizon_s, bool graded) {
  if (s.status == metrics::SettlingStatus::kSettled) return s.time_s;
  if (graded && s.status == metrics::SettlingStatus::kNotSettled && s.band > 0 && std::isfinite(final_deviation))
    return horizon_s * (1 + std::log(std::max(final_deviation / s.band, 1.0)));
  return NAN;
}

// Adds the engines of "a+b" not yet in *into ("exact+cvode"), token by token (no allocation
// unless an engine is added: it runs for every simulation of every candidate).
void AddEngines(std::string_view engines, std::string* into) {
  auto has = [into](std::string_view e) {
    std::string_view rest(*into);
    while (!rest.empty()) {
      const size_t plus = rest.find('+');
      if (rest.substr(0, plus) == e) return true;
      if (plus == std::string_view::npos) break;
      rest.remove_prefix(plus + 1);
    }
    return false;
  };
  while (!engines.empty()) {
    const size_t plus = engines.find('+');
    const std::string_view e = engines.substr(0, plus);
    if (!e.empty() && !has(e)) {
      if (!into->empty()) *into += '+';
      into->append(e.data(), e.size());
    }
    if (plus == std::string_view::npos) break;
    engines.remove_prefix(plus + 1);
  }
}

}  // namespace

double CandidateValue::max_violation() const {
  double m = -INFINITY;
  for (double v : violations) m = std::max(m, v);
  return violations.empty() ? 0 : m;
}

double PenalisedMetric(Metric metric, const metrics::OutputMetrics& m, double horizon_s, bool graded) {
  switch (metric) {
    case Metric::kSettlingTime: return SettlingOrPenalty(m.settling_peak_relative, m.final_deviation, horizon_s, graded);
    case Metric::kSettlingTimeStepRelative:
      return SettlingOrPenalty(m.settling_step_relative, m.final_deviation, horizon_s, graded);
    case Metric::kSettlingTimeAbsolute: return SettlingOrPenalty(m.settling_absolute, m.final_deviation, horizon_s, graded);
    case Metric::kOvershootPercent: return m.overshoot_percent ? *m.overshoot_percent : NAN;
    case Metric::kReboundPercent: return m.final_value ? m.rebound_percent : NAN;
    case Metric::kUndershootPercent: return m.undershoot_percent ? *m.undershoot_percent : NAN;
    // Never risen that far within the horizon: the horizon, as an unsettled response is charged.
    case Metric::kRiseTime: return m.rise_time_s ? *m.rise_time_s : (m.final_value ? horizon_s : NAN);
    case Metric::kSettlingMin: return m.settling_min ? *m.settling_min : NAN;
    case Metric::kSettlingMax: return m.settling_max ? *m.settling_max : NAN;
    case Metric::kPeak: return m.peak;
    case Metric::kPeakOverInput: return m.peak_over_input ? *m.peak_over_input : NAN;
    case Metric::kRms: return m.rms;
    default: return NAN;  // not a per-output metric
  }
}

Objective::~Objective() = default;

Objective::Objective(const Problem& problem) : problem_(problem), evaluator_(problem) {
  const auto& rq = problem_.requirements;
  if (rq.objective.empty()) throw std::invalid_argument("Objective: the problem's requirements have no objective terms");
  if (rq.over_variants != VariantAggregate::kNominal) {
    for (const auto& [name, params] : VariantSet(problem_)) {
      variant_names_.push_back(name);
      variant_problems_.push_back(std::make_unique<Problem>(ProblemWithParams(problem_, params)));
      variant_objectives_.push_back(std::make_unique<Objective>(*variant_problems_.back()));
    }
    if (variant_names_.empty())
      throw std::invalid_argument("Objective: requirements over variants need a quarter_car plant");
    bounds_ = variant_objectives_.front()->bounds();
    return;
  }
  for (const auto& sc : problem_.scenarios) options_.push_back(OptionsFor(sc));
  std::vector<bool> need(problem_.scenarios.size(), false);
  auto mark = [&](const MetricRef& r) {
    if (r.scenario.empty() || !Traits(r.metric).needs_simulation) return;
    for (size_t i = 0; i < problem_.scenarios.size(); ++i)
      if (problem_.scenarios[i].name == r.scenario) need[i] = true;
  };
  for (const auto& t : rq.objective) mark(t.ref);
  for (const auto& c : rq.constraints) mark(c.ref);
  for (size_t i = 0; i < need.size(); ++i)
    if (need[i]) needed_.push_back(static_cast<int>(i));
  results_.resize(problem_.scenarios.size());
  simulated_.assign(problem_.scenarios.size(), false);
  // Resolve the bounds: absolute, or a fraction of a reference design's own value.
  for (const auto& c : rq.constraints) {
    double bound = c.bound;
    if (!c.relative_to.empty()) {
      const DesignSpec* ref = problem_.FindDesign(c.relative_to);
      CandidateValue scratch;
      const sim::PoleReport poles = sim::ClosedLoopPoles(problem_.plant, problem_.controller, ref->K);
      std::fill(simulated_.begin(), simulated_.end(), false);
      const double v = Metric(c.ref, ref->K, poles, &scratch);
      if (!std::isfinite(v))
        throw std::invalid_argument("constraint " + c.ref.Label() + " relative to " + c.relative_to +
                                    ": the reference design has no value for it");
      bound = c.bound * v;
    }
    bounds_.push_back(bound);
  }
  std::fill(simulated_.begin(), simulated_.end(), false);
}

std::vector<std::string> Objective::ConstraintLabels() const {
  std::vector<std::string> out;
  for (const auto& c : problem_.requirements.constraints) out.push_back(c.ref.Label());
  return out;
}

std::vector<std::string> Objective::TermLabels() const {
  std::vector<std::string> out;
  for (const auto& t : problem_.requirements.objective) out.push_back(t.ref.Label());
  return out;
}

double Objective::Metric(const MetricRef& ref, const Eigen::MatrixXd& K, const sim::PoleReport& poles,
                         CandidateValue* v) {
  if (const auto p = PoleMetric(ref.metric, poles)) return *p;
  int si = -1;
  for (size_t i = 0; i < problem_.scenarios.size(); ++i)
    if (problem_.scenarios[i].name == ref.scenario) si = static_cast<int>(i);
  const Scenario& sc = problem_.scenarios[si];
  if (ref.metric == Metric::kStationaryComfortAw || ref.metric == Metric::kStationarySeatComfortAw) {
    if (!poles.stable) return NAN;
    try {
      const auto st = evaluator_.Stationary(K, sc);
      const auto& aw = ref.metric == Metric::kStationaryComfortAw ? st.weighted_rms : st.seat_weighted_rms;
      return aw ? *aw : NAN;
    } catch (const std::exception&) {
      return NAN;
    }
  }
  ScenarioResult& r = results_[si];
  if (!simulated_[si]) {
    // A loop whose poles were checked needs no second eigen-solve for its steady state.
    options_[si].known_stable = poles.stable;
    evaluator_.EvaluateScenario(K, sc, options_[si], &r);
    simulated_[si] = true;
    ++simulations_;
    ++v->simulations;
    AddEngines(r.status.engine, &v->engines);
    if (!r.status.ok) {
      v->simulation_failed = true;
      v->failure = sc.name + ": " + r.status.message;
    }
  }
  if (!r.status.ok) return NAN;
  if (!ref.output.empty()) {
    const int io = problem_.plant.OutputIndex(ref.output);
    return PenalisedMetric(ref.metric, r.outputs[io], sc.simulation.horizon_s, !problem_.requirements.fixed_penalty);
  }
  switch (ref.metric) {
    case Metric::kPeakControl: return r.peak_control_N.maxCoeff();
    case Metric::kRmsControl: return r.rms_control_N.maxCoeff();
    case Metric::kRmsBodyAcceleration: return r.rms_body_acceleration.value_or(NAN);
    case Metric::kComfortAw: return r.comfort ? r.comfort->aw_rms : NAN;
    case Metric::kComfortVdv: return r.comfort ? r.comfort->vdv : NAN;
    case Metric::kComfortMtvv: return r.comfort ? r.comfort->mtvv : NAN;
    case Metric::kSeatComfortAw: return r.seat_comfort ? r.seat_comfort->aw_rms : NAN;
    case Metric::kSeatComfortVdv: return r.seat_comfort ? r.seat_comfort->vdv : NAN;
    case Metric::kMaxSuspensionTravel: return r.max_suspension_travel_m.value_or(NAN);
    case Metric::kMaxTyreLoadRatio: return r.max_tyre_load_ratio.value_or(NAN);
    case Metric::kMinTyreLoad: return r.min_tyre_load_N.value_or(NAN);
    case Metric::kAirborneTime: return r.airborne_time_s.value_or(NAN);
    case Metric::kTimeOnStop: return r.time_on_stop_s.value_or(NAN);
    case Metric::kPeakForceRate: return r.peak_force_rate_N_per_s.value_or(NAN);
    case Metric::kTimeAtRateLimit: return r.time_at_rate_limit_s.value_or(NAN);
    default: return NAN;
  }
}

EvaluationOptions Objective::OptionsFor(const Scenario& sc) const {
  EvaluationOptions o;
  o.keep_trajectories = false;
  o.cross_check = false;
  o.stationary = false;
  o.comfort = false;
  o.seat_comfort = false;
  // Only what the requirements read from this scenario is simulated (the selective path): the
  // outputs they name, the actuator force, the Wk-weighted acceleration for comfort.
  o.selective = true;
  o.control = false;
  o.rms = false;
  const auto& roles = problem_.roles;
  auto need_output = [&](int i) {
    if (i < 0) return false;
    if (std::find(o.outputs.begin(), o.outputs.end(), i) == o.outputs.end()) o.outputs.push_back(i);
    return true;
  };
  auto mark = [&](const MetricRef& r) {
    // Metrics that need no simulation of the scenario (Lyapunov comfort, poles).
    const MetricTraits t = Traits(r.metric);
    if (r.scenario != sc.name || !t.needs_simulation) return;
    if (t.reads_rms) o.rms = true;
    if (t.reads_control) o.control = true;
    if (t.reads_comfort) o.comfort = true;
    if (t.reads_seat_comfort) o.seat_comfort = true;
    if (!r.output.empty()) {
      if (!need_output(problem_.plant.OutputIndex(r.output))) o.selective = false;
      return;
    }
    switch (t.role) {
      case MetricRole::kNone:
      case MetricRole::kSeat: break;  // its Wk-weighted row is selected by seat_comfort
      case MetricRole::kRateLimit:
        // The time at the limit comes with every run; the peak rate reads the rate elements'
        // rows, which a selection of plant outputs does not hold.
        if (r.metric == Metric::kPeakForceRate) o.selective = false;
        break;
      case MetricRole::kBodyAcceleration:
        if (!t.reads_comfort && !need_output(roles.body_acceleration)) o.selective = false;
        break;
      case MetricRole::kSuspensionDeflection:
      case MetricRole::kBumpStop:  // read off the bump stop's row, selected with the deflection
        if (!need_output(roles.suspension_deflection)) o.selective = false;
        if (roles.rear_suspension_deflection >= 0) need_output(roles.rear_suspension_deflection);
        break;
      case MetricRole::kDynamicTyreForce:
        if (!need_output(roles.dynamic_tyre_force)) o.selective = false;
        if (roles.rear_dynamic_tyre_force >= 0) need_output(roles.rear_dynamic_tyre_force);
        break;
    }
  };
  for (const auto& c : problem_.requirements.constraints) mark(c.ref);
  for (const auto& t : problem_.requirements.objective) mark(t.ref);
  if (!o.selective) {
    o.outputs.clear();
    o.control = true;
    o.rms = true;
  }
  return o;
}

void Objective::SimulateInParallel(const Eigen::MatrixXd& K, CandidateValue* v) {
  if (parallel_evaluators_.empty())
    for (size_t i = 0; i < problem_.scenarios.size(); ++i)
      parallel_evaluators_.push_back(std::make_unique<Evaluator>(problem_));
  std::vector<std::thread> threads;
  for (int si : needed_) options_[si].known_stable = true;  // Evaluate calls this for stable loops only
  for (int si : needed_)
    threads.emplace_back([this, &K, si]() {
      parallel_evaluators_[si]->EvaluateScenario(K, problem_.scenarios[si], options_[si],
                                                 &results_[si]);
    });
  for (auto& t : threads) t.join();
  // Book-keeping in scenario order, as the serial path does it.
  for (int si : needed_) {
    const ScenarioResult& r = results_[si];
    simulated_[si] = true;
    ++simulations_;
    ++v->simulations;
    AddEngines(r.status.engine, &v->engines);
    if (!r.status.ok && !v->simulation_failed) {
      v->simulation_failed = true;
      v->failure = problem_.scenarios[si].name + ": " + r.status.message;
    }
  }
}

// Relative to the bound's size so that one tolerance fits every unit; > 0 is violated.
double Objective::Violation(size_t j, double value) const {
  const double scale = std::max(std::abs(bounds_[j]), 1e-3);
  return (problem_.requirements.constraints[j].at_least ? bounds_[j] - value : value - bounds_[j]) / scale;
}

CandidateValue Objective::EvaluateOverVariants(const Eigen::MatrixXd& K) {
  CandidateValue v;
  const bool worst = problem_.requirements.over_variants == VariantAggregate::kWorst;
  const size_t nv = variant_objectives_.size();
  v.variants.reserve(nv);
  for (auto& o : variant_objectives_) v.variants.push_back(o->Evaluate(K));
  const CandidateValue& first = v.variants.front();
  const size_t nt = first.term_values.size(), nc = first.violations.size();
  v.stable = v.feasible = true;
  v.spectral_abscissa = -INFINITY;
  v.objective = worst ? -INFINITY : 0.0;
  v.term_values.assign(nt, 0.0);
  v.constraint_values.assign(nc, NAN);
  v.constraint_bounds.assign(nc, NAN);
  v.violations.assign(nc, -INFINITY);
  int worst_objective = 0, worst_violation = -1;
  double largest_violation = kConstraintTolerance;
  for (size_t i = 0; i < nv; ++i) {
    const CandidateValue& c = v.variants[i];
    v.stable = v.stable && c.stable;
    v.feasible = v.feasible && c.feasible;
    v.spectral_abscissa = std::max(v.spectral_abscissa, c.spectral_abscissa);
    v.simulations += c.simulations;
    if (c.simulation_failed && !v.simulation_failed) {
      v.simulation_failed = true;
      v.failure = variant_names_[i] + ": " + c.failure;
    }
    AddEngines(c.engines, &v.engines);
    if (worst) {
      if (c.objective > v.objective) {
        v.objective = c.objective;
        worst_objective = static_cast<int>(i);
      }
    } else {
      v.objective += c.objective / static_cast<double>(nv);
      for (size_t t = 0; t < nt; ++t) v.term_values[t] += c.term_values[t] / static_cast<double>(nv);
    }
    for (size_t j = 0; j < nc; ++j) {
      if (c.violations[j] > v.violations[j]) {
        v.violations[j] = c.violations[j];
        v.constraint_values[j] = c.constraint_values[j];
        v.constraint_bounds[j] = c.constraint_bounds[j];
      }
      if (c.violations[j] > largest_violation) {
        largest_violation = c.violations[j];
        worst_violation = static_cast<int>(i);
      }
    }
  }
  if (worst) v.term_values = v.variants[worst_objective].term_values;
  v.binding_variant = worst_violation >= 0 ? worst_violation : (worst ? worst_objective : -1);
  return v;
}

CandidateValue Objective::Evaluate(const Eigen::MatrixXd& K) {
  ++evaluations_;
  if (!variant_objectives_.empty()) {
    CandidateValue v = EvaluateOverVariants(K);
    simulations_ += v.simulations;
    return v;
  }
  CandidateValue v;
  const auto& rq = problem_.requirements;
  std::fill(simulated_.begin(), simulated_.end(), false);
  const sim::PoleReport poles = sim::ClosedLoopPoles(problem_.plant, problem_.controller, K);
  v.spectral_abscissa = poles.spectral_abscissa;
  v.stable = poles.stable;
  v.constraint_bounds = bounds_;
  const size_t nc = rq.constraints.size();
  if (!v.stable) {
    // Rejected before any simulation: the penalty grows with the distance into instability.
    const double excess = problem_.plant.is_discrete() ? std::log(poles.spectral_radius) : poles.spectral_abscissa;
    v.objective = rq.fixed_penalty ? *rq.fixed_penalty : kUnstablePenalty * (1 + std::min(std::max(excess, 0.0), 1e6));
    v.term_values.assign(rq.objective.size(), NAN);
    v.constraint_values.assign(nc, NAN);
    v.violations.assign(nc, kUndefinedViolation * (1 + std::min(std::max(excess, 0.0), 1e6)));
    for (size_t j = 0; j < nc; ++j)
      if (const auto p = PoleMetric(rq.constraints[j].ref.metric, poles)) {
        v.constraint_values[j] = *p;
        v.violations[j] = Violation(j, *p);
      }
    return v;
  }
  if (problem_.parallel_scenarios && needed_.size() > 1) SimulateInParallel(K, &v);
  double f = rq.minmax ? -INFINITY : 0;
  bool undefined = false;
  for (const auto& t : rq.objective) {
    const double m = Metric(t.ref, K, poles, &v);
    v.term_values.push_back(m);
    if (!std::isfinite(m)) {
      undefined = true;
      continue;
    }
    f = rq.minmax ? std::max(f, t.weight * m) : f + t.weight * m;
  }
  if (undefined || v.simulation_failed)
    v.objective = rq.fixed_penalty ? *rq.fixed_penalty : kUnstablePenalty / 10 + (std::isfinite(f) ? f : 0);
  else
    v.objective = f;
  v.feasible = !undefined && !v.simulation_failed;
  for (size_t j = 0; j < nc; ++j) {
    const double m = Metric(rq.constraints[j].ref, K, poles, &v);
    v.constraint_values.push_back(m);
    const double viol = std::isfinite(m) ? Violation(j, m) : kUndefinedViolation;
    v.violations.push_back(viol);
    if (viol > kConstraintTolerance) v.feasible = false;
  }
  if (v.simulation_failed) v.feasible = false;
  return v;
}

}  // namespace gaintune::tune
