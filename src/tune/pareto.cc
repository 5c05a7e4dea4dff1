#include "gaintune/tune/pareto.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include <pagmo/algorithm.hpp>
#include <pagmo/algorithms/nsga2.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>
#include <pagmo/utils/hypervolume.hpp>

#include "gaintune/tune/objective.h"
#include "gaintune/tune/tuner.h"

namespace gaintune::tune {
namespace {

// The problem whose objective terms are the front's metrics (weights 1): an Objective on it
// reports each metric as a term value.
Problem MetricsProblem(const Problem& problem, const std::vector<MetricRef>& metrics) {
  Problem p = problem;
  p.requirements.objective.clear();
  for (const auto& m : metrics) p.requirements.objective.push_back({m, 1.0});
  p.requirements.minmax = false;
  p.requirements.fixed_penalty.reset();
  return p;
}

// f_i of an evaluation: the term values, or over variants each term's worst / mean.
std::vector<double> MetricValues(const CandidateValue& v, VariantAggregate over) {
  if (v.variants.empty()) return v.term_values;
  const size_t n = v.variants.front().term_values.size();
  std::vector<double> f(n, over == VariantAggregate::kWorst ? -INFINITY : 0.0);
  for (const auto& part : v.variants)
    for (size_t i = 0; i < n; ++i) {
      const double x = part.term_values[i];
      if (over == VariantAggregate::kWorst) f[i] = std::isnan(x) ? NAN : std::max(f[i], x);
      else f[i] += x / static_cast<double>(v.variants.size());
    }
  return f;
}

bool AllFinite(const std::vector<double>& f) {
  return std::all_of(f.begin(), f.end(), [](double x) { return std::isfinite(x); });
}

// Evaluations of gains, with the archive of every feasible point seen.
class Evaluations {
 public:
  Evaluations(const Problem& problem, const std::vector<MetricRef>& metrics, const Eigen::MatrixXd& K0,
              const std::atomic<bool>* stop)
      : problem_(MetricsProblem(problem, metrics)), objective_(problem_), K0_(K0),
        free_(FreeGainEntries(K0)), stop_(stop) {}

  std::vector<double> Fitness(const double* x) {
    const Eigen::MatrixXd K = GainFromScaled(K0_, free_, x);
    ++evaluations_;
    if (stopped()) return std::vector<double>(problem_.requirements.objective.size(), kInfeasiblePenalty);
    CandidateValue v = objective_.Evaluate(K);
    std::vector<double> f = MetricValues(v, problem_.requirements.over_variants);
    if (v.feasible && AllFinite(f)) {
      archive_.push_back({K, f, std::move(v)});
      return f;
    }
    const double excess = 1 + std::min(std::max(v.max_violation(), 0.0), 1e6);
    for (double& fi : f) fi = kInfeasiblePenalty * excess;
    return f;
  }
  bool stopped() const { return stop_ && stop_->load(); }
  size_t dimension() const { return free_.size(); }
  long evaluations() const { return evaluations_; }
  std::vector<ParetoPoint>& archive() { return archive_; }

