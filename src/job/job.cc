#include "gaintune/job/job.h"

#include "core/parallel.h"
#include "gaintune/core/variants.h"
#include "gaintune/tune/pareto.h"
#include "gaintune/tune/robustness.h"
#include <algorithm>
#include <functional>

#include <chrono>
#include <thread>
#include <mutex>
#include <atomic>
#include <cmath>
#include <complex>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>

#include "gaintune/bench/bench_report.h"
#include "gaintune/bench/method_bench.h"
#include "gaintune/bench/micro.h"
#include "gaintune/core/designs.h"
#include "gaintune/export/c_codegen.h"
#include "gaintune/export/sampled_loop.h"
#include "gaintune/io/plots.h"
#include "gaintune/io/report.h"
#include "gaintune/tune/objective.h"

namespace gaintune {

template <>
const std::vector<VocabularyEntry<job::JobKind>>& VocabularyTable<job::JobKind>() {
  static const std::vector<VocabularyEntry<job::JobKind>> t = {
      {job::JobKind::kSimulate, "simulate", "closed-form designs on every scenario: simulation.json, CSV, plots"},
      {job::JobKind::kTune, "tune", "closed-form designs and tuners, requirements checked: result.json, CSV, plots"},
      {job::JobKind::kBench, "bench", "tuning methods under one budget, kernels timed: bench.json, bench.md"},
      {job::JobKind::kExport, "export", "one design as C99 firmware with test vectors"},
  };
  return t;
}
template <>
const char* VocabularyKind<job::JobKind>() {
  return "command";
}
template <>
const std::vector<VocabularyEntry<job::JobStatus>>& VocabularyTable<job::JobStatus>() {
  static const std::vector<VocabularyEntry<job::JobStatus>> t = {
      {job::JobStatus::kSucceeded, "succeeded", "finished; its artifacts are written"},
      {job::JobStatus::kCancelled, "cancelled", "stopped by a cancel; nothing written (or a checkpoint)"},
      {job::JobStatus::kCheckFailed, "check_failed", "export: the sampled loop is unstable, or --strict and it failed its check"},
      {job::JobStatus::kFailed, "failed", "a failure after the start; the message says what"},
  };
  return t;
}
template <>
const char* VocabularyKind<job::JobStatus>() {
  return "job status";
}
template <>
const std::vector<VocabularyEntry<job::EventKind>>& VocabularyTable<job::EventKind>() {
  static const std::vector<VocabularyEntry<job::EventKind>> t = {
      {job::EventKind::kJobStarted, "job_started", "the job began"},
      {job::EventKind::kDesignStarted, "design_started", "a design began (computed, tuned or exported)"},
      {job::EventKind::kTunerProgress, "tuner_progress", "a tuner's evaluations so far and its best objective"},
      {job::EventKind::kDesignFinished, "design_finished", "a design is done: objective and feasibility"},
      {job::EventKind::kArtifactsWritten, "artifacts_written", "the job's files were committed"},
      {job::EventKind::kJobFinished, "job_finished", "the job ended: succeeded, cancelled or check_failed"},
      {job::EventKind::kJobFailed, "job_failed", "the job failed after it started"},
  };
  return t;
}
template <>
const char* VocabularyKind<job::EventKind>() {
  return "event kind";
}

namespace job {
namespace {

using Clock = std::chrono::steady_clock;

// Sequence numbers, times and the rate limit of tuner progress. Thread-safe: the tuners of a
// job emit from their threads, and the sink gets one event at a time, in sequence order.
class Emitter {
 public:
  explicit Emitter(const ProgressSink& sink) : sink_(sink), t0_(Clock::now()) {}
  void Emit(Event e) {
    std::lock_guard<std::mutex> lock(m_);
    EmitLocked(std::move(e));
  }
  // seed: the tuner's (the event then carries its checkpoint); unset for bench runs.
  void Progress(const std::string& design, const tune::TuneResult& r, long budget,
                std::optional<std::uint64_t> seed = std::nullopt) {
    std::lock_guard<std::mutex> lock(m_);
    const double now = Seconds();
    if (have_progress_ && now - last_progress_ < kMinProgressInterval_s) return;
    have_progress_ = true;
    last_progress_ = now;
    Event e;
    e.kind = EventKind::kTunerProgress;
    e.design = design;
    e.evaluations = r.evaluations;
    e.budget = budget;
    e.best_objective = r.value.objective;
    e.feasible = r.feasible;
    if (seed && !r.best_x.empty()) e.checkpoint = r.Checkpoint(*seed, false);
    EmitLocked(std::move(e));
  }
  long count() const {
    std::lock_guard<std::mutex> lock(m_);
    return count_;
  }
  double Seconds() const { return std::chrono::duration<double>(Clock::now() - t0_).count(); }

