#include "gaintune/export/fixed_point.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "gaintune/core/evaluation.h"
#include "gaintune/core/vocabulary.h"

namespace gaintune {

template <>
const std::vector<VocabularyEntry<exporting::FixedPointFormat>>& VocabularyTable<exporting::FixedPointFormat>() {
  static const std::vector<VocabularyEntry<exporting::FixedPointFormat>> t = {
      {exporting::FixedPointFormat::kNone, "none", "double and float variants only"},
      {exporting::FixedPointFormat::kQ15, "q15", "also a fixed-point variant: signals in int16_t range, 15 fractional bits, int64_t sums"},
      {exporting::FixedPointFormat::kQ31, "q31", "also a fixed-point variant: signals in int32_t range, 31 fractional bits, int64_t sums"},
  };
  return t;
}
template <>
const char* VocabularyKind<exporting::FixedPointFormat>() {
  return "fixed-point format";
}

}  // namespace gaintune

namespace gaintune::exporting {

const char* ToString(FixedPointFormat f) { return gaintune::ToString(f).data(); }  // the table's literals

FixedPointFormat FixedPointFormatFromString(const std::string& s) { return Parse<FixedPointFormat>(s); }

long long Quantize(double value, double scale, int F) {
  const double r = std::round(value / scale * std::ldexp(1.0, F));
  const double hi = std::ldexp(1.0, F) - 1, lo = -std::ldexp(1.0, F);
  return static_cast<long long>(std::clamp(r, lo, hi));
}

namespace {

// Power of two >= headroom * max_abs (1 for a signal that stays 0).
double Scale(double max_abs, double headroom) {
  if (!(max_abs > 0)) return 1.0;
  return std::ldexp(1.0, static_cast<int>(std::ceil(std::log2(headroom * max_abs))));
}

int CeilLog2(int n) {
  int b = 0;
  while ((1 << b) < n) ++b;
  return b;
}

// Quantises the rows of b (raw units: out_raw = b in_raw) for inputs of F fractional bits; the
// row error is in raw units of the output.
FixedPointStage MakeStage(const std::string& name, const Eigen::MatrixXd& b, int F, int out_bits) {
  FixedPointStage st;
  st.name = name;
  st.output_frac_bits = out_bits;
  const int terms = std::max<int>(1, static_cast<int>(b.cols()));
  st.mantissa_bits = std::min(30, 62 - F - CeilLog2(terms));
  const double mmax = std::ldexp(1.0, st.mantissa_bits);
  for (int r = 0; r < b.rows(); ++r) {
    const double amax = b.row(r).cwiseAbs().maxCoeff();
    int P = 0;
    if (amax > 0) {
      P = st.mantissa_bits - static_cast<int>(std::ceil(std::log2(amax)));
      if (std::ldexp(amax, P) > mmax) --P;  // log2 rounding at exact powers of two
      if (P < 0) {
        std::ostringstream os;
        os << "fixed point: stage " << name << " row " << r << " has a coefficient " << amax
           << " (raw units) above 2^" << st.mantissa_bits << "; increase the headroom of its output";
        throw std::invalid_argument(os.str());
      }
      P = std::min(P, 62);
    }
    std::vector<long long> m(b.cols());
    double coef_err = 0;
    for (int j = 0; j < b.cols(); ++j) {
      const double x = std::round(std::ldexp(b(r, j), P));
      m[j] = static_cast<long long>(x);
      coef_err += std::abs(b(r, j) - std::ldexp(x, -P));
    }
    st.mantissa.push_back(m);
    st.shift.push_back(P);
    // Raw error of the row: 1/2 (rounding) + sum |db_j| * 2^F (|in_raw| <= 2^F).
    st.row_error.push_back(0.5 * (P > 0 ? 1.0 : 0.0) + coef_err * std::ldexp(1.0, F));
  }
  return st;
}

}  // namespace

FixedPointDesign DesignFixedPoint(const DiscreteController& c, const SampledTrajectory& tr, FixedPointFormat format,
                                  double headroom) {
  if (format == FixedPointFormat::kNone) throw std::invalid_argument("DesignFixedPoint: no format");
  if (!(headroom >= 1) || !std::isfinite(headroom))
    throw std::invalid_argument("CodegenOptions::fixed_point_headroom = " + std::to_string(headroom) + " must be >= 1");
  const int F = format == FixedPointFormat::kQ15 ? 15 : 31;
  const double two_F = std::ldexp(1.0, F);
  const int n = c.n, nm = c.nm, ni = c.ni, nu = c.nu;
  const bool obs = c.has_observer();
  FixedPointDesign d;
  d.format = format;
  d.frac_bits = F;
  d.headroom = headroom;
  auto row_max = [](const Eigen::MatrixXd& M, int r) { return M.cols() ? M.row(r).cwiseAbs().maxCoeff() : 0.0; };
  d.meas_scale.resize(nm);
  for (int i = 0; i < nm; ++i) d.meas_scale(i) = Scale(row_max(tr.meas, i), headroom);
  d.x_scale.resize(n);
  for (int i = 0; i < n; ++i)
    d.x_scale(i) = obs ? Scale(std::max(row_max(tr.xhat, i), row_max(tr.xpred, i)), headroom) : d.meas_scale(i);
  // q after the last update is not in tr.q: extend by the last increment's size (q at N-1 plus
  // the largest |q[k+1] - q[k]|).
  d.q_scale.resize(ni);
  for (int j = 0; j < ni; ++j) {
    double mx = row_max(tr.q, j), inc = 0;
    for (int k = 1; k < tr.q.cols(); ++k) inc = std::max(inc, std::abs(tr.q(j, k) - tr.q(j, k - 1)));
    d.q_scale(j) = Scale(mx + inc, headroom);
  }
  d.u_scale.resize(nu);
  for (int i = 0; i < nu; ++i) {
    double mx = std::max(row_max(tr.u, i), row_max(tr.v, i));
    if (c.max_force.size() > 0) mx = std::max(mx, c.max_force(i));
    d.u_scale(i) = Scale(mx, headroom);
    if (c.max_force.size() > 0) d.max_force_raw.push_back(Quantize(c.max_force(i), d.u_scale(i), F));
  }

  // Physical coefficients per stage and their raw forms b_ij = c_ij S_in_j / S_out_i (* 2^F for DQ).
  auto Raw = [](const Eigen::MatrixXd& coef, const Eigen::VectorXd& s_in, const Eigen::VectorXd& s_out, double gain) {
    Eigen::MatrixXd b(coef.rows(), coef.cols());
    for (Eigen::Index r = 0; r < coef.rows(); ++r)
      for (Eigen::Index j = 0; j < coef.cols(); ++j) b(r, j) = coef(r, j) * s_in(j) / s_out(r) * gain;
    return b;
  };
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  FixedPointStage xh, uu, dq, xp;
  Eigen::VectorXd eps_x = Eigen::VectorXd::Zero(n), eps_p = Eigen::VectorXd::Zero(n);
  if (obs) {
    Eigen::MatrixXd cph(n, n + nm);
    cph << I - c.Lc * c.Cm, c.Lc;
    Eigen::VectorXd sin(n + nm);
    sin << d.x_scale, d.meas_scale;
    xh = MakeStage("XH", Raw(cph, sin, d.x_scale, 1.0), F, F);
    for (int r = 0; r < n; ++r) eps_x(r) = xh.row_error[r] * d.x_scale(r) / two_F;
    d.stages.push_back(xh);
  }
  {
    Eigen::MatrixXd cph(nu, n + ni);
    cph << -c.Kx, -c.Kq;
    Eigen::VectorXd sin(n + ni);
    sin << d.x_scale, d.q_scale;
    uu = MakeStage("U", Raw(cph, sin, d.u_scale, 1.0), F, F);
    d.stages.push_back(uu);
  }
  Eigen::VectorXd eps_v(nu);
  for (int r = 0; r < nu; ++r) {
    eps_v(r) = uu.row_error[r] * d.u_scale(r) / two_F;
    for (int j = 0; j < ni; ++j) eps_v(r) += std::abs(c.Kq(r, j)) * 0.5 * d.q_scale(j) / two_F;  // q to F bits
    if (!d.max_force_raw.empty()) eps_v(r) += 0.5 * d.u_scale(r) / two_F;  // rounded limit
  }
  Eigen::VectorXd eps_i(ni);
  {
    Eigen::MatrixXd cph(ni, nm + n);
    cph << c.sample_time_s * c.Cqm, c.sample_time_s * c.Cqx;
    Eigen::VectorXd sin(nm + n);
    sin << d.meas_scale, d.x_scale;
    dq = MakeStage("DQ", Raw(cph, sin, d.q_scale, two_F), F, 2 * F);
    for (int r = 0; r < ni; ++r) eps_i(r) = dq.row_error[r] * d.q_scale(r) / (two_F * two_F);
    // Without integral states the stage has no rows: it is left out (C has no zero-length arrays).
    if (ni > 0) d.stages.push_back(dq);
  }
  if (obs) {
    Eigen::MatrixXd cph(n, n + nu);
    cph << c.Ad, c.Bd;
    Eigen::VectorXd sin(n + nu);
    sin << d.x_scale, d.u_scale;
    xp = MakeStage("XP", Raw(cph, sin, d.x_scale, 1.0), F, F);
    for (int r = 0; r < n; ++r) eps_p(r) = xp.row_error[r] * d.x_scale(r) / two_F;
    d.stages.push_back(xp);
  }
  Eigen::VectorXd eps_m(nm);
  for (int i = 0; i < nm; ++i) eps_m(i) = 0.5 * d.meas_scale(i) / two_F;

  // Error recursion (fixed minus double), linear: states es = [e_xpred (obs); e_q], injections
  // eps = [eps_m, eps_x, eps_v, eps_p, eps_i].
  const int ns = (obs ? n : 0) + ni;
  const int ne = nm + n + nu + n + ni;
  Eigen::VectorXd epsbar(ne);
  epsbar << eps_m, eps_x, eps_v, eps_p, eps_i;
  auto step = [&](const Eigen::VectorXd& es, const Eigen::VectorXd& e, Eigen::VectorXd* es_next,
                  Eigen::VectorXd* ev) {
    const Eigen::VectorXd em = e.segment(0, nm), ex = e.segment(nm, n), evv = e.segment(nm + n, nu),
                          ep = e.segment(nm + n + nu, n), ei = e.segment(nm + 2 * n + nu, ni);
    const Eigen::VectorXd exp_ = obs ? Eigen::VectorXd(es.head(n)) : Eigen::VectorXd::Zero(n);
    const Eigen::VectorXd eq = es.tail(ni);
    const Eigen::VectorXd exh = obs ? Eigen::VectorXd((I - c.Lc * c.Cm) * exp_ + c.Lc * em + ex) : em;
    *ev = -c.Kx * exh - c.Kq * eq + evv;
    es_next->resize(ns);
    if (obs) es_next->head(n) = c.Ad * exh + c.Bd * *ev + ep;
    es_next->tail(ni) = eq + c.sample_time_s * (c.Cqm * em + c.Cqx * exh) + ei;
  };
  Eigen::MatrixXd M(ns, ns), Nm(ns, ne), Cm(nu, ns), Dm(nu, ne);
  Eigen::VectorXd a, v;
  for (int j = 0; j < ns; ++j) {
    step(Eigen::VectorXd::Unit(ns, j), Eigen::VectorXd::Zero(ne), &a, &v);
    M.col(j) = a;
    Cm.col(j) = v;
  }
  for (int j = 0; j < ne; ++j) {
    step(Eigen::VectorXd::Zero(ns), Eigen::VectorXd::Unit(ne, j), &a, &v);
    Nm.col(j) = a;
    Dm.col(j) = v;
  }
  Eigen::VectorXd sum = Dm.cwiseAbs() * epsbar;
  Eigen::MatrixXd Pk = Nm;  // M^i N
  const long N = tr.num_samples();
  for (long k = 1; k < N; ++k) {
    sum += (Cm * Pk).cwiseAbs() * epsbar;
    Pk = M * Pk;
    if (!sum.allFinite()) break;
  }
  d.error_bound = sum;
  return d;
}

namespace {

std::string Num6(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

// K in the problem's coordinates [x; every integrator of problem.controller] from the
// controller's active columns (inactive integrators have a zero column).
Eigen::MatrixXd ProblemGain(const Problem& problem, const DiscreteController& c) {
  const auto& io = problem.controller.integral_outputs;
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(c.nu, c.n + static_cast<int>(io.size()));
  K.leftCols(c.n) = c.Kx;
  for (int a = 0; a < c.ni; ++a) {
    const auto it = std::find(io.begin(), io.end(), c.integral_outputs[a]);
    if (it == io.end()) throw std::invalid_argument("FixedPointRangeWarnings: integrator not in the problem");
    K.col(c.n + static_cast<int>(it - io.begin())) = c.Kq.col(a);
  }
  return K;
}

}  // namespace

std::vector<std::string> FixedPointRangeWarnings(const Problem& problem, const DiscreteController& c,
                                                 const SampledTrajectory& tr, const FixedPointDesign& d,
                                                 const std::string& check_scenario, double ratio) {
  std::vector<std::string> out;
  if (d.format == FixedPointFormat::kNone) return out;
  const std::string fmt = std::string("fixed point ") + ToString(d.format) + ": ";
  auto row_max = [](const Eigen::MatrixXd& M, int r) {
    return M.cols() && r >= 0 && r < M.rows() ? M.row(r).cwiseAbs().maxCoeff() : 0.0;
  };
  // The signals the fixed-point controller holds: name, unit, full scale, peak on the check.
  struct Signal {
    std::string kind, name, unit;
    double scale = 0, check_peak = 0, other_peak = 0;
    std::string other;  // scenario of other_peak
  };
  std::vector<Signal> sig;
  const bool obs = c.has_observer();
  for (int i = 0; i < c.nu; ++i)
    sig.push_back({"actuator command", c.input_names[i], "N", d.u_scale(i),
                   std::max(row_max(tr.u, i), c.max_force.size() ? 0.0 : row_max(tr.v, i)), 0, ""});
  for (int i = 0; i < c.nm; ++i)
    sig.push_back({"sensor", c.measurement_names[i], c.measurement_units[i], d.meas_scale(i), row_max(tr.meas, i), 0, ""});
  if (obs)
    for (int i = 0; i < c.n; ++i)
      sig.push_back({"estimate", c.state_names[i], c.state_units[i], d.x_scale(i),
                     std::max(row_max(tr.xhat, i), row_max(tr.xpred, i)), 0, ""});
  for (int j = 0; j < c.ni; ++j)
    sig.push_back({"integral", c.integral_names[j], c.integral_units[j], d.q_scale(j), row_max(tr.q, j), 0, ""});

  // The check scenario against the actuator limit.
  for (int i = 0; i < c.nu && i < c.max_force.size(); ++i)
    if (sig[i].check_peak * ratio < c.max_force(i))
      out.push_back(fmt + "the check scenario " + check_scenario + " drives " + c.input_names[i] + " to " +
                    Num6(sig[i].check_peak) + " N, less than 1/" + Num6(ratio) + " of max_force_N " +
                    Num6(c.max_force(i)) + " N: the test vectors exercise a small part of the range the "
                    "controller must handle; choose a check scenario with larger signals");

  // The other scenarios, continuous closed loop of the same gain.
  const Eigen::MatrixXd K = ProblemGain(problem, c);
  Evaluator ev(problem);
  EvaluationOptions eo;
  eo.keep_trajectories = true;
  eo.comfort = false;
  eo.stationary = false;
  const int q = problem.plant.num_outputs();
  const auto& io = problem.controller.integral_outputs;
  for (const Scenario& sc : problem.scenarios) {
    if (sc.name == check_scenario) continue;
    ScenarioResult r;
    try {
      ev.EvaluateScenario(K, sc, eo, &r);
    } catch (const std::exception& e) {
      out.push_back(fmt + "scenario " + sc.name + " could not be simulated to compare signal ranges: " + e.what());
      continue;
    }
    const sim::Trajectory& t = r.trajectory;
    if (!r.status.ok || t.num_samples() == 0) {
      out.push_back(fmt + "scenario " + sc.name + " could not be simulated to compare signal ranges: " +
                    r.status.message);
      continue;
    }
    std::vector<double> peak;
    for (int i = 0; i < c.nu; ++i) peak.push_back(row_max(t.U, i));
    for (int i = 0; i < c.nm; ++i) {
      const int row = obs ? c.measured_outputs[i] : q + i;  // a measured output, or the state x_i
      peak.push_back(row_max(t.Y, t.RowIndex(row)));
    }
    if (obs)
      for (int i = 0; i < c.n; ++i) peak.push_back(row_max(t.Y, t.RowIndex(q + i)));
    for (int j = 0; j < c.ni; ++j) {
      const auto it = std::find(io.begin(), io.end(), c.integral_outputs[j]);
      peak.push_back(row_max(t.Y, t.RowIndex(q + c.n + static_cast<int>(it - io.begin()))));
    }
    for (size_t k = 0; k < sig.size(); ++k)
      if (std::isfinite(peak[k]) && peak[k] > sig[k].other_peak) {
        sig[k].other_peak = peak[k];
        sig[k].other = sc.name;
      }
  }
  for (const Signal& s : sig) {
    const bool saturates = s.other_peak > s.scale;
    const bool far = s.other_peak > ratio * s.check_peak;
    if (!saturates && !far) continue;
    const std::string unit = s.unit.empty() ? "" : " " + s.unit;
    std::string w = fmt + s.kind + " " + s.name + " peaks at " + Num6(s.other_peak) + unit + " on scenario " +
                    s.other + " but " + Num6(s.check_peak) + unit + " on the check scenario " + check_scenario +
                    " that sets its full scale " + Num6(s.scale) + unit;
    if (saturates)
      w += ": the fixed-point controller saturates there (by " + Num6(s.other_peak - s.scale) + unit + ")";
    else
      w += " (more than " + Num6(ratio) + "x larger)";
    w += "; check with scenario " + s.other + " or a larger headroom";
    out.push_back(w);
  }
  return out;
}

}  // namespace gaintune::exporting
