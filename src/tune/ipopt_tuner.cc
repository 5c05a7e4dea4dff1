#include "gaintune/tune/ipopt_tuner.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <cmath>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>

#include "tune/smooth_objective.h"

namespace gaintune::tune {
namespace {

// Ipopt reads a bound beyond this as infinite (its nlp_lower_bound_inf default is -1e19).
constexpr double kIpoptInfinity = 2e19;
// Constraint violation Ipopt accepts at a solution, in units of each bound (the true metrics
// are then checked with kConstraintTolerance; the KS surrogates sit above the true maxima).
constexpr double kIpoptConstraintViolation = 1e-7;

const char* StatusName(Ipopt::ApplicationReturnStatus s) {
  switch (s) {
    case Ipopt::Solve_Succeeded: return "Solve_Succeeded";
    case Ipopt::Solved_To_Acceptable_Level: return "Solved_To_Acceptable_Level";
    case Ipopt::Infeasible_Problem_Detected: return "Infeasible_Problem_Detected";
    case Ipopt::Search_Direction_Becomes_Too_Small: return "Search_Direction_Becomes_Too_Small";
    case Ipopt::Diverging_Iterates: return "Diverging_Iterates";
    case Ipopt::User_Requested_Stop: return "User_Requested_Stop";
    case Ipopt::Feasible_Point_Found: return "Feasible_Point_Found";
    case Ipopt::Maximum_Iterations_Exceeded: return "Maximum_Iterations_Exceeded";
    case Ipopt::Restoration_Failed: return "Restoration_Failed";
    case Ipopt::Error_In_Step_Computation: return "Error_In_Step_Computation";
    case Ipopt::Maximum_CpuTime_Exceeded: return "Maximum_CpuTime_Exceeded";
    case Ipopt::Not_Enough_Degrees_Of_Freedom: return "Not_Enough_Degrees_Of_Freedom";
    case Ipopt::Invalid_Problem_Definition: return "Invalid_Problem_Definition";
    case Ipopt::Invalid_Option: return "Invalid_Option";
    case Ipopt::Invalid_Number_Detected: return "Invalid_Number_Detected";
    case Ipopt::Unrecoverable_Exception: return "Unrecoverable_Exception";
    case Ipopt::NonIpopt_Exception_Thrown: return "NonIpopt_Exception_Thrown";
    case Ipopt::Insufficient_Memory: return "Insufficient_Memory";
    case Ipopt::Internal_Error: return "Internal_Error";
  }
  return "Unknown_Ipopt_Status";
}

// An Ipopt failure of the set-up or of the library, not an outcome of the search.
bool IsFailure(Ipopt::ApplicationReturnStatus s) {
  return s == Ipopt::Not_Enough_Degrees_Of_Freedom || s == Ipopt::Invalid_Problem_Definition ||
         s == Ipopt::Invalid_Option || s == Ipopt::Unrecoverable_Exception ||
         s == Ipopt::NonIpopt_Exception_Thrown || s == Ipopt::Insufficient_Memory || s == Ipopt::Internal_Error;
}

// The run's state: the surrogates (cached per x, with and without gradients) and the true
// evaluation of every new x Ipopt asks for.
struct Run {
  Objective* objective = nullptr;
  long simulations_at_start = 0;  // the objective may be shared by several tuners
  const TuneSpec* spec = nullptr;
  SmoothObjective* smooth = nullptr;
  TuneResult* result = nullptr;
  const ProgressFn* progress = nullptr;
  const std::atomic<bool>* stop = nullptr;
  std::chrono::steady_clock::time_point start;
  std::vector<double> value_x, grad_x, true_x;
  SmoothValue value, grad;
  bool have_best = false;
  double best_key = INFINITY;
  long best_evaluation = 0;
  std::vector<std::vector<double>> evaluated_x;  // every true evaluation's x, in order
  std::vector<double> evaluated_objective;       // and its true (penalised) objective
  bool stopped_by_budget = false, stopped_by_time = false;

  double WallTime() const {
    return wall_time_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }

