#include "gaintune/io/result_file.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "gaintune/core/version.h"

namespace gaintune::io {
namespace {

using OJson = nlohmann::ordered_json;

OJson Num(double v) { return std::isfinite(v) ? OJson(v) : OJson(nullptr); }
OJson Opt(const std::optional<double>& v) { return v ? Num(*v) : OJson(nullptr); }

OJson Matrix(const Eigen::MatrixXd& M) {
  OJson rows = OJson::array();
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    OJson r = OJson::array();
    for (Eigen::Index j = 0; j < M.cols(); ++j) r.push_back(Num(M(i, j)));
    rows.push_back(r);
  }
  return rows;
}

OJson Vector(const Eigen::VectorXd& v) {
  OJson a = OJson::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(Num(v(i)));
  return a;
}

void PutSettling(OJson& o, const char* key, const metrics::Settling& s) {
  o[std::string(key) + "_s"] = Opt(s.time());
  o[std::string(key) + "_status"] = std::string(ToString(s.status));
}

// The metrics of one output; `computed` false (a failed simulation, or an output a selective
// evaluation left out): the same keys, every value null.
OJson OutputJson(const metrics::OutputMetrics& m, bool computed) {
  OJson o;
  if (!computed) {
    for (const char* key : {"peak", "peak_time_s", "final_value", "settling_time_s", "settling_time_status",
                            "settling_band", "settling_time_step_relative_s", "settling_time_step_relative_status",
                            "overshoot_percent", "undershoot_percent", "rise_time_s", "settling_min", "settling_max",
                            "rebound_percent", "peak_over_input", "rms"})
      o[key] = nullptr;
    return o;
  }
  o["peak"] = Num(m.peak);
  o["peak_time_s"] = Num(m.peak_time_s);
  o["final_value"] = Opt(m.final_value);
  PutSettling(o, "settling_time", m.settling_peak_relative);
  o["settling_band"] = Num(m.settling_peak_relative.band);
  PutSettling(o, "settling_time_step_relative", m.settling_step_relative);
  if (m.settling_absolute.band > 0) {
    PutSettling(o, "settling_time_absolute", m.settling_absolute);
    o["absolute_band"] = Num(m.settling_absolute.band);
  }
  o["overshoot_percent"] = Opt(m.overshoot_percent);
  o["undershoot_percent"] = Opt(m.undershoot_percent);
  o["rise_time_s"] = Opt(m.rise_time_s);
  o["settling_min"] = Opt(m.settling_min);
  o["settling_max"] = Opt(m.settling_max);
  o["rebound_percent"] = Num(m.rebound_percent);
  o["peak_over_input"] = Opt(m.peak_over_input);
  o["rms"] = Num(m.rms);
  return o;
}

OJson ComfortJson(const metrics::ComfortMetrics& c) {
  return {{"aw_rms", Num(c.aw_rms)},
          {"vdv", Num(c.vdv)},
          {"mtvv", Num(c.mtvv)},
          {"mtvv_time_s", Num(c.mtvv_time_s)},
          {"peak_abs", Num(c.peak_abs)},
          {"crest_factor", Num(c.crest_factor)},
          {"mtvv_ratio", Num(c.mtvv_ratio)},
          {"vdv_ratio", Num(c.vdv_ratio)},
          {"additional_methods_needed", c.additional_methods_needed},
          {"comfort_reaction", c.comfort_reaction_label},
          {"duration_s", Num(c.duration_s)}};
}

// seat: the problem has a seat (plant.seat): its keys are written, null when not computed.
OJson ScenarioJson(const Scenario& sc, const ScenarioResult& r, bool seat) {
  OJson o;
  o["input"] = {{"type", ToString(sc.input_type)}, {"channel", sc.channel_name}, {"unit", sc.channel_unit},
                {"amplitude", Num(sc.input_amplitude)}};
  if (sc.delayed)
    o["input"]["delayed"] = {{"channel", sc.delayed->channel_name}, {"delay_s", Num(sc.delayed->delay_s)}};
  o["horizon_s"] = sc.simulation.horizon_s;
  o["output_step_s"] = sc.simulation.output_step_s;
  o["engine"] = r.status.engine;
  o["status"] = r.status.ok ? "ok" : "failed";
  if (!r.status.ok) {
    o["message"] = r.status.message;
    o["failed_at_s"] = Num(r.status.failed_at_s);
    o["flag"] = r.status.flag;
    o["work_bound_reached"] = r.status.work_bound_reached;
  }
  o["steps"] = r.status.steps;
  o["saturation_switches"] = r.status.saturation_switches;
  if (r.status.element_switches > 0) o["element_switches"] = r.status.element_switches;
  if (r.status.spool_reversals > 0) o["spool_reversals"] = r.status.spool_reversals;
  if (r.status.rerun_for_switches) o["rerun_for_switches"] = true;
  o["actuator_limit_reached"] = r.actuator_limit_reached;
  OJson outs = OJson::object();
  for (size_t i = 0; i < r.outputs.size(); ++i) {
    const bool computed = r.status.ok && (i >= r.output_computed.size() || r.output_computed[i]);
    outs[r.output_names[i]] = OutputJson(r.outputs[i], computed);
  }
  o["outputs"] = outs;
  o["peak_control_N"] = r.peak_control_N.size() ? Num(r.peak_control_N.maxCoeff()) : OJson(nullptr);
  o["rms_control_N"] = r.rms_control_N.size() ? Num(r.rms_control_N.maxCoeff()) : OJson(nullptr);
  o["peak_control_per_actuator_N"] = Vector(r.peak_control_N);
  o["rms_control_per_actuator_N"] = Vector(r.rms_control_N);
  o["rms_body_acceleration"] = Opt(r.rms_body_acceleration);
  o["comfort_aw"] = r.comfort ? Num(r.comfort->aw_rms) : OJson(nullptr);
  o["comfort"] = r.comfort ? ComfortJson(*r.comfort) : OJson(nullptr);
  if (seat) {
    o["seat_comfort_aw"] = r.seat_comfort ? Num(r.seat_comfort->aw_rms) : OJson(nullptr);
    o["seat_comfort"] = r.seat_comfort ? ComfortJson(*r.seat_comfort) : OJson(nullptr);
  }
  o["max_suspension_travel_m"] = Opt(r.max_suspension_travel_m);
  o["max_dynamic_tyre_force_N"] = Opt(r.max_dynamic_tyre_force_N);
  o["max_tyre_load_ratio"] = Opt(r.max_tyre_load_ratio);
  o["min_tyre_load_N"] = Opt(r.min_tyre_load_N);
  o["airborne_time_s"] = Opt(r.airborne_time_s);
  if (r.time_on_stop_s) o["time_on_stop_s"] = *r.time_on_stop_s;
  if (r.peak_force_rate_N_per_s) o["peak_force_rate_N_per_s"] = *r.peak_force_rate_N_per_s;
  if (r.time_at_rate_limit_s) o["time_at_rate_limit_s"] = *r.time_at_rate_limit_s;
  if (!r.cross_check_engine.empty())
    o["cross_check"] = {{"engine", r.cross_check_engine},
                        {"rtol", r.cross_check_rtol > 0 ? OJson(r.cross_check_rtol) : OJson(nullptr)},
                        {"max_rel_diff", Opt(r.cross_check_max_rel_diff)},
                        {"worst_metric", r.cross_check_worst_metric},
                        {"note", r.cross_check_note.empty() ? OJson(nullptr) : OJson(r.cross_check_note)}};
  return o;
}

OJson Complex(const Eigen::VectorXcd& v) {
  OJson a = OJson::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back({Num(v(i).real()), Num(v(i).imag())});
  return a;
}

OJson DesignReportJson(const DesignOutcome& o) {
  OJson r = OJson::object();
  r["discrete"] = o.discrete;
  if (o.discrete) r["sample_time_s"] = Num(o.sample_time_s);
  if (o.lqr) {
    r["Q"] = Matrix(o.Q);
    r["R"] = Matrix(o.R);
    if (o.N.size()) r["N"] = Matrix(o.N);
    if (!o.discretisation.empty()) r["discretisation"] = o.discretisation;
    r["solver"] = o.lqr->method;
    r["riccati_relative_residual"] = Num(o.lqr->relative_residual);
    r["condition_estimate"] = Num(o.lqr->condition_estimate);
    r["lyapunov_inverse_norm"] = Num(o.lqr->lyapunov_inverse_norm);
    r["refinement_steps"] = o.lqr->refinement_steps;
    r["X"] = Matrix(o.lqr->X);
    if (!o.lqr->warnings.empty()) r["warnings"] = o.lqr->warnings;
  }
  if (o.place) {
    r["method"] = o.place->method;
    r["requested_poles"] = Complex(o.requested_poles);
    r["achieved_poles"] = Complex(o.place->achieved_poles);
    r["relative_placement_error"] = Num(o.place->relative_placement_error);
    r["eigenvector_condition"] = Num(o.place->eigenvector_condition);
    r["eigenvector_condition_balanced"] = Num(o.place->eigenvector_condition_balanced);
    r["sweeps"] = o.place->sweeps;
    if (!o.place->warnings.empty()) r["warnings"] = o.place->warnings;
  }
  return r;
}

OJson RequirementsJson(const RequirementsReport& r) {
  OJson o;
  o["objective"] = Num(r.objective);
  o["feasible"] = r.feasible;
  OJson terms = OJson::array();
  for (size_t i = 0; i < r.term_labels.size(); ++i)
    terms.push_back({{"metric", r.term_labels[i]}, {"value", Num(r.term_values[i])}});
  o["terms"] = terms;
  OJson cons = OJson::array();
  for (size_t i = 0; i < r.constraint_labels.size(); ++i)
    cons.push_back({{"metric", r.constraint_labels[i]},
                    {"value", Num(r.constraint_values[i])},
                    {r.constraint_at_least[i] ? "min" : "max", Num(r.constraint_bounds[i])},
                    {"holds", static_cast<bool>(r.constraint_holds[i])}});
  o["constraints"] = cons;
  if (!r.variants.empty()) {
    o["over_variants"] = std::string(ToString(r.over_variants));
    OJson vs = OJson::array();
    for (size_t i = 0; i < r.variants.size(); ++i) {
      OJson v = RequirementsJson(r.variants[i]);
      OJson named;
      named["name"] = r.variant_names[i];
      for (auto it = v.begin(); it != v.end(); ++it) named[it.key()] = it.value();
      vs.push_back(std::move(named));
    }
    o["variants"] = vs;
    o["binding_variant"] = r.binding_variant >= 0 ? OJson(r.variant_names[r.binding_variant]) : OJson(nullptr);
  }
  return o;
}

OJson SummaryJson(const tune::MetricSummary& m) {
  OJson o;
  o["metric"] = m.label;
  o["defined"] = m.defined;
  o["mean"] = Num(m.mean);
  o["min"] = Num(m.min);
  o["p05"] = Num(m.p05);
  o["p50"] = Num(m.p50);
  o["p95"] = Num(m.p95);
  o["max"] = Num(m.max);
  return o;
}

// A front: every point named "<design>/<index>" (export takes that name), its gain, the
// front's metrics and its constraint values.
OJson ParetoJson(const std::string& design, const tune::ParetoFront& f) {
  OJson o;
  o["algorithm"] = std::string(ToString(f.algorithm));
  o["status"] = f.status;
  o["ok"] = f.ok;
  if (f.interrupted) o["interrupted"] = true;
  o["metrics"] = f.metrics;
  o["constraint_metrics"] = f.constraints;
  o["evaluations"] = f.evaluations;
  o["feasible_evaluations"] = f.feasible_evaluations;
  o["wall_time_s"] = Num(f.wall_time_s);
  OJson ref = OJson::array();
  for (double x : f.reference_point) ref.push_back(Num(x));
  o["reference_point"] = ref;
  o["hypervolume"] = Num(f.hypervolume);
  o["chosen"] = f.chosen >= 0 ? OJson(design + "/" + std::to_string(f.chosen)) : OJson(nullptr);
  OJson pts = OJson::array();
  for (size_t i = 0; i < f.points.size(); ++i) {
    const auto& p = f.points[i];
    OJson q;
    q["name"] = design + "/" + std::to_string(i);
    q["K"] = Matrix(p.K);
    OJson vals = OJson::array();
    for (double x : p.f) vals.push_back(Num(x));
    q["values"] = vals;
    OJson cons = OJson::array();
    for (size_t j = 0; j < p.value.constraint_values.size(); ++j)
      cons.push_back({{"value", Num(p.value.constraint_values[j])}, {"bound", Num(p.value.constraint_bounds[j])}});
    q["constraints"] = cons;
    pts.push_back(std::move(q));
  }
  o["points"] = pts;
  return o;
}

OJson RobustnessJson(const tune::RobustnessReport& r) {
  OJson o;
  o["samples"] = r.samples;
  o["seed"] = r.seed;
  o["parameters"] = r.parameter_names;
  o["feasible"] = r.feasible;
  o["unstable"] = r.unstable;
  o["simulation_failed"] = r.failed;
  o["yield"] = Num(r.yield);
  o["yield_ci95"] = {Num(r.yield_low), Num(r.yield_high)};
  o["objective"] = SummaryJson(r.objective);
  OJson terms = OJson::array();
  for (const auto& t : r.terms) terms.push_back(SummaryJson(t));
  o["terms"] = terms;
  OJson cons = OJson::array();
  for (size_t j = 0; j < r.constraints.size(); ++j) {
    OJson c = SummaryJson(r.constraints[j]);
    c["holds_share"] = Num(r.constraint_hold_rate[j]);
    cons.push_back(std::move(c));
  }
  o["constraints"] = cons;
  if (r.worst_sample >= 0) {
    OJson w;
    w["sample"] = r.worst_sample;
    OJson params;
    for (size_t i = 0; i < r.parameter_names.size(); ++i) params[r.parameter_names[i]] = Num(r.worst_parameters[i]);
    w["parameters"] = params;
    w["objective"] = Num(r.worst_objective);
    w["max_violation"] = Num(r.worst_max_violation);
    o["worst"] = w;
  }
  o["wall_time_s"] = Num(r.wall_time_s);
  if (r.cancelled) o["cancelled"] = true;
  return o;
}

OJson TuningJson(const TuningReport& rep) {
  const tune::TuneResult& t = rep.result;
  OJson o;
  o["algorithm"] = t.algorithm;
  o["start"] = rep.start;
  o["status"] = t.status;
  o["ok"] = t.ok;
  o["interrupted"] = t.interrupted;
  o["evaluations"] = t.evaluations;
  o["max_evaluations"] = rep.max_evaluations;
  o["simulations"] = t.simulations;
  o["wall_time_s"] = Num(t.wall_time_s);
  o["starts"] = t.starts;
  o["seed"] = rep.seed;
  o["engines"] = t.engines_used;
  // History: best objective after each evaluation, thinned to where it changes.
  OJson h = OJson::array();
  for (size_t i = 0; i < t.history.size(); ++i) {
    const auto& p = t.history[i];
    const bool changed = i == 0 || p.best_objective != t.history[i - 1].best_objective ||
                         p.feasible != t.history[i - 1].feasible || i + 1 == t.history.size();
    if (changed)
      h.push_back({{"evaluation", p.evaluation}, {"best_objective", Num(p.best_objective)}, {"feasible", p.feasible}});
  }
  o["history"] = h;
  // Enough to continue the run (gaintune tune --resume): the best point's scaled variables
  // x = ln(K / K0) over the free entries of the start gain, the evaluations and wall time used.
  if (!t.best_x.empty()) {
    OJson x = OJson::array();
    for (double v : t.best_x) x.push_back(Num(v));
    o["checkpoint"] = {{"x", x},
                       {"evaluations", t.evaluations},
                       {"wall_time_s", Num(t.wall_time_s)},
                       {"start_index", t.start_index},
                       {"seed", rep.seed},
                       {"objective", Num(t.value.objective)},
                       {"feasible", t.feasible},
                       {"finished", !t.interrupted}};
  }
  if (t.resumed_from)
    o["resumed_from"] = {{"evaluations", t.resumed_from->evaluations},
                         {"objective", Num(t.resumed_from->best_objective)}};
  return o;
}

}  // namespace