 private:
  Problem problem_;
  Objective objective_;
  Eigen::MatrixXd K0_;
  std::vector<int> free_;
  const std::atomic<bool>* stop_;
  long evaluations_ = 0;
  std::vector<ParetoPoint> archive_;
};

// pagmo's user-defined problem: copies share the one evaluation state (pagmo copies problems;
// NSGA-II without a batch evaluator calls fitness from the evolving thread only).
struct GainProblem {
  std::shared_ptr<Evaluations> ev;
  double bound = 0;
  pagmo::vector_double::size_type nobj = 2;
  pagmo::vector_double fitness(const pagmo::vector_double& x) const { return ev->Fitness(x.data()); }
  std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    return {pagmo::vector_double(ev->dimension(), -bound), pagmo::vector_double(ev->dimension(), bound)};
  }
  pagmo::vector_double::size_type get_nobj() const { return nobj; }
  std::string get_name() const { return "gaintune gain front"; }
};

void RunNsga2(const ParetoSpec& spec, const std::shared_ptr<Evaluations>& ev, ParetoFront* out) {
  GainProblem udp{ev, std::log(spec.tune.bound_factor), spec.objectives.size()};
  pagmo::problem prob{udp};
  // pagmo's seeds are 32-bit: the low word of the design's seed, the population's one after.
  const auto seed = static_cast<unsigned>(spec.tune.seed & 0xffffffffu);
  pagmo::population pop{prob, static_cast<pagmo::population::size_type>(spec.population), seed};
  pop.set_x(0, pagmo::vector_double(ev->dimension(), 0.0));  // the start gain itself
  // One generation per evolve call on one algorithm object (its generator carries on), so that a
  // stop request ends the run between generations.
  pagmo::algorithm algo{pagmo::nsga2(1u, 0.95, 10., 1.0 / std::max<double>(1.0, static_cast<double>(ev->dimension())),
                                     50., seed + 1u)};
  for (int g = 0; g < spec.generations && !ev->stopped(); ++g) pop = algo.evolve(pop);
  out->interrupted = ev->stopped();
}

// x of a gain K (the tuners' variables against K0); K has K0's signs and zeros.
std::vector<double> ScaledOf(const Eigen::MatrixXd& K, const Eigen::MatrixXd& K0) {
  std::vector<double> x;
  for (int i : FreeGainEntries(K0)) x.push_back(std::log(K.data()[i] / K0.data()[i]));
  return x;
}

void RunEpsilonConstraint(const Problem& problem, const ParetoSpec& spec, const Eigen::MatrixXd& K0,
                          const std::atomic<bool>* stop, ParetoFront* out) {
  const MetricRef f1 = spec.objectives[0], f2 = spec.objectives[1];
  Evaluations judge(problem, spec.objectives, K0, stop);  // the front's metrics of each run's result
  // min `minimise` subject to `bounded` <= bound (when given), from K0 or warm-started.
  auto run = [&](const MetricRef& minimise, const MetricRef& bounded, std::optional<double> bound,
                 const Eigen::MatrixXd* warm, bool record) {
    Problem p = MetricsProblem(problem, {minimise});
    if (bound) {
      ConstraintSpec c;
      c.ref = bounded;
      c.bound = *bound;
      p.requirements.constraints.push_back(c);
    }
    Objective objective(p);
    TuneSpec t = spec.tune;
    t.starts = 1;
    std::optional<TunerCheckpoint> ck;
    if (warm) {
      ck.emplace();
      ck->x = ScaledOf(*warm, K0);
      ck->K = *warm;
      ck->seed = t.seed;
    }
    const TuneResult r = RunTuner(objective, t, K0, {}, stop, ck ? &*ck : nullptr);
    out->evaluations += r.evaluations;
    if (record) {
      const std::vector<double> x = ScaledOf(r.K, K0);
      judge.Fitness(x.data());  // enters the archive when feasible
    }
    return r;
  };
  // Anchors, lexicographic: min f1, then min f2 holding f1 at that minimum (a plain min f1 may
  // leave f2 anywhere on a flat stretch: a weakly dominated point); the same the other way.
  // The bound of the second, lexicographic run: the first run's optimum, when it found a
  // feasible point with that metric defined (else the second run is unbounded in it).
  auto optimum = [](const TuneResult& r) -> std::optional<double> {
    if (!r.feasible || r.value.term_values.empty() || !std::isfinite(r.value.term_values[0])) return std::nullopt;
    return r.value.term_values[0];
  };
  const TuneResult a0 = run(f1, f2, std::nullopt, nullptr, false);
  const TuneResult a = run(f2, f1, optimum(a0), &a0.K, true);
  const TuneResult b0 = run(f2, f1, std::nullopt, nullptr, false);
  const TuneResult b = run(f1, f2, optimum(b0), &b0.K, true);
  if (judge.archive().size() < 2) {
    out->ok = false;
    out->status = "an anchor run found no feasible point (min " + f1.Label() + ": " + a.status + "; min " +
                  f2.Label() + ": " + b.status + ")";
    for (auto& p : judge.archive()) out->points.push_back(p);
    out->evaluations += judge.evaluations();
    return;
  }
  const double hi = judge.archive().front().f[1], lo = judge.archive().back().f[1];
  Eigen::MatrixXd warm = a.K;
  for (int k = 1; k + 1 < spec.points && !(stop && stop->load()); ++k) {
    const double eps = hi - (hi - lo) * k / (spec.points - 1);
    const TuneResult r = run(f1, f2, eps, &warm, true);
    if (r.feasible) warm = r.K;
  }
  out->interrupted = stop && stop->load();
  out->evaluations += judge.evaluations();
  out->feasible_evaluations = static_cast<long>(judge.archive().size());
  for (auto& p : judge.archive()) out->points.push_back(std::move(p));
}

}  // namespace