  // known: the true value at x when already computed (the start).
  void TrueAt(const double* x, int n, const CandidateValue* known = nullptr) {
    if (static_cast<int>(true_x.size()) == n && std::equal(true_x.begin(), true_x.end(), x)) return;
    true_x.assign(x, x + n);
    const Eigen::MatrixXd K = GainFromScaled(smooth->K0(), smooth->free_index(), x);
    const CandidateValue v = known ? *known : objective->Evaluate(K);
    TuneResult& r = *result;
    ++r.evaluations;
    r.simulations = objective->simulations() - simulations_at_start;
    evaluated_x.push_back(true_x);
    evaluated_objective.push_back(v.feasible ? v.objective : NAN);
    // RunTuner's ranking: any feasible point beats any infeasible one; infeasible by violation.
    const double key = v.feasible ? v.objective : 1e12 + std::max(v.max_violation(), 0.0) + 1e-9 * v.objective;
    if (!have_best || key < best_key) {
      have_best = true;
      best_key = key;
      best_evaluation = r.evaluations;
      r.K = K;
      r.value = v;
      r.feasible = v.feasible;
      r.best_x = true_x;
    }
    r.history.push_back({r.evaluations, r.value.objective, r.feasible});
    for (const std::string e : {"exact", "cvode", "discrete"})
      if (v.engines.find(e) != std::string::npos &&
          std::find(r.engines_used.begin(), r.engines_used.end(), e) == r.engines_used.end())
        r.engines_used.push_back(e);
    r.wall_time_s = WallTime();
    if (*progress) (*progress)(r);
  }
  std::vector<double> start_x;  // Ipopt's starting point (0: K = K0; a checkpoint's x)
  double wall_time_before = 0;  // a resumed run: the checkpoint's wall time

  // The surrogates at x; gradients only when asked (a line-search trial needs values only).
  const SmoothValue* At(const double* x, int n, bool gradients) {
    TrueAt(x, n);
    if (static_cast<int>(grad_x.size()) == n && std::equal(grad_x.begin(), grad_x.end(), x)) return &grad;
    if (!gradients && static_cast<int>(value_x.size()) == n && std::equal(value_x.begin(), value_x.end(), x))
      return &value;
    if (gradients) {
      grad_x.assign(x, x + n);
      smooth->Evaluate(x, true, &grad);
      return &grad;
    }
    value_x.assign(x, x + n);
    smooth->Evaluate(x, false, &value);
    return &value;
  }
};

class TuningNlp : public Ipopt::TNLP {
 public:
  explicit TuningNlp(Run* run) : run_(run) {}

  std::vector<double> final_x;
  double final_f = NAN;

  bool get_nlp_info(Ipopt::Index& n, Ipopt::Index& m, Ipopt::Index& nnz_jac_g, Ipopt::Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = run_->smooth->num_variables();
    m = run_->smooth->num_constraints();
    nnz_jac_g = n * m;  // dense
    nnz_h_lag = 0;      // L-BFGS
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Ipopt::Index n, Ipopt::Number* x_l, Ipopt::Number* x_u, Ipopt::Index m,
                       Ipopt::Number* g_l, Ipopt::Number* g_u) override {
    const double b = std::log(run_->spec->bound_factor);
    for (Ipopt::Index i = 0; i < n; ++i) {
      x_l[i] = -b;
      x_u[i] = b;
    }
    for (Ipopt::Index j = 0; j < m; ++j) {
      g_l[j] = -kIpoptInfinity;
      g_u[j] = 0;
    }
    return true;
  }

  bool get_starting_point(Ipopt::Index n, bool init_x, Ipopt::Number* x, bool init_z, Ipopt::Number*,
                          Ipopt::Number*, Ipopt::Index, bool init_lambda, Ipopt::Number*) override {
    if (!init_x || init_z || init_lambda) return false;
    std::copy(run_->start_x.begin(), run_->start_x.begin() + n, x);  // K = K0, or a checkpoint's point
    return true;
  }

  bool eval_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number& f) override {
    const SmoothValue* v = run_->At(x, n, false);
    if (!v->ok) return false;  // Ipopt cuts the step back
    f = v->f;
    return true;
  }

  bool eval_grad_f(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Number* grad_f) override {
    const SmoothValue* v = run_->At(x, n, true);
    if (!v->ok) return false;
    for (Ipopt::Index i = 0; i < n; ++i) grad_f[i] = v->grad_f(i);
    return true;
  }

  bool eval_g(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Number* g) override {
    const SmoothValue* v = run_->At(x, n, false);
    if (!v->ok) return false;
    for (Ipopt::Index j = 0; j < m; ++j) g[j] = v->g(j);
    return true;
  }