std::string FormatNumber(double v) {
  if (!std::isfinite(v)) return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string ResultJson(const Problem& pr, const std::vector<DesignResult>& designs, const RunInfo& info) {
  OJson doc;
  doc["format"] = "gaintune-result/1";
  doc["problem"] = {{"name", pr.name},
                    {"description", pr.description},
                    {"file", pr.source_path},
                    {"sha256", pr.source_sha256},
                    {"plant_type", ToString(pr.plant_type)},
                    {"discrete_sample_time_s", pr.plant.sample_time_s ? Num(*pr.plant.sample_time_s) : OJson(nullptr)}};
  OJson coords = OJson::array();
  const auto names = pr.controller.CoordinateNames(pr.plant);
  const auto units = pr.controller.CoordinateUnits(pr.plant);
  for (size_t i = 0; i < names.size(); ++i) coords.push_back({{"name", names[i]}, {"unit", units[i]}});
  OJson conv;
  conv["law"] = "u = -K z, with z the gain coordinates below; on an actuator scenario the input force is added to u";
  conv["coordinates"] = coords;
  conv["inputs"] = pr.plant.input_names;
  conv["integral_action"] = pr.plant.is_discrete()
      ? "q[k+1] = q[k] + Ts y[k] of each integrated output (sign +y, not r - y as MATLAB lqi)"
      : "q' = +y of each integrated output (not r - y as MATLAB lqi)";
  conv["max_force_N"] = pr.controller.max_force.size() ? Vector(pr.controller.max_force) : OJson(nullptr);
  conv["positions"] = "deviations from static equilibrium; road height r; y = xs - xw for the quarter car";
  doc["gain_convention"] = conv;

  OJson ds = OJson::array();
  for (const auto& d : designs) {
    OJson o;
    o["name"] = d.name;
    o["method"] = d.method;
    if (!d.description.empty()) o["description"] = d.description;
    o["K"] = Matrix(d.K);
    if (!d.error.empty()) o["error"] = d.error;
    if (d.outcome) o["design_report"] = DesignReportJson(*d.outcome);
    if (d.requirements) o["requirements"] = RequirementsJson(*d.requirements);
    if (d.tuning) o["tuning"] = TuningJson(*d.tuning);
    if (d.robustness) o["robustness"] = RobustnessJson(*d.robustness);
    if (d.pareto) o["pareto"] = ParetoJson(d.name, *d.pareto);
    OJson poles = OJson::array();
    for (const auto& p : d.poles.poles) poles.push_back({Num(p.real()), Num(p.imag())});
    o["closed_loop_poles"] = poles;
    OJson zeta = OJson::array(), wn = OJson::array();
    for (double z : d.poles.damping_ratios) zeta.push_back(Num(z));
    for (double w : d.poles.natural_frequencies_rad_s) wn.push_back(Num(w));
    o["damping_ratios"] = zeta;
    o["natural_frequencies_rad_s"] = wn;
    o["spectral_abscissa"] = Num(d.poles.spectral_abscissa);
    if (pr.plant.is_discrete()) o["spectral_radius"] = Num(d.poles.spectral_radius);
    o["stable"] = d.poles.stable;
    OJson scen = OJson::object();
    for (size_t i = 0; i < d.scenarios.size() && i < pr.scenarios.size(); ++i)
      scen[d.scenarios[i].name] = ScenarioJson(pr.scenarios[i], d.scenarios[i], pr.plant.seat.has_value());
    o["scenarios"] = scen;
    OJson st = OJson::object();
    for (const auto& s : d.stationary) {
      OJson rms = OJson::object();
      for (size_t i = 0; i < s.output_names.size(); ++i) rms[s.output_names[i]] = Num(s.output_rms(i));
      st[s.scenario] = {{"method", "Lyapunov equation, white road velocity (ISO 8608 Gd ~ n^-2), no simulation"},
                        {"road_class", s.road_class},
                        {"speed_m_per_s", s.speed_m_per_s},
                        {"road_velocity_intensity_m2_per_s", Num(s.road_velocity_intensity)},
                        {"comfort_aw", Opt(s.weighted_rms)},
                        {"output_rms", rms},
                        {"relative_residual", Num(s.relative_residual)}};
    }
    if (pr.plant.seat)
      for (const auto& s : d.stationary) st[s.scenario]["seat_comfort_aw"] = Opt(s.seat_weighted_rms);
    o["stationary"] = st;
    ds.push_back(o);
  }
  doc["designs"] = ds;

  OJson prov;
  prov["tool"] = "gaintune";
  prov["version"] = Version();
  prov["git_commit"] = GitCommit();
  prov["command"] = info.command;
  prov["problem_sha256"] = pr.source_sha256;
  OJson sims = OJson::object();
  for (const auto& sc : pr.scenarios)
    sims[sc.name] = {{"engine_requested", sim::ToString(sc.simulation.engine)},
                     {"rtol", sc.simulation.rtol},
                     {"atol_per_unit_input", sc.simulation.atol},
                     {"max_steps", sc.simulation.max_steps},
                     {"max_total_steps", sc.simulation.max_total_steps},
                     {"max_steps_per_breakpoint", sc.simulation.max_steps_per_breakpoint},
                     {"max_wall_time_s", sc.simulation.max_wall_time_s},
                     {"settling_band", sc.step_metrics.settling_band}};
  prov["simulation"] = sims;
  prov["engines"] = "exact: matrix exponential per input piece (Eigen MatrixFunctions); cvode: SUNDIALS CVODES 6.4 BDF, dense, analytic Jacobian, root-found switches of actuator limits and force elements (tyre contact, bump stops)";
  prov["notes"] = info.notes;
  doc["provenance"] = prov;
  return doc.dump(2) + "\n";
}

std::string TrajectoryCsv(const Problem& pr, const ScenarioResult& r) {
  // Columns: t, input, the plant outputs, the integral states, u, the Wk-weighted acceleration,
  // with a seat the seat-pan acceleration and its Wk-weighted value. (The plant states are
  // outputs already.) Rows every csv_step_s (0: every sample).
  const sim::Trajectory& tr = r.trajectory;
  std::ostringstream os;
  os << "t_s,input";
  const int q = pr.plant.num_outputs(), n = pr.plant.num_states();
  const auto coords = pr.controller.CoordinateNames(pr.plant);
  const int nz = static_cast<int>(coords.size());
  for (int i = 0; i < q; ++i) os << "," << pr.plant.output_names[i];
  for (int i = n; i < nz; ++i) os << "," << coords[i];
  for (const auto& u : pr.plant.input_names) os << ",u_" << u;
  std::vector<int> extra;  // rows of Y after u
  auto add = [&](int loop_row, const char* name) {
    const int i = loop_row >= 0 ? tr.RowIndex(loop_row) : -1;
    if (i < 0) return;
    extra.push_back(i);
    os << "," << name;
  };
  add(r.weighted_acceleration_row, "weighted_acceleration");
  add(r.seat_acceleration_row, "seat_acceleration");
  add(r.seat_weighted_acceleration_row, "seat_weighted_acceleration");
  os << "\n";
  double next = -1;
  const int K = tr.num_samples();
  // A failed run's samples past the failure are NaN; a trajectory shorter than its grid (no
  // outputs filled) reads as NaN rather than out of bounds.
  auto y = [&](int i, int k) { return i < tr.Y.rows() && k < tr.Y.cols() ? tr.Y(i, k) : NAN; };
  for (int k = 0; k < K; ++k) {
    if (pr.csv_step_s > 0 && k + 1 < K) {
      if (tr.t(k) + 1e-9 < next) continue;
      next = tr.t(k) + pr.csv_step_s;
    }
    os << FormatNumber(tr.t(k)) << "," << FormatNumber(k < tr.s.size() ? tr.s(k) : NAN);
    for (int i = 0; i < q; ++i) os << "," << FormatNumber(y(i, k));
    for (int i = n; i < nz; ++i) os << "," << FormatNumber(y(q + i, k));
    for (int i = 0; i < tr.U.rows(); ++i) os << "," << FormatNumber(k < tr.U.cols() ? tr.U(i, k) : NAN);
    for (int i : extra) os << "," << FormatNumber(y(i, k));
    os << "\n";
  }
  return os.str();
}

void WriteFileAtomic(const std::string& path, const std::string& content) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path tmp = target.parent_path() / (".tmp." + target.filename().string() + "." + std::to_string(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error("cannot write '" + tmp.string() + "'");
    out << content;
    out.flush();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw std::runtime_error("cannot write '" + tmp.string() + "'");
    }
  }
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error("cannot rename onto '" + path + "': " + ec.message());
  }
}

}  // namespace gaintune::io
