#include "gaintune/plant/state_space.h"

#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

namespace gaintune::plant {
namespace {

int IndexOf(const std::vector<std::string>& names, const std::string& name) {
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<int>(i);
  return -1;
}

void FillZero(Eigen::MatrixXd& M, Eigen::Index rows, Eigen::Index cols) {
  if (M.size() == 0) M = Eigen::MatrixXd::Zero(rows, cols);
}

void CheckShape(const char* name, const Eigen::MatrixXd& M, Eigen::Index rows, Eigen::Index cols) {
  if (M.rows() != rows || M.cols() != cols) {
    std::ostringstream os;
    os << "StateSpace::" << name << " is " << M.rows() << " x " << M.cols() << ", must be " << rows
       << " x " << cols;
    throw std::invalid_argument(os.str());
  }
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    for (Eigen::Index j = 0; j < M.cols(); ++j)
      if (!std::isfinite(M(i, j))) {
        std::ostringstream os;
        os << "StateSpace::" << name << "(" << i << ", " << j << ") = " << M(i, j)
           << " must be finite";
        throw std::invalid_argument(os.str());
      }
}

void FillNames(std::vector<std::string>& names, size_t count, const char* prefix, const char* what) {
  if (names.empty())
    for (size_t i = 0; i < count; ++i) names.push_back(prefix + std::to_string(i + 1));
  if (names.size() != count) {
    std::ostringstream os;
    os << "StateSpace: " << names.size() << " " << what << " names given for " << count << " "
       << what << "s";
    throw std::invalid_argument(os.str());
  }
  std::set<std::string> seen;
  for (const auto& n : names)
    if (!seen.insert(n).second)
      throw std::invalid_argument(std::string("StateSpace: ") + what + " name '" + n +
                                  "' appears twice");
}

}  // namespace

int StateSpace::OutputIndex(const std::string& name) const { return IndexOf(output_names, name); }
int StateSpace::StateIndex(const std::string& name) const { return IndexOf(state_names, name); }
int StateSpace::InputIndex(const std::string& name) const { return IndexOf(input_names, name); }
int StateSpace::DisturbanceIndex(const std::string& name) const {
  return IndexOf(disturbance_names, name);
}

void StateSpace::Complete() {
  const Eigen::Index n = A.rows();
  if (n == 0 || A.cols() != n)
    throw std::invalid_argument("StateSpace::A is " + std::to_string(A.rows()) + " x " +
                                std::to_string(A.cols()) + ", must be square and non-empty");
  if (B.rows() != n || B.cols() == 0)
    throw std::invalid_argument("StateSpace::B is " + std::to_string(B.rows()) + " x " +
                                std::to_string(B.cols()) + ", must have " + std::to_string(n) +
                                " rows and at least one column");
  const Eigen::Index m = B.cols();
  const Eigen::Index p = E.size() == 0 ? 0 : E.cols();
  if (E.size() == 0) E = Eigen::MatrixXd::Zero(n, 0);
  FillZero(E1, n, p);
  if (C.size() == 0) C = Eigen::MatrixXd::Identity(n, n);
  const Eigen::Index q = C.rows();
  FillZero(D, q, m);
  FillZero(F, q, p);
  FillZero(F1, q, p);
  CheckShape("A", A, n, n);
  CheckShape("B", B, n, m);
  CheckShape("E", E, n, p);
  CheckShape("E1", E1, n, p);
  CheckShape("C", C, q, n);
  CheckShape("D", D, q, m);
  CheckShape("F", F, q, p);
  CheckShape("F1", F1, q, p);
  FillNames(state_names, n, "x", "state");
  FillNames(input_names, m, "u", "input");
  FillNames(disturbance_names, p, "w", "disturbance");
  FillNames(output_names, q, "y", "output");
  if (state_units.empty()) state_units.assign(n, "");
  if (output_units.empty()) output_units.assign(q, "");
  if (state_units.size() != static_cast<size_t>(n) || output_units.size() != static_cast<size_t>(q))
    throw std::invalid_argument("StateSpace: unit lists must match the state and output counts");
  if (sample_time_s) {
    if (!(std::isfinite(*sample_time_s) && *sample_time_s > 0))
      throw std::invalid_argument("StateSpace::sample_time_s = " + std::to_string(*sample_time_s) +
                                  " must be > 0");
    if (E1.size() > 0 && E1.norm() != 0)
      throw std::invalid_argument("StateSpace: E1 must be zero for a discrete-time plant");
    if (F1.size() > 0 && F1.norm() != 0)
      throw std::invalid_argument("StateSpace: F1 must be zero for a discrete-time plant");
    if (!elements.empty())
      throw std::invalid_argument("StateSpace: force elements (tyre lift-off, bump stops) need a continuous-time plant");
  }
  for (size_t j = 0; j < elements.size(); ++j) {
    const ClipElement& e = elements[j];
    const std::string at = "StateSpace::elements[" + std::to_string(j) + "] (" + e.name + "): ";
    if (e.output < 0 || e.output >= q) throw std::invalid_argument(at + "output index out of range");
    if (e.b.size() != n || e.f.size() != q) throw std::invalid_argument(at + "b must have n entries and f q entries");
    if (!e.b.allFinite() || !e.f.allFinite()) throw std::invalid_argument(at + "b and f must be finite");
    if (std::isnan(e.lo) || std::isnan(e.hi) || !(e.lo < e.hi) || (std::isinf(e.lo) && std::isinf(e.hi)))
      throw std::invalid_argument(at + "needs lo < hi with at least one finite bound");
  }
}

}  // namespace gaintune::plant
