#include "gaintune/core/evaluation.h"

#include "gaintune/core/dense.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "gaintune/metrics/stationary.h"
#include "gaintune/road/iso8608.h"
#include "core/kernels.h"

namespace gaintune {
namespace {

// |y_ss| below this fraction of the sum of magnitudes it is made of is cancellation noise.
constexpr double kSteadyStateZeroTolerance = 1e-9;

// Steady state of the loop's rows for a constant input s_final (continuous: Acl xi = -b s;
// discrete: (I - Acl) xi = b s). Empty when the loop is not asymptotically stable or the limit
// would be exceeded in steady state.
std::optional<Eigen::VectorXd> SteadyRows(const sim::LoopModel& L, double s_final, bool known_stable) {
  Eigen::MatrixXd Acl, Ccl;
  Eigen::VectorXd bcl, dcl;
  L.Linear(&Acl, &bcl, &Ccl, &dcl);
  if (!known_stable) {
    const Eigen::VectorXcd eigenvalues = Eigenvalues(Acl);
    for (Eigen::Index i = 0; i < Acl.rows(); ++i) {
      const std::complex<double> z = eigenvalues(i);
      if (!sim::StablePole(z, L.discrete)) return std::nullopt;
    }
  }
  Eigen::MatrixXd M = L.discrete ? Eigen::MatrixXd(Eigen::MatrixXd::Identity(Acl.rows(), Acl.cols()) - Acl)
                                 : Eigen::MatrixXd(-Acl);
  // A loop with two inputs (a half car's two roads in one run): both end at s_final.
  const bool two = L.two_inputs();
  if (two) {
    bcl += L.b0_2 + L.Bu * L.du_2;
    dcl += L.d0_2 + L.Du * L.du_2;
  }
  const Eigen::VectorXd xi = M.partialPivLu().solve(bcl * s_final);
  if (L.nonlinear()) {
    Eigen::VectorXd u = L.Cu * xi + L.du * s_final;
    if (two) u += L.du_2 * s_final;
    if (L.saturates() && (u.cwiseAbs().array() > L.umax.array()).any()) return std::nullopt;
    // A force element beyond its bound in steady state (a wheel that stays off the ground, a
    // suspension resting on its stop): not the linear loop's steady state.
    for (const sim::LoopElement& e : L.elements) {
      const double v = e.c.dot(xi) + e.eu.dot(u) + (e.d + e.d_2) * s_final;
      if (v > e.hi || v < e.lo) return std::nullopt;
    }
  }
  Eigen::VectorXd y = Ccl * xi + dcl * s_final;
  // A steady state that cancels to rounding is zero (a suspension deflection after a road step):
  // otherwise a 1e-18 residue would make overshoot and step-relative settling "defined".
  for (Eigen::Index i = 0; i < y.size(); ++i) {
    const double scale = Ccl.row(i).cwiseAbs().sum() * xi.cwiseAbs().maxCoeff() + std::abs(dcl(i) * s_final);
    if (std::abs(y(i)) <= kSteadyStateZeroTolerance * scale) y(i) = 0;
  }
  return y;
}

// The loop without its actuator limit and force elements (their rows of Y kept: the linear v):
// the linear model the loop is while every bound holds.
sim::LoopModel WithoutBounds(const sim::LoopModel& L) {
  sim::LoopModel lin = L;
  lin.umax.resize(0);
  lin.elements.clear();
  lin.Bw.resize(0, 0);
  lin.Dw.resize(0, 0);
  return lin;
}

// What a linear run of the loop (U unclamped, every element row its linear v) reaches of the
// actuator limit and the elements' bounds, as sim::Simulator checks a one-road run: "" when it
// stays within every bound.
std::string BoundReached(const sim::LoopModel& L, const sim::Trajectory& tr) {
  if (L.saturates()) {
    if (tr.U.rows() != L.num_inputs()) return "the actuator limit (no forces sampled)";
    for (int i = 0; i < L.num_inputs(); ++i)
      if (tr.U.row(i).cwiseAbs().maxCoeff() > L.umax(i)) return "the actuator limit";
  }
  for (const sim::LoopElement& e : L.elements) {
    const int row = tr.RowIndex(e.row);
    if (row < 0 || tr.Y.row(row).maxCoeff() > e.hi || tr.Y.row(row).minCoeff() < e.lo)
      return "the bound of force element " + e.name;
  }
  return "";
}

// Appends the Wk filter to the body acceleration and, with a seat, to the seat-pan acceleration.
void AppendComfortRows(const Problem& problem, const metrics::LinearFilter& wk, bool body, bool at_seat,
                       sim::LoopModel* L) {
  const int acc = problem.roles.body_acceleration;
  if (body) L->weighted_acceleration_row = sim::AppendOutputFilter(L, acc, wk.A, wk.B, wk.C, "weighted_acceleration");
  if (at_seat && L->seat_acceleration_row >= 0)
    L->seat_weighted_acceleration_row =
        sim::AppendOutputFilter(L, L->seat_acceleration_row, wk.A, wk.B, wk.C, "seat_weighted_acceleration");
}
}  // namespace

Evaluator::Evaluator(const Problem& problem) : problem_(problem), wk_(metrics::WkFilter()) {}

void Evaluator::EvaluateScenario(const Eigen::MatrixXd& K, const Scenario& sc,
                                 const EvaluationOptions& options, ScenarioResult* out) {
  const auto& P = problem_.plant;
  const auto& roles = problem_.roles;
  out->name = sc.name;
  out->cross_check_max_rel_diff.reset();
  out->cross_check_engine.clear();
  out->cross_check_worst_metric.clear();
  out->cross_check_rtol = 0;
  out->cross_check_note.clear();
  sim::LoopModel L = sim::BuildLoop(P, problem_.controller, K, sc.channel);
  const bool comfort = options.comfort && roles.body_acceleration >= 0 && !P.is_discrete();
  const bool seat = options.seat_comfort && L.seat_acceleration_row >= 0;
  AppendComfortRows(problem_, wk_, comfort, seat, &L);
  // A delayed second channel (a half car's rear road): the same loop driven on that channel. A
  // linear loop's response to it is added to the first channel's (each on the exact engine). A
  // nonlinear loop (actuator limit, rate limit, lift-off, bump stops) first tries the same sum
  // of its linear responses (as the one-road Simulator tries the exact engine): while no limit
  // and no element bound is reached, that is the answer; otherwise CVODE runs both roads in one
  // run, the delayed road the loop's second input. A hydraulic loop goes to CVODE at once.
  std::optional<sim::LoopModel> L2, first_try, first_try2;
  const road::Signal* second = nullptr;
  if (sc.delayed) {
    L2 = sim::BuildLoop(P, problem_.controller, K, sc.delayed->channel);
    AppendComfortRows(problem_, wk_, comfort, seat, &*L2);
    if (L.nonlinear()) {
      if (sc.simulation.engine != sim::Engine::kCvode && !L.has_hydraulics()) {
        first_try = WithoutBounds(L);
        first_try2 = WithoutBounds(*L2);
      }
      sim::AddSecondInput(&L, *L2);
      L2.reset();
      second = &sc.delayed->input;
    }
  }
  out->weighted_acceleration_row = L.weighted_acceleration_row;
  out->seat_acceleration_row = L.seat_acceleration_row;
  out->seat_weighted_acceleration_row = L.seat_weighted_acceleration_row;
  if (options.selective) {
    selection_.rows = options.outputs;  // kept between calls: no allocation per candidate
    if (comfort) selection_.rows.push_back(L.weighted_acceleration_row);
    if (seat) selection_.rows.push_back(L.seat_weighted_acceleration_row);
    selection_.control = options.control;
  }
  const sim::OutputSelection* sel = options.selective ? &selection_ : nullptr;
  bool answered = false;
  if (first_try) {
    // The element rows (their linear v) and the forces are what the bounds are checked on.
    sim::OutputSelection with_bounds;
    if (sel) {
      with_bounds = *sel;
      for (const sim::LoopElement& e : L.elements)
        if (std::find(with_bounds.rows.begin(), with_bounds.rows.end(), e.row) == with_bounds.rows.end())
          with_bounds.rows.push_back(e.row);
      with_bounds.control = true;
    }
    const sim::OutputSelection* try_sel = sel ? &with_bounds : nullptr;
    sim::SimulationOptions exact = sc.simulation;
    exact.engine = sim::Engine::kExact;
    out->status = simulator_.Simulate(*first_try, sc.input, exact, &out->trajectory, try_sel);
    AddDelayedResponse(&delayed_simulator_, *first_try2, sc, exact, try_sel, &out->status, &out->trajectory);
    if (out->status.ok) {
      const std::string reached = BoundReached(L, out->trajectory);
      if (reached.empty()) {
        out->status.element_clipped_time_s.assign(L.elements.size(), 0.0);
        answered = true;
      } else if (sc.simulation.engine == sim::Engine::kExact) {
        out->status.ok = false;
        out->status.message = reached + " is reached on the two roads: the loop is nonlinear and needs engine cvode";
        answered = true;
      }
    }
  }
  if (!answered) {
    out->status = simulator_.Simulate(L, sc.input, sc.simulation, &out->trajectory, sel, second);
    if (L2) AddDelayedResponse(&delayed_simulator_, *L2, sc, sc.simulation, sel, &out->status, &out->trajectory);
  }
  const bool rms = options.rms || !options.selective;
  const sim::LoopModel* delayed = L2 ? &*L2 : nullptr;
  ComputeScenarioMetrics(L, delayed, sc, out, options.known_stable, rms);

  if (options.cross_check && out->status.ok && !P.is_discrete()) {
    // Only a loop that stayed linear has an exact twin; a saturated one is CVODE only.
    const bool linear = !L.nonlinear() || out->status.engine == "exact";
    if (linear) {
      sim::SimulationOptions other = sc.simulation;
      other.engine = out->status.engine == "exact" ? sim::Engine::kCvode : sim::Engine::kExact;
      if (other.engine == sim::Engine::kCvode) {
        if (sc.input_type == InputType::kIso8608 || sc.input_type == InputType::kCsv)
          other.rtol = std::max(other.rtol, options.cross_check_rtol);
        out->cross_check_rtol = other.rtol;
      }
      ScenarioResult twin;
      // A CVODE twin that cannot finish within its step bound is refused before it starts.
      const double estimate = other.engine == sim::Engine::kCvode ? sim::CvodeStepEstimate(L, sc.input, other) : 0.0;
      const long bound = sim::CvodeStepBound(sc.input, other, second);
      if (estimate > static_cast<double>(bound)) {
        std::ostringstream os;
        os << "skipped: CVODE would need at least " << std::setprecision(3) << estimate
           << " steps (sim::CvodeStepEstimate: the loop's fastest oscillation or sinusoidal input over the horizon), beyond its bound of "
           << bound << " (SimulationOptions::max_total_steps + max_steps_per_breakpoint x breakpoints)";
        out->cross_check_engine = "cvode";
        out->cross_check_note = os.str();
        return;
      }
      twin.status = checker_.Simulate(L, sc.input, other, &twin.trajectory, sel, second);
      if (L2) AddDelayedResponse(&delayed_checker_, *L2, sc, other, sel, &twin.status, &twin.trajectory);
      out->cross_check_engine = twin.status.engine;
      if (!twin.status.ok)
        out->cross_check_note = (twin.status.work_bound_reached ? "skipped: " : "failed: ") + twin.status.message;
      if (twin.status.ok) {
        ComputeScenarioMetrics(L, delayed, sc, &twin, options.known_stable, rms);
        const auto a = FlattenMetrics(*out), b = FlattenMetrics(twin);
        double worst = 0;
        for (const auto& [name, va] : a)
          for (const auto& [nb, vb] : b)
            if (name == nb) {
              const double d = MetricRelativeDifference(name, va, vb);
              if (d > worst) { worst = d; out->cross_check_worst_metric = name; }
            }
        out->cross_check_max_rel_diff = worst;
      }
    }
  }
}

void Evaluator::AddDelayedResponse(sim::Simulator* engine, const sim::LoopModel& L2, const Scenario& sc,
                                   const sim::SimulationOptions& options, const sim::OutputSelection* selection,
                                   sim::SimulationStatus* status, sim::Trajectory* traj) {
  if (!status->ok) return;
  sim::Trajectory& d = delayed_trajectory_;
  const sim::SimulationStatus st = engine->Simulate(L2, sc.delayed->input, options, &d, selection);
  if (!st.ok) {
    *status = st;
    status->message = sc.delayed->channel_name + " (delayed " + std::to_string(sc.delayed->delay_s) + " s): " + st.message;
    return;
  }
  status->steps += st.steps;
  // The same loop on the same grid and selection: the same layout.
  traj->Y += d.Y;
  if (traj->U.size() == d.U.size()) traj->U += d.U;
  if (traj->xi.size() == d.xi.size()) traj->xi += d.xi;
}

namespace {

// A tyre's load W + F_dyn over a trajectory row: its minimum, min_k (y_k + W) = (min_k y_k) + W
// exactly (adding W is monotone in floating point), and, when asked, the time it is negative
// (NegativeTime, 0 when the minimum is not negative: the load row is formed only then).
struct TyreLoad {
  double min = NAN, negative_time = 0;
};
TyreLoad TyreLoadOf(const sim::Trajectory& tr, int row, double W, bool negative_time) {
  TyreLoad r;
  const Eigen::Index K = tr.Y.cols(), R = tr.Y.rows();
  if (K == 0) return r;
  r.min = kernels::StridedMin(tr.Y.data() + row, K, R) + W;
  if (negative_time && r.min < 0) r.negative_time = NegativeTime(tr.t, tr.Y.row(row).transpose().array() + W);
  return r;
}

}  // namespace

void Evaluator::ComputeScenarioMetrics(const sim::LoopModel& L, const sim::LoopModel* delayed, const Scenario& sc,
                                       ScenarioResult* out, bool known_stable, bool rms) const {
  const auto& P = problem_.plant;
  const auto& roles = problem_.roles;
  const sim::Trajectory& tr = out->trajectory;
  const int q = P.num_outputs();
  if (out->output_names != P.output_names) out->output_names = P.output_names;
  out->output_computed.assign(q, false);
  out->peak_control_N.resize(0);
  out->rms_control_N.resize(0);
  out->comfort.reset();
  out->seat_comfort.reset();
  out->rms_body_acceleration.reset();
  out->max_suspension_travel_m.reset();
  out->max_dynamic_tyre_force_N.reset();
  out->max_tyre_load_ratio.reset();
  out->min_tyre_load_N.reset();
  out->airborne_time_s.reset();
  out->time_on_stop_s.reset();
  out->peak_force_rate_N_per_s.reset();
  out->time_at_rate_limit_s.reset();
  out->actuator_limit_reached = out->status.saturation_switches > 0;
  if (!out->status.ok || tr.num_samples() == 0) {
    // No metrics from a run that did not finish (the samples before the failure are not the
    // response): NaN, not the zeros of a default OutputMetrics.
    metrics::OutputMetrics none;
    none.peak = none.peak_time_s = none.rebound_percent = none.rms = none.final_deviation = NAN;
    out->outputs.assign(q, none);
    return;
  }
  out->outputs.assign(q, metrics::OutputMetrics{});
  const auto final_input = sc.input.FinalValue();
  std::optional<Eigen::VectorXd> steady;
  if (final_input) steady = SteadyRows(L, *final_input, known_stable);
  if (steady && delayed) {
    // The delayed input ends at the same value: the steady states add.
    const auto second = SteadyRows(*delayed, *final_input, true);
    if (second) *steady += *second;
    else steady.reset();
  }
  metrics::StepMetricsOptions with_absolute = sc.step_metrics;
  with_absolute.rms = rms;
  with_absolute.sampled = L.discrete;  // MATLAB stepinfo on a discrete model: no interpolation
  metrics::StepMetricsOptions no_absolute = with_absolute;
  no_absolute.absolute_band = 0;
  Eigen::VectorXd row_buffer;
  for (int i = 0; i < q; ++i) {
    const int row = tr.RowIndex(i);
    if (row < 0) continue;
    out->output_computed[i] = true;
    std::optional<double> yf;
    if (steady) yf = (*steady)(i);
    if (static_cast<size_t>(i) < sc.y_final.size() && sc.y_final[i]) yf = sc.y_final[i];
    const double yi = static_cast<size_t>(i) < sc.y_init.size() && sc.y_init[i] ? *sc.y_init[i] : 0.0;
    with_absolute.y_init = no_absolute.y_init = yi;
    // The absolute band is a length (absolute_band_m): outputs in metres, or every output of a
    // plant that states no units.
    const std::string& unit = P.output_units[i];
    const bool metres = unit == "m" || unit.empty();
    // A trajectory of one row holds it contiguously; otherwise the row is copied into one buffer.
    const metrics::StepMetricsOptions& opt = metres ? with_absolute : no_absolute;
    if (tr.Y.rows() == 1) {
      out->outputs[i] = metrics::ComputeOutputMetrics(tr.t, Eigen::Map<const Eigen::VectorXd>(tr.Y.data(), tr.Y.cols()),
                                                      yf, sc.input_amplitude, opt);
    } else {
      row_buffer = tr.Y.row(row).transpose();
      out->outputs[i] = metrics::ComputeOutputMetrics(tr.t, row_buffer, yf, sc.input_amplitude, opt);
    }
  }
  const int m = tr.U.rows() == L.num_inputs() && tr.U.cols() == tr.num_samples() ? L.num_inputs() : 0;
  out->peak_control_N.resize(m);
  out->rms_control_N.resize(m);
  for (int i = 0; i < m; ++i) {
    out->peak_control_N(i) = tr.U.row(i).cwiseAbs().maxCoeff();
    out->rms_control_N(i) = rms ? metrics::Rms(tr.t, tr.U.row(i).transpose()) : NAN;
    if (L.saturates() && out->peak_control_N(i) >= L.umax(i) * (1 - 1e-12)) out->actuator_limit_reached = true;
  }
  auto computed = [&](int output) { return output >= 0 && out->output_computed[output]; };
  if (computed(roles.body_acceleration))
    out->rms_body_acceleration = out->outputs[roles.body_acceleration].rms;
  // ISO 2631-1 metrics of a Wk-weighted row of the loop (body, seat), when it was simulated.
  auto weighted_comfort = [&](int loop_row, std::optional<metrics::ComfortMetrics>* to) {
    const int row = loop_row >= 0 ? tr.RowIndex(loop_row) : -1;
    if (row < 0 || tr.num_samples() < 2) return;
    const Eigen::VectorXd aw = tr.Y.row(row).transpose();
    if (aw.allFinite()) *to = metrics::WeightedComfort(aw, tr.t(1) - tr.t(0));
  };
  weighted_comfort(L.weighted_acceleration_row, &out->comfort);
  weighted_comfort(L.seat_weighted_acceleration_row, &out->seat_comfort);
  for (size_t j = 0; j < L.elements.size(); ++j) {
    const sim::LoopElement& e = L.elements[j];
    if (e.kind != plant::ElementKind::kActuatorRate) continue;
    const double at_limit = out->status.element_clipped_time_s.at(j);
    out->time_at_rate_limit_s = std::max(out->time_at_rate_limit_s.value_or(0.0), at_limit);
    const int row = tr.RowIndex(e.row);
    if (row < 0) continue;
    const double peak = tr.Y.row(row).cwiseMax(e.lo).cwiseMin(e.hi).cwiseAbs().maxCoeff();
    out->peak_force_rate_N_per_s = std::max(out->peak_force_rate_N_per_s.value_or(0.0), peak);
  }
  // Two axles (a half car): each summary is the worse axle's.
  auto worst = [](std::optional<double>* to, double v, bool larger) {
    *to = to->has_value() ? (larger ? std::max(**to, v) : std::min(**to, v)) : v;
  };
  if (computed(roles.rear_suspension_deflection))
    worst(&out->max_suspension_travel_m, out->outputs[roles.rear_suspension_deflection].peak, true);
  if (computed(roles.rear_dynamic_tyre_force)) {
    const double peak = out->outputs[roles.rear_dynamic_tyre_force].peak;
    worst(&out->max_dynamic_tyre_force_N, peak, true);
    if (roles.rear_static_tyre_load_N > 0) {
      const double W = roles.rear_static_tyre_load_N;
      worst(&out->max_tyre_load_ratio, peak / W, true);
      const int contact = roles.rear_tyre_contact_element;
      const TyreLoad load = TyreLoadOf(tr, tr.RowIndex(roles.rear_dynamic_tyre_force), W, contact < 0);
      worst(&out->min_tyre_load_N, contact >= 0 ? std::max(0.0, load.min) : load.min, false);
      worst(&out->airborne_time_s, contact >= 0 ? out->status.element_clipped_time_s.at(contact) : load.negative_time,
            true);
    }
  }
  // Every engine that runs a loop with elements reports their time at a bound (the exact
  // engine only while none is reached: 0; CVODE between its located switches).
  if (computed(roles.rear_suspension_deflection) && roles.rear_bump_stop_element >= 0)
    worst(&out->time_on_stop_s, out->status.element_clipped_time_s.at(roles.rear_bump_stop_element), true);
  if (computed(roles.suspension_deflection)) {
    worst(&out->max_suspension_travel_m, out->outputs[roles.suspension_deflection].peak, true);
    if (roles.bump_stop_element >= 0)
      worst(&out->time_on_stop_s, out->status.element_clipped_time_s.at(roles.bump_stop_element), true);
  }
  if (computed(roles.dynamic_tyre_force)) {
    const double peak = out->outputs[roles.dynamic_tyre_force].peak;
    worst(&out->max_dynamic_tyre_force_N, peak, true);
    if (roles.static_tyre_load_N > 0) {
      worst(&out->max_tyre_load_ratio, peak / roles.static_tyre_load_N, true);
      const int contact = roles.tyre_contact_element;
      const TyreLoad load = TyreLoadOf(tr, tr.RowIndex(roles.dynamic_tyre_force), roles.static_tyre_load_N, contact < 0);
      // A tyre that lifts off carries no less than zero (the sum Fs + g(v) rounds to 1e-10 N).
      worst(&out->min_tyre_load_N, contact >= 0 ? std::max(0.0, load.min) : load.min, false);
      // With lift-off: the time between the located lift-off and touch-down; on the linear
      // tyre: the time its load (linear between samples) is negative.
      worst(&out->airborne_time_s, contact >= 0 ? out->status.element_clipped_time_s.at(contact) : load.negative_time,
            true);
    }
  }
}

double NegativeTime(const Eigen::VectorXd& t, const Eigen::VectorXd& v) {
  double total = 0;
  for (Eigen::Index k = 0; k + 1 < t.size(); ++k) {
    const double a = v(k), b = v(k + 1), h = t(k + 1) - t(k);
    if (a < 0 && b < 0) total += h;
    else if (a < 0 || b < 0) total += h * (a < 0 ? a : b) / (a < 0 ? a - b : b - a);  // the negative part
  }
  return total;
}

DesignResult Evaluator::Evaluate(const std::string& name, const std::string& method,
                                 const Eigen::MatrixXd& K, const EvaluationOptions& options) {
  DesignResult d;
  d.name = name;
  d.method = method;
  d.K = K;
  try {
    d.poles = sim::ClosedLoopPoles(problem_.plant, problem_.controller, K);
  } catch (const std::invalid_argument& e) {
    d.error = e.what();
    return d;
  }
  d.scenarios.resize(problem_.scenarios.size());
  for (size_t i = 0; i < problem_.scenarios.size(); ++i) {
    const Scenario& sc = problem_.scenarios[i];
    EvaluateScenario(K, sc, options, &d.scenarios[i]);
    if (!options.keep_trajectories) d.scenarios[i].trajectory = sim::Trajectory{};
    if (options.stationary && sc.random_road && d.poles.stable && !problem_.plant.is_discrete() &&
        sc.channel.kind == sim::ChannelKind::kDisturbance) {
      try {
        d.stationary.push_back(Stationary(K, sc));
      } catch (const std::exception& e) {
        d.error += std::string(d.error.empty() ? "" : "; ") + "stationary comfort on " + sc.name + ": " + e.what();
      }
    }
  }
  return d;
}

StationaryComfort Evaluator::Stationary(const Eigen::MatrixXd& K, const Scenario& sc) const {
  if (!sc.random_road || problem_.plant.is_discrete() || sc.channel.kind != sim::ChannelKind::kDisturbance)
    throw std::invalid_argument("stationary comfort needs an ISO 8608 road scenario on a continuous plant");
  const sim::LoopModel L = sim::BuildLoop(problem_.plant, problem_.controller, K, sc.channel);
  Eigen::MatrixXd Acl, Ccl;
  Eigen::VectorXd bcl, dcl;
  L.Linear(&Acl, &bcl, &Ccl, &dcl);
  const int q = problem_.plant.num_outputs();
  StationaryComfort st;
  st.scenario = sc.name;
  st.road_class = sc.random_road->road_class;
  st.speed_m_per_s = sc.random_road->speed_m_per_s;
  st.road_velocity_intensity =
      road::RoadVelocityWhiteIntensity(road::RoadClassFromString(st.road_class), st.speed_m_per_s);
  st.output_names = problem_.plant.output_names;
  // The rear road of a half car: the same loop on its channel (same A and C), the road's
  // velocity W, a wheelbase later.
  std::optional<sim::LoopModel> L2;
  Eigen::VectorXd bcl2, dcl2;
  if (sc.delayed) {
    L2 = sim::BuildLoop(problem_.plant, problem_.controller, K, sc.delayed->channel);
    Eigen::MatrixXd Acl2, Ccl2;
    L2->Linear(&Acl2, &bcl2, &Ccl2, &dcl2);
  }
  // Rows [first, first + count) of the loop; acceleration_row within them or -1.
  auto response = [&](int first, int count, int acceleration_row) {
    if (L2)
      return metrics::StationaryDelayedRoadResponse(Acl, bcl, bcl2, Ccl.middleRows(first, count), dcl.segment(first, count),
                                                    dcl2.segment(first, count), L.d1.segment(first, count),
                                                    L2->d1.segment(first, count), sc.delayed->delay_s,
                                                    st.road_velocity_intensity, acceleration_row);
    return metrics::StationaryRoadResponse(Acl, bcl, Eigen::VectorXd::Zero(Acl.rows()), Ccl.middleRows(first, count),
                                           dcl.segment(first, count), L.d1.segment(first, count),
                                           st.road_velocity_intensity, acceleration_row);
  };
  const metrics::StationaryResult r = response(0, q, problem_.roles.body_acceleration);
  st.output_rms = r.output_rms;
  st.weighted_rms = r.weighted_rms;
  st.relative_residual = r.relative_residual;
  if (L.seat_acceleration_row >= 0) {
    // The seat's row (no feed-through of the road or its derivative) with its own Wk filter: a
    // second Lyapunov solve, on the loop and Wk.
    const auto rs = response(L.seat_acceleration_row, 1, 0);
    st.seat_weighted_rms = rs.weighted_rms;
    st.relative_residual = std::max(st.relative_residual, rs.relative_residual);
  }
  return st;
}

double MetricComparisonFloor(const std::string& name) {
  const std::string suffix = "_percent";
  const bool percent = name.size() >= suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
  return percent ? 1.0 : 1e-9;
}

double MetricRelativeDifference(const std::string& name, double a, double b) {
  return std::abs(a - b) / std::max({std::abs(a), std::abs(b), MetricComparisonFloor(name)});
}

std::vector<std::pair<std::string, double>> FlattenMetrics(const ScenarioResult& r) {
  std::vector<std::pair<std::string, double>> v;
  for (size_t i = 0; i < r.outputs.size(); ++i) {
    if (i < r.output_computed.size() && !r.output_computed[i]) continue;
    const auto& m = r.outputs[i];
    const std::string p = r.output_names[i] + ".";
    v.emplace_back(p + "peak", m.peak);
    v.emplace_back(p + "rms", m.rms);
    v.emplace_back(p + "rebound_percent", m.rebound_percent);
    if (auto t = m.settling_peak_relative.time()) v.emplace_back(p + "settling_time_s", *t);
    if (auto t = m.settling_step_relative.time()) v.emplace_back(p + "settling_time_step_relative_s", *t);
    if (auto t = m.settling_absolute.time()) v.emplace_back(p + "settling_time_absolute_s", *t);
    if (m.overshoot_percent) v.emplace_back(p + "overshoot_percent", *m.overshoot_percent);
    if (m.undershoot_percent) v.emplace_back(p + "undershoot_percent", *m.undershoot_percent);
    if (m.rise_time_s) v.emplace_back(p + "rise_time_s", *m.rise_time_s);
    if (m.settling_min) v.emplace_back(p + "settling_min", *m.settling_min);
    if (m.settling_max) v.emplace_back(p + "settling_max", *m.settling_max);
  }
  for (Eigen::Index i = 0; i < r.peak_control_N.size(); ++i) {
    v.emplace_back("peak_control_N." + std::to_string(i), r.peak_control_N(i));
    v.emplace_back("rms_control_N." + std::to_string(i), r.rms_control_N(i));
  }
  if (r.comfort) {
    v.emplace_back("comfort_aw", r.comfort->aw_rms);
    v.emplace_back("comfort_vdv", r.comfort->vdv);
    v.emplace_back("comfort_mtvv", r.comfort->mtvv);
    v.emplace_back("comfort_crest_factor", r.comfort->crest_factor);
  }
  if (r.seat_comfort) {
    v.emplace_back("seat_comfort_aw", r.seat_comfort->aw_rms);
    v.emplace_back("seat_comfort_vdv", r.seat_comfort->vdv);
    v.emplace_back("seat_comfort_mtvv", r.seat_comfort->mtvv);
  }
  if (r.max_tyre_load_ratio) v.emplace_back("max_tyre_load_ratio", *r.max_tyre_load_ratio);
  if (r.min_tyre_load_N) v.emplace_back("min_tyre_load_N", *r.min_tyre_load_N);
  if (r.airborne_time_s) v.emplace_back("airborne_time_s", *r.airborne_time_s);
  if (r.time_on_stop_s) v.emplace_back("time_on_stop_s", *r.time_on_stop_s);
  if (r.peak_force_rate_N_per_s) v.emplace_back("peak_force_rate_N_per_s", *r.peak_force_rate_N_per_s);
  if (r.time_at_rate_limit_s) v.emplace_back("time_at_rate_limit_s", *r.time_at_rate_limit_s);
  return v;
}

}  // namespace gaintune