  bool eval_jac_g(Ipopt::Index n, const Ipopt::Number* x, bool, Ipopt::Index m, Ipopt::Index,
                  Ipopt::Index* iRow, Ipopt::Index* jCol, Ipopt::Number* values) override {
    if (values == nullptr) {
      for (Ipopt::Index j = 0, k = 0; j < m; ++j)
        for (Ipopt::Index i = 0; i < n; ++i, ++k) {
          iRow[k] = j;
          jCol[k] = i;
        }
      return true;
    }
    const SmoothValue* v = run_->At(x, n, true);
    if (!v->ok) return false;
    for (Ipopt::Index j = 0, k = 0; j < m; ++j)
      for (Ipopt::Index i = 0; i < n; ++i, ++k) values[k] = v->jac_g(j, i);
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn, Ipopt::Index n, const Ipopt::Number* x, const Ipopt::Number*,
                         const Ipopt::Number*, Ipopt::Index, const Ipopt::Number*, const Ipopt::Number*,
                         Ipopt::Number obj_value, const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    final_x.assign(x, x + n);
    final_f = obj_value;
  }

  bool intermediate_callback(Ipopt::AlgorithmMode, Ipopt::Index, Ipopt::Number, Ipopt::Number, Ipopt::Number,
                             Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number, Ipopt::Number,
                             Ipopt::Index, const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    if (run_->stop && run_->stop->load()) {
      run_->result->interrupted = true;
      return false;
    }
    if (run_->result->evaluations >= run_->spec->max_evaluations) {
      run_->stopped_by_budget = true;
      return false;
    }
    if (run_->WallTime() >= run_->spec->max_wall_time_s) {
      run_->stopped_by_time = true;
      return false;
    }
    return true;
  }

 private:
  Run* run_;
};

}  // namespace

