#include "gaintune/export/sampled_loop.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

#include "gaintune/design/lqr.h"
#include "gaintune/metrics/step_metrics.h"
#include "gaintune/sim/closed_loop.h"

namespace gaintune::exporting {

namespace {

std::string Num(double v, int digits = 6) {
  std::ostringstream os;
  os.precision(digits);
  os << v;
  return os.str();
}

// One sub-step of length h of xi' = A xi + B u + G w with u constant and w linear from w0 to w1:
// xi(h) = Phi xi(0) + Gu u + G0 w0 + G1 (w1 - w0), from one exponential of
// [A B G 0; 0 0 0 0; 0 0 0 1/h; 0 0 0 0] h  (augmented states [xi, u, w, w1 - w0]).
struct FohStep {
  Eigen::MatrixXd Phi, Gu;
  Eigen::VectorXd G0, G1;
};

FohStep MakeFohStep(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::VectorXd& G, double h) {
  const int n = static_cast<int>(A.rows()), m = static_cast<int>(B.cols());
  const int N = n + m + 2;
  Eigen::MatrixXd F = Eigen::MatrixXd::Zero(N, N);
  F.topLeftCorner(n, n) = A;
  F.block(0, n, n, m) = B;
  F.block(0, n + m, n, 1) = G;
  F(n + m, n + m + 1) = 1.0 / h;
  // ZohDiscretize(F, 0, h).Ad = exp(F h).
  const Eigen::MatrixXd E = design::ZohDiscretize(F, Eigen::MatrixXd::Zero(N, 1), h).Ad;
  FohStep s;
  s.Phi = E.topLeftCorner(n, n);
  s.Gu = E.block(0, n, n, m);
  s.G0 = E.block(0, n + m, n, 1);
  s.G1 = E.block(0, n + m + 1, n, 1);
  return s;
}

double Finite(std::optional<double> v) { return v ? *v : std::numeric_limits<double>::infinity(); }

}  // namespace

const Scenario& ChooseScenario(const Problem& problem, const std::string& name) {
  if (!name.empty()) {
    const Scenario* s = problem.FindScenario(name);
    if (!s) throw std::invalid_argument("scenario '" + name + "' is not in problem " + problem.name);
    return *s;
  }
  if (problem.scenarios.empty()) throw std::invalid_argument("problem " + problem.name + " has no scenario");
  if (const Scenario* s = problem.FindScenario("road_step")) return *s;
  return problem.scenarios.front();
}

void CheckSampleTime(const Scenario& scenario, double Ts, const SampledSimulationOptions& options) {
  const std::string what = "sample time Ts = " + Num(Ts) + " s";
  if (!(Ts > 0) || !std::isfinite(Ts)) throw std::invalid_argument(what + ": must be > 0 and finite");
  if (!(options.max_substep_s > 0) || !std::isfinite(options.max_substep_s))
    throw std::invalid_argument("SampledSimulationOptions::max_substep_s = " + Num(options.max_substep_s) +
                                " must be > 0 and finite");
  const double horizon = options.horizon_s > 0 ? options.horizon_s : scenario.simulation.horizon_s;
  const std::string on = " on scenario " + scenario.name + " (horizon " + Num(horizon) + " s)";
  if (!(horizon > 0) || !std::isfinite(horizon))
    throw std::invalid_argument("scenario " + scenario.name + ": horizon " + Num(horizon) + " s must be > 0");
  const double intervals = horizon / Ts;
  if (!(intervals >= kMinSampledIntervals * (1 - 1e-9)))
    throw std::invalid_argument(what + on + ": horizon / Ts = " + Num(intervals) + " sample periods, must be >= " +
                                std::to_string(kMinSampledIntervals) + " (Ts <= " +
                                Num(horizon / kMinSampledIntervals) + " s)");
  const double samples = std::floor(intervals + 1e-9) + 1;
  if (samples > static_cast<double>(kMaxSampledSamples))
    throw std::invalid_argument(what + on + ": " + Num(samples) + " samples, more than the limit " +
                                std::to_string(kMaxSampledSamples) + " (Ts >= " +
                                Num(horizon / (kMaxSampledSamples - 1), 7) + " s)");
  const double substeps = std::max(1.0, std::ceil(Ts / options.max_substep_s - 1e-9));
  const double fine = (samples - 1) * substeps + 1;
  if (fine > static_cast<double>(kMaxSampledSamples))
    throw std::invalid_argument(what + on + ": the plant is propagated in sub-steps of at most " +
                                Num(options.max_substep_s) + " s, " + Num(fine) + " of them, more than the limit " +
                                std::to_string(kMaxSampledSamples) + " (a horizon of at most " +
                                Num((kMaxSampledSamples - 1) * options.max_substep_s) + " s)");
}

const Scenario& ChooseScenario(const Problem& problem, const std::string& name, double sample_time_s) {
  const Scenario& s = ChooseScenario(problem, name);
  CheckSampleTime(s, sample_time_s);
  return s;
}

SampledTrajectory SimulateSampled(const Problem& problem, const DiscreteController& c, const Scenario& scenario,
                                  const SampledSimulationOptions& options) {
  const plant::StateSpace& P = problem.plant;
  const int n = P.num_states(), m = P.num_inputs(), q = P.num_outputs();
  const double Ts = c.sample_time_s;
  CheckSampleTime(scenario, Ts, options);  // before any allocation
  const double horizon = options.horizon_s > 0 ? options.horizon_s : scenario.simulation.horizon_s;
  // Disturbance columns of the scenario's channel (or an added actuator force).
  Eigen::VectorXd e = Eigen::VectorXd::Zero(n), e1 = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd f = Eigen::VectorXd::Zero(q), f1 = Eigen::VectorXd::Zero(q);
  Eigen::VectorXd inj = Eigen::VectorXd::Zero(m);
  if (scenario.channel.kind == sim::ChannelKind::kDisturbance) {
    if (scenario.channel.index < 0 || scenario.channel.index >= P.num_disturbances())
      throw std::invalid_argument("SimulateSampled: disturbance channel out of range");
    e = P.E.col(scenario.channel.index);
    e1 = P.E1.col(scenario.channel.index);
    f = P.F.col(scenario.channel.index);
    f1 = P.F1.col(scenario.channel.index);
  } else {
    if (scenario.channel.index < 0 || scenario.channel.index >= m)
      throw std::invalid_argument("SimulateSampled: actuator channel out of range");
    inj(scenario.channel.index) = 1;
  }
  // The plant as the continuous loop sees it with the controller's force held: BuildLoop with
  // K = 0 appends the actuator lags and the seat to the plant's states (its force elements are
  // not simulated here). State xi = [x - e1 w; lag forces; seat]:
  //   xi' = A0 xi + Bu (u + inj w) + b0 w,  y = C0 xi + Du (u + inj w) + d0 w + d1 w'.
  // Without lags and a seat, A0 = A, Bu = B and b0 = e + A e1: the plant itself, bit for bit.
  const sim::LoopModel L = sim::BuildLoop(P, problem.controller, Eigen::MatrixXd::Zero(m, P.num_states() +
                                          problem.controller.num_integrators()), scenario.channel);
  const int N_loop = L.num_states(), extra = N_loop - n;
  const Eigen::VectorXd G = L.b0 + L.Bu * inj;
  // A delayed second road (a half car's rear, Scenario::delayed): its own columns, added.
  const road::Signal* rear = scenario.delayed ? &scenario.delayed->input : nullptr;
  Eigen::VectorXd er1 = Eigen::VectorXd::Zero(n), fr = Eigen::VectorXd::Zero(q), f1r = Eigen::VectorXd::Zero(q);
  Eigen::VectorXd Gr;
  if (rear) {
    const int j = scenario.delayed->channel.index;
    er1 = P.E1.col(j);
    fr = P.F.col(j);
    f1r = P.F1.col(j);
    Gr = sim::BuildLoop(P, problem.controller, Eigen::MatrixXd::Zero(m, P.num_states() + problem.controller.num_integrators()),
                        scenario.delayed->channel).b0;
  }
  const Eigen::MatrixXd C_extra = L.C0.block(0, n, q, extra);
  const Eigen::MatrixXd D_loop = L.Du.topRows(q);
  const int substeps = std::max(1, static_cast<int>(std::ceil(Ts / options.max_substep_s - 1e-9)));
  const double h = Ts / substeps;
  const FohStep uniform = MakeFohStep(L.A0, L.Bu, G, h);
  const FohStep uniform_rear = rear ? MakeFohStep(L.A0, L.Bu, Gr, h) : FohStep{};
  // Sub-steps cut at a breakpoint, by length in ns*1e3: the step, and the rear road's.
  std::map<long long, std::pair<FohStep, FohStep>> split_cache;
  const auto& pieces = scenario.input.pieces();
  const long N = static_cast<long>(std::floor(horizon / Ts + 1e-9)) + 1;

  SampledTrajectory tr;
  tr.t.resize(N);
  tr.meas.resize(c.nm, N);
  tr.u.resize(m, N);
  tr.v.resize(m, N);
  tr.q.resize(c.ni, N);
  tr.xhat.resize(n, N);
  tr.x.resize(n, N);
  tr.xpred.resize(n, N);
  const long Nf = (N - 1) * substeps + 1;
  tr.t_fine.resize(Nf);
  tr.Y_fine.resize(q, Nf);
  tr.U_fine.resize(m, Nf);

  ControllerState s = InitialState(c);
  Eigen::VectorXd xi = Eigen::VectorXd::Zero(N_loop);  // at rest before t = 0
  Eigen::VectorXd u(m), v(m);
  auto rear_value = [&](double t) { return rear ? rear->Value(t) : 0.0; };
  auto record_fine = [&](long idx, double t, const Eigen::VectorXd& xi_t, double w, double dw,
                         const Eigen::VectorXd& u_t) {
    Eigen::VectorXd x = xi_t.head(n) + e1 * w;
    const Eigen::VectorXd ut = u_t + inj * w;
    tr.t_fine(idx) = t;
    Eigen::VectorXd y = P.C * x;
    if (extra > 0) y += C_extra * xi_t.tail(extra);
    tr.Y_fine.col(idx) = y + D_loop * ut + f * w + f1 * dw;
    if (rear) {
      const double wr = rear->Value(t);
      tr.Y_fine.col(idx) += P.C * (er1 * wr) + fr * wr + f1r * rear->Derivative(t);
    }
    tr.U_fine.col(idx) = u_t;
  };
  for (long k = 0; k < N; ++k) {
    const double tk = k * Ts;
    const double wk = scenario.input.Value(tk);
    const Eigen::VectorXd x = xi.head(n) + e1 * wk + er1 * rear_value(tk);
    const Eigen::VectorXd meas = c.Cm * x;
    tr.xpred.col(k) = s.xpred;
    tr.q.col(k) = s.q;
    Step(c, &s, meas, &u, &v);
    tr.t(k) = tk;
    tr.meas.col(k) = meas;
    tr.u.col(k) = u;
    tr.v.col(k) = v;
    tr.xhat.col(k) = s.xhat;
    tr.x.col(k) = x;
    record_fine(k * substeps, tk, xi, wk, scenario.input.Derivative(tk), u);
    if (k == N - 1) break;
    // Propagate over [t_k, t_k+1) in sub-steps, cut at the input's breakpoints.
    for (int j = 0; j < substeps; ++j) {
      const double a = tk + j * h, b = tk + (j + 1) * h;
      std::vector<double> cuts{a};
      for (const auto& p : pieces)
        if (p.start_s > a + 1e-12 * Ts && p.start_s < b - 1e-12 * Ts) cuts.push_back(p.start_s);
      if (rear) {
        for (const auto& p : rear->pieces())
          if (p.start_s > a + 1e-12 * Ts && p.start_s < b - 1e-12 * Ts) cuts.push_back(p.start_s);
        std::sort(cuts.begin(), cuts.end());
        cuts.erase(std::unique(cuts.begin(), cuts.end()), cuts.end());
      }
      cuts.push_back(b);
      for (size_t i = 0; i + 1 < cuts.size(); ++i) {
        const double t0 = cuts[i], t1 = cuts[i + 1];
        const road::SignalPiece& piece = pieces[scenario.input.PieceAt(t0)];
        const double w0 = road::PieceValue(piece, t0), w1 = road::PieceValue(piece, t1);
        const FohStep* st = &uniform;
        const FohStep* sr = &uniform_rear;
        if (cuts.size() > 2) {
          const long long key = std::llround((t1 - t0) * 1e12);
          auto it = split_cache.find(key);
          if (it == split_cache.end())
            it = split_cache.emplace(key, std::make_pair(MakeFohStep(L.A0, L.Bu, G, t1 - t0),
                                                         rear ? MakeFohStep(L.A0, L.Bu, Gr, t1 - t0) : FohStep{})).first;
          st = &it->second.first;
          sr = &it->second.second;
        }
        xi = st->Phi * xi + st->Gu * u + st->G0 * w0 + st->G1 * (w1 - w0);
        if (rear) {
          const road::SignalPiece& rp = rear->pieces()[rear->PieceAt(t0)];
          const double r0 = road::PieceValue(rp, t0), r1 = road::PieceValue(rp, t1);
          xi += sr->G0 * r0 + sr->G1 * (r1 - r0);
        }
      }
      if (j + 1 < substeps) {
        const double wb = scenario.input.Value(b);
        record_fine(k * substeps + j + 1, b, xi, wb, scenario.input.Derivative(b), u);
      }
    }
  }
  return tr;
}

SampledCheck CheckSampledLoop(const Problem& problem, const DiscreteController& c, const Eigen::MatrixXd& K,
                              const Scenario& scenario, const SampledTrajectory& sampled,
                              const SampledCheckOptions& options) {
  SampledCheck r;
  r.sample_time_s = c.sample_time_s;
  r.scenario = scenario.name;
  r.poles = SampledClosedLoopPoles(c);
  const sim::PoleReport cont = sim::ClosedLoopPoles(problem.plant, problem.controller, K);
  r.continuous_spectral_abscissa = cont.spectral_abscissa;
  for (const auto& p : cont.poles) r.fastest_continuous_pole = std::max(r.fastest_continuous_pole, std::abs(p));
  r.pole_sample_product = r.fastest_continuous_pole * c.sample_time_s;
  const std::string ts = "Ts = " + Num(c.sample_time_s) + " s";

  if (!(r.poles.spectral_radius < options.max_spectral_radius))
    r.warnings.push_back("sampled closed loop at " + ts + " has spectral radius " + Num(r.poles.spectral_radius, 9) +
                         " (must be < " + Num(options.max_spectral_radius) + ")" +
                         (r.poles.stable ? "" : ": UNSTABLE"));
  if (r.pole_sample_product > options.max_pole_sample_product)
    r.warnings.push_back("fastest continuous closed-loop pole |s| = " + Num(r.fastest_continuous_pole) +
                         " 1/s times " + ts + " = " + Num(r.pole_sample_product) + " > " +
                         Num(options.max_pole_sample_product) + ": sample at Ts <= " +
                         Num(options.max_pole_sample_product / r.fastest_continuous_pole) + " s");

  // Continuous reference on the same horizon.
  Evaluator ev(problem);
  EvaluationOptions eo;
  eo.comfort = false;
  eo.stationary = false;
  Scenario sc = scenario;
  sc.simulation.horizon_s = sampled.t(sampled.num_samples() - 1);
  ScenarioResult cr;
  ev.EvaluateScenario(K, sc, eo, &cr);

  std::vector<int> rows = c.integral_outputs;
  if (rows.empty() && problem.roles.suspension_deflection >= 0) rows.push_back(problem.roles.suspension_deflection);
  if (rows.empty())
    for (int i = 0; i < problem.plant.num_outputs(); ++i) rows.push_back(i);

  auto compare = [&](const std::string& name, double cv, double sv, double allowed) {
    MetricComparison mc{name, cv, sv, true};
    if (std::isnan(sv) || sv > allowed) mc.ok = false;
    if (!mc.ok)
      r.warnings.push_back(name + ": sampled " + Num(sv) + " vs continuous " + Num(cv) + " at " + ts +
                           " (allowed " + Num(allowed) + ")");
    r.metrics.push_back(mc);
  };
  const double rel = 1 + options.relative_tolerance;
  for (int i = 0; i < c.nu; ++i) {
    const double cpk = cr.peak_control_N.size() > i ? cr.peak_control_N(i) : 0;
    const double spk = sampled.U_fine.row(i).cwiseAbs().maxCoeff();
    compare("peak " + problem.plant.input_names[i], cpk, spk, cpk * rel + 1e-12);
    if (c.max_force.size() > 0 && spk > c.max_force(i) * (1 + 1e-12))
      r.warnings.push_back("peak " + problem.plant.input_names[i] + " " + Num(spk) + " exceeds max_force " +
                           Num(c.max_force(i)));
  }
  const auto& Yf = sampled.Y_fine;
  for (int row : rows) {
    const std::string& name = problem.plant.output_names[row];
    if (row >= static_cast<int>(cr.outputs.size())) continue;
    const metrics::OutputMetrics& cm = cr.outputs[row];
    const metrics::OutputMetrics sm = metrics::ComputeOutputMetrics(
        sampled.t_fine, Yf.row(row).transpose(), cm.final_value, scenario.input_amplitude, scenario.step_metrics);
    compare(name + " peak", cm.peak, sm.peak, cm.peak * rel + 1e-300);
    const double cs = Finite(cm.settling_peak_relative.time()), ss = Finite(sm.settling_peak_relative.time());
    const double allowed_s = cs * rel + options.settling_slack_samples * c.sample_time_s;
    if (std::isinf(cs)) {
      r.metrics.push_back({name + " settling s", cs, ss, true});  // not settled either way: nothing to hold
    } else {
      compare(name + " settling s", cs, ss, allowed_s);
    }
    if (cm.overshoot_percent || sm.overshoot_percent) {
      const double co = cm.overshoot_percent.value_or(0), so = sm.overshoot_percent.value_or(0);
      compare(name + " overshoot %", co, so, co + options.overshoot_tolerance_points);
    } else {
      compare(name + " rebound %", cm.rebound_percent, sm.rebound_percent,
              cm.rebound_percent + options.overshoot_tolerance_points);
    }
  }
  return r;
}

}  // namespace gaintune::exporting
