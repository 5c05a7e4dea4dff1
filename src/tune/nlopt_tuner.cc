#include <chrono>
#include <cmath>
#include <random>
#include <stdexcept>

#include <nlopt.hpp>

#include "gaintune/core/vocabulary.h"
#include "gaintune/tune/ipopt_tuner.h"
#include "gaintune/tune/tuner.h"

namespace gaintune::tune {
namespace {

nlopt::algorithm NloptOf(Algorithm a) {
  switch (a) {
    case Algorithm::kLnCobyla: return nlopt::LN_COBYLA;
    case Algorithm::kLnBobyqa: return nlopt::LN_BOBYQA;
    case Algorithm::kLnSbplx: return nlopt::LN_SBPLX;
    case Algorithm::kLnNelderMead: return nlopt::LN_NELDERMEAD;
    case Algorithm::kGnCrs2Lm: return nlopt::GN_CRS2_LM;
    case Algorithm::kGnIsres: return nlopt::GN_ISRES;
    case Algorithm::kGnDirectL: return nlopt::GN_DIRECT_L;
    case Algorithm::kGnEsch: return nlopt::GN_ESCH;
    case Algorithm::kGMlslLds: return nlopt::G_MLSL_LDS;
    case Algorithm::kGtNelderMead:
    case Algorithm::kIpopt: break;
  }
  throw std::invalid_argument("RunTuner: " + std::string(ToString(a)) + " is not an NLopt algorithm");
}

const char* ResultText(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "stopval reached";
    case nlopt::FTOL_REACHED: return "ftol_rel reached";
    case nlopt::XTOL_REACHED: return "xtol_rel reached";
    case nlopt::MAXEVAL_REACHED: return "max_evaluations reached";
    case nlopt::MAXTIME_REACHED: return "max_wall_time_s reached";
    default: return "stopped";
  }
}

// The state shared by the objective and constraint callbacks. NLopt calls them with the same x
// one after the other; the candidate is evaluated once and cached.
struct Run {
  Objective* objective = nullptr;
  long simulations_at_start = 0;  // the objective may be shared by several tuners
  const TuneSpec* spec = nullptr;
  Eigen::MatrixXd K0;
  std::vector<int> free_index;
  TuneResult* result = nullptr;
  const ProgressFn* progress = nullptr;
  const std::atomic<bool>* stop = nullptr;
  nlopt::opt* outer = nullptr;
  std::vector<double> last_x;
  CandidateValue last;
  bool have_best = false;
  double best_key = INFINITY;  // feasible objective, or kUnstablePenalty*10 + violation
  std::chrono::steady_clock::time_point start;
  double wall_time_before = 0;  // a resumed run: the checkpoint's wall time
  bool time_up = false;         // the wall-time limit reached (checked at every evaluation)
  double wall_limit_s = INFINITY;  // max_wall_time_s, or its share of one start (StartWallTime)
  int start_index = 0;

  bool Stopped() const { return time_up || (stop && stop->load()); }

  const CandidateValue& At(const double* x, unsigned n) {
    if (last_x.size() == n && std::equal(last_x.begin(), last_x.end(), x)) return last;
    last_x.assign(x, x + n);
    const Eigen::MatrixXd K = GainFromScaled(K0, free_index, x);
    last = objective->Evaluate(K);
    TuneResult& r = *result;
    ++r.evaluations;
    r.simulations = objective->simulations() - simulations_at_start;
    // Ranking: any feasible point beats any infeasible one; infeasible points by violation.
    const double key = last.feasible ? last.objective : 1e12 + std::max(last.max_violation(), 0.0) + 1e-9 * last.objective;
    if (!have_best || key < best_key) {
      have_best = true;
      best_key = key;
      r.K = K;
      r.value = last;
      r.feasible = last.feasible;
      r.best_x = last_x;
    }
    r.start_index = start_index;
    r.history.push_back({r.evaluations, r.value.objective, r.feasible});
    for (const std::string e : {"exact", "cvode", "discrete"})
      if (last.engines.find(e) != std::string::npos &&
          std::find(r.engines_used.begin(), r.engines_used.end(), e) == r.engines_used.end())
        r.engines_used.push_back(e);
    r.wall_time_s = wall_time_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (r.wall_time_s >= wall_limit_s) time_up = true;
    if (*progress) (*progress)(r);
    if (stop && stop->load()) r.interrupted = true;
    if (Stopped() && outer) outer->force_stop();
    return last;
  }

