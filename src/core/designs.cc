#include "gaintune/core/designs.h"

#include <stdexcept>

#include "gaintune/sim/closed_loop.h"

namespace gaintune {

DesignOutcome ComputeDesign(const Problem& pr, const DesignSpec& spec) {
  DesignOutcome out;
  if (spec.method == DesignMethod::kGiven) {
    out.K = spec.K;
    return out;
  }
  Eigen::MatrixXd A, B;
  sim::AugmentedPlant(pr.plant, pr.controller, &A, &B);
  try {
    if (spec.method == DesignMethod::kLqr) {
      const LqrSpec& l = *spec.lqr;
      Eigen::MatrixXd Q = l.Q, R = l.R, N = l.N;
      if (l.weights_source == "bryson") {
        const auto w = design::BrysonWeights(l.bryson_max_coordinates, l.bryson_max_inputs);
        Q = w.Q;
        R = w.R;
      }
      if (pr.plant.is_discrete()) {
        out.discrete = true;
        out.sample_time_s = *pr.plant.sample_time_s;
        out.discretisation = "plant discrete: dlqr";
        out.lqr = design::DiscreteLqr(A, B, Q, R, N);
      } else if (l.sample_time_s) {
        out.discrete = true;
        out.sample_time_s = *l.sample_time_s;
        if (l.discretize_weights) {
          const auto dw = design::LqrdWeights(A, B, Q, R, N, *l.sample_time_s);
          out.discretisation = "lqrd: ZOH plant, weights integrated over the sample (Van Loan)";
          Q = dw.Qd;
          R = dw.Rd;
          N = dw.Nd;
          out.lqr = design::DiscreteLqr(dw.Ad, dw.Bd, Q, R, N);
        } else {
          const auto zd = design::ZohDiscretize(A, B, *l.sample_time_s);
          out.discretisation = "c2d(zoh) + dlqr: weights not discretised";
          out.lqr = design::DiscreteLqr(zd.Ad, zd.Bd, Q, R, N);
        }
      } else {
        out.lqr = design::ContinuousLqr(A, B, Q, R, N);
      }
      out.Q = Q;
      out.R = R;
      out.N = N;
      out.K = out.lqr->K;
      return out;
    }
    if (spec.method == DesignMethod::kPlace) {
      const auto& poles = spec.place->poles;
      out.requested_poles.resize(static_cast<Eigen::Index>(poles.size()));
      for (size_t i = 0; i < poles.size(); ++i) out.requested_poles(static_cast<Eigen::Index>(i)) = poles[i];
      out.place = design::PlacePoles(A, B, out.requested_poles);
      out.K = out.place->K;
      out.discrete = pr.plant.is_discrete();
      return out;
    }
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument("design " + spec.name + ": " + e.what());
  } catch (const std::runtime_error& e) {
    throw std::runtime_error("design " + spec.name + ": " + e.what());
  }
  throw std::invalid_argument("design " + spec.name + ": method " + std::string(ToString(spec.method)) + " has no closed form");
}

}  // namespace gaintune