std::vector<size_t> NonDominated(const std::vector<std::vector<double>>& f) {
  std::vector<size_t> keep;
  for (size_t i = 0; i < f.size(); ++i) {
    bool dominated = false;
    for (size_t j = 0; j < f.size() && !dominated; ++j) {
      if (i == j) continue;
      bool no_worse = true, better = false;
      for (size_t k = 0; k < f[i].size(); ++k) {
        if (f[j][k] > f[i][k]) no_worse = false;
        if (f[j][k] < f[i][k]) better = true;
      }
      // j dominates i, or j is the same point seen earlier.
      dominated = no_worse && (better || j < i);
    }
    if (!dominated) keep.push_back(i);
  }
  return keep;
}

double Hypervolume(const std::vector<std::vector<double>>& points, const std::vector<double>& ref) {
  std::vector<pagmo::vector_double> inside;
  for (const auto& p : points) {
    bool ok = p.size() == ref.size();
    for (size_t k = 0; ok && k < p.size(); ++k) ok = p[k] < ref[k];
    if (ok) inside.push_back(p);
  }
  if (inside.empty()) return 0.0;
  return pagmo::hypervolume(inside, true).compute(ref);
}

ParetoFront RunPareto(const Problem& problem, const ParetoSpec& spec, const Eigen::MatrixXd& K0,
                      const std::atomic<bool>* stop) {
  const auto t0 = std::chrono::steady_clock::now();
  if (spec.objectives.size() < 2 || spec.objectives.size() > 3)
    throw std::invalid_argument("RunPareto: a front needs 2 or 3 metrics");
  if (spec.algorithm == ParetoAlgorithm::kEpsilonConstraint && spec.objectives.size() != 2)
    throw std::invalid_argument("RunPareto: epsilon_constraint sweeps two metrics");
  if (FreeGainEntries(K0).empty()) throw std::invalid_argument("RunPareto: the start gain is zero (nothing to scale)");
  ParetoFront out;
  out.algorithm = spec.algorithm;
  for (const auto& m : spec.objectives) out.metrics.push_back(m.Label());
  for (const auto& c : problem.requirements.constraints) out.constraints.push_back(c.ref.Label());
  std::vector<ParetoPoint> candidates;
  try {
    if (spec.algorithm == ParetoAlgorithm::kNsga2) {
      auto ev = std::make_shared<Evaluations>(problem, spec.objectives, K0, stop);
      RunNsga2(spec, ev, &out);
      out.evaluations = ev->evaluations();
      out.feasible_evaluations = static_cast<long>(ev->archive().size());
      candidates = std::move(ev->archive());
    } else {
      RunEpsilonConstraint(problem, spec, K0, stop, &out);
      candidates = std::move(out.points);
      out.points.clear();
    }
  } catch (const std::exception& e) {
    out.ok = false;
    out.status = std::string("failed: ") + e.what();
  }
  std::vector<std::vector<double>> f;
  for (const auto& c : candidates) f.push_back(c.f);
  for (size_t i : NonDominated(f)) out.points.push_back(std::move(candidates[i]));
  std::sort(out.points.begin(), out.points.end(), [](const ParetoPoint& a, const ParetoPoint& b) { return a.f < b.f; });
  const size_t nm = spec.objectives.size();
  if (!out.points.empty()) {
    std::vector<double> ideal(nm, INFINITY), nadir(nm, -INFINITY);
    for (const auto& p : out.points)
      for (size_t k = 0; k < nm; ++k) {
        ideal[k] = std::min(ideal[k], p.f[k]);
        nadir[k] = std::max(nadir[k], p.f[k]);
      }
    out.reference_point = spec.reference_point;
    if (out.reference_point.empty())
      for (size_t k = 0; k < nm; ++k) {
        const double range = nadir[k] - ideal[k];
        out.reference_point.push_back(nadir[k] + (range > 0 ? 0.1 * range : 0.1 * std::abs(nadir[k]) + 1e-12));
      }
    std::vector<std::vector<double>> pf;
    for (const auto& p : out.points) pf.push_back(p.f);
    out.hypervolume = Hypervolume(pf, out.reference_point);
    double best = INFINITY;
    for (size_t i = 0; i < out.points.size(); ++i) {
      double d2 = 0;
      for (size_t k = 0; k < nm; ++k) {
        const double range = nadir[k] - ideal[k];
        const double z = range > 0 ? (out.points[i].f[k] - ideal[k]) / range : 0.0;
        d2 += z * z;
      }
      if (d2 < best) {
        best = d2;
        out.chosen = static_cast<int>(i);
      }
    }
  } else if (out.ok) {
    out.ok = false;
    out.status = "no feasible point found";
  }
  if (out.ok) out.status = out.interrupted ? "interrupted" : "ok";
  out.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace gaintune::tune