  static double F(unsigned n, const double* x, double* grad, void* data) {
    auto* self = static_cast<Run*>(data);
    (void)grad;  // derivative-free algorithms only
    return self->At(x, n).objective;
  }

  static void G(unsigned m, double* out, unsigned n, const double* x, double* grad, void* data) {
    auto* self = static_cast<Run*>(data);
    (void)grad;
    const CandidateValue& v = self->At(x, n);
    for (unsigned j = 0; j < m; ++j) out[j] = v.violations[j];
  }
};

// The textbook Nelder-Mead simplex method in the standard form of Lagarias, Reeds, Wright and
// Wright, SIAM J. Optim. 9 (1998) 112-147: reflection 1, expansion 2, contraction 1/2 (outside
// and inside), shrink 1/2; the initial simplex x0 and x0 + step e_i. This is the variant SciPy's
// minimize(method='Nelder-Mead') documents (NLopt's LN_NELDERMEAD differs in its restarts and
// tests), so a run on the peers' objective compares like with like. Points are clamped to the
// bounds. Minimises the tuner's ranking key: the objective of a feasible point, else a large
// constant plus the worst violation (constraints as an extreme barrier).
std::string StandardNelderMead(Run& run, std::vector<double> x0, const std::vector<double>& lo,
                               const std::vector<double>& hi, double step, long budget, double xtol,
                               double ftol_rel) {
  const size_t n = x0.size();
  const long start = run.result->evaluations;
  auto used = [&]() { return run.result->evaluations - start; };
  auto f = [&](std::vector<double>& x) {
    for (size_t i = 0; i < n; ++i) x[i] = std::clamp(x[i], lo[i], hi[i]);
    run.last_x.clear();  // every call is an evaluation (a repeated point too), so budgets end
    const CandidateValue& v = run.At(x.data(), static_cast<unsigned>(n));
    return v.feasible ? v.objective : 1e12 + std::max(v.max_violation(), 0.0) + 1e-9 * v.objective;
  };
  auto stopped = [&]() { return run.Stopped(); };
  std::vector<std::vector<double>> sim(n + 1, x0);
  std::vector<double> fs(n + 1);
  fs[0] = f(sim[0]);
  for (size_t i = 0; i < n && used() < budget && !stopped(); ++i) {
    sim[i + 1][i] += step;
    fs[i + 1] = f(sim[i + 1]);
  }
  if (used() < static_cast<long>(n) + 1) {
    if (stopped()) return run.time_up && !run.result->interrupted ? "max_wall_time_s reached" : "interrupted";
    return "max_evaluations reached";
  }
  std::vector<size_t> order(n + 1);
  std::vector<double> xbar(n), xr(n), xe(n), xc(n), f2(n + 1);
  std::vector<std::vector<double>> s2(n + 1);  // reordering buffers: the vertices move, none is copied
  while (true) {
    for (size_t i = 0; i <= n; ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return fs[a] < fs[b]; });
    for (size_t i = 0; i <= n; ++i) {
      s2[i].swap(sim[order[i]]);
      f2[i] = fs[order[i]];
    }
    sim.swap(s2);
    fs.swap(f2);
    if (stopped()) return run.time_up && !run.result->interrupted ? "max_wall_time_s reached" : "interrupted";
    double dx = 0, df = 0;
    for (size_t i = 1; i <= n; ++i) {
      df = std::max(df, std::abs(fs[i] - fs[0]));
      for (size_t j = 0; j < n; ++j) dx = std::max(dx, std::abs(sim[i][j] - sim[0][j]));
    }
    if (dx <= xtol && df <= ftol_rel * std::abs(fs[0])) return "xtol_rel and ftol_rel reached";
    if (used() >= budget) return "max_evaluations reached";
    for (size_t j = 0; j < n; ++j) {
      double c = 0;
      for (size_t i = 0; i < n; ++i) c += sim[i][j];
      xbar[j] = c / static_cast<double>(n);
    }
    const std::vector<double>& xw = sim[n];
    for (size_t j = 0; j < n; ++j) xr[j] = 2 * xbar[j] - xw[j];
    const double fr = f(xr);
    bool shrink = false;
    if (fr < fs[0]) {
      if (used() >= budget) { sim[n] = xr; fs[n] = fr; continue; }
      for (size_t j = 0; j < n; ++j) xe[j] = 3 * xbar[j] - 2 * xw[j];
      const double fe = f(xe);
      if (fe < fr) { sim[n] = xe; fs[n] = fe; } else { sim[n] = xr; fs[n] = fr; }
    } else if (fr < fs[n - 1]) {
      sim[n] = xr;
      fs[n] = fr;
    } else if (used() >= budget) {
      continue;
    } else if (fr < fs[n]) {
      for (size_t j = 0; j < n; ++j) xc[j] = 1.5 * xbar[j] - 0.5 * xw[j];  // outside contraction
      const double fc = f(xc);
      if (fc <= fr) { sim[n] = xc; fs[n] = fc; } else { shrink = true; }
    } else {
      for (size_t j = 0; j < n; ++j) xc[j] = 0.5 * xbar[j] + 0.5 * xw[j];  // inside contraction
      const double fc = f(xc);
      if (fc < fs[n]) { sim[n] = xc; fs[n] = fc; } else { shrink = true; }
    }
    if (shrink)
      for (size_t i = 1; i <= n && used() < budget && !stopped(); ++i) {
        for (size_t j = 0; j < n; ++j) sim[i][j] = sim[0][j] + 0.5 * (sim[i][j] - sim[0][j]);
        fs[i] = f(sim[i]);
      }
  }
}

}  // namespace