TuneResult RunIpopt(Objective& objective, const TuneSpec& spec, const Eigen::MatrixXd& K0,
                    const ProgressFn& progress, const std::atomic<bool>* stop, const TunerCheckpoint* resume) {
  TuneResult result;
  result.algorithm = "ipopt";
  result.K = K0;
  const long simulations_at_start = objective.simulations();
  const auto start = std::chrono::steady_clock::now();
  auto finish = [&](const std::string& status, bool ok) {
    result.status = status;
    result.ok = ok;
    result.simulations = objective.simulations() - simulations_at_start;
    result.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
  };
  const std::vector<int> free_index = FreeGainEntries(K0);
  if (free_index.empty()) {
    result.value = objective.Evaluate(K0);
    return finish("failed: the start gain is zero everywhere; logarithmic scaling needs a non-zero start (use lqr or place)",
                  false);
  }
  if (!(spec.bound_factor > 1))
    return finish("failed: bound_factor = " + std::to_string(spec.bound_factor) + " must be > 1", false);
  // The surrogates' derivatives are those of a loop [plant; integrators] (the problem loader
  // refuses the rest; a problem built in code gets this status, not an abort).
  const Problem& pb = objective.problem();
  const bool delayed = std::any_of(pb.scenarios.begin(), pb.scenarios.end(), [](const Scenario& sc) { return sc.delayed.has_value(); });
  if (delayed) {
    result.value = objective.Evaluate(K0);
    return finish("failed: Ipopt's surrogates differentiate one road channel; a half car's road scenario drives two, the "
                  "rear delayed (use an NLopt or GT_ algorithm)",
                  false);
  }
  if (!pb.plant.elements.empty() || pb.controller.has_actuator_dynamics() || pb.plant.seat) {
    result.value = objective.Evaluate(K0);
    return finish("failed: Ipopt differentiates the loop of an ideal actuator and a linear plant without a seat; "
                  "this plant has force elements, actuator dynamics or a seat (use an NLopt or GT_ algorithm)", false);
  }
  if (resume && resume->x.size() != free_index.size())
    return finish("failed: the checkpoint has " + std::to_string(resume->x.size()) + " variables, the run " +
                      std::to_string(free_index.size()),
                  false);
  if (resume) {
    result.resumed_from = *resume;
    result.evaluations = resume->evaluations;
  }

  // The start, with the true metrics: evaluation 1, and the term weights of the surrogate.
  Run run;
  run.objective = &objective;
  run.simulations_at_start = simulations_at_start;
  run.spec = &spec;
  run.result = &result;
  run.progress = &progress;
  run.stop = stop;
  run.start = start;
  if (resume) run.wall_time_before = resume->wall_time_s;
  const CandidateValue at_K0 = objective.Evaluate(K0);
  std::unique_ptr<SmoothObjective> smooth;
  try {
    smooth = std::make_unique<SmoothObjective>(objective.problem(), K0, objective.bounds(), at_K0);
  } catch (const std::exception& e) {
    result.value = at_K0;
    result.evaluations += 1;
    result.feasible = at_K0.feasible;
    result.history.push_back({result.evaluations, at_K0.objective, at_K0.feasible});
    return finish(std::string("failed: ") + e.what(), false);
  }
  run.smooth = smooth.get();
  const int n = smooth->num_variables();
  // Count the start as the first true evaluation (Ipopt's first point is x = 0, K = K0).
  run.TrueAt(std::vector<double>(n, 0.0).data(), n, &at_K0);
  run.start_x.assign(n, 0.0);
  if (resume) {
    // The checkpoint's point is evaluated (and ranked) before Ipopt starts from it.
    run.TrueAt(resume->x.data(), n);
    run.start_x = resume->x;
  }

  Ipopt::SmartPtr<TuningNlp> nlp = new TuningNlp(&run);
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app = IpoptApplicationFactory();
  auto& opts = *app->Options();
  opts.SetIntegerValue("print_level", 0);
  opts.SetStringValue("sb", "yes");  // no banner
  opts.SetStringValue("hessian_approximation", "limited-memory");
  opts.SetNumericValue("tol", kIpoptTolerance);
  opts.SetNumericValue("constr_viol_tol", kIpoptConstraintViolation);
  opts.SetIntegerValue("max_iter", static_cast<int>(std::min<long>(spec.max_evaluations, 1000000)));
  opts.SetNumericValue("max_cpu_time", std::max(1e-3, spec.max_wall_time_s - run.wall_time_before));
  opts.SetStringValue("mu_strategy", "adaptive");
  std::string status;
  bool ok = true;
  try {
    // One Ipopt solve at a time in the process: Debian's Ipopt 3.11 factorises its KKT systems
    // with sequential MUMPS, whose fake-MPI layer is not safe in two threads at once (a job's
    // tuners, and a service's jobs, otherwise run in parallel).
    static std::mutex ipopt_mutex;
    std::lock_guard<std::mutex> lock(ipopt_mutex);
    // An empty file name: no ipopt.opt is read from the working directory.
    Ipopt::ApplicationReturnStatus st = app->Initialize(std::string());
    if (st == Ipopt::Solve_Succeeded) st = app->OptimizeTNLP(nlp);
    status = StatusName(st);
    ok = !IsFailure(st);
    if (!ok) status = "failed: Ipopt returned " + status;
  } catch (const std::exception& e) {
    status = std::string("failed: ") + e.what();
    ok = false;
  } catch (...) {
    status = "failed: Ipopt threw a non-standard exception";
    ok = false;
  }
  if (result.interrupted) status = "interrupted";
  else if (run.stopped_by_budget) status = "max_evaluations reached";
  else if (run.stopped_by_time) status = "max_wall_time_s reached";

  // Which point is reported, and what the NLP did not see.
  if (!nlp->final_x.empty()) {
    const Eigen::MatrixXd Kf = GainFromScaled(K0, free_index, nlp->final_x.data());
    std::string final_value = "not evaluated";
    for (size_t i = 0; i < run.evaluated_x.size(); ++i)
      if (run.evaluated_x[i] == nlp->final_x) {
        const double f = run.evaluated_objective[i];
        final_value = std::isfinite(f) ? "true objective " + std::to_string(f) : "infeasible on the true metrics";
      }
    status += Kf == result.K ? "; reported: Ipopt's final point"
                             : "; reported: evaluation " + std::to_string(run.best_evaluation) +
                                   ", better on the true metrics than Ipopt's final point (" + final_value + ")";
  }
  if (!smooth->unsupported_constraints().empty()) {
    std::string labels;
    for (int j : smooth->unsupported_constraints())
      labels += (labels.empty() ? "" : ", ") + objective.problem().requirements.constraints[j].ref.Label();
    status += "; checked on re-evaluation only: " + labels;
  }
  return finish(status, ok);
}

}  // namespace gaintune::tune
