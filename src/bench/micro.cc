#include "gaintune/bench/micro.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "gaintune/design/lqr.h"
#include "gaintune/design/pole_placement.h"
#include "gaintune/metrics/iso2631.h"
#include "gaintune/metrics/stationary.h"
#include "gaintune/road/iso8608.h"

namespace gaintune::bench {
namespace {

// The paper's LQR weights and test poles (REFERENCE.md section 1), for 5 gain coordinates.
const double kPaperQ[5] = {1e4, 1e2, 1e4, 1, 1e5};
constexpr double kPaperR = 1e-6;
// Relative change of K between consecutive "new gain" calls: enough to change every entry of
// Acl (no cache can hit), small enough to leave every metric's path the same.
constexpr double kGainPerturbation = 1e-6;
// Default random road of comfort_lyapunov when the problem has none (the paper's field case).
constexpr double kDefaultFieldSpeed_m_per_s = 10 / 3.6;

}  // namespace

void MicroOptions::Validate() const {
  if (!(saturated_max_force_N > 0 && std::isfinite(saturated_max_force_N)))
    throw std::invalid_argument("MicroOptions::saturated_max_force_N = " +
                                std::to_string(saturated_max_force_N) + " must be > 0");
  if (repetitions < 1)
    throw std::invalid_argument("MicroOptions::repetitions = " + std::to_string(repetitions) +
                                " must be >= 1");
  if (!(min_repetition_s >= 0 && std::isfinite(min_repetition_s)))
    throw std::invalid_argument("MicroOptions::min_repetition_s = " +
                                std::to_string(min_repetition_s) + " must be >= 0");
}

MicroKernels::MicroKernels(const Problem& problem, const MicroOptions& options)
    : problem_(problem), options_(options), evaluator_(problem) {
  options_.Validate();
  if (problem.plant.is_discrete())
    throw std::invalid_argument("MicroKernels: plant '" + problem.name +
                                "' is discrete-time; the micro-benchmarks time continuous loops");
  if (problem.scenarios.empty())
    throw std::invalid_argument("MicroKernels: problem '" + problem.name + "' has no scenario");
  scenario_ = options_.scenario.empty() ? &problem.scenarios.front()
                                        : problem.FindScenario(options_.scenario);
  if (!scenario_)
    throw std::invalid_argument("MicroKernels: scenario '" + options_.scenario + "' not in problem '" +
                                problem.name + "'");
  const DesignSpec* d = options_.design.empty() ? nullptr : problem.FindDesign(options_.design);
  if (!d)
    for (const auto& ds : problem.designs)
      if (ds.K.size() > 0 && ds.K.cwiseAbs().maxCoeff() > 0) { d = &ds; break; }
  if (!d)
    throw std::invalid_argument("MicroKernels: problem '" + problem.name +
                                "' has no design with a non-zero K");
  K_ = d->K;
  K_alt_ = K_ * (1 + kGainPerturbation);

  const auto& P = problem.plant;
  const metrics::LinearFilter wk = metrics::WkFilter();
  const int acc = problem.roles.body_acceleration;
  auto build = [&](const Eigen::MatrixXd& K, const sim::ControllerStructure& s, bool comfort) {
    sim::LoopModel L = sim::BuildLoop(P, s, K, scenario_->channel);
    if (comfort && acc >= 0)
      L.weighted_acceleration_row = sim::AppendOutputFilter(&L, acc, wk.A, wk.B, wk.C, "weighted_acceleration");
    return L;
  };
  loop_ = build(K_, problem.controller, true);
  loop_plant_ = build(K_, problem.controller, false);
  loop_alt_[0] = loop_plant_;
  loop_alt_[1] = build(K_alt_, problem.controller, false);
  deflection_.rows = {std::max(problem.roles.suspension_deflection, 0)};
  if (!problem.requirements.objective.empty()) objective_ = std::make_unique<tune::Objective>(problem);
  sim::ControllerStructure sat = problem.controller;
  sat.max_force = Eigen::VectorXd::Constant(P.num_inputs(), options_.saturated_max_force_N);
  loop_saturated_ = build(K_, sat, true);

  exact_opts_ = scenario_->simulation;
  exact_opts_.engine = sim::Engine::kExact;
  cvode_opts_ = scenario_->simulation;
  cvode_opts_.engine = sim::Engine::kCvode;
  auto_opts_ = scenario_->simulation;
  auto_opts_.engine = sim::Engine::kAuto;
  eval_opts_ = EvaluationOptions{};

  sim::AugmentedPlant(P, problem.controller, &Az_, &Bz_);
  const int nz = static_cast<int>(Az_.rows());
  if (options_.Q.size() > 0) {
    Q_ = options_.Q;
  } else if (nz == 5) {
    Q_ = Eigen::Map<const Eigen::VectorXd>(kPaperQ, 5).asDiagonal();
  } else {
    Q_ = Eigen::MatrixXd::Identity(nz, nz);
  }
  R_ = options_.R.size() > 0 ? options_.R
                             : Eigen::MatrixXd(kPaperR * Eigen::MatrixXd::Identity(P.num_inputs(), P.num_inputs()));
  N_.resize(0, 0);
  if (options_.poles.size() > 0) {
    poles_ = options_.poles;
  } else if (nz == 5) {
    poles_.resize(5);
    poles_ << std::complex<double>(-3, 3), std::complex<double>(-3, -3), -6, -10, -40;
  } else {
    poles_.resize(nz);
    for (int i = 0; i < nz; ++i) poles_(i) = -2.0 * (i + 1);
  }

  // Lyapunov comfort: the paper loop on the road channel, as Evaluator::Evaluate sets it up.
  const Scenario* field = nullptr;
  for (const auto& sc : problem.scenarios)
    if (sc.random_road && sc.channel.kind == sim::ChannelKind::kDisturbance) { field = &sc; break; }
  const sim::InputChannel road_channel =
      field ? field->channel : sim::InputChannel{sim::ChannelKind::kDisturbance, 0};
  if (field)
    W_ = road::RoadVelocityWhiteIntensity(road::RoadClassFromString(field->random_road->road_class),
                                          field->random_road->speed_m_per_s);
  else
    W_ = road::RoadVelocityWhiteIntensity(road::RoadClassFromString("C"), kDefaultFieldSpeed_m_per_s);
  const sim::LoopModel Lr = sim::BuildLoop(P, problem.controller, K_, road_channel);
  Lr.Linear(&Acl_, &bcl_, &Ccl_, &dcl_);
  const int q = P.num_outputs();
  Ccl_ = Ccl_.topRows(q).eval();
  dcl_ = dcl_.head(q).eval();
  d1_ = Lr.d1.head(q);
  acceleration_row_ = acc;
}

void MicroKernels::Run(bool cvode, const sim::LoopModel& L, const sim::OutputSelection* selection) {
  last_status_ = cvode ? simulator_.cvode().Simulate(L, scenario_->input, cvode_opts_, &traj_, selection)
                       : simulator_.exact().Simulate(L, scenario_->input, exact_opts_, &traj_, selection);
  checksum_ += last_status_.ok ? traj_.Y(0, traj_.num_samples() - 1) : 1;
}
void MicroKernels::SimulateExact() { Run(false, loop_plant_, &deflection_); }
void MicroKernels::SimulateExactFullState() { Run(false, loop_plant_, nullptr); }
void MicroKernels::SimulateExactAllRows() { Run(false, loop_, nullptr); }
void MicroKernels::SimulateCvode() { Run(true, loop_plant_, &deflection_); }
void MicroKernels::SimulateCvodeAllRows() { Run(true, loop_, nullptr); }
void MicroKernels::SimulateCvodeSaturated() { Run(true, loop_saturated_, nullptr); }
void MicroKernels::SimulateCvodePlantAllRows() { Run(true, loop_plant_, nullptr); }
void MicroKernels::SimulateExactNewGain() { Run(false, loop_alt_[calls_++ & 1], &deflection_); }
void MicroKernels::EvaluateCandidate() {
  if (!objective_) return EvaluateScenarioAllMetrics();
  const tune::CandidateValue v = objective_->Evaluate((calls_++ & 1) ? K_alt_ : K_);
  checksum_ += v.objective;
}
void MicroKernels::EvaluateScenarioAllMetrics() {
  evaluator_.EvaluateScenario((calls_++ & 1) ? K_alt_ : K_, *scenario_, eval_opts_, &scenario_result_);
  checksum_ += scenario_result_.outputs.empty() ? 1 : scenario_result_.outputs[0].peak;
}
void MicroKernels::EvaluateAllScenarios() {
  const DesignResult r = evaluator_.Evaluate("bench", "given", (calls_++ & 1) ? K_alt_ : K_, eval_opts_);
  checksum_ += static_cast<double>(r.scenarios.size());
}
void MicroKernels::Lqr() {
  const auto r = design::ContinuousLqr(Az_, Bz_, Q_, R_, N_);
  checksum_ += r.K(0, 0);
}
void MicroKernels::Place() {
  const auto r = design::PlacePoles(Az_, Bz_, poles_);
  checksum_ += r.K(0, 0);
}
void MicroKernels::ComfortLyapunov() {
  const auto r = metrics::StationaryRoadResponse(Acl_, bcl_, Eigen::VectorXd::Zero(Acl_.rows()), Ccl_,
                                                 dcl_, d1_, W_, acceleration_row_);
  checksum_ += r.weighted_rms.value_or(0);
}

std::vector<MicroKernels::Kernel> MicroKernels::Kernels() {
  const std::string sc = scenario_->name;
  const std::string y = problem_.plant.output_names[deflection_.rows[0]];
  return {
      {"simulate_exact_road_step", "exact engine, scenario " + sc + ", plant loop, " + y + " only (selective path)",
       [this] { SimulateExact(); }},
      {"simulate_cvode_road_step", "CVODE BDF, scenario " + sc + ", plant loop, " + y + " only, default rtol/atol",
       [this] { SimulateCvode(); }},
      {"evaluate_candidate",
       objective_ ? "tune::Objective::Evaluate on the problem's requirements, new K each call"
                  : "Evaluator::EvaluateScenario on " + sc + ", new K each call",
       [this] { EvaluateCandidate(); }},
      {"lqr", "design::ContinuousLqr on the integral-augmented plant", [this] { Lqr(); }},
      {"place", "design::PlacePoles on the integral-augmented plant", [this] { Place(); }},
      {"comfort_lyapunov", "metrics::StationaryRoadResponse with the Wk filter", [this] { ComfortLyapunov(); }},
      {"simulate_exact_full_state", "exact engine, plant loop, every state and row (as the peers' kernel)",
       [this] { SimulateExactFullState(); }},
      {"simulate_exact_all_rows", "exact engine, Wk appended, every row (a result file's simulation)",
       [this] { SimulateExactAllRows(); }},
      {"simulate_exact_new_gain", "exact engine, " + y + " only, new K each call (expm recomputed)",
       [this] { SimulateExactNewGain(); }},
      {"simulate_cvode_all_rows", "CVODE, Wk appended, every row", [this] { SimulateCvodeAllRows(); }},
      {"simulate_cvode_saturated", "CVODE, Wk appended, |u| <= limit, root-located switches",
       [this] { SimulateCvodeSaturated(); }},
      {"simulate_cvode_plant_all_rows",
       "CVODE, plant loop (its force elements and actuator limit, no Wk), every state and row on the output grid",
       [this] { SimulateCvodePlantAllRows(); }},
      {"evaluate_scenario_all_metrics", "Evaluator::EvaluateScenario on " + sc + " (loop, Wk, sim, all metrics), new K each call",
       [this] { EvaluateScenarioAllMetrics(); }},
      {"evaluate_all_scenarios", "Evaluator::Evaluate over every scenario of the problem",
       [this] { EvaluateAllScenarios(); }},
  };
}

MicroResult TimeKernel(const std::string& name, const std::function<void()>& run, int repetitions,
                       double min_repetition_s) {
  using clock = std::chrono::steady_clock;
  MicroResult r;
  r.name = name;
  r.repetitions = repetitions;
  run();  // warm-up: first-call allocations and caches
  // Calls per repetition: double until one batch takes min_repetition_s.
  long n = 1;
  while (true) {
    const auto t0 = clock::now();
    for (long i = 0; i < n; ++i) run();
    const double s = std::chrono::duration<double>(clock::now() - t0).count();
    if (s >= min_repetition_s || n >= (1L << 30)) break;
    n = s > 0 ? std::max(n * 2, static_cast<long>(n * 1.2 * min_repetition_s / s)) : n * 2;
  }
  r.iterations = n;
  std::vector<double> per_call(repetitions);
  for (int k = 0; k < repetitions; ++k) {
    const auto t0 = clock::now();
    for (long i = 0; i < n; ++i) run();
    per_call[k] = std::chrono::duration<double>(clock::now() - t0).count() / n;
  }
  std::sort(per_call.begin(), per_call.end());
  r.min_s = per_call.front();
  r.max_s = per_call.back();
  r.median_s = repetitions % 2 ? per_call[repetitions / 2]
                               : 0.5 * (per_call[repetitions / 2 - 1] + per_call[repetitions / 2]);
  return r;
}

std::vector<MicroResult> RunMicroBenchmarks(const Problem& problem, const MicroOptions& options,
                                            const std::vector<std::string>& names) {
  MicroKernels k(problem, options);
  std::vector<MicroResult> out;
  for (const auto& kernel : k.Kernels()) {
    if (!names.empty() && std::find(names.begin(), names.end(), kernel.name) == names.end()) continue;
    MicroResult r = TimeKernel(kernel.name, kernel.run, options.repetitions, options.min_repetition_s);
    r.description = kernel.description;
    out.push_back(r);
  }
  return out;
}

}  // namespace gaintune::bench