std::vector<int> FreeGainEntries(const Eigen::MatrixXd& K0) {
  std::vector<int> idx;
  for (Eigen::Index k = 0; k < K0.size(); ++k)
    if (K0.data()[k] != 0) idx.push_back(static_cast<int>(k));
  return idx;
}

Eigen::MatrixXd GainFromScaled(const Eigen::MatrixXd& K0, const std::vector<int>& free_index, const double* x) {
  Eigen::MatrixXd K = K0;
  for (size_t i = 0; i < free_index.size(); ++i) K.data()[free_index[i]] = K0.data()[free_index[i]] * std::exp(x[i]);
  return K;
}

TunerCheckpoint TuneResult::Checkpoint(std::uint64_t seed, bool ended) const {
  TunerCheckpoint c;
  c.x = best_x;
  c.K = K;
  c.evaluations = evaluations;
  c.wall_time_s = wall_time_s;
  c.start_index = start_index;
  c.seed = seed;
  c.best_objective = value.objective;
  c.feasible = feasible;
  c.finished = ended && !interrupted;
  c.status = status;
  c.algorithm = algorithm;
  c.simulations = simulations;
  c.engines_used = engines_used;
  return c;
}

namespace {

// A multi-start run resumed at start s: the starts before s are represented by the checkpoint's
// best point, evaluated once, with the checkpoint's evaluations and wall time.
TuneResult CheckpointPart(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0,
                          const TunerCheckpoint& ck) {
  TuneResult r;
  r.algorithm = ck.algorithm.empty() ? spec.algorithm : ck.algorithm;
  const long simulations_before = objective.simulations();
  r.K = GainFromScaled(K0, FreeGainEntries(K0), ck.x.data());
  r.value = objective.Evaluate(r.K);
  r.feasible = r.value.feasible;
  r.status = ck.status;
  r.evaluations = ck.evaluations;
  r.simulations = ck.simulations + (objective.simulations() - simulations_before);
  r.wall_time_s = ck.wall_time_s;
  r.starts = spec.starts;
  r.start_index = ck.start_index;
  r.best_x = ck.x;
  r.engines_used = ck.engines_used;
  r.history.push_back({r.evaluations, r.value.objective, r.feasible});
  return r;
}

// A resume of a run that had already ended: its best point evaluated once, reported with the
// checkpoint's stop reason, counts and wall time; nothing is optimised.
TuneResult ResultOfFinishedRun(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0,
                               const TunerCheckpoint& ck) {
  TuneResult r;
  r.algorithm = ck.algorithm.empty() ? spec.algorithm : ck.algorithm;
  r.K = K0;
  r.resumed_from = ck;
  const std::vector<int> free_index = FreeGainEntries(K0);
  if (ck.x.size() != free_index.size() || ck.seed != spec.seed) {
    r.ok = false;
    r.status = "failed: the finished run's checkpoint does not fit this run (" + std::to_string(ck.x.size()) +
               " variables, seed " + std::to_string(ck.seed) + "; the run has " + std::to_string(free_index.size()) +
               ", seed " + std::to_string(spec.seed) + ")";
    return r;
  }
  r = CheckpointPart(objective, spec, K0, ck);
  r.resumed_from = ck;
  r.ok = ck.status.rfind("failed", 0) != 0;
  return r;
}

}  // namespace

