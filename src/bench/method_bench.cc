#include "gaintune/bench/method_bench.h"

#include <algorithm>
#include <stdexcept>

#include "gaintune/core/designs.h"
#include "gaintune/core/evaluation.h"
#include "gaintune/tune/ipopt_tuner.h"
#include "gaintune/tune/objective.h"

namespace gaintune::bench {
namespace {

double Median(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// The value of the first objective term, else constraint, on `metric` (NaN when none names it).
double TermValue(const Problem& pr, const tune::CandidateValue& v, Metric metric) {
  const auto& rq = pr.requirements;
  for (size_t i = 0; i < rq.objective.size() && i < v.term_values.size(); ++i)
    if (rq.objective[i].ref.metric == metric) return v.term_values[i];
  for (size_t i = 0; i < rq.constraints.size() && i < v.constraint_values.size(); ++i)
    if (rq.constraints[i].ref.metric == metric) return v.constraint_values[i];
  return NAN;
}

// The answer's step metrics, evaluated in full (whether or not the requirements read them): the
// output and scenario of the first objective term that names both; comfort from the first ISO
// 8608 scenario's Lyapunov a_w, else the simulated a_w of that scenario.
void AnswerMetrics(const Problem& pr, const Eigen::MatrixXd& K, MethodRun* run) {
  const MetricRef* ref = nullptr;
  for (const auto& t : pr.requirements.objective)
    if (!t.ref.scenario.empty() && !t.ref.output.empty()) { ref = &t.ref; break; }
  Evaluator ev(pr);
  EvaluationOptions o;
  o.cross_check = false;
  o.stationary = false;
  if (ref) {
    const Scenario* sc = pr.FindScenario(ref->scenario);
    ScenarioResult r;
    ev.EvaluateScenario(K, *sc, o, &r);
    if (r.status.ok) {
      const auto& m = r.outputs[pr.plant.OutputIndex(ref->output)];
      if (auto t = m.settling_peak_relative.time()) run->settling_time_s = *t;
      if (m.overshoot_percent) run->overshoot_percent = *m.overshoot_percent;
      if (m.final_value) run->rebound_percent = m.rebound_percent;
      if (r.comfort) run->comfort_aw = r.comfort->aw_rms;
    }
  }
  for (const auto& sc : pr.scenarios)
    if (sc.random_road && sc.channel.kind == sim::ChannelKind::kDisturbance && !pr.plant.is_discrete()) {
      try {
        const auto st = ev.Stationary(K, sc);
        if (st.weighted_rms) run->comfort_aw = *st.weighted_rms;
      } catch (const std::exception&) {
        // unstable or not applicable: keep the simulated value
      }
      break;
    }
}

}  // namespace

void MethodBenchOptions::Validate() const {
  if (seeds < 1) throw std::invalid_argument("MethodBenchOptions::seeds = " + std::to_string(seeds) + " must be >= 1");
  if (budget < 1) throw std::invalid_argument("MethodBenchOptions::budget = " + std::to_string(budget) + " must be >= 1");
  if (!(max_wall_time_s > 0)) throw std::invalid_argument("MethodBenchOptions::max_wall_time_s must be > 0");
}

namespace {

TuneSpec RunSpec(const MethodBenchOptions& options, const std::string& start, const BenchRun& run) {
  TuneSpec spec;
  spec.algorithm = std::string(ToString(run.method));
  spec.start = start;
  spec.max_evaluations = options.budget;
  spec.max_wall_time_s = options.max_wall_time_s;
  spec.seed = run.seed;
  return spec;
}

}  // namespace

std::vector<BenchRun> BenchRuns(const MethodBenchOptions& options) {
  std::vector<Algorithm> methods = options.methods;
  if (methods.empty()) methods = AllAlgorithms();
  std::vector<BenchRun> runs;
  for (const auto& m : methods) {
    const int seeds = Traits(m).stochastic ? options.seeds : 1;
    for (int s = 1; s <= seeds; ++s) runs.push_back({m, static_cast<std::uint64_t>(s)});
  }
  return runs;
}

std::string BenchRunKey(const BenchRun& run) { return std::string(ToString(run.method)) + "/" + std::to_string(run.seed); }

std::string BenchStartDesign(const Problem& pr, const MethodBenchOptions& options) {
  std::string name = options.start;
  if (name.empty()) {
    // The first tuner's (or else front's) start design.
    for (const auto& d : pr.designs) {
      const TuneSpec* t = d.tune ? &*d.tune : d.pareto ? &d.pareto->tune : nullptr;
      if (t && t->start != "given") {
        name = t->start;
        break;
      }
    }
    if (name.empty() && pr.FindDesign("lqr")) name = "lqr";
  }
  const DesignSpec* start = pr.FindDesign(name);
  if (!start || !IsClosedForm(start->method))
    throw std::invalid_argument("bench: start design '" + name + "' must be a closed-form design of the problem");
  return name;
}

tune::TuneResult RunBenchRun(const Problem& pr, const MethodBenchOptions& options, const BenchRun& run,
                             const tune::ProgressFn& progress, const std::atomic<bool>* stop) {
  options.Validate();
  const std::string start = BenchStartDesign(pr, options);
  const Eigen::MatrixXd K0 = ComputeDesign(pr, *pr.FindDesign(start)).K;
  tune::Objective fresh(pr);  // evaluation counters start at zero for every run
  return tune::RunTuner(fresh, RunSpec(options, start, run), K0, progress, stop);
}

MethodBenchResult RunMethodBench(const Problem& pr, const MethodBenchOptions& options) {
  options.Validate();
  if (pr.requirements.objective.empty())
    throw std::invalid_argument("bench: problem '" + pr.name + "' has no requirements/objective to compare methods on");
  MethodBenchResult out;
  out.start_design = BenchStartDesign(pr, options);
  out.start_K = ComputeDesign(pr, *pr.FindDesign(out.start_design)).K;

  std::vector<Algorithm> methods = options.methods;
  if (methods.empty()) methods = AllAlgorithms();
  tune::Objective objective(pr);
  out.term_labels = objective.TermLabels();
  out.constraint_labels = objective.ConstraintLabels();
  for (const auto& d : pr.designs)
    if (IsClosedForm(d.method)) out.references.push_back({d.name, d.method, objective.Evaluate(ComputeDesign(pr, d).K)});

  for (const BenchRun& b : BenchRuns(options)) {
    MethodRun run;
    run.method = b.method;
    run.seed = b.seed;
    const auto done = options.done.find(BenchRunKey(b));
    if (done != options.done.end()) {
      run.result = done->second;
    } else {
      tune::ProgressFn progress;
      if (options.progress) progress = [&](const tune::TuneResult& r) { options.progress(b.method, b.seed, r); };
      tune::Objective fresh(pr);  // evaluation counters start at zero for every run
      run.result = tune::RunTuner(fresh, RunSpec(options, out.start_design, b), out.start_K, progress, options.stop);
      if (options.stop && options.stop->load())
        throw std::invalid_argument("bench: stopped before the runs were complete");
    }
    run.settling_time_s = TermValue(pr, run.result.value, Metric::kSettlingTime);
    run.rebound_percent = TermValue(pr, run.result.value, Metric::kReboundPercent);
    run.comfort_aw = TermValue(pr, run.result.value, Metric::kStationaryComfortAw);
    if (!std::isfinite(run.comfort_aw)) run.comfort_aw = TermValue(pr, run.result.value, Metric::kComfortAw);
    if (run.result.value.stable) AnswerMetrics(pr, run.result.K, &run);
    out.runs.push_back(std::move(run));
  }
  for (const auto& r : out.runs)
    if (r.result.feasible && (!std::isfinite(out.best_objective) || r.result.value.objective < out.best_objective))
      out.best_objective = r.result.value.objective;
  for (auto& r : out.runs) {
    if (!std::isfinite(out.best_objective)) break;
    const double target = out.best_objective + 0.01 * std::abs(out.best_objective);
    for (const auto& h : r.result.history)
      if (h.feasible && h.best_objective <= target) {
        r.evaluations_to_1_percent = h.evaluation;
        break;
      }
  }
  for (const auto& m : methods) {
    MethodSummary s;
    s.method = m;
    s.stochastic = Traits(m).stochastic;
    std::vector<double> obj, evals, wall, settle, overshoot, rebound, comfort;
    std::vector<std::pair<double, int>> ranked;
    for (size_t i = 0; i < out.runs.size(); ++i) {
      const auto& r = out.runs[i];
      if (r.method != m) continue;
      ++s.runs;
      wall.push_back(r.result.wall_time_s);
      if (r.evaluations_to_1_percent) evals.push_back(static_cast<double>(*r.evaluations_to_1_percent));
      if (!r.result.feasible) continue;
      ++s.feasible_runs;
      obj.push_back(r.result.value.objective);
      ranked.emplace_back(r.result.value.objective, static_cast<int>(i));
      settle.push_back(r.settling_time_s);
      rebound.push_back(r.rebound_percent);
      overshoot.push_back(r.overshoot_percent);
      comfort.push_back(r.comfort_aw);
    }
    s.median_objective = Median(obj);
    if (!obj.empty()) {
      s.min_objective = *std::min_element(obj.begin(), obj.end());
      s.max_objective = *std::max_element(obj.begin(), obj.end());
      std::sort(ranked.begin(), ranked.end());
      s.median_run = ranked[(ranked.size() - 1) / 2].second;
    } else {
      for (size_t i = 0; i < out.runs.size(); ++i)
        if (out.runs[i].method == m) s.median_run = static_cast<int>(i);
    }
    if (!evals.empty()) s.median_evaluations_to_1_percent = Median(evals);
    s.median_wall_time_s = Median(wall);
    s.median_settling_time_s = Median(settle);
    s.median_rebound_percent = Median(rebound);
    s.median_overshoot_percent = Median(overshoot);
    s.median_comfort_aw = Median(comfort);
    out.summary.push_back(s);
  }
  RunFrontBench(pr, options, &out);
  return out;
}

void RunFrontBench(const Problem& pr, const MethodBenchOptions& options, MethodBenchResult* out) {
  for (const auto& d : pr.designs) {
    if (!d.pareto) continue;
    if (options.stop && options.stop->load()) return;
    const ParetoSpec& base = *d.pareto;
    const Eigen::MatrixXd K0 =
        base.tune.start == "given" ? base.tune.start_K : ComputeDesign(pr, *pr.FindDesign(base.tune.start)).K;
    std::vector<FrontRun> runs;
    for (int s = 1; s <= options.seeds; ++s) {
      ParetoSpec spec = base;
      spec.algorithm = ParetoAlgorithm::kNsga2;
      spec.tune.seed = static_cast<std::uint64_t>(s);
      spec.generations = static_cast<int>(std::max<long>(1, options.budget / spec.population - 1));
      runs.push_back({d.name, spec.algorithm, spec.tune.seed, tune::RunPareto(pr, spec, K0, options.stop)});
    }
    if (base.objectives.size() == 2) {
      ParetoSpec spec = base;
      spec.algorithm = ParetoAlgorithm::kEpsilonConstraint;
      spec.tune.max_evaluations = std::max<long>(1, options.budget / (spec.points + 2));
      runs.push_back({d.name, spec.algorithm, spec.tune.seed, tune::RunPareto(pr, spec, K0, options.stop)});
    }
    // One reference point for every run of this design.
    std::vector<double> ref = base.reference_point;
    if (ref.empty()) {
      const size_t nm = base.objectives.size();
      std::vector<double> lo(nm, INFINITY), hi(nm, -INFINITY);
      for (const auto& r : runs)
        for (const auto& p : r.front.points)
          for (size_t k = 0; k < nm; ++k) {
            lo[k] = std::min(lo[k], p.f[k]);
            hi[k] = std::max(hi[k], p.f[k]);
          }
      for (size_t k = 0; k < nm && std::isfinite(hi[k]); ++k)
        ref.push_back(hi[k] + (hi[k] > lo[k] ? 0.1 * (hi[k] - lo[k]) : 0.1 * std::abs(hi[k]) + 1e-12));
    }
    for (auto& r : runs) {
      std::vector<std::vector<double>> f;
      for (const auto& p : r.front.points) f.push_back(p.f);
      r.hypervolume = ref.size() == base.objectives.size() ? tune::Hypervolume(f, ref) : 0.0;
    }
    for (ParetoAlgorithm a : {ParetoAlgorithm::kNsga2, ParetoAlgorithm::kEpsilonConstraint}) {
      FrontSummary sm;
      sm.design = d.name;
      sm.algorithm = a;
      std::vector<double> hv, pts, ev, wall;
      for (const auto& r : runs) {
        if (r.algorithm != a) continue;
        ++sm.runs;
        hv.push_back(r.hypervolume);
        pts.push_back(static_cast<double>(r.front.points.size()));
        ev.push_back(static_cast<double>(r.front.evaluations));
        wall.push_back(r.front.wall_time_s);
      }
      if (!sm.runs) continue;
      sm.median_hypervolume = Median(hv);
      sm.min_hypervolume = *std::min_element(hv.begin(), hv.end());
      sm.max_hypervolume = *std::max_element(hv.begin(), hv.end());
      sm.median_points = Median(pts);
      sm.median_evaluations = Median(ev);
      sm.median_wall_time_s = Median(wall);
      out->front_summary.push_back(sm);
    }
    out->front_reference_points[d.name] = ref;
    for (auto& r : runs) out->front_runs.push_back(std::move(r));
  }
}

}  // namespace gaintune::bench