 private:
  void EmitLocked(Event e) {
    e.sequence = ++count_;
    e.time_s = Seconds();
    if (sink_) sink_(e);
  }
  mutable std::mutex m_;
  const ProgressSink& sink_;
  Clock::time_point t0_;
  long count_ = 0;
  bool have_progress_ = false;
  double last_progress_ = 0;
};

Event DesignEvent(EventKind kind, const std::string& design) {
  Event e;
  e.kind = kind;
  e.design = design;
  return e;
}

// A closed-form design, with a refused one (std::invalid_argument) turned into JobInputError
// naming the file, the design's JSON path (and its field: R, Q, N, poles, when the message is
// about one) and the rule, e.g. "p.json/designs/1/R: design lqr: ContinuousLqr: R is not ...".
DesignOutcome ComputeOrRefuse(const Problem& pr, const DesignSpec& d, std::vector<std::string>* warnings = nullptr) {
  try {
    DesignOutcome o = ComputeDesign(pr, d);
    if (warnings && o.lqr)
      for (const auto& w : o.lqr->warnings) warnings->push_back("design " + d.name + ": " + w);
    if (warnings && o.place)
      for (const auto& w : o.place->warnings) warnings->push_back("design " + d.name + ": " + w);
    return o;
  } catch (const std::invalid_argument& e) {
    std::string path;
    const auto i = &d - pr.designs.data();
    if (i >= 0 && static_cast<size_t>(i) < pr.designs.size()) {
      path = "/designs/" + std::to_string(i);
      const std::string msg = e.what();
      const std::string head = "design " + d.name + ": ";
      std::string rest = msg.rfind(head, 0) == 0 ? msg.substr(head.size()) : msg;
      const auto colon = rest.find(": ");
      if (colon != std::string::npos && rest.substr(0, colon).find(' ') == std::string::npos)
        rest = rest.substr(colon + 2);  // after "ContinuousLqr: ", "DiscreteLqr: ", "PlacePoles: "
      if (d.method == DesignMethod::kPlace) path += "/poles";
      else if (rest.rfind("R ", 0) == 0) path += "/R";
      else if (rest.rfind("Q ", 0) == 0 || rest.rfind("[Q N; N' R]", 0) == 0) path += "/Q";
      else if (rest.rfind("N ", 0) == 0) path += "/N";
    }
    throw JobInputError(pr.source_path + path + ": " + e.what(), path);
  } catch (const std::runtime_error& e) {
    // A numerical failure of the design on this plant (e.g. a Riccati solution beyond double
    // precision): the design cannot be computed as specified, which the user must change.
    const auto i = &d - pr.designs.data();
    const std::string path = i >= 0 && static_cast<size_t>(i) < pr.designs.size() ? "/designs/" + std::to_string(i) : "";
    throw JobInputError(pr.source_path + path + ": cannot be computed (numerical failure): " + e.what(), path);
  }
}

std::vector<const DesignSpec*> Select(const Problem& pr, const std::vector<std::string>& names) {
  std::vector<const DesignSpec*> out;
  if (names.empty()) {
    for (const auto& d : pr.designs) out.push_back(&d);
    return out;
  }
  for (const auto& n : names) {
    const auto* d = pr.FindDesign(n);
    if (!d) {
      std::string list;
      for (const auto& x : pr.designs) list += (list.empty() ? "" : ", ") + x.name;
      throw JobInputError("--design " + n + ": no such design in the problem (designs: " + list + ")", "/designs");
    }
    out.push_back(d);
  }
  return out;
}

RequirementsReport Report(const tune::Objective& obj, const tune::CandidateValue& v) {
  RequirementsReport r;
  r.over_variants = obj.problem().requirements.over_variants;
  if (!v.variants.empty()) {
    r.variant_names = obj.VariantNames();
    for (const auto& part : v.variants) {
      tune::CandidateValue one = part;
      one.variants.clear();
      RequirementsReport vr = Report(obj, one);
      vr.over_variants = VariantAggregate::kNominal;
      r.variants.push_back(std::move(vr));
    }
    r.binding_variant = v.binding_variant;
  }
  r.objective = v.objective;
  r.feasible = v.feasible;
  r.term_labels = obj.TermLabels();
  r.term_values = v.term_values;
  r.constraint_labels = obj.ConstraintLabels();
  r.constraint_values = v.constraint_values;
  r.constraint_bounds = v.constraint_bounds;
  for (const auto& c : obj.problem().requirements.constraints) r.constraint_at_least.push_back(c.at_least);
  for (double viol : v.violations) r.constraint_holds.push_back(viol <= tune::kConstraintTolerance);
  return r;
}

TuningReport TuningReportOf(const tune::TuneResult& r, const TuneSpec& t) {
  TuningReport rep;
  rep.result = r;
  rep.start = t.start;
  rep.seed = t.seed;
  rep.max_evaluations = t.max_evaluations;
  return rep;
}

std::string RequirementsTable(const std::vector<DesignResult>& designs) {
  std::ostringstream os;
  for (const auto& d : designs) {
    if (!d.requirements) continue;
    const auto& r = *d.requirements;
    os << "requirements " << std::left << std::setw(14) << d.name << std::right << " objective "
       << std::setw(10) << std::setprecision(5) << r.objective << (r.feasible ? "  feasible" : "  INFEASIBLE");
    if (!r.variants.empty()) {
      os << "  (" << ToString(r.over_variants) << " of " << r.variants.size() << " plants";
      if (r.binding_variant >= 0) os << ", binding: " << r.variant_names[r.binding_variant];
      os << ")";
    }
    for (size_t i = 0; i < r.constraint_labels.size(); ++i)
      if (!r.constraint_holds[i])
        os << "\n    violated: " << r.constraint_labels[i] << " = " << r.constraint_values[i]
           << (r.constraint_at_least[i] ? " < " : " > ") << r.constraint_bounds[i];
    if (d.robustness) {
      const auto& m = *d.robustness;
      os << "\n    Monte Carlo: yield " << std::setprecision(3) << 100 * m.yield << " % of " << m.samples
         << " samples (95 % CI " << 100 * m.yield_low << " .. " << 100 * m.yield_high << " %), objective p50 "
         << std::setprecision(5) << m.objective.p50 << " p95 " << m.objective.p95;
    }
    if (d.tuning) {
      const tune::TuneResult& t = d.tuning->result;
      os << "\n    " << t.algorithm << " from " << d.tuning->start << ": " << t.status << ", "
         << t.evaluations << " evaluations, " << t.simulations << " simulations, "
         << std::setprecision(3) << t.wall_time_s << " s"
         << (t.resumed_from
                 ? " (resumed from a checkpoint at " + std::to_string(t.resumed_from->evaluations) + " evaluations)"
                 : std::string());
    }
    os << "\n";
  }
  return os.str();
}

// Everything a job runs between its checks and its result; the sink has begun.
struct Context {
  const Problem& pr;
  const JobSpec& spec;
  io::OutputSink& sink;
  Emitter& emit;
  const CancellationToken& cancel;
  JobResult& result;
};

// Commits the set and reports it.
void Commit(Context& c) {
  c.result.artifacts = c.sink.Commit();
  Event e;
  e.kind = EventKind::kArtifactsWritten;
  e.artifacts = c.result.artifacts;
  c.emit.Emit(std::move(e));
}

// ---- simulate ---------------------------------------------------------------------------------
struct SimulatePlan {
  std::vector<const DesignSpec*> designs;
  std::vector<DesignOutcome> outcomes;
};

SimulatePlan PlanSimulate(const Problem& pr, const JobSpec& spec, std::vector<std::string>* notes) {
  SimulatePlan plan;
  auto designs = Select(pr, spec.designs);
  if (spec.designs.empty()) {
    // Tuned designs come from a tune job; simulate all the others.
    std::vector<const DesignSpec*> closed;
    for (const auto* d : designs)
      if (IsClosedForm(d->method)) closed.push_back(d);
    if (closed.size() != designs.size())
      notes->push_back("(tuner and pareto designs are computed by 'gaintune tune'; simulating the " +
                       std::to_string(closed.size()) + " closed-form designs)");
    designs = closed;
  }
  for (const auto* d : designs)
    if (!IsClosedForm(d->method))
      throw JobInputError("design " + d->name + " is found by optimisation (" + std::string(ToString(d->method)) +
                          "): run 'gaintune tune'");
  for (const auto* d : designs) plan.outcomes.push_back(ComputeOrRefuse(pr, *d, notes));
  plan.designs = designs;
  return plan;
}

// The Monte Carlo report of every evaluated design over the problem's uncertain parameters.
// Draws evaluated elsewhere (JobSpec::sample_values) are used when they cover every draw.
void AddRobustness(const Problem& pr, const JobSpec& spec, std::vector<DesignResult>& designs,
                   const std::function<bool()>& cancelled) {
  if (!pr.uncertainty || pr.requirements.objective.empty() || !pr.quarter_car) return;
  const std::vector<plant::QuarterCarParams> draws = SampleParams(*pr.quarter_car, *pr.uncertainty);
  for (auto& d : designs) {
    if (!d.error.empty() || cancelled()) continue;
    const auto given = spec.sample_values.find(d.name);
    if (given != spec.sample_values.end() && given->second.size() == draws.size())
      d.robustness = tune::SummariseSamples(pr, draws, given->second);
    else
      d.robustness = tune::MonteCarloReport(pr, d.K, draws, HardwareThreads(), cancelled);
  }
}

// The empirical distributions over the samples of each design's objective and of the
// requirements' first objective terms (up to three panels): plots/robustness.png.
void PlotRobustness(Context& c, const std::vector<DesignResult>& designs, const std::function<bool()>& cancelled,
                    io::OutputFiles& files) {
  if (!c.pr.uncertainty || !io::PlottingAvailable() || cancelled()) return;
  const size_t nterms = std::min<size_t>(2, c.pr.requirements.objective.size());
  std::vector<io::Panel> panels(1 + (nterms > 1 ? nterms : 0));
  panels[0].ylabel = "share <= x: objective";
  for (size_t t = 1; t < panels.size(); ++t) panels[t].ylabel = "share <= x: " + c.pr.requirements.objective[t - 1].ref.Label();
  for (const auto& d : designs) {
    if (!d.robustness || d.robustness->sample_objectives.empty()) continue;
    for (size_t k = 0; k < panels.size(); ++k) {
      std::vector<double> f;
      if (k == 0) {
        f = d.robustness->sample_objectives;
      } else {
        for (double x : d.robustness->sample_terms[k - 1])
          if (std::isfinite(x)) f.push_back(x);
      }
      std::sort(f.begin(), f.end());
      io::Curve curve;
      curve.label = d.name;
      curve.x.resize(static_cast<Eigen::Index>(f.size()));
      curve.y.resize(static_cast<Eigen::Index>(f.size()));
      for (size_t i = 0; i < f.size(); ++i) {
        curve.x(i) = f[i];
        curve.y(i) = static_cast<double>(i + 1) / static_cast<double>(d.robustness->samples);
      }
      panels[k].curves.push_back(std::move(curve));
    }
  }
  if (panels[0].curves.empty()) return;
  const std::string err = io::PutPlot(c.sink, "plots/robustness.png",
                                      c.pr.name + ": distributions over " + std::to_string(c.pr.uncertainty->samples) +
                                          " Monte Carlo samples of the plant (empirical CDF)",
                                      "value", panels, 1, 1000, 400 * static_cast<int>(panels.size()));
  if (err.empty()) files.written.push_back("plots/robustness.png");
  else files.warnings.push_back(err);
}

// Each pareto design's front, its first metric against its second: plots/pareto_<design>.png.
void PlotFronts(Context& c, const std::vector<DesignResult>& designs, const std::function<bool()>& cancelled,
                io::OutputFiles& files) {
  for (const auto& d : designs) {
    if (!d.pareto || d.pareto->points.empty() || !io::PlottingAvailable() || cancelled()) continue;
    const auto& f = *d.pareto;
    io::Panel panel;
    panel.ylabel = f.metrics[1];
    io::Curve curve;
    curve.label = d.name + " (" + std::string(ToString(f.algorithm)) + ", " + std::to_string(f.points.size()) + " points)";
    curve.x.resize(static_cast<Eigen::Index>(f.points.size()));
    curve.y.resize(static_cast<Eigen::Index>(f.points.size()));
    for (size_t i = 0; i < f.points.size(); ++i) {
      curve.x(i) = f.points[i].f[0];
      curve.y(i) = f.points[i].f[1];
    }
    panel.curves.push_back(std::move(curve));
    const std::string rel = "plots/pareto_" + d.name + ".png";
    const std::string err = io::PutPlot(c.sink, rel, c.pr.name + ": Pareto front of design " + d.name, f.metrics[0],
                                        {panel}, 1, 1000, 600);
    if (err.empty()) files.written.push_back(rel);
    else files.warnings.push_back(err);
  }
}

void RunSimulate(Context& c, const SimulatePlan& plan) {
  EvaluationOptions opt;
  opt.keep_trajectories = true;
  opt.cross_check = c.pr.cross_check;
  opt.cross_check_rtol = c.pr.cross_check_rtol;
  Evaluator ev(c.pr);
  for (size_t i = 0; i < plan.designs.size(); ++i) {
    if (c.cancel.cancelled()) return;
    const auto* d = plan.designs[i];
    c.emit.Emit(DesignEvent(EventKind::kDesignStarted, d->name));
    auto r = ev.Evaluate(d->name, std::string(ToString(d->method)), plan.outcomes[i].K, opt);
    r.description = d->description;
    if (d->method != DesignMethod::kGiven) r.outcome = plan.outcomes[i];
    Event e = DesignEvent(EventKind::kDesignFinished, d->name);
    e.feasible = r.error.empty() && r.poles.stable;
    c.emit.Emit(std::move(e));
    c.result.designs.push_back(std::move(r));
  }
  if (c.cancel.cancelled()) return;
  io::RunInfo info;
  info.command = "simulate";
  const auto files = io::WriteRunOutputs(c.pr, c.result.designs, info, c.sink, "simulation.json",
                                         [&]() { return c.cancel.cancelled(); });
  c.result.document_name = "simulation.json";
  c.result.warnings = files.warnings;
  c.result.report = io::SummaryTable(c.pr, c.result.designs);
}

// ---- tune -------------------------------------------------------------------------------------
struct TunePlan {
  std::vector<const DesignSpec*> designs;
  std::map<std::string, DesignOutcome> closed;
  std::unique_ptr<tune::Objective> objective;
};

TunePlan PlanTune(const Problem& pr, const JobSpec& spec, std::vector<std::string>* notes) {
  TunePlan plan;
  plan.designs = Select(pr, spec.designs);
  // Closed-form designs first (tuners start from them).
  for (const auto& d : pr.designs)
    if (IsClosedForm(d.method)) plan.closed[d.name] = ComputeOrRefuse(pr, d, notes);
  if (!pr.requirements.objective.empty()) {
    try {
      plan.objective = std::make_unique<tune::Objective>(pr);
    } catch (const std::invalid_argument& e) {
      throw JobInputError(pr.source_path + ": " + e.what(), "/requirements");
    }
  }
  for (const auto* d : plan.designs)
    if (d->method == DesignMethod::kTune && !plan.objective)
      throw JobInputError(pr.source_path + ": design " + d->name + " is a tuner and needs /requirements/objective",
                          "/requirements/objective");
  for (const auto& [name, parts] : spec.tuned_starts) {
    const auto* d = pr.FindDesign(name);
    if (!d || d->method != DesignMethod::kTune)
      throw JobInputError("tuned_starts: " + name + " is not a tuner design of the problem");
    if (static_cast<int>(parts.size()) != TaskStarts(*d->tune))
      throw JobInputError("tuned_starts: design " + name + " has " + std::to_string(TaskStarts(*d->tune)) +
                          " starts, " + std::to_string(parts.size()) + " results were given");
  }
  for (const auto& [name, f] : spec.pareto_fronts) {
    const auto* d = pr.FindDesign(name);
    if (!d || d->method != DesignMethod::kPareto)
      throw JobInputError("pareto_fronts: " + name + " is not a pareto design of the problem");
  }
  for (const auto& [name, values] : spec.sample_values) {
    const auto* d = pr.FindDesign(name);
    if (!d) throw JobInputError("sample_values: " + name + " is not a design of the problem");
    if (!pr.uncertainty || static_cast<int>(values.size()) != pr.uncertainty->samples)
      throw JobInputError("sample_values: design " + name + " has " + std::to_string(values.size()) +
                          " values, the problem draws " + std::to_string(pr.uncertainty ? pr.uncertainty->samples : 0));
  }
  for (const auto& [name, ck] : spec.resume) {
    const auto* d = pr.FindDesign(name);
    if (!d || d->method != DesignMethod::kTune)
      throw JobInputError("resume: " + name + " is not a tuner design of the problem");
    if (ck.seed != d->tune->seed)
      throw JobInputError("resume: design " + name + ": the checkpoint's seed " + std::to_string(ck.seed) +
                          " differs from the design's " + std::to_string(d->tune->seed));
  }
  return plan;
}

unsigned JobThreads() { return HardwareThreads(); }

void RunTune(Context& c, TunePlan& plan) {
  const Problem& pr = c.pr;
  // Every design is a pipeline: a tuner's search (or a Pareto front's), then the design's full
  // evaluation. The pipelines run at once on the machine's cores, searches first (the longest
  // work), closed-form designs filling the cores a finished search leaves; each has an
  // objective and an evaluator of its own (a result does not depend on the order: the same bits
  // as one after the other, tested by the regenerated results); the emitter serialises their
  // events.
  std::vector<const DesignSpec*> tuners, fronts;
  std::vector<int> tuner_of(plan.designs.size(), -1), front_of(plan.designs.size(), -1);
  std::vector<size_t> order;  // design indices: searches first
  for (size_t di = 0; di < plan.designs.size(); ++di) {
    const auto* d = plan.designs[di];
    if (d->method == DesignMethod::kTune) {
      tuner_of[di] = static_cast<int>(tuners.size());
      tuners.push_back(d);
      order.push_back(di);
    } else if (d->method == DesignMethod::kPareto) {
      front_of[di] = static_cast<int>(fronts.size());
      fronts.push_back(d);
      order.push_back(di);
    }
  }
  for (size_t di = 0; di < plan.designs.size(); ++di)
    if (tuner_of[di] < 0 && front_of[di] < 0) order.push_back(di);
  std::vector<tune::TuneResult> tuned(tuners.size());
  std::vector<char> ran(tuners.size(), 0);
  std::vector<tune::ParetoFront> front(fronts.size());
  EvaluationOptions opt;
  opt.keep_trajectories = true;
  opt.cross_check = pr.cross_check;
  opt.cross_check_rtol = pr.cross_check_rtol;
  // A design's full evaluation, done in its pipeline unless a cancel came first (then after the
  // searches, in checkpoint mode).
  std::vector<std::optional<DesignResult>> early(plan.designs.size());
  auto evaluate = [&](size_t di, const Eigen::MatrixXd& K) {
    if (c.cancel.cancelled()) return;
    const auto* d = plan.designs[di];
    Evaluator ev(pr);
    early[di] = ev.Evaluate(d->name, std::string(ToString(d->method)), K, opt);
  };
  auto run_tuner = [&](size_t i) {
    const DesignSpec* d = tuners[i];
    const auto& t = *d->tune;
    if (c.cancel.cancelled()) return;  // a cancel before it started: it does not run
    const Eigen::MatrixXd K0 = t.start == "given" ? t.start_K : plan.closed.at(t.start).K;
    c.emit.Emit(DesignEvent(EventKind::kDesignStarted, d->name));
    const tune::ProgressFn progress = [&](const tune::TuneResult& r) {
      c.emit.Progress(d->name, r, t.max_evaluations, t.seed);
    };
    const auto it = c.spec.resume.find(d->name);
    const auto done = c.spec.tuned_starts.find(d->name);
    tune::TuneResult r;
    if (done != c.spec.tuned_starts.end()) {
      r = done->second.size() == 1 ? done->second.front() : tune::MergeStarts(t, done->second);
    } else {
      tune::Objective objective(pr);
      r = tune::RunTuner(objective, t, K0, progress, c.cancel.flag(),
                         it == c.spec.resume.end() ? nullptr : &it->second);
    }
    Event e = DesignEvent(EventKind::kDesignFinished, d->name);
    e.evaluations = r.evaluations;
    e.budget = t.max_evaluations;
    e.best_objective = r.value.objective;
    e.feasible = r.feasible;
    e.status = r.status;
    if (!r.best_x.empty()) e.checkpoint = r.Checkpoint(t.seed, true);
    c.emit.Emit(std::move(e));
    tuned[i] = std::move(r);
    ran[i] = 1;
  };
  auto run_front = [&](size_t i) {
    const DesignSpec* d = fronts[i];
    const auto& ps = *d->pareto;
    if (c.cancel.cancelled()) return;
    c.emit.Emit(DesignEvent(EventKind::kDesignStarted, d->name));
    const Eigen::MatrixXd K0 = ps.tune.start == "given" ? ps.tune.start_K : plan.closed.at(ps.tune.start).K;
    const auto given = c.spec.pareto_fronts.find(d->name);
    front[i] = given != c.spec.pareto_fronts.end() ? given->second : tune::RunPareto(pr, ps, K0, c.cancel.flag());
    Event e = DesignEvent(EventKind::kDesignFinished, d->name);
    e.evaluations = front[i].evaluations;
    e.feasible = !front[i].points.empty();
    e.status = front[i].status;
    c.emit.Emit(std::move(e));
  };
  // The gain a design is evaluated at: a front's chosen point (else its start).
  auto front_gain = [&](const DesignSpec* d, const tune::ParetoFront& f) -> Eigen::MatrixXd {
    const auto& ps = *d->pareto;
    return f.chosen >= 0 ? f.points[f.chosen].K
                         : (ps.tune.start == "given" ? ps.tune.start_K : plan.closed.at(ps.tune.start).K);
  };
  ParallelFor(order.size(), JobThreads(), [&](size_t k) {
    const size_t di = order[k];
    const auto* d = plan.designs[di];
    if (tuner_of[di] >= 0) {
      const size_t i = static_cast<size_t>(tuner_of[di]);
      run_tuner(i);
      if (ran[i] && !tuned[i].interrupted) evaluate(di, tuned[i].K);
    } else if (front_of[di] >= 0) {
      const size_t i = static_cast<size_t>(front_of[di]);
      run_front(i);
      if (!front[i].interrupted) evaluate(di, front_gain(d, front[i]));
    } else {
      evaluate(di, plan.closed.at(d->name).K);
    }
  });
  std::vector<std::pair<const DesignSpec*, Eigen::MatrixXd>> gains;
  std::vector<size_t> gain_design;  // index in plan.designs
  std::map<std::string, TuningReport> tuning;
  std::map<std::string, tune::ParetoFront> pareto;
  bool interrupted = false;
  size_t ti = 0, fi = 0;
  for (size_t di = 0; di < plan.designs.size(); ++di) {
    const auto* d = plan.designs[di];
    if (IsClosedForm(d->method)) {
      gains.emplace_back(d, plan.closed[d->name].K);
      gain_design.push_back(di);
      continue;
    }
    if (d->method == DesignMethod::kPareto) {
      tune::ParetoFront& f = front[fi++];
      if (f.interrupted || c.cancel.cancelled()) interrupted = true;
      Eigen::MatrixXd K = front_gain(d, f);
      pareto[d->name] = std::move(f);
      gains.emplace_back(d, K);
      gain_design.push_back(di);
      continue;
    }
    const size_t i = ti++;
    if (!ran[i]) {
      interrupted = true;
      continue;
    }
    const auto& t = *d->tune;
    const tune::TuneResult& r = tuned[i];
    tuning[d->name] = TuningReportOf(r, t);
    c.result.checkpoints[d->name] = r.Checkpoint(t.seed, true);
    gains.emplace_back(d, r.K);
    gain_design.push_back(di);
    if ((r.interrupted || c.cancel.cancelled()) && c.result.message.empty()) {
      interrupted = true;
      std::ostringstream os;
      os << "interrupted: design " << d->name << " stopped after " << r.evaluations << " evaluations ("
         << r.wall_time_s << " s), best objective " << r.value.objective;
      c.result.message = os.str();
    }
    interrupted = interrupted || r.interrupted || c.cancel.cancelled();
  }
  if (interrupted && c.result.message.empty()) c.result.message = "interrupted before every tuner ran";
  if (interrupted && !c.spec.checkpoint) return;
  // In checkpoint mode the cancel that stopped the tuners has been honoured; the rest runs.
  auto cancelled = [&]() { return !interrupted && c.cancel.cancelled(); };
  // The evaluations a cancel kept out of the pipelines (checkpoint mode), at once on the cores;
  // the result lists the designs in their order.
  std::vector<DesignResult> evaluated(gains.size());
  ParallelFor(gains.size(), JobThreads(), [&](size_t i) {
    if (cancelled()) return;
    const size_t di = gain_design[i];
    if (early[di]) {
      evaluated[i] = std::move(*early[di]);
      return;
    }
    const auto& [d, K] = gains[i];
    Evaluator ev(pr);
    evaluated[i] = ev.Evaluate(d->name, std::string(ToString(d->method)), K, opt);
  });
  if (cancelled()) return;
  for (size_t i = 0; i < gains.size(); ++i) {
    const auto& [d, K] = gains[i];
    DesignResult r = std::move(evaluated[i]);
    r.description = d->description;
    if (IsClosedForm(d->method) && d->method != DesignMethod::kGiven) r.outcome = plan.closed[d->name];
    if (plan.objective) r.requirements = Report(*plan.objective, plan.objective->Evaluate(K));
    if (tuning.count(d->name)) r.tuning = tuning[d->name];
    if (pareto.count(d->name)) r.pareto = std::move(pareto[d->name]);
    c.result.designs.push_back(std::move(r));
  }
  AddRobustness(pr, c.spec, c.result.designs, cancelled);
  if (cancelled()) return;
  io::RunInfo info;
  info.command = interrupted ? "tune (interrupted, checkpoint)" : "tune";
  auto files = io::WriteRunOutputs(pr, c.result.designs, info, c.sink, "result.json", cancelled);
  PlotRobustness(c, c.result.designs, cancelled, files);
  PlotFronts(c, c.result.designs, cancelled, files);
  // Convergence of every tuner: best objective against evaluations.
  io::Panel panel;
  panel.ylabel = "best objective";
  panel.log_y = true;
  for (const auto& r : c.result.designs) {
    if (!r.tuning || r.tuning->result.history.empty()) continue;
    const auto& history = r.tuning->result.history;
    io::Curve curve;
    curve.label = r.name + " (" + r.tuning->result.algorithm + ")";
    const size_t n = history.size();
    curve.x.resize(static_cast<Eigen::Index>(n));
    curve.y.resize(static_cast<Eigen::Index>(n));
    for (size_t i = 0; i < n; ++i) {
      curve.x(i) = static_cast<double>(history[i].evaluation);
      const double f = history[i].best_objective;
      curve.y(i) = history[i].feasible && f > 0 ? f : NAN;
    }
    panel.curves.push_back(std::move(curve));
  }
  if (!panel.curves.empty() && io::PlottingAvailable() && !cancelled()) {
    const std::string err = io::PutPlot(c.sink, "plots/convergence.png",
                                        pr.name + ": tuner convergence (feasible points)", "evaluations", {panel}, 1,
                                        1000, 600);
    if (err.empty()) files.written.push_back("plots/convergence.png");
    else files.warnings.push_back(err);
  }
  c.result.document_name = "result.json";
  c.result.warnings = files.warnings;
  c.result.report = io::SummaryTable(pr, c.result.designs) + RequirementsTable(c.result.designs);
}

// ---- bench ------------------------------------------------------------------------------------
bench::MethodBenchOptions BenchOptions(const Problem& pr, const JobSpec& spec) {
  const auto& b = spec.bench;
  if (b.seeds < 1 || b.seeds > 100)
    throw JobInputError("bench: seeds = " + std::to_string(b.seeds) + ": must be in 1..100", "/options/seeds");
  if (b.budget < 1 || b.budget > 1000000)
    throw JobInputError("bench: budget = " + std::to_string(b.budget) + ": must be in 1..1000000", "/options/budget");
  if (b.micro_repetitions < 1 || b.micro_repetitions > 1000)
    throw JobInputError("bench: micro_repetitions = " + std::to_string(b.micro_repetitions) + ": must be in 1..1000",
                        "/options/micro_repetitions");
  if (pr.requirements.objective.empty())
    throw JobInputError(pr.source_path + ": bench: problem '" + pr.name +
                            "' has no requirements/objective to compare methods on",
                        "/requirements/objective");
  if (!b.start.empty()) {
    const auto* d = pr.FindDesign(b.start);
    if (!d || !IsClosedForm(d->method))
      throw JobInputError("bench: start design '" + b.start + "' must be a closed-form design of the problem",
                          "/options/start");
  }
  bench::MethodBenchOptions o;
  o.methods = b.methods;
  o.seeds = b.seeds;
  o.budget = b.budget;
  o.start = b.start;
  try {
    bench::BenchStartDesign(pr, o);  // the default start must exist too
  } catch (const std::invalid_argument& e) {
    throw JobInputError((pr.source_path.empty() ? "" : pr.source_path + ": ") + e.what() +
                            " (name one with the bench's start option)",
                        "/options/start");
  }
  return o;
}

void RunBench(Context& c, bench::MethodBenchOptions o) {
  const auto& b = c.spec.bench;
  o.done = c.spec.bench_runs;
  std::string current;
  o.progress = [&](Algorithm m, std::uint64_t seed, const tune::TuneResult& r) {
    const std::string name = std::string(ToString(m)) + " seed " + std::to_string(seed);
    if (name != current) {
      current = name;
      c.emit.Emit(DesignEvent(EventKind::kDesignStarted, name));
    }
    c.emit.Progress(name, r, c.spec.bench.budget);
  };
  o.stop = c.cancel.flag();
  bench::MethodBenchResult r;
  try {
    r = bench::RunMethodBench(c.pr, o);
  } catch (const std::invalid_argument& e) {
    if (c.cancel.cancelled()) return;
    throw;
  }
  std::vector<bench::MicroResult> micro;
  std::string micro_note;
  if (b.micro && !c.cancel.cancelled()) {
    try {
      bench::MicroOptions mo;
      mo.repetitions = b.micro_repetitions;
      if (!c.pr.FindDesign(mo.design)) mo.design = "";
      if (!c.pr.FindScenario(mo.scenario)) mo.scenario = "";
      micro = bench::RunMicroBenchmarks(c.pr, mo);
    } catch (const std::invalid_argument& e) {
      micro_note = std::string("micro-benchmarks not run: ") + e.what();
    }
  }
  if (c.cancel.cancelled()) return;
  const std::string json = bench::BenchJson(c.pr, o, r, micro, micro_note);
  const std::string md = bench::BenchMarkdown(c.pr, o, r, micro, micro_note, b.micro_repetitions);
  c.sink.Put("bench.json", json);
  c.sink.Put("bench.md", md);
  if (io::PlottingAvailable()) {
    const std::string err = io::PutPlot(c.sink, "plots/convergence.png",
                                        c.pr.name + ": best objective against evaluations (median run)",
                                        "evaluations", {bench::BenchConvergencePanel(r)}, 1, 1100, 650);
    if (!err.empty()) c.result.warnings.push_back(err);
  }
  c.result.document_name = "bench.json";
  c.result.report = md;
}

// ---- export -----------------------------------------------------------------------------------
struct ExportPlan {
  exporting::DiscreteController controller;
  const Scenario* scenario = nullptr;
  Eigen::MatrixXd K;
  exporting::CodegenOptions codegen;
};

std::string Num(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

ExportPlan PlanExport(const Problem& pr, const JobSpec& spec) {
  const auto& x = spec.export_options;
  if (x.target != "c") throw JobInputError("--target " + x.target + ": only 'c' is supported", "/options/target");
  if (!(x.sample_time_s > 0) || !std::isfinite(x.sample_time_s))
    throw JobInputError("--sample-time " + Num(x.sample_time_s) + ": must be > 0 [s]", "/options/sample_time_s");
  if (x.max_vector_samples <= 0)
    throw JobInputError("--max-vector-samples must be > 0", "/options/max_vector_samples");
  if (x.design.empty()) throw JobInputError("export: the design to export is required", "/options/design");
  ExportPlan plan;
  if (x.K) {
    plan.K = *x.K;
  } else {
    const auto* d = pr.FindDesign(x.design);
    if (!d) {
      std::string list;
      for (const auto& y : pr.designs) list += (list.empty() ? "" : ", ") + y.name;
      throw JobInputError("--design " + x.design + ": no such design in the problem (designs: " + list + ")",
                          "/options/design");
    }
    if (!IsClosedForm(d->method))
      throw JobInputError("--design " + x.design + ": a tuned or pareto design's gain comes from a tune result; export that result",
                          "/options/design");
    plan.K = ComputeOrRefuse(pr, *d).K;
  }
  exporting::DiscreteControllerOptions dopt;
  dopt.observer = x.observer;
  dopt.sample_time_s = x.sample_time_s;
  dopt.measured_outputs = x.measure;
  dopt.observer_speed = x.observer_speed;
  plan.codegen.fixed_point = x.fixed_point;
  plan.codegen.prefix = x.prefix;
  plan.codegen.max_vector_samples = x.max_vector_samples;
  try {
    dopt.Validate();
    plan.scenario = &exporting::ChooseScenario(pr, x.scenario, x.sample_time_s);
    plan.controller = exporting::MakeDiscreteController(pr, x.design, plan.K, dopt);
  } catch (const std::invalid_argument& e) {
    throw JobInputError(e.what());
  }
  return plan;
}

void RunExport(Context& c, const ExportPlan& plan) {
  const auto& x = c.spec.export_options;
  const auto& ctl = plan.controller;
  c.emit.Emit(DesignEvent(EventKind::kDesignStarted, x.design));
  const exporting::SampledTrajectory tr = exporting::SimulateSampled(c.pr, ctl, *plan.scenario, {});
  const exporting::SampledCheck check = exporting::CheckSampledLoop(c.pr, ctl, plan.K, *plan.scenario, tr, {});
  exporting::FirmwareExport fw;
  try {
    fw = exporting::GenerateFirmware(c.pr, ctl, tr, check, plan.codegen);
  } catch (const exporting::ExportRefused& e) {
    // An unstable sampled loop, or a harness that would fail: refused whether or not --strict.
    c.result.status = JobStatus::kCheckFailed;
    c.result.message = e.what();
    c.result.warnings = check.warnings;
    return;
  } catch (const std::invalid_argument& e) {
    throw JobInputError(e.what());
  }
  std::ostringstream os;
  os << "design " << x.design << " at Ts = " << Num(x.sample_time_s) << " s, observer " << exporting::ToString(x.observer)
     << ", scenario " << plan.scenario->name << "\n"
     << "  sampled closed loop: spectral radius " << Num(check.poles.spectral_radius)
     << ", fastest continuous pole |s| Ts = " << Num(check.pole_sample_product) << "\n";
  if (ctl.has_observer()) {
    os << "  observer poles (s = ln z / Ts):";
    for (const auto& z : ctl.observer_poles) {
      const std::complex<double> sp = std::log(z) / ctl.sample_time_s;
      os << " " << Num(sp.real()) << (sp.imag() >= 0 ? "+" : "") << Num(sp.imag()) << "i";
    }
    os << "\n";
  }
  for (const auto& m : check.metrics)
    os << "  " << m.name << ": continuous " << Num(m.continuous) << ", sampled " << Num(m.sampled)
       << (m.ok ? "" : "  <-- worse") << "\n";
  os << "  float variant (replayed on the test vectors): max error " << Num(fw.float_error.max_abs_error) << " N, "
     << Num(fw.float_error.max_rel_error) << " of the peak command (harness limit "
     << Num(exporting::kFloatRelativeTolerance) << ")\n";
  if (fw.fixed.format != exporting::FixedPointFormat::kNone) {
    os << "  fixed point " << exporting::ToString(fw.fixed.format) << ": bound on |u_fixed - u_double|";
    for (int i = 0; i < fw.fixed.error_bound.size(); ++i) os << " " << Num(fw.fixed.error_bound(i)) << " N";
    os << "; replayed on the test vectors";
    for (int i = 0; i < fw.fixed_error.size(); ++i) os << " " << Num(fw.fixed_error(i)) << " N";
    os << "\n";
  }
  c.result.report = os.str();
  c.result.warnings = check.warnings;
  for (const auto& w : fw.warnings) c.result.warnings.push_back(w);
  Event done = DesignEvent(EventKind::kDesignFinished, x.design);
  done.feasible = check.ok();
  c.emit.Emit(std::move(done));
  if (x.strict && !check.ok()) {
    c.result.status = JobStatus::kCheckFailed;
    c.result.message = "--strict: the sampled loop fails " + std::to_string(check.warnings.size()) +
                       " check(s); nothing written";
    return;
  }
  if (c.cancel.cancelled()) return;
  for (const auto& [name, content] : fw.files) {
    c.sink.Put(name, content);
    if (name.size() > 5 && name.compare(name.size() - 5, 5, ".json") == 0) {
      c.result.document_name = name;
      c.result.document = content;
    }
  }
  std::ostringstream tail;
  tail << fw.files.size() << " files (" << fw.prefix << ".h, .c, _vectors.h, _test_main.c, .json; " << fw.vector_samples
       << " vector samples)";
  c.result.message = tail.str();
}

}  // namespace

int TaskStarts(const TuneSpec& t) {
  return TryParse<Algorithm>(t.algorithm) == Algorithm::kIpopt ? 1 : std::max(1, t.starts);
}

std::vector<Task> PlanTasks(const Problem& pr, const JobSpec& spec) {
  std::vector<Task> tasks;
  if (spec.kind == JobKind::kBench) {
    const bench::MethodBenchOptions o = BenchOptions(pr, spec);
    for (const auto& run : bench::BenchRuns(o)) {
      if (spec.bench_runs.count(bench::BenchRunKey(run))) continue;
      Task t;
      t.kind = TaskKind::kBenchRun;
      t.method = run.method;
      t.seed = run.seed;
      tasks.push_back(t);
    }
    return tasks;
  }
  if (spec.kind != JobKind::kTune) return tasks;
  std::vector<std::string> notes;
  const TunePlan plan = PlanTune(pr, spec, &notes);  // the job's checks, as RunJob makes them
  for (const auto* d : plan.designs) {
    if (d->method != DesignMethod::kTune || spec.resume.count(d->name) || spec.tuned_starts.count(d->name)) continue;
    for (int s = 0; s < TaskStarts(*d->tune); ++s) tasks.push_back({d->name, s});
  }
  for (const auto* d : plan.designs) {
    if (d->method != DesignMethod::kPareto || spec.pareto_fronts.count(d->name)) continue;
    Task t;
    t.kind = TaskKind::kParetoFront;
    t.design = d->name;
    tasks.push_back(t);
  }
  // The Monte Carlo draws of the closed-form designs, in chunks (the gains of the others come
  // from tasks: their reports are made when the job is assembled).
  if (pr.uncertainty && !pr.requirements.objective.empty()) {
    const int chunks = (pr.uncertainty->samples + tune::kSamplesPerTask - 1) / tune::kSamplesPerTask;
    for (const auto* d : plan.designs) {
      if (!IsClosedForm(d->method) || spec.sample_values.count(d->name)) continue;
      for (int k = 0; k < chunks; ++k) {
        Task t;
        t.kind = TaskKind::kSamples;
        t.design = d->name;
        t.start = k;
        tasks.push_back(t);
      }
    }
  }
  return tasks;
}

std::string TaskKey(const Task& t) {
  switch (t.kind) {
    case TaskKind::kBenchRun: return "bench/" + bench::BenchRunKey({t.method, t.seed});
    case TaskKind::kParetoFront: return "front:" + t.design;
    case TaskKind::kSamples: return "samples:" + t.design + "/" + std::to_string(t.start);
    case TaskKind::kTunerStart: break;
  }
  return t.design + "/" + std::to_string(t.start);
}

std::optional<Task> ParseTaskKey(const std::string& key) {
  auto number = [](const std::string& s, unsigned long long* v) {
    if (s.empty() || s.size() > 19 || s.find_first_not_of("0123456789") != std::string::npos) return false;
    *v = std::stoull(s);
    return true;
  };
  if (key.rfind("front:", 0) == 0) {
    Task t;
    t.kind = TaskKind::kParetoFront;
    t.design = key.substr(6);
    if (t.design.empty() || t.design.find_first_of("/:") != std::string::npos) return std::nullopt;
    return t;
  }
  const bool samples = key.rfind("samples:", 0) == 0;
  const std::string rest = samples ? key.substr(8) : key;
  if (rest.find(':') != std::string::npos) return std::nullopt;
  if (samples) {
    const auto slash = rest.find('/');
    unsigned long long n = 0;
    if (slash == std::string::npos || slash == 0 || rest.find('/', slash + 1) != std::string::npos ||
        !number(rest.substr(slash + 1), &n) || n > 100000)
      return std::nullopt;
    Task t;
    t.kind = TaskKind::kSamples;
    t.design = rest.substr(0, slash);
    t.start = static_cast<int>(n);
    return t;
  }
  const auto last = key.rfind('/');
  if (last == std::string::npos || last == 0) return std::nullopt;
  unsigned long long n = 0;
  if (!number(key.substr(last + 1), &n)) return std::nullopt;
  Task t;
  const auto first = key.find('/');
  if (key.rfind("bench/", 0) == 0 && first != last) {
    const auto method = TryParse<Algorithm>(key.substr(first + 1, last - first - 1));
    if (!method || n < 1) return std::nullopt;
    t.kind = TaskKind::kBenchRun;
    t.method = *method;
    t.seed = n;
    return t;
  }
  if (n > 100000) return std::nullopt;
  t.design = key.substr(0, last);
  t.start = static_cast<int>(n);
  return t;
}

tune::TuneResult RunTask(const Problem& pr, const JobSpec& spec, const Task& task, const ProgressSink& progress,
                         const CancellationToken& cancel) {
  if (task.kind == TaskKind::kBenchRun) {
    if (spec.kind != JobKind::kBench) throw JobInputError("task " + TaskKey(task) + ": only bench jobs have bench runs");
    const bench::MethodBenchOptions o = BenchOptions(pr, spec);
    Emitter emit(progress);
    const std::string name = std::string(ToString(task.method)) + " seed " + std::to_string(task.seed);
    const tune::ProgressFn report = [&](const tune::TuneResult& r) { emit.Progress(name, r, o.budget); };
    try {
      return bench::RunBenchRun(pr, o, {task.method, task.seed}, report, cancel.flag());
    } catch (const std::invalid_argument& e) {
      throw JobInputError(pr.source_path + ": " + e.what());
    }
  }
  if (task.kind != TaskKind::kTunerStart)
    throw JobInputError("task " + TaskKey(task) + ": its result is not a tuner's (run it with RunTaskToJson)");
  if (spec.kind != JobKind::kTune) throw JobInputError("task " + TaskKey(task) + ": only tune jobs have tuner starts");
  const DesignSpec* d = pr.FindDesign(task.design);
  if (!d || d->method != DesignMethod::kTune)
    throw JobInputError("task " + TaskKey(task) + ": " + task.design + " is not a tuner design of the problem");
  const TuneSpec& t = *d->tune;
  if (task.start < 0 || task.start >= TaskStarts(t))
    throw JobInputError("task " + TaskKey(task) + ": design " + task.design + " has " +
                        std::to_string(TaskStarts(t)) + " starts");
  if (pr.requirements.objective.empty())
    throw JobInputError(pr.source_path + ": design " + d->name + " is a tuner and needs /requirements/objective",
                        "/requirements/objective");
  Eigen::MatrixXd K0;
  if (t.start == "given") {
    K0 = t.start_K;
  } else {
    const DesignSpec* from = pr.FindDesign(t.start);
    if (!from) throw JobInputError("task " + TaskKey(task) + ": no start design " + t.start);
    K0 = ComputeOrRefuse(pr, *from).K;
  }
  std::unique_ptr<tune::Objective> objective;
  try {
    objective = std::make_unique<tune::Objective>(pr);
  } catch (const std::invalid_argument& e) {
    throw JobInputError(pr.source_path + ": " + e.what(), "/requirements");
  }
  Emitter emit(progress);
  const tune::ProgressFn report = [&](const tune::TuneResult& r) {
    emit.Progress(d->name, r, tune::StartBudget(t, task.start));
  };
  return TaskStarts(t) == 1 && t.starts <= 1
             ? tune::RunTuner(*objective, t, K0, report, cancel.flag())
             : tune::RunTunerStart(*objective, t, K0, task.start, report, cancel.flag());
}

TaskOutput RunTaskToJson(const Problem& pr, const JobSpec& spec, const Task& task, const ProgressSink& progress,
                         const CancellationToken& cancel) {
  TaskOutput out;
  if (task.kind == TaskKind::kTunerStart || task.kind == TaskKind::kBenchRun) {
    const tune::TuneResult r = RunTask(pr, spec, task, progress, cancel);
    out.json = TuneResultToJson(r);
    out.interrupted = r.interrupted;
    out.evaluations = r.evaluations;
    return out;
  }
  if (spec.kind != JobKind::kTune) throw JobInputError("task " + TaskKey(task) + ": only tune jobs have it");
  const DesignSpec* d = pr.FindDesign(task.design);
  if (task.kind == TaskKind::kParetoFront) {
    if (!d || !d->pareto) throw JobInputError("task " + TaskKey(task) + ": " + task.design + " is not a pareto design of the problem");
    const TuneSpec& t = d->pareto->tune;
    Eigen::MatrixXd K0 = t.start_K;
    if (t.start != "given") {
      const DesignSpec* from = pr.FindDesign(t.start);
      if (!from) throw JobInputError("task " + TaskKey(task) + ": no start design " + t.start);
      K0 = ComputeOrRefuse(pr, *from).K;
    }
    const tune::ParetoFront f = tune::RunPareto(pr, *d->pareto, K0, cancel.flag());
    out.json = ParetoFrontToJson(f);
    out.interrupted = f.interrupted || cancel.cancelled();
    out.evaluations = f.evaluations;
    return out;
  }
  // kSamples: a chunk of a closed-form design's Monte Carlo draws.
  if (!d || !IsClosedForm(d->method)) throw JobInputError("task " + TaskKey(task) + ": " + task.design + " is not a closed-form design of the problem");
  if (!pr.uncertainty || pr.requirements.objective.empty() || !pr.quarter_car)
    throw JobInputError("task " + TaskKey(task) + ": the problem has no Monte Carlo report (uncertainty and requirements)");
  const std::vector<plant::QuarterCarParams> draws = SampleParams(*pr.quarter_car, *pr.uncertainty);
  const size_t begin = static_cast<size_t>(task.start) * tune::kSamplesPerTask;
  if (task.start < 0 || begin >= draws.size())
    throw JobInputError("task " + TaskKey(task) + ": the report has " + std::to_string(draws.size()) + " draws");
  const size_t end = std::min(draws.size(), begin + tune::kSamplesPerTask);
  const std::vector<tune::CandidateValue> values =
      tune::EvaluateSamples(pr, ComputeOrRefuse(pr, *d).K, draws, begin, end, JobThreads(), [&]() { return cancel.cancelled(); });
  out.interrupted = values.size() < end - begin;
  out.json = SampleValuesToJson(values);
  out.evaluations = static_cast<long>(values.size());
  return out;
}

JobResult RunJob(const Problem& pr, const JobSpec& spec, io::OutputSink& sink, const ProgressSink& progress,
                 const CancellationToken& cancel) {
  JobResult result;
  Emitter emit(progress);
  // Checks: everything that is bad input, before any work and before anything is written.
  std::vector<std::string> notes;
  SimulatePlan sim_plan;
  TunePlan tune_plan;
  bench::MethodBenchOptions bench_options;
  ExportPlan export_plan;
  switch (spec.kind) {
    case JobKind::kSimulate: sim_plan = PlanSimulate(pr, spec, &notes); break;
    case JobKind::kTune: tune_plan = PlanTune(pr, spec, &notes); break;
    case JobKind::kBench: bench_options = BenchOptions(pr, spec); break;
    case JobKind::kExport: export_plan = PlanExport(pr, spec); break;
  }
  try {
    sink.Begin();
  } catch (const io::OutputError& e) {
    throw JobInputError(e.what(), "--out");
  }
  Event started;
  started.kind = EventKind::kJobStarted;
  started.message = std::string(ToString(spec.kind)) + " " + pr.name;
  emit.Emit(std::move(started));
  Context c{pr, spec, sink, emit, cancel, result};
  try {
    switch (spec.kind) {
      case JobKind::kSimulate: RunSimulate(c, sim_plan); break;
      case JobKind::kTune: RunTune(c, tune_plan); break;
      case JobKind::kBench: RunBench(c, bench_options); break;
      case JobKind::kExport: RunExport(c, export_plan); break;
    }
    const bool checkpointed = spec.kind == JobKind::kTune && spec.checkpoint && !result.document_name.empty();
    if (result.status == JobStatus::kSucceeded && cancel.cancelled() && !checkpointed) {
      sink.Abort();
      result.status = JobStatus::kCancelled;
      if (result.message.empty()) result.message = "cancelled";
      result.designs.clear();
      result.document_name.clear();
    } else if (result.status != JobStatus::kSucceeded) {
      sink.Abort();
    } else {
      Commit(c);
      if (cancel.cancelled()) result.status = JobStatus::kCancelled;  // a checkpoint was written
      if (result.document.empty() && !result.document_name.empty()) {
        if (auto* mem = dynamic_cast<io::MemorySink*>(&sink)) {
          auto it = mem->files().find(result.document_name);
          if (it != mem->files().end()) result.document = it->second;
        }
      }
    }
  } catch (const JobInputError&) {
    sink.Abort();
    throw;
  } catch (const io::WriteCancelled&) {
    sink.Abort();
    result.status = JobStatus::kCancelled;
    result.message = "cancelled while writing; nothing written";
    result.document_name.clear();
  } catch (const std::exception& e) {
    sink.Abort();
    result.status = JobStatus::kFailed;
    result.message = e.what();
    result.document_name.clear();
  }
  for (const auto& n : notes) result.warnings.insert(result.warnings.begin(), n);
  Event end;
  end.kind = result.status == JobStatus::kFailed ? EventKind::kJobFailed : EventKind::kJobFinished;
  end.status = std::string(ToString(result.status));
  end.message = result.message;
  emit.Emit(std::move(end));
  result.events = emit.count();
  return result;
}

void CheckDesigns(const Problem& pr) {
  for (const auto& d : pr.designs)
    if (IsClosedForm(d.method)) ComputeOrRefuse(pr, d);
}

std::map<std::string, tune::TunerCheckpoint> CheckpointsOfResult(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw JobInputError(std::string("resume: not JSON: ") + e.what());
  }
  std::map<std::string, tune::TunerCheckpoint> out;
  if (!j.is_object() || !j.contains("designs") || !j["designs"].is_array())
    throw JobInputError("resume: /designs: is required (not a gaintune result file?)", "/designs");
  for (size_t i = 0; i < j["designs"].size(); ++i) {
    const auto& d = j["designs"][i];
    const std::string at = "/designs/" + std::to_string(i) + "/tuning/checkpoint";
    if (!d.is_object() || !d.contains("tuning") || !d["tuning"].is_object() || !d["tuning"].contains("checkpoint"))
      continue;
    const auto& ck = d["tuning"]["checkpoint"];
    try {
      tune::TunerCheckpoint c;
      c.x = ck.at("x").get<std::vector<double>>();
      c.evaluations = ck.at("evaluations").get<long>();
      c.wall_time_s = ck.at("wall_time_s").get<double>();
      c.start_index = ck.at("start_index").get<int>();
      c.seed = ck.at("seed").get<std::uint64_t>();
      c.best_objective = ck.at("objective").is_number() ? ck.at("objective").get<double>() : NAN;
      c.feasible = ck.at("feasible").get<bool>();
      // A run that had ended: reported as it ended on a resume (its tuning block says how).
      c.finished = ck.contains("finished") && ck.at("finished").get<bool>();
      if (c.finished) {
        const auto& t = d["tuning"];
        c.status = t.at("status").get<std::string>();
        c.algorithm = t.at("algorithm").get<std::string>();
        c.simulations = t.at("simulations").get<long>();
        c.engines_used = t.at("engines").get<std::vector<std::string>>();
      }
      if (c.evaluations < 0 || c.start_index < 0 || !(c.wall_time_s >= 0))
        throw JobInputError("resume: " + at + ": evaluations, start_index and wall_time_s must be >= 0", at);
      for (double v : c.x)
        if (!std::isfinite(v)) throw JobInputError("resume: " + at + "/x: must be finite numbers", at + "/x");
      out[d.at("name").get<std::string>()] = c;
    } catch (const nlohmann::json::exception& e) {
      throw JobInputError("resume: " + at + ": " + e.what(), at);
    }
  }
  return out;
}

}  // namespace job
}  // namespace gaintune