namespace {

// The tuner's ranking of a candidate: any feasible point beats any infeasible one; infeasible
// points by violation (the Run's key; MergeStarts picks the best start by it).
double RankingKey(const CandidateValue& v) {
  return v.feasible ? v.objective : 1e12 + std::max(v.max_violation(), 0.0) + 1e-9 * v.objective;
}

// The checks every NLopt run makes before it optimises: a failed result, or nullopt.
std::optional<TuneResult> RefusedRun(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0,
                                     const TunerCheckpoint* resume) {
  TuneResult result;
  result.algorithm = spec.algorithm;
  result.K = K0;
  result.starts = spec.starts;
  const std::optional<Algorithm> algorithm = TryParse<Algorithm>(spec.algorithm);
  if (!algorithm) {
    result.ok = false;
    result.status = "failed: unknown " + std::string(VocabularyKind<Algorithm>()) + " '" + spec.algorithm +
                    "' (valid: " + ValidNames<Algorithm>() + ")";
    return result;
  }
  const unsigned n = static_cast<unsigned>(FreeGainEntries(K0).size());
  if (n == 0) {
    result.ok = false;
    result.status = "failed: the start gain is zero everywhere; logarithmic scaling needs a non-zero start (use lqr or place)";
    result.value = objective.Evaluate(K0);
    return result;
  }
  if (resume && (resume->x.size() != n || resume->seed != spec.seed || resume->start_index < 0 ||
                 resume->start_index >= spec.starts)) {
    result.ok = false;
    result.status = "failed: the checkpoint does not fit this run (" + std::to_string(resume->x.size()) +
                    " variables, seed " + std::to_string(resume->seed) + ", start " +
                    std::to_string(resume->start_index) + "; the run has " + std::to_string(n) + ", seed " +
                    std::to_string(spec.seed) + ", " + std::to_string(spec.starts) + " starts)";
    return result;
  }
  const std::optional<Algorithm> local = TryParse<Algorithm>(spec.local_algorithm);
  if (*algorithm != Algorithm::kIpopt && (!local || !Traits(*local).local_subsidiary)) {
    result.ok = false;
    result.status = "failed: local_algorithm '" + spec.local_algorithm + "' must be a local NLopt method";
    return result;
  }
  return std::nullopt;
}

// Start s of the run, on its own: its point (start 0: the start gain, x = 0; start s > 0: the
// s-th seeded log-uniform perturbation, replaying the draws of the starts before it), its budget
// and wall time, its NLopt seed. resume (a one-start run only): continue that checkpoint.
TuneResult RunStart(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0, int s,
                    const ProgressFn& progress, const std::atomic<bool>* stop, const TunerCheckpoint* resume) {
  TuneResult result;
  result.algorithm = spec.algorithm;
  result.K = K0;
  const Algorithm alg = *TryParse<Algorithm>(spec.algorithm);
  Run run;
  run.objective = &objective;
  run.simulations_at_start = objective.simulations();
  run.spec = &spec;
  run.K0 = K0;
  run.free_index = FreeGainEntries(K0);
  run.result = &result;
  run.progress = &progress;
  run.stop = stop;
  run.wall_limit_s = StartWallTime(spec);
  const long simulations_at_start = run.simulations_at_start;
  run.start = std::chrono::steady_clock::now();
  const unsigned n = static_cast<unsigned>(run.free_index.size());
  const unsigned m = static_cast<unsigned>(objective.num_constraints());
  const AlgorithmTraits traits = Traits(alg);
  const bool standard_nm = alg == Algorithm::kGtNelderMead;
  const Algorithm local = *TryParse<Algorithm>(spec.local_algorithm);
  const double bound = std::log(spec.bound_factor);
  const std::vector<double> lo(n, -bound), hi(n, bound);
  result.starts = spec.starts;
  result.start_index = s;
  run.start_index = s;
  // Start 0 is the start gain; the others are seeded log-uniform perturbations of it.
  std::vector<double> x(n, 0.0);
  std::mt19937_64 rng(spec.seed);
  for (int j = 1; j <= s; ++j)
    for (unsigned i = 0; i < n; ++i) {
      const double u = static_cast<double>(rng() >> 11) * 0x1.0p-53;  // portable uniform [0, 1)
      x[i] = std::clamp((2 * u - 1) * spec.start_spread, -bound, bound);
    }
  if (resume) {
    // Continue: the evaluations and wall time already used count against the budget; the best
    // point so far is evaluated again first (the same gain, bit for bit: the same x).
    result.resumed_from = *resume;
    result.evaluations = resume->evaluations;
    run.wall_time_before = resume->wall_time_s;
    run.At(resume->x.data(), n);
    run.last_x.clear();
    x = resume->x;
  }
  std::string status;
  const long remaining = StartBudget(spec, s) - result.evaluations;
  const double time_left = run.wall_limit_s - result.wall_time_s;
  if (remaining <= 0) {
    status = "max_evaluations reached";
  } else if (time_left <= 0 || run.time_up) {
    status = "max_wall_time_s reached";
  } else if (!result.interrupted) {
    const long budget = remaining;
    if (standard_nm) {
      status = StandardNelderMead(run, x, lo, hi, spec.initial_step.value_or(std::min(0.5, bound / 2)), budget,
                                  spec.xtol_rel, spec.ftol_rel);
      if (result.interrupted) status = "interrupted";
    } else {
      nlopt::srand(spec.seed + static_cast<unsigned long>(s));
      const bool wrap = !traits.native_constraints && m > 0;
      nlopt::opt inner(NloptOf(alg), n);
      nlopt::opt outer(wrap ? nlopt::AUGLAG : NloptOf(alg), n);
      nlopt::opt& opt = wrap ? outer : inner;
      run.outer = &opt;
      opt.set_lower_bounds(lo);
      opt.set_upper_bounds(hi);
      opt.set_min_objective(Run::F, &run);
      opt.set_maxeval(static_cast<int>(budget));
      opt.set_maxtime(time_left);
      opt.set_xtol_rel(spec.xtol_rel);
      opt.set_ftol_rel(spec.ftol_rel);
      if (m > 0) opt.add_inequality_mconstraint(Run::G, &run, std::vector<double>(m, kConstraintTolerance));
      if (!traits.global) opt.set_initial_step(std::vector<double>(n, spec.initial_step.value_or(std::min(0.5, bound / 2))));
      nlopt::opt local_opt(NloptOf(local), n);
      if (alg == Algorithm::kGMlslLds) {
        local_opt.set_xtol_rel(spec.xtol_rel);
        local_opt.set_ftol_rel(spec.ftol_rel);
        local_opt.set_maxeval(static_cast<int>(std::max(10L, budget / 10)));
        if (wrap) {
          inner.set_local_optimizer(local_opt);
        } else {
          opt.set_local_optimizer(local_opt);
        }
      }
      if (wrap) {
        inner.set_lower_bounds(lo);
        inner.set_upper_bounds(hi);
        inner.set_xtol_rel(spec.xtol_rel);
        inner.set_ftol_rel(spec.ftol_rel);
        inner.set_maxeval(static_cast<int>(budget));
        if (!traits.global) inner.set_initial_step(std::vector<double>(n, spec.initial_step.value_or(std::min(0.5, bound / 2))));
        outer.set_local_optimizer(inner);
        result.algorithm = "AUGLAG(" + spec.algorithm + ")";
      }
      double fopt = 0;
      try {
        const nlopt::result r = opt.optimize(x, fopt);
        status = ResultText(r);
      } catch (const nlopt::forced_stop&) {
        status = result.interrupted ? "interrupted" : "max_wall_time_s reached";
      } catch (const nlopt::roundoff_limited&) {
        status = "roundoff limited (the best point is kept)";
      } catch (const std::exception& e) {
        if (result.evaluations >= StartBudget(spec, s)) {
          status = "max_evaluations reached";
        } else {
          status = std::string("failed: ") + e.what();
          result.ok = false;
        }
      }
      run.outer = nullptr;
    }
  }
  result.status = status;
  result.simulations = objective.simulations() - simulations_at_start;
  result.wall_time_s = run.wall_time_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - run.start).count();
  return result;
}

}  // namespace

long StartBudget(const TuneSpec& spec, int start) {
  const long starts = std::max(1, spec.starts);
  return spec.max_evaluations / starts + (start < spec.max_evaluations % starts ? 1 : 0);
}

double StartWallTime(const TuneSpec& spec) { return spec.max_wall_time_s / std::max(1, spec.starts); }

TuneResult MergeStarts(const TuneSpec& spec, const std::vector<TuneResult>& parts, bool with_history) {
  TuneResult m;
  m.algorithm = spec.algorithm;
  m.starts = spec.starts;
  if (parts.empty()) {
    m.ok = false;
    m.status = "failed: no start ran";
    return m;
  }
  double best_key = INFINITY;
  const TuneResult* best = nullptr;
  // The history's running best: feasible beats infeasible, then the lower objective.
  bool h_have = false, h_feasible = false;
  double h_objective = 0;
  for (const TuneResult& p : parts) {
    if (!p.best_x.empty() || p.evaluations > 0) {
      const double key = RankingKey(p.value);
      if (!best || key < best_key) {
        best = &p;
        best_key = key;
      }
    }
    if (with_history)
      for (const HistoryPoint& h : p.history) {
        if (!h_have || (h.feasible && !h_feasible) || (h.feasible == h_feasible && h.best_objective < h_objective)) {
          h_have = true;
          h_feasible = h.feasible;
          h_objective = h.best_objective;
        }
        m.history.push_back({m.evaluations + h.evaluation, h_objective, h_feasible});
      }
    m.evaluations += p.evaluations;
    m.simulations += p.simulations;
    m.wall_time_s += p.wall_time_s;
    m.ok = m.ok && p.ok;
    m.interrupted = m.interrupted || p.interrupted;
    for (const std::string& e : p.engines_used)
      if (std::find(m.engines_used.begin(), m.engines_used.end(), e) == m.engines_used.end()) m.engines_used.push_back(e);
  }
  if (!best) best = &parts.front();
  m.K = best->K;
  m.value = best->value;
  m.feasible = best->feasible;
  m.best_x = best->best_x;
  m.algorithm = parts.back().algorithm;
  m.start_index = parts.back().start_index;
  m.resumed_from = parts.front().resumed_from;
  const std::string& last = parts.back().status;
  m.status = spec.starts > 1 ? last + " (last of " + std::to_string(spec.starts) + " starts)" : last;
  if (!m.ok)
    for (const TuneResult& p : parts)
      if (!p.ok) m.status = p.status;  // the failure, not the last start's status
  return m;
}

TuneResult RunTunerStart(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0, int start,
                         const ProgressFn& progress, const std::atomic<bool>* stop) {
  if (TryParse<Algorithm>(spec.algorithm) == Algorithm::kIpopt) return RunIpopt(objective, spec, K0, progress, stop, nullptr);
  if (auto refused = RefusedRun(objective, spec, K0, nullptr)) return *refused;
  if (start < 0 || start >= spec.starts) {
    TuneResult r;
    r.algorithm = spec.algorithm;
    r.K = K0;
    r.ok = false;
    r.status = "failed: start " + std::to_string(start) + " of a run with " + std::to_string(spec.starts) + " starts";
    return r;
  }
  return RunStart(objective, spec, K0, start, progress, stop, nullptr);
}

TuneResult RunTuner(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0,
                    const ProgressFn& progress, const std::atomic<bool>* stop, const TunerCheckpoint* resume) {
  if (resume && resume->finished) return ResultOfFinishedRun(objective, spec, K0, *resume);
  if (TryParse<Algorithm>(spec.algorithm) == Algorithm::kIpopt) return RunIpopt(objective, spec, K0, progress, stop, resume);
  if (auto refused = RefusedRun(objective, spec, K0, resume)) return *refused;
  if (spec.starts <= 1) return RunStart(objective, spec, K0, 0, progress, stop, resume);
  // Independent starts (each its own budget, wall time and seed), merged in start order: the
  // same result as the starts run as separate tasks (job/tasks.h) and merged.
  std::vector<TuneResult> parts;
  int first = 0;
  if (resume) {
    parts.push_back(CheckpointPart(objective, spec, K0, *resume));
    parts.back().resumed_from = *resume;
    first = resume->start_index;  // the interrupted start runs again from its own point
  }
  for (int s = first; s < spec.starts; ++s) {
    if (stop && stop->load()) break;
    const TuneResult prefix = MergeStarts(spec, parts, false);
    const ProgressFn view = [&](const TuneResult& r) {
      if (!progress) return;
      std::vector<TuneResult> now;
      if (!parts.empty()) now.push_back(prefix);
      now.push_back(r);
      progress(MergeStarts(spec, now, false));
    };
    parts.push_back(RunStart(objective, spec, K0, s, view, stop, nullptr));
    if (parts.back().interrupted) break;
  }
  return MergeStarts(spec, parts, true);
}
}  // namespace gaintune::tune
